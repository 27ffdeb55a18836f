"""The seed figures the ``cpg_analysis`` kind reproduces, each declared once with its source."""

from __future__ import annotations

from experiments.reporting.cpg import halbertsma_targets
from experiments.reporting.targets import Target, find_target

__all__ = ["TARGETS", "THROUGHPUT_SECONDS"]

#: measured by this kind's report (``report_targets``); docs/spec.md restates the seed
TARGETS: tuple[Target, ...] = (
    *halbertsma_targets("Table 1"),
    Target(
        "alpha_max",
        "largest speed ratio alpha = V_left / V_right reached (Jc <= 0.1; seed: up to 1.1-1.2)",
        1.15,
        ">=",
        "",
        "Fig. 4-6",
        bound=1.1,
    ),
    Target(
        "turn_diameter",
        "smallest turn diameter reached (Jc <= 0.1; seed: about 10 m)",
        10.0,
        "<=",
        "m",
        "Fig. 4-7",
    ),
    Target(
        "precision_speedup",
        "CPU speed-up of the analytic step cycle over RK4 at equal error, near the optimum",
        10.0,
        ">=",
        "x",
        "Fig. 4-3",
        timing=True,
    ),
    Target(
        "throughput_seconds",
        "wall seconds for the first step cycle of 10^5 parameter sets, one process",
        5.0,
        "<=",
        "s",
        "issue 12, vectorized evaluation",
        timing=True,
    ),
)


#: the throughput goal: seconds for 10^5 parameter sets (the bound of ``throughput_seconds``)
THROUGHPUT_SECONDS = find_target(TARGETS, "throughput_seconds").threshold
