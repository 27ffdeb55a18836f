"""Inverse dynamics, movements, and the muscle-driven forward simulation."""

import mujoco
import numpy as np
import pytest

from ocp.dynamics import MuscleDrivenSimulator, inverse_dynamics
from ocp.movements import Trajectory, build_movement, movement_names


def test_inverse_dynamics_reproduces_the_acceleration(model):
    rng = np.random.default_rng(0)
    m = model.mj_model
    q = model.neutral_posture + 0.1 * model.range_of_motion * rng.random(model.n_dofs)
    qdot, qddot = rng.normal(size=model.n_dofs), rng.normal(size=model.n_dofs)
    tau = inverse_dynamics(model, q, qdot, qddot)[0]
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.qfrc_applied[:] = q, qdot, tau
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
    try:
        mujoco.mj_forward(m, d)
    finally:
        m.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
    np.testing.assert_allclose(d.qacc, qddot, atol=1e-6)


@pytest.mark.parametrize("movement", movement_names())
def test_movement_derivatives_are_consistent(model, movement):
    traj = build_movement(model, movement)
    fd = np.gradient(traj.q, traj.time, axis=0)
    peak = np.abs(traj.qdot).max()
    assert peak > 0
    assert np.abs(fd - traj.qdot)[1:-1].max() < 0.02 * peak
    np.testing.assert_allclose(traj.qdot[[0, -1]], 0.0, atol=1e-12)
    model.check_posture(traj.q)
    lo = model.dof_range[:, 0] + 0.05 * model.range_of_motion - 1e-9
    hi = model.dof_range[:, 1] - 0.05 * model.range_of_motion + 1e-9
    moving = model.dof_index(traj.moving_dofs)
    assert np.all(traj.q[:, moving] >= lo[moving]) and np.all(traj.q[:, moving] <= hi[moving])


def test_a_timestep_that_does_not_divide_the_duration_is_rejected(model):
    from ocp.model import ModelError

    assert len(build_movement(model, "grasp", rate_hz=200).time) == 2 * 150 + 1  # 1.5 s
    with pytest.raises(ModelError, match="rate_hz: the timestep 1/7 s does not divide"):
        build_movement(model, "grasp", rate_hz=7)
    with pytest.raises(ModelError, match="rate_hz: 0.0 is not allowed"):
        build_movement(model, "grasp", rate_hz=0.0)


def test_grasp_spans_90_percent_of_rom(model):
    traj = build_movement(model, "grasp")
    j = model.dof_index(["mcp2_flexion_r"])[0]
    swing = traj.q[:, j].max() - traj.q[:, j].min()
    assert swing == pytest.approx(0.9 * model.range_of_motion[j])
    assert traj.time[-1] == pytest.approx(1.5) and traj.frame_dt == pytest.approx(0.01)


def _rest(model, n_frames=31):
    time = np.arange(n_frames) * 0.01
    q = np.tile(model.neutral_posture, (n_frames, 1))
    zeros = np.zeros_like(q)
    return Trajectory("rest", time, q, zeros, zeros, ())


@pytest.mark.parametrize("mode", ["free", "prescribed"])
def test_activating_a_wrist_flexor_alone_flexes_the_wrist(model, params, mode):
    desired = _rest(model)
    flexion = model.dof_index(["flexion_r"])[0]
    sim = MuscleDrivenSimulator(model, params, mode)
    idle = np.zeros((len(desired.time), model.n_muscles))
    baseline = sim.simulate(idle, desired, np.zeros(model.n_muscles))
    excitation = idle.copy()
    excitation[:, model.muscle_index(["FCR_r"])[0]] = 1.0
    flexed = sim.simulate(excitation, desired, np.zeros(model.n_muscles))
    gain = flexed.q[-1, flexion] - baseline.q[-1, flexion]
    assert gain > 0.05  # rad, over 0.3 s
    assert not flexed.unstable


def test_prescribed_dofs_follow_the_desired_trajectory(model, params):
    traj = build_movement(model, "grasp")
    sim = MuscleDrivenSimulator(model, params, "prescribed")
    out = sim.simulate(np.zeros((len(traj.time), model.n_muscles)), traj, np.zeros(model.n_muscles))
    others = np.setdiff1d(np.arange(model.n_dofs), model.controlled_index)
    np.testing.assert_allclose(out.q[:, others], traj.q[:, others], atol=1e-9)


