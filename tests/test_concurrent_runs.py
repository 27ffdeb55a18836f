"""Runs that share the cache (issue 26 items 1 and 2): two concurrent runs of one config,
and ``experiments cache clear`` during a run, with real processes. Every table of each
result holds every planned case; a case that goes missing anyway is recomputed, or the run
fails with exit 3 naming it, never a silently smaller result.

The runs are tiny: myoelbow, one 1-s elbow flexion written at 10 frames/s, the sequential
method, no diagnosis.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from elbow_movement import ELBOW_RUN, write_elbow_mot

from experiments.cli import main
from experiments.sweep.chunk_store import IncompleteResult, TableSetStore
from experiments.sweep.executor import LocalExecutor, run_sweep
from experiments.sweep.ownership import owned_store
from ocp.native.cache import clear_cache
from ocp.native.folder_lock import try_lock

ROOT = Path(__file__).resolve().parent.parent
BASE = ELBOW_RUN


@pytest.fixture
def base(tmp_path) -> Path:
    write_elbow_mot(tmp_path)
    (tmp_path / "base.yaml").write_text(BASE)
    return tmp_path


def _env(cache: Path) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), "XDG_CACHE_HOME": str(cache)}


def _start(folder: Path, cache: Path, name: str, levels: list[float]) -> subprocess.Popen:
    """``experiments run base.yaml --out rc --set name=<name> --set stiffness=<levels>``."""
    command = [sys.executable, "-m", "experiments.cli", "run", "base.yaml", "--out", "rc"]
    command += ["--quiet", "--set", f"name={name}", "--set", f"stiffness={levels}"]
    log = open(folder / f"{name}.err", "w")  # noqa: SIM115 - closed by the process's end
    return subprocess.Popen(
        command, cwd=folder, env=_env(cache), stdout=subprocess.DEVNULL, stderr=log
    )


def _wait_for_chunks(cache: Path, n: int, process: subprocess.Popen) -> None:
    """Return once ``n`` cases of a movement_cmes run are in the cache."""
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and process.poll() is None:
        if len(list((cache / "inverse-motor-control" / "movement_cmes").glob("*/chunk_*"))) >= n:
            return
        time.sleep(0.02)
    pytest.fail(f"the run ended (or hung) before {n} cases were written")


def _every_case_in_every_table(result: Path, levels: list[float]) -> None:
    """Each table with a stiffness column holds each level (each case of the one
    movement); the manifest lists each table once."""
    planned = {f"{level:g}" for level in levels}
    tables = sorted(result.glob("*.parquet"))
    checked = 0
    for file in tables:
        table = pd.read_parquet(file)
        if "stiffness" not in table.columns or "movement" not in table.columns:
            continue
        held = {str(s) for s in table["stiffness"].unique()}
        assert held == planned, f"{result.name}/{file.name} holds {sorted(held)}"
        checked += 1
    assert checked >= 5, [f.name for f in tables]


@pytest.mark.slow  # two real runs of ~10 s each on a quiet machine; python -m pytest -m slow
def test_a_cache_clear_during_a_run_keeps_the_runs_cases(base):
    """``cache clear --kind movement_cmes`` while a run is mid-sweep used to delete its
    finished cases: the run exited 0 with 6 of its 8 levels."""
    cache = base / "cache"
    levels = [0, 0.25, 0.5, 0.75, 1, 1.25, 1.5, 1.75]
    run = _start(base, cache, "during", levels)
    _wait_for_chunks(cache, 2, run)
    clear = subprocess.run(
        [sys.executable, "-m", "experiments.cli", "cache", "clear", "--kind", "movement_cmes"],
        cwd=base,
        env=_env(cache),
        capture_output=True,
        text=True,
    )
    assert run.wait(timeout=600) == 0, (base / "during.err").read_text()
    _every_case_in_every_table(base / "rc" / "during", levels)
    assert clear.returncode == 0, clear.stderr
    assert "kept movement_cmes:" in clear.stdout and f"pid {run.pid}" in clear.stdout
    # the run removed its own chunks at its end, and nothing else is left
    assert not list((cache / "inverse-motor-control" / "movement_cmes").glob("*/chunk_*"))


@pytest.mark.slow  # two real runs of ~15 s each on a quiet machine
def test_two_concurrent_runs_of_one_config_each_keep_every_case(base):
    """Two runs of the same config, the second started while the first is mid-sweep: both
    used one chunk folder and the first to finish deleted it, so the second wrote a
    result with only its last levels."""
    cache = base / "cache"
    levels = [0, 0.25, 0.5, 0.75, 1, 1.25, 1.5, 1.75, 2, 2.25, 2.5, 2.75]
    first = _start(base, cache, "par1", levels)
    _wait_for_chunks(cache, 1, first)
    second = _start(base, cache, "par2", levels)
    assert first.wait(timeout=600) == 0, (base / "par1.err").read_text()
    assert second.wait(timeout=600) == 0, (base / "par2.err").read_text()
    for name in ("par1", "par2"):
        _every_case_in_every_table(base / "rc" / name, levels)
    assert not list((cache / "inverse-motor-control" / "movement_cmes").glob("*/chunk_*"))
    assert not list((cache / "inverse-motor-control" / "movement_cmes").glob("*.run-*"))


# ------------------------------------------------------------ the rules, in one process


class _Task:
    """Chunk c is a one-row table (c, c^2)."""

    def setup(self) -> None:
        pass

    def run_chunk(self, chunk: int) -> dict[str, pd.DataFrame]:
        return {"t": pd.DataFrame({"chunk": [chunk], "square": [chunk * chunk]})}


def test_a_case_removed_during_the_sweep_is_recomputed(tmp_path):
    store = TableSetStore(tmp_path / "s", "fp")

    def remove_the_first(chunk: int, done: int, total: int) -> None:
        if done == 3:
            shutil.rmtree(store.path(0))  # removed by hand while the sweep runs

    log = run_sweep(_Task(), range(4), store, LocalExecutor(1), False, remove_the_first)
    assert log.recomputed == {0: "missing after the sweep (removed while the run used it)"}
    assert [store.read(c)["t"]["square"].item() for c in range(4)] == [0, 1, 4, 9]


def test_a_case_missing_when_read_is_a_failure_not_an_empty_case(tmp_path, base, capsys):
    """``TableSetStore.read`` returned {} for a missing case, and the run left it out."""
    store = TableSetStore(tmp_path / "s", "fp")
    with pytest.raises(IncompleteResult, match="chunk 2 is missing"):
        store.read(2)
    # through the CLI: a case that cannot be kept in place fails the run with exit 3
    chunk_dir = base / "chunks"
    (base / "base.yaml").write_text(BASE + f"chunk_dir: {chunk_dir}\n")
    lock = try_lock(chunk_dir)  # held by another run: an explicit chunk_dir is refused
    try:
        assert main(["run", "base.yaml", "--out", "out", "--quiet"]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("error: field 'chunk_dir':") and "is in use by" in err, err
        assert not (base / "out").exists()
    finally:
        lock.release()


def test_cache_clear_keeps_a_folder_a_live_run_holds(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    kind = tmp_path / "inverse-motor-control" / "movement_cmes"
    busy = owned_store(TableSetStore, kind / "busy", "fp", default=True)
    busy.write(0, {"t": pd.DataFrame({"a": [1]})})
    idle = TableSetStore(kind / "idle", "fp")
    idle.write(0, {"t": pd.DataFrame({"a": [1]})})
    (usage,) = clear_cache(["movement_cmes"])
    assert [folder for folder, _ in usage.kept] == [kind / "busy"]
    assert usage.kept[0][1] == os.getpid() and usage.entries == 1
    assert busy.present(0) and not idle.folder.exists()
    # a second store of the same default folder goes to a private one beside it
    other = owned_store(TableSetStore, kind / "busy", "fp", default=True)
    assert other.private and other.folder == kind / f"busy.run-{os.getpid()}"
    other.release()
    busy.release()
    assert busy.remove() and not busy.folder.exists()
    # the private folder of a run that is gone is removed by the next run of the config
    again = owned_store(TableSetStore, kind / "busy", "fp", default=True)
    assert not again.private and not other.folder.exists()
    again.release()
