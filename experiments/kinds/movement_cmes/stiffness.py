"""The stiffness analyses of the ``movement_cmes`` report (seed Fig. 3-6B, 3-7B and 3-9).

All of them read the saved tables only: ``stiffness`` (per frame and cDOF: the desired
stiffness K*, the measured stiffness K = -dtau/dq of eq. 3-9/3-10 and the coactivation of
eq. 3-11) and ``tracking`` (the forward check's mean |deviation| per case and cDOF).

- ``correlations``: Pearson r of measured stiffness against coactivation per method and
  cDOF, pooled three ways. The seed's (Fig. 3-7B: "for each datum ... a range of desired
  stiffnesses (0; 0.5 K*; K*; 1.5 K*; 2 K*)") is every frame of every movement at the
  levels with stiffness rows; it is set beside the r within one level and the r of the
  per-case means, which separate what varies along a movement (the torque demand) from
  what varies between levels.
- ``r_side_by_side``: those r per cDOF with the methods in adjacent columns and a mean
  row, beside the seed's mean r (``TARGETS``' ``coactivation_stiffness_r``).
- ``slopes``: measured against desired stiffness per method and level (Fig. 3-6B).
- ``stiffness_gain``: the tracking at each level against 0 x K* and "any" per method: what
  stiffness buys in the open-loop forward check (Fig. 3-9).
- ``level_table``: per level, each method's tracking, on how many movements the OCP
  tracks at least as well as the sequential method, and the OCP's solves (converged,
  wall seconds, iterations) from ``ocp_stats``.

The forward-check spread under excitation noise is in ``spread.py``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from experiments.kinds.movement_cmes.figures import _level
from experiments.kinds.movement_cmes.tables import case_tracking
from experiments.kinds.movement_cmes.targets import TARGETS
from experiments.reporting.targets import find_target
from experiments.reporting.tools import md_table

_R_COLUMNS = ["r_frames", "r_within_level", "r_case_means"]

__all__ = [
    "correlations",
    "desired_measured",
    "level_table",
    "r_side_by_side",
    "slopes",
    "stiffness_findings",
    "stiffness_gain",
]


def _pearson(x: np.ndarray, y: np.ndarray) -> float:
    """Pearson r over the finite pairs; NaN with fewer than 3 or when either is constant."""
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if len(x) < 3 or np.std(x) == 0 or np.std(y) == 0:
        return float("nan")
    return float(np.corrcoef(x, y)[0, 1])


def _with_rows(stiffness: pd.DataFrame) -> pd.DataFrame:
    """The frames of the levels that have stiffness rows (every level but "any")."""
    return stiffness[stiffness.stiffness.astype(str) != "any"]


def correlations(stiffness: pd.DataFrame) -> pd.DataFrame:
    """Pearson r of measured stiffness against coactivation (eq. 3-11), per method and cDOF.

    Parameters
    ----------
    stiffness : pandas.DataFrame
        The ``stiffness`` table (movement, stiffness, method, dof, k_measured, coactivation).

    Returns
    -------
    pandas.DataFrame
        method, dof and three r, all over the levels with stiffness rows ("any" left out):
        ``r_frames`` (every frame of every movement and level: the seed's pooling),
        ``r_within_level`` (the r over frames at one level, averaged over the levels) and
        ``r_case_means`` (over the per-(movement, level) means). NaN where a quantity does
        not vary.
    """
    rows = []
    for (method, dof), part in _with_rows(stiffness).groupby(["method", "dof"], sort=False):
        within = [
            _pearson(level.k_measured.to_numpy(), level.coactivation.to_numpy())
            for _, level in part.groupby("stiffness", sort=False)
        ]
        means = part.groupby(["movement", "stiffness"], sort=False)[["k_measured", "coactivation"]]
        means = means.mean()
        rows.append(
            {
                "method": method,
                "dof": dof,
                "r_frames": _pearson(part.k_measured.to_numpy(), part.coactivation.to_numpy()),
                "r_within_level": float(np.nanmean(within))
                if np.isfinite(within).any()
                else np.nan,
                "r_case_means": _pearson(
                    means.k_measured.to_numpy(), means.coactivation.to_numpy()
                ),
            }
        )
    return pd.DataFrame(
        rows, columns=["method", "dof", "r_frames", "r_within_level", "r_case_means"]
    )


#: the seed's mean r of coactivation against measured stiffness (Fig. 3-7B), declared once
SEED_R = find_target(TARGETS, "coactivation_stiffness_r").seed
SEED_COLUMN = "seed (Fig. 3-7B)"


def r_side_by_side(corr: pd.DataFrame, labels: dict | None = None) -> pd.DataFrame:
    """The ``correlations`` with the methods side by side, beside the seed's mean r.

    Parameters
    ----------
    corr : pandas.DataFrame
        ``correlations(stiffness)``: method, dof and the three r.
    labels : dict, optional
        Readable DOF names (``dof_labels``); the DOF's own name where missing.

    Returns
    -------
    pandas.DataFrame
        One row per cDOF (in the order the table has them) and a last row ``**mean**``
        (the mean over the cDOFs, NaN left out); columns ``cDOF``, then per r column
        (``r_frames``, ``r_within_level``, ``r_case_means``) one column per method in run
        order (``sequential r_frames``, ``ocp r_frames``, ...), and ``seed (Fig. 3-7B)``:
        the seed's mean r on the mean row, empty on the cDOF rows (the seed gives a mean and
        a range, no value per cDOF).
    """
    labels = labels or {}
    methods = list(dict.fromkeys(corr.method))
    dofs = list(dict.fromkeys(corr.dof))
    wide = corr.pivot(index="dof", columns="method", values=_R_COLUMNS).reindex(dofs)
    columns = [(r, m) for r in _R_COLUMNS for m in methods]
    wide = wide[columns]
    wide.loc["**mean**"] = wide.mean()
    wide.columns = [f"{m} {r}" for r, m in columns]
    wide[SEED_COLUMN] = np.nan
    wide.loc["**mean**", SEED_COLUMN] = SEED_R
    wide.index = [labels.get(d, d) for d in wide.index]
    return wide.rename_axis("cDOF").reset_index()


def level_table(tracking: pd.DataFrame, stats: pd.DataFrame) -> pd.DataFrame:
    """Per stiffness level: the tracking of each method and the OCP's solves.

    Parameters
    ----------
    tracking : pandas.DataFrame
        The ``tracking`` table (a failed OCP has no rows: it is not simulated).
    stats : pandas.DataFrame
        The ``ocp_stats`` table (method, stiffness, success, wall_seconds, iterations).

    Returns
    -------
    pandas.DataFrame
        One row per level (run order): ``stiffness``; per method the mean |deviation|
        over its simulated movements and the cDOFs (% of ROM); with both methods,
        ``ocp <= sequential`` ("n of m": the movements where both were simulated and the
        OCP's mean over the cDOFs is at most the sequential one's); with OCP solves,
        ``ocp converged`` ("n of m" cases), ``ocp wall s median`` / ``max`` and ``ocp
        iterations median`` / ``max`` over all of the level's OCPs, failed ones included.
    """
    keys = ("stiffness", "movement", "method")
    per_case = case_tracking(tracking.assign(stiffness=tracking.stiffness.astype(str)), keys)
    per_case = per_case.unstack("method")
    stats = stats.assign(stiffness=stats.stiffness.astype(str))
    ocp = stats[stats.method == "ocp"]
    levels = list(dict.fromkeys([*stats.stiffness, *per_case.index.get_level_values(0)]))
    rows = []
    for level in levels:
        row: dict = {"stiffness": level}
        part = per_case.loc[level] if level in per_case.index.get_level_values(0) else None
        for method in per_case.columns:
            row[method] = part[method].mean() if part is not None else np.nan
        if part is not None and {"ocp", "sequential"} <= set(part.columns):
            both = part.dropna(subset=["ocp", "sequential"])
            row["ocp <= sequential"] = f"{int((both.ocp <= both.sequential).sum())} of {len(both)}"
        solves = ocp[ocp.stiffness == level]
        if len(solves):
            row["ocp converged"] = f"{int(solves.success.sum())} of {len(solves)}"
            row["ocp wall s median"] = float(solves.wall_seconds.median())
            row["ocp wall s max"] = float(solves.wall_seconds.max())
            row["ocp iterations median"] = float(solves.iterations.median())
            row["ocp iterations max"] = int(solves.iterations.max())
        rows.append(row)
    return pd.DataFrame(rows)


def desired_measured(stiffness: pd.DataFrame) -> pd.DataFrame:
    """Per method and cDOF: Pearson r of desired vs measured stiffness over the frames with
    a desired value (levels with stiffness rows; NaN when the desired value does not vary)
    and the median ratio measured / desired where desired > 0."""
    rows = []
    for (method, dof), part in stiffness.groupby(["method", "dof"], sort=False):
        part = part[np.isfinite(part.k_desired) & np.isfinite(part.k_measured)]
        kd, km = part.k_desired.to_numpy(), part.k_measured.to_numpy()
        positive = kd > 0
        rows.append(
            {
                "method": method,
                "dof": dof,
                "r": _pearson(kd, km),
                "ratio": np.median(km[positive] / kd[positive]) if positive.any() else np.nan,
            }
        )
    return pd.DataFrame(rows, columns=["method", "dof", "r", "ratio"])


def slopes(stiffness: pd.DataFrame) -> pd.DataFrame:
    """Measured against desired stiffness per method and level (seed Fig. 3-6B).

    Parameters
    ----------
    stiffness : pandas.DataFrame
        The ``stiffness`` table.

    Returns
    -------
    pandas.DataFrame
        method, stiffness (the levels with K* > 0), ``slope`` (least squares through the
        origin over every frame and cDOF: sum K* K / sum K*^2, 1 when the measured
        stiffness is the desired one), ``median_ratio`` (median of K / K*) and
        ``within_10pct`` (fraction of frames x cDOFs with |K / K* - 1| <= 0.1).
    """
    rows = []
    for (method, level), part in stiffness.groupby(["method", "stiffness"], sort=False):
        part = part[np.isfinite(part.k_desired) & np.isfinite(part.k_measured)]
        part = part[part.k_desired > 0]
        if part.empty:
            continue
        kd, km = part.k_desired.to_numpy(), part.k_measured.to_numpy()
        ratio = km / kd
        rows.append(
            {
                "method": method,
                "stiffness": level,
                "slope": float(kd @ km / (kd @ kd)),
                "median_ratio": float(np.median(ratio)),
                "within_10pct": float(np.mean(np.abs(ratio - 1) <= 0.1)),
            }
        )
    return pd.DataFrame(
        rows, columns=["method", "stiffness", "slope", "median_ratio", "within_10pct"]
    )


def stiffness_gain(tracking: pd.DataFrame) -> pd.DataFrame:
    """What stiffness buys in the forward check: tracking per method and level against
    0 x K* and "any" (seed Fig. 3-9).

    Parameters
    ----------
    tracking : pandas.DataFrame
        The ``tracking`` table (movement, stiffness, method, dof, controlled,
        mean_abs_dev_pct_rom).

    Returns
    -------
    pandas.DataFrame
        One row per level (run order), per method the mean |deviation| over movements and
        cDOFs (% of ROM) and, where those levels ran, the gain against 0 x K*
        (``<method> vs 0``: deviation at 0 minus at this level; > 0 means stiffness helped)
        and against "any" (``<method> vs any``).
    """
    controlled = tracking[tracking.controlled]
    means = controlled.pivot_table(
        index="stiffness", columns="method", values="mean_abs_dev_pct_rom", sort=False
    )
    out = pd.DataFrame(index=means.index)
    for method in means.columns:
        out[method] = means[method]
        for base in ("0", "any"):
            if base in means.index:
                out[f"{method} vs {base}"] = means.loc[base, method] - means[method]
    return out.rename_axis("stiffness").reset_index()


def _negative_stiffness(stiffness: pd.DataFrame, labels: dict) -> str:
    """One paragraph on the negative measured stiffness: how much, where, and why."""
    negative = stiffness[stiffness.k_measured < 0]
    if negative.empty:
        return "Measured stiffness is positive in every frame and cDOF."
    worst = negative.loc[negative.k_measured.idxmin()]
    share = 100 * len(negative) / len(stiffness)
    with_rows = negative[~negative.stiffness.isin(["any", "0"])]
    where = ", ".join(labels.get(d, d) for d in dict.fromkeys(with_rows.dof))
    text = (
        f"**Negative measured stiffness** ({share:.0f}% of frames x cDOFs; lowest "
        f"{worst.k_measured:.2f} N m/rad at {labels.get(worst.dof, worst.dof)}, "
        f"{_level(worst.stiffness)}) is real, not an error: -dtau/dq of the muscle torque "
        'can be negative where no stiffness row asks for more, i.e. at "any" (no rows) '
        "and at 0 x K* (rows asking for zero); the muscles' torque then weakens as the "
        "joint is displaced."
    )
    if where:
        text += (
            f" At the K* levels it remains only at {where}, where the muscles cannot "
            "produce K* (too few muscles there, docs/model.md)."
        )
    return text


def stiffness_findings(
    stiffness: pd.DataFrame, tracking: pd.DataFrame, stats: pd.DataFrame, labels: dict
) -> str:
    """The report's stiffness section: r per cDOF pooled three ways with the methods side
    by side and the seed's mean r, the slopes of measured against desired stiffness per
    level, the tracking and the OCP's solves per level, mean stiffness and coactivation per
    level, what stiffness buys in tracking, and the negative stiffness."""
    corr = correlations(stiffness)
    means = stiffness.groupby(["method", "stiffness"], sort=False)[["k_measured", "coactivation"]]
    lines = [
        "### Stiffness and coactivation during the movements (seed Fig. 3-6B, 3-7B)",
        "",
        "Pearson r of measured stiffness against coactivation (eq. 3-11) per cDOF, over the "
        'levels with stiffness rows ("any" left out), per method side by side. `r_frames` '
        "pools every frame of every movement and level (the seed's Fig. 3-7B: mean r = "
        f"{SEED_R:g}, thumb flexion 0.57 to wrist rotation 0.99; the seed gives no value per "
        "cDOF); `r_within_level` is the r over the frames of one level, averaged over the "
        "levels; `r_case_means` is over the per-(movement, level) means. Along a movement "
        "the coactivation follows the torque demand, so frame-to-frame variation within a "
        "level dilutes the pooled r unless the levels span a wide range of stiffness "
        "(docs/dynamic_cmes.md):",
        "",
    ]
    if corr.empty:
        lines.append("(no level with stiffness rows ran)")
    else:
        lines.append(md_table(r_side_by_side(corr, labels), floatfmt=".2f"))
    slope = slopes(stiffness)
    if not slope.empty:
        lines += [
            "",
            "Measured against desired stiffness per level (Fig. 3-6B): the slope of K on K* "
            "through the origin over every frame and cDOF, the median K / K*, and the "
            "fraction of frames x cDOFs within 10% of K*:",
            "",
            md_table(slope.assign(stiffness=slope.stiffness.map(_level)), floatfmt=".3f"),
        ]
    per_level = level_table(tracking, stats)
    gain = stiffness_gain(tracking)
    lines += [
        "",
        "Tracking per level: mean |deviation| over each method's simulated movements and "
        "the cDOFs (% of ROM; a failed OCP is not simulated), the movements on which the "
        "OCP tracks at least as well as the sequential method, and the OCP's solves (wall "
        "seconds: build, solve, recovery, one core each):",
        "",
        md_table(per_level.assign(stiffness=per_level.stiffness.map(_level)), floatfmt=".3g"),
        "",
        "What stiffness buys in the open-loop forward check (Fig. 3-9): mean |deviation| over "
        'movements and cDOFs, % of ROM, and the gain against 0 x K* and "any" (> 0: the '
        "level tracks better):",
        "",
        md_table(gain.assign(stiffness=gain.stiffness.map(_level)), floatfmt=".2f"),
        "",
        "Mean measured stiffness (N m/rad) and coactivation per method and level:",
        "",
        md_table(
            means.mean().reset_index().assign(stiffness=lambda t: t.stiffness.map(_level)),
            floatfmt=".3f",
        ),
        "",
        _negative_stiffness(stiffness, labels),
    ]
    return "\n".join(lines)
