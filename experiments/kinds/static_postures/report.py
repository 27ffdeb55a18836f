"""The report of the ``static_postures`` kind: figures and text from the saved tables
alone (``experiments report DIR``), seed Fig. 3-3 to 3-7 and the solver comparison."""

from __future__ import annotations

import numpy as np
import pandas as pd

from experiments.core.context import RunContext
from experiments.kinds.static_postures.figures import (
    cme_figure,
    pronation_figure,
    solver_figure,
    stiffness_figures,
    torque_error_figure,
)
from experiments.kinds.static_postures.tables import first, meta_row, supinating_muscles, timing
from experiments.kinds.static_postures.targets import TARGETS
from experiments.reporting.seed_figures import TORQUE_ERROR_PCT
from experiments.reporting.targets import Measurement, report_targets
from experiments.reporting.tools import Tables, dof_labels, md_table, range_text
from solvers.static_reference import FAST_PATH, REFERENCE, TIMING_BATCH, meets_criteria

__all__ = ["report"]


def report(config, tables: Tables, ctx: RunContext) -> None:
    """Figures and report text from the tables only (``experiments report DIR``)."""
    if "solver_comparison" in tables:
        solver_figure(config, tables, ctx)
    torque_error_figure(config, tables, ctx)
    cme_figure(config, tables, ctx)
    pronation_figure(config, tables, ctx)
    stiffness_figures(config, tables, ctx)
    report_targets(ctx, TARGETS, target_measurements(config, tables))
    sections = (
        _setup_text,
        _throughput_text,
        _seed_text,
        _tables_text,
        _reference_text,
        _derivative_text,
    )
    ctx.report("\n".join(line for section in sections for line in section(config, tables)))
    ctx.summary(_summary_line(tables))


def target_measurements(config, tables: Tables) -> list[Measurement]:
    """The seed targets of ``static_postures`` (Fig. 3-3 to 3-7) measured on the saved
    tables ``static_summary``, ``static_meta`` and ``stiffness_regression``.

    Parameters
    ----------
    config
        The run's config (its model names the DOF labels).
    tables
        The run's tables.

    Returns
    -------
    list of Measurement
        Torque error p99 (worst level), the largest CME at "any", the median posture-mean
        CME at 2 x K*, the CME slope on K*, and the stiffness correlations; each with the
        reason shown when it is missed.
    """
    summary, regress = tables["static_summary"], tables["stiffness_regression"]
    meta = meta_row(tables)
    labels = dof_labels(config.model)
    nan = float("nan")
    any_row = summary[summary["stiffness"] == "any"]
    two = summary[summary["stiffness"] == "2"]
    fingers = regress[regress["dof"].str.startswith("mcp")]
    return [
        Measurement(
            "torque_error_p99",
            float(summary["torque_error_p99_pct"].max()),
            "worst level",
            f"{int(summary['unreachable_postures'].sum())} solutions >= {TORQUE_ERROR_PCT:g}% "
            "(table `unreachable`)",
        ),
        Measurement(
            "cme_max_any",
            first(any_row, "cme_max_pct"),
            '"any"',
            f"p95 {first(any_row, 'cme_p95_pct'):.1f}%: a few postures saturate one weak muscle",
        ),
        Measurement(
            "cme_median_2k",
            first(two, "posture_mean_cme_median_pct") if len(two) else nan,
            "2 x K*",
            f"median single excitation {first(two, 'cme_median_pct'):.1f}% (the metabolic "
            "rows switch most muscles off); MyoHand's 39 muscles and their Fmax differ from "
            "the seed's (not checked, docs/static_postures.md)",
        ),
        Measurement(
            "cme_slope",
            float(meta["cme_slope_pct_per_kstar"]),
            "",
            f"r = {float(meta['cme_r']):.2f}",
        ),
        Measurement(
            "desired_measured_r",
            float(fingers["r"].mean()) if len(fingers) else nan,
            "MCP2-5",
            "measured follows the desired stiffness more closely than in the seed: r per "
            f"finger {range_text(fingers['r'], fingers['dof'], labels)}, slopes "
            f"{fingers['slope'].min():.2f}-{fingers['slope'].max():.2f}",
        ),
        Measurement(
            "coactivation_stiffness_r",
            float(regress["coactivation_vs_stiffness_r"].mean()),
            "",
            "r per cDOF "
            + range_text(regress["coactivation_vs_stiffness_r"], regress["dof"], labels),
        ),
    ]


