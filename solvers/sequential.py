"""The seed's sequential method for dynamic CMEs, kept as the baseline.

Per frame: (1) the static CME QP at the desired posture and velocity (FL and FV
included); then over the whole movement (2) a finite-difference activation rate and
(3) the analytic inverse ECC (eq. 3-8), clipped to [0, 1]. Clipping is counted: a clipped
sample is a desired activation the muscle cannot reach.

``torque_tracking="equality"`` makes the torque rows of step (1) a hard constraint
(OpenSim Static Optimization's form, ``problems/static_cme.py``): a frame whose torque
is unreachable then fails with status ``infeasible`` and is counted.

``inverse_ecc="discrete"`` replaces (2)-(3) by the exact inverse of the forward
integrator over each frame (``ocp.muscle.excitation_for_step``), which removes the
discretisation mismatch between the inverse and the forward simulation.
"""

from __future__ import annotations

import time
from typing import Literal

import numpy as np

from ocp.muscle import (
    clip_excitation,
    excitation_for_step,
    excitation_from_activation,
    integrate_frame,
)
from problems.movement_cme import MovementCMEProblem
from problems.static_cme import StaticCMEProblem
from solvers.movement_solution import MovementSolution, measure
from solvers.qp import solve_qp

InverseECC = Literal["analytic", "discrete"]
ActivationRate = Literal["central", "forward"]
TorqueTracking = Literal["least_squares", "equality"]


def solve_sequential(
    problem: MovementCMEProblem,
    qp_solver: str = "clarabel",
    qp_options: dict | None = None,
    activation_rate: ActivationRate = "central",
    inverse_ecc: InverseECC = "analytic",
    substeps: int | None = None,
    torque_tracking: TorqueTracking = "least_squares",
) -> MovementSolution:
    """Run the sequential method on ``problem``; failed QPs are kept and counted.

    ``torque_tracking``: ``"least_squares"`` (the seed's: A a = T1 as cost rows,
    docs/spec.md, section 2.3) or ``"equality"`` (A a = T1 as a constraint; unreachable is
    infeasible)."""
    if activation_rate not in ("central", "forward"):
        raise ValueError(f"activation_rate: {activation_rate!r}; allowed: central, forward")
    if inverse_ecc not in ("analytic", "discrete"):
        raise ValueError(f"inverse_ecc: {inverse_ecc!r}; allowed: analytic, discrete")
    t0 = time.perf_counter()
    model, params, desired = problem.model, problem.params, problem.desired
    qp = StaticCMEProblem(
        params,
        problem.max_static_torque,
        problem.stiffness_scale,
        problem.weights,
        torque_tracking=torque_tracking,
    )
    if problem.excluded_muscles:
        qp.exclude_muscles(model.muscle_index(problem.excluded_muscles))
    rows = problem.frame_rows()
    solves = []
    for frame in rows:
        qp.set_rows(frame)
        solves.append(solve_qp(qp, qp_solver, qp_options))
    activation = np.clip(np.array([r.x for r in solves]), 0.0, 1.0)
    excitation, clipped = _excitation(
        activation, desired.frame_dt, activation_rate, inverse_ecc, substeps or _substeps(problem)
    )
    return measure(
        problem,
        rows,
        activation,
        method="sequential",
        excitation=excitation,
        clipped=clipped,
        solves=solves,
        wall_seconds=time.perf_counter() - t0,
    )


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
