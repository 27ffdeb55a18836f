"""The report of the ``static_postures`` kind: figures and text from the saved tables
alone (``experiments report DIR``), seed Fig. 3-3 to 3-7 and the solver comparison."""

from __future__ import annotations

import numpy as np
import pandas as pd

from experiments.report_tools import Tables, dof_labels, md_table, pyplot, range_text
from experiments.runner import RunContext
from experiments.seed_targets import target
from experiments.static_postures_config import SUPINATION_DOF
from experiments.targets import Measurement, report_targets
from solvers.static_reference import BASELINE, FAST_PATH, REFERENCE, TIMING_BATCH, meets_criteria

__all__ = ["report"]

PRONATORS = ("PT_r", "PQ_r")


def report(config, tables: Tables, ctx: RunContext) -> None:
    """Figures and report text from the tables only (``experiments report DIR``)."""
    if "solver_comparison" in tables:
        _solver_figure(config, tables, ctx)
    _torque_error_figure(config, tables, ctx)
    _cme_figure(config, tables, ctx)
    _pronation_figure(config, tables, ctx)
    _stiffness_figures(config, tables, ctx)
    report_targets(ctx, "static_postures", target_measurements(config, tables))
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
    summary, regress, meta = tables["static_summary"], tables["stiffness_regression"], _meta(tables)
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
            f"{int(summary['unreachable_postures'].sum())} solutions >= 0.15% "
            "(table `unreachable`)",
        ),
        Measurement(
            "cme_max_any",
            _first(any_row, "cme_max_pct"),
            '"any"',
            f"p95 {_first(any_row, 'cme_p95_pct'):.1f}%: a few postures saturate one weak muscle",
        ),
        Measurement(
            "cme_median_2k",
            _first(two, "posture_mean_cme_median_pct") if len(two) else nan,
            "2 x K*",
            f"median single excitation {_first(two, 'cme_median_pct'):.1f}% (the metabolic "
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


def _timing(tables: Tables) -> dict[str, float]:
    t = tables["timing"]
    return dict(zip(t["quantity"], t["value"], strict=True))


def _meta(tables: Tables) -> pd.Series:
    return tables["static_meta"].iloc[0]


def _supinators(tables: Tables) -> list[str]:
    return [m for m in str(_meta(tables)["supinating_group"]).split(",") if m]


def _solved(tables: Tables) -> pd.DataFrame:
    """The successful solutions of ``static_cmes``."""
    table = tables["static_cmes"]
    return table[table["success"]]


def _solver_figure(config, tables: Tables, ctx: RunContext) -> None:
    """Bar chart: median µs per QP (log scale) with the IQR, labelled with the speed-up."""
    plt = pyplot()
    c = tables["solver_comparison"].sort_values("us_per_qp_median")
    fig, ax = plt.subplots(figsize=(9, 0.5 * len(c) + 1.5))
    y = np.arange(len(c))
    med = c["us_per_qp_median"].to_numpy()
    err = [med - c["us_per_qp_p25"].to_numpy(), c["us_per_qp_p75"].to_numpy() - med]
    colors = ["tab:green" if s == FAST_PATH else "tab:gray" for s in c["solver"]]
    colors = [
        "tab:red" if s == BASELINE else col for s, col in zip(c["solver"], colors, strict=True)
    ]
    ax.barh(y, med, xerr=err, color=colors, capsize=3)
    ax.set_yticks(y, c["solver"])
    ax.set_xscale("log")
    right = c["us_per_qp_p75"].to_numpy()
    for k, (m, sp) in enumerate(zip(med, c["speedup_vs_cvxpy_clarabel"], strict=True)):
        ax.text(right[k] * 1.4, k, f"{m:.3g} µs ({sp:.3g}x)", va="center", fontsize=8)
    ax.set_xlim(med.min() / 2, right.max() * 40)
    ax.set_xlabel("µs per QP (median, IQR whiskers; log scale)")
    ax.set_title("Static CME solvers, same problems: µs per QP (x speed-up vs CVXPY + Clarabel)")
    fig.tight_layout()
    ctx.add_figure("solver_comparison", fig)


def _torque_error_figure(config, tables: Tables, ctx: RunContext) -> None:
    """Fig. 3-3: histogram of the worst-cDOF torque error per level."""
    plt = pyplot()
    ok = _solved(tables)
    fig, ax = plt.subplots(figsize=(7, 4))
    for level in tables["static_summary"]["stiffness"]:
        e = ok.loc[ok["stiffness"] == level, "torque_error_max_pct"].to_numpy()
        ax.hist(np.log10(np.maximum(e, 1e-12)), bins=60, histtype="step", label=f"{level}")
    bound = target("static_postures", "torque_error_p99").seed
    ax.axvline(np.log10(bound), color="k", ls="--", label=f"seed bound {bound:g}%")
    ax.set_xlabel("log10 torque error (% of max static torque, worst cDOF)")
    ax.set_ylabel("postures")
    ax.set_title("Fig. 3-3: torque error")
    ax.legend(fontsize=7, title="x K*")
    fig.tight_layout()
    ctx.add_figure("fig3_3_torque_error", fig)


def _cme_figure(config, tables: Tables, ctx: RunContext) -> None:
    """Fig. 3-4: posture mean CMEs per level with the regression on the multiple."""
    plt = pyplot()
    ok = _solved(tables)
    levels = list(tables["static_summary"]["stiffness"])
    meta = _meta(tables)
    slope, intercept, r = (
        meta[k] for k in ("cme_slope_pct_per_kstar", "cme_intercept_pct", "cme_r")
    )
    fig, ax = plt.subplots(figsize=(7, 4))
    data = [100 * ok.loc[ok["stiffness"] == lv, "cme_mean"].to_numpy() for lv in levels]
    ax.boxplot(data, tick_labels=levels, showfliers=False)
    pos = {lv: i + 1 for i, lv in enumerate(levels)}
    k_levels = [lv for lv in levels if lv != "any"]
    xs = np.array([float(lv) for lv in k_levels])
    ax.plot(
        [pos[lv] for lv in k_levels],
        intercept + slope * xs,
        "r-",
        label=f"regression: {slope:.2f}%/K*, r = {r:.2f}",
    )
    ax.set_xlabel("stiffness level (x K*)")
    ax.set_ylabel("mean CME per posture (%)")
    ax.set_title("Fig. 3-4: CME level vs K* (seed: < 50% unloaded, median ~20% at 2K*)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    ctx.add_figure("fig3_4_cme_vs_kstar", fig)


def _pronation_figure(config, tables: Tables, ctx: RunContext) -> None:
    """Fig. 3-5: pronator vs supinating-group CMEs over pro_sup_r; coactivation vs K*."""
    plt = pyplot()
    ok = _solved(tables)
    coact = tables["coactivation"]
    supinators = _supinators(tables)
    labels = dof_labels(config.model)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    qcol = f"q_{SUPINATION_DOF}"
    for level in tables["static_summary"]["stiffness"]:
        g = ok[ok["stiffness"] == level].groupby(qcol)
        pronators = [
            c
            for c in ok.columns
            if c.startswith("u_")
            and c[2:].removesuffix("_r") in {m.removesuffix("_r") for m in PRONATORS}
        ]  # PT_r (MyoHand), PT (myoarm_r)
        pro = g[pronators].mean().mean(axis=1) * 100
        sup = g[[f"u_{m}" for m in supinators]].mean().mean(axis=1) * 100
        (line,) = axes[0].plot(pro.index, pro.values, "-o", label=f"pronators {level}")
        axes[0].plot(
            sup.index, sup.values, "--s", color=line.get_color(), label=f"supinating group {level}"
        )
    axes[0].set_xlabel(f"{SUPINATION_DOF} (rad; pronators pull toward +)")
    axes[0].set_ylabel("mean CME (%)")
    axes[0].set_title("pronator (PT, PQ) vs supinating-group CMEs")
    axes[0].legend(fontsize=6, ncol=2)
    for d in tables["stiffness_regression"]["dof"]:
        sub = coact[coact["dof"] == d]
        axes[1].plot(sub["stiffness"], sub["coactivation_mean"], "-o", label=labels.get(d, d))
    axes[1].set_xlabel("stiffness level (x K*)")
    axes[1].set_ylabel("mean coactivation (eq. 3-11)")
    axes[1].set_title("coactivation vs K*")
    axes[1].legend(fontsize=6)
    fig.suptitle("Fig. 3-5")
    fig.tight_layout()
    ctx.add_figure("fig3_5_pronation_coactivation", fig)


def _stiffness_figures(config, tables: Tables, ctx: RunContext) -> None:
    """Fig. 3-6 and 3-7 on a sample of ``figure_sample`` solutions with stiffness rows,
    drawn with the config seed (a rebuilt figure is identical)."""
    plt = pyplot()
    ok = _solved(tables)
    with_k = ok[ok["multiple"].notna()]
    regress = tables["stiffness_regression"]
    dofs = list(regress["dof"])
    labels = dof_labels(config.model)
    rng = np.random.default_rng(config.seed)
    sample = with_k.iloc[rng.permutation(len(with_k))[: config.figure_sample]]
    fig, axes = plt.subplots(2, 4, figsize=(13, 6))
    for ax, d, (_, reg) in zip(axes.ravel(), dofs, regress.iterrows(), strict=True):
        ax.scatter(sample[f"k_desired_{d}"], sample[f"k_measured_{d}"], s=2, alpha=0.3)
        kd = np.array([0, sample[f"k_desired_{d}"].max()])
        ax.plot(kd, kd, "k:", lw=1)
        ax.plot(kd, reg["intercept_nm_per_rad"] + reg["slope"] * kd, "r-")
        ax.set_title(
            f"{labels.get(d, d)}\nslope {reg['slope']:.2f}, "
            f"b {reg['intercept_nm_per_rad']:.3f}, r {reg['r']:.2f}",
            fontsize=8,
        )
        ax.set_xlabel("desired K (N m/rad)", fontsize=7)
        ax.set_ylabel("measured K", fontsize=7)
    fig.suptitle("Fig. 3-6: measured vs desired stiffness (seed: wrist and thumb steeper)")
    fig.tight_layout()
    ctx.add_figure("fig3_6_stiffness", fig)

    fig, axes = plt.subplots(2, 4, figsize=(13, 6))
    for ax, d, (_, reg) in zip(axes.ravel(), dofs, regress.iterrows(), strict=True):
        ax.scatter(sample[f"k_measured_{d}"], sample[f"coactivation_{d}"], s=2, alpha=0.3)
        ax.set_title(
            f"{labels.get(d, d)}\nr = {reg['coactivation_vs_stiffness_r']:.2f}", fontsize=8
        )
        ax.set_xlabel("measured K (N m/rad)", fontsize=7)
        ax.set_ylabel("coactivation", fontsize=7)
    fig.suptitle("Fig. 3-7: coactivation vs stiffness (seed: mean r ~ 0.60)")
    fig.tight_layout()
    ctx.add_figure("fig3_7_coactivation_stiffness", fig)


def _first(df: pd.DataFrame, column: str) -> float:
    return float(df[column].iloc[0]) if len(df) else float("nan")


def _setup_text(config, tables: Tables) -> list[str]:
    t = _timing(tables)
    recomputed = tables["timing"].set_index("quantity").loc["chunks_recomputed_corrupt", "note"]
    return [
        "## Setup",
        "",
        f"- {t['postures']:.0f} postures ("
        + ("all" if config.full else f"seeded random subset, seed {config.seed}")
        + f" of {_meta(tables)['grid_postures']} = {config.n_levels}^8; levels evenly over "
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
    t = _timing(tables)
    grid_n = _meta(tables)["grid_postures"]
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
    summary, regress, meta = tables["static_summary"], tables["stiffness_regression"], _meta(tables)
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
        f"| torque error (Fig. 3-3) | < 0.15% | p99 over levels <= {p99:.3g}% (worst level), "
        f"{int(summary['unreachable_postures'].sum())} solutions >= 0.15% (table "
        "`unreachable`) |",
        f"| CMEs, no stiffness rows | < 50% unloaded | max {_first(any_row, 'cme_max_pct'):.1f}%, "
        f"p95 {float(any_row['cme_p95_pct'].iloc[0]):.1f}% (gravity "
        f"{'on' if config.gravity else 'off'}) |"
        if len(any_row)
        else "| CMEs | < 50% | n/a |",
        f"| CMEs at 2K* (Fig. 3-4) | median ~20% | median {_first(two, 'cme_median_pct'):.1f}%, "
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
        f"PT/PQ at the neutral posture ({', '.join(_supinators(tables))}). The pronators "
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
    t, summary = _timing(tables), tables["static_summary"]
    return (
        f"static_postures: {t['postures']:.0f} postures, {t['qps']:.0f} QPs in "
        f"{t['sweep_wall_s']:.1f} s ({t['postures_per_s']:.0f} postures/s); torque error p99 "
        f"<= {float(summary['torque_error_p99_pct'].max()):.3g}%; failures "
        f"{int(summary['failures'].sum())}"
    )
