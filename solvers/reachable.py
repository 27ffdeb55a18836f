"""Transcribe and solve a :class:`problems.dynamic_cme.ReachableCMEProblem` (controls
eliminated) with IPOPT, and recover the excitations.

Stages k = 0..N hold z_k = [a_k, s_k, r_k, dq_k, dv_k]: activations, the position of
a_{k+1} in its reachable interval, a_{k+1} = lo_k + s_k (hi_k - lo_k) with s_k in [0, 1]
(lo_k = F(a_k, 0), hi_k = F(a_k, 1), the exact ECC step of eq. 3-1 over one frame), the
lifted residuals r_k = M_k a_k - b_k (so the Hessian has no dense 39 x 39 block per node,
measured 2.5x fewer MUMPS seconds per iteration on grasp), and the drift states of
:class:`problems.dynamic_cme.DriftModel` when it is on. The constraints of stage k are
c(z_k) + E z_{k+1} = 0 with a constant coupling E, so the Jacobian and the Lagrangian
Hessian are assembled from small SX blocks per stage (``Function.map``) and passed to
IPOPT: building takes about 0.1-0.3 s.

The stage itself (parameters, reachable interval, cost, drift recursion, bounds, guess,
the recovery of the excitations) is declared in :mod:`problems.reachable_stage`; this
module only orders it, lifts the residual and assembles the derivatives.
"""

from __future__ import annotations

import time
from typing import Any

import casadi as ca
import numpy as np

from problems.dynamic_cme import ReachableCMEProblem
from problems.nlp import NonlinearProgram
from problems.reachable_stage import (
    ReachableStage,
    StageLayout,
    drift_position,
    drift_velocity,
    recover_excitation,
)
from solvers.nlp import solve_nlp
from solvers.result import SolveResult
from solvers.stall_watch import STALLED_STATUS

__all__ = ["IPOPT_TOL", "STAGE_ORDER", "STALLED", "solve_reachable", "transcribe_reachable"]

#: the variable groups of one stage z_k, in this route's order (``ReachableStage.sizes``)
STAGE_ORDER = ("a", "s", "r", "dq", "dv")


class _Layout:
    """Sizes and offsets of one stage z = [a, s, r, dq, dv] and its constraints."""

    def __init__(self, stage: ReachableStage) -> None:
        self.z = StageLayout(stage.sizes, STAGE_ORDER)
        self.nm, self.nr, self.nc = stage.sizes["a"], stage.sizes["r"], stage.sizes["dq"]
        self.nz = self.z.width
        self.ng = self.nr + self.nm + 2 * self.nc  # [residual, reach, velocity, position]
        self.n = stage.decl.n_frames - 1
        self.a, self.s, self.r, self.dq, self.dv = (self.z[name] for name in STAGE_ORDER)

    @property
    def n_variables(self) -> int:
        return (self.n + 1) * self.nz

    @property
    def n_constraints(self) -> int:
        return self.n * self.ng + self.nr


def _position_coupling(stage: ReachableStage) -> np.ndarray:
    """J = df/d dv_{k+1} of the declared position step dq_{k+1} = f(dq_k, dv_{k+1}), which
    is affine in dv_{k+1} (J = dt I). This route lifts dv_{k+1}, so the row dq_{k+1} - f = 0
    is -f(dq_k, 0) in stage k's constraint and dq_{k+1} - J dv_{k+1} in the coupling E."""
    nc = stage.sizes["dq"]
    dq, dv_next = ca.SX.sym("dq", nc), ca.SX.sym("dv_next", nc)
    position = drift_position(dq, dv_next, stage.decl.frame_dt)
    return np.array(ca.evalf(ca.jacobian(position, dv_next)))


