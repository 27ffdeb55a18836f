"""The structure-exploiting interior point of the reachable OCP (solvers/reachable_ipm.py)
against IPOPT on a real movement and on small problems, and its Newton-system solvers
(solvers/reachable_kkt.py) against a dense solve of the same KKT system."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from reachable_problems import DT, SUBSTEPS, assert_reproduced_by_integrator, small_problem

from ocp.muscle import integrate_frame
from problems.dynamic_cme import ReachableCMEProblem
from solvers.reachable import solve_reachable
from solvers.reachable_ipm import ecc_range, solve_reachable_ipm
from solvers.reachable_kkt import BandedKKT, RiccatiKKT, StageKKT, dense_solution
from solvers.reachable_riccati_native import load_native


def _reachable_violation(decl: ReachableCMEProblem, activation: np.ndarray) -> float:
    """max violation of F(a_k, 0) <= a_{k+1} <= F(a_k, 1) and 0 <= a_0 <= upper by the
    forward integrator (ocp.muscle.integrate_frame), independent of the solver's own."""
    a = activation[:-1]
    lo = integrate_frame(a, np.zeros_like(a), decl.frame_dt, decl.substeps)
    hi = integrate_frame(a, np.ones_like(a), decl.frame_dt, decl.substeps)
    below, above = lo - activation[1:], activation[1:] - hi
    box = np.concatenate([-activation[0], activation[0] - decl.upper])
    return float(max(below.max(), above.max(), box.max(), 0.0))


@pytest.fixture(scope="module")
def grasp_20(model, params):
    """grasp's first 20 frames on MyoHand at 1 x K* (drift on) and at "any" (drift off)."""
    from ocp.movements import build_movement
    from ocp.movements.library import Trajectory
    from problems.dynamic_cme import reachable_cme_problem
    from problems.movement_cme import MovementCMEProblem
    from solvers.sequential import solve_sequential

    full = build_movement(model, "grasp")
    part = slice(0, 20)
    traj = Trajectory(
        "grasp", full.time[part], full.q[part], full.qdot[part], full.qddot[part],
        full.moving_dofs,
    )  # fmt: skip
    decls = {}
    for label, stiffness in (("1xK*", 1.0), ("any", None)):
        problem = MovementCMEProblem.declare(model, params, traj, stiffness)
        rows = problem.frame_rows()
        decls[label] = reachable_cme_problem(problem, rows, solve_sequential(problem).activation)
    return decls


@pytest.mark.parametrize("label", ["1xK*", "any"])
def test_the_ipm_reaches_ipopts_optimum_on_grasps_first_20_frames(grasp_20, label):
    decl = grasp_20[label]
    assert (decl.drift is not None) == (label == "1xK*")
    options = {"ipopt": {"max_iter": 1000}}
    _, _, _, loose = solve_reachable(decl, {"ipopt": {**options["ipopt"], "tol": 1e-8}})
    a_ref, _, _, tight = solve_reachable(decl, {"ipopt": {**options["ipopt"], "tol": 1e-10}})
    assert loose.success and tight.success
    activation, excitation, clipped, result = solve_reachable_ipm(decl)
    assert result.success and result.status == "Solve_Succeeded", result.message
    assert result.primal_residual <= 1e-9
    assert _reachable_violation(decl, activation) <= 1e-9
    assert result.objective <= loose.objective or (
        abs(result.objective - tight.objective) <= 1e-6 * tight.objective
    )
    # Activations: the prior makes the cost strongly convex (Hessian >= 2 w_p^2 I), so a
    # point whose cost is df above a minimiser is within sqrt(df / w_p^2) of it; IPOPT's
    # tolerance is absolute, so its point is that far from the IPM's (both feasible).
    gap = abs(tight.objective - result.objective)
    bound = max(2.0 * np.sqrt(gap / decl.prior_weight**2), 1e-6)
    assert np.linalg.norm(activation - a_ref) <= bound
    assert np.abs(activation - a_ref).max() <= 1e-3
    assert not clipped.any() and np.all((excitation >= 0) & (excitation <= 1))


