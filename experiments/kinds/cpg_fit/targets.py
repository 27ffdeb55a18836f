"""The seed figures the ``cpg_fit`` kind reproduces, each declared once with its source."""

from __future__ import annotations

from experiments.reporting.cpg import halbertsma_targets
from experiments.reporting.targets import Target

__all__ = ["TARGETS"]

#: measured by this kind's report (``report_targets``); docs/spec.md restates the seed
TARGETS: tuple[Target, ...] = (
    *halbertsma_targets("fitted"),
    Target(
        "nlp_vs_scipy_jc",
        "best validated Jc of the NLP multi-start / of the seed's SciPy route",
        1.0,
        "<=",
        "",
        "issue 12: the CasADi NLP at least as good as the seed's route, eq. 4-4",
    ),
    Target(
        "nlp_vs_scipy_wall",
        "wall time of the NLP multi-start / of the seed's SciPy route",
        1.0,
        "<",
        "",
        "issue 12: the CasADi NLP faster than the seed's route",
        timing=True,
    ),
)
