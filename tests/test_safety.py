"""Fault cases that lose data or leak files (issue 17): a folder name that is a path, files
outside the result folder embedded or deleted, bit-flipped chunks reused, a Dask address
from a shared YAML, Ctrl-C, a killed parent's orphan workers, stale temporaries, empty
``--out`` folders, and generic config faults (duplicate keys, deep nesting, unknown solver
options, a missing muscle table).

Every case is also a row of the bad-input catalogue in docs/experiments.md.
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from experiments.cli import main
from experiments.sweep.chunk_store import ChunkStore, TableSetStore, read_sweep
from experiments.sweep.executor import LocalExecutor, run_sweep

ROOT = Path(__file__).resolve().parent.parent
CPG = "name: c1\nkind: cpg_analysis\nanalyses: [phenomenology]\nvelocity_inputs: 3\n"
GRASP = "name: tiny\nkind: movement_cmes\nmovements: [grasp]\nstiffness: [1]\ndiagnostics: false\n"
DEAD_PID = 999_999_999  # above any pid_max: never a live process


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


def _tree(folder: Path) -> dict[str, bytes]:
    """Every file below ``folder`` with its bytes (what must stay untouched)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


# ------------------------------------------------------------ name, --out, replacing folders


@pytest.mark.parametrize("name", [".", "..", "a/b", ".hidden", "../escape"])
def test_a_name_that_is_not_one_folder_fails_before_running(tmp_path, capsys, monkeypatch, name):
    """``--set name=.`` used to run the whole experiment and then rename ``--out`` away."""
    import experiments.kinds.cpg_analysis.run as kind

    monkeypatch.setattr(kind, "run", lambda config, ctx: pytest.fail("the experiment ran"))
    out = tmp_path / "results"
    (out / "earlier").mkdir(parents=True)
    (out / "earlier" / "table.csv").write_text("a\n1\n")
    (tmp_path / "c.yaml").write_text(CPG)
    before = _tree(tmp_path)
    code = main(["run", "c.yaml", "--out", str(out), "--quiet", "--set", f"name={name}"])
    assert code == 2
    assert "field 'name'" in _one_error_line(capsys.readouterr().err)
    assert sorted(p.name for p in out.iterdir()) == ["earlier"]
    assert _tree(tmp_path) == before


def test_a_folder_that_is_not_a_result_is_never_replaced(tmp_path, capsys, monkeypatch):
    import experiments.kinds.cpg_analysis.run as kind
    from experiments.core.result_folder import _swap_into_place

    monkeypatch.setattr(kind, "run", lambda config, ctx: pytest.fail("the experiment ran"))
    mine = tmp_path / "out" / "c1"
    mine.mkdir(parents=True)
    (mine / "notes.txt").write_text("my own folder")
    (tmp_path / "c.yaml").write_text(CPG)
    assert main(["run", "c.yaml", "--out", str(tmp_path / "out"), "--quiet"]) == 2
    assert "is not a result folder" in _one_error_line(capsys.readouterr().err)
    assert (mine / "notes.txt").read_text() == "my own folder"
    partial = tmp_path / "out" / ".c1.partial-1"
    partial.mkdir()
    with pytest.raises(ValueError, match="never replaced"):
        _swap_into_place(partial, mine)
    assert partial.is_dir() and (mine / "notes.txt").is_file()


def test_a_failed_run_leaves_no_out_folder_and_a_missing_muscle_table_fails(tmp_path, capsys):
    """A missing named muscle table is an error, not a silent fall-back to the derived
    table, and it is caught before the run creates ``--out`` (a failure after the run
    started removes the ``--out`` folders it created too:
    ``test_cli_conventions.py::test_exit_codes_tell_the_failure_kinds_apart``)."""
    (tmp_path / "g.yaml").write_text(GRASP + "muscle_table: /nope/muscles.csv\n")
    out = tmp_path / "new" / "deeper" / "out"
    assert main(["run", "g.yaml", "--out", str(out), "--quiet"]) == 2
    assert "field 'muscle_table': no such file /nope/muscles.csv" in _one_error_line(
        capsys.readouterr().err
    )
    assert not (tmp_path / "new").exists()
    existing = tmp_path / "existing"
    existing.mkdir()
    assert main(["run", "g.yaml", "--out", str(existing), "--quiet"]) == 2
    capsys.readouterr()
    assert existing.is_dir() and not any(existing.iterdir())  # not ours to remove


