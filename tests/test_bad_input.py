"""The bad-input catalogue, part 2 (part 1 is ``BAD`` in test_cli.py): every case exits
with status 2 and one line naming the field, and leaves no result folder behind; cases
that are recoverable (a corrupt cache, a killed sweep) are recovered and reported.

The whole catalogue, case by case, is listed in docs/experiments.md.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from experiments.cli import main

ROOT = Path(__file__).resolve().parent.parent
GRASP = "name: tiny\nkind: movement_cmes\nmovements: [grasp]\nstiffness: [1]\ndiagnostics: false\n"


def _run(tmp_path: Path, text: str, capsys, *extra: str) -> tuple[int, str]:
    path = tmp_path / "exp.yaml"
    path.write_text(text)
    code = main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet", *extra])
    return code, capsys.readouterr().err


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


def _nothing_left(tmp_path: Path) -> bool:
    out = tmp_path / "out"
    return not out.exists() or not any(out.iterdir())


def test_nan_in_a_supplied_muscle_table(tmp_path, capsys):
    from ocp.parameters import DATA_DIR

    table = pd.read_csv(DATA_DIR / "muscles_myohand_r.csv")
    table.loc[table.muscle == "FDS2_r", "f_max_n"] = float("nan")
    table.to_csv(tmp_path / "muscles.csv", index=False)
    code, err = _run(tmp_path, GRASP + f"muscle_table: {tmp_path / 'muscles.csv'}\n", capsys)
    assert code == 2
    assert "f_max_n of muscle 'FDS2_r' is nan" in _one_error_line(err)
    assert _nothing_left(tmp_path)


def test_posture_outside_the_joint_range(tmp_path, capsys, polynomial_file):
    text = (
        "name: sp\nkind: static_postures\nlevels: {mcp2_flexion_r: [0, 0.5, 1, 1.2, 3.0]}\n"
        f"n_postures: 10\npolynomial_file: {polynomial_file}\n"
    )
    code, err = _run(tmp_path, text, capsys)
    assert code == 2
    assert "field 'levels.mcp2_flexion_r': 0..3 is outside the range" in _one_error_line(err)
    assert _nothing_left(tmp_path)


def test_disk_full_while_writing_a_table(tmp_path, capsys, monkeypatch):
    def no_space(self, path, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(pd.DataFrame, "to_parquet", no_space)
    code, err = _run(tmp_path, GRASP, capsys)
    assert code == 2
    line = _one_error_line(err)
    assert "cannot write" in line and ".parquet" in line and "No space left on device" in line
    assert _nothing_left(tmp_path)


def test_resume_on_a_kind_without_a_sweep(tmp_path, capsys):
    code, err = _run(tmp_path, "name: tiny\nkind: cpg_analysis\n", capsys, "--resume")
    assert code == 2
    assert "--resume: kind 'cpg_analysis' has no chunked sweep" in _one_error_line(err)
    assert _nothing_left(tmp_path)


def test_report_of_a_folder_that_is_not_a_result(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "not a result folder" in _one_error_line(capsys.readouterr().err)


def test_a_killed_run_leaves_no_folder_once_the_next_run_starts(tmp_path, capsys):
    out = tmp_path / "out"
    dead = out / ".tiny.partial-999999999"  # a partial folder whose process is gone
    dead.mkdir(parents=True)
    code, err = _run(tmp_path, GRASP, capsys)
    assert code == 0, err
    assert not dead.exists() and (out / "tiny" / "report.html").is_file()


# ------------------------------------------------------------------- kill and resume


def _sweep_yaml(polynomial_file: str, chunk_dir: Path) -> str:
    return (
        "name: kr\nkind: static_postures\nn_postures: 3000\nchunk_size: 150\n"
        "reference_postures: 0\nderivative_postures: 20\nfigure_sample: 100\n"
        f"executor: {{workers: 1}}\npolynomial_file: {polynomial_file}\n"
        f"chunk_dir: {chunk_dir}\nresume: false\n"
    )


def _kill_after_chunks(command: list[str], chunk_dir: Path, n: int, cwd: Path) -> int:
    """Start ``command``, SIGKILL it once ``n`` chunk files exist; return its exit code."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}  # this checkout, not an installed copy
    process = subprocess.Popen(
        command, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and process.poll() is None:
        if len(list(chunk_dir.glob("chunk_*.parquet"))) >= n:
            os.kill(process.pid, signal.SIGKILL)
            break
        time.sleep(0.02)
    return process.wait()


@pytest.mark.slow  # long end-to-end run; python -m pytest -m slow
def test_sweep_killed_mid_run_resumes_to_identical_tables(tmp_path, polynomial_file, capsys):
    """A real kill (SIGKILL of the ``experiments`` process in mid-sweep), a corrupt chunk,
    then ``--resume``: the tables equal an uninterrupted run's."""
    killed_chunks = tmp_path / "chunks_killed"
    (tmp_path / "kr.yaml").write_text(_sweep_yaml(polynomial_file, killed_chunks))
    command = [sys.executable, "-m", "experiments.cli", "run", "kr.yaml", "--out", "out"]
    code = _kill_after_chunks(command, killed_chunks, 3, tmp_path)
    assert code == -signal.SIGKILL, "the sweep finished before it could be killed"
    finished = sorted(killed_chunks.glob("chunk_*.parquet"))
    assert 3 <= len(finished) < 20
    finished[0].write_bytes(finished[0].read_bytes()[:100])  # torn by the kill
    assert list((tmp_path / "out").glob(".kr.partial-*"))  # the kill left its partial folder

    os.chdir(tmp_path)
    assert main(["run", "kr.yaml", "--out", "out", "--quiet", "--resume"]) == 0
    assert not list((tmp_path / "out").glob(".kr.partial-*"))
    manifest = json.loads((tmp_path / "out" / "kr" / "manifest.json").read_text())
    sweep = manifest["sweep"]
    assert sweep["chunks_reused"] == len(finished) - 1
    assert list(sweep["chunks_recomputed"].values())[0].startswith("corrupt")

    (tmp_path / "fresh.yaml").write_text(
        _sweep_yaml(polynomial_file, tmp_path / "chunks_fresh").replace("name: kr", "name: fresh")
    )
    assert main(["run", "fresh.yaml", "--out", "out", "--quiet"]) == 0
    capsys.readouterr()
    assert "static_cmes" in manifest["tables"]
    for table in set(manifest["tables"]) - TIMING_TABLES:
        for suffix in (".parquet", ".csv"):
            resumed = tmp_path / "out" / "kr" / f"{table}{suffix}"
            fresh = tmp_path / "out" / "fresh" / f"{table}{suffix}"
            assert resumed.is_file() == fresh.is_file()
            if resumed.is_file():
                assert resumed.read_bytes() == fresh.read_bytes(), f"{table}{suffix} differs"


# wall times (and speed-ups computed from them): they differ between any two runs
TIMING_TABLES = {"timing", "solver_timing", "solver_comparison"}


if __name__ == "__main__":  # pragma: no cover
    sys.exit(pytest.main([__file__, "-q"]))
