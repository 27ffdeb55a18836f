"""The seed figures the ``opensim_fitter`` kind reproduces, each declared once with its source.

Issue 15 item 3's goal against OpenSim's order 6.
"""

from __future__ import annotations

from experiments.reporting.targets import Target

__all__ = ["TARGETS"]

#: measured by this kind's report (``report_targets``); docs/spec.md restates the seed
TARGETS: tuple[Target, ...] = (  # issue 15 item 3's goal against OpenSim's order 6
    Target(
        "length_vs_opensim6",
        "our last fit's test RMSE of the length / OpenSim order 6's (worst muscle)",
        1.0,
        "<=",
        "",
        "issue 15 item 3, against the seed's Table 2-2 errors",
    ),
    Target(
        "moment_arm_vs_opensim6",
        "our last fit's worst-DOF moment-arm test RMSE / OpenSim order 6's (worst muscle)",
        1.0,
        "<=",
        "",
        "issue 15 item 3, against the seed's Table 2-2 errors",
    ),
    Target(
        "terms_vs_opensim6",
        "our last fit's length terms / OpenSim order 6's (worst muscle)",
        0.5,
        "<=",
        "",
        "issue 15 item 3, terms as in Table 2-3",
    ),
    Target(
        "fit_speedup_vs_opensim6",
        "OpenSim order 6's run() seconds / our last fit's seconds, all muscles",
        100.0,
        ">=",
        "x",
        "issue 15 item 3, generation time as in Table 2-3",
        timing=True,
    ),
)
