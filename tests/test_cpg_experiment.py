"""Experiment kinds ``cpg_fit`` and ``cpg_analysis``: config validation, tiny end-to-end runs."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from pydantic import ValidationError
from rebuild_check import assert_report_rebuilds

from experiments.core.experiment_files import bundled_experiments, load_config
from experiments.core.runner import run_experiment
from experiments.kinds.cpg_analysis import run as cpg_analysis
from experiments.kinds.cpg_fit import run as cpg_fit
from ocp.cpg.precision import speedups


def test_configs_reject_unknown_fields_and_analyses():
    with pytest.raises(ValidationError):
        cpg_fit.Config(name="x", kind="cpg_fit", nlp_start=3)
    with pytest.raises(ValidationError):
        cpg_fit.Config(name="x", kind="cpg_fit", phase_inputs=2)
    with pytest.raises(ValidationError):
        cpg_analysis.Config(name="x", kind="cpg_analysis", analyses=["hopping"])
    with pytest.raises(ValidationError):
        cpg_analysis.Config(name="x", kind="cpg_analysis", nlp_starts=3)  # a fit field
    assert "precision" in cpg_analysis.Config(name="x", kind="cpg_analysis").analyses


def test_bundled_cpg_files_validate():
    names = {p.name: p for p in bundled_experiments()}
    assert "cpg.yaml" not in names
    assert load_config(names["cpg_fit.yaml"]).kind == "cpg_fit"
    assert load_config(names["cpg_analysis.yaml"]).kind == "cpg_analysis"


def test_tiny_fit_run_writes_both_routes_and_targets(tmp_path):
    cfg = tmp_path / "tiny_fit.yaml"
    cfg.write_text(
        "name: tiny_fit\nkind: cpg_fit\nseed: 1\nnlp_starts: 2\nphase_inputs: 6\n"
        "outtakes: false\nscipy: {n_seeds: 1, n_brute: 2, niter: 0, local_maxiter: 2}\n"
    )
    folder = run_experiment(str(cfg), out=tmp_path / "out", quiet=True)
    report = (folder / "report.md").read_text()
    assert "Fit: CasADi NLP" in report and "Targets" in report
    runs = pd.read_csv(folder / "fit_runs.csv")
    nlp = runs[runs.route == "nlp_ipopt"]
    assert len(nlp) == 2 and nlp.valid.any()
    assert set(runs.method) >= {"IPOPT", "COBYLA", "L-BFGS-B", "Powell", "TNC"}
    # the route comparison is a declared target, measured from fit_runs: recompute it here
    assert not (folder / "fit_targets.csv").exists()  # no Markdown stored in a table
    targets = pd.read_csv(folder / "seed_targets.csv").set_index("target")
    ok = nlp[nlp.valid & nlp.stable]
    ratio = ok.validated_jc.min() / runs[runs.route == "scipy"].validated_jc.min()
    assert targets.loc["nlp_vs_scipy_jc", "measured"] == pytest.approx(ratio, rel=1e-12)
    assert targets.loc["nlp_vs_scipy_jc", "status"] == ("met" if ratio <= 1 else "missed")
    timing = pd.read_csv(folder / "seed_targets_timing.csv").set_index("target")
    wall = pd.read_csv(folder / "fit_wall.csv").set_index("route").wall_seconds
    assert timing.loc["nlp_vs_scipy_wall", "measured"] == pytest.approx(
        wall["nlp_ipopt"] / wall["scipy"], rel=1e-12
    )
    stats = pd.read_csv(folder / "fit_phase_statistics.csv")
    assert {"table1", "nlp_ipopt", "scipy"} <= set(stats.parameters)
    # each fitted-R^2 verdict follows from the run's own phase statistics
    r2 = stats.set_index("parameters").loc["nlp_ipopt"]
    nlp_rows = targets[targets.case == "NLP optimum"]
    for phase in ("swing", "stance"):
        row = nlp_rows.loc[f"r2_{phase}"]
        assert row.measured == pytest.approx(r2[f"r2_{phase}"], abs=1e-9)
        assert row.status == ("met" if r2[f"r2_{phase}"] >= 0.999 else "missed")
    assert_report_rebuilds(folder)


def test_tiny_analysis_run_writes_every_analysis_and_rebuilds_its_report(tmp_path):
    cfg = tmp_path / "tiny_an.yaml"
    cfg.write_text(
        "name: tiny_an\nkind: cpg_analysis\nseed: 1\n"
        "velocity_inputs: 4\nprecision_sets: 1\nthroughput_sets: 200\nreference_digits: 25\n"
        "sensitivity_sets: 200\nsensitivity_periodic_sets: 20\nasym_grid: 3\n"
    )
    folder = run_experiment(str(cfg), out=tmp_path / "out", quiet=True)
    report = (folder / "report.md").read_text()
    assert "velocity hypothesis" in report and "Speed-up of the analytic" in report
    speed = pd.read_csv(folder / "precision_speedup.csv")
    assert {"seed_1ms_hermite", "equal_error"} <= set(speed.comparison)
    summ = pd.read_csv(folder / "precision_summary.csv")
    ana = summ[summ.variant == "analytic"].rms_error_s
    assert (ana < 1e-13).all()  # the analytic solution is exact to rounding
    gait = pd.read_csv(folder / "gait_seed.csv")
    assert len(gait) == 4 and (gait.speed > 0).all()
    sets = pd.read_csv(folder / "precision_sets.csv")
    assert list(sets.kept) == [1, 1]  # skipped: test_precision_study_counts_the_sets_it_skips
    hist = pd.read_parquet(folder / "sensitivity_histogram.parquet")
    for _, h in hist.groupby("perturbation"):  # a density: integrates to one
        assert ((h.bin_right - h.bin_left) * h.density).sum() == pytest.approx(1.0)
    assert_report_rebuilds(folder)


def _summary_row(variant, method, knob, interp, err, cpu):
    return {
        "family": "f",
        "variant": variant,
        "method": method,
        "knob": knob,
        "interpolation": interp,
        "rms_error_s": err,
        "cpu_ms": cpu,
        "x_analytic_cpu": cpu,
    }


def test_speedup_picks_cheapest_rk4_at_equal_error_else_its_most_precise():
    rows = [_summary_row("analytic", "analytic", np.nan, "", 1e-15, 1.0)]
    for dt, err_h, err_l in ((1e-2, 1e-10, 1e-5), (1e-3, 5e-16, 1e-7), (1e-4, 2e-16, 1e-9)):
        cpu = 1e-2 / dt
        rows.append(_summary_row(f"rk4_hermite_{dt:g}", "rk4", dt, "hermite", err_h, cpu))
        rows.append(_summary_row(f"rk4_linear_{dt:g}", "rk4", dt, "linear", err_l, cpu))
    speed = speedups(pd.DataFrame(rows)).set_index("comparison")
    # Hermite reaches 1e-15 first at 1 ms (cheaper than 0.1 ms)
    assert speed.loc["equal_error", "rk4_variant"] == "rk4_hermite_0.001"
    assert speed.loc["equal_error", "speedup"] == pytest.approx(10.0)
    assert bool(speed.loc["equal_error", "rk4_reaches_analytic_error"])
    # linear never gets there: its most precise step, flagged
    assert speed.loc["equal_error_linear", "rk4_variant"] == "rk4_linear_0.0001"
    assert not bool(speed.loc["equal_error_linear", "rk4_reaches_analytic_error"])
    assert speed.loc["seed_1ms_linear", "rk4_variant"] == "rk4_linear_0.001"
    # the cheapest variant within 1e-9 s is the coarse Hermite one
    assert speed.loc["target_1e-09", "rk4_variant"] == "rk4_hermite_0.01"


def test_precision_study_counts_the_sets_it_skips():
    """``skipped`` is the number of candidates drawn before the kept ones that have no
    reference first cycle: recounted here on the same draws, independently."""
    from ocp.cpg.cost import BOUNDS
    from ocp.cpg.oscillator import PARAM_NAMES, CPGParams
    from ocp.cpg.precision import precision_study
    from ocp.cpg.reference import reference_first_cycle

    seed, u, digits = CPGParams.from_seed_table(), 1.0, 20
    study = precision_study(seed, u, 1, np.random.default_rng(3), digits)
    rng = np.random.default_rng(3)  # the study's draws, in its order
    z = seed.to_vector()
    lo = np.array([BOUNDS[n][0] for n in PARAM_NAMES])
    hi = np.array([BOUNDS[n][1] for n in PARAM_NAMES])
    families = {
        "near_optimum_1pct": z * (1.0 + 0.01 * rng.standard_normal((4, 11))),
        "feasible_range": rng.uniform(lo, hi, (20, 11)),
    }
    expected = {}
    for family, rows in families.items():
        expected[family] = 0
        for row in rows:
            try:
                reference_first_cycle(CPGParams.from_vector(row), u, digits)
                break
            except ValueError:
                expected[family] += 1
    counts = study.sets.set_index("family")
    assert counts.skipped.to_dict() == expected and counts.kept.to_dict() == dict.fromkeys(
        expected, 1
    )
    assert sum(expected.values()) > 0  # the draws do skip some sets: the count is exercised
