"""The ``polynomials`` experiment kind end to end on a few MyoHand muscles."""

from __future__ import annotations

import pandas as pd
import pytest
import yaml
from rebuild_check import assert_timing_declared

from experiments.kinds.polynomials.run import Config
from ocp.polynomials.structure import functional_group

SMALL = {
    "name": "polynomials_small",
    "kind": "polynomials",
    "muscles": ["PT_r", "OP_r", "RI3_r", "PL_r", "RI2_r"],  # RI2_r: a wrap-side jump
    "sampling": {"grid_points": 9},  # AICc underfits 1-DOF muscles on 7 points
    "benchmark_postures": 40,
    "benchmark_repeats": 1,
}


def test_bundled_yaml_validates():
    from pathlib import Path

    path = Path(__file__).parent.parent / "experiments" / "polynomials.yaml"
    cfg = Config.model_validate(yaml.safe_load(path.read_text()))
    assert cfg.modes == ["unconstrained", "constrained", "exact"] and not cfg.full


def test_config_rejects_unknown_fields_and_modes():
    with pytest.raises(ValueError):
        Config.model_validate(SMALL | {"modes": ["fancy"]})
    with pytest.raises(ValueError):
        Config.model_validate(SMALL | {"grid": 9})


def test_functional_groups():
    assert functional_group("FDP3_r") == "finger flexors"
    assert functional_group("EIP_r") == "finger extensors"
    assert functional_group("LU_RB2_r") == "intrinsic hand"
    assert functional_group("OP_r") == "thumb"


def test_small_run_writes_tables(tmp_path, monkeypatch):
    from experiments.core.runner import run_experiment

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    path = tmp_path / "small.yaml"
    path.write_text(yaml.safe_dump(SMALL))
    folder = run_experiment(str(path), out=tmp_path / "results", quiet=True)
    fit = pd.read_parquet(folder / "fit_summary.parquet")
    assert set(fit.method) == {"unconstrained", "constrained", "exact", "cubic_spline"}
    assert set(fit.muscle) == set(SMALL["muscles"])
    poly = fit[fit.method != "cubic_spline"]
    smooth = poly[poly.muscle != "RI2_r"]
    assert (smooth.rmse_length_test_pct < 1.0).all()
    assert (smooth.off_branch_fit == 0).all() and (smooth.off_branch_test == 0).all()
    assert (smooth.rmse_length_test_main_branch_pct == smooth.rmse_length_test_pct).all()
    ri2 = poly[poly.muscle == "RI2_r"]
    assert (ri2.off_branch_fit > 0).all() and (ri2.path_jumps > 0).all()
    assert (ri2.rmse_length_test_main_branch_pct < 0.2 * ri2.rmse_length_test_pct).all()
    bench = pd.read_csv(folder / "benchmark.csv")
    assert "mujoco_mj_fwdPosition" in set(bench.method)
    assert (bench.median_us_per_posture > 0).all()
    compiled = bench[bench.method.str.endswith("_compiled")]
    assert len(compiled) and (compiled.max_abs_diff_vs_numpy < 1e-12).all()
    assert (folder / "structure_pairs.csv").is_file()
    assert "Targets against the seed" in (folder / "report.md").read_text()
    assert_timing_declared(folder)
    # the same config again: only what the tables declared as timing may differ (issue 23.3)
    again = run_experiment(str(path), out=tmp_path / "again", quiet=True)
    from experiments.cli import main

    assert main(["compare", str(folder), str(again)]) == 1  # wall times do differ
    assert main(["compare", str(folder), str(again), "--ignore-timing"]) == 0
    _check_report_rebuild(folder)


def _check_report_rebuild(folder) -> None:
    """``experiments report DIR`` redraws the same figures and writes the same report."""
    from experiments.cli import main

    def body(text: str) -> str:  # the header line carries the wall time
        return text[text.index("\n## ") :]

    original = (folder / "report.md").read_text()
    figures = sorted(p.name for p in folder.glob("*.png"))
    for png in folder.glob("*.png"):
        png.unlink()
    assert main(["report", str(folder)]) == 0
    rebuilt = (folder / "report.md").read_text()
    assert "## Structure analysis" in rebuilt and "K2 = " in rebuilt
    assert body(rebuilt) == body(original)
    assert sorted(p.name for p in folder.glob("*.png")) == figures and len(figures) == 5
    page = (folder / "report.html").read_text()
    assert page.count("data:image/png;base64,") == len(figures)
    assert "report_rebuilt_utc" in (folder / "manifest.json").read_text()
