"""The fitter's selection on the compressed system (ocp.polynomials.compression) against a
straightforward reference on the data itself (issue 24, item 4).

The reference below is the algorithm as it stood before the compression, written the
plain way: every step re-factorises the selected columns of the full data (N rows, or
N (d + 1) stacked rows in exact mode) from scratch and scores each candidate c by the RSS
reduction (c_perp . r)^2 / |c_perp|^2 of its part orthogonal to the selected columns, with
the same dependence rule (|c_perp|^2 <= 1e-10 |c|^2), the same AICc and the same loops
as ``fit_muscle``. The fitter must choose the very same terms, in every mode, with
coefficients and errors equal to round-off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ocp.polynomials.compression import stacked_factor, triangular_factor
from ocp.polynomials.fit import (
    MODES,
    MusclePolynomial,
    _normalise_targets,
    fit_muscle,
    normalised_errors,
)
from ocp.polynomials.selection import aicc, aicc_vector
from ocp.polynomials.terms import (
    derivative_matrix,
    derivative_structure,
    design_matrix,
    integral_structure,
    monomials,
)

TOL = 1e-10


@dataclass
class Reference:
    """Forward selection on the data: each step from a fresh QR of the selected columns."""

    a: np.ndarray
    y: np.ndarray
    selected: list[int] = field(default_factory=list)
    dependent: list[int] = field(default_factory=list)

    def _basis(self) -> np.ndarray:
        if not self.selected:
            return np.zeros((self.a.shape[0], 0))
        return np.linalg.qr(self.a[:, self.selected])[0]

    def _perp(self, m: np.ndarray) -> np.ndarray:
        q = self._basis()
        return m - q @ (q.T @ m)

    @property
    def k(self) -> int:
        return len(self.selected) + len(self.dependent)

    @property
    def rss(self) -> float:
        r = self._perp(self.y)
        return float(r @ r)

    def add(self, j: int) -> None:
        if j in self.selected or j in self.dependent:
            return
        v = self._perp(self.a[:, j])
        norm2 = float(self.a[:, j] @ self.a[:, j])
        if float(v @ v) <= TOL * norm2 or float(v @ v) == 0.0:
            self.dependent.append(j)
        else:
            self.selected.append(j)

    def best(self, allowed: np.ndarray, floor: float) -> tuple[int, float, float]:
        n = self.a.shape[0]
        rss = self.rss
        current = aicc(self.k, n, math.sqrt(rss / n), floor)
        c = self._perp(self.a)
        denom = np.einsum("ij,ij->j", c, c)
        norm2 = np.einsum("ij,ij->j", self.a, self.a)
        ok = allowed & (denom > TOL * norm2)
        ok[self.selected + self.dependent] = False
        if not ok.any():
            return -1, math.inf, current
        cand = np.full(len(ok), np.inf)
        cand[ok] = np.maximum(rss - (c[:, ok].T @ self._perp(self.y)) ** 2 / denom[ok], 0.0)
        scores = aicc_vector(self.k + 1, n, cand, floor)
        scores[~ok] = np.inf
        j = int(np.argmin(scores))
        return j, float(scores[j]), current

    def coefficients(self) -> tuple[list[int], np.ndarray]:
        coef = np.zeros(self.k)
        if self.selected:
            coef[: len(self.selected)] = np.linalg.lstsq(
                self.a[:, self.selected], self.y, rcond=None
            )[0]
        return self.selected + self.dependent, coef


def _terms_and_coefficients(sel: Reference, terms) -> tuple[list, np.ndarray]:
    cols, coef = sel.coefficients()
    order = np.argsort(cols)
    return [terms[cols[j]] for j in order], coef[order]


def reference_fit(q, length, moment_arms, lo, hi, mode, power_l=5, power_m=4, floor=1e-10):
    """(length terms, length coefficients, moment-arm terms, moment-arm coefficients)."""
    tg = _normalise_targets(q, length, moment_arms, lo, hi)
    d = q.shape[1]
    if mode == "exact":
        terms = monomials(d, power_l)
        stack = np.vstack(
            [design_matrix(tg.x, terms)]
            + [tg.chain[i] * derivative_matrix(tg.x, terms, i) for i in range(d)]
        )
        y = np.concatenate([tg.length] + [tg.moment_arms[:, i] for i in range(d)])
        sel = Reference(stack, y)
        allowed = np.ones(len(terms), dtype=bool)
        while True:
            j, best, cur = sel.best(allowed, floor)
            if j < 0 or not best < cur:
                break
            sel.add(j)
        lt, lc = _terms_and_coefficients(sel, terms)
        mt, mc = [], []
        for i in range(d):
            pairs = [
                (t[:i] + (t[i] - 1,) + t[i + 1 :], c * t[i] * tg.chain[i])
                for t, c in zip(lt, lc, strict=True)
                if t[i] > 0
            ]
            mt.append([t for t, _ in pairs])
            mc.append(np.array([c for _, c in pairs]))
        return lt, lc, mt, mc
    top = max(power_l, power_m + 1) if mode == "constrained" else max(power_l, power_m)
    m_top = max(power_m, power_l - 1) if mode == "constrained" else power_m
    terms = monomials(d, top)
    degree = np.array([sum(t) for t in terms])
    phi = design_matrix(tg.x, terms)
    p_m = int(np.sum(degree <= m_top))
    sel_l = Reference(phi, tg.length)
    sel_m = [Reference(phi[:, :p_m], tg.moment_arms[:, i]) for i in range(d)]
    allow_l, allow_m = degree <= power_l, degree[:p_m] <= power_m
    index = {t: j for j, t in enumerate(terms)}
    while True:
        improved = False
        for sel, allowed in [(sel_l, allow_l)] + [(s, allow_m) for s in sel_m]:
            j, best, cur = sel.best(allowed, floor)
            if j >= 0 and best < cur:
                sel.add(j)
                improved = True
        if mode == "constrained":
            s_l = {terms[j] for j in sel_l.selected + sel_l.dependent}
            for i, s in enumerate(sel_m):
                if s.k:
                    s_l |= integral_structure({terms[j] for j in s.selected + s.dependent}, i, d)
            for t in sorted(s_l, key=index.__getitem__):
                sel_l.add(index[t])
            for i, s in enumerate(sel_m):
                for t in sorted(derivative_structure(s_l, i), key=index.__getitem__):
                    s.add(index[t])
        if not improved:
            break
    lt, lc = _terms_and_coefficients(sel_l, terms)
    pairs = [_terms_and_coefficients(s, terms) for s in sel_m]
    return lt, lc, [p[0] for p in pairs], [p[1] for p in pairs]


def assert_same_fit(poly: MusclePolynomial, ref, q, length, moment_arms, rtol=1e-9) -> None:
    """Same terms exactly; coefficients and fitted values equal to round-off."""
    lt, lc, mt, mc = ref
    assert poly.length_terms == lt
    assert poly.moment_arm_terms == mt
    scale = max(1.0, float(np.abs(lc).max(initial=0.0)))
    np.testing.assert_allclose(poly.length_coefficients, lc, rtol=rtol, atol=rtol * scale)
    for a, b in zip(poly.moment_arm_coefficients, mc, strict=True):
        s = max(1.0, float(np.abs(b).max(initial=0.0)))
        np.testing.assert_allclose(a, b, rtol=rtol, atol=rtol * s)
    twin = MusclePolynomial.from_dict(
        {
            **poly.to_dict(),
            "length_coefficients": list(lc),
            "moment_arm_coefficients": [list(c) for c in mc],
        }
    )
    ours = normalised_errors(poly, q, length, moment_arms)
    theirs = normalised_errors(twin, q, length, moment_arms)
    for key, value in theirs.items():
        assert ours[key] == pytest.approx(value, rel=1e-9, abs=1e-13), key


def test_triangular_factor_keeps_every_least_squares_fit():
    """(C-2): a fit on R's rows equals the fit on the data, for any subset and target."""
    rng = np.random.default_rng(0)
    a = rng.standard_normal((300, 12))
    y = rng.standard_normal((300, 2))
    r = triangular_factor(np.hstack([a, y]))
    assert r.shape == (14, 14) and np.allclose(np.tril(r, -1), 0.0)
    for cols in ([0, 3, 7], [11], list(range(12))):
        for t in range(2):
            c_data, rss_data, *_ = np.linalg.lstsq(a[:, cols], y[:, t], rcond=None)
            c_r, *_ = np.linalg.lstsq(r[:, cols], r[:, 12 + t], rcond=None)
            np.testing.assert_allclose(c_r, c_data, rtol=1e-10, atol=1e-12)
            res = r[:, 12 + t] - r[:, cols] @ c_r
            assert float(res @ res) == pytest.approx(float(rss_data[0]), rel=1e-10)


