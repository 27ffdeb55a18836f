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
"""

from __future__ import annotations

import time
from typing import Any

import casadi as ca
import numpy as np

from ocp.muscle import excitation_for_step, integrate_frame
from problems.dynamic_cme import ReachableCMEProblem
from problems.nlp import NonlinearProgram
from solvers.nlp import solve_nlp
from solvers.result import SolveResult
from solvers.stall_watch import STALLED_STATUS

REACHED_TOLERANCE = 1e-6  # |F(a_k, u_k) - a_{k+1}| above this counts as clipped


class _Layout:
    """Sizes and offsets of one stage z = [a, s, r, dq, dv] and its constraints."""

    def __init__(self, decl: ReachableCMEProblem) -> None:
        self.nm = decl.n_muscles
        self.nr = decl.residual_matrices.shape[1]
        self.nc = 0 if decl.drift is None else decl.drift.torque_matrix.shape[1]
        self.nz = 2 * self.nm + self.nr + 2 * self.nc
        self.ng = self.nr + self.nm + 2 * self.nc  # [residual, reach, velocity, position]
        self.n = decl.n_frames - 1
        self.a = slice(0, self.nm)
        self.s = slice(self.nm, 2 * self.nm)
        self.r = slice(2 * self.nm, 2 * self.nm + self.nr)
        self.dq = slice(self.r.stop, self.r.stop + self.nc)
        self.dv = slice(self.dq.stop, self.dq.stop + self.nc)

    @property
    def n_variables(self) -> int:
        return (self.n + 1) * self.nz

    @property
    def n_constraints(self) -> int:
        return self.n * self.ng + self.nr


def _reachable_range(decl, a: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The activations reachable in one frame from ``a``: the ECC ODE stepped with
    excitation 0 (``lo``) and 1 (``hi``) over the frame's substeps (eq. 3-1)."""
    h = decl.frame_dt / decl.substeps
    lo, hi = a, a
    for _ in range(decl.substeps):
        lo = decl.step(lo, 0.0, h)
        hi = decl.step(hi, 1.0, h)
    return lo, hi


def _parameter_reader(p: ca.SX):
    """``take(rows, cols=1, pattern=None)``: the next block of the parameter vector ``p``
    as a (sparse, by ``pattern``) matrix, in the order ``_parameters`` packs them."""
    offset = 0

    def take(rows: int, cols: int = 1, pattern: np.ndarray | None = None) -> ca.SX:
        nonlocal offset
        if pattern is None:
            pattern = np.ones((rows, cols), dtype=bool)
        col_idx, row_idx = np.nonzero(pattern.T)  # column-major, as CasADi stores nonzeros
        sparsity = ca.Sparsity.triplet(rows, cols, row_idx.tolist(), col_idx.tolist())
        block = ca.SX(sparsity, p[offset : offset + sparsity.nnz()])
        offset += sparsity.nnz()
        return block if cols > 1 else ca.densify(block)

    return take


def _pattern(matrices: np.ndarray) -> np.ndarray:
    """The union over frames of the nonzeros of (T, rows, cols) matrices (muscles that do not
    span a DOF have zero moment arm in every frame: about half of the entries)."""
    return np.any(matrices != 0, axis=0)


def _matrices(decl: ReachableCMEProblem) -> list[np.ndarray]:
    """The per-frame matrices entering the stage constraints, in ``_stage_functions`` order."""
    matrices = [decl.residual_matrices]
    if decl.drift is not None:
        d = decl.drift
        matrices += [d.torque_matrix, d.stiffness_matrix]
    return matrices


def _parameters(decl: ReachableCMEProblem) -> np.ndarray:
    """Per-stage numeric data, one column per frame; matrices as their pattern's nonzeros
    in column-major order (CasADi's)."""
    t = decl.n_frames

    def nonzeros(mat: np.ndarray) -> np.ndarray:
        pattern = _pattern(mat)
        return mat.transpose(0, 2, 1)[:, pattern.T]

    parts = [nonzeros(decl.residual_matrices), decl.residual_targets, decl.activation_guess]
    if decl.drift is not None:
        d = decl.drift
        parts += [
            nonzeros(d.torque_matrix),
            d.torque_target,
            nonzeros(d.stiffness_matrix),
            d.passive_stiffness,
            d.velocity_gain.transpose(0, 2, 1).reshape(t, -1),
            d.torque_gain.transpose(0, 2, 1).reshape(t, -1),
        ]
    return np.hstack(parts).T


