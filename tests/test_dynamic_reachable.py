"""The reachable-set formulation of dynamic CMEs (problems/dynamic_cme.py, solvers/reachable.py)
checked on small problems with known answers and against CasADi's own derivatives."""

import casadi as ca
import numpy as np
import pytest

from ocp.muscle import integrate_activation, integrate_frame
from problems.dynamic_cme import DriftModel, ReachableCMEProblem, reachable_cme_problem
from problems.reachable_stage import ReachableStage, StageLayout, recover_excitation
from problems.static_cme import CMEWeights, StaticCMECost
from solvers.nlp import solve_nlp
from solvers.reachable import STAGE_ORDER, solve_reachable, transcribe_reachable

DT, SUBSTEPS, N_M = 0.01, 5, 3


def _step() -> ca.Function:
    a, u, h = ca.SX.sym("a", N_M), ca.SX.sym("u", N_M), ca.SX.sym("h")
    return ca.Function("step", [a, u, h], [integrate_activation(a, u, h)])


def _tracking(
    target: np.ndarray, drift: DriftModel | None = None, prior_weight: float = 0.0
) -> ReachableCMEProblem:
    """min sum_k ||a_k - target_k||^2 (+ a vanishing metabolic term, + the prior term)."""
    t = target.shape[0]
    return ReachableCMEProblem(
        residual_matrices=np.repeat(np.eye(N_M)[None], t, axis=0),
        residual_targets=target,
        cost=StaticCMECost(
            np.ones(N_M), np.ones(1), weights=CMEWeights(metabolic=1e-6 * np.sqrt(N_M))
        ),
        upper=np.ones(N_M),
        frame_dt=DT,
        substeps=SUBSTEPS,
        activation_guess=np.full_like(target, 0.5),
        step=_step(),
        drift=drift,
        prior_weight=prior_weight,
    )


def _reachable_target(seed: int, n: int = 25) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    excitation = rng.uniform(0.05, 0.95, (n, N_M))
    a = np.empty((n + 1, N_M))
    a[0] = 0.3
    for k in range(n):
        a[k + 1] = integrate_frame(a[k], excitation[k], DT, SUBSTEPS)
    return a, excitation


def _drift(t: int, seed: int = 0, weight: float = 0.7) -> DriftModel:
    rng = np.random.default_rng(seed)
    nc = 2
    mass = np.array([[2.0, 0.3], [0.3, 1.0]])
    implicit = np.linalg.inv(mass + DT * np.diag([0.5, 0.2]))
    return DriftModel(
        torque_matrix=rng.normal(size=(t, nc, N_M)),
        torque_target=rng.normal(size=(t, nc)),
        stiffness_matrix=rng.normal(size=(t, nc, N_M)),
        passive_stiffness=rng.normal(size=(t, nc)),
        velocity_gain=np.repeat((implicit @ mass)[None], t, axis=0),
        torque_gain=np.repeat((DT * implicit)[None], t, axis=0),
        range_of_motion=np.array([1.5, 2.0]),
        weight=weight,
    )


def test_a_reachable_activation_and_its_excitation_are_recovered():
    target, excitation = _reachable_target(0)
    activation, u, clipped, result = solve_reachable(_tracking(target))
    assert result.success, result.status
    np.testing.assert_allclose(activation, target, atol=1e-5)
    np.testing.assert_allclose(u[:-1], excitation, atol=1e-3)
    assert not clipped.any()


def test_an_unreachable_target_gives_a_reachable_solution_without_clipping():
    target = np.zeros((21, N_M))
    target[10:] = 1.0  # a jump in one frame: no excitation in [0, 1] reaches it
    activation, u, clipped, result = solve_reachable(_tracking(target))
    assert result.success and not clipped.any()
    assert np.all((u >= 0) & (u <= 1))
    a = activation[0]
    for k in range(len(u) - 1):  # the forward integrator reproduces the solution
        a = integrate_frame(a, u[k], DT, SUBSTEPS)
        np.testing.assert_allclose(a, activation[k + 1], atol=1e-6)
    assert activation[10, 0] < 0.7  # rising from 0 takes more than one frame


