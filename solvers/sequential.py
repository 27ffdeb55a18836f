"""The seed's sequential method for dynamic CMEs, kept as the baseline.

Per frame: (1) the static CME QP at the desired posture and velocity (FL and FV
included); then over the whole movement (2) a finite-difference activation rate and
(3) the analytic inverse ECC (eq. 3-8), clipped to [0, 1]. Clipping is counted: a clipped
sample is a desired activation the muscle cannot reach.

``inverse_ecc="discrete"`` replaces (2)-(3) by the exact inverse of the forward
integrator over each frame (``ocp.muscle.excitation_for_step``), which removes the
discretisation mismatch between the inverse and the forward simulation.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ocp.muscle import (
    clip_excitation,
    excitation_for_step,
    excitation_from_activation,
    integrate_frame,
)
from problems.movement_cme import MovementCMEProblem
from problems.static_cme import StaticCMEProblem, static_rows
from solvers.qp import solve_qp
from solvers.result import SolveResult

InverseECC = Literal["analytic", "discrete"]
ActivationRate = Literal["central", "forward"]


@dataclass
class SequentialSolution:
    """CMEs of a movement and everything measured on the way.

    Arrays are (T, n_muscles) or (T, n_cdofs). ``clipped`` marks excitations outside [0, 1]
    before clipping. ``stiffness_measured`` is K_i = -d tau_i/d q_i at the solution.
    """

    activation: np.ndarray
    excitation: np.ndarray
    clipped: np.ndarray
    torque_error_pct: np.ndarray
    stiffness_measured: np.ndarray
    solves: list[SolveResult] = field(default_factory=list)

    @property
    def failed_solves(self) -> int:
        return sum(not r.success for r in self.solves)

    @property
    def clipping_fraction(self) -> float:
        return float(self.clipped.mean())


def solve_sequential(
    problem: MovementCMEProblem,
    qp_solver: str = "clarabel",
    qp_options: dict | None = None,
    activation_rate: ActivationRate = "central",
    inverse_ecc: InverseECC = "analytic",
    substeps: int | None = None,
) -> SequentialSolution:
    """Run the sequential method on ``problem``; failed QPs are kept and counted."""
    if activation_rate not in ("central", "forward"):
        raise ValueError(f"activation_rate: {activation_rate!r}; allowed: central, forward")
    if inverse_ecc not in ("analytic", "discrete"):
        raise ValueError(f"inverse_ecc: {inverse_ecc!r}; allowed: analytic, discrete")
    model, params, desired = problem.model, problem.params, problem.desired
    c = model.controlled_index
    qp = StaticCMEProblem(
        params,
        problem.max_static_torque,
        None if problem.stiffness is None else problem.k_star_reference,
        problem.weights,
    )
    if problem.excluded_muscles:
        qp.exclude_muscles(model.muscle_index(problem.excluded_muscles))
    n_frames = desired.q.shape[0]
    activation = np.empty((n_frames, model.n_muscles))
    torque_error = np.empty((n_frames, len(c)))
    stiffness = np.empty((n_frames, len(c)))
    solves = []
    for k in range(n_frames):
        rows = static_rows(
            problem.kinematics,
            params,
            desired.q[k],
            desired.qdot[k],
            problem.tau_inverse[k],
            c,
            model.range_of_motion,
            problem.k_star_target,
        )
        qp.set_rows(rows)
        result = solve_qp(qp, qp_solver, qp_options)
        solves.append(result)
        a = np.clip(result.x, 0.0, 1.0)
        activation[k] = a
        torque_error[k] = (
            100 * np.abs(rows.torque_matrix @ a - rows.torque_target) / problem.max_static_torque
        )
        stiffness[k] = -(rows.stiffness_matrix @ a + rows.passive_stiffness)
    excitation, clipped = _excitation(
        activation, desired.frame_dt, activation_rate, inverse_ecc, substeps or _substeps(problem)
    )
    return SequentialSolution(activation, excitation, clipped, torque_error, stiffness, solves)


def _substeps(problem: MovementCMEProblem) -> int:
    return int(round(problem.desired.frame_dt / problem.model.mj_model.opt.timestep))


def _excitation(
    activation: np.ndarray,
    frame_dt: float,
    activation_rate: ActivationRate,
    inverse_ecc: InverseECC,
    substeps: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Excitations and the clipped mask, by the seed's analytic or the discrete inverse."""
    if inverse_ecc == "analytic":
        if activation_rate == "central":
            rate = np.gradient(activation, frame_dt, axis=0)
        else:
            rate = np.zeros_like(activation)
            rate[:-1] = np.diff(activation, axis=0) / frame_dt
        return clip_excitation(excitation_from_activation(activation, rate))
    excitation = activation.copy()  # the last frame holds its activation
    clipped = np.zeros(activation.shape, dtype=bool)
    for k in range(activation.shape[0] - 1):
        u = excitation_for_step(activation[k], activation[k + 1], frame_dt, substeps)
        reached = integrate_frame(activation[k], u, frame_dt, substeps)
        clipped[k] = np.abs(reached - activation[k + 1]) > 1e-6
        excitation[k] = u
    return excitation, clipped
