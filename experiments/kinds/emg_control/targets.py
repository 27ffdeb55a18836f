"""The seed figures the ``emg_control`` kind reproduces, each declared once with its source."""

from __future__ import annotations

from experiments.reporting.targets import Target, find_target

__all__ = ["LOOP_MS_GOAL", "SEED", "TARGETS"]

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
        "Fig. 3-10 text (our goal: 0.2 ms)",
        bound=0.2,
        timing=True,
    ),
)


#: the seed's Fig. 3-10 values by the columns of this kind's tables: those of ``TARGETS``,
#: and the reconstruction error's SD (Fig. 3-10 text), which has no target of its own
SEED = {
    "static_median_pct_rom": find_target(TARGETS, "static_median").seed,
    "dynamic_median_pct_rom": find_target(TARGETS, "dynamic_median").seed,
    "reconstruction_mean_pct": find_target(TARGETS, "reconstruction_mean").seed,
    "reconstruction_sd_pct": 15.0,
    "loop_ms": find_target(TARGETS, "loop_ms").seed,
    "emg_pcs": find_target(TARGETS, "emg_pcs").seed,
    "cme_pcs": find_target(TARGETS, "cme_pcs").seed,
}
#: our goal for the control loop per 10 ms frame, ms (the ``loop_ms`` target's bound)
LOOP_MS_GOAL = find_target(TARGETS, "loop_ms").threshold
