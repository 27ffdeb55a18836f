"""The static_postures experiment kind end to end, and its config validation."""

import numpy as np
import pandas as pd
import pytest
from rebuild_check import assert_report_rebuilds

from experiments.core.config import ConfigError, validate
from experiments.core.runner import run_experiment


def _config(**overrides):
    from experiments.kinds.static_postures.run import Config

    return validate(Config, {"name": "sp", "kind": "static_postures", **overrides}, "sp.yaml")


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("stiffness_levels", ["any", -1], "stiffness_levels"),
        ("stiffness_levels", ["any", "nan"], "stiffness_levels"),
        ("stiffness_levels", ["any", "stiff"], "stiffness_levels"),
        ("solver", "gurobi", "solver"),
        ("executor", {"kind": "slurm"}, "executor.kind"),
        ("n_postures", 0, "n_postures"),
        ("chunk_sizes", 3, "unknown field 'chunk_sizes'"),
    ],
)
def test_bad_config(field, value, match):
    with pytest.raises(ConfigError, match=match):
        _config(**{field: value})


def test_unknown_dof_in_levels(tmp_path, polynomial_file):
    path = tmp_path / "bad.yaml"
    path.write_text(
        "name: bad\nkind: static_postures\nlevels: {wrist_twist: [0, 0.1, 0.2, 0.3, 0.4]}\n"
        f"polynomial_file: {polynomial_file}\n"
    )
    with pytest.raises(ValueError, match="line 3: field 'levels': unknown DOF 'wrist_twist'"):
        run_experiment(str(path), tmp_path / "out", quiet=True)
    assert not (tmp_path / "out" / "bad").exists()