def _stage_functions(stage: ReachableStage, lay: _Layout):
    """SX stage cost, stage constraint c(z, p), and their Jacobian and Hessian blocks.

    The residual r is lifted (r - (M a - b) = 0); the reach, velocity and position rows
    are -f(z_k) of the declared dynamics, z_{k+1} entering through ``_coupling``."""
    z, p = ca.SX.sym("z", lay.nz), ca.SX.sym("p", stage.n_parameters)
    a, s, r, dq, dv = z[lay.a], z[lay.s], z[lay.r], z[lay.dq], z[lay.dv]
    par = stage.parameters(p)
    cost = stage.cost(par, a, dq, residual=r)
    constraint = [r - stage.residual(par, a), -stage.next_activation(a, s)]
    if lay.nc:
        no_velocity = ca.DM.zeros(lay.nc)
        constraint += [
            -drift_velocity(par, a, dq, dv),
            -drift_position(dq, no_velocity, stage.decl.frame_dt),
        ]
    c = ca.vertcat(*constraint)
    sigma, lam = ca.SX.sym("sigma"), ca.SX.sym("lam", lay.ng)
    lagrangian = sigma * cost + ca.dot(lam, c)
    return (
        ca.Function("stage_cost", [z, p], [cost]),
        ca.Function("stage_constraint", [z, p], [c]),
        ca.Function("stage_jacobian", [z, p], [ca.jacobian(c, z)]),
        ca.Function("stage_hessian", [z, p, lam, sigma], [ca.triu(ca.hessian(lagrangian, z)[0])]),
    )


def _coupling(stage: ReachableStage, lay: _Layout) -> ca.DM:
    """E: the linear dependence of stage k's constraints on z_{k+1}."""
    gain = _position_coupling(stage) if lay.nc else np.zeros((0, 0))
    rows, cols, vals = [], [], []
    for k in range(lay.n):
        r0, c0 = k * lay.ng, (k + 1) * lay.nz
        for i in range(lay.nm):  # a_{k+1} - reach
            rows.append(r0 + lay.nr + i), cols.append(c0 + i), vals.append(1.0)
        for j in range(lay.nc):  # dv_{k+1} - ...;  dq_{k+1} - dq_k - dt dv_{k+1}
            rv, rq = r0 + lay.nr + lay.nm + j, r0 + lay.nr + lay.nm + lay.nc + j
            rows += [rv, rq]
            cols += [c0 + lay.dv.start + j, c0 + lay.dq.start + j]
            vals += [1.0, 1.0]
            for i in np.flatnonzero(gain[j]):
                rows.append(rq), cols.append(c0 + lay.dv.start + i), vals.append(-gain[j, i])
    return ca.DM.triplet(rows, cols, ca.DM(vals), lay.n_constraints, lay.n_variables)


def _block_diagonal(blocks: ca.MX, width: int, count: int, last_rows: int | None) -> ca.MX:
    parts = ca.horzsplit(blocks, list(range(0, width * count + 1, width)))
    if last_rows is not None:
        parts[-1] = parts[-1][:last_rows, :]
    return ca.diagcat(*parts)


