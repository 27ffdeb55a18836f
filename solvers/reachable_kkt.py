"""The Newton system of the reachable OCP's interior-point method, solved by its structure.

After the inequality slacks and multipliers are eliminated (``solvers.reachable_ipm``),
every Newton step of the interior point is the equality-constrained QP

    min  sum_k 1/2 x_k' H_k x_k + q_k' x_k + sum_{k<N} a_k' diag(C_k) a_{k+1}
    s.t. y_{k+1} = E_k x_k + e_k,  k = 0..N-1,  y_0 = 0,                          (K-1)

over stages x_k = [a_k, y_k] (m activations, ny = 2c drift states dq, dv; ny = 0 without
the drift model). H_k is dense (the Gram matrix of the CME rows, diagonal plus rank <= nr,
the barrier and curvature diagonals, the drift curvature in the (a, dq) block); the
coupling between stages is diagonal in a (the ECC constraints are per muscle) and of rank
ny through the drift dynamics E_k. Its KKT system, with J the Jacobian of the constraint
rows y_{k+1} - E_k x_k and the multipliers lambda_k,

    [H  J'] [x     ]   [-q]
    [J  0 ] [lambda] = [ e],                                                       (K-2)

is solved here three ways:

- ``RiccatiKKT``: the backward Riccati recursion over stages with u_k = a_{k+1} as the
  control (x_{k+1} = [u_k, E_k x_k + e_k], so B = [I; 0]): per stage one Cholesky of the
  m x m block P_aa of the cost-to-go, one solve with nx = m + ny right-hand sides and one
  (nx, m, nx) product, O(N (m^3 + m^2 nx)). With the drift model as well as without it.
- ``BandedKKT`` (drift off only): the block-tridiagonal SPD matrix of (K-2) in a alone,
  bandwidth m (the coupling of a_k and a_{k+1} is diagonal), in LAPACK's banded storage,
  one ``dpbtrf`` and ``dpbtrs``: O(N m^3) flops in one call.
- ``sparse_kkt_solve``: scipy's SuperLU on the assembled sparse KKT matrix (the general
  baseline), and ``dense_kkt`` the dense matrix (the test reference).

``RiccatiKKT.rollout`` replays the last solve's feedback law through drift dynamics
with one bilinear term (K-4) (the interior point's line search, as in DDP). Where a C
compiler works, the factorisation, the solve and the rollout run compiled
(``solvers.reachable_riccati_native``: the same recursion, the stage loop in C calling
scipy's BLAS and LAPACK), else in numpy (``RiccatiKKT.factor(native=False)``). Timings
side by side on grasp: docs/dynamic_cmes.md, "An interior point for the reachable OCP".

A factorisation that meets a non-positive pivot returns None: the reduced Hessian is not
positive definite and the caller adds delta I (inertia correction).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.linalg import lapack
from scipy.sparse.linalg import splu

from solvers.reachable_riccati_native import (
    factor_native,
    load_native,
    rollout_native,
    solve_native,
)

__all__ = [
    "BandedKKT",
    "RiccatiKKT",
    "StageKKT",
    "dense_kkt",
    "dense_solution",
    "sparse_kkt",
    "sparse_kkt_solve",
]


@dataclass
class StageKKT:
    """The data of (K-1): T = N + 1 stages of nx = m + ny.

    Attributes
    ----------
    hessian : (T, nx, nx) H_k, symmetric (the y-part of H_0 is unused: y_0 = 0).
    coupling : (N, m) C_k, the diagonal Hessian block between a_k and a_{k+1}.
    dynamics : (N, ny, nx) E_k (ny may be 0).
    n_muscles : m.
    """

    hessian: np.ndarray
    coupling: np.ndarray
    dynamics: np.ndarray
    n_muscles: int

    @property
    def n_stages(self) -> int:
        return self.hessian.shape[0]

    @property
    def ny(self) -> int:
        return self.hessian.shape[1] - self.n_muscles


def _cholesky(matrix: np.ndarray) -> np.ndarray | None:
    """The lower Cholesky factor, or None at a non-positive pivot."""
    factor, info = lapack.dpotrf(matrix, lower=1, clean=0, overwrite_a=0)
    return factor if info == 0 else None


def _cho_solve(factor: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    out, _ = lapack.dpotrs(factor, rhs, lower=1)
    return out


class RiccatiKKT:
    """The Riccati factorisation of (K-1); ``factor`` returns None when not positive
    definite (some P_aa, the Hessian of the cost-to-go in a_{k+1}, has a non-positive
    pivot).

    The cost-to-go V_k(x_k) = 1/2 x_k' P_k x_k + p_k' x_k obeys, with F_k = [diag(C_k), 0]
    + P_ay,k+1 E_k and K_k = P_aa,k+1^-1 F_k,

        P_k = H_k + E_k' P_yy,k+1 E_k - F_k' K_k                                  (K-3)

    and the control is a_{k+1} = -(K_k x_k + P_aa,k+1^-1 f_k) with f_k = P_ay,k+1 e_k +
    p_a,k+1; the multipliers are lambda_k = -(P_{k+1} x_{k+1} + p_{k+1})_y.
    """

    def __init__(self, kkt: StageKKT, cost_to_go, inverses, transitions, native=False) -> None:
        self.kkt, self.cost_to_go = kkt, cost_to_go
        self.inverses, self.transitions = inverses, transitions
        self.native = native  # the compiled solve and rollout (same loops, in C)

    @classmethod
    def factor(cls, kkt: StageKKT, native: bool | None = None) -> RiccatiKKT | None:
        """The backward recursion (K-3) over the stages. Per stage it keeps P_aa^-1 (from
        its Cholesky factor) and the closed-loop transition G_k = [-K_k; E_k] (nx, nx), so
        that x_{k+1} = G_k x_k + [-P_aa^-1 f_k; e_k] and the next stage's linear term is
        q_k + G_k' (P_{k+1}[:, y] e_k + p_{k+1}): a solve is one matrix-vector product per
        stage and direction. G_k is written in place (one (T - 1, nx, nx) array; the
        ``numpy.hstack`` of [-K_k', E_k'] per stage that it replaces was a fifth of the
        factorisation's time on grasp).

        ``native``: the compiled recursion of ``solvers.reachable_riccati_native`` (the
        same arithmetic, the stage loop in C; its ``solve`` and ``rollout`` then compiled
        too), True / False, or None (default): compiled where a C compiler works, else
        numpy."""
        if native is None:
            native = load_native() is not None
        if native:
            out = factor_native(kkt.hessian, kkt.coupling, kkt.dynamics, kkt.n_muscles)
            return None if out is None else cls(kkt, *out, native=True)
        m, t = kkt.n_muscles, kkt.n_stages
        h, c, e = kkt.hessian, kkt.coupling, kkt.dynamics
        p_all = np.empty_like(h)
        p_all[-1] = h[-1]
        inverses = [None] * t
        transitions = np.empty((t - 1, h.shape[1], h.shape[1]))
        diag = np.arange(m)
        eye = np.eye(m)
        for k in range(t - 2, -1, -1):
            p = p_all[k + 1]
            factor = _cholesky(p[:m, :m])
            if factor is None:
                return None
            inverse = _cho_solve(factor, eye)
            inverses[k + 1] = inverse
            ek = e[k]  # (ny, nx); without drift (0, nx) and every product below is 0
            f = p[:m, m:] @ ek
            f[diag, diag] += c[k]
            p_new = h[k] + ek.T @ (p[m:, m:] @ ek)
            gain = np.matmul(inverse, f, out=transitions[k, :m])
            p_new -= f.T @ gain
            p_all[k] = 0.5 * (p_new + p_new.T)
            transitions[k, :m] *= -1.0
            transitions[k, m:] = ek
        factor = _cholesky(p_all[0][:m, :m])  # y_0 = 0: only a_0 is free
        if factor is None:
            return None
        inverses[0] = _cho_solve(factor, eye)
        return cls(kkt, p_all, inverses, transitions)

    def solve(self, q: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """x (T, nx) and lambda (N, ny) of (K-2) for the right-hand side ``q`` (T, nx),
        ``e`` (N, ny)."""
        if self.native:
            p, inv, g = self.cost_to_go, self.inverses, self.transitions
            x, lam, self.feed = solve_native(p, inv, g, q, e)
            return x, lam
        kkt = self.kkt
        m, t = kkt.n_muscles, kkt.n_stages
        p_all, g = self.cost_to_go, self.transitions
        lin = np.empty_like(q)
        lin[-1] = q[-1]
        feed = np.empty((t - 1, m))
        # the part of the recursion that does not depend on the stage before:
        # P_{k+1}[:, y] e_k (zeros without drift)
        ep = np.einsum("tij,tj->ti", p_all[1:, :, m:], e)
        for k in range(t - 2, -1, -1):
            v = ep[k] + lin[k + 1]
            feed[k] = self.inverses[k + 1] @ v[:m]
            lin[k] = q[k] + g[k].T @ v
        self.feed = feed  # the last solve's feedforward terms (``rollout``)
        offset = np.hstack([-feed, e])
        x = np.zeros_like(q)
        x[0, :m] = -self.inverses[0] @ lin[0][:m]
        for k in range(t - 1):
            x[k + 1] = g[k] @ x[k] + offset[k]
        grad = np.einsum("tij,tj->ti", p_all[1:], x[1:]) + lin[1:]
        return x, -grad[:, m:]

    def rollout(
        self,
        alpha: float,
        first: np.ndarray,
        offset: np.ndarray,
        bilinear: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> np.ndarray:
        """The step of a forward pass with the Riccati feedback (as in DDP) through
        dynamics that are linear but for one bilinear term:

            dx_0 = [alpha * first, 0],  da_{k+1} = -(K_k dx_k + alpha * feed_k),
            dy_{k+1} = E_k dx_k + offset_k [+ U_k ((S_k da_k) * dy_k[:c])],        (K-4)

        ``first`` the a-part of the last solve's x_0, ``offset`` (N, ny), ``bilinear``
        = (U (N, ny, c), S (N, c, m)) or None. The drift model's Phi_k is of this form
        exactly (its one nonlinearity is the stiffness rows' (S_k a_k) * dq_k), so its
        nonlinear forward pass is (K-4) with E_k its Jacobian and offset the gap terms:
        per stage three small products instead of a call of the drift step. With
        ``bilinear`` None, alpha = 1 and offset = e it is the last solve's x. Returns dx
        (T, nx)."""
        if self.native:
            return rollout_native(self.transitions, self.feed, offset, bilinear, alpha, first)
        kkt = self.kkt
        m, t, g = kkt.n_muscles, kkt.n_stages, self.transitions
        dx = np.zeros((t, m + kkt.ny))
        dx[0, :m] = alpha * first
        shift = np.hstack([-alpha * self.feed, offset])
        if bilinear is None:
            for k in range(t - 1):
                dx[k + 1] = g[k] @ dx[k] + shift[k]
            return dx
        outer, s_mat = bilinear
        c = s_mat.shape[1]
        for k in range(t - 1):
            x = dx[k]
            nxt = g[k] @ x + shift[k]
            nxt[m:] += outer[k] @ ((s_mat[k] @ x[:m]) * x[m : m + c])
            dx[k + 1] = nxt
        return dx


class BandedKKT:
    """(K-2) without drift states as one banded SPD matrix in a, bandwidth m, factorised
    by LAPACK ``dpbtrf`` (``factor`` returns None when not positive definite)."""

    def __init__(self, factor: np.ndarray, shape: tuple[int, int]) -> None:
        self.band, self.shape = factor, shape

    @staticmethod
    def band_matrix(kkt: StageKKT) -> np.ndarray:
        """The lower band storage ab[d, j] = A[j + d, j], d = 0..m."""
        t, m = kkt.n_stages, kkt.n_muscles
        if kkt.ny:
            raise ValueError("BandedKKT: drift states present; use RiccatiKKT")
        ab = np.zeros((m + 1, t * m))
        rows, cols = np.tril_indices(m)
        d, j = rows - cols, cols
        offsets = np.arange(t) * m
        ab[d[None, :], (offsets[:, None] + j[None, :])] = kkt.hessian[:, rows, cols]
        ab[m, : (t - 1) * m] = kkt.coupling.ravel()
        return ab

    @classmethod
    def factor(cls, kkt: StageKKT) -> BandedKKT | None:
        factor, info = lapack.dpbtrf(cls.band_matrix(kkt), lower=1)
        if info != 0:
            return None
        return cls(factor, (kkt.n_stages, kkt.n_muscles))

    def solve(self, q: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x, info = lapack.dpbtrs(self.band, -q.ravel(), lower=1)
        return x.reshape(self.shape), np.zeros((self.shape[0] - 1, 0))


def sparse_kkt(kkt: StageKKT) -> tuple[sp.csc_matrix, np.ndarray]:
    """The matrix of (K-2) (scipy CSC) and the flat positions, in the (T, nx) stage array,
    of its primal unknowns: x_0's a-part, x_1..x_N; then lambda_0..lambda_{N-1}."""
    m, t, ny = kkt.n_muscles, kkt.n_stages, kkt.ny
    nx = m + ny
    keep = np.ones(t * nx, dtype=bool)
    keep[m:nx] = False  # y_0 fixed
    position = np.cumsum(keep) - 1  # stage entry -> unknown
    n_x = int(keep.sum())
    rows, cols, vals = [], [], []
    bi, bj = np.meshgrid(np.arange(nx), np.arange(nx), indexing="ij")
    for k in range(t):
        rows.append(k * nx + bi.ravel()), cols.append(k * nx + bj.ravel())
        vals.append(kkt.hessian[k].ravel())
    idx = np.arange(m)
    for k in range(t - 1):
        for r, c in ((k * nx + idx, (k + 1) * nx + idx), ((k + 1) * nx + idx, k * nx + idx)):
            rows.append(r), cols.append(c), vals.append(kkt.coupling[k])
    rows, cols, vals = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
    inside = keep[rows] & keep[cols]
    rows, cols, vals = [position[rows[inside]]], [position[cols[inside]]], [vals[inside]]
    ei, ej = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    for k in range(t - 1):
        eq = n_x + k * ny + ei.ravel()
        stage = k * nx + ej.ravel()
        ok = keep[stage]
        values = -kkt.dynamics[k].ravel()[ok]
        r, c = eq[ok], position[stage[ok]]
        diag_r = n_x + k * ny + np.arange(ny)
        diag_c = position[(k + 1) * nx + m + np.arange(ny)]
        rows += [r, c, diag_r, diag_c]
        cols += [c, r, diag_c, diag_r]
        vals += [values, values, np.ones(ny), np.ones(ny)]
    n = n_x + (t - 1) * ny
    matrix = sp.coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    )
    return matrix.tocsc(), np.flatnonzero(keep)


def dense_kkt(kkt: StageKKT) -> tuple[np.ndarray, np.ndarray]:
    """``sparse_kkt`` as a dense array (the test reference)."""
    matrix, primal = sparse_kkt(kkt)
    return matrix.toarray(), primal


def _unpack(sol: np.ndarray, primal: np.ndarray, q: np.ndarray, e: np.ndarray):
    x = np.zeros(q.size)
    x[primal] = sol[: primal.size]
    return x.reshape(q.shape), sol[primal.size :].reshape(e.shape)


def dense_solution(kkt: StageKKT, q: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K-2) by ``numpy.linalg.solve`` of the dense matrix: x (T, nx), lambda (N, ny)."""
    matrix, primal = dense_kkt(kkt)
    rhs = np.concatenate([-q.ravel()[primal], e.ravel()])
    return _unpack(np.linalg.solve(matrix, rhs), primal, q, e)


def sparse_kkt_solve(kkt: StageKKT, q: np.ndarray, e: np.ndarray):
    """(K-2) by SuperLU on the sparse KKT matrix (the general-purpose baseline)."""
    matrix, primal = sparse_kkt(kkt)
    sol = splu(matrix).solve(np.concatenate([-q.ravel()[primal], e.ravel()]))
    return _unpack(sol, primal, q, e)
