"""The seed's published figures each experiment kind reproduces, declared once, and the
targets block at the top of every report: measured value, seed value, met or missed.

A :class:`Target` names one published figure (docs/spec.md, sections 1.7, 2.11 and 3.x:
the dissertation's tables and figures), its value, the comparison rule that decides "met"
and where the seed states it. A kind's ``report()`` measures each target from its own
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

from experiments.runner import RunContext

__all__ = [
    "TARGETS",
    "TARGETS_TABLE",
    "TIMING_TARGETS_TABLE",
    "Measurement",
    "Target",
    "report_targets",
    "target",
    "targets_markdown",
    "targets_table",
]

#: the name of the result table every kind writes (``polynomials`` already has a
#: ``targets`` table of its own issue targets, so this one is ``seed_targets``)
TARGETS_TABLE = "seed_targets"
#: the rows of wall-time targets (evaluation, generation, loop times), kept apart so that
#: ``experiments compare --ignore-timing`` leaves them out and still checks the others
TIMING_TARGETS_TABLE = "seed_targets_timing"

Rule = Literal["<", "<=", ">", ">=", "~"]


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


_SPEC = "docs/spec.md"

#: the seed's published figures per kind (docs/spec.md 1.7, 2.11, 3.x)
TARGETS: dict[str, tuple[Target, ...]] = {
    "movement_cmes": (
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
            0.15,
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
    ),
    "static_postures": (
        Target(
            "torque_error_p99",
            "torque error, 99th percentile, worst level",
            0.15,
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
    ),
    "polynomials": (
        Target(
            "rmse_length",
            "mean test RMSE of the muscle lengths",
            0.0382,
            "<=",
            "%",
            "Table 2-2",
            bound=0.04,
        ),
        Target(
            "rmse_moment_arm",
            "mean test RMSE of the moment arms",
            0.757,
            "<=",
            "%",
            "Table 2-2",
            bound=0.76,
        ),
        Target(
            "generation_minutes",
            "generation time, all muscles",
            74.0,
            "<=",
            "min",
            "Table 2-3",
            timing=True,
        ),
        Target(
            "eval_us",
            "evaluation time of all muscles at one posture, from Python",
            9.9,
            "<=",
            "us",
            "Table 2-3",
            bound=10.0,
            timing=True,
        ),
        Target(
            "memory_kb",
            "memory of the coefficients",
            73.0,
            "<=",
            "kB",
            "Table 2-3",
            bound=75.0,
        ),
        Target(
            "pca_two_components",
            "variance of the invariants explained by PC1 + PC2",
            86.0,
            "~",
            "%",
            "structure analysis, docs/spec.md 1.8",
            tolerance=10.0,
        ),
    ),
    "opensim_fitter": (  # issue 15 item 3's goal against OpenSim's order 6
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
    ),
    "ocp_solvers": (  # issue 16 item 1's goal for a structure-exploiting solve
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
    ),
    "cpg_fit": (
        Target(
            "r2_swing",
            "R^2 of the fitted swing durations vs Halbertsma",
            0.999,
            ">=",
            "",
            "Fig. 4-2",
        ),
        Target(
            "r2_stance",
            "R^2 of the fitted stance durations vs Halbertsma",
            0.999,
            ">=",
            "",
            "Fig. 4-2",
        ),
        Target(
            "r2_velocity",
            "r^2 of the speed on the input, V = a u + b",
            0.999,
            ">=",
            "",
            "Fig. 4-5",
        ),
    ),
    "cpg_analysis": (
        Target(
            "r2_swing",
            "R^2 of the Table 1 swing durations vs Halbertsma",
            0.999,
            ">=",
            "",
            "Fig. 4-2",
        ),
        Target(
            "r2_stance",
            "R^2 of the Table 1 stance durations vs Halbertsma",
            0.999,
            ">=",
            "",
            "Fig. 4-2",
        ),
        Target(
            "r2_velocity",
            "r^2 of the speed on the input, V = a u + b",
            0.999,
            ">=",
            "",
            "Fig. 4-5",
        ),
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
    ),
    "emg_control": (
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
    ),
}


def target(kind: str, name: str) -> Target:
    """The declared target ``name`` of ``kind``.

    Raises
    ------
    ValueError
        Unknown kind or target name.
    """
    if kind not in TARGETS:
        raise ValueError(f"kind: no seed targets declared for {kind!r}; allowed: {list(TARGETS)}")
    for t in TARGETS[kind]:
        if t.name == name:
            return t
    names = ", ".join(t.name for t in TARGETS[kind])
    raise ValueError(f"target: {kind} has no target {name!r}; allowed: {names}")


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
        f"as restated in {_SPEC}; terms in the glossary at the end).",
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
