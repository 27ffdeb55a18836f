"""Row compression of a least-squares system by its triangular factor (issue 24, item 4).

Forward selection (``ocp.polynomials.selection``) only ever asks for least-squares fits of
targets Y on column subsets of a fixed design matrix A (N, P). With the thin QR
factorisation of the augmented matrix,

    [A | Y] = Q R,    R = [R_A | R_Y]  (K, P + T), K = min(N, P + T),           (C-1)

every such fit is the same on the K rows of R as on the N rows of [A | Y]: for any
column subset S, target t and coefficients a, since Q has orthonormal columns,

    |Y_t - A_S a|^2 = |R_Y[:, t] - R_A[:, S] a|^2.                               (C-2)

So the selection can run on R instead of the data: K <= P + T rows instead of N, and
each of its steps costs O(K P) instead of O(N P). The factorisation is one Householder
QR (LAPACK ``dgeqrf``, backward stable), so the fits on R equal those on the data to
round-off of the order of machine epsilon times the condition number.

A stacked system whose row blocks are the same rows mapped by matrices E_b (column
selections and scalings: the ``exact`` mode's [Phi L; chain_i dPhi/dx_i M_i] of
``ocp.polynomials.fit``, whose derivative columns are scaled columns of Phi) needs no QR
of its N (d + 1) rows either: with B = [B_0 | ...] = Q R as in (C-1),

    [B E_0; ...; B E_b] = blockdiag(Q, ..., Q) [R E_0; ...; R E_b],              (C-3)

and blockdiag(Q, ..., Q) has orthonormal columns, so the stack's fits are those of the
small matrix [R E_0; ...], itself compressed by (C-1).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.linalg import lapack

__all__ = ["stacked_factor", "triangular_factor"]


def triangular_factor(a: np.ndarray) -> np.ndarray:
    """The upper-triangular R (K, k) of the thin QR a = Q R (eq. C-1), K = min(m, k).

    Parameters
    ----------
    a
        (m, k) matrix; overwritten when it is a Fortran-ordered float64 array.

    Returns
    -------
    numpy.ndarray
        R, C-ordered. Its rows are defined up to sign, which (C-2) does not see.
    """
    a = np.asfortranarray(a, dtype=float)
    m, k = a.shape
    if m == 0 or k == 0:
        return np.zeros((min(m, k), k))
    lwork = int(lapack.dgeqrf_lwork(m, k)[0])
    qr, _, _, info = lapack.dgeqrf(a, lwork=max(lwork, 1), overwrite_a=1)
    if info != 0:  # only for an illegal argument: a bug, not bad data
        raise RuntimeError(f"dgeqrf failed with info={info}")
    return np.ascontiguousarray(np.triu(qr[: min(m, k)]))


def stacked_factor(r: np.ndarray, maps: Sequence[np.ndarray]) -> np.ndarray:
    """R of the stacked system [B E_0; B E_1; ...] from the factor R of B (eq. C-3).

    Parameters
    ----------
    r
        (K, k) factor of B (``triangular_factor``).
    maps
        The matrices E_b, each (k, w): column j of block b is B @ E_b[:, j].

    Returns
    -------
    numpy.ndarray
        (K', w) upper-triangular factor of the stack, K' <= w.
    """
    return triangular_factor(np.vstack([r @ e for e in maps]))
