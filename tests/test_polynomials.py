"""Fitter tests on synthetic data: structure algebra, AICc, selection, modes, JSON, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ocp.polynomials.fit import MODES, MusclePolynomial, fit_muscle, normalised_errors
from ocp.polynomials.selection import ForwardSelector, aicc
from ocp.polynomials.terms import (
    derivative_structure,
    design_matrix,
    integral_structure,
    monomials,
    power_signature,
    power_signatures,
    term_name,
)

Q_MIN = np.array([-1.0, -0.5, 0.0])
Q_MAX = np.array([1.0, 1.5, 2.0])
# Known length polynomial in normalised x: terms and physical coefficients (m).
TRUE_TERMS = {(0, 0, 0): 0.2, (1, 0, 0): 0.05, (0, 1, 0): 0.01, (1, 2, 0): -0.03, (0, 0, 3): 0.02}


def _grid(d: int, n: int = 9) -> np.ndarray:
    g = np.linspace(-1.0, 1.0, n)
    return np.stack(np.meshgrid(*[g] * d, indexing="ij"), -1).reshape(-1, d)


def _known_data(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q, L, M = dL/dq of the known polynomial at normalised postures x."""
    terms = list(TRUE_TERMS)
    coef = np.array(list(TRUE_TERMS.values()))
    length = design_matrix(x, terms) @ coef
    c = 2.0 / (Q_MAX - Q_MIN)
    m = np.zeros_like(x)
    for i in range(3):
        for t, a in TRUE_TERMS.items():
            if t[i]:
                low = t[:i] + (t[i] - 1,) + t[i + 1 :]
                m[:, i] += a * t[i] * design_matrix(x, [low])[:, 0] * c[i]
    q = Q_MIN + (x + 1.0) / 2.0 * (Q_MAX - Q_MIN)
    return q, length, m


def test_monomial_counts_and_order():
    assert monomials(2, 2) == ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2))
    assert len(monomials(6, 5)) == math.comb(11, 5)
    assert len(monomials(7, 4)) == math.comb(11, 4)


def test_seed_worked_example_structure_algebra():
    """docs/spec.md, section 1.3: M1 = 3x1^3 + 2, M2 = 5x1x2 and L = 2x1x2^2."""
    m1 = {(3, 0), (0, 0)}
    m2 = {(1, 1)}
    assert integral_structure(m1, 0, 2) == {(0, 0), (1, 0), (4, 0)}
    assert integral_structure(m2, 1, 2) == {(0, 0), (1, 2)}
    length = {(1, 2)} | integral_structure(m1, 0, 2) | integral_structure(m2, 1, 2)
    assert sorted(term_name(t) for t in length) == ["K1", "K1111", "K122", "a"]
    assert derivative_structure(length, 0) == {(0, 0), (0, 2), (3, 0)}  # (a, K22, K111)
    assert derivative_structure(length, 1) == {(1, 1)}  # (K12)


def test_power_signatures_are_the_seeds_18():
    sigs = power_signatures(5)
    assert len(sigs) == 18
    assert sigs[0] == (1, 1, 1, 1, 1) and sigs[-1] == (5,) and sigs[11] == (1,)
    assert power_signature((1, 2, 0)) == (1, 2)
    assert power_signature((0, 0, 4)) == (4,)


def test_aicc_formula():
    assert aicc(3, 100, 0.01) == pytest.approx(6 + 200 * math.log(0.01) + 24 / 96)
    assert aicc(0, 10, 1.0) == 0.0
    assert aicc(9, 10, 0.1) == math.inf
    assert aicc(2, 50, 1e-20, sigma_floor=1e-10) == aicc(2, 50, 1e-10)


def test_incremental_update_equals_fresh_lstsq():
    rng = np.random.default_rng(3)
    x = rng.uniform(-1, 1, (200, 3))
    terms = monomials(3, 4)
    phi = design_matrix(x, terms)
    y = np.sin(2 * x[:, 0]) + x[:, 1] * x[:, 2] + 0.01 * rng.standard_normal(200)
    sel = ForwardSelector(phi, y)
    for j in (0, 5, 11, 2, 20):
        sel.add(j)
    cols, coef = sel.coefficients()
    ref, *_ = np.linalg.lstsq(phi[:, cols], y, rcond=None)
    np.testing.assert_allclose(coef, ref, rtol=1e-9, atol=1e-12)
    rss_ref = float(np.sum((phi[:, cols] @ ref - y) ** 2))
    assert sel.rss == pytest.approx(rss_ref, rel=1e-10)
    cand = sel.candidate_rss(np.ones(len(terms), dtype=bool))
    for c in (1, 7, 30):
        sol, *_ = np.linalg.lstsq(phi[:, cols + [c]], y, rcond=None)
        assert cand[c] == pytest.approx(float(np.sum((phi[:, cols + [c]] @ sol - y) ** 2)), 1e-8)
    assert np.isinf(cand[cols]).all()