def test_mass_matrix_maps_accelerations_to_inverse_dynamics_forces(model):
    """At rest, qfrc_inverse(qacc) - qfrc_inverse(0) = M qacc (gravity, damping and
    velocity terms cancel), column by column."""
    from ocp.dynamics import mass_matrix

    rng = np.random.default_rng(2)
    q = model.neutral_posture + 0.2 * model.range_of_motion * (rng.random(model.n_dofs) - 0.5)
    q = np.clip(q, model.dof_range[:, 0], model.dof_range[:, 1])
    mass = mass_matrix(model, q)[0]
    zero = np.zeros(model.n_dofs)
    base = inverse_dynamics(model, q, zero, zero)[0]
    for i in rng.choice(model.n_dofs, 5, replace=False):
        e = np.zeros(model.n_dofs)
        e[i] = 1.0
        column = inverse_dynamics(model, q, zero, e)[0] - base
        np.testing.assert_allclose(mass[:, i], column, atol=1e-10)
    np.testing.assert_allclose(mass, mass.T, atol=1e-12)
    c = model.controlled_index
    np.testing.assert_allclose(mass_matrix(model, q, c)[0], mass[np.ix_(c, c)])


def _random_excitation(model, n_frames, seed=0):
    rng = np.random.default_rng(seed)
    walk = 0.15 + 0.02 * np.cumsum(rng.normal(size=(n_frames, model.n_muscles)), axis=0)
    return np.clip(walk, 0.0, 1.0)


def _grasp_part(model, n_frames=41):
    traj = build_movement(model, "grasp")
    part = slice(0, n_frames)
    return Trajectory(
        "grasp", traj.time[part], traj.q[part], traj.qdot[part], traj.qddot[part], traj.moving_dofs
    )


