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
import pandas as pd
from scipy import stats
from scipy.cluster.hierarchy import linkage
from scipy.spatial.distance import pdist, squareform

from ocp.polynomials.fit import MusclePolynomial
from ocp.polynomials.terms import Term, power_signature, power_signatures

__all__ = [
    "similarity_index",
    "kinematic_invariant",
    "fractional_complexity",
    "PairTest",
    "pair_test",
    "StructureAnalysis",
    "analyse_structures",
    "FUNCTIONAL_GROUPS",
    "functional_group",
    "structure_tables",
]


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


#: the fewest muscles the structure analysis applies to (pairwise distances, PCA, pair tests)
MIN_MUSCLES = 3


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
    if len(names) < MIN_MUSCLES:
        raise ValueError(f"names: need at least {MIN_MUSCLES} muscles, got {len(names)}")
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


#: the seed's functional groups (its chapter-2 muscle table) mapped to MyoHand names;
#: MyoHand's intrinsic hand muscles (not in the seed's model) get their own group.
FUNCTIONAL_GROUPS = {
    **dict.fromkeys(["PT", "PQ"], "wrist pronators"),
    **dict.fromkeys(["ECRL", "ECRB", "ECU"], "wrist extensors"),
    **dict.fromkeys(["FCR", "FCU", "PL"], "wrist flexors"),
    **dict.fromkeys([f"FD{s}{k}" for s in "SP" for k in range(2, 6)], "finger flexors"),
    **dict.fromkeys(
        ["EDM", "EIP"] + [f"ED{c}{k}" for c in ("C", "") for k in range(2, 6)], "finger extensors"
    ),
    **dict.fromkeys(["EPL", "EPB", "FPL", "APL", "OP"], "thumb"),
    **dict.fromkeys(
        [f"{m}{k}" for m in ("RI", "LU_RB", "UI_UB") for k in range(2, 6)], "intrinsic hand"
    ),
}


def functional_group(muscle: str) -> str:
    """The seed's functional group of a MyoHand muscle name (``_r``/``_l`` suffix dropped)
    or an AAH one (``RA_``/``LA_`` prefix dropped; AAH's ``ED2``..``ED5`` are EDC2..EDC5).

    Parameters
    ----------
    muscle
        A MyoHand muscle name, e.g. ``"FDP3_r"``, or an AAH one, e.g. ``"RA_FDP3"``.

    Returns
    -------
    str
        "wrist pronators", "wrist extensors", "wrist flexors", "finger flexors",
        "finger extensors", "thumb", "intrinsic hand", or "other".
    """
    base = muscle[:-2] if muscle[-2:] in ("_r", "_l") else muscle
    base = base[3:] if base[:3] in ("RA_", "LA_") else base
    return FUNCTIONAL_GROUPS.get(base, "other")


def structure_tables(
    unconstrained: Sequence[MusclePolynomial], constrained: Sequence[MusclePolynomial]
) -> dict[str, pd.DataFrame]:
    """Seed Figs. 2-5 to 2-7 as tables: SI(UP, CP), terms, invariant distances, PCA, tests.

    Parameters
    ----------
    unconstrained, constrained
        The UP and CP polynomials of the same muscles (the CP ones are analysed).

    Returns
    -------
    dict
        ``structure_muscles`` (per CP muscle: group, DOFs, UP and CP length terms,
        SI(UP, CP) of eq. 2-5, fractional complexity, its first two PCA scores),
        ``structure_pairs`` (upper triangle of the invariant distances, in ``pdist``
        order, with shared DOF and shared function), ``structure_tests`` (the seed's two
        pair tests) and ``structure_meta`` (one row: explained variance of PC1 and PC2,
        D'Agostino K^2 of the distances and its p-value).
    """
    up = {p.name: p for p in unconstrained}
    cp = list(constrained)
    names = [p.name for p in cp]
    an = analyse_structures(names, [p.terms for p in cp], [p.coefficients for p in cp])
    per_muscle = pd.DataFrame(
        [
            {
                "muscle": p.name,
                "group": functional_group(p.name),
                "n_dofs": p.d,
                "terms_length_up": len(up[p.name].terms),
                "terms_length_cp": len(p.terms),
                "similarity_index_up_cp_pct": similarity_index(up[p.name].terms, p.terms),
                "fractional_complexity_cp": fractional_complexity(len(p.terms), p.d),
                "pc1_score": an.scores[i, 0],
                "pc2_score": an.scores[i, 1],
            }
            for i, p in enumerate(cp)
        ]
    )
    spans = {p.name: set(p.dof_names) for p in cp}
    shared_dof = np.array([[bool(spans[a] & spans[b]) for b in names] for a in names])
    groups = list(per_muscle.group)
    shared_fn = np.array([[ga == gb for gb in groups] for ga in groups])
    tests = [
        pair_test("shared DOF", an.distances, shared_dof),
        pair_test("shared function", an.distances, shared_fn),
    ]
    iu = np.triu_indices(len(names), 1)
    pairs = pd.DataFrame(
        {
            "muscle_a": [names[i] for i in iu[0]],
            "muscle_b": [names[j] for j in iu[1]],
            "distance": an.distances[iu],
            "shared_dof": shared_dof[iu],
            "shared_function": shared_fn[iu],
        }
    )
    meta = pd.DataFrame(
        [
            {
                "explained_variance_pc1": an.explained_variance[0],
                "explained_variance_pc2": an.explained_variance[1],
                "normality_k2": an.normality_k2,
                "normality_p": an.normality_p,
            }
        ]
    )
    return {
        "structure_muscles": per_muscle,
        "structure_pairs": pairs,
        "structure_tests": pd.DataFrame([t.__dict__ for t in tests]),
        "structure_meta": meta,
    }
