"""The experiments CLI: a real small run, and bad input that fails with one clear line."""

import json

import pandas as pd
import pytest
from rebuild_check import assert_report_rebuilds

from experiments.cli import main

BASE = """name: tiny
kind: movement_cmes
movements: [grasp]
stiffness: [1]
diagnostics: false
"""


def _run(tmp_path, text, capsys):
    path = tmp_path / "exp.yaml"
    path.write_text(text)
    code = main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    return code, capsys.readouterr()


def test_small_run_writes_a_complete_result_folder(tmp_path, capsys):
    code, out = _run(tmp_path, BASE, capsys)
    assert code == 0, out.err
    folder = tmp_path / "out" / "tiny"
    for name in (
        "cmes",
        "torque_error",
        "tracking",
        "trajectories",
        "stiffness",
        "solves",
        "ocp_stats",
    ):
        assert (folder / f"{name}.parquet").is_file() and (folder / f"{name}.csv").is_file()
    manifest = json.loads((folder / "manifest.json").read_text())
    assert {"git_revision", "versions", "stage_seconds", "started_utc"} <= set(manifest)
    import mujoco

    assert manifest["versions"]["mujoco"] == mujoco.__version__  # the one that ran
    tracking = pd.read_parquet(folder / "tracking.parquet")
    assert list(tracking.columns) == [
        "movement",
        "stiffness",
        "method",
        "dof",
        "controlled",
        "motion",
        "mean_abs_dev_pct_rom",
        "max_abs_dev_pct_rom",
    ]
    assert set(tracking.stiffness) == {"1"} and tracking.controlled.sum() == 8
    motion = dict(zip(tracking.dof, tracking.motion, strict=True))  # grasp moves the fingers
    assert motion["mcp2_flexion_r"] == "dynamic" and motion["pro_sup_r"] == "static"
    assert (folder / "report.md").read_text().startswith("# tiny")
    page = (folder / "report.html").read_text()
    assert "<h1>tiny</h1>" in page and page.count("data:image/png;base64,") >= 2
    assert "stiffness" in (folder / "log.txt").read_text()
    assert "Tracking" in out.out
    assert not [p for p in (tmp_path / "out").iterdir() if p.name.startswith(".")]
    assert_report_rebuilds(folder)  # figures and report from the saved tables alone


BAD = {
    "malformed yaml": ("name: x\nkind: [movement_cmes\n", "malformed YAML at line"),
    "unknown kind": ("name: x\nkind: dance\n", "unknown experiment kind 'dance'"),
    "unknown key": (BASE + "stifness: [1]\n", "unknown field 'stifness'; did you mean 'stiffness'"),
    "unknown model": (BASE + "model: myohand_q\n", "field 'model': unknown model 'myohand_q'"),
    "unknown dof": (BASE + "controlled_dofs: [wrist]\n", "'controlled_dofs': unknown dof 'wrist'"),
    "empty dof list": (BASE + "controlled_dofs: []\n", "field 'controlled_dofs'"),
    "unknown muscle": (
        BASE + "exclude_muscles: [FCX_r]\n",
        "field 'exclude_muscles': unknown muscle 'FCX_r'",
    ),
    "unknown solver": (BASE + "solver: gurobi\n", "field 'solver'"),
    "negative stiffness": (BASE.replace("[1]", "[-1]"), "field 'stiffness.0"),
    "wrong type": (BASE + "seed: abc\n", "field 'seed'"),
    "unknown movement": (
        BASE.replace("grasp", "juggle"),
        "field 'movements': unknown movement 'juggle'",
    ),
}

