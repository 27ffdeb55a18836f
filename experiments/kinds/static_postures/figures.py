"""The figures of the ``static_postures`` report (seed Figs. 3-3 to 3-7), from the saved
tables alone."""

from __future__ import annotations

import numpy as np

from experiments.core.context import RunContext
from experiments.kinds.static_postures.config import SUPINATION_DOF
from experiments.kinds.static_postures.tables import (
    PRONATORS,
    meta_row,
    solved,
    supinating_muscles,
)
from experiments.kinds.static_postures.targets import TARGETS
from experiments.reporting.targets import find_target
from experiments.reporting.tools import Tables, dof_labels, pyplot
from solvers.static_reference import BASELINE, FAST_PATH


def solver_figure(config, tables: Tables, ctx: RunContext) -> None:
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


def torque_error_figure(config, tables: Tables, ctx: RunContext) -> None:
    """Fig. 3-3: histogram of the worst-cDOF torque error per level."""
    plt = pyplot()
    ok = solved(tables)
    fig, ax = plt.subplots(figsize=(7, 4))
    for level in tables["static_summary"]["stiffness"]:
        e = ok.loc[ok["stiffness"] == level, "torque_error_max_pct"].to_numpy()
        ax.hist(np.log10(np.maximum(e, 1e-12)), bins=60, histtype="step", label=f"{level}")
    bound = find_target(TARGETS, "torque_error_p99").seed
    ax.axvline(np.log10(bound), color="k", ls="--", label=f"seed bound {bound:g}%")
    ax.set_xlabel("log10 torque error (% of max static torque, worst cDOF)")
    ax.set_ylabel("postures")
    ax.set_title("Fig. 3-3: torque error")
    ax.legend(fontsize=7, title="x K*")
    fig.tight_layout()
    ctx.add_figure("fig3_3_torque_error", fig)


def cme_figure(config, tables: Tables, ctx: RunContext) -> None:
    """Fig. 3-4: posture mean CMEs per level with the regression on the multiple."""
    plt = pyplot()
    ok = solved(tables)
    levels = list(tables["static_summary"]["stiffness"])
    meta = meta_row(tables)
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


def pronation_figure(config, tables: Tables, ctx: RunContext) -> None:
    """Fig. 3-5: pronator vs supinating-group CMEs over pro_sup_r; coactivation vs K*."""
    plt = pyplot()
    ok = solved(tables)
    coact = tables["coactivation"]
    supinators = supinating_muscles(tables)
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


def stiffness_figures(config, tables: Tables, ctx: RunContext) -> None:
    """Fig. 3-6 and 3-7 on a sample of ``figure_sample`` solutions with stiffness rows,
    drawn with the config seed (a rebuilt figure is identical)."""
    plt = pyplot()
    ok = solved(tables)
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
