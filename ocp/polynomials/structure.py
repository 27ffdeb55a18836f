"""Structure analysis of muscle polynomials (spec section 1.8; the seed's Figs. 2-5 to 2-7).

- Similarity index between two structures (eq. 2-5): N_C / (N_ANC + N_BNC + N_C) * 100%.
- Kinematic muscle invariant: each length term maps to its power signature (the sorted
  nonzero exponents, DOF identity dropped); |coefficients| are summed per signature over
  the 18 signatures of rho = 5 and the vector is normalised to unit length.
- Distances between invariants, average-linkage clustering, PCA, and the seed's tests:
  one-tailed Mann-Whitney U and a sign test of "pairs sharing a DOF (or a function) are
  closer than pairs that do not", D'Agostino K^2 for normality of the distances.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats
from scipy.cluster.hierarchy import linkage
from scipy.spatial.distance import pdist, squareform

from ocp.polynomials.terms import Term, power_signature, power_signatures


def similarity_index(a: Iterable[Term], b: Iterable[Term]) -> float:
    """SI(A, B) = N_C / (N_ANC + N_BNC + N_C) * 100% over two structures (eq. 2-5)."""
    sa, sb = set(a), set(b)
    union = sa | sb
    if not union:
        return 100.0
    return 100.0 * len(sa & sb) / len(union)


def kinematic_invariant(
    terms: Sequence[Term], coefficients: Sequence[float], max_power: int = 5
) -> np.ndarray:
    """Unit vector of summed |coefficients| per power signature (constant term dropped)."""
    sigs = power_signatures(max_power)
    index = {s: k for k, s in enumerate(sigs)}
    v = np.zeros(len(sigs))
    for t, c in zip(terms, coefficients, strict=True):
        s = power_signature(t)
        if s:
            if s not in index:
                raise ValueError(f"terms: signature {s} exceeds max_power={max_power}")
            v[index[s]] += abs(float(c))
    norm = np.linalg.norm(v)
    return v / norm if norm > 0 else v


def fractional_complexity(n_terms: int, d: int, max_power: int = 5) -> float:
    """Terms used over the terms of the full d-dimensional polynomial of power rho."""
    return n_terms / math.comb(d + max_power, max_power)


@dataclass
class PairTest:
    """One hypothesis "pairs with the property are closer than pairs without"."""

    name: str
    n_with: int
    n_without: int
    median_with: float
    median_without: float
    mann_whitney_u: float
    mann_whitney_p: float
    sign_test_n: int
    sign_test_closer: int
    sign_test_p: float


def pair_test(name: str, distances: np.ndarray, related: np.ndarray) -> PairTest:
    """Mann-Whitney U (one-tailed, related pairs closer) on the upper-triangle distances,
    and a sign test over muscles: is a muscle's median distance to related muscles smaller
    than to unrelated ones?"""
    n = distances.shape[0]
    iu = np.triu_indices(n, 1)
    d, r = distances[iu], related[iu]
    with_, without = d[r], d[~r]
    if len(with_) == 0 or len(without) == 0:
        nan = float("nan")
        return PairTest(name, len(with_), len(without), nan, nan, nan, nan, 0, 0, nan)
    u = stats.mannwhitneyu(with_, without, alternative="less")
    closer = total = 0
    for i in range(n):
        mask = np.arange(n) != i
        rel, unrel = distances[i, mask & related[i]], distances[i, mask & ~related[i]]
        if len(rel) and len(unrel):
            diff = np.median(rel) - np.median(unrel)
            if diff != 0:
                total += 1
                closer += int(diff < 0)
    p_sign = (
        stats.binomtest(closer, total, 0.5, alternative="greater").pvalue if total else math.nan
    )
    return PairTest(
        name,
        len(with_),
        len(without),
        float(np.median(with_)),
        float(np.median(without)),
        float(u.statistic),
        float(u.pvalue),
        total,
        closer,
        float(p_sign),
    )


@dataclass
class StructureAnalysis:
    """Invariants, distances, clustering and PCA of a set of muscles' length polynomials."""

    names: list[str]
    invariants: np.ndarray  # (n, 18)
    distances: np.ndarray  # (n, n)
    linkage: np.ndarray  # SciPy average-linkage matrix
    explained_variance: np.ndarray  # PCA explained-variance ratios
    scores: np.ndarray  # (n, k) PCA scores
    normality_k2: float
    normality_p: float


def analyse_structures(
    names: Sequence[str],
    terms: Sequence[Sequence[Term]],
    coefficients: Sequence[Sequence[float]],
    max_power: int = 5,
) -> StructureAnalysis:
    """Invariants, Euclidean distances, average linkage, PCA and D'Agostino K^2."""
    if len(names) < 3:
        raise ValueError(f"names: need at least 3 muscles, got {len(names)}")
    inv = np.stack(
        [kinematic_invariant(t, c, max_power) for t, c in zip(terms, coefficients, strict=True)]
    )
    condensed = pdist(inv)
    centred = inv - inv.mean(axis=0)
    _, s, vt = np.linalg.svd(centred, full_matrices=False)
    var = s**2
    explained = var / var.sum() if var.sum() > 0 else var
    k2, p = stats.normaltest(condensed) if len(condensed) >= 8 else (math.nan, math.nan)
    return StructureAnalysis(
        names=list(names),
        invariants=inv,
        distances=squareform(condensed),
        linkage=linkage(condensed, method="average"),
        explained_variance=explained,
        scores=centred @ vt.T,
        normality_k2=float(k2),
        normality_p=float(p),
    )