# ------------------------------------------------------------ reports: embedding, deleting


@pytest.fixture(scope="module")
def cpg_result(tmp_path_factory) -> Path:
    """A small finished result folder (cpg_analysis, phenomenology only: seconds)."""
    base = tmp_path_factory.mktemp("cpg_result")
    (base / "c.yaml").write_text(CPG)
    cwd = os.getcwd()
    os.chdir(base)
    try:
        assert main(["run", "c.yaml", "--out", "out", "--quiet"]) == 0
    finally:
        os.chdir(cwd)
    return base / "out" / "c1"


def _copy_result(cpg_result: Path, tmp_path: Path) -> Path:
    import shutil

    folder = tmp_path / "res" / "c1"
    shutil.copytree(cpg_result, folder)
    return folder


def _secret(tmp_path: Path) -> tuple[Path, str]:
    """A PNG-named file outside every result folder, and its base64 as it would be embedded."""
    secret = tmp_path / "secret.png"
    secret.write_bytes(b"\x89PNG not for the report " + os.urandom(16))
    return secret, base64.b64encode(secret.read_bytes()).decode()


def test_a_description_cannot_embed_files_outside_the_folder(tmp_path, capsys):
    secret, encoded = _secret(tmp_path)
    description = (
        f"Links:\n\n![abs]({secret})\n\n![angle](<{secret}>)\n\n![up](../../secret.png)\n\n"
        "![own figure](fig4_2_fig4_5.png)\n"
    )
    (tmp_path / "c.yaml").write_text(CPG + f"description: {json.dumps(description)}\n")
    assert main(["run", "c.yaml", "--out", "res", "--quiet"]) == 0
    capsys.readouterr()
    folder = tmp_path / "res" / "c1"
    page = (folder / "report.html").read_text()
    assert encoded not in page
    assert page.count("data:image/png;base64,") == 2  # the run's figure: in the text and Figures
    assert page.count("image not embedded") == 3
    assert "not embedded" in (folder / "log.txt").read_text()

    # ``experiments report`` on an edited config.yaml: same rule
    config = (folder / "config.yaml").read_text()
    (folder / "config.yaml").write_text(config.replace("../../secret.png", str(secret)))
    (folder / "link.png").symlink_to(secret)  # a link inside the folder leading out
    config = (folder / "config.yaml").read_text()
    (folder / "config.yaml").write_text(config.replace("Links:", "![link](link.png)"))
    assert main(["report", str(folder)]) == 0
    capsys.readouterr()
    page = (folder / "report.html").read_text()
    assert encoded not in page and page.count("data:image/png;base64,") == 2
    assert secret.is_file()


def test_a_crafted_manifest_deletes_nothing_outside_the_folder(cpg_result, tmp_path, capsys):
    folder = _copy_result(cpg_result, tmp_path)
    victims = [tmp_path / "victim_abs.png", tmp_path / "res" / "victim_up.png"]
    for victim in victims:
        victim.write_bytes(b"\x89PNG keep me")
    (folder / "link.png").symlink_to(victims[0])
    (folder / "log.txt").rename(folder / "real_log.txt")
    (folder / "log.txt").symlink_to(victims[1])  # appending to the log must not write there
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["figures"] += [str(victims[0].with_suffix("")), "../victim_up", "link", 7]
    (folder / "manifest.json").write_text(json.dumps(manifest))

    def outside() -> dict[str, bytes]:
        res = {k: v for k, v in _tree(tmp_path / "res").items() if not k.startswith("c1/")}
        return res | {"victim_abs.png": victims[0].read_bytes()}

    before = outside()
    assert main(["report", str(folder)]) == 0
    capsys.readouterr()
    for victim in victims:
        assert victim.read_bytes() == b"\x89PNG keep me"
    assert not (folder / "link.png").exists()  # a link leading out is left out, not followed
    assert outside() == before and "victim_up.png" in before
    log = (folder / "log.txt").read_text()
    assert not (folder / "log.txt").is_symlink()
    assert "'../victim_up': outside the folder, not touched" in log
    assert "link.png: a link leading out of the folder, left out" in log
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["figures"] == ["fig4_2_fig4_5"]