def _full_derivatives(program, x, p, lam_f, lam_g):
    """Jacobian and Hessian of the NLP by CasADi's AD on the whole expression."""
    jac = ca.Function("j", [program.x, program.p], [ca.jacobian(program.g, program.x)])
    lag = lam_f * program.f + ca.dot(lam_g, program.g)
    hess = ca.Function("h", [program.x, program.p], [ca.hessian(lag, program.x)[0]])
    return np.array(jac(x, p)), np.array(hess(x, p))


@pytest.mark.parametrize("with_drift", [False, True])
def test_stage_assembled_jacobian_and_hessian_equal_automatic_differentiation(with_drift):
    target, _ = _reachable_target(1, n=6)
    decl = _tracking(target, _drift(len(target)) if with_drift else None, prior_weight=0.3)
    program = transcribe_reachable(decl)
    rng = np.random.default_rng(2)
    x = rng.uniform(0.1, 0.9, program.x.numel())
    lam_g = rng.normal(size=program.g.numel())
    g, jac = program.jacobian(x, program.p_value)
    jac_ad, hess_ad = _full_derivatives(program, x, program.p_value, 0.7, lam_g)
    np.testing.assert_allclose(np.array(jac), jac_ad, atol=1e-10)
    g_ad = ca.Function("g", [program.x, program.p], [program.g])(x, program.p_value)
    np.testing.assert_allclose(np.array(g), np.array(g_ad), atol=1e-12)
    hess = np.array(program.hessian(x, program.p_value, 0.7, lam_g))
    np.testing.assert_allclose(hess, np.triu(hess_ad), atol=1e-9)


def test_the_initial_point_is_feasible_including_the_drift_recursion():
    target, _ = _reachable_target(3, n=12)
    decl = _tracking(target, _drift(len(target), seed=4))
    program = transcribe_reachable(decl)
    g = ca.Function("g", [program.x, program.p], [program.g])(program.x0, program.p_value)
    assert np.abs(np.array(g)).max() < 1e-9


def test_drift_constraints_are_the_implicit_euler_recursion():
    """Solve with drift and re-integrate dq from the activations independently."""
    target, _ = _reachable_target(5, n=15)
    drift = _drift(len(target), seed=6, weight=0.5)
    decl = _tracking(target, drift)
    program = transcribe_reachable(decl)
    result = solve_nlp(program, "ipopt")
    assert result.success
    lay = StageLayout(ReachableStage(decl).sizes, STAGE_ORDER)
    stages = result.x.reshape(-1, lay.width)
    a, dq = stages[:, lay["a"]], stages[:, lay["dq"]]
    q, v = np.zeros(2), np.zeros(2)
    mass = np.array([[2.0, 0.3], [0.3, 1.0]])
    damping = np.diag([0.5, 0.2])
    for k in range(len(stages) - 1):
        err = drift.torque_matrix[k] @ a[k] - drift.torque_target[k]
        err = err + (drift.stiffness_matrix[k] @ a[k] + drift.passive_stiffness[k]) * q
        v = np.linalg.solve(mass + DT * damping, mass @ v + DT * err)  # (M + dt D) v+ = M v + dt e
        q = q + DT * v
        np.testing.assert_allclose(dq[k + 1], q, atol=1e-7)


def test_recover_excitation_flags_unreachable_steps():
    a = np.array([[0.0, 0.5, 0.2], [1.0, 0.5, 0.21]])  # 0 -> 1 in one frame is not reachable
    u, clipped = recover_excitation(_tracking(np.zeros((2, N_M))), a)
    assert clipped[0].tolist() == [True, False, False]
    assert u[0, 0] == pytest.approx(1.0, abs=1e-9)


def test_the_prior_term_pulls_a_flat_direction_to_the_guess():
    """One torque row on two muscles, (a0 + a1 - 0.8)^2: flat along (1, -1). With the prior
    w^2 ||a - g||^2 the optimum is g + d (1, 1) with d = (0.8 - g0 - g1) / (2 + w^2), and a
    muscle in no row stays at its guess."""
    t, w = 8, 0.2
    guess = np.tile([0.6, 0.3, 0.25], (t, 1))  # constant, hence reachable
    residual = np.zeros((t, N_M, N_M))
    residual[:, 0, :2] = 1.0
    targets = np.zeros((t, N_M))
    targets[:, 0] = 0.8
    decl = ReachableCMEProblem(
        **{
            **_tracking(targets, prior_weight=w).__dict__,
            "residual_matrices": residual,
            "activation_guess": guess,
        }
    )
    activation, _, clipped, result = solve_reachable(decl)
    assert result.success and not clipped.any()
    d = (0.8 - 0.9) / (2 + w**2)
    np.testing.assert_allclose(activation, np.tile([0.6 + d, 0.3 + d, 0.25], (t, 1)), atol=1e-6)


