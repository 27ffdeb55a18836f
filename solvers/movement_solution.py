"""The solution of a movement CME problem, whichever method produced it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from problems.movement_cme import MovementCMEProblem
from problems.static_cme import StaticRows
from solvers.result import SolveResult

__all__ = ["MovementSolution", "measure"]


@dataclass
class MovementSolution:
    """CMEs of a movement and what is measured on them.

    Arrays are (T, n_muscles) or (T, n_cdofs), one row per frame of the desired
    trajectory. ``clipped`` marks excitations that were outside [0, 1] before clipping.
    ``stiffness_measured`` is K_i = -d tau_i/d q_i at the solution (eq. 3-9, 3-10);
    ``torque_error_pct`` is |A a - T1| in % of the DOF's max static torque. ``time``,
    ``muscle_names`` and ``controlled_dofs`` come from the declared problem and label
    the named views (``activations``, ``excitations``, ``torque_errors``).

    Attributes
    ----------
    method : ``"sequential"`` or ``"ocp"``.
    activation, excitation : (T, n_muscles) arrays in [0, 1].
    solves : every backend result (one per frame for the sequential method, one for the
        OCP); failed ones are kept and counted (``failed_solves``).
    wall_seconds : build + solve + recovery wall time.
    """

    method: str
    activation: np.ndarray
    excitation: np.ndarray
    clipped: np.ndarray
    torque_error_pct: np.ndarray
    stiffness_measured: np.ndarray
    solves: list[SolveResult] = field(default_factory=list)
    wall_seconds: float = float("nan")
    time: np.ndarray | None = None
    muscle_names: tuple[str, ...] = ()
    controlled_dofs: tuple[str, ...] = ()

    @property
    def failed_solves(self) -> int:
        """How many of ``solves`` did not succeed."""
        return sum(not r.success for r in self.solves)

    @property
    def clipping_fraction(self) -> float:
        """Fraction of (frame, muscle) excitations clipped to [0, 1]."""
        return float(self.clipped.mean())

    def _frame(self, values: np.ndarray, columns: tuple[str, ...]) -> pd.DataFrame:
        index = pd.Index(self.time, name="time") if self.time is not None else None
        return pd.DataFrame(values, index=index, columns=list(columns) or None)

    @property
    def activations(self) -> pd.DataFrame:
        """Activations as a DataFrame indexed by time (s), one column per muscle name."""
        return self._frame(self.activation, self.muscle_names)

    @property
    def excitations(self) -> pd.DataFrame:
        """Excitations (the CMEs) as a DataFrame indexed by time (s), one column per muscle."""
        return self._frame(self.excitation, self.muscle_names)

    @property
    def torque_errors(self) -> pd.DataFrame:
        """|A a - T1| in % of max static torque, indexed by time, one column per cDOF."""
        return self._frame(self.torque_error_pct, self.controlled_dofs)


def measure(
    problem: MovementCMEProblem,
    rows: list[StaticRows],
    activation: np.ndarray,
    **fields,
) -> MovementSolution:
    """A ``MovementSolution`` with its torque errors and measured stiffness computed.

    Parameters
    ----------
    problem : the declared movement (its names, time and max static torques label and
        normalise the solution).
    rows : the static CME rows of every frame (``problem.frame_rows()``).
    activation : (T, n_muscles) activations.
    **fields : the other ``MovementSolution`` fields (method, excitation, clipped, ...).

    Returns
    -------
    MovementSolution : with torque error 100 |A a - T1| / max static torque and measured
        stiffness -(dA/dq a + dtau_pass/dq) per frame (eq. 3-9).
    """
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
        time=problem.desired.time,
        muscle_names=problem.muscle_names,
        controlled_dofs=problem.controlled_dofs,
        **fields,
    )
