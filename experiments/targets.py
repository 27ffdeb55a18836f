"""The targets block at the top of every report: measured value, seed value, met or missed.

The targets are declared in ``experiments.seed_targets`` (``TARGETS``). A kind's
``report()`` measures each target from its own tables (one :class:`Measurement` per case,
e.g. per method and stiffness level, with a one-line reason drawn from the kind's
diagnostics for when it is missed) and calls :func:`report_targets`, which writes the
table ``seed_targets`` (Parquet and CSV, so ``experiments compare`` covers it) and puts
the block at the top of ``report.md``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import pandas as pd

from experiments.runner import RunContext
from experiments.seed_targets import SPEC_DOC, TARGETS, target

__all__ = [
    "TARGETS_TABLE",
    "TIMING_TARGETS_TABLE",
    "Measurement",
    "report_targets",
    "targets_markdown",
    "targets_table",
]

#: the name of the result table every kind writes (``polynomials`` already has a
#: ``targets`` table of its own issue targets, so this one is ``seed_targets``)
TARGETS_TABLE = "seed_targets"
#: the rows of wall-time targets (evaluation, generation, loop times), kept apart so that
#: ``experiments compare --ignore-timing`` leaves them out and still checks the others
TIMING_TARGETS_TABLE = "seed_targets_timing"


@dataclass(frozen=True)
class Measurement:
    """The value one run measured for a target, in one case.

    Attributes
    ----------
    target
        ``Target.name``.
    measured
        The value (NaN: not measured in this run).
    case
        Which case (e.g. ``sequential, 1 x K*``; ``""`` for one case).
    reason
        One line saying why it is missed, from the kind's diagnostics; shown only where
        the target is missed.
    """

    target: str
    measured: float
    case: str = ""
    reason: str = ""


def targets_table(kind: str, measurements: Iterable[Measurement]) -> pd.DataFrame:
    """The targets of ``kind`` against one run's measurements, one row per case.

    Parameters
    ----------
    kind
        The experiment kind (a key of :data:`TARGETS`).
    measurements
        What the run measured; a target without a measurement gets one ``not measured``
        row, so every declared target appears.

    Returns
    -------
    pandas.DataFrame
        target, case, quantity, source, measured, seed, rule, unit, status (``met``,
        ``missed`` or ``not measured``), reason (empty unless missed) and timing (a
        wall-time target), in the order the targets are declared.

    Raises
    ------
    ValueError
        A measurement names a target ``kind`` does not declare.
    """
    by_target: dict[str, list[Measurement]] = {}
    for m in measurements:
        target(kind, m.target)  # raises on an unknown name
        by_target.setdefault(m.target, []).append(m)
    rows = []
    for t in TARGETS[kind]:
        for m in by_target.get(t.name, [Measurement(t.name, math.nan)]):
            met = t.met(m.measured)
            status = "not measured" if met is None else ("met" if met else "missed")
            rows.append(
                {
                    "target": t.name,
                    "case": m.case,
                    "quantity": t.quantity,
                    "source": t.source,
                    "measured": float(m.measured),
                    "seed": float(t.seed),
                    "rule": t.rule_text(),
                    "unit": t.unit,
                    "status": status,
                    "reason": m.reason if status == "missed" else "",
                    "timing": t.timing,
                }
            )
    return pd.DataFrame(rows)


def _number(value: float) -> str:
    if not math.isfinite(value):
        return "-"
    if 0 < abs(1 - value) < 0.01:  # an R^2 of 0.99999 is not 1
        return f"{value:.6g}"
    return f"{value:.4g}"


def targets_markdown(table: pd.DataFrame) -> str:
    """The targets block: a heading, a one-line count and a Markdown table.

    Parameters
    ----------
    table
        A table of :func:`targets_table`.

    Returns
    -------
    str
        Markdown; a missed target's status is bold, its reason in the last column.
    """
    counts = table.status.value_counts()
    header = "| seed figure | case | measured | seed | unit | status | why missed |"
    lines = [
        "## Targets against the seed",
        "",
        f"{int(counts.get('met', 0))} met, {int(counts.get('missed', 0))} missed"
        + (
            f", {int(counts.get('not measured', 0))} not measured"
            if counts.get("not measured", 0)
            else ""
        )
        + " of the seed's published figures this run reproduces (seed: the dissertation, "
        f"as restated in {SPEC_DOC}; terms in the glossary at the end).",
        "",
        header,
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in table.itertuples():
        status = "**missed**" if r.status == "missed" else r.status
        cells = [
            f"{r.quantity} ({r.source})",
            r.case,
            _number(r.measured),
            r.rule,
            r.unit,
            status,
            r.reason,
        ]
        lines.append("| " + " | ".join(str(c).replace("|", "/") for c in cells) + " |")
    return "\n".join(lines)


def report_targets(ctx: RunContext, kind: str, measurements: Sequence[Measurement]) -> None:
    """Write the table ``seed_targets`` (and ``seed_targets_timing`` for the wall-time
    targets) and put the targets block, all of them, at the top of the report.

    Parameters
    ----------
    ctx
        The run's context (a run, or ``experiments report DIR``).
    kind
        The experiment kind.
    measurements
        What the run measured (:func:`targets_table`).
    """
    table = targets_table(kind, measurements)
    parts = {TARGETS_TABLE: table[~table.timing], TIMING_TARGETS_TABLE: table[table.timing]}
    for name, part in parts.items():
        if name in ctx.tables:  # a rebuilt report rewrites the table it derives
            ctx.tables.remove(name)
        if len(part) or name == TARGETS_TABLE:
            ctx.write_table(name, part.drop(columns="timing"))
    ctx.report(targets_markdown(table), top=True)
