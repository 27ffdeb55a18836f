"""Muscle physics: FL/FV/FP shapes, ECC and its inverses, numpy/CasADi agreement."""

import casadi as ca
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ocp import muscle as mu

unit = st.floats(0.0, 1.0)
rate = st.floats(-200.0, 200.0)


@given(st.floats(1e-4, 0.5), st.floats(0.05, 0.5))
def test_fv_below_one_shortening_above_one_lengthening(speed, l_rest):
    assert mu.force_velocity(-speed, l_rest) < 1.0
    assert mu.force_velocity(speed, l_rest) > 1.0
    assert mu.force_velocity(0.0, l_rest) == 1.0


def test_fl_is_the_ascending_limb():
    ln = np.linspace(0, 1, 11)
    fl = mu.force_length(ln, 0.0, 1.0)
    assert fl[0] == 0.0 and np.isclose(fl[-1], 1.25)
    assert np.all(np.diff(fl) > 0)
    assert mu.force_length(-0.1, 0.0, 1.0) == 0.0  # floored: a muscle does not push


@given(st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_fp_zero_below_lpass_and_increasing_above(x, y):
    l_pass = 0.6
    lo, hi = sorted((x, y))
    assert mu.force_passive(min(lo, l_pass), l_pass, 0.0, 1.0) == 0.0
    assert mu.force_passive(hi, l_pass, 0.0, 1.0) >= mu.force_passive(lo, l_pass, 0.0, 1.0)
    assert np.isclose(mu.force_passive(l_pass + 0.5, l_pass, 0.0, 1.0), 1.0)


@given(unit, rate)
def test_ecc_inverse_round_trip(a, adot):
    u = mu.excitation_from_activation(a, adot)
    assert np.isclose(mu.activation_rate(u, a), adot, rtol=1e-9, atol=1e-9)


@given(unit, unit)
def test_ecc_forward_inverse_round_trip(u, a):
    adot = mu.activation_rate(u, a)
    assert np.isclose(mu.excitation_from_activation(a, adot), u, atol=1e-12)


def test_clipping_is_reported():
    u, clipped = mu.clip_excitation(np.array([-0.1, 0.5, 1.2]))
    np.testing.assert_array_equal(u, [0.0, 0.5, 1.0])
    np.testing.assert_array_equal(clipped, [True, False, True])


@settings(max_examples=30)
@given(unit, unit)
def test_discrete_inverse_round_trips_through_the_integrator(a0, u_true):
    a = a0
    for _ in range(5):
        a = mu.integrate_activation(a, u_true, 0.002)
    u = mu.excitation_for_step(np.array([a0]), np.array([a]), 0.01, 5)
    a_back = np.array([a0])
    for _ in range(5):
        a_back = mu.integrate_activation(a_back, u, 0.002)
    np.testing.assert_allclose(a_back, a, atol=1e-9)


def test_integrator_converges_to_the_ode():
    from scipy.integrate import solve_ivp

    sol = solve_ivp(
        lambda t, a: mu.activation_rate(0.8, a), (0, 0.05), [0.1], rtol=1e-10, atol=1e-12
    )
    a = 0.1
    for _ in range(5000):
        a = mu.integrate_activation(a, 0.8, 1e-5)
    assert abs(a - sol.y[0, -1]) < 1e-4


def test_smooth_ecc_approaches_the_piecewise_law():
    for u, a in [(0.9, 0.2), (0.1, 0.7)]:
        exact = mu.activation_rate(u, a)
        assert abs(mu.activation_rate(u, a, smoothing=1000.0) - exact) < 1e-6 * abs(exact) + 1e-9


def test_casadi_and_numpy_give_the_same_numbers(params):
    length, speed, a = ca.SX.sym("L"), ca.SX.sym("v"), ca.SX.sym("a")
    j = 3
    sub = type(params)(
        [params.names[j]],
        *(
            np.array([getattr(params, f)[j]])
            for f in ("l_min", "l_pass", "l_max", "f_pass", "f_max")
        ),
    )
    f = ca.Function("F", [a, length, speed], [mu.muscle_force(a, length, speed, sub)])
    for lv, vv, av in [(0.31, -0.05, 0.3), (0.33, 0.04, 0.9)]:
        assert np.isclose(float(f(av, lv, vv)), mu.muscle_force(av, lv, vv, sub)[0])
    u = ca.SX.sym("u")
    g = ca.Function("g", [u, a], [mu.activation_rate(u, a, smoothing=50.0)])
    assert np.isclose(float(g(0.7, 0.2)), mu.activation_rate(0.7, 0.2, smoothing=50.0))


def test_generalized_force_sign_convention():
    moment_arms = np.array([[-0.01, 0.0], [0.02, 0.005]])  # dL/dq
    tau = mu.generalized_force(moment_arms, np.array([10.0, 0.0]))
    np.testing.assert_allclose(tau, [0.1, 0.0])  # shortening with q => positive torque
