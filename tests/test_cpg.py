"""CPG model (spec section 3): closed form, event solvers, switching semantics, edge cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from ocp.cpg.oscillator import (
    HALF_CENTERS,
    CPGParams,
    CPGState,
    UncoupledCPGParams,
    event_equation,
    event_time_brent,
    event_time_newton,
    expm2,
    periodic_cycle,
    propagate2,
    simulate,
    step_cycle,
    system_matrices,
)

SEED = CPGParams.from_seed_table()
finite = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)


def reference_events(params, u, t_end, initial=None):
    """Independent piecewise DOP853 simulation of the switching semantics (spec section 3.2)."""
    a4, b4 = system_matrices(params, u)
    state = initial or CPGState((params.x0f, 0.0, 0.0, params.x0e), ("LF", "RE"))
    x = np.array(state.x)
    act = [HALF_CENTERS.index(n) for n in state.active]
    t, out = 0.0, []
    while t < t_end:
        idx = list(act)
        a, b = a4[np.ix_(idx, idx)], b4[idx]
        evs = []
        for k in (0, 1):

            def ev(_t, y, k=k):
                return y[k] - 1.0

            ev.terminal, ev.direction = True, 1.0
            evs.append(ev)
        sol = solve_ivp(
            lambda _t, y, a=a, b=b: a @ y + b,
            (0.0, t_end - t),
            x[idx],
            method="DOP853",
            rtol=1e-13,
            atol=1e-13,
            events=evs,
        )
        hits = [(sol.t_events[k][0], k) for k in (0, 1) if sol.t_events[k].size]
        if not hits:
            break
        tau, k = min(hits)
        t += tau
        y = sol.y_events[k][0]
        x[idx] = y
        h = idx[k]
        out.append((t, HALF_CENTERS[h]))
        x[h] = 0.0
        act[k] = h ^ 1
    return out


# ----------------------------------------------------------------------- closed form


@settings(max_examples=60, deadline=None)
@given(finite, finite, finite, finite, st.floats(0.0, 3.0))
def test_expm2_matches_scipy_expm(a11, a12, a21, a22, t):
    a = np.array([[a11, a12], [a21, a22]])
    np.testing.assert_allclose(expm2(a, t), scipy.linalg.expm(a * t), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize(
    "a",
    [
        [[0.3, 0.2], [0.2, 0.3]],  # q real
        [[0.5, 0.0], [0.0, 0.5]],  # q = 0
        [[0.5, 1e-9], [0.0, 0.5]],  # q = 0 with a12 a21 = 0
        [[-0.2, 2.0], [-1.5, 0.1]],  # q imaginary
        [[1.0, 2.0], [0.5, 1.0]],  # singular, trace != 0
        [[0.0, 1.0], [0.0, 0.0]],  # nilpotent (singular, s = 0)
        [[0.0, 0.0], [0.0, 0.0]],  # zero
    ],
)
def test_propagate_matches_augmented_expm(a):
    a = np.array(a, dtype=float)
    b = np.array([0.7, -0.3])
    x0 = np.array([0.2, 0.4])
    m = np.zeros((3, 3))
    m[:2, :2], m[:2, 2] = a, b
    for t in (0.0, 0.3, 1.7, 4.0):
        ref = (scipy.linalg.expm(m * t) @ np.r_[x0, 1.0])[:2]
        np.testing.assert_allclose(propagate2(a, b, x0, t), ref, rtol=1e-9, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(
    finite,
    finite,
    finite,
    finite,
    finite,
    finite,
    st.floats(0.0, 0.9),
    st.floats(0.0, 0.9),
    st.floats(0.01, 2.0),
)
def test_eq_4_11_residual_is_x_minus_one(a11, a12, a21, a22, b1, b2, x1, x2, t):
    # the seed's form x = e^{At}(x0 + A^-1 B) - A^-1 B loses eps*|A^-1 B| digits near a
    # singular A (documented in docs/cpg.md); exactly singular A has its own branch.
    det = a11 * a22 - a12 * a21
    assume(abs(det) > 1e-3 or det == 0.0)
    a = np.array([[a11, a12], [a21, a22]])
    b = np.array([b1, b2])
    x0 = np.array([x1, x2])
    m = np.zeros((3, 3))
    m[:2, :2], m[:2, 2] = a, b
    x = (scipy.linalg.expm(m * t) @ np.r_[x0, 1.0])[:2]
    for k in (0, 1):
        eq = event_equation(a, b, x0, k)
        assert eq.residual(t) == pytest.approx(x[k] - 1.0, rel=1e-7, abs=1e-7)


@settings(max_examples=40, deadline=None)
@given(
    finite,
    finite,
    finite,
    finite,
    finite,
    finite,
    st.floats(0.0, 0.9),
    st.floats(0.0, 0.9),
    st.sampled_from([event_time_brent, event_time_newton]),
)
def test_event_is_the_first_upward_crossing(a11, a12, a21, a22, b1, b2, x1, x2, solver):
    det = a11 * a22 - a12 * a21  # near-singular A: documented conditioning (docs/cpg.md)
    assume(abs(det) > 1e-3 or det == 0.0)
    a = np.array([[a11, a12], [a21, a22]])
    b = np.array([b1, b2])
    x0 = np.array([x1, x2])
    horizon = 3.0
    ts = np.linspace(0.0, horizon, 30001)
    for k in (0, 1):
        t_ev = event_time_brent(event_equation(a, b, x0, k), horizon)
        xs = np.array([propagate2(a, b, x0, t)[k] for t in ts[::10]])
        first = np.flatnonzero(xs >= 1.0)
        if math.isinf(t_ev):
            assert first.size == 0 or ts[::10][first[0]] > horizon - 1e-3
        else:
            assert propagate2(a, b, x0, t_ev)[k] == pytest.approx(1.0, abs=1e-9)
            if first.size:  # no sampled point at or above 1 before the event
                assert ts[::10][first[0]] >= t_ev - 1e-3 - 1e-9


# --------------------------------------------------------------------- event solvers


@pytest.mark.parametrize("u", [0.1, 0.66, 1.5])
def test_analytic_events_match_independent_dop853(u):
    got = simulate(SEED, u, t_end=3.0)
    ref = reference_events(SEED, u, 3.0)
    assert [e.half_center for e in got.events] == [n for _, n in ref]
    np.testing.assert_allclose(got.times(), [t for t, _ in ref], atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([0.01, 0.1, 0.3]), st.floats(0.1, 1.5))
def test_newton_and_brent_step_cycles_agree(seed, scale, u):
    """The lean Halley/Newton root finder and Brent share the bracket: same cycle."""
    z = SEED.to_vector() * (1.0 + scale * np.random.default_rng(seed).standard_normal(11))
    p = CPGParams.from_vector(z)
    a = step_cycle(p, u, steady=False)
    b = step_cycle(p, u, steady=False, root="brent")
    assert a.status == b.status and a.n_events == b.n_events
    for ca_, cb in ((a.left, b.left), (a.right, b.right)):
        assert ca_.swing == pytest.approx(cb.swing, abs=1e-12, nan_ok=True)
        assert ca_.stance == pytest.approx(cb.stance, abs=1e-12, nan_ok=True)


@pytest.mark.parametrize("u", [0.1, 1.0])
def test_rk4_converges_to_analytic(u):
    ana = simulate(SEED, u, t_end=3.0)
    errs = []
    for dt in (1e-2, 1e-3):
        rk = simulate(SEED, u, t_end=3.0, method="rk4", dt=dt, interpolation="linear")
        assert [e.half_center for e in rk.events] == [e.half_center for e in ana.events]
        errs.append(np.max(np.abs(rk.times() - ana.times())))
    assert errs[1] < errs[0] / 20  # linear interpolation: O(dt^2)
    rk = simulate(SEED, u, t_end=3.0, method="rk4", dt=1e-3)
    np.testing.assert_allclose(rk.times(), ana.times(), atol=1e-9)


def test_maclaurin_converges_with_order():
    errors = []
    for order in range(2, 10):
        c = step_cycle(SEED, 0.66, method="maclaurin", order=order, steady=False)
        a = step_cycle(SEED, 0.66, steady=False)
        errors.append(abs(c.left.stance - a.left.stance) + abs(c.right.swing - a.right.swing))
    assert errors[-1] < 1e-7
    assert errors[-1] < errors[0] * 1e-3
    assert all(e2 <= e1 * 1.5 + 1e-12 for e1, e2 in zip(errors, errors[1:], strict=False))


def test_maclaurin_order9_matches_analytic_events():
    ana = simulate(SEED, 1.0, t_end=2.0)
    mac = simulate(SEED, 1.0, t_end=2.0, method="maclaurin", order=9)
    np.testing.assert_allclose(mac.times(), ana.times(), atol=1e-6)


def test_maclaurin_polynomial_is_taylor_of_eq_4_11():
    a, _ = system_matrices(SEED, 1.0)
    eq = event_equation(a[np.ix_([0, 3], [0, 3])], [3.85, 2.446], [0.0, 0.3], 0)
    t = 1e-3  # for tiny t the order-9 root equals the exact one; the residual agrees
    from ocp.cpg.oscillator import maclaurin_coefficients

    c = maclaurin_coefficients(eq, 9)
    poly = np.polyval(c[::-1], t)
    exact = (eq.residual(t)) * math.exp(-eq.s * t)
    assert poly == pytest.approx(exact, rel=1e-12)


# ------------------------------------------------------------------ switching semantics


def test_reset_switches_to_ipsilateral_antagonist_from_zero():
    sim = simulate(SEED, 1.0, t_end=0.16)  # LF resets at ~0.156 s, nothing else yet
    assert [e.half_center for e in sim.events] == ["LF"]
    assert sim.final_state.active == ("LE", "RE")
    assert sim.final_state.x[0] == 0.0 and 0.0 < sim.final_state.x[1] < 0.2


def test_falling_back_to_zero_does_not_switch():
    p = CPGParams(0.5, 0.2, 0.0, 0.0, -1.0, -1.0, -2.0, -2.0, 0.0, 0.0, 0.0)
    sim = simulate(p, 0.0, t_end=5.0)
    assert sim.status == "no_event" and not sim.events
    assert sim.final_state.active == ("LF", "RE")
    assert sim.final_state.x[0] < 0.0 and sim.final_state.x[3] < 0.0
    assert sim.final_state.x[1] == 0.0 and sim.final_state.x[2] == 0.0
    for method in ("maclaurin", "rk4"):
        assert simulate(p, 0.0, t_end=5.0, method=method).status == "no_event"


def test_flexor_overlap_is_measured():
    start = CPGState((0.0, 0.0, 0.5, 0.0), ("LF", "RF"))
    sim = simulate(SEED, 1.0, t_end=1.0, initial=start)
    first = sim.events[0]
    assert first.half_center in ("LF", "RF")
    assert sim.flexor_overlap >= first.time - 1e-12
    assert sim.flexor_overlap == pytest.approx(first.time) or len(sim.events) > 1


def test_symmetric_parameters_give_symmetric_gait():
    cyc = periodic_cycle(SEED, 0.66)
    assert cyc.status == "ok"
    assert cyc.left.swing == pytest.approx(cyc.right.swing, abs=1e-9)
    assert cyc.left.stance == pytest.approx(cyc.right.stance, abs=1e-9)
    steady = step_cycle(SEED, 0.66)
    assert steady.status == "ok"
    assert steady.steady_left.swing == pytest.approx(cyc.left.swing, abs=1e-5)
    assert steady.steady_right.stance == pytest.approx(cyc.right.stance, abs=1e-5)
    assert steady.steady_flexor_overlap == 0.0


def test_mirrored_initial_state_mirrors_the_events():
    mirror = {"LF": "RF", "LE": "RE", "RF": "LF", "RE": "LE"}
    a = simulate(SEED, 0.8, t_end=2.0)
    b = simulate(
        SEED, 0.8, t_end=2.0, initial=CPGState((0.0, SEED.x0e, SEED.x0f, 0.0), ("LE", "RF"))
    )
    assert [mirror[e.half_center] for e in a.events] == [e.half_center for e in b.events]
    np.testing.assert_allclose(a.times(), b.times(), atol=1e-12)


def test_uncoupled_with_equal_sides_equals_coupled():
    a = simulate(SEED, (0.4, 0.9), t_end=2.0)
    b = simulate(UncoupledCPGParams(SEED, SEED), (0.4, 0.9), t_end=2.0)
    np.testing.assert_array_equal(a.times(), b.times())


def test_uncoupled_gain_changes_only_its_side_equations():
    lr = SEED.uncoupled().with_side("left", guf=2.0)
    a4, b4 = system_matrices(lr, 1.0)
    a0, b0 = system_matrices(SEED, 1.0)
    np.testing.assert_array_equal(a4, a0)
    assert b4[0] == pytest.approx(SEED.u0f + 2.0) and b4[2] == b0[2]


# --------------------------------------------------------------------------- edge cases


@pytest.mark.parametrize(
    "params",
    [
        # singular A for (LF, RE): glf * gle = ref * rfe
        CPGParams(0.2, 0.3, 1.5, 2.6, -0.5, 0.8, 2.0, -0.2, -0.25, 1.6, 0.4),
        # q = 0 for (LE, RE): ree = 0 and equal leaks
        CPGParams(0.2, 0.3, 1.5, 2.6, -0.7, 0.8, 2.2, -0.2, 0.0, 2.4, 0.0),
        # imaginary q for (LF, RE): ref * rfe strongly negative
        CPGParams(0.2, 0.3, 1.5, 2.6, -0.7, 0.8, 2.2, -0.2, -1.5, 2.4, 0.4),
    ],
    ids=["singular", "q0", "imaginary"],
)
def test_edge_cases_agree_with_independent_reference(params):
    got = simulate(params, 0.8, t_end=3.0)
    ref = reference_events(params, 0.8, 3.0)
    assert [e.half_center for e in got.events] == [n for _, n in ref]
    np.testing.assert_allclose(got.times(), [t for t, _ in ref], atol=1e-8)
    rk = simulate(params, 0.8, t_end=3.0, method="rk4", dt=1e-3)
    np.testing.assert_allclose(rk.times(), got.times(), atol=1e-8)


def test_no_event_ever_terminates_with_clear_status():
    weak = CPGParams(0.0, 0.0, 0.1, 0.1, -2.0, -2.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert simulate(weak, 0.1, t_end=100.0).status == "no_event"
    cyc = step_cycle(weak, 0.1, max_time=100.0)
    assert cyc.status == "no_event" and math.isnan(cyc.left.swing)
    assert periodic_cycle(weak, 0.1).status == "no_walking_cycle"
    assert simulate(weak, 0.1, t_end=100.0, method="rk4", dt=1e-2).status == "no_event"


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(t_end=-1.0), "t_end"),
        (dict(method="euler"), "method"),
        (dict(method="maclaurin", order=1), "order"),
        (dict(method="maclaurin", order=10), "order"),
        (dict(method="rk4", dt=0.0), "dt"),
        (dict(interpolation="spline"), "interpolation"),
        (dict(root="secant"), "root"),
    ],
)
def test_bad_input_raises_value_error_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=rf"^{field}:"):
        simulate(SEED, 1.0, **kwargs)


def test_bad_initial_state_raises():
    with pytest.raises(ValueError, match="^x:"):
        CPGState((1.0, 0.0, 0.0, 0.3))
    with pytest.raises(ValueError, match="^active:"):
        CPGState((0.2, 0.0, 0.0, 0.3), ("LF", "LE"))


def test_seed_table_roundtrip():
    assert SEED.guf == 1.59 and SEED.ree == 0.418 and SEED.rff == 0.0
    assert CPGParams.from_vector(SEED.to_vector()) == SEED
    with pytest.raises(ValueError, match="^v:"):
        CPGParams.from_vector(np.ones(3))
