"""The seed figures the ``polynomials`` kind reproduces, each declared once with its source."""

from __future__ import annotations

from experiments.reporting.targets import Target

__all__ = ["TARGETS"]

#: measured by this kind's report (``report_targets``); docs/spec.md restates the seed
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
        "generation_minutes",
        "generation time, all muscles",
        74.0,
        "<=",
        "min",
        "Table 2-3",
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