def test_stacked_factor_equals_the_factor_of_the_stack():
    """(C-3): the R of [B E_0; B E_1] from B's R has the same Gram matrix as the stack's."""
    rng = np.random.default_rng(1)
    b = rng.standard_normal((200, 6))
    maps = [rng.standard_normal((6, 4)), np.eye(6)[:, [1, 2, 5, 0]] * 3.0]
    stack = np.vstack([b @ e for e in maps])
    r = stacked_factor(triangular_factor(b.copy()), maps)
    np.testing.assert_allclose(r.T @ r, stack.T @ stack, rtol=1e-11, atol=1e-9)


def test_a_fat_system_is_factorised_too():
    """Fewer rows than columns: R has the rows of the data (K = min(N, P + T))."""
    rng = np.random.default_rng(2)
    a = rng.standard_normal((5, 9))
    r = triangular_factor(a.copy())
    assert r.shape == (5, 9)
    np.testing.assert_allclose(r.T @ r, a.T @ a, atol=1e-12)


def _random_muscle(seed: int, d: int, n: int) -> tuple[np.ndarray, ...]:
    """A smooth non-polynomial length with noise, its noisy gradient, random postures."""
    rng = np.random.default_rng(seed)
    lo = rng.uniform(-1.5, 0.0, d)
    hi = lo + rng.uniform(0.3, 2.5, d)
    q = rng.uniform(lo, hi, (n, d))
    w = rng.standard_normal(d)
    phase = q @ w
    length = 0.2 + 0.01 * np.sin(phase) + 0.003 * np.sum(q**2, axis=1)
    grad = 0.01 * np.cos(phase)[:, None] * w[None, :] + 0.006 * q
    noise = 10.0 ** rng.uniform(-7, -3)
    length = length + noise * 0.01 * rng.standard_normal(n)
    grad = grad + noise * 0.01 * rng.standard_normal((n, d))
    return q, length, grad, lo, hi


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    d=st.integers(1, 3),
    n=st.integers(6, 120),
    mode=st.sampled_from(MODES),
    power=st.integers(2, 5),
)
def test_fit_selects_the_terms_of_the_reference_on_random_data(seed, d, n, mode, power):
    q, length, grad, lo, hi = _random_muscle(seed, d, n)
    power_m = max(power - 1, 1)
    poly = fit_muscle(q, length, grad, lo, hi, mode, power, power_m)
    ref = reference_fit(q, length, grad, lo, hi, mode, power, power_m)
    assert_same_fit(poly, ref, q, length, grad)