@pytest.mark.parametrize("mode", ["free", "prescribed"])
def test_real_time_step_with_the_reference_substeps_reproduces_the_reference(model, params, mode):
    from ocp.dynamics import RealTimeSimulator

    desired = _grasp_part(model)
    u = _random_excitation(model, len(desired.time))
    reference = MuscleDrivenSimulator(model, params, mode).simulate(u, desired, u[0])
    substeps = int(round(desired.frame_dt / model.mj_model.opt.timestep))
    fast = RealTimeSimulator(model, params, mode, substeps=substeps, kinematics="exact")
    result = fast.simulate(u, desired, u[0])
    np.testing.assert_allclose(result.q, reference.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(result.qdot, reference.qdot, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.activation, reference.activation, rtol=0, atol=1e-14)
    assert not reference.unstable and not result.unstable


@pytest.mark.parametrize("kinematics", ["exact", "polynomial"])
def test_real_time_step_flexor_flexes_and_stays_close_to_the_reference(
    model, params, kinematics, small_default_set
):
    from ocp.dynamics import RealTimeSimulator

    desired = _rest(model)
    flexion = model.dof_index(["flexion_r"])[0]
    excitation = np.zeros((len(desired.time), model.n_muscles))
    excitation[:, model.muscle_index(["FCR_r"])[0]] = 1.0
    a0 = np.zeros(model.n_muscles)
    fast = RealTimeSimulator(model, params, "free", substeps=1, kinematics=kinematics)
    idle = fast.simulate(np.zeros_like(excitation), desired, a0)
    flexed = fast.simulate(excitation, desired, a0)
    assert flexed.q[-1, flexion] - idle.q[-1, flexion] > 0.05  # rad over 0.3 s, as the reference
    reference = MuscleDrivenSimulator(model, params, "free").simulate(excitation, desired, a0)
    # One 10 ms step instead of five 2 ms steps: close, not equal (a discretisation error).
    assert abs(flexed.q[-1, flexion] - reference.q[-1, flexion]) < 0.1 * abs(
        reference.q[-1, flexion] - desired.q[0, flexion]
    )
    assert not flexed.unstable


def test_real_time_step_results_do_not_depend_on_buffer_reuse(model, params, small_default_set):
    from ocp.dynamics import RealTimeSimulator

    desired = _grasp_part(model, 21)
    u = _random_excitation(model, len(desired.time), seed=1)
    other = _random_excitation(model, len(desired.time), seed=2)
    for kinematics in ("exact", "polynomial"):
        sim = RealTimeSimulator(model, params, kinematics=kinematics)
        first = sim.simulate(u, desired, u[0])
        sim.simulate(other, desired, other[0])  # dirty every preallocated buffer
        again = sim.simulate(u, desired, u[0])
        fresh = RealTimeSimulator(model, params, kinematics=kinematics).simulate(u, desired, u[0])
        np.testing.assert_array_equal(again.q, first.q)
        np.testing.assert_array_equal(fresh.q, first.q)
        assert not np.array_equal(first.q, sim.simulate(other, desired, other[0]).q)


def test_real_time_step_leaves_the_shared_model_and_rejects_bad_options(model, params):
    from ocp.dynamics import RealTimeSimulator

    timestep = model.mj_model.opt.timestep
    sim = RealTimeSimulator(model, params, substeps=1)
    assert model.mj_model.opt.timestep == timestep and sim._m.opt.timestep == pytest.approx(0.01)
    with pytest.raises(ValueError, match="substeps: 0; allowed: an integer >= 1"):
        RealTimeSimulator(model, params, substeps=0)
    with pytest.raises(ValueError, match="kinematics: 'spline'; allowed: exact, polynomial"):
        RealTimeSimulator(model, params, kinematics="spline")
    with pytest.raises(ValueError, match="frame_dt: 0.0; allowed"):
        RealTimeSimulator(model, params, frame_dt=0.0)
    with pytest.raises(ValueError, match="uncontrolled: 'loose'"):
        RealTimeSimulator(model, params, "loose")
    coarse = _rest(model)
    coarse = Trajectory("rest", coarse.time * 1.5, coarse.q, coarse.qdot, coarse.qddot, ())
    with pytest.raises(ValueError, match="is not a multiple of the model timestep"):
        sim.simulate(
            np.zeros((len(coarse.time), model.n_muscles)), coarse, np.zeros(model.n_muscles)
        )


def test_hermite_end_frame_shortcut_is_continuous_with_the_interpolant(model):
    from ocp.dynamics import _hermite

    traj = build_movement(model, "grasp")
    dofs = np.arange(model.n_dofs)
    for k in (0, 40, 80):
        q_end, qdot_end = _hermite(traj, k, 1.0, dofs)
        np.testing.assert_array_equal(q_end, traj.q[k + 1])
        np.testing.assert_array_equal(qdot_end, traj.qdot[k + 1])
        q_near, qdot_near = _hermite(traj, k, 1.0 - 1e-7, dofs)  # the general formula
        np.testing.assert_allclose(q_near, q_end, atol=1e-7)
        np.testing.assert_allclose(qdot_near, qdot_end, atol=1e-4)
        q_start, qdot_start = _hermite(traj, k, 0.0, dofs)
        np.testing.assert_allclose(q_start, traj.q[k], atol=1e-15)
        np.testing.assert_allclose(qdot_start, traj.qdot[k], atol=1e-12)


def test_the_forward_muscle_torque_at_a_moving_state_is_the_inverse_models(
    model, params, kinematics
):
    """One model timestep from a grasp state at peak speed: the torque the simulator applied
    at the cDOFs, recovered by inverse dynamics from its acceleration, is A a + tau_pass of
    the static rows at that posture and velocity (FV of the velocity included). MuJoCo does
    not fill ``actuator_velocity`` while actuation is disabled (3.17: zeros), so a length
    rate read from it drops FV from the forward simulation only."""
    from problems.static_cme import static_rows

    traj = build_movement(model, "grasp")
    k = int(np.argmax(np.abs(traj.qdot).sum(axis=1)))
    q0, v0 = traj.q[k], traj.qdot[k]
    dt = model.mj_model.opt.timestep
    desired = Trajectory(  # others at constant velocity: their qacc is 0 over the step
        "step",
        np.array([0.0, dt]),
        np.stack([q0, q0 + dt * v0]),
        np.stack([v0, v0]),
        np.zeros((2, model.n_dofs)),
        traj.moving_dofs,
    )
    a = np.full(model.n_muscles, 0.3)
    out = MuscleDrivenSimulator(model, params, "prescribed").simulate(
        a[None].repeat(2, 0), desired, a, True
    )
    c = model.controlled_index
    qacc = np.zeros(model.n_dofs)
    qacc[c] = (out.qdot[1, c] - v0[c]) / dt
    implicit_damping = dt * model.mj_model.dof_damping[c] * qacc[c]  # semi-implicit Euler
    applied = inverse_dynamics(model, q0, v0, qacc)[0, c] + implicit_damping
    rows = static_rows(kinematics, params, q0, v0, np.zeros(len(c)), c, model.range_of_motion)
    expected = rows.torque_matrix @ a + rows.passive_torque
    at_rest = static_rows(
        kinematics, params, q0, 0 * v0, np.zeros(len(c)), c, model.range_of_motion
    )
    fv_effect = np.abs((at_rest.torque_matrix - rows.torque_matrix) @ a).max()
    assert fv_effect > 0.05  # N m: FV matters at this state
    np.testing.assert_allclose(applied, expected, rtol=0, atol=1e-6 * np.abs(expected).max())
