"""Experiment kind ``emg_control``: config validation and a tiny end-to-end run."""

from __future__ import annotations

import pandas as pd
import pytest
from rebuild_check import assert_report_rebuilds

from experiments.core.config import ConfigError
from experiments.core.runner import run_experiment

TINY = """name: tiny_emg
kind: emg_control
movements: [grasp/neutral, thumb_opposition/neutral]
subject: {repetitions: 4, dropout_probability: DROPOUT}
processing: {nan_policy: POLICY}
test_repetitions: [4]
selection: {drop_worst_movements: 1, drop_worst_repetitions: 1}
sweep: {movements: [grasp/neutral], levels: {motor_noise: [0.0, 0.5], crosstalk: [0.3]}}
timing: {decoder_frames: 200, repeats: 1}
"""


def _write(tmp_path, dropout=0.0, policy="interpolate"):
    path = tmp_path / "tiny.yaml"
    text = TINY.replace("DROPOUT", str(dropout)).replace("POLICY", policy)
    path.write_text(text)
    return path


def test_the_kind_uses_the_library_solve_movement():
    """emg_control solves its movements by ``solvers.solve_movement`` (as movement_cmes
    does), with no copy of its own under the same name."""
    import experiments.kinds.emg_control.run as emg_control
    import solvers

    assert not hasattr(emg_control, "solve_movement") or (
        emg_control.solve_movement is solvers.solve_movement
    )


def test_tiny_run_writes_tables_and_a_synthetic_report(tmp_path, small_default_set):
    folder = run_experiment(str(_write(tmp_path, 0.25, "reject")), tmp_path / "out", quiet=True)
    report = (folder / "report.md").read_text()
    assert "synthetic" in report.lower()
    tracking = pd.read_csv(folder / "emg_tracking.csv")
    test = tracking[(tracking.selection == "seed") & (tracking.split == "test")]
    for label, seed, kind in (("static", 9.77, "static"), ("dynamic", 18.99, "dynamic")):
        ours = test[test.dof_kind == kind].deviation_pct_rom.median()  # from the table
        row = f"| {label} DOFs, median deviation (% ROM) | {seed:g} | {ours:.2f} |"
        assert row in report, (row, report)  # the report prints the table's own median
    assert {"movement", "repetition", "dof", "dof_kind", "deviation_pct_rom", "selection"} <= set(
        tracking.columns
    )
    assert set(tracking.dof_kind) == {"static", "dynamic"}
    assert set(tracking.selection) == {"none", "seed"} and set(tracking.split) == {"train", "test"}
    grasp = tracking[(tracking.movement == "grasp/neutral") & (tracking.selection == "none")]
    assert set(grasp[grasp.dof_kind == "static"].dof) == {"pro_sup_r", "flexion_r"}
    assert tracking.deviation_pct_rom.notna().all() and (tracking.deviation_pct_rom >= 0).all()
    nan = pd.read_csv(folder / "nan_segments.csv")
    assert len(nan) > 0 and set(nan.outcome) == {"rejected"}
    rejected = set(zip(nan.movement, nan.repetition, strict=True))
    seen = set(zip(tracking.movement, tracking.repetition, strict=True))
    assert not rejected & seen  # rejected repetitions are listed, never decoded
    selection = pd.read_csv(folder / "selection.csv")
    assert (selection.dropped == "movement").sum() == 1
    assert set(tracking[tracking.selection == "seed"].movement) == {
        k
        for k in ("grasp/neutral", "thumb_opposition/neutral")
        if k not in set(selection.movement[selection.dropped == "movement"])
    }
    timing = pd.read_csv(folder / "loop_timing.csv")
    assert timing.component.iloc[-1] == "loop = decoder + forward step"
    assert (timing.ms_per_frame_median > 0).all()
    sweep = pd.read_csv(folder / "noise_sweep.csv")
    assert list(sweep.parameter) == ["motor_noise", "motor_noise", "crosstalk"]
    floor = pd.read_csv(folder / "decoder_floor.csv")
    assert list(floor.case)[:2] == ["CMEs (no decoding)", "CMEs through their PCA"]
    assert floor.reconstruction_mean_pct.iloc[0] == 0.0
    example = pd.read_csv(folder / "emg_example.csv")
    assert set(example.data) == {"synthetic"} and example.shape[1] == 18
    processed = pd.read_parquet(folder / "emg_example_processed.parquet")
    assert list(processed.columns) == list(example.columns)
    assert processed.time.diff().dropna().to_numpy() == pytest.approx(0.01)  # 100 Hz
    trace = pd.read_parquet(folder / "trace_kinematics.parquet")
    assert set(trace.movement) == {"grasp/neutral"} and trace.repetition.nunique() == 1
    assert set(trace.dof) == set(tracking.dof)
    excitation = pd.read_parquet(folder / "trace_excitation.parquet")
    reconstruction = pd.read_parquet(folder / "emg_reconstruction.parquet")
    assert list(dict.fromkeys(excitation.muscle)) == list(dict.fromkeys(reconstruction.muscle))
    for figure in ("fig3_10a_trace", "fig3_10bc_deviation_histograms", "noise_sweep"):
        assert (folder / f"{figure}.png").is_file()
    assert_report_rebuilds(folder)


