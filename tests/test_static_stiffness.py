"""Exact stiffness rows (problems/static_stiffness.py) against CasADi AD and finite differences."""

import numpy as np
import pytest

from problems.static_cme import central_difference_rows, static_rows
from problems.static_dataset import PostureGrid
from problems.static_stiffness import (
    PolynomialDerivatives,
    casadi_stiffness_function,
    exact_rows,
)


@pytest.fixture(scope="module")
def pset(small_polynomial_set):
    return small_polynomial_set


@pytest.fixture(scope="module")
def postures(model):
    grid = PostureGrid.from_model(model)
    return grid.postures(grid.subset(40, seed=5))


def test_analytic_equals_casadi_ad(model, params, pset, postures):
    c = model.controlled_index
    lengths, moments, dmom = PolynomialDerivatives(pset, c).evaluate(postures[:4])
    rows = exact_rows(params, lengths, moments, dmom, np.zeros((4, 8)), c)
    f = casadi_stiffness_function(pset, params, c)
    a = np.random.default_rng(0).random(model.n_muscles)
    for k in range(4):
        s_ad, p_ad = f(postures[k], a)
        np.testing.assert_allclose(np.array(s_ad), rows.stiffness_matrix[k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(
            np.array(p_ad).ravel(), rows.passive_stiffness[k], rtol=0, atol=1e-12
        )


def test_exact_equals_small_step_central_differences(model, params, pset, postures):
    c = model.controlled_index
    tau = np.zeros((len(postures), 8))
    ex = exact_rows(params, *PolynomialDerivatives(pset, c).evaluate(postures), tau, c)
    fd = central_difference_rows(pset, params, postures, tau, c, model.range_of_motion, 1e-6)
    scale = np.abs(ex.stiffness_matrix).max(axis=2, keepdims=True)
    rel = np.abs(ex.stiffness_matrix - fd.stiffness_matrix) / scale
    # FL and FP have kinks (FL floor at 0, FP at Lpass): a row straddling one within
    # 1e-6 ROM may differ there, the rest agree to FD round-off.
    assert np.percentile(rel, 99) < 1e-5
    assert np.median(rel) < 1e-7
    np.testing.assert_allclose(ex.torque_matrix, fd.torque_matrix, rtol=0, atol=1e-14)


def test_batch_central_differences_equal_seed_rows(model, params, kinematics, postures):
    c, rom = model.controlled_index, model.range_of_motion
    tau = np.arange(16.0).reshape(2, 8) * 0.01
    batch = central_difference_rows(kinematics, params, postures[:2], tau, c, rom)
    ks = np.linspace(0.1, 0.8, 8)
    for k in range(2):
        seed = static_rows(
            kinematics, params, postures[k], np.zeros(model.n_dofs), tau[k], c, rom, ks
        )
        np.testing.assert_allclose(batch.torque_matrix[k], seed.torque_matrix, atol=1e-13)
        np.testing.assert_allclose(batch.torque_target[k], seed.torque_target, atol=1e-13)
        np.testing.assert_allclose(batch.stiffness_matrix[k], seed.stiffness_matrix, atol=1e-11)
        np.testing.assert_allclose(
            batch.stiffness_target(ks)[k], seed.stiffness_target(), atol=1e-11
        )


def test_measured_stiffness_is_minus_dtau_dq(model, params, pset, postures):
    c = model.controlled_index
    q = postures[:3]
    ex = exact_rows(params, *PolynomialDerivatives(pset, c).evaluate(q), np.zeros((3, 8)), c)
    a = np.random.default_rng(2).random((3, model.n_muscles))
    k = ex.measured_stiffness(a)
    h = 1e-6 * model.range_of_motion[c]
    for i, dof in enumerate(c):
        qp, qm = q.copy(), q.copy()
        qp[:, dof] += h[i]
        qm[:, dof] -= h[i]
        tp = exact_rows(params, *PolynomialDerivatives(pset, c).evaluate(qp), np.zeros((3, 8)), c)
        tm = exact_rows(params, *PolynomialDerivatives(pset, c).evaluate(qm), np.zeros((3, 8)), c)
        # net muscle torque tau = A a + tau_pass
        tau_p = np.einsum("nm,nm->n", tp.torque_matrix[:, i], a) + tp.passive_torque[:, i]
        tau_m = np.einsum("nm,nm->n", tm.torque_matrix[:, i], a) + tm.passive_torque[:, i]
        np.testing.assert_allclose(k[:, i], -(tau_p - tau_m) / (2 * h[i]), rtol=1e-4, atol=1e-6)


def test_nan_input_is_rejected(model, params, pset, postures):
    c = model.controlled_index
    q = postures[:2].copy()
    q[0, 3] = np.nan
    with pytest.raises(ValueError, match="q: contains NaN"):
        PolynomialDerivatives(pset, c).evaluate(q)
    lengths, moments, dmom = PolynomialDerivatives(pset, c).evaluate(postures[:2])
    tau = np.zeros((2, 8))
    tau[1, 2] = np.nan
    with pytest.raises(ValueError, match="tau_inverse"):
        exact_rows(params, lengths, moments, dmom, tau, c)


def test_controlled_evaluation_equals_the_full_one(model, pset, postures):
    c = model.controlled_index
    deriv = PolynomialDerivatives(pset, c)
    lengths, moments, dmom = deriv.evaluate(postures)
    l_c, m_c, d_c = deriv.evaluate_controlled(postures)
    np.testing.assert_allclose(l_c, lengths, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(m_c, moments[:, :, c], rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(d_c, dmom, rtol=1e-14, atol=1e-15)
