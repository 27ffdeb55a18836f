"""The reachable-activation OCP of the dynamic CMEs by a primal-dual interior-point method
written for its structure (``solver="ipm"``).

The problem is that of :mod:`solvers.reachable` (``problems.dynamic_cme.ReachableCMEProblem``)
in the a-form: the activations a_k of the m free muscles (excluded muscles are 0 at every
frame and are left out) and, with the drift model, y_k = [dq_k, dv_k] (y_0 = 0),

    min  f = sum_k ||M_k a_k - b_k||^2 + ||w_m * a_k||^2 + w_p^2 ||a_k - g_k||^2
             [+ w_d^2 ||dq_k / ROM||^2]
    s.t. a_0 >= 0,  upper - a_0 >= 0,
         a_{k+1} - F(a_k, 0) >= 0,  F(a_k, 1) - a_{k+1} >= 0        (ECC reach, eq. 3-1)
         [y_{k+1} = Phi_k(a_k, y_k)]                                 (DriftModel)

F = ``substeps`` exponential-Euler steps of eq. 3-1 (per muscle, smooth, monotone): its
values and diagonal first and second derivatives in closed form (``ecc_range``, numpy,
all frames at once), checked against ``decl.step`` at the start of every solve (CasADi
on ``decl.step`` if they differ: 26,645 instructions per frame, 38 ms per evaluation of
grasp against about 1 ms). Without the s-form of the IPOPT transcription no bound on a_k (k >= 1) is
needed: a_{k+1} >= F(a_k, 0) >= 0 and <= F(a_k, 1) <= upper follow by induction, so no
two active constraints are parallel where a muscle rests at 0.

Method: a feasible primal-dual interior point. The slacks of the inequalities are the
constraints themselves, s = g(x) > 0 at every iterate, with multipliers z > 0; the
Lagrangian L = f + lambda' h - z' g has the exact Hessian (the constant cost Hessian, the
ECC curvature z F'' on the diagonal, the bilinear drift curvature in the (a, dq) blocks;
``curvature="gauss_newton"`` leaves the last out). Eliminating dz leaves the QP (K-1) of
:mod:`solvers.reachable_kkt`, H_k + J_g' (Z / G) J_g: per stage a dense block, a diagonal
coupling of a_k and a_{k+1}, the drift dynamics as its equality rows.

- Barrier: IPOPT's monotone (Fiacco-McCormick) update, mu falls by min(0.2 mu, mu^1.5)
  once the barrier problem's error is <= 10 mu, down to tol / 10; mu_0 = 0.01, not
  IPOPT's 0.1: the start (the sequential solution) is near the optimum. Measured on grasp
  and wrist_ps at 1 x K* (docs/dynamic_cmes.md): 40 and 47 iterations against 46 and 55
  at 0.1 (0.001: 42 and 47; 1e-4: 47 and 49), the objectives equal to 1e-9; z_0 = mu_0 / s
  instead of 1 (centred) took 54-92; theta_mu 1.2-1.3 or kappa_mu 0.1 no fewer.
  (Mehrotra's predictor-corrector was tried first: on grasp it drove mu to 1e-11 while
  the dual infeasibility was 1e-3, and the iterates jammed at the boundary with an
  objective 6% (1 x K*) and 9% (drift off) above IPOPT's, docs/dynamic_cmes.md.)
- Fraction to the boundary tau = max(0.99, 1 - mu) on the linearised g and on z
  (separate primal and dual step lengths), and in the line search on the nonlinear g:
  a trial needs g(x_trial) > (1 - tau) g(x).
- Line search: backtracking on the merit f - mu sum log g + nu ||h||_1 (nu >= 1.1 x the
  drift multipliers), Armijo on its predicted decrease. The ECC constraints hold at every
  iterate. With the drift model the trial point is a nonlinear forward pass with the
  Riccati feedback (as in DDP, ``RiccatiKKT.rollout``) that closes the drift rows' gaps
  by the factor 1 - alpha (as Crocoddyl's feasibility-driven DDP does), from drift
  states 0. Measured: an l1-merit line search on the plain Newton step, with
  second-order corrections, stalled on grasp at steps of 1e-2 (the bilinear term's
  second-order error is large); a feasible start (the guess's open-loop drift) took 69
  iterations on grasp and failed on wrist_ps, whose open-loop drift costs 1e8 times the
  optimum; with the gaps, 46 and 55 iterations.
- Inertia correction: a factorisation that is not positive definite (a Riccati pivot, or
  ``dpbtrf``) is retried with delta I added to H, delta from 1e-8 (or a third of the last
  one) up by x10; above 1e10 the solve stops as ``"Search_Direction_Failure"``.

The linear solve (``linear_solver="auto"``): without drift the banded Cholesky of
``BandedKKT`` (one LAPACK ``dpbtrf``, bandwidth m), with drift the Riccati recursion of
``RiccatiKKT`` (the only one of the two that keeps the drift's structure). Measured side by
side on the KKT systems of grasp at 1 x K* (docs/dynamic_cmes.md, "An interior point for the
reachable OCP", at load 6.6 on 2 cores): without drift the banded factorisation takes
20 ms and its solve 0.3 ms against the Riccati recursion's 50 and 13 ms; with drift the
Riccati recursion takes 84 and 17 ms; SuperLU on the assembled sparse KKT matrix 290 ms
(drift off) and 1,180 ms (drift on) per factorisation. The Riccati recursion has one
Cholesky, one explicit inverse and four BLAS products per stage, about 650k flops. In
numpy about half of its time was Python around those calls (variants with triangular
solves or a symmetric rank-k update, fewer flops, took the same 22 ms on grasp), and the
recursion in plain C loops was slower (48 against 25 ms drift off, 88 against 40 ms with
drift); so it runs as a C stage loop that calls scipy's BLAS and LAPACK
(``solvers.reachable_riccati_native``, where a C compiler works; numpy otherwise): 13
against 23 ms CPU per factorisation of grasp, side by side in one process. Its solve and
the line search's rollout (K-4) are plain C matrix-vector loops beside it.

Stopping: the constraint violation (a in [F(a,0), F(a,1)], the drift rows, a_0's box) at
most ``primal_tol`` (1e-9, units of a), the dual infeasibility |grad L|_inf and the
complementarity max(g z) at most ``tol`` (1e-11) on the objective scaled by 1 / its node
cost at the initial point; or, feasible and complementary, the Newton decrement
|r_d' dx| <= tol x the scaled objective (the dual infeasibility has a roundoff floor,
about 1e-6 on grasp's first 20 frames at "any"; the message says which test stopped it).
tol = 1e-11 rather than 1e-9: at 1e-9 the barrier's bias left the objective 2.8e-6 above
IPOPT's at tol 1e-10 on grasp at 1 x K*, at 1e-11 7e-7 (5 more iterations). A solve that
stops otherwise is a failure, with the reason in ``status``.
"""