def test_bad_configs(tmp_path):
    with pytest.raises(ConfigError, match=r"field .test_repetitions.: \[9\] exceed"):
        run_experiment(
            str(_write(tmp_path)), tmp_path, quiet=True, overrides=["test_repetitions=[9]"]
        )
    with pytest.raises(ConfigError, match="processing.nan_policy"):
        run_experiment(str(_write(tmp_path, policy="drop")), tmp_path, quiet=True)
    with pytest.raises(
        ConfigError, match="field 'sweep.levels': unknown subject parameters \\['noise'\\]"
    ):
        run_experiment(
            str(_write(tmp_path)), tmp_path, quiet=True, overrides=["sweep.levels={noise: [1.0]}"]
        )
    with pytest.raises(ValueError, match="trace_movement"):
        run_experiment(
            str(_write(tmp_path)),
            tmp_path,
            quiet=True,
            overrides=["trace_movement=wrist_fe/neutral"],
        )


@pytest.mark.slow  # long end-to-end run; python -m pytest -m slow
def test_recorded_csv_input_reproduces_the_synthetic_run(tmp_path, model):
    """The real-EMG path: the synthetic recordings written as CSV and read back through
    ``recordings`` give the same decoding and tracking (to the CSV's 9 digits)."""
    from ocp.emg.decoding import MovementCase, synthetic_recordings
    from ocp.emg.processing import read_recording_set, write_recording_set
    from ocp.emg.synthetic import SubjectConfig, VirtualSubject
    from ocp.movements import build_movement

    base = (
        "name: rec\nkind: emg_control\nmovements: [grasp/neutral]\nsubject: {repetitions: 3}\n"
        "test_repetitions: [3]\nselection: {enabled: false}\nsweep: {enabled: false}\n"
        "timing: {decoder_frames: 10, repeats: 1}\n"
    )
    (tmp_path / "syn.yaml").write_text(base)
    synthetic = run_experiment(str(tmp_path / "syn.yaml"), tmp_path / "a", quiet=True)
    cmes = pd.read_parquet(synthetic / "emg_reconstruction.parquet")
    assert len(cmes) > 0
    # regenerate the same recordings (same seed, same CMEs) and write them as CSV
    from experiments.kinds.emg_control.config import Config
    from ocp.kinematics_source import kinematics_provider
    from ocp.parameters import load_muscle_parameters
    from problems.movement_cme import MovementCMEProblem
    from problems.static_cme import CMEWeights
    from solvers import SequentialOptions, forward_check, solve_movement  # as the kind does

    config = Config(name="rec", kind="emg_control", movements=["grasp/neutral"])
    desired = build_movement(model, "grasp", "neutral")
    params = load_muscle_parameters(model)
    kin = kinematics_provider(model, "exact")
    weights = CMEWeights(**config.weights.model_dump())
    problem = MovementCMEProblem.declare(
        model, params, desired, 1.0, weights, config.uncontrolled_dofs, kin
    )
    options = SequentialOptions(qp_solver=config.solver)
    solution = solve_movement(problem, "sequential", sequential=options)
    sim = forward_check(problem, solution).simulation
    case = MovementCase("grasp/neutral", desired, solution.excitation, sim.q)
    subject = VirtualSubject.create(SubjectConfig(repetitions=3), model.muscle_names)
    raws = {(k, r): rec for k, r, rec in synthetic_recordings(subject, {case.key: case})}
    write_recording_set(tmp_path / "csv", raws, subject.mapping, "SYNTHETIC, for the test")
    assert set(read_recording_set(tmp_path / "csv", ["grasp/neutral"])) == set(raws)
    (tmp_path / "rec.yaml").write_text(base + f"recordings: {tmp_path / 'csv'}\n")
    recorded = run_experiment(str(tmp_path / "rec.yaml"), tmp_path / "b", quiet=True)
    assert "Recorded EMG from" in (recorded / "report.md").read_text()
    a = pd.read_csv(synthetic / "emg_tracking.csv")
    b = pd.read_csv(recorded / "emg_tracking.csv")
    assert list(a.dof) == list(b.dof)
    assert b.deviation_pct_rom.to_numpy() == pytest.approx(a.deviation_pct_rom.to_numpy(), rel=1e-3)
    with pytest.raises(ValueError, match="has no mapping.csv"):
        read_recording_set(tmp_path, ["grasp/neutral"])
