"""Transcription of declared OCPs, checked on problems with known solutions."""

import casadi as ca
import numpy as np
import pytest

from ocp.muscle import activation_rate, integrate_activation
from problems.ocp import OptimalControlProblem
from solvers.nlp import solve_nlp
from solvers.transcription import Transcription, split_solution, transcribe

N, DT = 30, 0.01


def _ecc_tracking_ocp(target: np.ndarray, smoothing: float = 100.0) -> OptimalControlProblem:
    n = target.shape[1]
    a, u, h = ca.SX.sym("a", n), ca.SX.sym("u", n), ca.SX.sym("h")
    p = ca.SX.sym("p", n)

    return OptimalControlProblem(
        dynamics=ca.Function("f", [a, u], [activation_rate(u, a, smoothing)]),
        node_cost=ca.Function("l", [a, p], [ca.sumsqr(a - p)]),
        node_parameters=target,
        dt=DT,
        x_bounds=(np.zeros(n), np.ones(n)),
        u_bounds=(np.zeros(n), np.ones(n)),
        x_guess=np.full_like(target, 0.5),
        u_guess=np.full((N, n), 0.5),
        step=ca.Function("step", [a, u, h], [integrate_activation(a, u, h, smoothing)]),
    )


def _reachable_target(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    excitation = np.clip(rng.uniform(0, 1, (N, 3)).cumsum(0) % 1.0, 0.05, 0.95)
    a = np.empty((N + 1, 3))
    a[0] = 0.2
    for k in range(N):
        a[k + 1] = _smooth_frame(a[k], excitation[k])
    return a, excitation


def _smooth_frame(a, u, smoothing=100.0, substeps=5):
    for _ in range(substeps):
        a = integrate_activation(a, u, DT / substeps, smoothing)
    return a


@pytest.mark.parametrize("solver", ["ipopt", "fatrop"])
def test_model_step_shooting_recovers_a_reachable_activation(solver):
    target, excitation = _reachable_target()
    ocp = _ecc_tracking_ocp(target)
    program = transcribe(ocp, Transcription("multiple_shooting", "model", 5))
    result = solve_nlp(program, solver)
    assert result.success, result.status
    a, u = split_solution(ocp, result.x)
    np.testing.assert_allclose(a, target, atol=1e-4)
    np.testing.assert_allclose(u, excitation, atol=1e-3)
    assert result.primal_residual < 1e-8


def test_rk4_and_trapezoidal_agree_with_the_model_step_on_reachable_targets():
    target, _ = _reachable_target(1)
    ocp = _ecc_tracking_ocp(target)
    for spec in (Transcription("multiple_shooting", "rk4", 5), Transcription("trapezoidal")):
        result = solve_nlp(transcribe(ocp, spec), "ipopt")
        assert result.success
        a, _ = split_solution(ocp, result.x)
        assert np.abs(a - target).max() < 0.02  # another discretisation of the same ODE


def test_gap_constraints_are_the_integrator():
    x, u = ca.SX.sym("x"), ca.SX.sym("u")
    p = ca.SX.sym("p")
    ocp = OptimalControlProblem(
        dynamics=ca.Function("f", [x, u], [-2.0 * x + u]),
        node_cost=ca.Function("l", [x, p], [(x - p) ** 2]),
        node_parameters=np.sin(np.arange(N + 1) * DT * 10)[:, None],
        dt=DT,
        x_bounds=(np.array([-5.0]), np.array([5.0])),
        u_bounds=(np.array([-50.0]), np.array([50.0])),
        x_guess=np.zeros((N + 1, 1)),
        u_guess=np.zeros((N, 1)),
    )
    result = solve_nlp(transcribe(ocp, Transcription("multiple_shooting", "rk4", 4)), "ipopt")
    xs, us = split_solution(ocp, result.x)
    from scipy.integrate import solve_ivp

    for k in (0, N // 2, N - 1):
        sol = solve_ivp(lambda t, y, uk=us[k, 0]: -2.0 * y + uk, (0, DT), [xs[k, 0]], rtol=1e-12)
        assert sol.y[0, -1] == pytest.approx(xs[k + 1, 0], abs=1e-9)


def test_bad_transcription_options_name_the_field():
    with pytest.raises(ValueError, match="^method"):
        Transcription(method="pseudospectral")
    with pytest.raises(ValueError, match="^integrator"):
        Transcription(integrator="euler")
    with pytest.raises(ValueError, match="^substeps"):
        Transcription(substeps=0)