def _stage_functions(decl: ReachableCMEProblem, lay: _Layout, n_p: int):
    """SX stage cost, stage constraint c(z, p), and their Jacobian and Hessian blocks."""
    nm, nr, nc = lay.nm, lay.nr, lay.nc
    z, p = ca.SX.sym("z", lay.nz), ca.SX.sym("p", n_p)
    a, s, r, dq, dv = z[lay.a], z[lay.s], z[lay.r], z[lay.dq], z[lay.dv]
    lo, hi = _reachable_range(decl, a)
    take = _parameter_reader(p)

    patterns = [_pattern(m) for m in _matrices(decl)]
    m_mat, b, prior = take(nr, nm, patterns[0]), take(nr), take(nm)
    cost = decl.cost.casadi_cost(a, r)
    cost = cost + decl.prior_weight**2 * ca.sumsqr(a - prior)
    constraint = [r - (ca.mtimes(m_mat, a) - b), -(lo + s * (hi - lo))]
    if nc:
        a_mat, t1 = take(nc, nm, patterns[1]), take(nc)
        s_mat, d_pass = take(nc, nm, patterns[2]), take(nc)
        v_gain, t_gain = take(nc, nc), take(nc, nc)
        torque_error = ca.mtimes(a_mat, a) - t1 + (ca.mtimes(s_mat, a) + d_pass) * dq
        constraint += [-(ca.mtimes(v_gain, dv) + ca.mtimes(t_gain, torque_error)), -dq]
        cost = cost + decl.drift.weight**2 * ca.sumsqr(dq / ca.DM(decl.drift.range_of_motion))
    c = ca.vertcat(*constraint)
    sigma, lam = ca.SX.sym("sigma"), ca.SX.sym("lam", lay.ng)
    lagrangian = sigma * cost + ca.dot(lam, c)
    return (
        ca.Function("stage_cost", [z, p], [cost]),
        ca.Function("stage_constraint", [z, p], [c]),
        ca.Function("stage_jacobian", [z, p], [ca.jacobian(c, z)]),
        ca.Function("stage_hessian", [z, p, lam, sigma], [ca.triu(ca.hessian(lagrangian, z)[0])]),
    )


def _coupling(decl: ReachableCMEProblem, lay: _Layout) -> ca.DM:
    """E: the linear dependence of stage k's constraints on z_{k+1}."""
    rows, cols, vals = [], [], []
    for k in range(lay.n):
        r0, c0 = k * lay.ng, (k + 1) * lay.nz
        for i in range(lay.nm):  # a_{k+1} - reach
            rows.append(r0 + lay.nr + i), cols.append(c0 + i), vals.append(1.0)
        for j in range(lay.nc):  # dv_{k+1} - ...;  dq_{k+1} - dq_k - dt dv_{k+1}
            rv, rq = r0 + lay.nr + lay.nm + j, r0 + lay.nr + lay.nm + lay.nc + j
            rows += [rv, rq, rq]
            cols += [c0 + lay.dv.start + j, c0 + lay.dq.start + j, c0 + lay.dv.start + j]
            vals += [1.0, 1.0, -decl.frame_dt]
    return ca.DM.triplet(rows, cols, ca.DM(vals), lay.n_constraints, lay.n_variables)


def _block_diagonal(blocks: ca.MX, width: int, count: int, last_rows: int | None) -> ca.MX:
    parts = ca.horzsplit(blocks, list(range(0, width * count + 1, width)))
    if last_rows is not None:
        parts[-1] = parts[-1][:last_rows, :]
    return ca.diagcat(*parts)


def transcribe_reachable(decl: ReachableCMEProblem) -> NonlinearProgram:
    """The stage-wise NLP of ``decl`` with its Jacobian and Hessian assembled per stage."""
    lay = _Layout(decl)
    p_value = _parameters(decl)
    cost, constraint, jacobian, hessian = _stage_functions(decl, lay, p_value.shape[0])
    t = lay.n + 1
    coupling = _coupling(decl, lay)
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
    lbx, ubx, x0 = _bounds_and_guess(decl, lay, p_value)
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