def test_mujoco_needs_central_differences(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("name: bad\nkind: static_postures\nkinematics: exact\n")
    with pytest.raises(ValueError, match="stiffness_derivative"):
        run_experiment(str(path), tmp_path / "out", quiet=True)


def test_tiny_run_writes_tables_figures_and_report(tmp_path, polynomial_file, monkeypatch):
    import solvers.static_reference

    # two 40-digit certificates of the reference's disagreements (0.4 s each) instead of
    # up to 40; tests/test_static_fast_path.py checks the certificate itself
    monkeypatch.setattr(solvers.static_reference, "CERTIFY_MAX", 2)
    path = tmp_path / "tiny.yaml"
    path.write_text(
        "name: tiny\nkind: static_postures\nn_postures: 60\nchunk_size: 30\n"
        "reference_postures: 3\nderivative_postures: 20\nfigure_sample: 100\n"
        f"executor: {{workers: 1}}\npolynomial_file: {polynomial_file}\n"
        f"chunk_dir: {tmp_path / 'chunks'}\n"
    )
    folder = run_experiment(str(path), tmp_path / "out", quiet=True)
    table = pd.read_parquet(folder / "static_cmes.parquet")
    assert len(table) == 60 * 6
    assert set(table["stiffness"]) == {"any", "0", "0.5", "1", "1.5", "2"}
    summary = pd.read_parquet(folder / "static_summary.parquet")
    assert summary["solutions"].sum() == 360 and "failures" in summary
    assert (summary["torque_error_p99_pct"] < 1.0).all()
    # measured stiffness is -dtau/dq: near K* where the torque allows it (MCP2 at 1 x K*)
    one = table[table["stiffness"] == "1"]
    ratio = (one["k_measured_mcp2_flexion_r"] / one["k_desired_mcp2_flexion_r"]).median()
    assert 0.5 < ratio < 1.5
    ref = pd.read_parquet(folder / "reference_check.parquet")
    assert {"cvxpy+clarabel (tight, unrefined)", "cvxpy+osqp (default)"} <= set(ref["solver"])
    assert ref["certified_fast_optimal"].notna().sum() == 2
    for name in (
        "fig3_3_torque_error",
        "fig3_4_cme_vs_kstar",
        "fig3_5_pronation_coactivation",
        "fig3_6_stiffness",
        "fig3_7_coactivation_stiffness",
    ):
        assert (folder / f"{name}.png").stat().st_size > 1000
    report = (folder / "report.md").read_text()
    assert "Seed vs ours" in report and "supinating group" in report
    meta = pd.read_parquet(folder / "static_meta.parquet")
    assert meta["grid_postures"].tolist() == [5**8] and "ECRL" in meta["supinating_group"][0]

    # the rebuild reads tables only: no model, no sweep, no solver
    import experiments.kinds.static_postures.run as kind

    def refuse(*args, **kwargs):
        raise AssertionError("report() must not recompute")

    for name in ("run", "build_setup", "supinating_group", "cme_regression", "sweep"):
        monkeypatch.setattr(kind, name, refuse)
    pngs = {p.name: p.read_bytes() for p in folder.glob("*.png")}
    assert_report_rebuilds(folder)
    # the seeded figure sample makes every rebuilt figure identical
    assert {p.name: p.read_bytes() for p in folder.glob("*.png")} == pngs


def test_a_sweep_whose_every_qp_failed_exits_3(tmp_path):
    """Issue 23 item 2. ``weights.torque: 1e308`` (the YAML now stops it at 1e6; a library
    caller's CMEWeights does not) makes every objective inf: each row is a failure
    (``non_finite``), and a sweep with no success left crashed in its analysis (KeyError
    'dof', exit 1). ``on_failed_solve: count`` fails (exit 3) only then; ``error`` at the
    first failure."""
    from experiments.core.context import RunContext
    from experiments.kinds.static_postures.run import run
    from solvers.result import NoSolution

    config = _config(
        kinematics="exact",
        stiffness_derivative="central_difference",
        n_postures=6,
        chunk_size=3,
        stiffness_levels=["any", 1],
        reference_postures=0,
        derivative_postures=0,
        figure_sample=100,
        executor={"workers": 1},
        chunk_dir=str(tmp_path / "chunks"),
    )
    weights = config.weights.model_copy(update={"torque": 1e308})
    huge = config.model_copy(update={"weights": weights})
    ctx = RunContext(tmp_path, huge, np.random.default_rng(0), quiet=True)
    with pytest.raises(NoSolution, match=r"every one of the 12 QPs failed \(first: posture \d+"):
        run(huge, ctx)
    table = pd.concat([pd.read_parquet(p) for p in (tmp_path / "chunks").glob("*.parquet")])
    assert not table["success"].any() and (table["status"] == "non_finite").all()
    # one failure among successes: counted by default, fatal with on_failed_solve: error
    from experiments.kinds.static_postures.run import check_failures

    mixed = pd.DataFrame(
        {"posture": [1, 2], "stiffness": ["1", "1"], "success": [True, False],
         "status": ["optimal", "failed"], "objective": [0.5, np.nan]}
    )  # fmt: skip
    check_failures(config, mixed)
    with pytest.raises(NoSolution, match="1 of 2 QPs failed .first: posture 2 stiffness 1"):
        check_failures(config.model_copy(update={"on_failed_solve": "error"}), mixed)


def test_coactivation_of_levels_equals_eq_3_11_per_level(model, kinematics):
    """ocp.measures.coactivation on (N, L, n_muscles) equals it level by level, and the
    per-frame form equals eq. 3-11 written out muscle by muscle."""
    from ocp.measures import coactivation
    from ocp.parameters import SPAN_THRESHOLD_M
    from problems.static_dataset import PostureGrid

    grid = PostureGrid.from_model(model)
    q = grid.postures(grid.subset(30, seed=1))
    _, moments = kinematics.evaluate(q)
    c = model.controlled_index
    a = np.random.default_rng(0).random((30, 3, model.n_muscles))
    got = coactivation(a, moments[:, :, c])
    for lev in range(3):
        np.testing.assert_allclose(got[:, lev], coactivation(a[:, lev], moments, c), rtol=1e-13)
    k, i = 4, 2
    arm = moments[k, :, c[i]]
    neg = a[k, 0][arm < -SPAN_THRESHOLD_M].mean()
    pos = a[k, 0][arm > SPAN_THRESHOLD_M].mean()
    np.testing.assert_allclose(got[k, 0, i], min(neg, pos), rtol=1e-13)


def test_problem_sources():
    from solvers.batch_qp import problem_sources

    src = problem_sources(np.array([-1, 0, -1]), [None, 0.0, 1.0])
    # posture 0: cold, then the previous level; posture 1: "any" and "0" from posture 0
    # (WARM_FROM_POSTURE), "1" from its own previous level; posture 2: like posture 0
    assert src.tolist() == [-1, 0, 1, 0, 1, 4, -1, 6, 7]


def test_regression_line_equals_polyfit():
    from experiments.kinds.static_postures.analysis import _regress

    rng = np.random.default_rng(3)
    x = rng.random(500)
    y = -2.0 * x + 0.3 + 0.05 * rng.standard_normal(500)
    y[7] = np.nan  # dropped, not propagated
    slope, intercept, r = _regress(x, y)
    ok = np.isfinite(y)
    np.testing.assert_allclose([slope, intercept], np.polyfit(x[ok], y[ok], 1), rtol=1e-12)
    np.testing.assert_allclose(r, np.corrcoef(x[ok], y[ok])[0, 1], rtol=1e-12)


def test_full_grid_warm_starts_do_not_depend_on_the_chunking(polynomial_file, tmp_path):
    """On a full grid every posture but 0 is warm-started from its grid neighbour, often
    from another chunk (solved again there): the tables must still be identical."""
    from experiments.kinds.static_postures.config import Config
    from experiments.kinds.static_postures.sweep import sweep

    def run(chunk_size, folder):
        cfg = Config(
            name="t",
            kind="static_postures",
            polynomial_file=polynomial_file,
            n_levels=2,
            full=True,
            chunk_size=chunk_size,
            executor={"workers": 1},
            chunk_dir=str(tmp_path / folder),
        )
        table, _, _ = sweep(cfg)
        keep = [c for c in table.columns if not c.startswith("seconds_")]
        return table[keep].sort_values(["posture", "stiffness"]).reset_index(drop=True)

    whole, parts = run(256, "a"), run(37, "b")
    assert len(whole) == 256 * 6 and whole["success"].all()
    assert whole["iterations"].mean() < 10  # the warm starts are in use
    pd.testing.assert_frame_equal(whole, parts, check_exact=True)