@pytest.mark.parametrize("drift", [False, True])
def test_the_ipm_optimum_equals_ipopts_at_tight_tolerance_on_a_small_problem(drift):
    decl = small_problem(16, drift)
    _, _, _, reference = solve_reachable(decl, {"ipopt": {"tol": 1e-12, "max_iter": 500}})
    assert reference.success
    activation, excitation, clipped, result = solve_reachable_ipm(decl)
    assert result.success, (result.status, result.message)
    assert abs(result.objective - reference.objective) <= 1e-7 * abs(reference.objective)
    assert result.primal_residual <= 1e-9 and _reachable_violation(decl, activation) <= 1e-9
    assert not clipped.any()
    assert_reproduced_by_integrator(activation, excitation)


def test_the_riccati_route_and_the_banded_route_agree_without_drift():
    decl = small_problem(12, False, seed=2)
    _, _, _, banded = solve_reachable_ipm(decl, linear_solver="banded")
    _, _, _, riccati = solve_reachable_ipm(decl, linear_solver="riccati")
    assert banded.success and riccati.success
    assert banded.extra["linear_solver"] == "banded" and riccati.extra["linear_solver"] == "riccati"
    np.testing.assert_allclose(banded.x, riccati.x, atol=1e-8)


def test_a_solve_cut_at_the_iteration_limit_is_a_failure():
    decl = small_problem(16, True)
    _, _, _, result = solve_reachable_ipm(decl, max_iter=2)
    assert not result.success
    assert result.status == "Maximum_Iterations_Exceeded"
    assert result.iterations == 2
    assert np.isfinite(result.objective) and np.isfinite(result.primal_residual)
    assert result.extra["measures"]["dual"] > 1e-6  # it was not converged


def test_bad_linear_solver_names_the_field():
    with pytest.raises(ValueError, match="^linear_solver: 'lu'"):
        solve_reachable_ipm(small_problem(4, False), linear_solver="lu")
    with pytest.raises(ValueError, match="^linear_solver: 'banded' needs the drift model off"):
        solve_reachable_ipm(small_problem(4, True), linear_solver="banded")


def test_the_closed_form_ecc_range_is_the_exact_step():
    a = np.linspace(0.0, 1.0, 11)
    lo, hi, dlo, dhi, ddlo, ddhi = ecc_range(a, DT, SUBSTEPS)
    np.testing.assert_allclose(lo, integrate_frame(a, np.zeros_like(a), DT, SUBSTEPS), atol=1e-15)
    np.testing.assert_allclose(hi, integrate_frame(a, np.ones_like(a), DT, SUBSTEPS), atol=1e-15)
    eps = 1e-6
    inner = a[1:-1]  # the branch switches at a = u
    up, down = ecc_range(inner + eps, DT, SUBSTEPS), ecc_range(inner - eps, DT, SUBSTEPS)
    for value, first in ((0, 2), (1, 3)):  # (F, F') of u = 0, then of u = 1
        fd1 = (up[value] - down[value]) / (2 * eps)
        fd2 = (up[first] - down[first]) / (2 * eps)
        np.testing.assert_allclose((dlo, dhi)[value][1:-1], fd1, rtol=1e-7)
        np.testing.assert_allclose((ddlo, ddhi)[value][1:-1], fd2, rtol=1e-5, atol=1e-8)


