"""The one static-CME cost declaration (problems.static_cme.StaticCMECost) evaluates the same
objective in every backend it feeds: the CVXPY problem, the stacked (C, d) of the batch
path, the native kernel's (U, t, w) and the CasADi cost of the dynamic CMEs."""

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from problems.static_cme import CMEWeights, StaticCMECost, StaticCMEProblem, StaticRows
from solvers.batch_qp import level_problems
from solvers.box_lsq_native import load_native, solve_levels

N_C, N_M = 3, 5


def _case(seed: int, with_stiffness: bool):
    """Random rows, cost and activations (independent of any model)."""
    rng = np.random.default_rng(seed)
    k_star = rng.uniform(0.1, 1, N_C)  # the reference K*, and the rows' target (1 x K*)
    rows = StaticRows(
        torque_matrix=rng.normal(size=(N_C, N_M)),
        torque_target=rng.normal(size=N_C),
        passive_torque=rng.normal(size=N_C),
        stiffness_matrix=rng.normal(size=(N_C, N_M)),
        passive_stiffness=rng.normal(size=N_C),
        k_target=k_star,
    )
    weights = CMEWeights(*rng.uniform(1e-3, 2.0, 3))
    cost = StaticCMECost(
        f_max=rng.uniform(10, 500, N_M),
        torque_scale=rng.uniform(0.5, 5, N_C),
        stiffness_scale=k_star if with_stiffness else None,
        weights=weights,
    )
    return rows, cost, rng.uniform(0, 1, N_M)


def _by_hand(rows: StaticRows, cost: StaticCMECost, a: np.ndarray) -> float:
    """Eq. 3-8 to 3-10 written out: normalized, weighted sums of squares."""
    w = cost.weights
    torque = (w.torque * (rows.torque_matrix @ a - rows.torque_target) / cost.torque_scale) ** 2
    metabolic = (w.metabolic * cost.f_max * a / np.linalg.norm(cost.f_max)) ** 2
    total = torque.sum() + metabolic.sum()
    if cost.with_stiffness:
        k_err = rows.stiffness_matrix @ a + rows.passive_stiffness + rows.k_target
        total += ((w.stiffness * k_err / cost.stiffness_scale) ** 2).sum()
    return float(total)


class _Params:
    """The two fields of MuscleParameters a StaticCMEProblem reads."""

    def __init__(self, f_max: np.ndarray) -> None:
        self.f_max, self.names = f_max, [f"m{j}" for j in range(len(f_max))]


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), with_stiffness=st.booleans())
def test_every_backend_evaluates_the_declared_cost(seed, with_stiffness):
    rows, cost, a = _case(seed, with_stiffness)
    expected = _by_hand(rows, cost, a)
    assert cost.objective(a, rows) == pytest.approx(expected, rel=1e-12)

    # CVXPY: the problem's value is alpha^2 J
    prob = StaticCMEProblem(
        _Params(cost.f_max), cost.torque_scale, cost.stiffness_scale, cost.weights
    )
    prob.set_rows(rows)
    prob.activation.value = a
    assert prob.problem.objective.value / prob.alpha**2 == pytest.approx(expected, rel=1e-10)
    assert prob.objective(a) == pytest.approx(expected, rel=1e-12)

    # the batch path's stacked C, d: ||C a - d||^2
    batch = StaticRows(
        *(None if v is None else v[None] for v in (getattr(rows, f) for f in _FIELDS[:5])),
        k_target=rows.k_target,
    )
    multiple = 1.0 if with_stiffness else None
    matrix, target = level_problems(batch, cost, multiple)
    assert np.sum((matrix[0] @ a - target[0]) ** 2) == pytest.approx(expected, rel=1e-12)

    # the CasADi cost of the dynamic CMEs, on the lifted residual r = M a - b
    m_mat, b = cost.least_squares(rows)
    a_sym, r_sym = ca.SX.sym("a", N_M), ca.SX.sym("r", len(b))
    f = ca.Function("J", [a_sym, r_sym], [cost.casadi_cost(a_sym, r_sym)])
    assert float(f(a, m_mat @ a - b)) == pytest.approx(expected, rel=1e-12)
    gram, linear, constant = cost.gram(rows)  # the Gram form of the shooting OCP
    assert a @ gram @ a - 2 * linear @ a + constant == pytest.approx(expected, rel=1e-9)


_FIELDS = ("torque_matrix", "torque_target", "passive_torque")
_FIELDS += ("stiffness_matrix", "passive_stiffness")


@pytest.mark.skipif(load_native() is None, reason="no C compiler")
@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), with_stiffness=st.booleans())
def test_the_native_kernel_reports_the_declared_objective(seed, with_stiffness):
    """The C kernel's (U, t, w) are the cost's torque block, stiffness block and metabolic
    diagonal; the objective it reports at its solution is J of that solution."""
    rows, cost, _ = _case(seed, with_stiffness)
    t_mat, t_tgt = cost.torque_block(rows)
    k_block = cost.stiffness_block(rows)
    has_k = np.array([int(with_stiffness)], np.int32)
    res = solve_levels(
        t_mat[None],
        t_tgt[None],
        cost.metabolic_diagonal(),
        np.ones(N_M),
        has_k,
        None if k_block is None else k_block[0][None],
        None if k_block is None else k_block[1][None, None],
    )
    assert res.iterations[0] > 0
    x = res.x[0]
    assert res.objective[0] == pytest.approx(cost.objective(x, rows), rel=1e-10, abs=1e-15)
    assert res.objective[0] == pytest.approx(_by_hand(rows, cost, x), rel=1e-10, abs=1e-15)
