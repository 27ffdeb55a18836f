"""Solve a static CME problem with Clarabel (default) or OSQP through CVXPY.

One call, one uniform ``SolveResult``, in the spirit of qpsolvers' ``solve_qp``.
"""

from __future__ import annotations

import time
import warnings
from typing import Any

import cvxpy as cp
import numpy as np

from problems.static_cme import StaticCMEProblem
from solvers.result import SolveResult

QP_SOLVERS = {"clarabel": cp.CLARABEL, "osqp": cp.OSQP}
_DEFAULT_OPTIONS: dict[str, dict[str, Any]] = {
    "clarabel": {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9, "tol_feas": 1e-9},
    "osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 20000},
}


def check_qp_solver(solver: str) -> str:
    """Return ``solver`` if known, else raise a one-line error listing what is allowed."""
    if solver not in QP_SOLVERS:
        raise ValueError(f"solver: unknown QP solver {solver!r}; allowed: {', '.join(QP_SOLVERS)}")
    return solver


def solve_qp(
    problem: StaticCMEProblem, solver: str = "clarabel", options: dict[str, Any] | None = None
) -> SolveResult:
    """Solve the problem at its current parameter values; never raises on a failed solve."""
    check_qp_solver(solver)
    opts = {**_DEFAULT_OPTIONS[solver], **(options or {})}
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():  # an inaccurate solve is reported in the status
            warnings.simplefilter("ignore", UserWarning)
            problem.problem.solve(solver=QP_SOLVERS[solver], warm_start=True, **opts)
        status = problem.problem.status
        message = ""
    except cp.error.SolverError as exc:
        status, message = "solver_error", str(exc).splitlines()[0]
    wall = time.perf_counter() - t0
    x = problem.activation.value
    n = problem.activation.size
    x = np.full(n, np.nan) if x is None else np.asarray(x, dtype=float).copy()
    stats = problem.problem.solver_stats
    residual = _primal_residual(problem, x)
    solve_seconds = stats.solve_time if stats is not None and stats.solve_time else wall
    return SolveResult(
        x=x,
        status=str(status),
        success=status == cp.OPTIMAL,
        solver=solver,
        objective=float(problem.problem.value)
        if problem.problem.value is not None
        else float("nan"),
        primal_residual=residual,
        iterations=int(stats.num_iters)
        if stats is not None and stats.num_iters is not None
        else -1,
        solve_seconds=float(solve_seconds),
        setup_seconds=max(0.0, wall - float(solve_seconds)),
        message=message,
    )


def _primal_residual(problem: StaticCMEProblem, x: np.ndarray) -> float:
    """Largest violation of the bounds (and, for hard torque tracking, of A a = T1 in the
    normalized units of the rows); NaN when the solver returned no point."""
    if not np.all(np.isfinite(x)):
        return float("nan")
    upper = problem.max_activation.value
    residual = float(np.max(np.maximum(0.0, np.maximum(-x, x - upper))))
    if problem.torque_tracking == "equality":
        torque = problem.torque_matrix.value @ x - problem.torque_target.value
        residual = max(residual, float(np.max(np.abs(torque))))
    return residual
