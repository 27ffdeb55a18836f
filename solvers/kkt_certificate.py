"""An independent, high-precision optimality certificate for a box-bounded least squares.

    minimize ||C a - d||^2   subject to 0 <= a <= upper          (docs/spec.md, section 2, eq. 3-7)

Given a double-precision solution a, its active set (a_j at 0, at upper, or free) is taken
as a guess, and the problem restricted to that set is solved again in ``digits``-digit
arithmetic (mpmath): H_FF a_F = -(f_F + H_FB a_B) with H = 2 C^T C, f = -2 C^T d computed
in the same precision from the double data. The active set is optimal when the free
entries lie inside their bounds and the bound multipliers have the right sign (g_j >= 0
at 0, g_j <= 0 at the upper bound, g = H a + f). The distance from a to that exact point
then says how accurate a is.

Used where the fast path and the CVXPY reference disagree: cond(H) ~ 1e11 here, so a
double-precision interior-point reference resolves activations only to ~1e-4 along the
flattest directions, and the certificate says which of the two is right. mpmath is
optional (``available()``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

BOUND_TOLERANCE = 1e-12  # a_j within this of a bound counts as at the bound


def available() -> bool:
    """Whether ``certify`` can run: True when mpmath (its arbitrary precision) imports."""
    try:
        import mpmath  # noqa: F401
    except ImportError:
        return False
    return True


@dataclass(frozen=True)
class Certificate:
    """exact: the high-precision solution on the active set of a (rounded to double);
    x_error: max |a - exact|; min_multiplier: the smallest sign-corrected bound multiplier
    (>= 0 when optimal); free_in_bounds: the exact free entries are feasible; optimal: both
    conditions hold (the active set of a is the optimal one)."""

    exact: np.ndarray
    x_error: float
    min_multiplier: float
    free_in_bounds: bool
    optimal: bool


def certify(
    matrix: np.ndarray,
    target: np.ndarray,
    x: np.ndarray,
    upper: np.ndarray | None = None,
    digits: int = 40,
) -> Certificate:
    """The certificate of one solution x (n,) of min ||C a - d||^2, 0 <= a <= upper."""
    import mpmath as mp

    matrix, target, x = (np.asarray(v, dtype=float) for v in (matrix, target, x))
    m, n = matrix.shape
    upper = np.ones(n) if upper is None else np.asarray(upper, dtype=float)
    low = x <= BOUND_TOLERANCE
    high = (x >= upper - BOUND_TOLERANCE) & ~low
    free = [int(j) for j in np.nonzero(~low & ~high)[0]]
    at_low = [int(j) for j in np.nonzero(low)[0]]
    at_high = [int(j) for j in np.nonzero(high)[0]]
    with mp.workdps(digits):
        c = mp.matrix(matrix.tolist())
        d = mp.matrix(target.tolist())
        h = 2 * c.T * c
        f = -2 * c.T * d
        exact = mp.matrix(n, 1)
        for j in at_high:
            exact[j] = mp.mpf(upper[j])
        if free:
            rhs = mp.matrix([-(f[i] + mp.fsum(h[i, j] * exact[j] for j in range(n))) for i in free])
            sol = mp.lu_solve(mp.matrix([[h[i, j] for j in free] for i in free]), rhs)
            for k, j in enumerate(free):
                exact[j] = sol[k]
        grad = h * exact + f
        signs = [grad[j] for j in at_low] + [-grad[j] for j in at_high]
        min_mult = float(min(signs)) if signs else float("inf")
        in_bounds = all(0 <= exact[j] <= upper[j] for j in free)
        a = np.array([float(exact[j]) for j in range(n)])
    return Certificate(
        a, float(np.abs(a - x).max()), min_mult, bool(in_bounds), min_mult >= 0 and in_bounds
    )
