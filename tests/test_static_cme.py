"""The static CME problem and its QP backends."""

from dataclasses import replace

import numpy as np
import pytest

from problems.static_cme import StaticCMEProblem, max_static_torque, static_rows, torque_rows
from solvers.qp import solve_qp


def _rows(model, params, kinematics, k_star_target=None, seed=0):
    rng = np.random.default_rng(seed)
    c = model.controlled_index
    q = model.neutral_posture + 0.3 * (rng.random(model.n_dofs) - 0.5) * model.range_of_motion
    q = np.clip(q, model.dof_range[:, 0] + 0.02, model.dof_range[:, 1] - 0.02)
    qdot = 0.2 * rng.normal(size=model.n_dofs)
    zero = np.zeros(len(c))
    rows = static_rows(kinematics, params, q, qdot, zero, c, model.range_of_motion, k_star_target)
    return q, qdot, rows


@pytest.mark.parametrize("solver", ["clarabel", "osqp"])
def test_qp_reproduces_a_reachable_torque(model, params, kinematics, solver):
    c = model.controlled_index
    _, moment_arms = kinematics.at(model.neutral_posture)
    scale = max_static_torque(params, moment_arms, c)
    _, _, rows = _rows(model, params, kinematics)
    a_true = np.random.default_rng(3).uniform(0.2, 0.6, model.n_muscles)
    target = rows.torque_matrix @ a_true
    reachable = type(rows)(rows.torque_matrix, target, rows.passive_torque)
    problem = StaticCMEProblem(params, scale)
    problem.set_rows(reachable)
    result = solve_qp(problem, solver)
    assert result.success and result.iterations > 0 and result.solve_seconds > 0
    error = np.abs(rows.torque_matrix @ result.x - target) / scale
    assert error.max() < 1e-5  # well below the seed's 0.15% (1.5e-3)
    assert result.primal_residual < 1e-6


def test_stiffness_rows_match_an_independent_derivative(model, params, kinematics):
    c = model.controlled_index
    q, qdot, rows = _rows(model, params, kinematics, np.zeros(len(c)))
    a = np.random.default_rng(5).uniform(0, 1, model.n_muscles)
    measured = -(rows.stiffness_matrix @ a + rows.passive_stiffness)

    def net_torque(qq):
        lengths, moment_arms = kinematics.at(qq)
        a_mat, tau_pass = torque_rows(params, lengths, moment_arms, qdot, c)
        return a_mat @ a + tau_pass

    h = 1e-5
    for i, dof in enumerate(c):
        step = np.zeros(model.n_dofs)
        step[dof] = h
        exact = -(net_torque(q + step)[i] - net_torque(q - step)[i]) / (2 * h)
        assert measured[i] == pytest.approx(exact, rel=0.05, abs=1e-3)


def test_stiffness_target_is_met_when_reachable(model, params, kinematics):
    from ocp.parameters import k_star

    c = model.controlled_index
    _, moment_arms = kinematics.at(model.neutral_posture)
    target = k_star(model)
    _, _, rows = _rows(model, params, kinematics, target)
    a_true = np.random.default_rng(7).uniform(0.1, 0.5, model.n_muscles)
    reachable = replace(  # targets A a_true and S a_true = -K - dtau_pass/dq
        rows,
        torque_target=rows.torque_matrix @ a_true,
        k_target=-(rows.stiffness_matrix @ a_true) - rows.passive_stiffness,
    )
    problem = StaticCMEProblem(params, max_static_torque(params, moment_arms, c), target)
    problem.set_rows(reachable)
    result = solve_qp(problem)
    assert result.success
    residual = np.abs(rows.stiffness_matrix @ result.x - rows.stiffness_matrix @ a_true)
    assert residual.max() < 1e-3 * target.max()


def test_excluded_muscles_stay_silent(model, params, kinematics):
    c = model.controlled_index
    _, moment_arms = kinematics.at(model.neutral_posture)
    _, _, rows = _rows(model, params, kinematics)
    problem = StaticCMEProblem(params, max_static_torque(params, moment_arms, c))
    problem.exclude_muscles(model.muscle_index(["FCR_r", "FCU_r"]))
    problem.set_rows(type(rows)(rows.torque_matrix, 0.01 * np.ones(len(c)), rows.passive_torque))
    result = solve_qp(problem)
    assert result.success
    assert np.all(result.x[model.muscle_index(["FCR_r", "FCU_r"])] < 1e-7)


def test_unknown_qp_solver_is_a_one_line_error(model, params):
    problem = StaticCMEProblem(params, np.ones(len(model.controlled_dofs)))
    with pytest.raises(ValueError, match="^solver: unknown QP solver 'gurobi'"):
        solve_qp(problem, "gurobi")


def test_polynomial_kinematics_give_the_same_rows_as_mujoco(model, params, kinematics, tmp_path):
    """The ``polynomial`` provider option: rows from a (coarse) exact-mode polynomial set
    agree with MuJoCo's within the fit's accuracy."""
    from ocp.kinematics_source import kinematics_provider
    from ocp.polynomials.cache import cached_polynomial_set
    from ocp.polynomials.sampling import SamplingConfig

    with pytest.raises(ValueError, match="^kinematics: 'spline'"):
        kinematics_provider(model, "spline")
    assert kinematics_provider(model, "exact").evaluate(model.neutral_posture[None])[0].shape == (
        1,
        model.n_muscles,
    )
    coarse = SamplingConfig(
        grid_points=5, min_grid_points=3, max_grid_size=400, n_samples=300, n_test_samples=30
    )
    polynomial = cached_polynomial_set(model, "exact", coarse, 4, 3, cache_dir=tmp_path)
    c = model.controlled_index
    q, qdot, exact_rows = _rows(model, params, kinematics)
    rows = static_rows(polynomial, params, q, qdot, np.zeros(len(c)), c, model.range_of_motion)
    scale = np.abs(exact_rows.torque_matrix).max()
    assert np.abs(rows.torque_matrix - exact_rows.torque_matrix).max() < 0.1 * scale


def test_hard_torque_tracking_meets_a_reachable_torque_and_reports_an_unreachable_one(
    model, params, kinematics
):
    """torque_tracking='equality' (OpenSim Static Optimization's form): exact where the
    torque is reachable, status 'infeasible' (never a silent result) where it is not."""
    c = model.controlled_index
    _, moment_arms = kinematics.at(model.neutral_posture)
    scale = max_static_torque(params, moment_arms, c)
    _, _, rows = _rows(model, params, kinematics)
    a_true = np.random.default_rng(4).uniform(0.2, 0.6, model.n_muscles)
    reachable = type(rows)(rows.torque_matrix, rows.torque_matrix @ a_true, rows.passive_torque)
    problem = StaticCMEProblem(params, scale, torque_tracking="equality")
    problem.set_rows(reachable)
    result = solve_qp(problem)
    assert result.success and result.primal_residual < 1e-7
    assert np.abs(rows.torque_matrix @ result.x - reachable.torque_target).max() < 1e-6
    # 3x the maximum static torque at every cDOF cannot be made by activations in [0, 1]
    unreachable = type(rows)(rows.torque_matrix, 3.0 * scale, rows.passive_torque)
    problem.set_rows(unreachable)
    failed = solve_qp(problem)
    assert not failed.success and "infeasible" in failed.status
    with pytest.raises(ValueError, match="torque_tracking: unknown 'hard'"):
        StaticCMEProblem(params, scale, torque_tracking="hard")
