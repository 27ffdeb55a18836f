"""The findings section of the ``movement_cmes`` report (where the deviation comes from,
the OCP's targets), from the saved tables alone."""

from __future__ import annotations

import numpy as np
import pandas as pd

from experiments.core.config import ExperimentConfig
from experiments.kinds.movement_cmes.figures import (
    _case_rows,
    _first_cases,
    _level,
)
from experiments.kinds.movement_cmes.tables import THUMB
from experiments.reporting.seed_figures import TORQUE_ERROR_PCT
from experiments.reporting.tools import (
    md_table,
)
from ocp.model import base_name


def findings(config: ExperimentConfig, tables) -> str:
    tracking, stats = tables["tracking"], tables["ocp_stats"]
    controlled = tracking[tracking.controlled]
    means = controlled.groupby(["method", "stiffness"], sort=False).mean_abs_dev_pct_rom.mean()
    lines = [
        "## Findings",
        "",
        "Mean deviation over the controlled DOFs and movements (% of ROM; seed: < 5% on "
        "most DOFs):",
    ]
    lines += [f"- {m}, {_level(k)}: {v:.2f}%" for (m, k), v in means.items()]
    if "motion" in controlled:  # result folders written before the column existed lack it
        by_motion = controlled.pivot_table(
            index=["method", "stiffness"],
            columns="motion",
            values="mean_abs_dev_pct_rom",
            sort=False,
        )
        lines += [
            "",
            "The same split into the cDOFs each movement moves (dynamic) and those it holds "
            "(static), % of ROM:",
            "",
            md_table(by_motion.reset_index(), floatfmt=".2f"),
        ]
    failed = stats[~stats.success]
    lines += ["", f"Failed solves: {len(failed)} of {len(stats)} cases."]
    lines += [f"- {r.movement} {r.stiffness} {r.method}: {r.status}" for r in failed.itertuples()]
    lines += _ocp_targets(controlled, stats)
    lines += [
        "",
        "Torque reconstruction error at the cDOFs, 99th percentile (% of max static "
        f"torque; seed: < {TORQUE_ERROR_PCT:g}%), first movement:",
    ]
    for method, label in _first_cases(config, tables):
        err = _case_rows(config, tables["torque_error"], method, label)
        values = err.error_pct_max_static_torque.to_numpy()
        thumb = err.dof.map(base_name).isin(THUMB)
        non_thumb = err[~thumb].error_pct_max_static_torque.to_numpy()
        clipped = _case_rows(config, stats, method, label).clipped_fraction.iloc[0]
        without = (  # only where the run has a thumb CMC cDOF (and another one)
            f", without the thumb CMC {np.percentile(non_thumb, 99):.4f}%"
            if thumb.any() and non_thumb.size
            else ""
        )
        lines.append(
            f"- {method}, {_level(label)}: all cDOFs {np.percentile(values, 99):.3f}%"
            f"{without}; clipped excitations {100 * clipped:.1f}%"
        )
    diagnostics = tables.get("diagnostics")
    if diagnostics is not None:
        lines += [
            "",
            "### Where the deviation of the sequential method comes from",
            "",
            "Each row re-runs the method with one suspected source removed or changed.",
            "",
            md_table(_shown_diagnostics(diagnostics, controlled), floatfmt=".3f"),
        ]
    return "\n".join(lines)


#: the ``diagnostics`` columns as the report's table heads them (narrow enough to fit)
_DIAGNOSTIC_COLUMNS = {
    "mean_abs_dev_pct_rom": "mean dev (% ROM)",
    "mean_abs_dev_pct_rom_without_thumb": "without thumb CMC",
    "clipping_fraction": "clipped fraction",
    "torque_error_p99_pct": "torque error p99 (%)",
    "failed_solves": "failed solves",
}


def _shown_diagnostics(diagnostics: pd.DataFrame, controlled: pd.DataFrame) -> pd.DataFrame:
    """The ``diagnostics`` table as the report shows it: the column without the thumb CMC
    only when the run has a thumb CMC cDOF (on another model it repeats the mean)."""
    if not controlled.dof.map(base_name).isin(THUMB).any():
        diagnostics = diagnostics.drop(columns="mean_abs_dev_pct_rom_without_thumb")
    return diagnostics.rename(columns=_DIAGNOSTIC_COLUMNS)


def _ocp_targets(controlled: pd.DataFrame, stats: pd.DataFrame) -> list[str]:
    """The issue's OCP targets measured on this run (nothing when no OCP ran)."""
    ocp = stats[stats.method == "ocp"]
    if ocp.empty:
        return []
    wall = ocp.wall_seconds
    lines = [
        "",
        "### The trajectory optimisation against its targets",
        "",
        f"- Converged: {int(ocp.success.sum())} of {len(ocp)} OCPs.",
    ]
    if "message" in ocp:
        retried = ocp[ocp.message.fillna("").str.contains("re-solved")]
        lines += [f"  - {r.movement} {r.stiffness}: {r.message}" for r in retried.itertuples()]
    lines += [
        f"- OCP wall seconds (build, solve, recovery; one core each): median {wall.median():.1f},"
        f" p90 {wall.quantile(0.9):.1f}, max {wall.max():.1f}, sum {wall.sum():.0f} "
        f"(target: <= 2 s per second of movement).",
        f"- Clipped excitations: OCP max {100 * ocp.clipped_fraction.max():.2f}%, sequential "
        f"{100 * stats[stats.method == 'sequential'].clipped_fraction.min():.1f}-"
        f"{100 * stats[stats.method == 'sequential'].clipped_fraction.max():.1f}%.",
    ]
    per_movement = controlled.pivot_table(
        index=["stiffness", "movement"], columns="method", values="mean_abs_dev_pct_rom"
    )
    if {"ocp", "sequential"} <= set(per_movement.columns) and "1" in per_movement.index:
        at_k = per_movement.loc["1"].dropna(subset=["ocp"])
        n = controlled[controlled.stiffness == "1"].movement.nunique()
        below = at_k.index[at_k.ocp < 5].tolist()
        worse = at_k[at_k.ocp > at_k.sequential]
        lines += [
            f"- At 1 x K*: OCP mean deviation < 5% of ROM on {len(below)} of {n} movements; "
            f"at least as good as the sequential method on {len(at_k) - len(worse)} of {n}.",
        ]
        lines += [
            f"  - worse: {m} (OCP {r.ocp:.2f}%, sequential {r.sequential:.2f}%)"
            for m, r in worse.iterrows()
        ]
    return lines