from __future__ import annotations

import time
from typing import Any, Literal

import casadi as ca
import numpy as np

from ocp.muscle import ACTIVATION_TIME, DEACTIVATION_TIME
from ocp.native.blas import blas_threads
from problems.dynamic_cme import ReachableCMEProblem
from problems.reachable_stage import (
    StageParameters,
    drift_position,
    drift_velocity,
    recover_excitation,
)
from solvers.reachable_kkt import BandedKKT, RiccatiKKT, StageKKT
from solvers.result import SolveResult

__all__ = ["IPM_PRIMAL_TOL", "IPM_TOL", "ReachableNLP", "ecc_range", "solve_reachable_ipm"]

IPM_TOL = 1e-11  # dual infeasibility, complementarity (objective scaled by 1 / initial node cost)
IPM_PRIMAL_TOL = 1e-9  # constraint violation, units of a
KAPPA_EPSILON, KAPPA_MU, THETA_MU = 10.0, 0.2, 1.5  # IPOPT's monotone barrier update
MU_INIT = 0.01  # the first barrier parameter (IPOPT's default is 0.1)
TAU_MIN, TAU_MAX = 0.99, 1.0 - 1e-6  # fraction to the boundary: a slack never reaches 0
INTERIOR_PUSH = 0.01  # the initial point: this fraction of each reachable interval inside it
ARMIJO, MAX_TRIALS = 1e-4, 40
DELTA_MIN = 1e-8  # the first inertia correction tried
LinearSolver = Literal["auto", "riccati", "banded"]


def _ecc_range_function(decl: ReachableCMEProblem) -> ca.Function:
    """a (m,) -> F(a, 0), F(a, 1) and their first and second derivatives by CasADi from
    ``decl.step`` (diagonal, so the directional derivative along ones is the diagonal)."""
    m = decl.n_muscles
    a = ca.SX.sym("a", m)
    h = decl.frame_dt / decl.substeps
    lo, hi = a, a
    for _ in range(decl.substeps):
        lo = decl.step(lo, 0.0, h)
        hi = decl.step(hi, 1.0, h)
    ones = ca.DM.ones(m)
    dlo, dhi = ca.jtimes(lo, a, ones), ca.jtimes(hi, a, ones)
    ddlo, ddhi = ca.jtimes(dlo, a, ones), ca.jtimes(dhi, a, ones)
    return ca.Function("ecc_range", [a], [lo, hi, dlo, dhi, ddlo, ddhi])