def _setup_text(config, tables: Tables) -> list[str]:
    t = timing(tables)
    recomputed = tables["timing"].set_index("quantity").loc["chunks_recomputed_corrupt", "note"]
    return [
        "## Setup",
        "",
        f"- {t['postures']:.0f} postures ("
        + ("all" if config.full else f"seeded random subset, seed {config.seed}")
        + f" of {meta_row(tables)['grid_postures']} = {config.n_levels}^8; levels evenly over "
        f"{100 * config.level_fraction:.0f}% of each cDOF's ROM, other DOFs at neutral), "
        f"{len(config.stiffness_levels)} stiffness levels, {t['qps']:.0f} QPs.",
        f"- Kinematics `{config.kinematics}`"
        + (f" ({config.polynomial_mode} polynomials)" if config.kinematics == "polynomial" else "")
        + f", stiffness derivative `{config.stiffness_derivative}`, gravity "
        + (
            "on: (0, 0, -9.81) m/s^2 in the world frame, forearm fixed in MyoHand's compiled "
            "orientation"
            if config.gravity
            else "off (unloaded)"
        )
        + ", inverse dynamics (= `mj_inverse` at rest) once per posture.",
        f"- Executor `{config.executor.kind}`, {config.executor.workers} workers, "
        f"chunks of {config.chunk_size} postures: {t['chunks_computed']:.0f} computed, "
        f"{t['chunks_reused']:.0f} reused, {t['chunks_recomputed_corrupt']:.0f} recomputed "
        "(corrupt or stale)" + (f": {recomputed}" if recomputed else "") + ".",
        "",
    ]


def _throughput_text(config, tables: Tables) -> list[str]:
    t = timing(tables)
    grid_n = meta_row(tables)["grid_postures"]
    return [
        "## Throughput",
        "",
        f"Sweep wall time {t['sweep_wall_s']:.1f} s: {t['postures_per_s']:.0f} postures/s, "
        f"{t['qps_per_s']:.0f} QPs/s. Projected full sweep ({grid_n} x "
        f"{len(config.stiffness_levels)}): {t['projected_full_sweep_s']:.0f} s "
        f"({t['projected_full_sweep_s'] / 60:.1f} min) on {config.executor.workers} workers. "
        "CPU seconds by stage (summed over workers): "
        + ", ".join(
            f"{k.removeprefix('cpu_s_')} {v:.1f}" for k, v in t.items() if k.startswith("cpu_s_")
        )
        + ".",
        "",
    ]


def _seed_text(config, tables: Tables) -> list[str]:
    summary, regress = tables["static_summary"], tables["stiffness_regression"]
    meta = meta_row(tables)
    any_row = summary[summary["stiffness"] == "any"]
    two = summary[summary["stiffness"] == "2"]
    wrist = regress[regress["dof"].isin(["flexion_r", "pro_sup_r"])]["slope"].mean()
    thumb = regress[regress["dof"].str.startswith("cmc")]["slope"].mean()
    fingers = regress[regress["dof"].str.startswith("mcp")]["slope"].mean()
    r_mean = float(regress["coactivation_vs_stiffness_r"].mean())
    p99 = float(summary["torque_error_p99_pct"].max())
    lines = [
        "## Seed vs ours",
        "",
        "| finding | seed | ours |",
        "|---|---|---|",
        f"| torque error (Fig. 3-3) | < {TORQUE_ERROR_PCT:g}% | p99 over levels <= {p99:.3g}% "
        "(worst level), "
        f"{int(summary['unreachable_postures'].sum())} solutions >= {TORQUE_ERROR_PCT:g}% (table "
        "`unreachable`) |",
        f"| CMEs, no stiffness rows | < 50% unloaded | max {first(any_row, 'cme_max_pct'):.1f}%, "
        f"p95 {float(any_row['cme_p95_pct'].iloc[0]):.1f}% (gravity "
        f"{'on' if config.gravity else 'off'}) |"
        if len(any_row)
        else "| CMEs | < 50% | n/a |",
        f"| CMEs at 2K* (Fig. 3-4) | median ~20% | median {first(two, 'cme_median_pct'):.1f}%, "
        f"median of posture means {float(two['posture_mean_cme_median_pct'].iloc[0]):.1f}% |"
        if len(two)
        else "| CMEs at 2K* | ~20% | n/a |",
        f"| CME vs K* regression | rises with K* | slope {meta['cme_slope_pct_per_kstar']:.2f} "
        f"%/K*, r = {meta['cme_r']:.2f} |",
        f"| measured vs desired slope (Fig. 3-6) | wrist, thumb steeper than fingers | wrist "
        f"{wrist:.2f}, thumb {thumb:.2f}, fingers {fingers:.2f} |",
        f"| coactivation vs stiffness (Fig. 3-7) | mean r ~ 0.60 | mean r = {r_mean:.2f} |",
        f"| negative stiffness ('any') | reported | "
        f"{100 * float(any_row['negative_stiffness_fraction'].iloc[0]):.1f}% of postures |"
        if len(any_row)
        else "",
        "",
        _negative_text(summary),
        "",
        "MyoHand has no supinator (SUP and the biceps are in myoarm only). Fig. 3-5 uses "
        "instead the *supinating group*: every muscle whose torque on `pro_sup_r` opposes "
        f"PT/PQ at the neutral posture ({', '.join(supinating_muscles(tables))}). The pronators "
        "pull `pro_sup_r` toward +.",
        "",
    ]
    return lines