def _bounds_and_guess(decl: ReachableCMEProblem, lay: _Layout, p_value: np.ndarray):
    """Box bounds (s_N = 0, drift states start at 0) and a feasible initial point."""
    t = lay.n + 1
    lo, hi = np.full((t, lay.nz), -np.inf), np.full((t, lay.nz), np.inf)
    # a_0 in [0, upper]; later activations are in [F(a, 0), F(a, 1)], inside [0, 1], through
    # s in [0, 1]. Their own bounds would be active together with s's wherever a muscle
    # rests at 0 (F(0, 0) = 0): degenerate constraints (grasp/pronated at 1 x K*: 100
    # IPOPT iterations with them, 74 without; docs/dynamic_cmes.md).
    lo[0, lay.a], hi[0, lay.a] = 0.0, decl.upper
    lo[:, lay.s], hi[:, lay.s] = 0.0, 1.0
    excluded = decl.upper == 0.0
    lo[:, lay.a.start + np.flatnonzero(excluded)] = 0.0  # fixed at 0 throughout
    hi[:, lay.a.start + np.flatnonzero(excluded)] = 0.0
    hi[:, lay.s.start + np.flatnonzero(excluded)] = 0.0
    hi[-1, lay.s] = 0.0
    lo[0, lay.dq], hi[0, lay.dq], lo[0, lay.dv], hi[0, lay.dv] = 0.0, 0.0, 0.0, 0.0
    guess = np.zeros((t, lay.nz))
    activation = _reachable_guess(decl)
    guess[:, lay.a] = activation
    start = activation[:-1]
    low, high = (
        integrate_frame(start, np.full_like(start, u), decl.frame_dt, decl.substeps)
        for u in (0.0, 1.0)
    )
    guess[:-1, lay.s] = np.clip((activation[1:] - low) / np.maximum(high - low, 1e-12), 0, 1)
    guess[:, lay.r] = (
        np.einsum("trm,tm->tr", decl.residual_matrices, activation) - decl.residual_targets
    )
    if decl.drift is not None:
        guess[:, lay.dq.start : lay.dv.stop] = _drift_guess(decl, activation)
    return lo.ravel(), hi.ravel(), np.clip(guess, lo, hi).ravel()


def _reachable_guess(decl: ReachableCMEProblem) -> np.ndarray:
    """The guess made reachable: each a_{k+1} clipped into [F(a_k, 0), F(a_k, 1)]."""
    target = decl.activation_guess
    a = np.empty_like(target)
    a[0] = target[0]
    for k in range(len(target) - 1):
        low = integrate_frame(a[k], np.zeros_like(a[k]), decl.frame_dt, decl.substeps)
        high = integrate_frame(a[k], np.ones_like(a[k]), decl.frame_dt, decl.substeps)
        a[k + 1] = np.clip(target[k + 1], low, high)
    return a


def _drift_guess(decl: ReachableCMEProblem, activation: np.ndarray) -> np.ndarray:
    """The drift states of ``activation`` by the model's own recursion."""
    d = decl.drift
    nc = d.torque_matrix.shape[1]
    states = np.zeros((len(activation), 2 * nc))
    dq, dv = np.zeros(nc), np.zeros(nc)
    for k in range(len(activation) - 1):
        a = activation[k]
        error = d.torque_matrix[k] @ a - d.torque_target[k]
        error = error + (d.stiffness_matrix[k] @ a + d.passive_stiffness[k]) * dq
        dv = d.velocity_gain[k] @ dv + d.torque_gain[k] @ error
        dq = dq + decl.frame_dt * dv
        states[k + 1] = np.concatenate([dq, dv])
    return states


def recover_excitation(
    decl: ReachableCMEProblem, activation: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Excitations (T, m) that take a_k to a_{k+1} through the exact step, and the mask of
    frames where u in [0, 1] cannot reach a_{k+1} (should be empty at a converged solve).
    The last frame repeats the last interval's excitation."""
    u = excitation_for_step(activation[:-1], activation[1:], decl.frame_dt, decl.substeps)
    reached = integrate_frame(activation[:-1], u, decl.frame_dt, decl.substeps)
    clipped = np.abs(reached - activation[1:]) > REACHED_TOLERANCE
    return np.vstack([u, u[-1:]]), np.vstack([clipped, clipped[-1:]])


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
    lay = _Layout(decl)
    stages = np.asarray(result.x).reshape(lay.n + 1, lay.nz)
    activation = np.clip(stages[:, lay.a], 0.0, decl.upper)
    excitation, clipped = recover_excitation(decl, activation)
    result.extra["drift"] = stages[:, lay.dq] if lay.nc else None
    return activation, excitation, clipped, result
