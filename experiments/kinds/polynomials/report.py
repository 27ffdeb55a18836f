"""Report of the ``polynomials`` kind, from its saved tables alone: figures (test RMSE per
muscle, terms against DOFs, the structure figures of seed Figs. 2-5 to 2-7) and the text
(fit quality, off-branch postures, targets, benchmark, spline baseline, structure)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from experiments.core.context import RunContext
from experiments.kinds.polynomials.repair import repair_report
from experiments.kinds.polynomials.structure import structure_report
from experiments.kinds.polynomials.targets import SPLINE_SEED, TARGETS
from experiments.reporting.targets import Measurement, report_targets
from experiments.reporting.tools import Tables, md_table, pyplot
from ocp.polynomials.benchmark import reference_row

THUMB = ("EPL_r", "EPB_r", "FPL_r", "APL_r", "OP_r")


def report(config: Any, tables: Tables, ctx: RunContext) -> None:
    """Figures, report text and summary from the saved tables only (``run`` ends with it,
    ``experiments report DIR`` calls it on a result folder)."""
    _figures(config, tables, ctx)
    report_targets(ctx, TARGETS, target_measurements(tables))
    ctx.report(
        "\n".join(
            _fit_section(config, tables)
            + _off_branch_section(config, tables)
            + _benchmark_section(config, tables)
            + _spline_section(config, tables)
        )
    )
    _summary(config, tables, ctx)
    if "repair_muscles" in tables:  # repair_paths: true
        repair_report(config, tables, ctx)
    if "structure_muscles" in tables:
        structure_report(config, tables, ctx)
    if "skipped" in tables:  # analyses that cannot apply to this model, and why
        skipped = tables["skipped"]
        ctx.report(
            "\n".join(
                ["## Analyses skipped", ""]
                + [f"- {r.analysis}: skipped, {r.reason}." for r in skipped.itertuples()]
                + [""]
            )
        )


_MODES = {"constrained": "CP", "unconstrained": "UP", "exact": "exact"}
#: the modes whose times and memory the seed published (Table 2-3: CP)
_TIMED = ("constrained",)


def generation_seconds(tables: Tables) -> dict[str, float]:
    """Seconds to fit all muscles, per mode: the ``generation`` table (a folder written
    before it existed: the ``targets`` table of that time)."""
    if "generation" in tables:
        g = tables["generation"]
        return dict(zip(g["mode"], g["seconds"].astype(float), strict=True))
    if "targets" in tables:  # result folders written before the generation table
        old = tables["targets"].set_index("metric").measured
        suffix = ": generation seconds (all muscles)"
        return {m[: -len(suffix)]: float(v) for m, v in old.items() if m.endswith(suffix)}
    return {}


def target_measurements(tables: Tables) -> list[Measurement]:
    """The targets of ``polynomials`` (Tables 2-2, 2-3, Fig. 2-7 and the issue's goals)
    measured on the saved tables, per polynomial mode and compiled evaluator.

    Parameters
    ----------
    tables
        ``fit_summary``, ``benchmark``, ``generation`` and, when written,
        ``structure_meta``.

    Returns
    -------
    list of Measurement
        Per mode: mean test RMSE of lengths and moment arms over all test postures and with
        the off-branch postures excluded, the worst muscle, the muscles at or above 5%,
        the generation minutes (CP); per compiled evaluator: the evaluation time from
        Python and inside C, the speed-up over the exact kinematics and the coefficient
        memory; the variance of PC1 + PC2. A miss of the accuracy targets names the
        muscles off their smooth branch and the value without those postures.
    """
    poly = _polynomial_rows(tables)
    generation = generation_seconds(tables)
    _, speedup = reference_row(tables["benchmark"])
    reference = "mj_fwdPosition" if speedup == "speedup_vs_mujoco" else "OpenSim L and M"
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
            main = column.replace("_pct", "_main_branch_pct")
            reason = (
                f"path jumps of {', '.join(off)} (off-branch postures): "
                f"{float(f[main].mean()):.3g}% without them"
                if off
                else f"median over the muscles {float(f[column].median()):.3g}%"
            )
            out.append(Measurement(name, float(f[column].mean()), short, reason))
            out.append(Measurement(f"{name}_main_branch", float(f[main].mean()), short))
        worst = np.maximum(f.rmse_length_test_pct, f.rmse_moment_arm_test_pct)
        top = f.muscle.iloc[int(np.argmax(worst.to_numpy()))]
        out.append(Measurement("worst_muscle_rmse", float(worst.max()), short, f"{top}"))
        above = sorted(f.muscle[worst >= 5])
        out.append(Measurement("muscles_at_or_above_5", float(len(above)), short, ", ".join(above)))
        if mode in _TIMED and mode in generation:
            out.append(Measurement("generation_minutes", generation[mode] / 60, short))
    bench = tables["benchmark"].set_index(["method", "call"])
    for mode, short in _MODES.items():
        method = f"polynomial_{mode}_compiled"
        if (method, "single") not in bench.index:
            continue
        row = bench.loc[(method, "single")]
        case = f"{short} compiled"
        out.append(Measurement("eval_us", float(row.median_us_per_posture), case))
        if (method, "inside_c") in bench.index:
            inside = bench.loc[(method, "inside_c")]
            out.append(Measurement("eval_us_inside_c", float(inside.median_us_per_posture), case))
        out.append(Measurement("speedup_vs_exact", float(row[speedup]), f"{case}, {reference}"))
        coefficients = 1000 * float(row.memory_kb) / 8
        out.append(
            Measurement(
                "memory_kb",
                float(row.memory_kb),
                case,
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
        s = SPLINE_SEED
        text += [
            f"Mean test RMSE {done.rmse_length_test_pct.mean():.3g}% (length) and "
            f"{done.rmse_moment_arm_test_pct.mean():.3g}% (moment arm), median "
            f"{done.eval_us_per_posture.median():.3g} us per posture for one muscle; the "
            f"seed's spline (Table 2-3, all muscles, <= 6 DOFs): {s['rmse_length_pct']:g}% and "
            f"{s['rmse_moment_arm_pct']:g}%, {s['eval_us']:g} us, {s['memory_kb']:g} kB, "
            f"{s['generation_min']:g} min.",
            "",
        ]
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