def _negative_text(summary: pd.DataFrame) -> str:
    """The comment on negative measured stiffness, with the share of postures per level."""
    shares = ", ".join(
        f"{lv} {100 * float(f):.0f}%"
        for lv, f in zip(summary["stiffness"], summary["negative_stiffness_fraction"], strict=True)
    )
    return (
        "Negative measured stiffness (postures with some cDOF at K < 0, per level: "
        f"{shares}) is real, not an error: -dtau/dq of the muscle torque is negative where "
        'no stiffness row asks for more ("any" has none, 0 x K* asks for zero), and at the '
        "K* levels where the muscles cannot reach K* (the thumb CMC, Fig. 3-6)."
    )


def _tables_text(config, tables: Tables) -> list[str]:
    return [
        "## static_summary",
        "",
        md_table(tables["static_summary"]),
        "",
        "## Stiffness regressions (Fig. 3-6, 3-7)",
        "",
        md_table(tables["stiffness_regression"]),
        "",
    ]


def _reference_text(config, tables: Tables) -> list[str]:
    if "reference_check" not in tables:
        return []
    ref, comparison = tables["reference_check"], tables["solver_comparison"]
    agg = (
        ref.groupby(["solver", "stiffness"], sort=False)
        .agg(
            problems=("posture", "size"),
            optimal=("status", lambda s: int(s.isin(["optimal"]).sum())),
            max_rel_gap=("objective_rel_gap", "max"),
            min_rel_gap=("objective_rel_gap", "min"),
            max_activation_diff=("max_abs_activation_diff", "max"),
            active_set_equal=("active_set_equal", "mean"),
        )
        .reset_index()
    )
    okref = ref[(ref["solver"] == REFERENCE) & (ref["status"] == "optimal")]
    passed = okref.apply(meets_criteria, axis=1) if len(okref) else pd.Series(dtype=bool)
    cert = okref[okref["certified_fast_optimal"].notna()]
    cert_line = (
        f" For {len(cert)} of the {int((~passed).sum())} others a 40-digit solve on the "
        "fast path's active set (`solvers/kkt_certificate.py`) finds that active set "
        f"optimal in {int(cert['certified_fast_optimal'].astype(bool).sum())} and the "
        f"fast path's activations exact to {cert['certified_fast_x_error'].max():.1e}, "
        f"while the check is off by up to {cert['certified_reference_x_error'].max():.1e}"
        " (cond(H) ~ 1e11 limits what an interior-point method resolves in double)."
        if len(cert)
        else ""
    )
    fast = comparison[comparison["solver"] == FAST_PATH]
    speedup = float(fast["speedup_vs_cvxpy_clarabel"].iloc[0]) if len(fast) else np.nan
    return [
        "## Fast path vs an independent interior-point check",
        "",
        f"{len(ref['posture'].unique())} postures (random blocks of the grid) x "
        f"{len(config.stiffness_levels)} levels. Gap = (objective of the solver - "
        "objective of the fast path)/fast; a negative gap would mean the fast path "
        "missed the optimum. The check is CVXPY + Clarabel at tight tolerances without "
        "refinement (no code shared with the fast path); its activations are good to "
        "~1e-4 only, so the 40-digit certificates decide where the two disagree. Where "
        "the check "
        f"reports `optimal`, {int(passed.sum())}/{len(okref)} problems meet all three "
        "criteria (objective 1e-6 relative, same active set at 1e-6, activations 1e-5)."
        + cert_line,
        "",
        md_table(agg),
        "",
        "## Solver comparison (same problems, one run)",
        "",
        "µs per QP over timed calls (fast path: one call per block of grid postures, all "
        f"levels, as in the sweep; stacked batch solvers: calls of {TIMING_BATCH} "
        "problems, cold; CVXPY: one QP per call, parameter update not timed). The fast "
        "path's time includes weighting its rows. Gap vs best: against the lowest "
        "objective any solver reached on the problem, over the problems the solver "
        f"reports optimal. Fast path: **{speedup:.0f}x** CVXPY + Clarabel (target >= "
        "100x). See figure `solver_comparison`.",
        "",
        md_table(comparison),
        "",
    ]


def _derivative_text(config, tables: Tables) -> list[str]:
    if "stiffness_derivative" not in tables:
        return []
    return [
        "## Exact vs central-difference stiffness rows",
        "",
        "Same polynomial kinematics; rows dA_i/dq_i (relative to the row's largest "
        "entry) and dtau_pass/dq; measured stiffness of the 1 x K* solutions with each "
        "row set (% of K*).",
        "",
        md_table(tables["stiffness_derivative"]),
        "",
    ]


def _summary_line(tables: Tables) -> str:
    t, summary = timing(tables), tables["static_summary"]
    return (
        f"static_postures: {t['postures']:.0f} postures, {t['qps']:.0f} QPs in "
        f"{t['sweep_wall_s']:.1f} s ({t['postures_per_s']:.0f} postures/s); torque error p99 "
        f"<= {float(summary['torque_error_p99_pct'].max()):.3g}%; failures "
        f"{int(summary['failures'].sum())}"
    )
