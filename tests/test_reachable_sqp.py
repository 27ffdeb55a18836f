"""The Gauss-Newton SQP on HPIPM (solvers/reachable_sqp.py) against IPOPT on the same
reachable-activation problems, and its derivatives against CasADi's AD of the whole NLP."""

import casadi as ca
import numpy as np
import pytest
from reachable_problems import N_M, assert_reproduced_by_integrator, small_problem

from solvers.reachable import solve_reachable
from solvers.reachable_sqp import (
    FREE_ACTIVATION_BOUNDS,
    objective_scale,
    solve_reachable_sqp,
    transcribe_reachable_ocp,
)


@pytest.mark.parametrize("drift", [False, True])
def test_the_sqp_optimum_equals_ipopts_to_1e_6(drift):
    decl = small_problem(16, drift)
    _, _, _, reference = solve_reachable(decl, {"ipopt": {"tol": 1e-12, "max_iter": 500}})
    assert reference.success, reference.status
    activation, excitation, clipped, result = solve_reachable_sqp(decl, tol=1e-10)
    assert result.success, (result.status, result.iterations)
    assert abs(result.objective - reference.objective) <= 1e-6 * abs(reference.objective)
    assert result.primal_residual < 1e-9
    assert not clipped.any() and np.all((excitation >= 0) & (excitation <= 1))
    assert_reproduced_by_integrator(activation, excitation)


def test_the_kkt_conditions_hold_by_automatic_differentiation_of_the_whole_nlp():
    decl = small_problem(12, True, seed=3)
    _, _, _, result = solve_reachable_sqp(decl, tol=1e-9)
    assert result.success
    prog = transcribe_reachable_ocp(decl)  # scale 1: the unscaled problem
    nlp, args = prog["nlp"], prog["args"]
    lagrangian = nlp["f"] + ca.dot(ca.DM(result.extra["lam_g"]), nlp["g"])
    grad = ca.Function("grad", [nlp["x"], nlp["p"]], [ca.gradient(lagrangian, nlp["x"])])
    stationarity = np.array(grad(result.x, args["p"])).ravel() + result.extra["lam_x"]
    assert np.abs(stationarity).max() < 1e-7
    lam_x, x = result.extra["lam_x"], result.x
    # casadi's sign: lam_x < 0 at an active lower bound, > 0 at an active upper one
    assert np.all(lam_x[x > args["lbx"] + 1e-6] >= -1e-7)
    assert np.all(lam_x[x < args["ubx"] - 1e-6] <= 1e-7)
    lo, hi = FREE_ACTIVATION_BOUNDS  # the boxes added for HPIPM are never active
    width = 2 * N_M + 4
    a = np.concatenate([x, np.zeros(N_M)]).reshape(-1, width)[:, :N_M]
    assert lo < a.min() and a.max() < hi


@pytest.mark.parametrize("drift", [False, True])
def test_assembled_jacobian_and_gauss_newton_hessian_equal_automatic_differentiation(drift):
    decl = small_problem(6, drift, seed=5)
    prog = transcribe_reachable_ocp(decl, scale=3.0)
    nlp, p = prog["nlp"], prog["args"]["p"]
    x = np.random.default_rng(6).uniform(0.1, 0.9, nlp["x"].numel())
    f, grad, g, jac = prog["jac_fg"](x, p)
    ad = ca.Function(
        "ad", [nlp["x"], nlp["p"]],
        [nlp["f"], ca.gradient(nlp["f"], nlp["x"]), nlp["g"], ca.jacobian(nlp["g"], nlp["x"]),
         ca.hessian(nlp["f"], nlp["x"])[0]],
    )  # fmt: skip
    f_ad, grad_ad, g_ad, jac_ad, hess_ad = ad(x, p)
    np.testing.assert_allclose(float(f), float(f_ad), rtol=1e-12)
    np.testing.assert_allclose(np.array(grad), np.array(grad_ad), atol=1e-10)
    np.testing.assert_allclose(np.array(g), np.array(g_ad), atol=1e-12)
    np.testing.assert_allclose(np.array(jac), np.array(jac_ad), atol=1e-10)
    lam = np.random.default_rng(7).normal(size=nlp["g"].numel())
    hess = np.array(prog["hess_lag"](x, p, 0.5, lam))
    np.testing.assert_allclose(hess, 0.5 * np.array(hess_ad), atol=1e-10)  # no constraint term
    np.testing.assert_allclose(hess, hess.T)