def ecc_range(a: np.ndarray, frame_dt: float, substeps: int) -> tuple[np.ndarray, ...]:
    """F(a, 0), F(a, 1) and their first and second derivatives in a, elementwise.

    One step of eq. 3-1 (``ocp.muscle.integrate_activation``) with u held at 0 is
    a' = a exp(-h (0.5 + 1.5 a) / t_d) (the falling branch), with u = 1 it is
    a' = 1 + (a - 1) exp(-h / (t_a (0.5 + 1.5 a))) (the rising branch); ``substeps``
    steps of h = frame_dt / substeps are composed by second-order forward differentiation.
    Each uses its one branch for every a, also where an iterate of the interior point has
    a < 0 (where the forward simulator would switch branch: a kink in F(., 0) at 0 that
    stalled the Newton steps of muscles resting at 0). On [0, 1] it is ``decl.step``
    exactly (``solve_reachable_ipm`` checks that, and else uses CasADi on ``decl.step``).
    """
    h = frame_dt / substeps
    c0, c1 = 0.5 * h / DEACTIVATION_TIME, 1.5 * h / DEACTIVATION_TIME
    k = 1.5 * h / ACTIVATION_TIME
    out = []
    for rising in (False, True):
        v, v1, v2 = a.copy(), np.ones_like(a), np.zeros_like(a)
        for _ in range(substeps):
            if rising:
                w = 0.5 + 1.5 * v
                e = np.exp(-h / (ACTIVATION_TIME * w))
                e1 = e * k / w**2
                e2 = e1 * (k / w**2 - 3.0 / w)
                g, g1, g2 = 1.0 + (v - 1.0) * e, e + (v - 1.0) * e1, 2.0 * e1 + (v - 1.0) * e2
            else:
                e = np.exp(-c0 - c1 * v)
                g, g1, g2 = v * e, e * (1.0 - c1 * v), -c1 * e * (2.0 - c1 * v)
            v, v1, v2 = g, g1 * v1, g2 * v1**2 + g1 * v2
        out.append((v, v1, v2))
    (lo, dlo, ddlo), (hi, dhi, ddhi) = out
    return lo, hi, dlo, dhi, ddlo, ddhi


def _numpy_matches(decl: ReachableCMEProblem) -> bool:
    """Whether ``ecc_range`` is ``decl.step`` (values and derivatives) on [0, 1]."""
    m = decl.n_muscles
    grid = np.linspace(0.0, 1.0, 7)
    fn = _ecc_range_function(decl)
    for point in grid:
        a = np.full(m, point)
        # the step's branch switches at a = u (F(., 0) at 0, F(., 1) at 1): values only
        ref = [np.asarray(v).ravel() for v in fn(a)]
        mine = ecc_range(a, decl.frame_dt, decl.substeps)
        count = 2 if point in (0.0, 1.0) else 6
        for r, v in zip(ref[:count], mine[:count], strict=True):
            if not np.allclose(r, v, rtol=1e-10, atol=1e-12):
                return False
    return True


