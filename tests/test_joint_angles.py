"""Joint-angle files (``ocp/movements/joint_angles.py``): the smoothing spline's derivatives against
an analytic signal (with and without noise) and its gain law, the inDegrees round trip,
column mapping, time windows, held DOFs, and the round trip bundled movement -> .mot ->
trajectory -> tracking."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ocp.movements import build_movement
from ocp.movements.entries import build_movements, movement_entry_keys, parse_movement_entry
from ocp.movements.joint_angles import (
    JointAngleFile,
    movement_from_file,
    read_joint_angles,
    smooth_derivatives,
    smoothing_lambda,
    write_joint_angles,
)

TIME = np.arange(0, 401) / 100  # 4 s at 100 Hz
INNER = (TIME > 0.5) & (TIME < 3.5)  # a natural spline pulls f'' to 0 at the two ends


def _sine(f_hz, phase=0.0):
    w = 2 * math.pi * f_hz
    return (
        np.sin(w * TIME + phase),
        w * np.cos(w * TIME + phase),
        -(w**2) * np.sin(w * TIME + phase),
    )


@settings(max_examples=25, deadline=None)
@given(
    f_hz=st.floats(0.2, 2.0),
    cutoff=st.floats(3.0, 8.0),
    phase=st.floats(0, 2 * math.pi),
    amplitude=st.floats(0.05, 2.0),
)
def test_smoothing_spline_follows_the_butterworth_gain_law(f_hz, cutoff, phase, amplitude):
    """Inside the record a sinusoid comes out scaled by the gain 1 / (1 + (f/f_c)^4), and
    so does its velocity: error = (1 - gain) x amplitude (to 2% of that + 1e-5); the
    acceleration's error is at most that plus the cubic's discretisation (w h)^2 / 6."""
    q, qdot, qddot = (amplitude * s for s in _sine(f_hz, phase))
    # 3 / f_c from the ends the natural spline's end condition (f'' = 0) has decayed to
    # exp(-2 pi 3 / sqrt(2)) ~ 2e-6 of its size
    inner = (TIME >= 3 / cutoff) & (TIME <= TIME[-1] - 3 / cutoff)
    fit = smooth_derivatives(TIME, q, TIME[inner], cutoff)
    loss = 1 - 1 / (1 + (f_hz / cutoff) ** 4)
    w = 2 * math.pi * f_hz
    errors = [
        np.abs(got - want[inner]).max() / (amplitude * scale)
        for got, want, scale in zip(fit, (q, qdot, qddot), (1, w, w**2), strict=True)
    ]
    for error in errors[:2]:
        assert abs(error - loss) <= 0.02 * loss + 1e-5, (errors, loss)
    discretisation = (w * 0.01) ** 2 / 6  # a cubic's f'' is linear between samples h apart
    assert errors[2] <= 1.02 * loss + discretisation + 1e-5, (errors, loss)


@pytest.mark.parametrize("cutoff", [2.0, 4.0, 6.0])
def test_gain_is_one_half_at_the_cut_off(cutoff):
    q, _, _ = _sine(cutoff)
    fit, _, _ = smooth_derivatives(TIME, q, TIME[INNER], cutoff)
    assert np.abs(fit).max() == pytest.approx(0.5, abs=0.01)
    assert smoothing_lambda(cutoff, 0.01) == pytest.approx(1 / (0.01 * (2 * math.pi * cutoff) ** 4))


def test_noisy_angles_give_smooth_derivatives():
    """0.5 deg of white noise on a 1 Hz movement: the spline's velocity and acceleration
    are 5 and 10 times closer to the truth than central differences of the samples."""
    q, qdot, qddot = _sine(1.0)
    noisy = q + np.random.default_rng(0).normal(0, math.radians(0.5), q.size)
    fit_q, fit_qdot, fit_qddot = smooth_derivatives(TIME, noisy, TIME[INNER])

    def rms(x):
        return float(np.sqrt(np.mean(x**2)))

    diff1 = np.gradient(noisy, TIME)
    diff2 = np.gradient(diff1, TIME)
    assert rms(fit_q - q[INNER]) < 0.5 * math.radians(0.5)
    assert rms(fit_qdot - qdot[INNER]) < 0.2 * rms(diff1[INNER] - qdot[INNER])
    assert rms(fit_qddot - qddot[INNER]) < 0.1 * rms(diff2[INNER] - qddot[INNER])
    assert rms(fit_qdot - qdot[INNER]) < 0.02 * 2 * math.pi  # 2% of the peak velocity


@settings(
    max_examples=10, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(fractions=st.lists(st.floats(0, 1), min_size=6, max_size=6))
def test_in_degrees_round_trip(model, tmp_path, fractions):
    """The same posture written in degrees and in radians reads back as the same radians
    (hinge DOFs; the file's own inDegrees line decides)."""
    lo, hi = model.dof_range[:, 0], model.dof_range[:, 1]
    q = np.array([lo + f * (hi - lo) for f in fractions])
    time = np.arange(6) * 0.1
    for degrees in (True, False):
        path = write_joint_angles(tmp_path / f"q{degrees}.mot", model, time, q, in_degrees=degrees)
        assert f"inDegrees={'yes' if degrees else 'no'}" in path.read_text()
        angles = read_joint_angles(path, model)
        assert angles.in_degrees is degrees and angles.dofs == tuple(model.dof_names)
        np.testing.assert_allclose(angles.values, q, rtol=0, atol=1e-12)
    csv = write_joint_angles(tmp_path / "q.csv", model, time, q, in_degrees=True)
    np.testing.assert_allclose(read_joint_angles(csv, model, in_degrees=True).values, q, atol=1e-12)


def test_csv_columns_are_mapped_and_left_out(model, tmp_path):
    path = tmp_path / "angles.csv"
    rows = ["time,wrist,junk"] + [f"{k / 10},{0.1 * k},{k}" for k in range(8)]
    path.write_text("\n".join(rows) + "\n")
    angles = read_joint_angles(path, model, columns={"wrist": "flexion_r", "junk": None})
    assert angles.dofs == ("flexion_r",) and angles.columns == ("wrist",)
    np.testing.assert_allclose(angles.values[:, 0], 0.1 * np.arange(8))


def test_opensim4_state_paths_name_coordinates(model, tmp_path):
    path = tmp_path / "states.sto"
    header = "states\nversion=1\ninDegrees=no\nendheader\ntime\t/jointset/wrist/flexion_r/value\n"
    path.write_text(header + "".join(f"{k / 10}\t{0.01 * k}\n" for k in range(6)))
    assert read_joint_angles(path, model).dofs == ("flexion_r",)


def test_windows_give_several_movements_held_and_neutral_dofs(model, tmp_path):
    """One file, two windows: each a movement starting at time 0 at the frame rate; the
    column that does not move is held at its first-frame value, DOFs without a column at
    neutral; the default cDOFs are the moving columns."""
    time = np.arange(0, 41) / 10  # 4 s at 10 Hz
    flexion = 0.6 * np.sin(math.pi * time / 2) ** 2  # out in [0, 2], back... and again
    deviation = np.full_like(time, 0.1)
    q = np.column_stack([flexion, deviation])
    path = write_joint_angles(tmp_path / "trial.mot", model, time, q, ["flexion_r", "deviation_r"])
    entry = JointAngleFile(file=str(path), windows={"flex": (0, 1), "ext": (1, 2)}, rate_hz=50)
    trajectories = entry.trajectories(model)
    assert list(trajectories) == ["trial/flex", "trial/ext"] == entry.keys()
    flex = trajectories["trial/flex"]
    assert flex.time[0] == 0 and flex.frame_dt == pytest.approx(0.02) and len(flex.time) == 51
    assert flex.moving_dofs == ("flexion_r",)
    j, d = model.dof_names.index("flexion_r"), model.dof_names.index("deviation_r")
    np.testing.assert_allclose(flex.q[:, d], 0.1, atol=1e-9)
    assert np.all(flex.qdot[:, d] == 0) and np.all(flex.qddot[:, d] == 0)
    others = [i for i in range(model.n_dofs) if i not in (j, d)]
    np.testing.assert_array_equal(
        flex.q[:, others], np.tile(model.neutral_posture[others], (51, 1))
    )
    np.testing.assert_allclose(flex.q[-1, j], trajectories["trial/ext"].q[0, j], atol=1e-12)
    np.testing.assert_allclose(flex.q[:, j], 0.6 * np.sin(math.pi * flex.time / 2) ** 2, atol=2e-3)


def test_entries_parse_and_key(model, tmp_path):
    assert parse_movement_entry("a/b.MOT") == {"file": "a/b.MOT"}
    assert parse_movement_entry("grasp") == "grasp"
    entries = ["grasp", JointAngleFile(file="x.mot", windows={"a": (0, 1)}), "wrist_fe/pronated"]
    assert movement_entry_keys(entries) == ["grasp/neutral", "x/a", "wrist_fe/pronated"]
    with pytest.raises(ValueError, match="movement 'x' is given twice"):
        movement_entry_keys([JointAngleFile(file="x.mot"), JointAngleFile(file="d/x.csv")])
    with pytest.raises(ValueError, match="allowed: a path ending in .mot, .sto or .csv"):
        JointAngleFile(file="x.txt")
    with pytest.raises(ValueError, match="end > start"):
        JointAngleFile(file="x.mot", windows={"a": (1, 1)})


@pytest.mark.parametrize("movement", ["wrist_fe", "grasp"])
def test_file_round_trip_gives_the_library_trajectory(model, tmp_path, movement):
    """A library movement written as .mot at 100 Hz and read back at 20 Hz matches the
    library's 20 Hz trajectory: q within 0.5% of ROM, qdot within 6% of its peak (measured
    0.21% / 4.6% on wrist_fe, 0.33% / 2.0% on grasp: the 6 Hz smoothing rounds the jerk
    steps where minimum-jerk segments meet)."""
    reference = build_movement(model, movement)
    path = write_joint_angles(tmp_path / f"{movement}.mot", model, reference.time, reference.q)
    library = build_movement(model, movement, rate_hz=20)
    entry = JointAngleFile(**parse_movement_entry(str(path)), rate_hz=20)
    from_file = build_movements(model, [entry])[movement]
    assert from_file.moving_dofs == library.moving_dofs
    np.testing.assert_allclose(from_file.time, library.time, atol=1e-12)
    rom = model.range_of_motion
    assert (np.abs(from_file.q - library.q) / rom).max() < 0.5e-2
    peak = np.abs(library.qdot).max()
    assert np.abs(from_file.qdot - library.qdot).max() < 0.06 * peak


def test_file_route_tracks_like_the_bundled_route(model, params, tmp_path):
    """The CMEs (sequential method, 1 x K*) of wrist_fe from a .mot track like those of the
    bundled movement: every cDOF's mean deviation within 0.25% of ROM (measured: 0.11)."""
    from problems import MovementCMEProblem
    from solvers import forward_check, solve_movement

    reference = build_movement(model, "wrist_fe")
    path = write_joint_angles(tmp_path / "wrist_fe.mot", model, reference.time, reference.q)
    deviations = []
    for desired in (
        build_movement(model, "wrist_fe", rate_hz=20),
        movement_from_file(model, path, rate_hz=20),
    ):
        problem = MovementCMEProblem.declare(model, params, desired, stiffness=1.0)
        solution = solve_movement(problem, method="sequential")
        deviations.append(forward_check(problem, solution).mean_deviation())
    library, from_file = deviations
    assert (library - from_file).abs().max() < 0.25, (library - from_file).abs()
    assert from_file.mean() < 5