def test_bad_drift_and_prior_weights_name_the_field(model, params):
    from ocp.movements import build_movement
    from problems.movement_cme import MovementCMEProblem

    problem = MovementCMEProblem.declare(model, params, build_movement(model, "grasp"), 1.0)
    with pytest.raises(ValueError, match="^drift_weight"):
        reachable_cme_problem(problem, [], np.zeros((1, model.n_muscles)), -1.0)
    with pytest.raises(ValueError, match="^prior_weight"):
        reachable_cme_problem(problem, [], np.zeros((1, model.n_muscles)), 1.0, float("nan"))


def test_the_drift_cost_is_left_out_at_any_unless_asked(model, params):
    from ocp.movements import build_movement
    from problems.movement_cme import MovementCMEProblem

    trajectory = build_movement(model, "wrist_fe")
    for level, at_any, has_drift in ((None, False, False), (None, True, True), (1.0, False, True)):
        problem = MovementCMEProblem.declare(model, params, trajectory, level)
        rows = problem.frame_rows()
        guess = np.zeros((len(rows), model.n_muscles))
        decl = reachable_cme_problem(problem, rows, guess, 1.0, drift_at_any=at_any)
        assert (decl.drift is not None) == has_drift, (level, at_any)


def test_bad_formulation_and_solver_pairing_name_the_field(model, params):
    from ocp.movements import build_movement
    from problems.movement_cme import MovementCMEProblem
    from solvers.dynamic import solve_dynamic

    problem = MovementCMEProblem.declare(model, params, build_movement(model, "grasp"), 1.0)
    with pytest.raises(ValueError, match="^formulation"):
        solve_dynamic(problem, formulation="direct")
    with pytest.raises(ValueError, match="^solver"):
        solve_dynamic(problem, solver="fatrop", formulation="reachable")


def test_fatrop_in_a_config_implies_shooting_and_rejects_reachable():
    from pydantic import ValidationError

    from experiments.fields.ocp import OCPOptions

    assert OCPOptions(solver="fatrop").formulation == "shooting"
    assert OCPOptions().formulation == "reachable"
    with pytest.raises(ValidationError, match="needs ocp.formulation: shooting"):
        OCPOptions(solver="fatrop", formulation="reachable")


@pytest.mark.slow
def test_grasp_by_the_reachable_formulation_converges_without_clipping(model, params):
    from ocp.movements import build_movement
    from problems.movement_cme import MovementCMEProblem
    from solvers.dynamic import solve_dynamic
    from solvers.sequential import solve_sequential

    problem = MovementCMEProblem.declare(model, params, build_movement(model, "grasp"), 1.0)
    sequential = solve_sequential(problem)
    for weight in (0.0, 1.0):
        solution = solve_dynamic(problem, warm_start=sequential, drift_weight=weight)
        assert solution.failed_solves == 0 and solution.clipping_fraction == 0.0
        assert np.all((solution.excitation >= 0) & (solution.excitation <= 1))


def test_a_stalled_solve_is_resolved_at_the_fallback_tolerance_and_says_so():
    target = np.zeros((21, N_M))
    target[10:] = 1.0  # 14 iterations at tol 1e-8, 9 at 1e-4
    options = {"ipopt": {"max_iter": 11}}
    _, _, _, plain = solve_reachable(_tracking(target), options)
    assert not plain.success and plain.status == "Maximum_Iterations_Exceeded"
    assert plain.extra["tolerance"] == 1e-8
    activation, _, clipped, result = solve_reachable(_tracking(target), options, 1e-4)
    assert result.success and not clipped.any()
    assert result.extra["tolerance"] == 1e-4
    assert result.message == "Maximum_Iterations_Exceeded at tol 1e-08; re-solved at tol 0.0001"
    assert result.iterations == 11 + 9
    _, _, _, again = solve_reachable(_tracking(target), {"ipopt": {"max_iter": 3}}, 1e-4)
    assert not again.success and again.status == "Maximum_Iterations_Exceeded"
