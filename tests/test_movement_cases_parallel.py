"""The movement x stiffness cases on a process pool give the tables of the in-process run,
a failed solve in a worker stops the run with the one-line error, and ``--resume`` reuses
the intact finished cases and recomputes a torn one."""

import json

import pandas as pd
import pytest
from test_cli import _run

from experiments.cli import main

TWO = """name: tiny
kind: movement_cmes
movements: [grasp, wrist_fe]
stiffness: [1]
diagnostics: false
"""
TIMING = ["wall_seconds", "build_seconds", "solve_seconds"]


def _tables(folder):
    stats = pd.read_parquet(folder / "ocp_stats.parquet").drop(columns=TIMING)
    solves = pd.read_parquet(folder / "solves.parquet").drop(
        columns=["solve_seconds", "setup_seconds"]
    )
    others = {
        n: pd.read_parquet(folder / f"{n}.parquet") for n in ("tracking", "stiffness", "cmes")
    }
    return {"ocp_stats": stats, "solves": solves, **others}


@pytest.mark.slow  # long end-to-end run; python -m pytest -m slow
def test_pool_of_two_equals_in_process(tmp_path, capsys):
    one, two = tmp_path / "one", tmp_path / "two"
    one.mkdir(), two.mkdir()
    code, out = _run(one, TWO, capsys)
    assert code == 0, out.err
    code, out = _run(two, TWO + f"executor: {{workers: 2}}\nchunk_dir: {two / 'cases'}\n", capsys)
    assert code == 0, out.err
    serial, pooled = _tables(one / "out" / "tiny"), _tables(two / "out" / "tiny")
    assert list(serial["tracking"].movement.unique()) == ["grasp/neutral", "wrist_fe/neutral"]
    for name, table in serial.items():
        pd.testing.assert_frame_equal(table, pooled[name], obj=name)


@pytest.mark.slow  # long end-to-end run; python -m pytest -m slow
def test_failed_solve_in_a_worker_is_one_line(tmp_path, capsys):
    text = TWO + "methods: [sequential, ocp]\nocp: {max_iter: 2}\nexecutor: {workers: 2}\n"
    code, out = _run(tmp_path, text, capsys)
    lines = out.err.strip().splitlines()
    assert code != 0 and len(lines) == 1, out.err
    assert "ocp: 1 of 1 solves failed" in lines[0]
    assert "Maximum_Iterations_Exceeded" in lines[0]


@pytest.mark.slow  # long end-to-end run; python -m pytest -m slow
def test_resume_reuses_finished_cases_and_recomputes_a_torn_one(tmp_path, capsys):
    text = TWO + f"chunk_dir: {tmp_path / 'cases'}\nkeep_chunks: true\n"  # as if interrupted
    code, out = _run(tmp_path, text, capsys)
    assert code == 0, out.err
    folder = tmp_path / "out" / "tiny"
    first = _tables(folder)
    torn = tmp_path / "cases" / "chunk_000001" / "tracking.parquet"
    torn.write_bytes(torn.read_bytes()[:40])  # as a kill mid-write would leave it
    path = tmp_path / "exp.yaml"
    again = ["run", str(path), "--out", str(tmp_path / "out"), "--quiet", "--resume"]
    assert main(again) == 2  # the finished folder is kept without --overwrite
    assert "--overwrite" in capsys.readouterr().err
    assert main([*again, "--overwrite"]) == 0
    sweep = json.loads((folder / "manifest.json").read_text())["sweep"]
    assert sweep["chunks_reused"] == 1 and sweep["chunks_computed"] == 1
    assert sweep["chunks_recomputed"]["1"].startswith("corrupt")
    again = _tables(folder)
    for name, table in first.items():
        pd.testing.assert_frame_equal(table, again[name], obj=name)