def test_report_of_the_current_folder(cpg_result, tmp_path, capsys, monkeypatch):
    """``experiments report .`` from inside a result folder rebuilds it in place."""
    folder = _copy_result(cpg_result, tmp_path)
    monkeypatch.chdir(folder)
    assert main(["report", "."]) == 0
    capsys.readouterr()
    assert (folder / "report.html").is_file()
    assert sorted(p.name for p in (tmp_path / "res").iterdir()) == ["c1"]


# ------------------------------------------------------------ chunk checksums


@dataclass
class ToyTask:
    def setup(self) -> None:
        pass

    def run_chunk(self, chunk: int) -> pd.DataFrame:
        rng = np.random.default_rng(chunk)
        return pd.DataFrame({"chunk": chunk, "value": rng.random(200)})


def _flip_a_bit_that_still_reads(path: Path) -> None:
    """Flip one bit of ``path`` such that Parquet still reads it back, with other values
    (the corruption a stamp and a full read cannot see)."""
    original = path.read_bytes()
    clean = pq.read_table(path)
    for offset in range(len(original) // 4, len(original)):
        data = bytearray(original)
        data[offset] ^= 0x10
        path.write_bytes(bytes(data))
        try:
            if not pq.read_table(path).equals(clean):
                return
        except Exception:  # noqa: BLE001, S112 - this flip is caught by the reader: try another
            continue
    pytest.fail(f"no silent bit flip found in {path}")


def test_a_bit_flipped_chunk_is_recomputed(tmp_path):
    store = ChunkStore(tmp_path / "chunks", "fp")
    ex = LocalExecutor(workers=1)
    run_sweep(ToyTask(), range(3), store, ex)
    _flip_a_bit_that_still_reads(store.path(1))
    log = run_sweep(ToyTask(), range(3), store, ex)
    assert log.reused == [0, 2] and log.computed == [1]
    assert log.as_dict()["chunks_recomputed"] == {
        "1": "corrupt (checksum mismatch in " + store.path(1).name + ")"
    }
    fresh = ChunkStore(tmp_path / "fresh", "fp")
    run_sweep(ToyTask(), range(3), fresh, ex)
    pd.testing.assert_frame_equal(read_sweep(store, range(3)), read_sweep(fresh, range(3)))
    store.checksum_path(2).unlink()  # a chunk without its checksum is not trusted either
    assert store.check(2).startswith("corrupt (no checksum")


class ToyTables(ToyTask):
    def run_chunk(self, chunk: int) -> dict[str, pd.DataFrame]:  # type: ignore[override]
        table = super().run_chunk(chunk)
        return {"cmes": table, "tracking": table.head(3)}


def test_a_bit_flipped_case_table_is_recomputed(tmp_path):
    store = TableSetStore(tmp_path / "cases", "fp")
    ex = LocalExecutor(workers=1)
    for chunk in range(2):
        store.write(chunk, ToyTables().run_chunk(chunk))
    _flip_a_bit_that_still_reads(store.path(1) / "cmes.parquet")
    log = run_sweep(ToyTables(), range(2), store, ex)
    assert log.reused == [0] and log.computed == [1]
    assert log.recomputed == {1: "corrupt (checksum mismatch in cmes.parquet)"}
    assert store.read(1)["cmes"].equals(ToyTables().run_chunk(1)["cmes"])
    (store.path(0) / "extra.parquet").write_bytes((store.path(0) / "cmes.parquet").read_bytes())
    assert "does not list" in store.check(0)


def test_dead_temporaries_are_removed_when_a_store_opens(tmp_path):
    folder = tmp_path / "chunks"
    folder.mkdir()
    dead = [
        folder / f".chunk_000004.parquet.tmp-{DEAD_PID}",
        folder / f".chunk_000004.sha256.tmp-{DEAD_PID}",
    ]
    live = folder / f".chunk_000005.parquet.tmp-{os.getpid()}"
    for path in [*dead, live]:
        path.write_bytes(b"half")
    (folder / f".chunk_000002.tmp-{DEAD_PID}").mkdir()  # a case folder being written
    (folder / f".chunk_000002.tmp-{DEAD_PID}" / "cmes.parquet").write_bytes(b"half")
    keep = folder / "notes.tmp-1"
    keep.write_text("not ours")
    ChunkStore(folder, "fp")
    assert sorted(p.name for p in folder.iterdir()) == sorted([live.name, keep.name])
    TableSetStore(folder, "fp")
    assert live.exists()


# ------------------------------------------------------------ Dask address


def test_a_dask_address_in_a_yaml_is_rejected(tmp_path, capsys, monkeypatch):
    (tmp_path / "d.yaml").write_text(
        GRASP + "executor: {kind: dask, address: 'tcp://elsewhere:8786'}\n"
    )
    assert main(["validate", "d.yaml"]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert "executor.address" in line and "--dask-address or IMC_DASK_ADDRESS" in line
    (tmp_path / "l.yaml").write_text(GRASP)
    assert main(["run", "l.yaml", "--quiet", "--dask-address", "tcp://elsewhere:8786"]) == 2
    assert "--dask-address: only used by a sweep with executor.kind" in _one_error_line(
        capsys.readouterr().err
    )
    assert not (tmp_path / "results").exists()


# ------------------------------------------------------------ interrupts


def _sweep_yaml(polynomial_file: str, chunk_dir: Path, workers: int) -> str:
    return (
        "name: kr\nkind: static_postures\nn_postures: 3000\nchunk_size: 150\n"
        "reference_postures: 0\nderivative_postures: 20\nfigure_sample: 100\n"
        f"executor: {{workers: {workers}}}\npolynomial_file: {polynomial_file}\n"
        f"chunk_dir: {chunk_dir}\nresume: false\n"
    )


def _default_sigint() -> None:
    """In the child before exec: SIGINT at its default, as for a terminal's foreground job.
    A runner that starts the tests in the background (a non-interactive shell's ``&``) hands
    SIGINT down ignored, and Python then installs no KeyboardInterrupt handler, so without
    this the run would ignore the Ctrl-C this test sends."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start_sweep(tmp_path: Path, polynomial_file: str, workers: int) -> subprocess.Popen:
    """Start a chunked sweep in a new session (its own process group, as from a terminal)
    and return once a chunk is on disk, so the pool workers are busy."""
    chunks = tmp_path / "chunks"
    (tmp_path / "kr.yaml").write_text(_sweep_yaml(polynomial_file, chunks, workers))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    # output to files, not pipes: orphaned workers would hold a pipe open forever
    with open(tmp_path / "stderr.txt", "w") as err:
        process = subprocess.Popen(
            [sys.executable, "-m", "experiments.cli", "run", "kr.yaml", "--out", "out", "--quiet"],
            cwd=tmp_path,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=err,
            start_new_session=True,
            preexec_fn=_default_sigint,
        )
    deadline = time.monotonic() + 300
    while not list(chunks.glob("chunk_*.parquet")):
        if process.poll() is not None or time.monotonic() > deadline:
            process.kill()
            process.wait()
            pytest.fail(f"the sweep ended before a chunk was written: {_stderr(tmp_path)}")
        time.sleep(0.05)
    return process


def _stderr(tmp_path: Path) -> str:
    return (tmp_path / "stderr.txt").read_text()


@contextlib.contextmanager
def _reaped(pids: set[int]):
    """Kill whatever of ``pids`` (processes this test started) is still alive at the end,
    so a failing run leaves no orphans on the machine."""
    try:
        yield
    finally:
        for pid in _alive(pids):
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)


def _children(pid: int) -> set[int]:
    """Live (not zombie) processes whose parent is ``pid``, from /proc."""
    found = set()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[1]) == pid and fields[0] != "Z":
            found.add(int(entry.name))
    return found


def _alive(pids: set[int]) -> set[int]:
    alive = set()
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.add(pid)
    return alive


def _wait_gone(pids: set[int], seconds: float = 30.0) -> set[int]:
    """The pids still alive after waiting up to ``seconds`` for them to end (a bound on a
    hang, not a timing assertion)."""
    deadline = time.monotonic() + seconds
    while _alive(pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    return _alive(pids)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_ctrl_c_exits_130_with_one_line_and_keeps_the_chunks(tmp_path, polynomial_file):
    process = _start_sweep(tmp_path, polynomial_file, workers=2)
    workers = _children(process.pid)
    with _reaped(workers | {process.pid}):
        os.killpg(process.pid, signal.SIGINT)  # a terminal's Ctrl-C reaches the whole group
        process.wait(timeout=120)
        err = _stderr(tmp_path)
        assert process.returncode == 130, err
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("interrupted"), err
        assert list((tmp_path / "chunks").glob("chunk_*.parquet"))
        assert not list((tmp_path / "out").glob(".kr.partial-*"))
        assert not (tmp_path / "out" / "kr").exists()
        assert not _wait_gone(workers)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_pool_workers_die_with_a_killed_parent(tmp_path, polynomial_file):
    process = _start_sweep(tmp_path, polynomial_file, workers=2)
    workers = _children(process.pid)
    with _reaped(workers):
        assert len(workers) >= 2, "no pool workers found"
        os.kill(process.pid, signal.SIGKILL)
        process.wait()
        assert not _wait_gone(workers), "pool workers outlived their killed parent"


# ------------------------------------------------------------ generic config faults


def test_a_duplicate_yaml_key_is_rejected_with_its_line(tmp_path, capsys):
    (tmp_path / "d.yaml").write_text(CPG + "seed: 1\nvelocity_inputs: 4\n")
    assert main(["validate", "d.yaml"]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert "d.yaml" in line and "line 6" in line
    assert "duplicate key 'velocity_inputs' (first at line 4)" in line
    (tmp_path / "ok.yaml").write_text(CPG)
    assert main(["validate", "ok.yaml", "--set", "hip_width={a: 1, a: 2}"]) == 2
    assert "--set" in _one_error_line(capsys.readouterr().err)


def test_a_deeply_nested_yaml_is_one_line(tmp_path, capsys):
    depth = 50_000
    (tmp_path / "deep.yaml").write_text(CPG + "analyses: " + "[" * depth + "]" * depth + "\n")
    assert main(["validate", "deep.yaml"]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert "deep.yaml" in line and "nested too deeply" in line


@pytest.mark.parametrize("solver", ["clarabel", "osqp"])
def test_an_unknown_solver_option_is_one_line(tmp_path, capsys, solver):
    code = main(
        [
            "validate",
            "grasp.yaml",
            "--set",
            f"solver={solver}",
            "--set",
            "solver_options={no_such_option: 1}",
        ]
    )
    assert code == 2
    line = _one_error_line(capsys.readouterr().err)
    assert "field 'solver_options'" in line and "no_such_option" in line
    good = ["validate", "grasp.yaml", "--set", f"solver={solver}"]
    assert main([*good, "--set", "solver_options={max_iter: 50}"]) == 0
    # the default solver (auto: the batch box-LSQ) takes no options, and says so
    assert main(["validate", "grasp.yaml", "--set", "solver_options={max_iter: 50}"]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert "field 'solver_options'" in line and "clarabel or osqp" in line