#: solves that fail: exit 3, one line (``on_failed_solve: error``, the default)
FAILED = {
    "failed solve": (  # hard torque rows: no refinement, so one OSQP iteration fails
        BASE + "solver: osqp\ntorque_tracking: equality\nsolver_options: {max_iter: 1}\n",
        "frames failed: solver 'osqp' returned status 'user_limit'",
    ),
    "infeasible qp": (
        BASE + "torque_tracking: equality\n",
        "frames failed: solver 'clarabel' returned status 'infeasible'",
    ),
    "ipopt failure": (BASE + "methods: [ocp]\nocp: {max_iter: 2}\n", "ocp: 1 of 1 solves failed"),
    # every solve counted and failed, nothing left to report: still a failed solve, not input
    "all counted": (
        BASE + "methods: [ocp]\nocp: {max_iter: 2, fallback_tol: null}\non_failed_solve: count\n",
        "methods: no case could be simulated, every solve failed",
    ),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_exits_with_one_line_naming_the_field(tmp_path, capsys, case):
    text, expected = BAD[case]
    code, out = _run(tmp_path, text, capsys)
    assert code == 2
    lines = out.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert expected in lines[0]
    out_dir = tmp_path / "out"
    assert not out_dir.exists() or not any(out_dir.iterdir())


@pytest.mark.parametrize("case", list(FAILED))
def test_a_failed_solve_exits_3_with_one_line(tmp_path, capsys, case):
    text, expected = FAILED[case]
    code, out = _run(tmp_path, text, capsys)
    assert code == 3, out.err
    lines = out.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert expected in lines[0]
    out_dir = tmp_path / "out"
    assert not out_dir.exists() or not any(out_dir.iterdir())


@pytest.mark.slow  # end to end; moved out of the default run (< 4 min on 2 cores)
def test_a_failed_qp_solve_is_counted_with_on_failed_solve_count(tmp_path, capsys):
    """The same infeasible frames as ``FAILED["infeasible qp"]``: exit 0, and the failures
    are in the tables (``solves.success``, ``ocp_stats.status``)."""
    code, out = _run(tmp_path, FAILED["infeasible qp"][0] + "on_failed_solve: count\n", capsys)
    assert code == 0, out.err
    folder = tmp_path / "out" / "tiny"
    solves = pd.read_parquet(folder / "solves.parquet")
    failed = int((~solves.success).sum())
    assert 0 < failed < len(solves)
    assert set(solves.status[~solves.success]) == {"infeasible"}
    stats = pd.read_parquet(folder / "ocp_stats.parquet")
    assert stats.status.iloc[0] == f"{len(solves) - failed} optimal"


def test_unwritable_output_directory(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("not a folder")
    path = tmp_path / "exp.yaml"
    path.write_text(BASE)
    assert main(["run", str(path), "--out", str(target / "sub")]) == 2
    assert "--out" in capsys.readouterr().err


def test_list_shows_bundled_experiments(capsys):
    assert main(["list"]) == 0
    assert "grasp.yaml" in capsys.readouterr().out


def test_posture_outside_range_is_rejected(model, params):
    from ocp.model import ModelError
    from ocp.movements import build_movement
    from problems.movement_cme import MovementCMEProblem

    traj = build_movement(model, "grasp")
    traj.q[10, model.dof_index(["mcp2_flexion_r"])[0]] = 3.0
    with pytest.raises(ModelError, match="desired.q: DOF 'mcp2_flexion_r'"):
        MovementCMEProblem.declare(model, params, traj, 1.0)
    traj.q[10, 0] = float("nan")
    with pytest.raises(ValueError, match="desired.q: contains NaN"):
        MovementCMEProblem.declare(model, params, traj, 1.0)


@pytest.mark.slow  # long end-to-end run; python -m pytest -m slow
def test_failed_ocp_is_counted_not_used(tmp_path, capsys):
    text = BASE + "methods: [sequential, ocp]\nocp: {max_iter: 2}\non_failed_solve: count\n"
    code, out = _run(tmp_path, text, capsys)
    assert code == 0, out.err
    folder = tmp_path / "out" / "tiny"
    stats = pd.read_parquet(folder / "ocp_stats.parquet")
    ocp = stats[stats.method == "ocp"].iloc[0]
    assert not ocp.success and ocp.status == "Maximum_Iterations_Exceeded"
    assert set(pd.read_parquet(folder / "tracking.parquet").method) == {"sequential"}
    assert_report_rebuilds(folder)  # the failed case is listed from ocp_stats alone
    assert (
        "- grasp/neutral 1 ocp: Maximum_Iterations_Exceeded" in (folder / "report.md").read_text()
    )


@pytest.mark.slow  # long end-to-end run; python -m pytest -m slow
def test_two_movements_report_rebuilds_and_keeps_the_first_in_detail(tmp_path, capsys):
    """The traces, heatmap and torque errors of the report draw from the first movement's
    per-frame tables: they are written even when detail_movements names another one."""
    text = BASE.replace("[grasp]", "[grasp, thumb_pinch]") + "detail_movements: [thumb_pinch]\n"
    code, out = _run(tmp_path, text, capsys)
    assert code == 0, out.err
    folder = tmp_path / "out" / "tiny"
    for name in ("cmes", "torque_error", "trajectories"):
        movements = set(pd.read_parquet(folder / f"{name}.parquet").movement)
        assert movements == {"grasp/neutral", "thumb_pinch/neutral"}, name
    assert "Mean over the cDOFs per movement" in out.out
    assert_report_rebuilds(folder)


@pytest.mark.parametrize("name", ["grasp.yaml", "grasp_ocp.yaml", "movements.yaml"])
def test_validate_and_set_work_on_bundled_files(name, capsys):
    assert main(["validate", name, "--set", "seed=7", "--set", "ocp.solver=fatrop"]) == 0
    assert "valid movement_cmes" in capsys.readouterr().out


def test_every_bundled_file_validates_with_an_override(capsys):
    from experiments.core.experiment_files import bundled_experiments, load_config

    files = bundled_experiments()
    assert len(files) >= 7
    for path in files:
        assert main(["validate", path.name, "--set", "seed=11"]) == 0, path.name
        assert load_config(path, ["seed=11"]).seed == 11
        assert main(["validate", path.name, "--set", "no_such_field=1"]) == 2, path.name
    assert "unknown field 'no_such_field'" in capsys.readouterr().err


def test_set_overrides_a_field_and_bad_overrides_name_it(tmp_path, capsys):
    from experiments.core.experiment_files import load_config, resolve_experiment

    config = load_config(resolve_experiment("grasp.yaml"), ["stiffness=[0.5]", "ocp.max_iter=9"])
    assert config.stiffness == [0.5] and config.ocp.max_iter == 9
    assert main(["validate", "grasp.yaml", "--set", "weights.stifness=1"]) == 2
    err = capsys.readouterr().err
    assert "unknown field 'weights.stifness'; did you mean 'stiffness'" in err
    assert main(["validate", "grasp.yaml", "--set", "stiffness"]) == 2
    assert "expected path.to.key=value" in capsys.readouterr().err


def test_schema_lists_documented_fields(capsys):
    assert main(["schema", "movement_cmes"]) == 0
    out = capsys.readouterr().out
    assert "ocp.solver: one of: auto, ipopt, fatrop, sqp_hpipm, ipm = auto" in out
    assert main(["schema", "dance"]) == 2


def test_compare_reports_identical_and_differing_tables(tmp_path, capsys):
    for name, value in (("a", 1.0), ("b", 1.0), ("c", 2.5)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "manifest.json").write_text("{}")  # a result folder
        (tmp_path / name / "config.yaml").write_text("name: x\n")
        pd.DataFrame({"x": [value, 2.0]}).to_parquet(tmp_path / name / "t.parquet")
    assert main(["compare", str(tmp_path / "a"), str(tmp_path / "b")]) == 0
    assert main(["compare", str(tmp_path / "a"), str(tmp_path / "c")]) == 1
    assert main(["compare", str(tmp_path / "a"), str(tmp_path / "c"), "--ignore", "t"]) == 0
    assert "1.5" in capsys.readouterr().out
    assert main(["compare", str(tmp_path / "a"), str(tmp_path / "missing")]) == 2


def test_errors_give_the_file_line_and_field_path(tmp_path, capsys):
    path = tmp_path / "exp.yaml"
    path.write_text("name: t\nkind: movement_cmes\nocp:\n  solver: ipopt\n  max_iter: abc\n")
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}, line 5: field 'ocp.max_iter'" in err
    path.write_text("name: t\nkind: movement_cmes\nstiffness:\n  - 1\n  - -2\n")
    assert main(["validate", str(path)]) == 2
    assert f"{path}, line 5: field 'stiffness.1'" in capsys.readouterr().err


@pytest.mark.slow  # long end-to-end run; python -m pytest -m slow
def test_diagnosis_starts_from_the_run_as_configured(tmp_path, capsys):
    code, out = _run(tmp_path, BASE.replace("diagnostics: false", "diagnostics: true"), capsys)
    assert code == 0, out.err
    folder = tmp_path / "out" / "tiny"
    diagnostics = pd.read_parquet(folder / "diagnostics.parquet")
    assert len(diagnostics) == 7  # as configured + 6 variants, one level
    configured = diagnostics[diagnostics.variant == "as configured"].iloc[0]
    tracking = pd.read_parquet(folder / "tracking.parquet")
    main_run = tracking[tracking.controlled & (tracking.method == "sequential")]
    assert configured.stiffness == "1"
    assert configured.mean_abs_dev_pct_rom == pytest.approx(main_run.mean_abs_dev_pct_rom.mean())


def test_debug_and_quiet_work_before_and_after_the_subcommand_and_version_exists(capsys):
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out.startswith("experiments ")
    for argv in (
        ["--debug", "validate", "no_such_file.yaml"],
        ["validate", "no_such_file.yaml", "--debug"],
    ):
        assert main(argv) == 2
        assert "Traceback" in capsys.readouterr().err  # --debug took effect either way
    assert main(["validate", "no_such_file.yaml"]) == 2
    assert "Traceback" not in capsys.readouterr().err
    assert main(["list", "--quiet"]) == 0
