"""The fast batch QP path (solvers/batch_qp.py) against the CVXPY reference (StaticCMEProblem)."""

import numpy as np
import pytest

from ocp.dynamics import inverse_dynamics
from ocp.parameters import k_star
from problems.static_cme import (
    StaticCMECost,
    StaticCMEProblem,
    StaticRows,
    max_static_torque,
    static_rows,
)
from problems.static_dataset import PostureGrid
from solvers.batch_qp import (
    check_batch_solver,
    level_problems,
    reference_options,
    solve_box_lsq_batch,
    solve_static_levels,
)
from solvers.box_lsq_native import load_native
from solvers.qp import solve_qp

needs_compiler = pytest.mark.skipif(load_native() is None, reason="no C compiler")


@pytest.fixture(scope="module")
def batch(model, params, kinematics):
    """Seed rows (central differences, exact MuJoCo kinematics) of 8 random grid postures."""
    grid = PostureGrid.from_model(model)
    q = grid.postures(grid.subset(8, seed=11))
    c, zero = model.controlled_index, np.zeros_like(q)
    tau = inverse_dynamics(model, q, zero, zero)[:, c]
    ks = k_star(model)
    rows = [
        static_rows(kinematics, params, q[k], zero[k], tau[k], c, model.range_of_motion, ks)
        for k in range(len(q))
    ]
    scale = max_static_torque(params, kinematics.at(model.neutral_posture)[1], c)
    return rows, scale, ks


def _batch(rows: list[StaticRows]) -> StaticRows:
    """The per-posture rows of the fixture as one batch (their K* target shared)."""
    get = lambda name: np.array([getattr(r, name) for r in rows])  # noqa: E731
    names = ("torque_matrix", "torque_target", "passive_torque")
    names += ("stiffness_matrix", "passive_stiffness")
    return StaticRows(*(get(n) for n in names), k_target=rows[0].k_target)


def _stack(rows, scale, ks, params, stiffness, multiple=1.0):
    """C, d of the batch at "any" or (stiffness) at ``multiple`` x K*."""
    cost = StaticCMECost.declare(params, scale, ks)
    return level_problems(_batch(rows), cost, multiple if stiffness else None)


def test_stacked_rows_equal_the_cvxpy_parameters(batch, params):
    rows, scale, ks = batch
    matrix, target = _stack(rows, scale, ks, params, True)
    prob = StaticCMEProblem(params, scale, ks)
    prob.set_rows(rows[0])
    alpha = prob.alpha  # the CVXPY problem is the same cost scaled by alpha
    np.testing.assert_allclose(alpha * matrix[0, :8], prob.torque_matrix.value, rtol=1e-14)
    np.testing.assert_allclose(alpha * matrix[0, -8:], prob.stiffness_matrix.value, rtol=1e-14)
    np.testing.assert_allclose(alpha * target[0, -8:], prob.stiffness_target.value, rtol=1e-14)
    a = np.random.default_rng(0).random(params.f_max.size)
    prob.activation.value = a
    np.testing.assert_allclose(
        alpha**2 * np.sum((matrix[0] @ a - target[0]) ** 2), prob.problem.objective.value
    )


@pytest.mark.parametrize("solver", ["native", "daqp"])
@pytest.mark.parametrize("stiffness", [False, True])
def test_fast_path_equals_reference(batch, params, stiffness, solver):
    """Same objective (1e-6 rel), active set and activations (1e-5) as CVXPY + Clarabel.

    The reference scales every weight by alpha (the minimizer is unchanged) and runs at
    tight tolerances (``reference_options``); problems it does not report optimal are
    not compared, and at least 3 of 4 must be.
    """
    rows, scale, ks = batch
    matrix, target = _stack(rows, scale, ks, params, stiffness)
    if solver == "daqp":
        pytest.importorskip("daqp")
    if solver == "native" and load_native() is None:
        pytest.skip("no C compiler")
    fast = solve_box_lsq_batch(matrix, target, solver=solver)
    assert fast.success.all()
    options = reference_options(stiffness)
    prob = StaticCMEProblem(params, scale, ks if stiffness else None)
    compared = 0
    for k, r in enumerate(rows):
        prob.set_rows(r)
        ref = solve_qp(prob, "clarabel", options, refine=False)
        if ref.status != "optimal":
            continue
        compared += 1
        obj = np.sum((matrix[k] @ ref.x - target[k]) ** 2)
        assert abs(obj - fast.objective[k]) <= 1e-6 * fast.objective[k]
        assert fast.objective[k] <= obj * (1 + 1e-9)  # never worse than the reference
        for bound in (0.0, 1.0):
            np.testing.assert_array_equal(
                np.abs(ref.x - bound) <= 1e-6, np.abs(fast.x[k] - bound) <= 1e-6
            )
        np.testing.assert_allclose(fast.x[k], ref.x, rtol=0, atol=1e-5)
    assert 4 * compared >= 3 * len(rows)


