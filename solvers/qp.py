"""Solve a static CME problem with Clarabel (default) or OSQP through CVXPY.

One call, one uniform ``SolveResult``, in the spirit of qpsolvers' ``solve_qp``; the
backend's point is refined to the optimum of the declared cost (``solve_qp``).
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
import warnings
from collections.abc import Iterator
from typing import Any

import cvxpy as cp
import numpy as np

from ocp.errors import InputError
from problems.static_cme import StaticCMEProblem
from solvers.batch_qp import refine_box_lsq
from solvers.result import SolveResult

__all__ = ["QP_SOLVERS", "check_qp_options", "check_qp_solver", "default_options", "solve_qp"]

QP_SOLVERS = {"clarabel": cp.CLARABEL, "osqp": cp.OSQP}
# Hard torque tracking has no refinement step, so it keeps the tolerances it was tuned at.
_EQUALITY_OPTIONS: dict[str, dict[str, Any]] = {
    "clarabel": {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9, "tol_feas": 1e-9},
    "osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 20000},
}


def check_qp_solver(solver: str) -> str:
    """Return ``solver`` if known, else raise a one-line error listing what is allowed."""
    if solver not in QP_SOLVERS:
        raise InputError(f"solver: unknown QP solver {solver!r}; allowed: {', '.join(QP_SOLVERS)}")
    return solver


def check_qp_options(solver: str, options: dict[str, Any]) -> dict[str, Any]:
    """Return ``options`` if ``solver`` accepts them, else raise a one-line ``InputError``.

    CVXPY raises a TypeError for an unknown setting only deep in the first solve, so the
    backend itself is asked: it solves a one-variable QP with ``options``.

    Raises
    ------
    InputError : ``'solver_options': {...} rejected by <solver> (<reason>)``.
    """
    check_qp_solver(solver)
    x = cp.Variable(1)
    probe = cp.Problem(cp.Minimize(cp.sum_squares(x - 1)), [x >= 0])
    try:
        with _silenced_output(), warnings.catch_warnings():  # OSQP prints on the C stderr
            warnings.simplefilter("ignore")  # an inaccurate probe solve is no option error
            probe.solve(solver=QP_SOLVERS[solver], warm_start=True, **dict(options))
    except Exception as exc:  # noqa: BLE001 - whatever the solver raises: the options are bad
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        reason = reason if len(reason) > 3 else type(exc).__name__
        raise InputError(
            f"'solver_options': {dict(options)} rejected by {solver} ({reason})"
        ) from None
    return options


@contextlib.contextmanager
def _silenced_output() -> Iterator[None]:
    """Send the process's stdout and stderr file descriptors to /dev/null (C libraries
    write there directly, past ``sys.stdout``)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)


def default_options(solver: str, problem: StaticCMEProblem) -> dict[str, Any]:
    """The backend options ``solve_qp`` uses unless told otherwise: the backend's own
    defaults for least-squares torque tracking (the refinement makes them sufficient),
    tight tolerances (1e-9) for hard torque tracking."""
    check_qp_solver(solver)
    if problem.torque_tracking == "equality":
        return dict(_EQUALITY_OPTIONS[solver])
    return {}


def solve_qp(
    problem: StaticCMEProblem,
    solver: str = "clarabel",
    options: dict[str, Any] | None = None,
    refine: bool = True,
) -> SolveResult:
    """Solve the problem at its current rows; never raises on a failed solve.

    The CVXPY problem is already well scaled (``StaticCMECost.conditioning_scale``). Its
    conditioning is not: cond(H) ~ 1e11, and the optimal J is flat to ~1e-14 relative
    along the muscle directions that only the metabolic rows fix, so an interior-point or
    ADMM solve that meets its tolerances still leaves activations off by up to ~1e-3.
    With ``refine`` (least-squares torque tracking only) the backend's point is therefore
    the start of a primal active-set refinement on the same declared cost
    (``solvers.batch_qp.refine_box_lsq``), which reaches the optimum of the fast path to
    ~1e-10 in activation at every backend's default settings (OSQP at its default
    iteration limit included, e.g. 1 of 15 problems of ``tests/test_static_backends.py``).
    ``status`` stays the backend's own word; ``success`` is True when the KKT conditions of
    the refined point hold (a stopped backend is then named in ``message``), and a solve
    without a point (solver error) fails.

    Parameters
    ----------
    problem : the declared problem, with ``set_rows`` called.
    solver : ``"clarabel"`` or ``"osqp"``.
    options : backend options over ``default_options``.
    refine : False returns the backend's point as it is (e.g. for a reference check).

    Returns
    -------
    SolveResult with ``objective`` = J(x) in the cost's own (unscaled) units.

    Raises
    ------
    ValueError : unknown solver, or ``set_rows`` not called.
    """
    check_qp_solver(solver)
    if problem.rows is None:
        raise ValueError("rows: call problem.set_rows before solve_qp")
    opts = {**default_options(solver, problem), **(options or {})}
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
    solve_seconds = stats.solve_time if stats is not None and stats.solve_time else wall
    iterations = int(stats.num_iters) if stats is not None and stats.num_iters is not None else -1
    extra: dict[str, Any] = {"backend_status": str(status), "backend_iterations": iterations}
    success = status == cp.OPTIMAL
    if problem.problem.value is not None:
        objective = float(problem.problem.value) / problem.alpha**2
    else:
        objective = float("nan")
    if refine and problem.torque_tracking == "least_squares" and np.all(np.isfinite(x)):
        t1 = time.perf_counter()
        matrix, target = problem.cost.stacked(problem.rows)
        x_ref, steps, converged = refine_box_lsq(
            matrix, target, np.asarray(problem.max_activation.value, dtype=float), x
        )
        extra["refine_iterations"] = steps
        extra["refine_seconds"] = time.perf_counter() - t1
        solve_seconds += extra["refine_seconds"]
        wall += extra["refine_seconds"]
        if converged:
            x, objective = x_ref, problem.objective(x_ref)
            if not success:
                message = f"{solver} stopped at {status!r}; its point refined to the optimum"
            success = True
        else:
            message = f"refinement from {solver}'s point failed its KKT check"
    residual = _primal_residual(problem, x)
    return SolveResult(
        x=x,
        status=str(status),
        success=bool(success),
        solver=solver,
        objective=objective,
        primal_residual=residual,
        iterations=iterations,
        solve_seconds=float(solve_seconds),
        setup_seconds=max(0.0, wall - float(solve_seconds)),
        message=message,
        extra=extra,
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
        residual = max(residual, float(np.max(np.abs(torque))) / problem.alpha)
    return residual
