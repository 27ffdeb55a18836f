"""The seed figures the ``static_postures`` kind reproduces, each declared once with its source."""

from __future__ import annotations

from experiments.reporting.seed_figures import TORQUE_ERROR_PCT
from experiments.reporting.targets import Target

__all__ = ["TARGETS"]

#: measured by this kind's report (``report_targets``); docs/spec.md restates the seed
TARGETS: tuple[Target, ...] = (
    Target(
        "torque_error_p99",
        "torque error, 99th percentile, worst level",
        TORQUE_ERROR_PCT,
        "<",
        "% max static torque",
        "Fig. 3-3",
    ),
    Target(
        "cme_max_any",
        'largest CME without stiffness rows ("any")',
        50.0,
        "<",
        "%",
        "Fig. 3-4 text",
    ),
    Target(
        "cme_median_2k",
        "median over postures of the mean CME at 2 x K*",
        20.0,
        "~",
        "%",
        "Fig. 3-4",
        tolerance=5.0,
    ),
    Target(
        "cme_slope",
        "slope of the mean CME on the K* multiple (seed: rises)",
        13.2,
        ">",
        "% per K*",
        "Fig. 3-4, static",
        bound=0.0,
    ),
    Target(
        "desired_measured_r",
        "r of desired vs measured stiffness, fingers (MCP2-5)",
        0.35,
        "~",
        "",
        "Fig. 3-6, static",
        tolerance=0.1,
    ),
    Target(
        "coactivation_stiffness_r",
        "r of coactivation vs measured stiffness, mean over the cDOFs",
        0.60,
        "~",
        "",
        "Fig. 3-7, postures",
        tolerance=0.1,
    ),
)