@needs_compiler
def test_backends_agree(batch, params):
    rows, scale, ks = batch
    matrix, target = _stack(rows, scale, ks, params, True)
    a = solve_box_lsq_batch(matrix, target, solver="bvls")
    b = solve_box_lsq_batch(matrix, target, solver="native")
    np.testing.assert_allclose(a.objective, b.objective, rtol=1e-9)
    np.testing.assert_allclose(a.x, b.x, atol=1e-6)
    assert np.all(a.x >= 0) and np.all(a.x <= 1)
    assert np.all(a.kkt_residual <= 1.0) and np.all(b.kkt_residual <= 1.0)


@needs_compiler
def test_native_warm_start_reaches_the_same_optimum(batch, params):
    rows, scale, ks = batch
    any_m, any_t = _stack(rows, scale, ks, params, False)
    k_m, k_t = _stack(rows, scale, ks, params, True)
    first = solve_box_lsq_batch(any_m, any_t, solver="native")
    cold = solve_box_lsq_batch(k_m, k_t, solver="native")
    warm = solve_box_lsq_batch(k_m, k_t, solver="native", state=first.state)
    np.testing.assert_allclose(warm.x, cold.x, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(warm.state, cold.state)


def test_result_does_not_depend_on_the_batch(batch, params):
    rows, scale, ks = batch
    matrix, target = _stack(rows, scale, ks, params, True)
    whole = solve_box_lsq_batch(matrix, target)
    parts = [solve_box_lsq_batch(matrix[k : k + 3], target[k : k + 3]) for k in range(0, 8, 3)]
    np.testing.assert_array_equal(whole.x, np.concatenate([p.x for p in parts]))


def test_bad_input():
    with pytest.raises(ValueError, match="solver: unknown batch solver 'gurobi'"):
        check_batch_solver("gurobi")
    m = np.ones((2, 3, 2))
    t = np.zeros((2, 3))
    t[1, 1] = np.nan
    with pytest.raises(ValueError, match="target: contains NaN"):
        solve_box_lsq_batch(m, t)
    with pytest.raises(ValueError, match="matrix: expected"):
        solve_box_lsq_batch(m, np.zeros((2, 2)))


MULTIPLES = [None, 0.0, 0.5, 1.0, 1.5, 2.0]


def _levels(rows, scale, ks, params, solver, source=None):
    cost = StaticCMECost.declare(params, scale, ks)
    return solve_static_levels(_batch(rows), cost, MULTIPLES, source, solver)


def _stacked(rows, scale, ks, params, multiple):
    return _stack(rows, scale, ks, params, multiple is not None, multiple)


@needs_compiler
def test_levels_equal_the_stacked_problems(batch, params):
    """One native call for 8 postures x 6 levels, warm-started along levels and postures,
    gives the optimum of each stacked problem solved cold, and its objective."""
    rows, scale, ks = batch
    n_lev = len(MULTIPLES)
    ids = np.arange(len(rows) * n_lev).reshape(-1, n_lev)
    source = np.full(ids.shape, -1)
    source[:, 1:] = ids[:, :-1]  # previous level
    source[1:, 0] = ids[:-1, 0]  # previous posture at "any"
    sol = _levels(rows, scale, ks, params, "native", source.ravel())
    assert sol.success.all() and (sol.kkt_residual <= 1).all()
    for lev, multiple in enumerate(MULTIPLES):
        matrix, target = _stacked(rows, scale, ks, params, multiple)
        cold = solve_box_lsq_batch(matrix, target, solver="native")
        x = sol.x[lev::n_lev]
        np.testing.assert_allclose(x, cold.x, rtol=0, atol=1e-10)
        obj = np.einsum("bm,bm->b", *(2 * [np.matmul(matrix, x[..., None])[..., 0] - target]))
        np.testing.assert_allclose(sol.objective[lev::n_lev], obj, rtol=1e-9)
        np.testing.assert_allclose(obj, cold.objective, rtol=1e-9)
    warm_iters = sol.iterations.reshape(-1, n_lev)[:, 4:].mean()
    cold_iters = _levels(rows, scale, ks, params, "native").iterations.reshape(-1, n_lev)
    assert warm_iters < cold_iters[:, 4:].mean()  # the warm start saves iterations


@pytest.mark.parametrize("solver", ["bvls", "daqp"])
def test_levels_without_a_compiler_give_the_same_optimum(batch, params, solver):
    """The no-compiler fallbacks of solve_static_levels reach the native optimum."""
    if solver == "daqp":
        pytest.importorskip("daqp")
    rows, scale, ks = batch
    fallback = _levels(rows, scale, ks, params, solver)
    assert fallback.success.all() and (fallback.kkt_residual <= 1).all()
    for lev, multiple in enumerate(MULTIPLES):
        matrix, target = _stacked(rows, scale, ks, params, multiple)
        ref = solve_box_lsq_batch(matrix, target, solver=solver)
        np.testing.assert_array_equal(fallback.x[lev :: len(MULTIPLES)], ref.x)
    if load_native() is not None:  # the criteria: objective 1e-6, activations 1e-5
        native = _levels(rows, scale, ks, params, "native")
        np.testing.assert_allclose(fallback.objective, native.objective, rtol=1e-6)
        assert np.all(fallback.objective >= native.objective * (1 - 1e-9))
        # at "any" the objective (~1e-13) is flat to ~1e-19 along single activations, so
        # the polish's 1e-9 KKT test lets BVLS stop ~4e-5 away; with stiffness rows it is not
        with_k = np.tile(np.array(MULTIPLES) != None, len(rows))  # noqa: E711
        np.testing.assert_allclose(fallback.x[with_k], native.x[with_k], rtol=0, atol=1e-5)


@needs_compiler
def test_levels_reject_a_later_source(batch, params):
    rows, scale, ks = batch
    source = np.full(len(rows) * len(MULTIPLES), -1)
    source[3] = 5
    with pytest.raises(ValueError, match="source"):
        _levels(rows, scale, ks, params, "native", source)


@needs_compiler
@pytest.mark.parametrize("stiffness", [False, True])
def test_native_is_certified_by_a_40_digit_solve(batch, params, stiffness):
    """The native optimum equals the 40-digit solve on its active set and that active set
    is optimal; a wrong active set is caught."""
    pytest.importorskip("mpmath")
    from solvers.kkt_certificate import certify

    rows, scale, ks = batch
    matrix, target = _stack(rows, scale, ks, params, stiffness)
    fast = solve_box_lsq_batch(matrix, target, solver="native")
    for k in range(3):
        cert = certify(matrix[k], target[k], fast.x[k])
        assert cert.optimal and cert.x_error < 1e-12
    x = fast.x[0].copy()
    x[np.argmax(x)] = 0.0  # the largest activation forced to its bound
    assert not certify(matrix[0], target[0], x).optimal


def test_the_interior_point_check_is_optimal_where_the_old_tolerance_stalled():
    """Without stiffness rows the check's tolerance (``reference_options``) is 1e-9: on
    these 30 grid postures (README's declaration, exact kinematics) 1e-10 stalled on 11
    (8 solver errors, 3 inaccurate); now every one is optimal and within the criteria's
    1e-5 of the fast path."""
    from ocp.model import load_model

    hand = load_model("myohand_r")
    problem = StaticCMEProblem.declare(hand, stiffness=None)
    grid = PostureGrid.from_model(hand)
    rows = problem.posture_rows(grid.postures(np.r_[97300:97325, 100375:100380]))
    fast = solve_static_levels(rows, problem.cost, [None])
    assert fast.success.all()
    for k in range(len(fast.x)):
        problem.set_rows(rows.take(k))
        check = solve_qp(problem, "clarabel", reference_options(False), refine=False)
        assert check.status == "optimal", (k, check.status)
        np.testing.assert_allclose(check.x, fast.x[k], rtol=0, atol=1e-5)
