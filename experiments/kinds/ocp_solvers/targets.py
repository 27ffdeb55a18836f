"""The seed figures the ``ocp_solvers`` kind reproduces, each declared once with its source.

Issue 16 item 1's goal for a structure-exploiting solve.
"""

from __future__ import annotations

from experiments.reporting.targets import Target

__all__ = ["TARGETS"]

#: measured by this kind's report (``report_targets``); docs/spec.md restates the seed
TARGETS: tuple[Target, ...] = (  # issue 16 item 1's goal for a structure-exploiting solve
    Target(
        "objective_vs_reference",
        "largest relative difference of the objective from the reference run's",
        1e-6,
        "<=",
        "",
        "issue 16 item 1 (same optima as the reference), eq. 3-7 to 3-10",
    ),
    Target(
        "converged_fraction",
        "solves that converged",
        1.0,
        ">=",
        "",
        "issue 16 item 1, the OCP of docs/spec.md 3",
    ),
)
