"""The seed's sequential method for dynamic CMEs, kept as the baseline.

Per frame: (1) the static CME QP at the desired posture and velocity (FL and FV
included); then over the whole movement (2) a finite-difference activation rate and
(3) the analytic inverse ECC (eq. 3-8), clipped to [0, 1]. Clipping is counted: a clipped
sample is a desired activation the muscle cannot reach.

``torque_tracking="equality"`` makes the torque rows of step (1) a hard constraint
(OpenSim Static Optimization's form, ``problems/static_cme.py``): a frame whose torque
is unreachable then fails with status ``infeasible`` and is counted.

``qp_solver`` picks the backend of step (1). The frames' QPs are independent, so
``"native"`` (and ``"daqp"``, ``"bvls"``) solve all of them in one call of the batch
box-bounded least squares (``solvers.batch_qp.solve_box_lsq_batch``, the static CMEs'
fast path, KKT-checked); ``"clarabel"`` and ``"osqp"`` solve frame by frame through
CVXPY (``solvers.qp.solve_qp``). ``"auto"`` (the default) is the batch's own choice
(``native`` where a C compiler works) for least-squares torque tracking and Clarabel
for hard torque tracking, which the batch form cannot state.

``inverse_ecc="discrete"`` replaces (2)-(3) by the exact inverse of the forward
integrator over each frame (``ocp.muscle.excitation_for_step``), which removes the
discretisation mismatch between the inverse and the forward simulation.
"""

from __future__ import annotations

import time
from typing import Literal

import numpy as np

from ocp.errors import InputError
from ocp.muscle import (
    clip_excitation,
    excitation_for_step,
    excitation_from_activation,
    integrate_frame,
)
from problems.movement_cme import MovementCMEProblem
from problems.static_cme import StaticCMEProblem, StaticRows
from solvers.batch_qp import BATCH_SOLVERS, check_batch_solver, solve_box_lsq_batch
from solvers.movement_solution import MovementSolution, measure
from solvers.qp import QP_SOLVERS, check_qp_solver, solve_qp
from solvers.result import SolveResult

InverseECC = Literal["analytic", "discrete"]
ActivationRate = Literal["central", "forward"]
TorqueTracking = Literal["least_squares", "equality"]
SEQUENTIAL_QP_SOLVERS = ("auto", *BATCH_SOLVERS, *QP_SOLVERS)


def solve_sequential(
    problem: MovementCMEProblem,
    qp_solver: str = "auto",
    qp_options: dict | None = None,
    activation_rate: ActivationRate = "central",
    inverse_ecc: InverseECC = "analytic",
    substeps: int | None = None,
    torque_tracking: TorqueTracking = "least_squares",
) -> MovementSolution:
    """Run the sequential method on ``problem``; failed QPs are kept and counted.

    ``torque_tracking``: ``"least_squares"`` (the seed's: A a = T1 as cost rows,
    docs/spec.md, section 2.3) or ``"equality"`` (A a = T1 as a constraint; unreachable is
    infeasible).

    ``qp_solver``: ``"auto"``, ``"native"``, ``"daqp"``, ``"bvls"`` (all frames in one
    batch call) or ``"clarabel"``, ``"osqp"`` (CVXPY, frame by frame; ``qp_options`` are
    theirs); module docstring.

    Raises
    ------
    ValueError : an unknown ``activation_rate`` or ``inverse_ecc``.
    InputError : an unknown ``qp_solver``, a batch backend with hard torque tracking or
        with ``qp_options``, or ``native`` without a C compiler.
    """
    backend = sequential_backend(qp_solver, torque_tracking, qp_options)
    if activation_rate not in ("central", "forward"):
        raise ValueError(f"activation_rate: {activation_rate!r}; allowed: central, forward")
    if inverse_ecc not in ("analytic", "discrete"):
        raise ValueError(f"inverse_ecc: {inverse_ecc!r}; allowed: analytic, discrete")
    t0 = time.perf_counter()
    desired = problem.desired
    rows = problem.frame_rows()
    if backend in QP_SOLVERS:
        solves = _cvxpy_solves(problem, rows, backend, qp_options, torque_tracking)
    else:
        solves = _batch_solves(problem, backend)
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


def sequential_backend(
    qp_solver: str, torque_tracking: str = "least_squares", qp_options: dict | None = None
) -> str:
    """The backend ``solve_sequential`` runs for ``qp_solver`` (``"auto"`` resolved).

    Raises
    ------
    InputError : one line naming the field and what is allowed: an unknown solver or
        ``torque_tracking``, a batch solver with ``torque_tracking="equality"`` or with
        ``qp_options``, ``native`` without a C compiler.
    """
    if torque_tracking not in ("least_squares", "equality"):
        raise InputError(f"torque_tracking: {torque_tracking!r}; allowed: least_squares, equality")
    if qp_solver not in SEQUENTIAL_QP_SOLVERS:
        raise InputError(
            f"solver: unknown QP solver {qp_solver!r}; allowed: {', '.join(SEQUENTIAL_QP_SOLVERS)}"
        )
    if qp_solver == "auto":
        qp_solver = "clarabel" if torque_tracking == "equality" else check_batch_solver("auto")
    if qp_solver in QP_SOLVERS:
        return check_qp_solver(qp_solver)
    if torque_tracking == "equality":
        raise InputError(
            f"solver: {qp_solver!r} solves least-squares torque tracking only; allowed with "
            "torque_tracking 'equality': auto, clarabel, osqp"
        )
    if qp_options:
        raise InputError(
            f"solver_options: {dict(qp_options)} given for the batch solver {qp_solver!r}, "
            "which takes none; allowed: options with solver clarabel or osqp"
        )
    return check_batch_solver(qp_solver)


def _cvxpy_solves(
    problem: MovementCMEProblem,
    rows: list[StaticRows],
    solver: str,
    options: dict | None,
    torque_tracking: TorqueTracking,
) -> list[SolveResult]:
    """One CVXPY solve per frame (``solvers.qp.solve_qp``), the parameters updated."""
    qp = StaticCMEProblem(
        problem.params,
        problem.max_static_torque,
        problem.stiffness_scale,
        problem.weights,
        torque_tracking=torque_tracking,
    )
    if problem.excluded_muscles:
        qp.exclude_muscles(problem.model.muscle_index(problem.excluded_muscles))
    solves = []
    for frame in rows:
        qp.set_rows(frame)
        solves.append(solve_qp(qp, solver, options))
    return solves


def _batch_solves(problem: MovementCMEProblem, solver: str) -> list[SolveResult]:
    """Every frame's QP min ||C a - d||^2, 0 <= a <= upper in one batch call; one
    ``SolveResult`` per frame, its share of the batch's wall time as ``solve_seconds``."""
    upper = np.ones(len(problem.muscle_names))
    upper[problem.model.muscle_index(problem.excluded_muscles)] = 0.0
    matrix, target = problem.cost.stacked(problem.batch_rows)
    batch = solve_box_lsq_batch(matrix, target, upper, solver=solver)
    share = batch.seconds / max(1, len(batch.x))
    return [
        SolveResult(
            x=batch.x[k].copy(),
            status=str(batch.status[k]),
            success=bool(batch.success[k]),
            solver=solver,
            objective=float(batch.objective[k]),
            primal_residual=float(np.max(np.maximum(0.0, np.maximum(-x, x - upper)))),
            iterations=int(batch.iterations[k]),
            solve_seconds=share,
            extra={"kkt_residual": float(batch.kkt_residual[k])},
        )
        for k, x in enumerate(batch.x)
    ]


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
