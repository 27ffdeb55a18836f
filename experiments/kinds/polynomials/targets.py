"""The seed figures (Tables 2-2, 2-3) and issue goals the ``polynomials`` kind reproduces,
each declared once with its source.

The seed's published values are those of its CP polynomials (Table 2-2/2-3; its UP values
are within 1% of them: 0.0383% length, 9.7 us, 69 kB, 243 min). ``SPLINE_SEED`` holds the
seed's cubic-spline baseline (Table 2-3), shown beside ours without a target.
"""

from __future__ import annotations

from experiments.reporting.targets import Target

__all__ = ["SEED_UP", "SPLINE_SEED", "TARGETS"]

#: the seed's UP means, Table 2-2 (its CP values are the targets below)
SEED_UP = {"rmse_length_pct": 0.0383, "rmse_moment_arm_pct": 0.757}

#: the seed's cubic-spline baseline, Table 2-3 (the spline has no target of its own)
SPLINE_SEED = {
    "rmse_length_pct": 1.34e-5,
    "rmse_moment_arm_pct": 1.84e-6,
    "eval_us": 7.8e4,
    "generation_min": 32.0,
    "memory_kb": 20.6e6,
}

#: measured by this kind's report (``report_targets``), one case per polynomial mode or
#: compiled evaluator; docs/spec.md 1.7 restates the seed
TARGETS: tuple[Target, ...] = (
    Target(
        "rmse_length",
        "mean test RMSE of the muscle lengths",
        0.0382,
        "<=",
        "%",
        "Table 2-2",
        bound=0.04,
    ),
    Target(
        "rmse_moment_arm",
        "mean test RMSE of the moment arms",
        0.757,
        "<=",
        "%",
        "Table 2-2",
        bound=0.76,
    ),
    Target(
        "worst_muscle_rmse",
        "worst muscle's test RMSE, length or moment arm",
        5.0,
        "<",
        "%",
        "issue 3, against Table 2-2",
    ),
    Target(
        "rmse_length_main_branch",
        "mean test RMSE of the lengths, off-branch postures excluded",
        0.0382,
        "<=",
        "%",
        "Table 2-2 (the seed corrected its path jumps before fitting)",
        bound=0.04,
    ),
    Target(
        "rmse_moment_arm_main_branch",
        "mean test RMSE of the moment arms, off-branch postures excluded",
        0.757,
        "<=",
        "%",
        "Table 2-2 (the seed corrected its path jumps before fitting)",
        bound=0.76,
    ),
    Target(
        "muscles_at_or_above_5",
        "muscles whose test RMSE (length or moment arm) is at or above 5%",
        0.0,
        "<=",
        "",
        "issue 3, against Table 2-2",
    ),
    Target(
        "generation_minutes",
        "generation time, all muscles",
        74.0,
        "<=",
        "min",
        "Table 2-3 (our goal: 5 min on 2 cores)",
        bound=5.0,
        timing=True,
    ),
    Target(
        "eval_us",
        "evaluation time of all muscles at one posture, from Python",
        9.9,
        "<=",
        "us",
        "Table 2-3",
        bound=10.0,
        timing=True,
    ),
    Target(
        "eval_us_inside_c",
        "evaluation time of all muscles at one posture, inside the compiled code",
        9.9,
        "<=",
        "us",
        "Table 2-3 (our goal: 2 us)",
        bound=2.0,
        timing=True,
    ),
    Target(
        "speedup_vs_exact",
        "speed-up of the compiled set over the exact kinematics (one posture, from Python)",
        20.0,
        ">=",
        "x",
        "issue 3, against Table 2-3",
        timing=True,
    ),
    Target(
        "memory_kb",
        "memory of the coefficients",
        73.0,
        "<=",
        "kB",
        "Table 2-3",
        bound=75.0,
    ),
    Target(
        "pca_two_components",
        "variance of the invariants explained by PC1 + PC2",
        86.0,
        "~",
        "%",
        "structure analysis, docs/spec.md 1.8",
        tolerance=10.0,
    ),
)
