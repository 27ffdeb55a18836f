"""A tiny ``.mot`` written by the test runs end to end through ``experiments run``
(issue 14 item 5): one elbow flexion on myoelbow, 0 to 90 deg and back in 2 s, written at
10 frames/s, run at the library's 100 frames/s by the sequential method at 1 x K* (the K*
rule of ocp/parameters.py); the default cDOF is the file's moving column and it tracks
within 5% of ROM. A second file past the joint limit is clipped with a logged warning."""

import math

import numpy as np
import pandas as pd
import pytest

from experiments.cli import main
from ocp.model import load_model
from ocp.movements import minimum_jerk
from ocp.movements.joint_angles import write_joint_angles

ELBOW = ("myoelbow", "r_elbow_flex", 90.0)  # issue 14 item 5
HAND = ("myohand_r", "flexion_r", 30.0)


def _flexion_mot(path, model, dof, peak_deg, rate_hz=10, overshoot=0.0):
    """``dof`` 0 -> ``peak_deg`` -> 0 in 2 s (minimum jerk each way, at rest at both
    ends), ``overshoot`` rad past the upper limit at the peak when asked."""
    time = np.arange(0, 2 * rate_hz + 1) / rate_hz
    angle = math.radians(peak_deg) * minimum_jerk(np.where(time <= 1, time, 2 - time))[0]
    j = model.dof_names.index(dof)
    if overshoot:
        angle = angle * (model.dof_range[j, 1] + overshoot) / angle.max()
    return write_joint_angles(path, model, time, angle[:, None], [dof])


def test_tiny_mot_runs_end_to_end(tmp_path, capsys):
    model_name, dof, peak_deg = ELBOW
    model = load_model(model_name)
    _flexion_mot(tmp_path / "flexion.mot", model, dof, peak_deg)
    _flexion_mot(tmp_path / "over.mot", model, dof, peak_deg, overshoot=0.02)
    (tmp_path / "exp.yaml").write_text(
        f"name: tiny\nkind: movement_cmes\nmodel: {model_name}\n"
        "movements: [flexion.mot,\n"
        "  {file: over.mot, out_of_range: clip, rate_hz: 20}]\n"
        "stiffness: [1]\ndiagnostics: false\n"
    )
    code = main(["run", "exp.yaml", "--out", "out", "--quiet"])
    assert code == 0, capsys.readouterr().err
    folder = tmp_path / "out" / "tiny"
    tracking = pd.read_parquet(folder / "tracking.parquet")
    assert list(tracking.movement.unique()) == ["flexion", "over"]
    assert set(tracking.dof) == {dof} and tracking.controlled.all()
    assert (tracking.motion == "dynamic").all()
    flexion = tracking[tracking.movement == "flexion"]
    assert flexion.mean_abs_dev_pct_rom.max() < 5, tracking  # measured 4.62
    trajectories = pd.read_parquet(folder / "trajectories.parquet")
    first = trajectories[(trajectories.movement == "flexion") & (trajectories.dof == dof)]
    assert len(first) == 201  # 2 s at the library's 100 frames/s
    assert abs(math.degrees(first.q_desired.max()) - peak_deg) < 0.5
    log = (folder / "log.txt").read_text()
    assert f"over.mot: column '{dof}'" in log and "clipped into it" in log


@pytest.mark.slow  # end to end; moved out of the default run (< 4 min on 2 cores)
def test_cases_mix_library_and_file_movements_with_their_own_cdofs(tmp_path):
    """A library movement keeps the model's cDOFs, a file movement gets its moving
    column; the fingerprint follows the file's contents, not only its name."""
    from experiments.core.experiment_files import load_config
    from experiments.kinds.movement_cmes.run import MovementCaseTask

    model_name, dof, peak_deg = HAND
    model = load_model(model_name)
    path = _flexion_mot(tmp_path / "flexion.mot", model, dof, peak_deg)
    (tmp_path / "exp.yaml").write_text(
        "name: mix\nkind: movement_cmes\nmovements: [grasp, flexion.mot]\nstiffness: [1]\n"
    )
    config = load_config(tmp_path / "exp.yaml")
    task = MovementCaseTask(config)
    task.setup()
    assert [key for key, _ in task.cases()] == ["grasp/neutral", "flexion"]
    assert task.state.models["grasp/neutral"].controlled_dofs == model.controlled_dofs
    assert task.state.models["flexion"].controlled_dofs == [dof]
    assert task.state.models["flexion"].mj_model is task.state.model.mj_model
    assert task.detail() == {"grasp/neutral"}
    before = config.fingerprint()
    assert before == config.fingerprint()
    path.write_text(path.read_text().replace("inDegrees=yes", "inDegrees=no"))
    assert config.fingerprint() != before


EMG = """name: emg_file
kind: emg_control
movements: [grasp, {file: flexion.mot, rate_hz: 20}]
trace_movement: flexion
subject: {repetitions: 3}
test_repetitions: [3]
selection: {drop_worst_movements: 0, drop_worst_repetitions: 0}
sweep: {enabled: false}
timing: {decoder_frames: 100, repeats: 1}
"""


def test_emg_control_takes_file_movements(tmp_path):
    """emg_control validates a file entry and a file movement as trace_movement, and
    rejects a trace_movement that is neither a file key nor a library movement."""
    from experiments.core.config import ConfigError
    from experiments.core.experiment_files import load_config

    (tmp_path / "emg.yaml").write_text(EMG)
    config = load_config(tmp_path / "emg.yaml")
    assert config.trace_key() == "flexion"
    (tmp_path / "emg.yaml").write_text(EMG.replace("trace_movement: flexion", "trace_movement: x"))
    with pytest.raises(ConfigError, match="field 'trace_movement': unknown movement 'x'"):
        load_config(tmp_path / "emg.yaml")


@pytest.mark.slow  # an emg_control run; python -m pytest -m slow
def test_emg_control_runs_a_file_movement(tmp_path, capsys):
    model_name, dof, peak_deg = HAND
    _flexion_mot(tmp_path / "flexion.mot", load_model(model_name), dof, peak_deg)
    (tmp_path / "emg.yaml").write_text(EMG)
    assert main(["run", "emg.yaml", "--out", "out", "--quiet"]) == 0, capsys.readouterr().err
    tracking = pd.read_csv(tmp_path / "out" / "emg_file" / "emg_tracking.csv")
    assert set(tracking.movement) == {"grasp/neutral", "flexion"}
    flexion = tracking[tracking.movement == "flexion"]
    assert set(flexion[flexion.dof_kind == "dynamic"].dof) == {dof}
