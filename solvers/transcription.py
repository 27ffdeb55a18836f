"""Transcribe an ``OptimalControlProblem`` into a ``NonlinearProgram``.

Variables are ordered stage-wise, [x_0, u_0, x_1, u_1, ..., x_N], and the constraints are
the gap-closing conditions x_{k+1} - F(x_k, u_k) = 0 of each interval in order, which is
the OCP structure fatrop detects. Expressions are SX, built once per interval type with
``Function.map``.

Methods:
- ``multiple_shooting`` with ``integrator="rk4"`` (on ``dynamics``) or ``"model"`` (the
  problem's own ``step``), ``substeps`` steps per interval;
- ``trapezoidal`` collocation: x_{k+1} - x_k = dt/2 (f(x_k, u_k) + f(x_{k+1}, u_k)).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np

from problems.nlp import NonlinearProgram
from problems.ocp import OptimalControlProblem

Method = Literal["multiple_shooting", "trapezoidal"]
Integrator = Literal["rk4", "model"]
METHODS = ("multiple_shooting", "trapezoidal")
INTEGRATORS = ("rk4", "model")


@dataclass(frozen=True)
class Transcription:
    """How an ``OptimalControlProblem`` becomes a ``NonlinearProgram`` (``transcribe``).

    Attributes
    ----------
    method : ``"multiple_shooting"`` (gap-closing x_{k+1} - F(x_k, u_k) = 0 per interval)
        or ``"trapezoidal"`` (x_{k+1} - x_k = dt/2 (f(x_k, u_k) + f(x_{k+1}, u_k))).
    integrator : the shooting step, ``"model"`` (the problem's own step) or ``"rk4"``.
    substeps : integrator steps per interval (``>= 1``).

    Raises
    ------
    ValueError : an unknown ``method`` or ``integrator``, or ``substeps < 1``.
    """

    method: Method = "multiple_shooting"
    integrator: Integrator = "model"
    substeps: int = 5

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method: {self.method!r}; allowed: {', '.join(METHODS)}")
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator: {self.integrator!r}; allowed: {', '.join(INTEGRATORS)}")
        if self.substeps < 1:
            raise ValueError(f"substeps: {self.substeps}; allowed: an integer >= 1")


def _interval_map(ocp: OptimalControlProblem, spec: Transcription) -> ca.Function:
    """(x, u) -> x at the end of one interval."""
    x = ca.SX.sym("x", ocp.n_states)
    u = ca.SX.sym("u", ocp.n_controls)
    h = ocp.dt / spec.substeps
    xe = x
    for _ in range(spec.substeps):
        if spec.integrator == "model":
            if ocp.step is None:
                raise ValueError("integrator: 'model' needs the problem's step function")
            xe = ocp.step(xe, u, h)
        else:
            k1 = ocp.dynamics(xe, u)
            k2 = ocp.dynamics(xe + h / 2 * k1, u)
            k3 = ocp.dynamics(xe + h / 2 * k2, u)
            k4 = ocp.dynamics(xe + h * k3, u)
            xe = xe + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("interval", [x, u], [xe])


def _lagrangian_hessian(ocp: OptimalControlProblem, interval: ca.Function) -> ca.Function:
    """The Hessian of sigma f + lam' g, assembled stage by stage.

    Gaps are x_{k+1} - F(x_k, u_k): x_{k+1} enters linearly, so the Hessian is block
    diagonal over the stages [x_k, u_k] and x_N. Differentiating each small stage
    Lagrangian is cheap, where differentiating the whole SX graph took 12-13 s on grasp.
    """
    n, nx, nu = ocp.n_intervals, ocp.n_states, ocp.n_controls
    n_p = ocp.node_parameters.shape[1]
    x, u = ca.SX.sym("x", nx), ca.SX.sym("u", nu)
    pk, lam, sigma = ca.SX.sym("p", n_p), ca.SX.sym("lam", nx), ca.SX.sym("sigma")
    z = ca.vertcat(x, u)
    lag = sigma * ocp.node_cost(x, pk) - ca.dot(lam, interval(x, u))
    if ocp.control_cost is not None:
        lag = lag + sigma * ocp.control_cost(u, x)
    stage = ca.Function("stage_hessian", [z, pk, lam, sigma], [ca.triu(ca.hessian(lag, z)[0])])
    final = ca.Function(
        "final_hessian", [x, pk, sigma], [ca.triu(ca.hessian(sigma * ocp.node_cost(x, pk), x)[0])]
    )
    v = ca.MX.sym("x", n * (nx + nu) + nx)
    p = ca.MX.sym("p", n_p * (n + 1))
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", nx * n)
    p_mat = ca.reshape(p, n_p, n + 1)
    blocks = stage.map(n)(
        ca.reshape(v[: n * (nx + nu)], nx + nu, n),
        p_mat[:, :n],
        ca.reshape(lam_g, nx, n),
        ca.repmat(lam_f, 1, n),
    )
    parts = ca.horzsplit(blocks, list(range(0, (nx + nu) * n + 1, nx + nu)))
    hessian = ca.diagcat(*parts, final(v[n * (nx + nu) :], p_mat[:, n], lam_f))
    return ca.Function(
        "lagrangian_hessian",
        [v, p, lam_f, lam_g],
        [hessian],
        ["x", "p", "lam_f", "lam_g"],
        ["hess_gamma_x_x"],
    )


def transcribe(
    ocp: OptimalControlProblem, spec: Transcription = Transcription()
) -> NonlinearProgram:
    """The NLP of ``ocp``, variables stage-wise; :func:`split_solution` unpacks them.

    The interval map and the node cost are SX Functions evaluated with ``map``; the node
    data enter as the NLP parameter p. Measured on grasp (151 nodes, 39 muscles): building
    the solver (its SX Hessian) takes 25-35 s, which the same graph in MX with
    ``expand`` did not improve, and MX without ``expand`` made each Hessian call 0.5-0.9 s.
    """
    n, nx, nu = ocp.n_intervals, ocp.n_states, ocp.n_controls
    v = ca.SX.sym("v", n * (nx + nu) + nx)
    stages = ca.reshape(v[: n * (nx + nu)], nx + nu, n)
    x_mat = ca.horzcat(stages[:nx, :], v[n * (nx + nu) :])
    u_mat = stages[nx:, :]
    hessian = None
    if spec.method == "multiple_shooting":
        interval = _interval_map(ocp, spec)
        gaps = x_mat[:, 1:] - interval.map(n)(x_mat[:, :n], u_mat)
        hessian = _lagrangian_hessian(ocp, interval)
    else:
        f = ocp.dynamics.map(n)
        gaps = x_mat[:, 1:] - x_mat[:, :n]
        gaps = gaps - ocp.dt / 2 * (f(x_mat[:, :n], u_mat) + f(x_mat[:, 1:], u_mat))
    n_p = ocp.node_parameters.shape[1]
    p = ca.SX.sym("p", n_p, n + 1)
    cost = ca.sum2(ocp.node_cost.map(n + 1)(x_mat, p))
    if ocp.control_cost is not None:
        cost = cost + ca.sum2(ocp.control_cost.map(n)(u_mat, x_mat[:, :n]))
    x_lo, x_hi = (np.asarray(b, dtype=float) for b in ocp.x_bounds)
    u_lo, u_hi = (np.asarray(b, dtype=float) for b in ocp.u_bounds)
    lbx = np.concatenate([np.concatenate([x_lo, u_lo])] * n + [x_lo])
    ubx = np.concatenate([np.concatenate([x_hi, u_hi])] * n + [x_hi])
    guess = np.concatenate(
        [np.concatenate([ocp.x_guess[k], ocp.u_guess[k]]) for k in range(n)] + [ocp.x_guess[n]]
    )
    g = ca.reshape(gaps, -1, 1)
    return NonlinearProgram(
        x=v,
        f=cost,
        g=g,
        lbx=lbx,
        ubx=ubx,
        lbg=np.zeros(g.numel()),
        ubg=np.zeros(g.numel()),
        x0=np.clip(guess, lbx, ubx),
        p=ca.reshape(p, -1, 1),
        p_value=ocp.node_parameters.T.ravel(order="F"),
        ocp_structure=True,
        hessian=hessian,
    )


def split_solution(ocp: OptimalControlProblem, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stage-wise flat vector -> states (N+1, n_x) and controls (N, n_u)."""
    n, nx, nu = ocp.n_intervals, ocp.n_states, ocp.n_controls
    stages = np.asarray(v).ravel()[: n * (nx + nu)].reshape(n, nx + nu)
    x = np.vstack([stages[:, :nx], np.asarray(v).ravel()[n * (nx + nu) :][None]])
    return x, stages[:, nx:]
