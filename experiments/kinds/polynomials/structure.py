"""The structure section of the ``polynomials`` report (seed Figs. 2-5 to 2-7), from the
saved ``structure_*`` tables alone."""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy import stats
from scipy.cluster.hierarchy import dendrogram, linkage
from scipy.spatial.distance import squareform

from experiments.core.context import RunContext
from experiments.reporting.tools import Tables, md_table, pyplot


def structure_report(config: Any, tables: Tables, ctx: RunContext) -> None:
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