@pytest.fixture(scope="module")
def myohand_datasets(tmp_path_factory):
    from ocp.kinematics import ExactKinematics
    from ocp.model import load_model
    from ocp.polynomials.sampling import KinematicsSampler, SamplingConfig

    model = load_model("myohand_r")
    exact = ExactKinematics(model)
    cache = tmp_path_factory.mktemp("datasets")
    sampler = KinematicsSampler(
        model, exact.evaluate, SamplingConfig(grid_points=7), cache_dir=cache
    )
    return sampler.datasets(["PL_r", "LU_RB3_r"])


@pytest.mark.parametrize(
    "mode, power_l, power_m",
    [("unconstrained", 5, 4), ("constrained", 5, 4), ("exact", 5, 4), ("exact", 7, 6)],
)
def test_fit_selects_the_terms_of_the_reference_on_real_muscles(
    myohand_datasets, mode, power_l, power_m
):
    """MyoHand PL_r (3 DOFs) and LU_RB3_r on 7-point grids: MuJoCo's wrapping paths."""
    for ds in myohand_datasets:
        args = (ds.q_fit, ds.length_fit, ds.moment_arms_fit, ds.q_min, ds.q_max)
        poly = fit_muscle(*args, mode, power_l, power_m)
        ref = reference_fit(*args, mode, power_l, power_m)
        assert len(poly.length_terms) > 5
        assert_same_fit(poly, ref, ds.q_test, ds.length_test, ds.moment_arms_test)


@pytest.mark.slow
def test_aah_epl_exact_7_6_selects_the_terms_of_the_reference():
    """AAH's RA_EPL on the ``opensim_fitter`` protocol (9-point grid of 4 thumb DOFs, 6561
    postures, 32,805 stacked rows): the fit that issue 24 item 4 made 7x faster."""
    from ocp.opensim import AAH_MODEL, OpenSimKinematics, load_osim, opensim_available
    from ocp.polynomials.sampling import SamplingConfig
    from ocp.polynomials.whole_model import sample_muscles

    if not opensim_available():
        pytest.skip("opensim is not installed (pip install '.[opensim]')")
    dofs = ["ra_cmc1_f_e", "ra_cmc1_ad_ab", "ra_mcp1_e_f", "ra_ip1_e_f"]
    everything = load_osim(AAH_MODEL).dof_names
    model = load_osim(AAH_MODEL, [d for d in everything if d not in dofs], ["RA_EPL"])
    sampling = SamplingConfig(grid_points=9, max_grid_size=10**6)
    ds = sample_muscles(model, sampling, None, True, OpenSimKinematics(model))[0]
    args = (ds.q_fit, ds.length_fit, ds.moment_arms_fit, ds.q_min, ds.q_max)
    poly = fit_muscle(*args, "exact", 7, 6)
    assert len(poly.length_terms) == 50  # docs/opensim.md, the opensim_fitter table
    assert_same_fit(
        poly, reference_fit(*args, "exact", 7, 6), ds.q_test, ds.length_test, ds.moment_arms_test
    )
