"""Monomial terms and structure algebra for muscle-kinematics polynomials (docs/spec.md, section 1).

A *term* is an exponent tuple ``e`` of length d: ``(1, 2)`` is ``x1 * x2**2`` (the seed's
``K122``) and ``(0, 0)`` is the constant ``a``. A *structure* is a set of terms.
Terms are enumerated in graded order (by total degree, then lexicographically), so the
terms of degree <= m are a prefix of the terms of degree <= m + 1.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from functools import lru_cache
from itertools import combinations_with_replacement

import numpy as np

Term = tuple[int, ...]


@lru_cache(maxsize=64)
def monomials(d: int, max_power: int) -> tuple[Term, ...]:
    """All terms of the full d-dimensional polynomial of power ``max_power`` (spec section 1.1)."""
    if d < 1 or max_power < 0:
        raise ValueError(f"d, max_power: need d >= 1 and max_power >= 0, got {d}, {max_power}")
    out: list[Term] = []
    for p in range(max_power + 1):
        block = []
        for combo in combinations_with_replacement(range(d), p):
            e = [0] * d
            for i in combo:
                e[i] += 1
            block.append(tuple(e))
        out.extend(sorted(block, reverse=True))
    return tuple(out)


def term_name(term: Term) -> str:
    """The seed's notation: ``(1, 2)`` -> ``K122``, the constant -> ``a`` (1-based DOFs)."""
    if sum(term) == 0:
        return "a"
    return "K" + "".join(str(i + 1) * e for i, e in enumerate(term))


def derivative_structure(structure: Iterable[Term], i: int) -> set[Term]:
    """Structure of dP/dx_i: terms with e_i > 0, e_i lowered by 1 (spec section 1.3, CP step 3)."""
    out = set()
    for e in structure:
        if e[i] > 0:
            out.add(e[:i] + (e[i] - 1,) + e[i + 1 :])
    return out


def integral_structure(structure: Iterable[Term], i: int, d: int) -> set[Term]:
    """Structure of the integral of P over x_i, plus the constant (spec section 1.3, CP step 1)."""
    out = {(0,) * d}
    for e in structure:
        out.add(e[:i] + (e[i] + 1,) + e[i + 1 :])
    return out


def power_signature(term: Term) -> tuple[int, ...]:
    """Sorted nonzero exponents, DOF identity dropped: x1*x2^2 -> (1, 2), x3^4 -> (4,)."""
    return tuple(sorted(e for e in term if e > 0))


def power_signatures(max_power: int = 5) -> tuple[tuple[int, ...], ...]:
    """The non-constant signatures possible for ``max_power`` (18 for 5), in the seed's order."""
    sigs: set[tuple[int, ...]] = set()

    def rec(prefix: tuple[int, ...], remaining: int, smallest: int) -> None:
        if prefix:
            sigs.add(prefix)
        for p in range(smallest, remaining + 1):
            rec(prefix + (p,), remaining - p, p)

    rec((), max_power, 1)
    return tuple(sorted(sigs, key=lambda s: s + (max_power + 1,) * (max_power - len(s))))


def _as_exponents(terms: Sequence[Term], d: int) -> np.ndarray:
    return np.asarray(terms, dtype=np.int64).reshape(len(terms), d)


def design_matrix(x: np.ndarray, terms: Sequence[Term]) -> np.ndarray:
    """Phi[n, t] = prod_j x[n, j] ** e_tj for normalised inputs x (N, d)."""
    x = np.asarray(x, dtype=float)
    n, d = x.shape
    e = _as_exponents(terms, d)
    top = int(e.max(initial=0))
    pw = np.ones((n, d, top + 1))
    for p in range(1, top + 1):
        pw[:, :, p] = pw[:, :, p - 1] * x
    out = np.ones((n, len(terms)))
    for j in range(d):
        if np.any(e[:, j]):
            out *= pw[:, j, e[:, j]]
    return out


def derivative_matrix(x: np.ndarray, terms: Sequence[Term], i: int) -> np.ndarray:
    """dPhi/dx_i: column t is e_ti * x**(e_t - u_i) (zero when e_ti = 0)."""
    x = np.asarray(x, dtype=float)
    n, d = x.shape
    e = _as_exponents(terms, d)
    lowered = e.copy()
    lowered[:, i] = np.maximum(e[:, i] - 1, 0)
    out = design_matrix(x, [tuple(r) for r in lowered])
    return out * e[:, i][None, :].astype(float)
