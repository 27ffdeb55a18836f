"""The seed figures the ``emg_control`` kind reproduces, each declared once with its source."""

from __future__ import annotations

from experiments.reporting.targets import Target

__all__ = ["TARGETS"]

#: measured by this kind's report (``report_targets``); docs/spec.md restates the seed
TARGETS: tuple[Target, ...] = (
    Target(
        "static_median",
        "static DOFs, median deviation",
        9.77,
        "<=",
        "% ROM",
        "Fig. 3-10B",
    ),
    Target(
        "dynamic_median",
        "dynamic DOFs, median deviation",
        18.99,
        "<=",
        "% ROM",
        "Fig. 3-10C",
    ),
    Target(
        "reconstruction_mean",
        "CME reconstruction error, mean",
        13.0,
        "<=",
        "%",
        "Fig. 3-10 text",
    ),
    Target(
        "emg_pcs",
        "EMG principal components for 99% of the variance",
        12,
        "~",
        "",
        "eq. 3-12 text, docs/spec.md 2.10",
        tolerance=4,
    ),
    Target(
        "cme_pcs",
        "CME principal components for 99% of the variance",
        22,
        "~",
        "",
        "eq. 3-12 text, docs/spec.md 2.10",
        tolerance=6,
    ),
    Target(
        "loop_ms",
        "control loop time per 10 ms frame (decoder and forward step)",
        2.0,
        "<",
        "ms",
        "Fig. 3-10 text",
        timing=True,
    ),
)