def test_dependent_column_gets_zero_coefficient():
    x = np.linspace(-1, 1, 5)[:, None]  # 5 points: x^5 is a combination of lower powers
    phi = design_matrix(x, monomials(1, 5))
    sel = ForwardSelector(phi, x[:, 0] ** 2)
    for j in range(6):
        sel.add(j)
    assert sel.dependent == [5]
    assert sel.coefficients()[1][-1] == 0.0


@pytest.mark.parametrize("mode", MODES)
def test_known_polynomial_is_recovered(mode):
    q, length, m = _known_data(_grid(3))
    poly = fit_muscle(q, length, m, Q_MIN, Q_MAX, mode=mode)
    assert set(poly.terms) == set(TRUE_TERMS)
    phys = dict(zip(poly.terms, poly.coefficients * poly.length_scale, strict=True))
    phys[(0, 0, 0)] += poly.length_offset
    for t, a in TRUE_TERMS.items():
        assert phys[t] == pytest.approx(a, abs=1e-12)
    for i in range(3):
        expect = derivative_structure(TRUE_TERMS, i)
        assert set(poly.moment_arm_terms[i]) == expect
    xt = _grid(3, 8) * 0.99
    qt, lt, mt = _known_data(xt)
    np.testing.assert_allclose(poly.length(qt), lt, atol=1e-12)
    np.testing.assert_allclose(poly.moment_arms(qt), mt, atol=1e-11)


