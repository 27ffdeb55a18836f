"""Solve a declared movement and check it forward: the library path of one movement.

``solve_movement(problem, method="sequential" | "ocp")`` returns a ``MovementSolution``
(the CMEs, labelled by muscle name); ``forward_check(problem, solution)`` drives MuJoCo
with its excitations through ECC -> Hill -> tau (``ocp.dynamics.MuscleDrivenSimulator``)
and measures the deviation from the desired trajectory in % of ROM. The options of each
method are small frozen dataclasses (``SequentialOptions``, ``OCPOptions``) whose defaults
are the bundled experiments' defaults.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pandas as pd

from ocp.dynamics import MuscleDrivenSimulator, SimulationResult
from ocp.measures import deviation_pct_rom
from problems.dynamic_cme import DEFAULT_DRIFT_WEIGHT, DEFAULT_PRIOR_WEIGHT, DEFAULT_SMOOTHING
from problems.movement_cme import MovementCMEProblem
from solvers.dynamic import default_solver, solve_dynamic
from solvers.movement_solution import MovementSolution
from solvers.reachable import IPOPT_TOL
from solvers.result import SolveError
from solvers.sequential import ActivationRate, InverseECC, TorqueTracking, solve_sequential
from solvers.transcription import Transcription

__all__ = [
    "MOVEMENT_METHODS",
    "ForwardCheck",
    "OCPOptions",
    "SequentialOptions",
    "check_solves",
    "forward_check",
    "solve_movement",
]

MOVEMENT_METHODS = ("sequential", "ocp")
OnFailed = Literal["raise", "count"]


@dataclass(frozen=True)
class SequentialOptions:
    """Options of the seed's sequential method (``solvers.sequential.solve_sequential``).

    Attributes
    ----------
    qp_solver : the per-frame QP backend: ``"auto"``, ``"native"``, ``"daqp"``,
        ``"bvls"`` (all frames in one batch call) or ``"clarabel"``, ``"osqp"`` (CVXPY,
        frame by frame); ``solvers.sequential``.
    qp_options : settings of ``"clarabel"`` or ``"osqp"``, passed to ``solvers.qp.solve_qp``.
    activation_rate : ``"central"`` or ``"forward"`` differences of a for eq. 3-8.
    inverse_ecc : ``"analytic"`` (eq. 3-8) or ``"discrete"`` (the exact inverse of the
        forward integrator over each frame).
    torque_tracking : ``"least_squares"`` (A a = T1 as cost rows, the seed's) or
        ``"equality"`` (as a hard constraint; an unreachable torque is infeasible).
    """

    qp_solver: str = "auto"
    qp_options: Mapping[str, float | int | bool] = field(default_factory=dict)
    activation_rate: ActivationRate = "central"
    inverse_ecc: InverseECC = "analytic"
    torque_tracking: TorqueTracking = "least_squares"


@dataclass(frozen=True)
class OCPOptions:
    """Options of the trajectory optimisation (``solvers.dynamic.solve_dynamic``).

    ``formulation="reachable"`` (excitations eliminated, exact ECC step) uses
    ``drift_weight``, ``drift_at_any``, ``prior_weight``, ``fallback_tol`` and
    ``stall_window``; ``"shooting"`` uses ``solver``, ``method``, ``integrator``,
    ``substeps``, ``smoothing`` and ``excitation_weight`` (docs/dynamic_cmes.md).

    Attributes
    ----------
    solver : ``"auto"`` (the default: ``"ipm"`` for ``"reachable"``, ``"ipopt"`` for
        ``"shooting"``, ``solvers.dynamic.default_solver``; resolved on construction, so
        ``OCPOptions().solver == "ipm"``), ``"ipopt"`` (the reference), ``"fatrop"``
        (shooting only), ``"sqp_hpipm"``
        (reachable only: the Gauss-Newton SQP on HPIPM, ``solvers.reachable_sqp``;
        measured slower than IPOPT on MyoHand, docs/dynamic_cmes.md) or ``"ipm"``
        (reachable only: the structure-exploiting interior point, ``solvers.reachable_ipm``,
        with its own tolerances; ``max_iter`` is its iteration limit).
    max_iter, tol : IPOPT iterations per attempt and tolerance (fatrop: ``max_iter`` only;
        sqp_hpipm: ``tol`` is its primal and dual tolerance).
    fallback_tol : a stalled reachable solve is re-solved at this tolerance (None: no
        second attempt).
    stall_window : stop a reachable solve once its objective has settled over this many
        feasible iterations (0: off, ``solvers.stall_watch``).
    sqp_max_iter : SQP iterations of ``solver="sqp_hpipm"`` (converged solves took 3-15).
    """

    formulation: Literal["reachable", "shooting"] = "reachable"
    drift_weight: float = DEFAULT_DRIFT_WEIGHT
    drift_at_any: bool = False
    prior_weight: float = DEFAULT_PRIOR_WEIGHT
    solver: Literal["auto", "ipopt", "fatrop", "sqp_hpipm", "ipm"] = "auto"
    method: Literal["multiple_shooting", "trapezoidal"] = "multiple_shooting"
    integrator: Literal["model", "rk4"] = "model"
    substeps: int = 5
    smoothing: float = DEFAULT_SMOOTHING
    excitation_weight: float = 0.0
    max_iter: int = 300
    tol: float = IPOPT_TOL
    fallback_tol: float | None = 1e-6
    stall_window: int = 50
    sqp_max_iter: int = 60

    def __post_init__(self) -> None:
        if self.solver == "auto":
            object.__setattr__(self, "solver", default_solver(self.formulation))

    def solver_options(self) -> dict[str, dict[str, float | int]]:
        """The backend options ``solve_dynamic`` passes on: ``{solver: {max_iter, tol}}``
        (``tol`` for IPOPT and the SQP only; the SQP's ``max_iter`` is ``sqp_max_iter``;
        the interior point ``ipm`` keeps its own tolerances, ``solvers.reachable_ipm``)."""
        if self.solver == "ipm":
            return {self.solver: {"max_iter": self.max_iter}}
        if self.solver == "sqp_hpipm":
            return {self.solver: {"max_iter": self.sqp_max_iter, "tol": self.tol}}
        tol = {"tol": self.tol} if self.solver == "ipopt" else {}
        return {self.solver: {"max_iter": self.max_iter, **tol}}


def check_solves(solution: MovementSolution, context: str) -> None:
    """Raise when ``solution`` has failed solves.

    Parameters
    ----------
    solution : a movement solution.
    context : what was solved, for the message (e.g. ``"grasp/neutral stiffness 1 ocp"``).

    Raises
    ------
    SolveError : ``"{context}: N of M frames failed: solver ... returned status ..."``
        (``solves`` for the OCP), naming the first failed solve.
    """
    failed = solution.failed_solves
    if failed:
        bad = next(r for r in solution.solves if not r.success)
        unit = "frames" if solution.method == "sequential" else "solves"
        raise SolveError(bad, f"{context}: {failed} of {len(solution.solves)} {unit} failed")


def solve_movement(
    problem: MovementCMEProblem,
    method: str = "sequential",
    *,
    sequential: SequentialOptions = SequentialOptions(),
    ocp: OCPOptions = OCPOptions(),
    warm_start: MovementSolution | None = None,
    on_failed: OnFailed = "raise",
) -> MovementSolution:
    """The CMEs of a declared movement by the sequential method or the OCP.

    ``"sequential"`` (the seed's): per frame the static CME QP (eq. 3-9, 3-10) at the
    desired posture and velocity, then the analytic inverse ECC (eq. 3-8), clipped to
    [0, 1]. ``"ocp"``: the trajectory optimisation over the whole movement under the ECC
    (eq. 3-1), warm-started from ``warm_start`` (default: the sequential solution with
    ``sequential`` options, computed here).

    Parameters
    ----------
    problem : the declared movement (``problems.MovementCMEProblem.declare``).
    method : ``"sequential"`` or ``"ocp"``.
    sequential, ocp : the options of each method.
    warm_start : the OCP's starting point (ignored by ``"sequential"``).
    on_failed : ``"raise"`` a ``SolveError`` on a failed solve, or ``"count"`` it
        (``MovementSolution.failed_solves``) and return the solution anyway.

    Returns
    -------
    MovementSolution : activations and excitations (arrays and, by muscle name,
        ``activations`` / ``excitations`` DataFrames indexed by time).

    Raises
    ------
    ValueError : an unknown ``method`` or ``on_failed``.
    SolveError : a failed solve with ``on_failed="raise"``.
    """
    if method not in MOVEMENT_METHODS:
        raise ValueError(f"method: {method!r}; allowed: {', '.join(MOVEMENT_METHODS)}")
    if on_failed not in ("raise", "count"):
        raise ValueError(f"on_failed: {on_failed!r}; allowed: raise, count")
    if method == "sequential" or warm_start is None:
        first = solve_sequential(
            problem,
            sequential.qp_solver,
            qp_options=dict(sequential.qp_options),
            activation_rate=sequential.activation_rate,
            inverse_ecc=sequential.inverse_ecc,
            torque_tracking=sequential.torque_tracking,
        )
        if on_failed == "raise":
            check_solves(first, f"{problem.desired.name} stiffness {problem.label} sequential")
        if method == "sequential":
            return first
        warm_start = first
    solution = solve_dynamic(
        problem,
        ocp.solver,
        Transcription(ocp.method, ocp.integrator, ocp.substeps),
        ocp.smoothing,
        ocp.excitation_weight,
        warm_start=warm_start,
        options=ocp.solver_options(),
        formulation=ocp.formulation,
        drift_weight=ocp.drift_weight,
        prior_weight=ocp.prior_weight,
        drift_at_any=ocp.drift_at_any,
        fallback_tol=ocp.fallback_tol,
        stall_window=ocp.stall_window,
    )
    if on_failed == "raise":
        check_solves(solution, f"{problem.desired.name} stiffness {problem.label} ocp")
    return solution


@dataclass
class ForwardCheck:
    """A solution's excitations simulated forward, against the desired trajectory.

    Attributes
    ----------
    simulation : the simulated states (``q``, ``qdot``, ``activation`` per frame;
        ``unstable`` when the simulation diverged, after which rows are NaN).
    deviation_pct_rom : |q_sim - q_desired| / ROM x 100 per frame (rows, indexed by
        time) and DOF (columns, by name).
    controlled_dofs : the cDOF names.
    """

    simulation: SimulationResult
    deviation_pct_rom: pd.DataFrame
    controlled_dofs: tuple[str, ...]

    @property
    def unstable(self) -> bool:
        """Whether the simulation diverged."""
        return self.simulation.unstable

    def mean_deviation(self) -> pd.Series:
        """Mean |deviation| over the frames per cDOF, % of ROM (NaN frames skipped)."""
        return self.deviation_pct_rom[list(self.controlled_dofs)].mean()


def forward_check(
    problem: MovementCMEProblem, solution: MovementSolution, *, bypass_ecc: bool = False
) -> ForwardCheck:
    """Simulate ``solution``'s excitations in MuJoCo and compare with ``problem.desired``.

    Each frame's excitation is held over the frame and integrated through the ECC
    (eq. 3-1), the Hill model and the moment arms to joint torques, from the desired
    state of frame 0 and the solution's first activation; the non-controlled DOFs follow
    ``problem.uncontrolled``.

    Parameters
    ----------
    problem : the declared movement the solution solves.
    solution : its CMEs (``solve_movement``).
    bypass_ecc : apply the solution's activations directly, without the ECC (a
        diagnostic that isolates the activation-dynamics part of a deviation).

    Returns
    -------
    ForwardCheck : the simulation and its deviation in % of ROM per frame and DOF.

    Raises
    ------
    ValueError : the frame step is not a multiple of the model timestep.
    """
    simulator = MuscleDrivenSimulator(problem.model, problem.params, problem.uncontrolled)
    if bypass_ecc:
        sim = simulator.simulate(solution.activation, problem.desired, solution.activation[0], True)
    else:
        sim = simulator.simulate(solution.excitation, problem.desired, solution.activation[0])
    deviation = deviation_pct_rom(sim.q, problem.desired.q, problem.model.range_of_motion)
    table = pd.DataFrame(
        np.asarray(deviation),
        index=pd.Index(problem.desired.time, name="time"),
        columns=list(problem.dof_names),
    )
    return ForwardCheck(sim, table, problem.controlled_dofs)