def transcribe_reachable(decl: ReachableCMEProblem) -> NonlinearProgram:
    """The stage-wise NLP of ``decl`` with its Jacobian and Hessian assembled per stage.

    Parameters
    ----------
    decl : the declared reachable-activation problem; its stage (cost, dynamics, bounds,
        guess) is ``problems.reachable_stage.ReachableStage(decl)``.

    Returns
    -------
    NonlinearProgram : variables z_0, ..., z_N (``STAGE_ORDER`` within a stage), the
        stage-assembled Jacobian and Lagrangian Hessian, p = the per-stage parameters.
    """
    stage = ReachableStage(decl)
    lay = _Layout(stage)
    p_value = stage.parameter_values()
    cost, constraint, jacobian, hessian = _stage_functions(stage, lay)
    t = lay.n + 1
    coupling = _coupling(stage, lay)
    v = ca.MX.sym("v", lay.n_variables)
    p = ca.MX.sym("p", p_value.size)
    z_mat, p_mat = ca.reshape(v, lay.nz, t), ca.reshape(p, -1, t)
    f = ca.sum2(cost.map(t)(z_mat, p_mat))
    g = ca.vec(constraint.map(t)(z_mat, p_mat))[: lay.n_constraints] + ca.mtimes(coupling, v)
    jac = _block_diagonal(jacobian.map(t)(z_mat, p_mat), lay.nz, t, lay.nr) + coupling
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", lay.n_constraints)
    lam_mat = ca.reshape(ca.vertcat(lam_g, ca.MX.zeros(lay.ng - lay.nr)), lay.ng, t)
    hess = _block_diagonal(
        hessian.map(t)(z_mat, p_mat, lam_mat, ca.repmat(lam_f, 1, t)), lay.nz, t, None
    )
    lbx, ubx, x0 = (x.ravel() for x in lay.z.stack_variables(stage.variables()))
    return NonlinearProgram(
        x=v, f=f, g=g, lbx=lbx, ubx=ubx,
        lbg=np.zeros(lay.n_constraints), ubg=np.zeros(lay.n_constraints), x0=x0,
        p=p, p_value=p_value.T.ravel(),
        hessian=ca.Function(
            "reachable_hessian", [v, p, lam_f, lam_g], [hess],
            ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"],
        ),
        jacobian=ca.Function(
            "reachable_jacobian", [v, p], [g, jac], ["x", "p"], ["g", "jac_g_x"]
        ),
    )  # fmt: skip


STALLED = (
    "Maximum_Iterations_Exceeded",
    "Restoration_Failed",
    "Error_In_Step_Computation",
    STALLED_STATUS,  # stopped by solvers.stall_watch
)
IPOPT_TOL = 1e-8  # IPOPT's default


def solve_reachable(
    decl: ReachableCMEProblem,
    options: dict[str, Any] | None = None,
    fallback_tol: float | None = None,
    stall_window: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, SolveResult]:
    """Activations, excitations, clipped mask and the IPOPT result of ``decl``.

    With ``fallback_tol``, a solve that stalls (a status in ``STALLED``) is solved again from
    the same initial point at that tolerance. The result then carries the second status,
    the iterations and seconds of both attempts, ``extra["tolerance"]`` = the tolerance
    met and a message naming the first status: it is never passed off as a solve at the
    first tolerance. (wrist_ps at 1 x K*: its torque is unreachable, and at 1e-8 IPOPT's
    dual infeasibility stalls at 0.4 with the objective settled to 7 digits; at 1e-6 it
    converges in 54 iterations, docs/dynamic_cmes.md.) ``stall_window`` > 0 lets the first
    attempt stop as ``"Stalled"`` once its objective has settled over that many feasible
    iterations (``solvers.stall_watch``) rather than run on to ``max_iter``.
    """
    t0 = time.perf_counter()
    program = transcribe_reachable(decl)
    build = time.perf_counter() - t0
    options = options or {}
    ipopt = options.get("ipopt", {})
    result = solve_nlp(program, "ipopt", options, stall_window=stall_window)
    tolerance = float(ipopt.get("tol", IPOPT_TOL))
    if not result.success and result.status in STALLED and fallback_tol is not None:
        first = result
        looser = {**options, "ipopt": {**ipopt, "tol": fallback_tol}}
        result = solve_nlp(program, "ipopt", looser)
        result.iterations += first.iterations
        result.solve_seconds += first.solve_seconds
        result.setup_seconds += first.setup_seconds
        result.message = f"{first.status} at tol {tolerance:g}; re-solved at tol {fallback_tol:g}"
        tolerance = fallback_tol
    result.setup_seconds += build
    result.extra["tolerance"] = tolerance
    lay = _Layout(ReachableStage(decl))
    stages = np.asarray(result.x).reshape(lay.n + 1, lay.nz)
    activation = np.clip(stages[:, lay.a], 0.0, decl.upper)
    excitation, clipped = recover_excitation(decl, activation)
    result.extra["drift"] = stages[:, lay.dq] if lay.nc else None
    return activation, excitation, clipped, result