def test_the_ipm_route_is_registered_for_the_reachable_formulation_only():
    from pydantic import ValidationError

    from experiments.fields.ocp import OCPOptions as Fields
    from experiments.kinds.ocp_solvers.config import Config
    from solvers.dynamic import REACHABLE_SOLVERS
    from solvers.movement import OCPOptions

    assert "ipm" in REACHABLE_SOLVERS
    assert OCPOptions(solver="ipm").solver_options() == {"ipm": {"max_iter": 300}}
    assert Fields(solver="ipm").formulation == "reachable"
    with pytest.raises(ValidationError, match="'ipm' needs ocp.formulation: reachable"):
        Fields(solver="ipm", formulation="shooting")
    assert Config(name="x", kind="ocp_solvers", solvers=["ipopt", "ipm"]).solvers[-1] == "ipm"


def _random_kkt(data, drift: bool) -> tuple[StageKKT, np.ndarray, np.ndarray]:
    """A KKT system of the structure (K-1): SPD stage blocks (Gram plus diagonal) that
    dominate the diagonal coupling, random diagonal couplings and dense drift Jacobians."""
    m = data.draw(st.integers(1, 5), label="m")
    c = data.draw(st.integers(1, 2), label="c") if drift else 0
    n = data.draw(st.integers(1, 6), label="N")
    seed = data.draw(st.integers(0, 2**31 - 1), label="seed")
    rng = np.random.default_rng(seed)
    nx, t = m + 2 * c, n + 1
    coupling = rng.normal(size=(n, m))
    rank = data.draw(st.integers(0, nx), label="rank")
    g = rng.normal(size=(t, rank, nx))
    hessian = np.einsum("tri,trj->tij", g, g)
    shift = 1.0 + 2.0 * np.abs(coupling).max(initial=0.0)
    hessian += np.eye(nx) * rng.uniform(shift, 2 * shift, size=(t, 1, 1))
    dynamics = rng.normal(scale=0.5, size=(n, 2 * c, nx))
    kkt = StageKKT(hessian, coupling, dynamics, m)
    return kkt, rng.normal(size=(t, nx)), rng.normal(size=(n, 2 * c))


def _close(x: np.ndarray, ref: np.ndarray) -> bool:
    return bool(np.linalg.norm(x - ref) <= 1e-9 * max(np.linalg.norm(ref), 1e-300))


@settings(max_examples=40, deadline=None)
@given(data=st.data(), drift=st.booleans())
def test_the_structured_solves_equal_a_dense_solve_of_the_kkt_system(data, drift):
    kkt, q, e = _random_kkt(data, drift)
    x_ref, lam_ref = dense_solution(kkt, q, e)
    fac = RiccatiKKT.factor(kkt, native=False)
    assert fac is not None  # positive definite by construction
    if load_native() is not None:  # the compiled recursion: the same factorisation
        compiled = RiccatiKKT.factor(kkt, native=True)
        for mine, ref in ((compiled.cost_to_go, fac.cost_to_go),
                          (compiled.transitions, fac.transitions),
                          (np.asarray(compiled.inverses), np.asarray(fac.inverses))):  # fmt: skip
            assert _close(mine, ref)
        x_c, lam_c = compiled.solve(q, e)
        assert _close(x_c, x_ref) and (not drift or _close(lam_c, lam_ref))
        fac.solve(q, e)
        assert _close(compiled.feed, fac.feed)
        if drift:
            assert _close(compiled.rollout(1.0, x_c[0, : kkt.n_muscles], e), x_ref)
    x2, _ = fac.solve(2.0 * q, 2.0 * e)  # two right-hand sides, one factorisation
    assert _close(x2, 2.0 * x_ref)
    x, lam = fac.solve(q, e)
    assert _close(x, x_ref) and (not drift or _close(lam, lam_ref))
    if drift:  # the feedback rollout of the last solve, dynamics linear: the same step
        m = kkt.n_muscles
        step = fac.rollout(1.0, x[0, :m], e)
        assert _close(step, x_ref)
    else:
        xb, _ = BandedKKT.factor(kkt).solve(q, e)
        assert _close(xb, x_ref)


