"""Forward stepwise term selection by AICc with incremental QR updates (eq. 2-4).

``ForwardSelector`` keeps a thin QR factorisation of the selected columns of a fixed
design matrix Phi (n, P) by modified Gram-Schmidt with one re-orthogonalisation pass,
plus B = Q^T Phi (k, P). Then, for every candidate column c at once,

    RSS(S + c) = RSS(S) - (phi_c . r)^2 / (|phi_c|^2 - |B[:, c]|^2),

which costs one product Phi^T r per selection step, O(n) per candidate, and adding a term
costs O(nP) for its row of B. No least-squares problem is solved afresh per candidate.

The selector runs just as well on a row-compressed system (``ocp.polynomials.compression``):
Phi and y replaced by the rows of the triangular factor R of [Phi | y], which give the same
residual sums of squares (eq. C-2) with at most P + 1 rows. ``n_rows`` then keeps the
number of data rows N that the AICc and the RMSE count.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import solve_triangular


def aicc(k: int, n: int, sigma: float, sigma_floor: float = 0.0) -> float:
    """AICc = 2k + 2N ln(sigma) + 2k(k+1)/(N-k-1) (docs/spec.md, section 1.4); inf when N <= k + 1.

    ``sigma`` (the RMSE) is floored at ``sigma_floor`` so that round-off on noiseless data
    does not reward spurious terms.
    """
    if n - k - 1 <= 0:
        return math.inf
    s = max(float(sigma), float(sigma_floor))
    if s <= 0.0:
        return -math.inf
    return 2.0 * k + 2.0 * n * math.log(s) + 2.0 * k * (k + 1) / (n - k - 1)


def aicc_vector(k: int, n: int, rss: np.ndarray, sigma_floor: float) -> np.ndarray:
    """AICc of models with k terms and residual sums of squares ``rss`` (vectorised)."""
    if n - k - 1 <= 0:
        return np.full(rss.shape, np.inf)
    sigma = np.sqrt(np.maximum(rss, 0.0) / n)
    sigma = np.maximum(sigma, max(sigma_floor, 1e-300))
    return 2.0 * k + 2.0 * n * np.log(sigma) + 2.0 * k * (k + 1) / (n - k - 1)


@dataclass
class ForwardSelector:
    """Incremental least squares of ``y`` on a growing subset of the columns of ``phi``.

    Attributes:
        phi: (n, P) design matrix (not copied).
        y: (n,) target.
        collinear_tol: a column whose part orthogonal to the selected ones has squared norm
            below ``collinear_tol * |phi_c|^2`` is numerically dependent; it can still be
            added (forced by a constraint) but gets coefficient 0.
        n_rows: the number of data rows N when ``phi`` and ``y`` are a row-compressed
            system (eq. C-2); None: ``phi``'s own rows.
    """

    phi: np.ndarray
    y: np.ndarray
    collinear_tol: float = 1e-10
    n_rows: int | None = None
    selected: list[int] = field(default_factory=list)
    dependent: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        n, p = self.phi.shape
        if self.y.shape != (n,):
            raise ValueError(f"y: expected shape ({n},), got {self.y.shape}")
        self._col_norm2 = np.einsum("ij,ij->j", self.phi, self.phi)
        self._proj2 = np.zeros(p)
        cap = min(p, 64)
        self._q = np.empty((n, cap))
        self._b = np.empty((cap, p))
        self._qy = np.empty(cap)
        self._r = np.array(self.y, dtype=float)
        self.rss = float(self._r @ self._r)
        self._in = np.zeros(p, dtype=bool)

    @property
    def n(self) -> int:
        """Number of data rows N (AICc, RMSE)."""
        return self.phi.shape[0] if self.n_rows is None else int(self.n_rows)

    @property
    def k(self) -> int:
        """Number of terms in the structure (dependent ones included)."""
        return len(self.selected) + len(self.dependent)

    @property
    def members(self) -> np.ndarray:
        """Boolean mask (P,) of the columns in the structure."""
        return self._in

    def _grow(self) -> None:
        cap = self._q.shape[1] * 2
        n, p = self.phi.shape
        q = np.empty((n, cap))
        q[:, : self._q.shape[1]] = self._q
        b = np.empty((cap, p))
        b[: self._b.shape[0]] = self._b
        qy = np.empty(cap)
        qy[: self._qy.shape[0]] = self._qy
        self._q, self._b, self._qy = q, b, qy

    def add(self, j: int) -> bool:
        """Add column j; returns False when it was numerically dependent (coefficient 0)."""
        if self._in[j]:
            return True
        self._in[j] = True
        m = len(self.selected)
        v = np.array(self.phi[:, j], dtype=float)
        if m:
            qm = self._q[:, :m]
            v -= qm @ self._b[:m, j]
            v -= qm @ (qm.T @ v)
        nv2 = float(v @ v)
        if nv2 <= self.collinear_tol * self._col_norm2[j] or nv2 == 0.0:
            self.dependent.append(j)
            return False
        if m == self._q.shape[1]:
            self._grow()
        qv = v / math.sqrt(nv2)
        self._q[:, m] = qv
        row = qv @ self.phi
        self._b[m] = row
        self._proj2 += row * row
        self._qy[m] = qv @ self.y
        self._r -= (qv @ self._r) * qv
        self.rss = float(self._r @ self._r)
        self.selected.append(j)
        return True

    def candidate_rss(self, allowed: np.ndarray) -> np.ndarray:
        """RSS after adding each column (P,); inf where not allowed, present or dependent."""
        g = self.phi.T @ self._r
        denom = self._col_norm2 - self._proj2
        ok = allowed & ~self._in & (denom > self.collinear_tol * self._col_norm2)
        out = np.full(g.shape, np.inf)
        out[ok] = self.rss - g[ok] ** 2 / denom[ok]
        return np.maximum(out, 0.0)

    def coefficients(self) -> tuple[list[int], np.ndarray]:
        """Columns of the structure and their least-squares coefficients (R a = Q^T y)."""
        m = len(self.selected)
        cols = list(self.selected) + list(self.dependent)
        coef = np.zeros(len(cols))
        if m:
            r = np.triu(self._b[:m][:, self.selected])
            coef[:m] = solve_triangular(r, self._qy[:m], lower=False)
        return cols, coef

    def best_candidate(self, allowed: np.ndarray, sigma_floor: float) -> tuple[int, float, float]:
        """(column, its AICc, current AICc); column -1 when no candidate is left."""
        current = aicc(self.k, self.n, math.sqrt(self.rss / self.n), sigma_floor)
        rss = self.candidate_rss(allowed)
        if not np.any(np.isfinite(rss)):
            return -1, math.inf, current
        scores = aicc_vector(self.k + 1, self.n, rss, sigma_floor)
        scores[~np.isfinite(rss)] = np.inf
        j = int(np.argmin(scores))
        return j, float(scores[j]), current
