"""Vectorized studies of the CPG: throughput, sensitivity of Jc, asymmetry and steering.

- :func:`throughput_study`: the seed's first step cycle of many perturbed parameter sets
  in one numpy batch (``ocp.cpg.batch.step_cycle_batch``).
- :func:`sensitivity_study`: Jc (eq. 4-4) of normal perturbations of a parameter set,
  on the first cycles and on the periodic walking orbits.
- :func:`asymmetry_study`: left and right factors on uncoupled gains and weights, the
  speed ratio alpha = V_left / V_right, turn radius R = L / |alpha - 1| (eq. 4-5) and
  heading change per step (eq. 4-6) (seed Fig. 4-6, 4-7).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np
import pandas as pd

from ocp.cpg.batch import periodic_cycle_batch, step_cycle_batch
from ocp.cpg.cost import CostWeights, cost_arrays, cost_from_gait, simulate_gait
from ocp.cpg.gait import stance_speed
from ocp.cpg.oscillator import CPGParams
from ocp.cpg.phenomenology import FIT_INPUTS, heading_change, speed_ratio, turn_radius

__all__ = [
    "ASYMMETRY_FAMILIES",
    "throughput_study",
    "sensitivity_study",
    "jc_histogram",
    "asymmetry_factors",
    "asymmetry_study",
    "asymmetry_summary",
]

#: asymmetry families: the parameters varied on each side
ASYMMETRY_FAMILIES: dict[str, tuple[str, ...]] = {
    "gu_both": ("guf", "gue"),
    "guf": ("guf",),
    "gue": ("gue",),
    "rfe": ("rfe",),
    "ref": ("ref",),
    "ree": ("ree",),
}

Progress = Callable[[Iterable[Any]], Iterable[Any]]


def _each(items: Sequence[Any], progress: Progress | None) -> Iterable[Any]:
    return items if progress is None else progress(items)


def throughput_study(
    params: CPGParams,
    n_sets: int,
    rng: np.random.Generator,
    levels: Sequence[float] = (0.01, 0.1),
    u: float = 1.0,
    progress: Progress | None = None,
) -> pd.DataFrame:
    """Wall time of the first step cycle of ``n_sets`` perturbed sets in one batch.

    Parameters
    ----------
    params
        The centre of the perturbations.
    n_sets
        Parameter sets per level (memory grows linearly: about 1 kB per set).
    rng
        Source of the perturbations: ``params`` times 1 + level N(0, 1), per level.
    levels
        Relative perturbations.
    u
        The input of every set.
    progress
        Optional wrapper of the level iterable.

    Returns
    -------
    pandas.DataFrame
        Per level: perturbation, sets, seconds, ok_fraction (a full cycle found),
        cycle_mean and cycle_std of the left cycle duration (s).
    """
    rows = []
    z = params.to_vector()
    for scale in _each(levels, progress):
        sets = z * (1.0 + scale * rng.standard_normal((n_sets, 11)))
        t0 = time.perf_counter()
        b = step_cycle_batch(sets, u)
        sec = time.perf_counter() - t0
        rows.append(
            {
                "perturbation": scale,
                "sets": n_sets,
                "seconds": sec,
                "ok_fraction": float(np.mean(b.status == 0)),
                "cycle_mean": float(np.nanmean(b.cycle_left)),
                "cycle_std": float(np.nanstd(b.cycle_left)),
            }
        )
    return pd.DataFrame(rows)


def _batch_arrays(b: Any, n: int, k: int) -> tuple[list[np.ndarray], np.ndarray]:
    arrs = [
        a.reshape(n, k)
        for a in (b.swing_left, b.stance_left, b.swing_right, b.stance_right, b.flexor_overlap)
    ]
    return arrs, (b.status == 0).reshape(n, k)


def jc_histogram(level: float, jc: np.ndarray, bins: int = 100) -> pd.DataFrame:
    """Density histogram of Jc samples of one perturbation level.

    Parameters
    ----------
    level
        The perturbation level (a column of the result).
    jc
        The samples.
    bins
        Number of equal-width bins.

    Returns
    -------
    pandas.DataFrame
        perturbation, bin_left, bin_right, density (integrating to one).
    """
    density, edges = np.histogram(jc, bins=bins, density=True)
    return pd.DataFrame(
        {"perturbation": level, "bin_left": edges[:-1], "bin_right": edges[1:], "density": density}
    )


def sensitivity_study(
    params: CPGParams,
    n_sets: int,
    rng: np.random.Generator,
    periodic_sets: int = 0,
    levels: Sequence[float] = (0.01, 0.1),
    bins: int = 100,
    progress: Progress | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Jc (eq. 4-4) of normal perturbations of ``params`` at the six fit inputs.

    Per level, ``n_sets`` samples ``params`` times 1 + level N(0, 1) are evaluated in one
    batch on the seed's first step cycle; the first ``periodic_sets`` of them also on the
    symmetric periodic walking orbit (``periodic_cycle_batch``).

    Parameters
    ----------
    params
        The centre (the seed's Table 1).
    n_sets
        Samples per level.
    rng
        Source of the samples.
    periodic_sets
        Samples per level for the periodic-orbit Jc (0: skip).
    levels
        Relative perturbations.
    bins
        Bins of the first-cycle Jc histogram.
    progress
        Optional wrapper of the level iterable.

    Returns
    -------
    tuple of pandas.DataFrame
        The statistics per level (Jc quantiles, the share within twice the centre's Jc,
        the cycle's coefficient of variation at the middle input, H median, O mean, and
        the ``periodic_*`` columns) and the histograms (:func:`jc_histogram`).
    """
    z = params.to_vector()
    n, k = n_sets, FIT_INPUTS.size
    ref_arrs, ref_ok = _batch_arrays(step_cycle_batch(np.tile(z, (k, 1)), FIT_INPUTS), 1, k)
    ref_jc = cost_arrays(*ref_arrs, ref_ok)[4][0]
    rows, hist = [], []
    for scale in _each(levels, progress):
        sets = z * (1.0 + scale * rng.standard_normal((n, 11)))
        t0 = time.perf_counter()
        b = step_cycle_batch(np.repeat(sets, k, axis=0), np.tile(FIT_INPUTS, n))
        sec = time.perf_counter() - t0
        arrs, ok = _batch_arrays(b, n, k)
        h_part, _, o_part, _, jc = cost_arrays(*arrs, ok)
        hist.append(jc_histogram(scale, jc, bins))
        cyc = arrs[0] + arrs[1]
        rows.append(
            {
                "perturbation": scale,
                "sets": n,
                "seconds": sec,
                "all_inputs_ok": float(ok.all(axis=1).mean()),
                "jc_seed_first_cycle": ref_jc,
                "jc_p05": np.quantile(jc, 0.05),
                "jc_median": np.median(jc),
                "jc_p95": np.quantile(jc, 0.95),
                "within_2x_seed": float(np.mean(jc <= 2 * ref_jc)),
                "cycle_cv_mid_u": float(np.nanstd(cyc[:, k // 2]) / np.nanmean(cyc[:, k // 2])),
                "H_median": np.median(h_part),
                "O_mean": float(o_part.mean()),
            }
        )
        if periodic_sets:
            m = min(n, periodic_sets)
            t0 = time.perf_counter()
            pb = periodic_cycle_batch(np.repeat(sets[:m], k, axis=0), np.tile(FIT_INPUTS, m))
            sec_p = time.perf_counter() - t0
            sw, st = pb.swing.reshape(m, k), pb.stance.reshape(m, k)
            okp = pb.ok.reshape(m, k)
            jcp = cost_arrays(sw, st, sw, st, np.zeros((m, k)), okp)[4]
            rows[-1] |= {
                "periodic_sets": m,
                "periodic_seconds": sec_p,
                "periodic_all_ok": float(okp.all(axis=1).mean()),
                "periodic_jc_p05": np.quantile(jcp, 0.05),
                "periodic_jc_median": np.median(jcp),
                "periodic_jc_p95": np.quantile(jcp, 0.95),
            }
    return pd.DataFrame(rows), pd.concat(hist)


def asymmetry_factors(span: float, points: int) -> np.ndarray:
    """The side factors 1 - span .. 1 + span, ``points`` of them (odd keeps 1.0).

    Parameters
    ----------
    span
        Relative variation, in (0, 1) so that every factor stays positive.
    points
        Grid points per side.

    Returns
    -------
    ndarray
        The factors.

    Raises
    ------
    ValueError
        If ``span`` is not in (0, 1) or ``points`` < 1.
    """
    if not 0.0 < span < 1.0:
        raise ValueError(f"span: must be in (0, 1) to keep every factor positive, got {span}")
    if points < 1:
        raise ValueError(f"points: must be at least 1, got {points}")
    return np.linspace(1 - span, 1 + span, points)


def asymmetry_study(
    params: CPGParams,
    factors: np.ndarray,
    hip_width: float,
    families: dict[str, tuple[str, ...]] | None = None,
    progress: Progress | None = None,
) -> pd.DataFrame:
    """Gait of the uncoupled CPG with left and right factors on named parameters.

    For every family and pair (f_left, f_right) of ``factors`` the family's parameters
    of the uncoupled model (``params.uncoupled()``) are scaled per side; the steady
    orbit per fit input gives each limb's speed from its stance (:func:`stance_speed`),
    alpha = V_left / V_right, R = L / |alpha - 1| (eq. 4-5), the heading change per step
    (eq. 4-6) at the middle input, and Jc without M and C (``CostWeights.asymmetric``).

    Parameters
    ----------
    params
        The symmetric parameters (the seed's Table 1).
    factors
        Side factors (:func:`asymmetry_factors`).
    hip_width
        L of eq. 4-5/4-6 (m), finite and positive.
    families
        Parameters varied per family (default ``ASYMMETRY_FAMILIES``).
    progress
        Optional wrapper of the grid iterable.

    Returns
    -------
    pandas.DataFrame
        One row per family and factor pair.

    Raises
    ------
    ValueError
        If ``hip_width`` is not finite and positive.
    """
    if not (np.isfinite(hip_width) and hip_width > 0):
        raise ValueError(f"hip_width: must be finite and positive (m), got {hip_width}")
    families = ASYMMETRY_FAMILIES if families is None else families
    weights = CostWeights.asymmetric()
    mid = FIT_INPUTS.size // 2
    grid = [(fam, fl, fr) for fam in families for fl in factors for fr in factors]
    rows = []
    for fam, fl, fr in _each(grid, progress):
        names = families[fam]
        lr = params.uncoupled()
        lr = lr.with_side("left", **{n: getattr(params, n) * fl for n in names})
        lr = lr.with_side("right", **{n: getattr(params, n) * fr for n in names})
        gait = simulate_gait(lr)
        jc = cost_from_gait(gait, weights)
        vl, vr = stance_speed(gait.stance_left), stance_speed(gait.stance_right)
        alpha = speed_ratio(vl, vr)
        rows.append(
            {
                "family": fam,
                "factor_left": fl,
                "factor_right": fr,
                "u": FIT_INPUTS[mid],
                "alpha": alpha[mid],
                "walking_inputs": int(gait.walking.sum()),
                "turn_radius_m": float(turn_radius(alpha[mid], hip_width)),
                "heading_deg_per_step": float(
                    heading_change(vl[mid], vr[mid], gait.cycle_left[mid], hip_width)
                ),
                "jc": jc.total,
                "H": jc.H,
                "O": jc.O,
            }
        )
    return pd.DataFrame(rows)


def asymmetry_summary(grid: pd.DataFrame, max_jc: float = 0.1) -> pd.DataFrame:
    """Per family, the range of alpha, turn and heading over the grid points with Jc <= max_jc.

    Parameters
    ----------
    grid
        An :func:`asymmetry_study` table.
    max_jc
        The cost below which a gait counts.

    Returns
    -------
    pandas.DataFrame
        family, points, locked (of them, phase-locked walking at all six inputs),
        alpha_min, alpha_max, min_turn_diameter_m, max_heading_deg.
    """
    low = grid[grid.jc <= max_jc]
    return (
        low.groupby("family")
        .agg(
            points=("alpha", "size"),
            locked=("walking_inputs", lambda s: int((s == FIT_INPUTS.size).sum())),
            alpha_min=("alpha", "min"),
            alpha_max=("alpha", "max"),
            min_turn_diameter_m=("turn_radius_m", lambda s: 2 * s.min()),
            max_heading_deg=("heading_deg_per_step", lambda s: s.abs().max()),
        )
        .reset_index()
    )