class ReachableNLP:
    """The a-form NLP of ``decl`` as numpy arrays: values and derivatives per stage.

    Attributes: ``free`` (indices of the non-excluded muscles), ``m`` (their number),
    ``nc`` (cDOFs, 0 without drift), ``nx`` = m + 2 nc, ``t`` (frames), ``scale`` (the
    objective multiplier, 1 / f at the initial point).
    """

    def __init__(self, decl: ReachableCMEProblem) -> None:
        self.decl = decl
        self.free = np.flatnonzero(decl.upper > 0)
        self.m = self.free.size
        self.t = decl.n_frames
        self.nc = 0 if decl.drift is None else decl.drift.torque_matrix.shape[1]
        self.nx = self.m + 2 * self.nc
        self.upper = decl.upper[self.free]
        self.mat = decl.residual_matrices[:, :, self.free]
        self.target = decl.residual_targets
        self.guess = decl.activation_guess[:, self.free]
        self.wm2 = decl.cost.metabolic_diagonal()[self.free] ** 2
        self.wp2 = decl.prior_weight**2
        gram = np.einsum("tri,trj->tij", self.mat, self.mat)
        idx = np.arange(self.m)
        gram[:, idx, idx] += self.wm2 + self.wp2
        self.cost_hessian = np.zeros((self.t, self.nx, self.nx))
        self.cost_hessian[:, : self.m, : self.m] = 2.0 * gram
        if self.nc:
            d = decl.drift
            self.wd2 = d.weight**2 / d.range_of_motion**2
            j = self.m + np.arange(self.nc)
            self.cost_hessian[:, j, j] = 2.0 * self.wd2
            self.a_mat = d.torque_matrix[:, :, self.free]
            self.s_mat = d.stiffness_matrix[:, :, self.free]
            tg = d.torque_gain[:-1]
            # the second-order term of Phi_k (``drift_bilinear``, RiccatiKKT.rollout (K-4))
            self.drift_bilinear = (
                np.concatenate([decl.frame_dt * tg, tg], axis=1),
                self.s_mat[:-1],
            )
        self.closed_form = _numpy_matches(decl)
        if not self.closed_form:
            ecc = _ecc_range_function(decl)
            self._ecc = ecc.map(self.t - 1)
        self.scale = 1.0

    # --- values -----------------------------------------------------------------------
    def full_activation(self, a: np.ndarray) -> np.ndarray:
        out = np.zeros((a.shape[0], self.decl.n_muscles))
        out[:, self.free] = a
        return out

    def ecc(self, a: np.ndarray) -> tuple[np.ndarray, ...]:
        """F(a_k, 0), F(a_k, 1) and derivatives for k = 0..N-1, each (N, m)."""
        if self.closed_form:
            return ecc_range(a[:-1], self.decl.frame_dt, self.decl.substeps)
        full = self.full_activation(a[:-1]).T
        return tuple(np.asarray(v).T[:, self.free] for v in self._ecc(full))

    def reachable_guess(self, push: float = 0.0) -> np.ndarray:
        """The activation guess with each a_{k+1} clipped into its reachable interval,
        ``push`` of the interval's width inside it (and of ``upper`` for a_0)."""
        a = np.empty_like(self.guess)
        a[0] = np.clip(self.guess[0], push * self.upper, (1.0 - push) * self.upper)
        for k in range(self.t - 1):
            lo, hi = (v[0] for v in self.ecc(a[k : k + 2])[:2])
            width = hi - lo
            a[k + 1] = np.clip(self.guess[k + 1], lo + push * width, hi - push * width)
        return a

    def drift_states(self, a: np.ndarray) -> np.ndarray:
        """y_k = [dq_k, dv_k] of ``a`` by the drift recursion (y_0 = 0), (T, 2 nc)."""
        y = np.zeros((self.t, 2 * self.nc))
        for k in range(self.t - 1 if self.nc else 0):
            y[k + 1] = self.drift_step(k, a[k], y[k])
        return y

    def drift_parameters(self, k: int | slice) -> StageParameters:
        """The drift data of frame ``k`` over the free muscles, for the one declaration of
        the recursion (``problems.reachable_stage.drift_velocity``, ``drift_position``); a
        slice of frames gives a leading stage axis, with the vectors as columns."""
        d = self.decl.drift
        column = (lambda v: v[..., None]) if isinstance(k, slice) else (lambda v: v)
        return StageParameters(
            None, None, None,
            torque_matrix=self.a_mat[k],
            torque_target=column(d.torque_target[k]),
            stiffness_matrix=self.s_mat[k],
            passive_stiffness=column(d.passive_stiffness[k]),
            velocity_gain=d.velocity_gain[k],
            torque_gain=d.torque_gain[k],
        )  # fmt: skip

    def drift_step(self, k: int, a: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Phi_k(a_k, y_k) = y_{k+1}, the drift recursion of frame ``k``."""
        dq, dv = y[: self.nc], y[self.nc :]
        dv_next = drift_velocity(self.drift_parameters(k), a, dq, dv)
        return np.concatenate([drift_position(dq, dv_next, self.decl.frame_dt), dv_next])

    def objective(self, a: np.ndarray, y: np.ndarray) -> float:
        """f (unscaled)."""
        r = np.einsum("trm,tm->tr", self.mat, a) - self.target
        f = np.sum(r**2) + np.sum(self.wm2 * a**2) + self.wp2 * np.sum((a - self.guess) ** 2)
        if self.nc:
            f += np.sum(self.wd2 * y[:, : self.nc] ** 2)
        return float(f)

    def node_cost(self, a: np.ndarray) -> float:
        """The static CME cost sum_k ||M_k a_k - b_k||^2 + ||w_m * a_k||^2 (eq. 3-9, 3-10
        rows): its inverse at the initial point scales the objective (as the SQP's
        ``objective_scale``; the drift term of a poor initial point can be 1e5 times the
        optimum and would make the dual tolerance meaningless)."""
        r = np.einsum("trm,tm->tr", self.mat, a) - self.target
        return float(np.sum(r**2) + np.sum(self.wm2 * a**2))

    def gradient(self, a: np.ndarray, y: np.ndarray) -> np.ndarray:
        """grad f (unscaled), (T, nx)."""
        r = np.einsum("trm,tm->tr", self.mat, a) - self.target
        g = np.zeros((self.t, self.nx))
        g[:, : self.m] = 2.0 * (
            np.einsum("trm,tr->tm", self.mat, r) + self.wm2 * a + self.wp2 * (a - self.guess)
        )
        if self.nc:
            g[:, self.m : self.m + self.nc] = 2.0 * self.wd2 * y[:, : self.nc]
        return g

    def inequalities(self, a: np.ndarray, lo: np.ndarray, hi: np.ndarray):
        """g_lo, g_hi (T, m): row 0 the box of a_0, row k+1 the reach of a_{k+1}."""
        g_lo = np.vstack([a[:1], a[1:] - lo])
        g_hi = np.vstack([self.upper - a[:1], hi - a[1:]])
        return g_lo, g_hi

    def drift_all(self, a: np.ndarray, y: np.ndarray):
        """h_k = y_{k+1} - Phi_k(a_k, y_k) (N, 2 nc), E_k = dPhi_k/dx_k (N, 2 nc, nx) and the
        curvature weights' matrices S_k (N, nc, m)."""
        d, nc, m, dt = self.decl.drift, self.nc, self.m, self.decl.frame_dt
        n = self.t - 1
        ak, dq, dv = a[:-1], y[:-1, :nc], y[:-1, nc:]
        par = self.drift_parameters(slice(0, n))
        dv_next = drift_velocity(par, ak[..., None], dq[..., None], dv[..., None])[..., 0]
        h = y[1:] - np.concatenate([drift_position(dq, dv_next, dt), dv_next], axis=1)
        # the derivatives: d tau / d dq = S a + dtau_pass/dq, d tau / d a = A + dq * S
        s_a = np.einsum("tcm,tm->tc", self.s_mat[:-1], ak) + d.passive_stiffness[:-1]
        tg, vg = d.torque_gain[:-1], d.velocity_gain[:-1]
        g_a = self.a_mat[:-1] + dq[:, :, None] * self.s_mat[:-1]  # d tau / d a
        e_v = np.zeros((n, nc, self.nx))
        e_v[:, :, :m] = np.einsum("tij,tjm->tim", tg, g_a)
        e_v[:, :, m : m + nc] = tg * s_a[:, None, :]
        e_v[:, :, m + nc :] = vg
        e_q = dt * e_v
        e_q[:, :, m : m + nc] += np.eye(nc)
        return h, np.concatenate([e_q, e_v], axis=1)


def _step_to_boundary(v: np.ndarray, dv: np.ndarray, tau: float) -> float:
    """The largest alpha in (0, 1] with v + alpha dv >= (1 - tau) v."""
    neg = dv < 0
    if not np.any(neg):
        return 1.0
    return float(min(1.0, np.min(-tau * v[neg] / dv[neg])))


class _Timer:
    def __init__(self) -> None:
        self.seconds = {"function": 0.0, "kkt": 0.0}

    def add(self, key: str, start: float) -> None:
        self.seconds[key] += time.perf_counter() - start


def solve_reachable_ipm(
    decl: ReachableCMEProblem,
    max_iter: int = 100,
    tol: float = IPM_TOL,
    primal_tol: float = IPM_PRIMAL_TOL,
    linear_solver: LinearSolver = "auto",
    curvature: Literal["exact", "gauss_newton"] = "exact",
) -> tuple[np.ndarray, np.ndarray, np.ndarray, SolveResult]:
    """Activations, excitations, clipped mask and the interior-point result of ``decl``.

    Parameters
    ----------
    decl : the declared reachable-activation problem.
    max_iter : interior-point iterations.
    tol : dual infeasibility and complementarity of the scaled problem (the objective
        times 1 / its node cost at the initial point).
    primal_tol : constraint violation, in units of a.
    linear_solver : ``"riccati"``, ``"banded"`` (drift off only) or ``"auto"`` (banded
        without drift, Riccati with it).
    curvature : ``"exact"`` (the Hessian of the Lagrangian) or ``"gauss_newton"`` (the
        drift model's bilinear curvature left out; measured: the same optimum on grasp,
        59 iterations against 64 at tol 1e-9).

    Returns
    -------
    tuple : activation (T, n_muscles), excitation (T, n_muscles), clipped (T, n_muscles),
        SolveResult with ``solver="ipm"``, status ``"Solve_Succeeded"`` (the only success),
        ``"Maximum_Iterations_Exceeded"``, ``"Search_Direction_Failure"`` (inertia
        correction gave up), ``"Line_Search_Failure"`` or ``"Non_Finite"``; the
        objective (unscaled), the primal residual (the constraint violation), and in
        ``extra`` the tolerance, the drift states, the final primal / dual /
        complementarity measures and seconds split into function evaluation, KKT
        (assembly, factorisation and solves) and the rest (``seconds``).

    Raises
    ------
    ValueError : ``linear_solver="banded"`` with the drift model on, or an unknown one.
    """
    if linear_solver not in ("auto", "riccati", "banded"):
        raise ValueError(f"linear_solver: {linear_solver!r}; allowed: auto, riccati, banded")
    if linear_solver == "banded" and decl.drift is not None:
        raise ValueError("linear_solver: 'banded' needs the drift model off; use riccati")
    t0 = time.perf_counter()
    nlp = ReachableNLP(decl)
    use_banded = linear_solver == "banded" or (linear_solver == "auto" and nlp.nc == 0)
    factor = BandedKKT.factor if use_banded else RiccatiKKT.factor
    a = nlp.reachable_guess(INTERIOR_PUSH)
    y = np.zeros((nlp.t, 2 * nlp.nc))  # drift gaps closed by the iterations (``_trial``)
    nlp.scale = 1.0 / max(nlp.node_cost(a), 1e-300)
    t1 = time.perf_counter()
    state = _IPMState(nlp, a, y)
    loop = _Loop(nlp, state, factor, tol, primal_tol, curvature)
    with blas_threads(1):  # small dense blocks: threads only spin (ocp/native/blas.py)
        status, iterations = loop.run(max_iter)
    t2 = time.perf_counter()
    activation_free, y = state.a, state.y
    objective = nlp.objective(activation_free, y)
    activation = np.clip(nlp.full_activation(activation_free), 0.0, decl.upper)
    x = np.hstack([activation, y]).ravel()
    seconds = dict(loop.timer.seconds)
    seconds["other"] = (t2 - t1) - sum(seconds.values())
    result = SolveResult(
        x=x,
        status=status,
        success=status == "Solve_Succeeded",
        solver="ipm",
        objective=objective,
        primal_residual=loop.violation,
        iterations=iterations,
        solve_seconds=t2 - t1,
        setup_seconds=t1 - t0,
        message=loop.message,
        extra={
            "tolerance": tol,
            "primal_tolerance": primal_tol,
            "linear_solver": "banded" if use_banded else "riccati",
            "measures": loop.measures,
            "seconds": seconds,
            "factorisations": loop.factorisations,
            "log": loop.log,
            "drift": y[:, : nlp.nc] if nlp.nc else None,
        },
    )
    excitation, clipped = recover_excitation(decl, activation)
    return activation, excitation, clipped, result


class _IPMState:
    """The iterate: a (T, m), y (T, 2 nc), slacks and multipliers of g_lo, g_hi (T, m),
    lambda (N, 2 nc)."""

    def __init__(self, nlp: ReachableNLP, a: np.ndarray, y: np.ndarray) -> None:
        self.a, self.y = a, y
        lo, hi = nlp.ecc(a)[:2]
        self.s_lo, self.s_hi = nlp.inequalities(a, lo, hi)  # s = g(x) > 0: a feasible IPM
        self.z_lo, self.z_hi = np.ones_like(self.s_lo), np.ones_like(self.s_hi)
        self.lam = np.zeros((nlp.t - 1, 2 * nlp.nc))


class _Loop:
    """One interior-point solve (see the module docstring)."""

    def __init__(self, nlp, state, factor, tol, primal_tol, curvature) -> None:
        self.nlp, self.st, self.factor = nlp, state, factor
        self.curvature, self.mu = curvature, MU_INIT
        self.cost_hessian = nlp.scale * nlp.cost_hessian  # constant: scaled once
        self.tol, self.primal_tol = tol, primal_tol
        self.timer = _Timer()
        self.delta_last = 0.0
        self.tau = TAU_MIN
        self.fac = None
        self.nu = 1.0  # the l1 penalty of the drift rows' gaps
        self.violation = np.nan
        self.message = ""
        self.measures: dict[str, float] = {}
        self.factorisations = 0
        self.log: list[dict[str, float]] = []

    # --- evaluation ---------------------------------------------------------------------
    def evaluate(self, a: np.ndarray, y: np.ndarray) -> dict[str, Any]:
        nlp = self.nlp
        start = time.perf_counter()
        lo, hi, dlo, dhi, ddlo, ddhi = nlp.ecc(a)
        g_lo, g_hi = nlp.inequalities(a, lo, hi)
        ev = {"g_lo": g_lo, "g_hi": g_hi, "dlo": dlo, "dhi": dhi, "ddlo": ddlo, "ddhi": ddhi}
        ev["f"] = nlp.scale * nlp.objective(a, y)
        ev["grad"] = nlp.scale * nlp.gradient(a, y)
        if nlp.nc:
            ev["h"], ev["E"] = nlp.drift_all(a, y)
        else:
            ev["h"], ev["E"] = np.zeros((nlp.t - 1, 0)), np.zeros((nlp.t - 1, 0, nlp.nx))
        self.timer.add("function", start)
        return ev

    def jg_transpose(self, ev, w_lo: np.ndarray, w_hi: np.ndarray) -> np.ndarray:
        """J_g' w on the a-part, (T, m)."""
        out = w_lo - w_hi
        out[:-1] += -ev["dlo"] * w_lo[1:] + ev["dhi"] * w_hi[1:]
        return out

    def jg(self, ev, da: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """J_g da: the change of g_lo, g_hi."""
        d_lo = da.copy()
        d_lo[1:] -= ev["dlo"] * da[:-1]
        d_hi = -da
        d_hi[1:] += ev["dhi"] * da[:-1]
        return d_lo, d_hi

    def dual_residual(self, ev, st) -> np.ndarray:
        """grad f + J_h' lambda - J_g' z, (T, nx) (the y_0 part zero: fixed)."""
        nlp, m = self.nlp, self.nlp.m
        r = ev["grad"].copy()
        if nlp.nc:
            r[1:, m:] += st.lam
            r[:-1] -= np.einsum("tix,ti->tx", ev["E"], st.lam)
            r[0, m:] = 0.0
        r[:, :m] -= self.jg_transpose(ev, st.z_lo, st.z_hi)
        return r

    def violation_of(self, ev) -> float:
        neg = max(float(np.max(-ev["g_lo"])), float(np.max(-ev["g_hi"])), 0.0)
        return max(neg, float(np.max(np.abs(ev["h"]), initial=0.0)))

    # --- the Newton system ----------------------------------------------------------------
    def hessian_blocks(self, ev, st):
        """H_k (T, nx, nx) of the condensed system and the coupling C_k (N, m)."""
        nlp, m, nc = self.nlp, self.nlp.m, self.nlp.nc
        h = self.cost_hessian.copy()
        sig_lo, sig_hi = st.z_lo / st.s_lo, st.z_hi / st.s_hi
        diag = sig_lo + sig_hi
        diag[:-1] += sig_lo[1:] * ev["dlo"] ** 2 + sig_hi[1:] * ev["dhi"] ** 2
        diag[:-1] += st.z_lo[1:] * ev["ddlo"] - st.z_hi[1:] * ev["ddhi"]
        idx = np.arange(m)
        h[:, idx, idx] += diag
        coupling = -(sig_lo[1:] * ev["dlo"] + sig_hi[1:] * ev["dhi"])
        if nc and self.curvature == "exact":
            d = nlp.decl.drift
            dt = nlp.decl.frame_dt
            lam_q, lam_v = st.lam[:, :nc], st.lam[:, nc:]
            omega = np.einsum("tji,tj->ti", d.torque_gain[:-1], lam_v + dt * lam_q)
            cross = -nlp.s_mat[:-1].transpose(0, 2, 1) * omega[:, None, :]  # (N, m, nc)
            h[:-1, :m, m : m + nc] += cross
            h[:-1, m : m + nc, :m] += cross.transpose(0, 2, 1)
        return h, coupling

    def factorise(self, h: np.ndarray, coupling: np.ndarray, e: np.ndarray):
        """The factorisation of H + delta I with the smallest delta tried that is positive
        definite (None: gave up at 1e10). After an iteration that needed delta > 0 the
        first try is a third of it (not 0): on grasp at 1 x K* 39 of 108 factorisations
        were failed tries at 0."""
        nlp = self.nlp
        idx = np.arange(nlp.nx)
        delta = self.delta_last / 3 if self.delta_last / 3 >= DELTA_MIN else 0.0
        while True:
            hd = h
            if delta > 0:
                hd = h.copy()
                hd[:, idx, idx] += delta
            self.factorisations += 1
            fac = self.factor(StageKKT(hd, coupling, e, nlp.m))
            if fac is not None:
                self.delta_last = delta
                return fac
            delta = DELTA_MIN if delta == 0.0 else 10.0 * delta
            if delta > 1e10:
                return None

    def direction(self, fac, ev, st, r_d, rc_lo, rc_hi):
        """(dx, ds_lo, ds_hi, dz_lo, dz_hi, dlam): the Newton step of the primal-dual
        equations for the complementarity residuals rc = s z - mu, with s = g(x) (so the
        slack rows g - s vanish and ds = J_g dx) and the drift rows' residual h."""
        m = self.nlp.m
        q = r_d.copy()
        q[:, :m] += self.jg_transpose(ev, rc_lo / st.s_lo, rc_hi / st.s_hi)
        dx, dlam = fac.solve(q, -ev["h"])
        ds_lo, ds_hi = self.jg(ev, dx[:, :m])
        dz_lo = -(rc_lo + st.z_lo * ds_lo) / st.s_lo
        dz_hi = -(rc_hi + st.z_hi * ds_hi) / st.s_hi
        return dx, ds_lo, ds_hi, dz_lo, dz_hi, dlam

    # --- the loop ----------------------------------------------------------------------
    def barrier_error(self, dual: float, comp_lo: np.ndarray, comp_hi: np.ndarray) -> float:
        """The optimality error of the barrier problem at mu (IPOPT's E_mu)."""
        return max(
            self.measures["primal"], dual,
            float(np.max(np.abs(comp_lo - self.mu))), float(np.max(np.abs(comp_hi - self.mu))),
        )  # fmt: skip

    def run(self, max_iter: int) -> tuple[str, int]:
        nlp, st = self.nlp, self.st
        ev = self.evaluate(st.a, st.y)
        for it in range(max_iter + 1):
            r_d = self.dual_residual(ev, st)
            self.violation = self.violation_of(ev)
            comp_lo, comp_hi = st.s_lo * st.z_lo, st.s_hi * st.z_hi
            dual = float(np.max(np.abs(r_d)))
            comp = max(float(comp_lo.max()), float(comp_hi.max()))
            self.measures = {"primal": self.violation, "dual": dual, "complementarity": comp}
            if not all(np.isfinite(v) for v in self.measures.values()) or not np.isfinite(ev["f"]):
                self.message = "non-finite iterate"
                return "Non_Finite", it
            feasible = self.violation <= self.primal_tol and comp <= self.tol
            if feasible and dual <= self.tol:
                return "Solve_Succeeded", it
            # monotone barrier (Fiacco-McCormick): mu falls once its barrier problem is solved
            while (
                self.barrier_error(dual, comp_lo, comp_hi) <= KAPPA_EPSILON * self.mu
                and self.mu > self.tol / 10
            ):
                self.mu = max(self.tol / 10, min(KAPPA_MU * self.mu, self.mu**THETA_MU))
            start = time.perf_counter()
            h, coupling = self.hessian_blocks(ev, st)
            fac = self.factorise(h, coupling, ev["E"])
            if fac is None:
                self.timer.add("kkt", start)
                self.message = "inertia correction above 1e10"
                return "Search_Direction_Failure", it
            self.fac = fac
            d = self.direction(fac, ev, st, r_d, comp_lo - self.mu, comp_hi - self.mu)
            self.timer.add("kkt", start)
            # the Newton decrement |r_d' dx|: what the full step would still change in the
            # (scaled) objective. The dual residual has a roundoff floor of about 1e-16 times
            # its terms (2 scale M' M a: 1e-6 on grasp's first 20 frames at "any"), which
            # the decrement does not: the solve also stops when it is <= tol x objective
            decrement = abs(float(np.sum(r_d * d[0])))
            self.measures["decrement"] = decrement
            if feasible and decrement <= self.tol * abs(ev["f"]):
                self.message = (
                    f"dual infeasibility {dual:.1e} above tol; Newton decrement "
                    f"{decrement:.1e} <= tol x objective"
                )
                return "Solve_Succeeded", it
            if it == max_iter:
                return "Maximum_Iterations_Exceeded", it
            dx, ds_lo, ds_hi, dz_lo, dz_hi, dlam = d
            self.tau = min(max(TAU_MIN, 1.0 - self.mu), TAU_MAX)
            alpha_max = min(
                _step_to_boundary(st.s_lo, ds_lo, self.tau),
                _step_to_boundary(st.s_hi, ds_hi, self.tau),
            )
            alpha_dual = min(
                _step_to_boundary(st.z_lo, dz_lo, self.tau),
                _step_to_boundary(st.z_hi, dz_hi, self.tau),
            )
            step = self.line_search(ev, st, d, alpha_max)
            if step is None:
                self.message = f"no acceptable step at iteration {it}"
                return "Line_Search_Failure", it
            alpha, ev, trials, step_x = step
            self.log.append(
                {"mu": self.mu, "primal": self.violation, "dual": dual, "complementarity": comp,
                 "alpha_primal": alpha, "alpha_dual": alpha_dual, "delta": self.delta_last,
                 "trials": trials}
            )  # fmt: skip
            st.a = st.a + step_x[:, : nlp.m]
            if nlp.nc:
                st.y = st.y + step_x[:, nlp.m :]
            st.s_lo, st.s_hi = ev["g_lo"], ev["g_hi"]  # the slacks are the constraints
            st.z_lo, st.z_hi = st.z_lo + alpha_dual * dz_lo, st.z_hi + alpha_dual * dz_hi
            st.lam = st.lam + alpha_dual * dlam
        return "Maximum_Iterations_Exceeded", max_iter

    def barrier_objective(self, ev, g_lo: np.ndarray, g_hi: np.ndarray) -> float:
        """phi_mu = f - mu sum log g (scaled objective)."""
        return float(ev["f"] - self.mu * (np.sum(np.log(g_lo)) + np.sum(np.log(g_hi))))

    def line_search(self, ev, st, d, alpha_max: float):
        """Backtracking (halving, at most ``MAX_TRIALS``) from the fraction-to-boundary
        step on the barrier objective, Armijo with eta = 1e-4 on its predicted decrease.
        A trial must keep every g > (1 - tau) g_current (the nonlinear fraction to the
        boundary): the iterates stay strictly feasible. Returns (alpha, the trial's
        evaluation, trials, the primal step taken) or None."""
        dx, ds_lo, ds_hi, dlam = d[0], d[1], d[2], d[5]
        if dlam.size:  # the l1 penalty exceeds the drift multipliers
            self.nu = max(self.nu, 1.1 * float(np.max(np.abs(st.lam + dlam))))
        gaps = float(np.sum(np.abs(ev["h"])))
        phi0 = self.barrier_objective(ev, st.s_lo, st.s_hi) + self.nu * gaps
        slope = (
            float(np.sum(ev["grad"] * dx))
            - self.mu * float(np.sum(ds_lo / st.s_lo) + np.sum(ds_hi / st.s_hi))
            - self.nu * gaps
        )
        floor = 1.0 - self.tau
        alpha = alpha_max
        for trials in range(1, MAX_TRIALS + 1):
            with np.errstate(all="ignore"):  # a diverging trial is rejected below
                trial, step_x = self._trial(st, ev, dx, alpha)
                g_lo, g_hi = trial["g_lo"], trial["g_hi"]
                interior = bool(np.all(g_lo > floor * st.s_lo) and np.all(g_hi > floor * st.s_hi))
                phi = np.inf
                if interior:
                    phi = self.barrier_objective(trial, g_lo, g_hi)
                    phi += self.nu * float(np.sum(np.abs(trial["h"])))
            if np.isfinite(phi) and (slope >= 0 or phi <= phi0 + ARMIJO * alpha * slope):
                return alpha, trial, trials, step_x
            alpha *= 0.5
        return None

    def _trial(self, st, ev, dx: np.ndarray, alpha: float):
        """The trial point's evaluation and primal step. With the drift model the trial is
        a nonlinear forward pass with the Riccati feedback (``RiccatiKKT.rollout``, as in
        DDP) that closes the drift rows' gaps h by the factor 1 - alpha (as in Crocoddyl's
        feasibility-driven DDP): y_{k+1} = Phi_k(a_k, y_k) + (1 - alpha) h_k. Started from
        y = 0 (not the open-loop drift of the guess, 1e8 times the optimum's cost on
        wrist_ps), the unstable drift is never integrated open loop; the l1 merit of the
        plain Newton step, even with second-order corrections, stalled grasp at steps of
        1e-2, because the bilinear term's second-order error is large."""
        nlp, m = self.nlp, self.nlp.m
        if not nlp.nc:
            step = alpha * dx
            return self.evaluate(st.a + step, st.y), step
        # Phi_k(a_k + da, y_k + dy) + (1 - alpha) h_k - y_{k+1} = E_k dx - alpha h_k + the
        # bilinear term of the stiffness rows (exactly: Phi_k is bilinear in a and dq)
        start = time.perf_counter()
        step = self.fac.rollout(alpha, dx[0, :m], -alpha * ev["h"], nlp.drift_bilinear)
        self.timer.add("function", start)
        return self.evaluate(st.a + step[:, :m], st.y + step[:, m:]), step