@settings(max_examples=30, deadline=None)
@given(data=st.data(), alpha=st.floats(0.05, 1.0), native=st.booleans())
def test_the_bilinear_rollout_is_the_feedback_law_through_its_dynamics(data, alpha, native):
    """(K-4): the a-rows follow a_{k+1} = -(K_k dx_k + alpha feed_k) with K_k = P_aa^-1 F_k
    of (K-3), recomputed here from the cost-to-go, and the y-rows the bilinear dynamics."""
    if native and load_native() is None:
        return  # no C compiler: the numpy route only
    kkt, q, e = _random_kkt(data, True)
    m, ny, n = kkt.n_muscles, kkt.ny, kkt.n_stages - 1
    c = ny // 2
    rng = np.random.default_rng(data.draw(st.integers(0, 2**31 - 1), label="seed2"))
    outer, s_mat = rng.normal(size=(n, ny, c)), rng.normal(size=(n, c, m))
    offset, first = rng.normal(size=(n, ny)), rng.normal(size=m)
    fac = RiccatiKKT.factor(kkt, native=native)
    x, _ = fac.solve(q, e)
    step = fac.rollout(alpha, first, offset, (outer, s_mat))
    p = fac.cost_to_go
    ref = np.zeros_like(step)
    ref[0, :m] = alpha * first
    for k in range(n):
        f = p[k + 1, :m, m:] @ kkt.dynamics[k]
        f[:, :m] += np.diag(kkt.coupling[k])
        gain = np.linalg.solve(p[k + 1, :m, :m], f)
        da = ref[k, :m]
        ref[k + 1, :m] = -(gain @ ref[k] + alpha * fac.feed[k])
        bil = outer[k] @ ((s_mat[k] @ da) * ref[k, m : m + c])
        ref[k + 1, m:] = kkt.dynamics[k] @ ref[k] + offset[k] + bil
    assert _close(step, ref)
    # the feedforward of the last solve: its own x at alpha = 1 with the linear dynamics
    assert _close(fac.rollout(1.0, x[0, :m], e, (0.0 * outer, s_mat)), x)


def test_the_drift_step_is_its_jacobian_plus_the_bilinear_term():
    """Phi_k(a + da, y + dy) - Phi_k(a, y) = E_k dx + U_k ((S_k da) * ddq) exactly (the
    rollout of the IPM's line search uses this instead of Phi_k)."""
    from solvers.reachable_ipm import ReachableNLP

    nlp = ReachableNLP(small_problem(8, True, seed=3))
    rng = np.random.default_rng(4)
    a, y = rng.uniform(0, 1, size=(nlp.t, nlp.m)), rng.normal(size=(nlp.t, 2 * nlp.nc))
    dx = rng.normal(size=(nlp.t, nlp.nx))
    _, jac = nlp.drift_all(a, y)
    outer, s_mat = nlp.drift_bilinear
    for k in range(nlp.t - 1):
        da, dy = dx[k, : nlp.m], dx[k, nlp.m :]
        change = nlp.drift_step(k, a[k] + da, y[k] + dy) - nlp.drift_step(k, a[k], y[k])
        model = jac[k] @ dx[k] + outer[k] @ ((s_mat[k] @ da) * dy[: nlp.nc])
        np.testing.assert_allclose(change, model, rtol=1e-12, atol=1e-12)


def test_an_indefinite_system_is_reported_not_factorised():
    kkt = StageKKT(-np.eye(2)[None].repeat(3, axis=0), np.zeros((2, 2)), np.zeros((2, 0, 2)), 2)
    assert RiccatiKKT.factor(kkt, native=False) is None and BandedKKT.factor(kkt) is None
    if load_native() is not None:
        assert RiccatiKKT.factor(kkt, native=True) is None
        # positive definite but at the first stage: the compiled loop reports stage 0 too
        h = np.eye(2)[None].repeat(3, axis=0)
        h[0] = -np.eye(2)
        assert RiccatiKKT.factor(StageKKT(h, np.zeros((2, 2)), np.zeros((2, 0, 2)), 2)) is None
