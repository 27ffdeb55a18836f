"""The solution of a movement CME problem, whichever method produced it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from problems.movement_cme import MovementCMEProblem
from problems.static_cme import StaticRows
from solvers.result import SolveResult


@dataclass
class MovementSolution:
    """CMEs of a movement and what is measured on them.

    Arrays are (T, n_muscles) or (T, n_cdofs). ``clipped`` marks excitations that were
    outside [0, 1] before clipping. ``stiffness_measured`` is K_i = -d tau_i/d q_i at the
    solution; ``torque_error_pct`` is |A a - T1| in % of the DOF's max static torque.
    """

    method: str
    activation: np.ndarray
    excitation: np.ndarray
    clipped: np.ndarray
    torque_error_pct: np.ndarray
    stiffness_measured: np.ndarray
    solves: list[SolveResult] = field(default_factory=list)
    wall_seconds: float = float("nan")

    @property
    def failed_solves(self) -> int:
        return sum(not r.success for r in self.solves)

    @property
    def clipping_fraction(self) -> float:
        return float(self.clipped.mean())


def measure(
    problem: MovementCMEProblem,
    rows: list[StaticRows],
    activation: np.ndarray,
    **fields,
) -> MovementSolution:
    """A ``MovementSolution`` with its torque errors and measured stiffness computed."""
    torque_error = np.array(
        [
            np.abs(r.torque_matrix @ a - r.torque_target)
            for r, a in zip(rows, activation, strict=True)
        ]
    )
    stiffness = np.array(
        [
            -(r.stiffness_matrix @ a + r.passive_stiffness)
            for r, a in zip(rows, activation, strict=True)
        ]
    )
    return MovementSolution(
        activation=activation,
        torque_error_pct=100 * torque_error / problem.max_static_torque,
        stiffness_measured=stiffness,
        **fields,
    )
