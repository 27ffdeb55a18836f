"""The seed figures the ``movement_cmes`` kind reproduces, each declared once with its source."""

from __future__ import annotations

from experiments.reporting.seed_figures import TORQUE_ERROR_PCT
from experiments.reporting.targets import Target

__all__ = ["TARGETS"]

#: measured by this kind's report (``report_targets``); docs/spec.md restates the seed
TARGETS: tuple[Target, ...] = (
    Target(
        "mean_deviation",
        "forward deviation, mean over the cDOFs and movements",
        5.0,
        "<",
        "% ROM",
        "Fig. 3-9",
    ),
    Target(
        "torque_error_p99",
        "torque reconstruction error at the cDOFs, 99th percentile",
        TORQUE_ERROR_PCT,
        "<",
        "% max static torque",
        "Fig. 3-3",
    ),
    Target(
        "coactivation_stiffness_r",
        "r of coactivation vs measured stiffness, mean over the cDOFs",
        0.77,
        "~",
        "",
        "Fig. 3-7, movements",
        tolerance=0.1,
    ),
    Target(
        "desired_measured_r",
        "r of desired vs measured stiffness, fingers (MCP2-5)",
        0.63,
        "~",
        "",
        "Fig. 3-6, movements",
        tolerance=0.1,
    ),
)
