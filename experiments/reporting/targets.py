"""The targets block at the top of every report: measured value, seed value, met or missed.

Each kind declares its targets once, in ``experiments/kinds/<kind>/targets.py``
(``TARGETS``, a tuple of :class:`Target`: the published value, the rule that decides "met"
and where the seed states it). A kind's ``report()`` measures each target from its own
tables (one :class:`Measurement` per case, e.g. per method and stiffness level, with a
one-line reason drawn from the kind's diagnostics for when it is missed) and calls
:func:`report_targets`, which writes the table ``seed_targets`` (Parquet and CSV, so
``experiments compare`` covers it) and puts the block at the top of ``report.md``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

import pandas as pd

from experiments.core.context import RunContext

__all__ = [
    "SPEC_DOC",
    "TARGETS_TABLE",
    "TIMING_TARGETS_TABLE",
    "Measurement",
    "Rule",
    "Target",
    "find_target",
    "report_targets",
    "targets_markdown",
    "targets_table",
]

Rule = Literal["<", "<=", ">", ">=", "~"]

#: where the seed figures are restated
SPEC_DOC = "docs/spec.md"

#: the name of the result table every kind writes (``polynomials`` already has a
#: ``targets`` table of its own issue targets, so this one is ``seed_targets``)
TARGETS_TABLE = "seed_targets"
#: the rows of wall-time targets (evaluation, generation, loop times), kept apart so that
#: ``experiments compare --ignore-timing`` leaves them out and still checks the others
TIMING_TARGETS_TABLE = "seed_targets_timing"


@dataclass(frozen=True)
class Target:
    """One published figure of the seed and the rule that decides whether it is met.

    Attributes
    ----------
    name
        Key, unique within a kind.
    quantity
        What is measured, in the report's words.
    seed
        The seed's published value.
    rule
        ``<``, ``<=``, ``>``, ``>=``: measured against ``bound``; ``~``: ``|measured -
        seed| <= tolerance``.
    unit
        Unit of ``seed`` and of the measured value (``""`` for a pure number).
    source
        Where the seed states it (table or figure number).
    bound
        The threshold of an inequality rule (default: ``seed``).
    tolerance
        The half-width of a ``~`` rule.
    timing
        A wall-time figure (it differs between any two runs): its rows go to the table
        ``seed_targets_timing``.
    """

    name: str
    quantity: str
    seed: float
    rule: Rule
    unit: str
    source: str
    bound: float | None = None
    tolerance: float = 0.0
    timing: bool = False

    def __post_init__(self) -> None:
        if self.rule not in ("<", "<=", ">", ">=", "~"):
            raise ValueError(f"rule: {self.rule!r} is not one of <, <=, >, >=, ~")
        if self.rule == "~" and not self.tolerance > 0:
            raise ValueError(f"tolerance: a '~' rule needs a tolerance > 0, got {self.tolerance}")

    @property
    def threshold(self) -> float:
        """``bound`` when given, else ``seed``."""
        return self.seed if self.bound is None else self.bound

    def met(self, measured: float) -> bool | None:
        """Whether ``measured`` meets the rule; None when it is NaN (not measured).

        Parameters
        ----------
        measured
            The run's value, in ``unit``.

        Returns
        -------
        bool or None
            ``measured < threshold`` (etc.) for an inequality, ``|measured - seed| <=
            tolerance`` for ``~``.
        """
        if measured is None or not math.isfinite(float(measured)):
            return None
        x, b = float(measured), self.threshold
        return {
            "<": x < b,
            "<=": x <= b,
            ">": x > b,
            ">=": x >= b,
            "~": abs(x - self.seed) <= self.tolerance,
        }[self.rule]

    def rule_text(self) -> str:
        """The rule as the report prints it: ``< 5``, ``~ 0.77 (+- 0.1)``, or the seed's
        value and the bound where they differ, ``0.0382 (target <= 0.04)``."""
        if self.rule == "~":
            return f"~ {self.seed:g} (+- {self.tolerance:g})"
        if self.bound is not None and self.bound != self.seed:
            return f"{self.seed:g} (target {self.rule} {self.bound:g})"
        return f"{self.rule} {self.seed:g}"


def find_target(targets: Sequence[Target], name: str) -> Target:
    """The target called ``name`` among ``targets`` (a kind's ``TARGETS``).

    Raises
    ------
    ValueError
        No target of that name; the message lists the declared ones.
    """
    for t in targets:
        if t.name == name:
            return t
    names = ", ".join(t.name for t in targets)
    raise ValueError(f"target: no target {name!r}; allowed: {names}")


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


def targets_table(targets: Sequence[Target], measurements: Iterable[Measurement]) -> pd.DataFrame:
    """A kind's targets against one run's measurements, one row per case.

    Parameters
    ----------
    targets
        The kind's ``TARGETS`` (``experiments/kinds/<kind>/targets.py``).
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
        A measurement names a target that ``targets`` does not declare.
    """
    by_target: dict[str, list[Measurement]] = {}
    for m in measurements:
        find_target(targets, m.target)  # raises on an unknown name
        by_target.setdefault(m.target, []).append(m)
    rows = []
    for t in targets:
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


def report_targets(
    ctx: RunContext, targets: Sequence[Target], measurements: Sequence[Measurement]
) -> None:
    """Write the table ``seed_targets`` (and ``seed_targets_timing`` for the wall-time
    targets) and put the targets block, all of them, at the top of the report.

    Parameters
    ----------
    ctx
        The run's context (a run, or ``experiments report DIR``).
    targets
        The kind's ``TARGETS``.
    measurements
        What the run measured (:func:`targets_table`).
    """
    table = targets_table(targets, measurements)
    parts = {TARGETS_TABLE: table[~table.timing], TIMING_TARGETS_TABLE: table[table.timing]}
    for name, part in parts.items():
        if name in ctx.tables:  # a rebuilt report rewrites the table it derives
            ctx.tables.remove(name)
        if len(part) or name == TARGETS_TABLE:
            ctx.write_table(name, part.drop(columns="timing"), timing=name == TIMING_TARGETS_TABLE)
    ctx.report(targets_markdown(table), top=True)