def _smooth_data(n_grid: int = 7) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A non-polynomial length with its exact gradient (like a wrapping muscle path)."""
    x = _grid(2, n_grid)
    q_min, q_max = Q_MIN[:2], Q_MAX[:2]
    q = q_min + (x + 1.0) / 2.0 * (q_max - q_min)
    length = 0.25 + 0.01 * np.sqrt(1.5 + np.cos(q[:, 0]) + 0.5 * np.sin(q[:, 1] * q[:, 0]))
    s = np.sqrt(1.5 + np.cos(q[:, 0]) + 0.5 * np.sin(q[:, 1] * q[:, 0]))
    c = np.cos(q[:, 1] * q[:, 0])
    m = np.stack(
        [0.005 * (-np.sin(q[:, 0]) + 0.5 * c * q[:, 1]) / s, 0.005 * 0.5 * c * q[:, 0] / s], 1
    )
    return q, length, m


def test_constrained_structures_are_closed():
    """CP: every M_i structure is exactly the derivative structure of L."""
    q, length, m = _smooth_data()
    poly = fit_muscle(q, length, m, Q_MIN[:2], Q_MAX[:2], mode="constrained")
    for i in range(2):
        assert set(poly.moment_arm_terms[i]) == derivative_structure(poly.terms, i)
    assert len(poly.terms) > 3


def test_selection_is_nearly_as_good_as_the_full_pool():
    """AICc selection reaches the full-pool least-squares RMSE within 50%, with fewer terms."""
    q, length, m = _smooth_data()
    lo, hi = Q_MIN[:2], Q_MAX[:2]
    x = 2.0 * (q - lo) / (hi - lo) - 1.0
    ln = (length - length.min()) / np.ptp(length)
    mn = m / np.abs(m).max(axis=0)

    def full_rmse(power: int, y: np.ndarray) -> float:
        phi = design_matrix(x, monomials(2, power))
        c, *_ = np.linalg.lstsq(phi, y, rcond=None)
        return float(np.sqrt(np.mean((phi @ c - y) ** 2)))

    best_l = full_rmse(5, ln)
    best_m = float(np.sqrt(np.mean([full_rmse(4, mn[:, i]) ** 2 for i in range(2)])))
    for mode in ("unconstrained", "constrained"):
        poly = fit_muscle(q, length, m, lo, hi, mode=mode)
        err = normalised_errors(poly, q, length, m)
        assert err["rmse_length"] < 1.5 * best_l, (mode, err["rmse_length"], best_l)
        assert err["rmse_moment_arm"] < 1.5 * best_m, (mode, err["rmse_moment_arm"], best_m)
        assert len(poly.terms) < len(monomials(2, 5))
    poly = fit_muscle(q, length, m, lo, hi, mode="exact")
    err = normalised_errors(poly, q, length, m)
    assert err["rmse_length"] < 2.0 * best_l and err["rmse_moment_arm"] < 2.0 * best_m


@settings(max_examples=25, deadline=None)
@given(
    st.lists(st.floats(-0.999, 0.999), min_size=2, max_size=2),
    st.sampled_from([0, 1]),
)
def test_exact_moment_arms_are_finite_differences_of_length(x, i):
    q, length, m = _smooth_data(6)
    poly = _EXACT_CACHE.setdefault(
        "p", fit_muscle(q, length, m, Q_MIN[:2], Q_MAX[:2], mode="exact")
    )
    q0 = Q_MIN[:2] + (np.array(x) + 1.0) / 2.0 * (Q_MAX[:2] - Q_MIN[:2])
    h = 1e-6
    e = np.zeros(2)
    e[i] = h
    fd = (poly.length(q0 + e) - poly.length(q0 - e)) / (2 * h)
    assert poly.moment_arms(q0)[i] == pytest.approx(fd, rel=1e-6, abs=1e-9)


_EXACT_CACHE: dict[str, MusclePolynomial] = {}


def test_json_round_trip_is_exact():
    q, length, m = _smooth_data()
    poly = fit_muscle(q, length, m, Q_MIN[:2], Q_MAX[:2], mode="constrained", name="X")
    back = MusclePolynomial.from_json(poly.to_json())
    assert back.terms == poly.terms and back.moment_arm_terms == poly.moment_arm_terms
    np.testing.assert_array_equal(back.coefficients, poly.coefficients)
    np.testing.assert_array_equal(back.moment_arms(q), poly.moment_arms(q))
    np.testing.assert_array_equal(back.length(q), poly.length(q))


def test_single_and_batch_evaluation_agree():
    q, length, m = _smooth_data()
    poly = fit_muscle(q, length, m, Q_MIN[:2], Q_MAX[:2], mode="exact")
    assert isinstance(poly.length(q[3]), float)
    assert poly.length(q[3]) == pytest.approx(poly.length(q)[3], abs=1e-15)
    np.testing.assert_allclose(poly.moment_arms(q[3]), poly.moment_arms(q)[3], atol=1e-15)


def test_bad_input_raises_one_line_value_errors():
    q, length, m = _smooth_data()
    lo, hi = Q_MIN[:2], Q_MAX[:2]
    bad_l = length.copy()
    bad_l[4] = np.nan
    cases = [
        (dict(length=bad_l), "length"),
        (dict(moment_arms=m[:, :1]), "moment_arms"),
        (dict(q=q[:-1]), "length"),
        (dict(mode="fancy"), "mode"),
        (dict(q_max=lo), "q_max"),
        (dict(q=q + 5.0), "q"),
        (dict(max_power_length=0), "max_power_length"),
    ]
    for change, field in cases:
        kw = dict(q=q, length=length, moment_arms=m, q_min=lo, q_max=hi) | change
        with pytest.raises(ValueError, match=rf"^{field}: ") as err:
            fit_muscle(**kw)
        assert "\n" not in str(err.value)
    poly = fit_muscle(q, length, m, lo, hi, mode="unconstrained")
    with pytest.raises(ValueError, match="^q: "):
        poly.length(hi + 0.1)
    with pytest.raises(ValueError, match="^q: "):
        poly.moment_arms(np.ones(3))
    poly.out_of_range = "warn"
    with pytest.warns(UserWarning, match="outside"):
        poly.length(hi + 0.1)


@pytest.mark.parametrize("library", ["_openblas", "_scipy_openblas", "_casadi_openblas"])
def test_blas_threads_are_limited_and_restored(library):
    from ocp.native import blas as polynomial_blas

    funcs = getattr(polynomial_blas, library)()
    if funcs is None:
        pytest.skip(f"{library}: OpenBLAS not found")
    get, put = funcs
    before = int(get())
    put(2)  # so that limiting to 1 is a change whatever the machine's default
    try:
        with polynomial_blas.blas_threads(1):
            assert get() == 1
        assert get() == 2
    finally:
        put(before)  # the test session runs with one thread (conftest.py)


@pytest.mark.parametrize("mode", ["unconstrained", "constrained"])
def test_fitted_coefficients_equal_lstsq_on_the_chosen_terms(mode):
    q, length, m = _smooth_data()
    lo, hi = Q_MIN[:2], Q_MAX[:2]
    poly = fit_muscle(q, length, m, lo, hi, mode=mode)
    x = 2.0 * (q - lo) / (hi - lo) - 1.0
    ln = (length - poly.length_offset) / poly.length_scale
    ref, *_ = np.linalg.lstsq(design_matrix(x, poly.terms), ln, rcond=None)
    np.testing.assert_allclose(poly.coefficients, ref, rtol=1e-7, atol=1e-10)
    for i in range(2):
        phi = design_matrix(x, poly.moment_arm_terms[i])
        ref, *_ = np.linalg.lstsq(phi, m[:, i] / poly.moment_arm_scale[i], rcond=None)
        np.testing.assert_allclose(poly.moment_arm_coefficients[i], ref, rtol=1e-7, atol=1e-10)


def test_exact_moment_arms_are_analytic_derivatives_to_round_off():
    from ocp.polynomials.terms import derivative_matrix

    q, length, m = _smooth_data()
    lo, hi = Q_MIN[:2], Q_MAX[:2]
    poly = fit_muscle(q, length, m, lo, hi, mode="exact")
    x = 2.0 * (q - lo) / (hi - lo) - 1.0
    for i in range(2):
        dl = derivative_matrix(x, poly.terms, i) @ poly.coefficients
        analytic = poly.length_scale * dl * 2.0 / (hi[i] - lo[i])
        np.testing.assert_allclose(poly.moment_arms(q)[:, i], analytic, rtol=1e-12, atol=1e-16)
