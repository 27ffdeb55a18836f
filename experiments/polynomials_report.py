"""Report of the ``polynomials`` kind, from its saved tables alone: figures (test RMSE per
muscle, terms against DOFs, the structure figures of seed Figs. 2-5 to 2-7) and the text
(fit quality, off-branch postures, targets, benchmark, spline baseline, structure)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
from scipy import stats
from scipy.cluster.hierarchy import dendrogram, linkage
from scipy.spatial.distance import squareform

from experiments.report_tools import Tables, md_table, pyplot
from experiments.runner import RunContext
from experiments.targets import Measurement, report_targets
from ocp.polynomials.benchmark import reference_row

THUMB = ("EPL_r", "EPB_r", "FPL_r", "APL_r", "OP_r")


def report(config: Any, tables: Tables, ctx: RunContext) -> None:
    """Figures, report text and summary from the saved tables only (``run`` ends with it,
    ``experiments report DIR`` calls it on a result folder)."""
    _figures(config, tables, ctx)
    report_targets(ctx, "polynomials", target_measurements(tables))
    ctx.report(
        "\n".join(
            _fit_section(config, tables)
            + _off_branch_section(config, tables)
            + _targets_section(config, tables)
            + _benchmark_section(config, tables)
            + _spline_section(config, tables)
        )
    )
    _summary(config, tables, ctx)
    if "structure_muscles" in tables:
        _structure_report(config, tables, ctx)
    if "skipped" in tables:  # analyses that cannot apply to this model, and why
        skipped = tables["skipped"]
        ctx.report(
            "\n".join(
                ["## Analyses skipped", ""]
                + [f"- {r.analysis}: skipped, {r.reason}." for r in skipped.itertuples()]
                + [""]
            )
        )


_MODES = {"constrained": "CP", "unconstrained": "UP"}


def target_measurements(tables: Tables) -> list[Measurement]:
    """The seed targets of ``polynomials`` (Tables 2-2, 2-3, Fig. 2-7) measured on the saved
    tables, per polynomial mode the seed published (CP, UP).

    Parameters
    ----------
    tables
        ``fit_summary``, ``benchmark``, ``targets`` (generation seconds) and, when written,
        ``structure_meta``.

    Returns
    -------
    list of Measurement
        Mean test RMSE of lengths and moment arms (CP, UP), generation minutes, evaluation
        time and coefficient memory of the compiled CP set, the variance of PC1 + PC2; a miss of the
        accuracy targets names the muscles off their smooth branch and the value without
        those postures.
    """
    poly = _polynomial_rows(tables)
    issue = tables["targets"].set_index("metric").measured
    _, speedup = reference_row(tables["benchmark"])
    reference = "mj_fwdPosition" if speedup == "speedup_vs_mujoco" else "OpenSim L and M"
    bench = tables["benchmark"].set_index(["method", "call"])
    out = []
    for mode, short in _MODES.items():
        f = poly[poly.method == mode]
        if f.empty:
            continue
        off = sorted(set(f.muscle[(f.off_branch_fit > 0) | (f.off_branch_test > 0)]))
        for name, column in (
            ("rmse_length", "rmse_length_test_pct"),
            ("rmse_moment_arm", "rmse_moment_arm_test_pct"),
        ):
            main = float(f[column.replace("_pct", "_main_branch_pct")].mean())
            reason = (
                f"path jumps of {', '.join(off)} (off-branch postures): {main:.3g}% without them"
                if off
                else f"median over the muscles {float(f[column].median()):.3g}%"
            )
            out.append(Measurement(name, float(f[column].mean()), short, reason))
        if mode != "constrained":  # the seed's Table 2-3 times and memory are CP's
            continue
        generation = issue.get(f"{mode}: generation seconds (all muscles)", np.nan)
        out.append(Measurement("generation_minutes", float(generation) / 60, short))
        key = (f"polynomial_{mode}_compiled", "single")
        if key in bench.index:
            row = bench.loc[key]
            coefficients = 1000 * float(row.memory_kb) / 8
            inside = bench.loc[(key[0], "inside_c")] if (key[0], "inside_c") in bench.index else row
            out.append(
                Measurement(
                    "eval_us",
                    float(row.median_us_per_posture),
                    f"{short} compiled",
                    f"{float(inside.median_us_per_posture):.3g} us inside C, "
                    f"{float(row[speedup]):.3g}x {reference}",
                )
            )
            out.append(
                Measurement(
                    "memory_kb",
                    float(row.memory_kb),
                    f"{short} compiled",
                    f"{coefficients:.0f} coefficients: the default sampling admits more "
                    "terms than the `full` one (docs/polynomials.md)",
                )
            )
    if "structure_meta" in tables:
        meta = tables["structure_meta"].iloc[0]
        pcs = 100 * float(meta.explained_variance_pc1 + meta.explained_variance_pc2)
        out.append(Measurement("pca_two_components", pcs, "CP lengths"))
    return out


def _figures(config: Any, tables: Tables, ctx: RunContext) -> None:
    """Test RMSE per muscle and length terms against DOFs (all polynomial modes)."""
    plt = pyplot()
    poly = _polynomial_rows(tables)
    fig, axes = plt.subplots(2, 1, figsize=(12, 7), sharex=True)
    muscles = list(dict.fromkeys(poly.muscle))
    width = 0.8 / max(poly.method.nunique(), 1)
    for k, method in enumerate(sorted(poly.method.unique())):
        f = poly[poly.method == method].set_index("muscle").reindex(muscles)
        xs = np.arange(len(muscles)) + k * width
        axes[0].bar(xs, f.rmse_length_test_pct, width, label=method)
        axes[1].bar(xs, f.rmse_moment_arm_test_pct, width, label=method)
    for ax, lab in zip(axes, ("length", "moment arm"), strict=True):
        ax.set_yscale("log")
        ax.set_ylabel(f"test RMSE {lab} (%)")
        ax.axhline(5.0, color="k", lw=0.8, ls="--")
    axes[0].legend(ncol=3, fontsize=8)
    axes[1].set_xticks(np.arange(len(muscles)) + 0.4, muscles, rotation=90, fontsize=7)
    fig.tight_layout()
    ctx.add_figure("test_rmse_per_muscle", fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    for method in sorted(poly.method.unique()):
        f = poly[poly.method == method]
        ax.scatter(f.n_dofs, f.terms_length, label=method, s=14)
    ax.set_xlabel("DOFs spanned")
    ax.set_ylabel("length terms")
    ax.legend(fontsize=8)
    fig.tight_layout()
    ctx.add_figure("terms_vs_dofs", fig)


def _polynomial_rows(tables: Tables) -> pd.DataFrame:
    fit = tables["fit_summary"]
    return fit[fit.method != "cubic_spline"]


def _aggregate(tables: Tables) -> pd.DataFrame:
    """Test RMSE mean, sd and median, terms and fit seconds per polynomial mode."""
    return (
        _polynomial_rows(tables)
        .groupby("method")
        .agg(
            muscles=("muscle", "count"),
            rmse_length_test_mean=("rmse_length_test_pct", "mean"),
            rmse_length_test_sd=("rmse_length_test_pct", "std"),
            rmse_moment_arm_test_mean=("rmse_moment_arm_test_pct", "mean"),
            rmse_moment_arm_test_sd=("rmse_moment_arm_test_pct", "std"),
            rmse_length_test_median=("rmse_length_test_pct", "median"),
            rmse_moment_arm_test_median=("rmse_moment_arm_test_pct", "median"),
            terms_length=("terms_length", "sum"),
            terms_moment_arm=("terms_moment_arm", "sum"),
            fit_seconds=("fit_seconds", "sum"),
        )
        .reset_index()
    )


def _fit_section(config: Any, tables: Tables) -> list[str]:
    """Fit quality per mode, outliers removed (one dataset per muscle), worst muscles."""
    poly = _polynomial_rows(tables)
    worst = poly.assign(
        worst=np.maximum(poly.rmse_length_test_pct, poly.rmse_moment_arm_test_pct)
    ).sort_values("worst", ascending=False)
    miss = worst[worst.worst >= 5.0]
    datasets = poly.drop_duplicates("muscle")  # every mode fits the same dataset
    removed, kept = int(datasets.outliers_fit.sum()), int(datasets.n_fit.sum())
    text = [
        "## Fit quality (test data, normalised units)",
        "",
        md_table(_aggregate(tables)),
        "",
        f"Outliers removed from fitting data: {removed} of {kept + removed} postures "
        f"({100 * removed / max(kept + removed, 1):.3f}%; the seed: < 0.09%).",
        "",
        "Worst muscles (max of length and moment-arm test RMSE, %):",
        "",
        md_table(
            worst[
                [
                    "muscle",
                    "method",
                    "n_dofs",
                    "design",
                    "rmse_length_test_pct",
                    "rmse_moment_arm_test_pct",
                    "outliers_fit",
                ]
            ].head(8)
        ),
        "",
    ]
    if len(miss):
        text += [f"Muscles at or above 5%: {', '.join(sorted(set(miss.muscle)))}.", ""]
    return text


def _off_branch_section(config: Any, tables: Tables) -> list[str]:
    """Path jumps of the exact lengths, the off-branch rule and the thumb muscles."""
    poly = _polynomial_rows(tables)
    jumps = sorted(set(poly.muscle[poly.path_jumps > 0]))
    off = poly[(poly.off_branch_fit > 0) | (poly.off_branch_test > 0)]
    text = []
    if jumps or len(off):
        text += [
            f"Exact {'OpenSim' if str(config.model).endswith('.osim') else 'MuJoCo'} lengths "
            f"jump between grid neighbours for: {', '.join(jumps) or '-'} "
            "(`path_jumps` > 0: the change of L between neighbours differs from the integral "
            "of M by more than 2% of the range; -1 for random designs). `smooth_branches` "
            "applies the same test to the 2d nearest neighbours of every posture (any design) "
            "and keeps the largest jump-free connected set as the main branch. Postures off "
            "it sit across a discontinuity that no polynomial represents; they are a defect "
            "of the model's path, not of the fit. Both figures, with the off-branch muscles "
            "refitted on their main branch for the second:",
            "",
        ]
        if len(off):
            cols = [
                "muscle",
                "method",
                "off_branch_fit",
                "n_fit",
                "off_branch_test",
                "n_test",
                "rmse_length_test_pct",
                "rmse_length_test_main_branch_pct",
                "rmse_moment_arm_test_pct",
                "rmse_moment_arm_test_main_branch_pct",
            ]
            text += [md_table(off[cols]), ""]
        if "RI2_r" in set(off.muscle):
            text += [
                "On MyoHand, RI2_r's path jumps by 6-10 mm where its tendon switches to "
                "the dorsal side of its wrapping surface at low MCP2 flexion with ulnar "
                "abduction: there its MCP2 moment arm turns from flexor (-3 to -8 mm) to "
                "extensor (+4 to +7 mm), which an interosseus is not.",
                "",
            ]
    thumb_names = {m.removesuffix("_r") for m in THUMB}  # MyoHand EPL_r, myoarm_r EPL
    is_thumb = poly.muscle.map(lambda m: m.removesuffix("_r")).isin(thumb_names)
    thumb = poly[is_thumb & (poly.method == "constrained")]
    if len(thumb):
        text += [
            "Thumb muscles (CP), the seed's hard case: "
            + ", ".join(
                f"{r.muscle} {r.rmse_length_test_pct:.3f}% / {r.rmse_moment_arm_test_pct:.2f}%"
                for r in thumb.itertuples()
            )
            + " (length / moment arm test RMSE).",
            "",
        ]
    return text


def _targets_section(config: Any, tables: Tables) -> list[str]:
    return [
        "## All targets (table `targets`: the issue's targets and the seed's values)",
        "",
        md_table(tables["targets"]),
        "",
    ]


def _benchmark_section(config: Any, tables: Tables) -> list[str]:
    bench = tables["benchmark"]
    shown = bench.drop(columns=[c for c in ("max_abs_diff_vs_numpy",) if c in bench])
    return ["## Benchmark (all muscles, one posture or batch)", "", md_table(shown), ""]


def _spline_section(config: Any, tables: Tables) -> list[str]:
    fit = tables["fit_summary"]
    spline = fit[fit.method == "cubic_spline"]
    done = spline[spline.design.str.startswith("grid")]
    text = [
        "## Cubic-spline baseline",
        "",
        f"Fitted for {len(done)} muscles with <= {config.spline_max_dofs} DOFs on their grid "
        "(scipy RegularGridInterpolator, method='cubic', one spline for L and one per M_i). "
        "Beyond that it stops being feasible: a 9-point grid costs 9^d postures of exact "
        "kinematics and (d + 1) 9^d stored values per muscle (7 DOFs: 38 M values, 306 MB), "
        "and tensor-product cubic evaluation touches 4^d coefficients per function.",
        "",
    ]
    if len(done):
        cols = [
            "muscle",
            "n_dofs",
            "rmse_length_test_pct",
            "rmse_moment_arm_test_pct",
            "eval_us_per_posture",
            "memory_kb",
        ]
        text += [md_table(done[cols]), ""]
    return text


def _summary(config: Any, tables: Tables, ctx: RunContext) -> None:
    """Console lines: test RMSE per mode, single-call and in-C timings against MuJoCo."""
    best = _aggregate(tables).set_index("method")
    for method in best.index:
        ctx.summary(
            f"{method}: test RMSE length {best.loc[method, 'rmse_length_test_mean']:.4f}%, "
            f"moment arm {best.loc[method, 'rmse_moment_arm_test_mean']:.3f}% "
            f"(mean over {int(best.loc[method, 'muscles'])} muscles), "
            f"{best.loc[method, 'fit_seconds']:.1f} s"
        )
    bench = tables["benchmark"]
    method, column = reference_row(bench)
    label = "mj_fwdPosition" if column == "speedup_vs_mujoco" else "OpenSim L and M"
    single = bench[bench.call.isin(["single", "inside_c"])]
    for _, r in single.iterrows():
        ctx.summary(
            f"{r.method} [{r.call}]: {r.median_us_per_posture:.3g} us (x{r[column]:.3g} vs {label})"
        )


def _structure_report(config: Any, tables: Tables, ctx: RunContext) -> None:
    """Seed Figs. 2-5 to 2-7 from the structure tables: terms against DOFs, distances and
    their average-linkage dendrogram, PCA scores, and the tests."""
    plt = pyplot()

    per_muscle, meta = tables["structure_muscles"], tables["structure_meta"].iloc[0]
    test_table = tables["structure_tests"]
    names, groups = list(per_muscle.muscle), list(per_muscle.group)
    condensed = tables["structure_pairs"].distance.to_numpy()  # pdist order
    counts = per_muscle.n_dofs.nunique()
    if counts > 1:  # a regression needs two DOF counts at least
        fit_up = stats.linregress(per_muscle.n_dofs, per_muscle.terms_length_up)
        fit_cp = stats.linregress(per_muscle.n_dofs, per_muscle.terms_length_cp)
        fig, ax = plt.subplots(figsize=(6, 4))
        for col, fit, lab in (("terms_length_up", fit_up, "UP"), ("terms_length_cp", fit_cp, "CP")):
            label = f"{lab} (r = {fit.rvalue:.2f})"
            ax.scatter(per_muscle.n_dofs, per_muscle[col], s=14, label=label)
            xs = np.array([per_muscle.n_dofs.min(), per_muscle.n_dofs.max()])
            ax.plot(xs, fit.intercept + fit.slope * xs, lw=1)
        ax.set_xlabel("DOFs spanned")
        ax.set_ylabel("length terms")
        ax.legend(fontsize=8)
        fig.tight_layout()
        ctx.add_figure("structure_terms_vs_dofs", fig)
        terms_line = (
            f"- Length terms against DOFs: UP slope {fit_up.slope:.1f} terms/DOF, "
            f"r = {fit_up.rvalue:.2f}; CP slope {fit_cp.slope:.1f}, r = {fit_cp.rvalue:.2f}."
        )
    else:
        terms_line = (
            f"- Length terms against DOFs: skipped, every muscle spans "
            f"{int(per_muscle.n_dofs.iloc[0])} DOF(s) (a regression needs two DOF counts)."
        )

    n = len(names)
    fig, axes = plt.subplots(1, 2, figsize=(14, 6))
    im = axes[0].imshow(squareform(condensed), cmap="viridis")
    axes[0].set_xticks(range(n), names, rotation=90, fontsize=6)
    axes[0].set_yticks(range(n), names, fontsize=6)
    fig.colorbar(im, ax=axes[0], shrink=0.7, label="invariant distance")
    dendrogram(linkage(condensed, method="average"), labels=names, ax=axes[1], leaf_font_size=7)
    axes[1].set_title("average linkage")
    fig.tight_layout()
    ctx.add_figure("structure_distances_dendrogram", fig)

    fig, ax = plt.subplots(figsize=(6, 5))
    for g in sorted(set(groups)):
        k = per_muscle.group == g
        ax.scatter(per_muscle.pc1_score[k], per_muscle.pc2_score[k], s=18, label=g)
    ev1, ev2 = meta.explained_variance_pc1, meta.explained_variance_pc2
    ax.set_xlabel(f"PC1 ({100 * ev1:.0f}%)")
    ax.set_ylabel(f"PC2 ({100 * ev2:.0f}%)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    ctx.add_figure("structure_pca", fig)

    si = per_muscle.similarity_index_up_cp_pct
    ctx.report(
        "\n".join(
            [
                "## Structure analysis (CP length polynomials)",
                "",
                f"- Similarity index SI(UP, CP): mean {si.mean():.1f}% (sd {si.std():.1f}%, "
                f"range {si.min():.0f}-{si.max():.0f}%).",
                terms_line,
                f"- Fractional complexity (CP): mean "
                f"{per_muscle.fractional_complexity_cp.mean():.2f} of the full power-5 pool.",
                f"- PCA of the 18-dimensional invariants: PC1 {100 * ev1:.0f}%, "
                f"PC2 {100 * ev2:.0f}% (together {100 * (ev1 + ev2):.0f}%; the seed: 86%).",
                f"- D'Agostino K^2 of the pairwise distances: K2 = {meta.normality_k2:.1f}, "
                f"p = {meta.normality_p:.3g}.",
                "",
                md_table(test_table),
                "",
            ]
        )
    )
