"""The report of ``movement_cmes`` (the rows of its tables are made in ``tables.py`` of
this package, its figures in ``figures.py``).

``report`` draws the figures and writes the summary and findings from the saved tables
alone (``tracking``, ``ocp_stats``, ``stiffness``, the first movement's ``trajectories``,
``cmes`` and ``torque_error``, and ``diagnostics`` when written), so ``experiments report
DIR`` rebuilds exactly what a run wrote.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from experiments.core.config import ExperimentConfig
from experiments.core.context import RunContext
from experiments.fields.model import load_configured_model
from experiments.kinds.movement_cmes.figures import (
    _case_rows,
    _first_cases,
    _level,
    deviation_boxplots,
    heatmap_figure,
    stiffness_figure,
    trace_figure,
)
from experiments.kinds.movement_cmes.findings import findings
from experiments.kinds.movement_cmes.render import render_cases
from experiments.kinds.movement_cmes.spread import spread_findings
from experiments.kinds.movement_cmes.stiffness import (
    correlations,
    desired_measured,
    stiffness_findings,
)
from experiments.kinds.movement_cmes.tables import FINGERS
from experiments.kinds.movement_cmes.targets import TARGETS
from experiments.reporting.targets import Measurement, report_targets
from experiments.reporting.tools import (
    dof_labels,
    md_table,
    pyplot,
    range_text,
)
from ocp.model import base_name

# base names (ocp.model.base_name), so that any hand model matches (myoarm_r's cmc_flexion)


def report(config: ExperimentConfig, tables, ctx: RunContext) -> None:
    """Figures, summary and findings from the saved tables only (``tracking``,
    ``ocp_stats``, ``stiffness``, the first movement's ``trajectories``, ``cmes`` and
    ``torque_error``, and ``diagnostics`` when written)."""
    pyplot()  # the Agg backend before any figure is made
    labels = dof_labels(config.model)
    for method in dict.fromkeys(m for m, _ in _first_cases(config, tables)):
        trace_figure(config, tables, ctx, method, labels)
        heatmap_figure(config, tables, ctx, method)
    deviation_boxplots(tables["tracking"], ctx)
    stiffness_figure(ctx, tables["stiffness"], labels)
    report_targets(ctx, TARGETS, target_measurements(config, tables))
    ctx.summary(
        _summary(tables["tracking"], tables["ocp_stats"]),
        markdown=_summary_markdown(tables["tracking"], tables["ocp_stats"], labels),
    )
    ctx.report(findings(config, tables))
    if config.stiffness_unit == "nm_per_rad":
        ctx.report(
            "Stiffness levels are in N m/rad (`stiffness_unit: nm_per_rad`): K* = 1 N m/rad "
            'on every cDOF, so "1 x K*" below is 1 N m/rad (the seed\'s protocol for Figs. '
            "3-4 to 3-7; the `k_star` table lists the values)."
        )
    ctx.report(
        stiffness_findings(tables["stiffness"], tables["tracking"], tables["ocp_stats"], labels)
    )
    if tables.get("forward_spread") is not None:
        noise = config.forward_spread.noise
        ctx.report(spread_findings(tables["tracking"], tables["forward_spread"], noise))
    if config.render.enabled:
        model = load_configured_model(config, config.stiffness_unit)
        render_cases(model, config.render, tables, ctx)


def _diagnostic(tables, variant: str, label: str, column: str) -> float:
    """One value of the ``diagnostics`` table (NaN when it was not written)."""
    diagnostics = tables.get("diagnostics")
    if diagnostics is None:
        return float("nan")
    row = diagnostics[(diagnostics.variant == variant) & (diagnostics.stiffness == label)]
    return float(row[column].iloc[0]) if len(row) else float("nan")


def _p99(values: np.ndarray) -> float:
    return float(np.percentile(values, 99))


def _worst_dof(rows: pd.DataFrame, column: str, statistic, labels: dict, fmt: str) -> str:
    """A miss's diagnosis from the run's own cDOFs (never a DOF the model may not have):
    the cDOF whose ``statistic`` of ``column`` is largest, and the value without it.

    Parameters
    ----------
    rows
        Rows with a ``dof`` column and ``column`` (tracking or torque-error rows); rows
        without a finite value (a failed solve's frames) are left out.
    column
        The measured quantity.
    statistic
        Of the values (``np.mean``, a percentile).
    labels
        Readable DOF names (``dof_labels``).
    fmt
        The values' format.

    Returns
    -------
    str
        ``"worst cDOF thumb CMC flexion (3.21%); without it 0.84%"``, or, with one cDOF,
        ``"its one cDOF elbow flexion: 1.20%"``.
    """
    rows = rows[np.isfinite(rows[column].to_numpy(float))]  # a failed frame has no value
    per_dof = rows.groupby("dof", sort=False)[column].agg(statistic)
    if per_dof.empty:
        return ""
    worst = str(per_dof.idxmax())
    name = labels.get(worst, worst)
    if len(per_dof) == 1:
        return f"its one cDOF {name}: {per_dof[worst]:{fmt}}%"
    rest = float(statistic(rows[rows.dof != worst][column].to_numpy()))
    return f"worst cDOF {name} ({per_dof[worst]:{fmt}}%); without it {rest:{fmt}}%"


def target_measurements(config: ExperimentConfig, tables) -> list[Measurement]:
    """The seed targets of ``movement_cmes`` measured on the saved tables, with a reason
    for each miss from the ``diagnostics`` table (thumb CMC, joint damping).

    Parameters
    ----------
    config
        The run's config.
    tables
        ``tracking``, ``torque_error``, ``stiffness`` and, when written, ``diagnostics``.

    Returns
    -------
    list of Measurement
        Mean deviation per method and level (all movements), torque error p99 per method
        and level (first movement), the stiffness correlations per method.
    """
    controlled = tables["tracking"][tables["tracking"].controlled]
    labels = dof_labels(config.model)
    out = []
    for (method, label), part in controlled.groupby(["method", "stiffness"], sort=False):
        mean = float(part.mean_abs_dev_pct_rom.mean())
        damped = _diagnostic(tables, "joint damping x 0.1", label, "mean_abs_dev_pct_rom")
        reason = _worst_dof(part, "mean_abs_dev_pct_rom", np.mean, labels, ".2f")
        if np.isfinite(damped) and method == "sequential" and damped < mean:
            reason += f"; with joint damping x 0.1 {damped:.2f}% (docs/model.md)"
        out.append(Measurement("mean_deviation", mean, f"{method}, {_level(label)}", reason))
    for method, label in _first_cases(config, tables):
        err = _case_rows(config, tables["torque_error"], method, label)
        p99 = float(np.percentile(err.error_pct_max_static_torque, 99))
        reason = _worst_dof(err, "error_pct_max_static_torque", _p99, labels, ".3f")
        damped = _diagnostic(tables, "joint damping x 0.1", label, "torque_error_p99_pct")
        if np.isfinite(damped) and method == "sequential" and damped < p99:
            reason += f"; with joint damping x 0.1 {damped:.3f}% (docs/model.md)"
        out.append(Measurement("torque_error_p99", p99, f"{method}, {_level(label)}", reason))
    stiffness = tables["stiffness"]
    corr = correlations(stiffness)
    for method, part in corr.groupby("method", sort=False):
        r = part.dropna(subset=["r_frames"])
        fingers = (  # a finding of the hand models: said only where the run has fingers
            ", and K* levels span little stiffness on the fingers"
            if part.dof.map(base_name).isin(FINGERS).any()
            else ""
        )
        spread = (
            f"r per cDOF {range_text(r.r_frames, r.dof, labels)}; within one level "
            f"{np.nanmean(part.r_within_level):.2f}: along a movement the coactivation follows "
            f"the torque demand{fingers} (docs/dynamic_cmes.md)"
            if len(r)
            else ""
        )
        out.append(
            Measurement(
                "coactivation_stiffness_r",
                float(np.nanmean(part.r_frames)) if len(r) else np.nan,
                method,
                spread,
            )
        )
    fingers = desired_measured(stiffness[stiffness.dof.map(base_name).isin(FINGERS)])
    for method, part in fingers.groupby("method", sort=False):
        r = part.dropna(subset=["r"])
        pairs = zip(r.dof, r.ratio, strict=True)
        reason = ", ".join(f"{d.removesuffix('_flexion_r').upper()} {v:.2f}" for d, v in pairs)
        out.append(
            Measurement(
                "desired_measured_r",
                float(r.r.mean()) if len(r) else np.nan,
                method,
                f"median measured / desired stiffness at the K* levels: {reason}",
            )
        )
    return out


def _tracking_tables(
    tracking: pd.DataFrame,
) -> tuple[list[tuple[str, str, pd.DataFrame]], pd.DataFrame | None]:
    """The summaries' tracking figures: per method, the first movement's mean |deviation|
    per cDOF x stiffness (with a MEAN row); and, over several movements, the mean over the
    cDOFs per movement x (method, stiffness) (None for one movement)."""
    controlled = tracking[tracking.controlled]
    first = controlled[controlled.movement == controlled.movement.iloc[0]]
    per_method = []
    for method, part in first.groupby("method", sort=False):
        table = part.pivot_table(
            index="dof", columns="stiffness", values="mean_abs_dev_pct_rom", sort=False
        )
        table.loc["MEAN"] = table.mean()
        per_method.append((method, part.movement.iloc[0], table))
    if controlled.movement.nunique() < 2:
        return per_method, None
    means = controlled.pivot_table(
        index="movement", columns=["method", "stiffness"], values="mean_abs_dev_pct_rom", sort=False
    )
    return per_method, means


def _summary(tracking: pd.DataFrame, stats: pd.DataFrame) -> str:
    per_method, means = _tracking_tables(tracking)
    lines = []
    for method, movement, table in per_method:
        lines += [
            f"Tracking of {movement} by the {method} method: mean |deviation| per "
            "controlled DOF, % of ROM (columns: stiffness x K*)",
            table.to_string(float_format=lambda v: f"{v:7.2f}"),
            "",
        ]
    if means is not None:
        lines += [
            "Mean over the cDOFs per movement, % of ROM",
            means.to_string(float_format=lambda v: f"{v:6.2f}"),
            "",
        ]
    columns = [
        "movement",
        "stiffness",
        "method",
        "status",
        "iterations",
        "wall_seconds",
        "clipped_fraction",
        "torque_error_p99_pct",
    ]
    lines.append(_frames(stats)[columns].to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    return "\n".join(lines)


def _frames(stats: pd.DataFrame) -> pd.DataFrame:
    """``ocp_stats`` with the sequential status (``151 optimal``: QPs, one per frame)
    written as what it counts: ``151 frames optimal``."""
    sequential = stats.method == "sequential"
    status = stats.status.astype(str).where(
        ~sequential, stats.status.astype(str).str.replace(" optimal", " frames optimal")
    )
    return stats.assign(status=status)


_STATS_COLUMNS = {
    "movement": "movement",
    "stiffness": "stiffness (x K*)",
    "method": "method",
    "status": "status",
    "iterations": "iterations",
    "wall_seconds": "wall s",
    "clipped_fraction": "clipped fraction",
    "torque_error_p99_pct": "torque error p99 (%)",
}


def _summary_markdown(tracking: pd.DataFrame, stats: pd.DataFrame, labels: dict) -> str:
    """The summary for the report: the same figures as the console's, as real tables."""
    per_method, means = _tracking_tables(tracking)
    lines = []
    for method, movement, table in per_method:
        table.index = [labels.get(d, d) if d != "MEAN" else "**mean**" for d in table.index]
        table.columns = [_level(str(c)) for c in table.columns]
        lines += [
            f"Tracking of {movement} by the {method} method: mean |deviation| per cDOF, % of ROM:",
            "",
            md_table(table.rename_axis("cDOF").reset_index(), floatfmt=".2f"),
            "",
        ]
    if means is not None:
        means.columns = [f"{m}, {_level(str(k))}" for m, k in means.columns]
        lines += [
            "Mean over the cDOFs per movement, % of ROM:",
            "",
            md_table(means.reset_index(), floatfmt=".2f"),
            "",
        ]
    shown = _frames(stats)[list(_STATS_COLUMNS)].rename(columns=_STATS_COLUMNS)
    lines += [
        "Solves per case (sequential: one QP per frame, `status` counts the optimal frames):",
        "",
        md_table(shown, floatfmt=".3g"),
    ]
    return "\n".join(lines)