def test_the_initial_point_is_feasible_and_the_structure_is_hpipms():
    decl = small_problem(10, True, seed=8)
    prog = transcribe_reachable_ocp(decl)
    nlp, args, s = prog["nlp"], prog["args"], prog["structure"]
    g = ca.Function("g", [nlp["x"], nlp["p"]], [nlp["g"]])(args["x0"], args["p"])
    assert np.abs(np.array(g)).max() < 1e-9
    assert s["N"] == 9 and s["nx"] == [N_M + 4] * 10 and s["nu"] == [N_M] * 9 + [0]
    assert sum(s["nx"]) + sum(s["nu"]) == nlp["x"].numel()
    assert sum(s["nx"][1:]) + sum(s["ng"]) == nlp["g"].numel()


def test_objective_scale_is_the_inverse_node_cost_of_the_guess():
    decl = small_problem(8, False)
    r = decl.activation_guess - decl.residual_targets
    cost = np.sum(r**2) + np.sum((decl.cost.metabolic_diagonal() * decl.activation_guess) ** 2)
    assert objective_scale(decl) == pytest.approx(1.0 / cost, rel=1e-12)


def test_a_failed_solve_reports_its_status_iterations_and_residual():
    decl = small_problem(16, True)
    _, _, _, result = solve_reachable_sqp(decl, max_iter=1)
    assert not result.success
    assert result.status == "Maximum_Iterations_Exceeded"
    assert result.iterations == 1
    assert np.isfinite(result.primal_residual) and result.primal_residual > 1e-9
    assert np.isfinite(result.objective)


def test_sqp_is_for_the_reachable_formulation_only(model, params):
    from pydantic import ValidationError

    from experiments.fields.ocp import OCPOptions
    from ocp.movements import build_movement
    from problems.movement_cme import MovementCMEProblem
    from solvers.dynamic import solve_dynamic

    assert OCPOptions(solver="sqp_hpipm").formulation == "reachable"
    with pytest.raises(ValidationError, match="needs ocp.formulation: reachable"):
        OCPOptions(solver="sqp_hpipm", formulation="shooting")
    problem = MovementCMEProblem.declare(model, params, build_movement(model, "grasp"), 1.0)
    with pytest.raises(ValueError, match="^solver"):
        solve_dynamic(problem, solver="sqp_hpipm", formulation="shooting")


def test_the_solver_comparison_names_bad_runs_and_reference():
    from solvers.movement import OCPOptions
    from solvers.ocp_comparison import compare_ocp_solvers

    with pytest.raises(ValueError, match="^runs: empty"):
        compare_ocp_solvers(None, {})
    with pytest.raises(ValueError, match="^reference: 'tight'; allowed: ipopt"):
        compare_ocp_solvers(None, {"ipopt": OCPOptions()}, "tight")


def test_the_ocp_solvers_experiment_adds_the_tight_ipopt_reference():
    from experiments.kinds.ocp_solvers.config import Config, solver_runs

    config = Config(name="x", kind="ocp_solvers", ocp={"tol": 1e-8})
    runs, reference = solver_runs(config)
    assert (
        list(runs) == ["ipopt", "sqp_hpipm", "ipopt_tol_1e-10"] and reference == "ipopt_tol_1e-10"
    )
    assert runs["sqp_hpipm"].solver == "sqp_hpipm" and runs["ipopt"].tol == 1e-8
    tight = runs[reference]
    assert (tight.solver, tight.tol, tight.fallback_tol) == ("ipopt", 1e-10, None)
    runs, reference = solver_runs(Config(name="x", kind="ocp_solvers", reference_tol=None))
    assert list(runs) == ["ipopt", "sqp_hpipm"] and reference == "ipopt"
