"""The seed's published figures each experiment kind reproduces, declared once.

A :class:`Target` names one published figure (docs/spec.md, sections 1.7, 2.11 and 3.x:
the dissertation's tables and figures), its value, the comparison rule that decides "met"
and where the seed states it. ``TARGETS`` holds them per kind; ``experiments.targets``
measures them against a run and writes the report's targets block.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

__all__ = ["SPEC_DOC", "TARGETS", "Rule", "Target", "target"]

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


#: where the seed figures are restated
SPEC_DOC = "docs/spec.md"


def _halbertsma(durations: str) -> tuple[Target, ...]:
    """The CPG's three fits to Halbertsma's cat data (Fig. 4-2, 4-5), for ``durations``
    (``"fitted"``: the cpg_fit optimum; ``"Table 1"``: the seed's published parameters)."""
    return (
        Target(
            "r2_swing",
            f"R^2 of the {durations} swing durations vs Halbertsma",
            0.999,
            ">=",
            "",
            "Fig. 4-2",
        ),
        Target(
            "r2_stance",
            f"R^2 of the {durations} stance durations vs Halbertsma",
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
    )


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
    "cpg_fit": (*_halbertsma("fitted"),),
    "cpg_analysis": (
        *_halbertsma("Table 1"),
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
