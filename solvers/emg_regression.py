"""Solve the EMG decoder regression (``problems/emg_decoder.py``): unbounded multiple
linear regression by least squares, or the bounded QP with Clarabel/OSQP via CVXPY."""

from __future__ import annotations

import time
import warnings
from typing import Literal

import cvxpy as cp
import numpy as np

from problems.emg_decoder import EMGDecoder, EMGDecoderProblem
from solvers.qp import QP_SOLVERS, check_qp_solver
from solvers.result import SolveResult

RegressionMethod = Literal["lstsq", "bounded"]


def solve_regression(
    problem: EMGDecoderProblem, method: RegressionMethod = "lstsq", solver: str = "clarabel"
) -> tuple[EMGDecoder, SolveResult]:
    """R for ``problem``; ``lstsq`` ignores the bound. Never raises on a failed solve: the
    decoder of a failed bounded solve holds NaN and the result says so."""
    if method == "lstsq":
        return _lstsq(problem)
    if method == "bounded":
        return _bounded(problem, check_qp_solver(solver))
    raise ValueError(f"method: {method!r}; allowed: lstsq, bounded")


def _lstsq(problem: EMGDecoderProblem) -> tuple[EMGDecoder, SolveResult]:
    t0 = time.perf_counter()
    solution, _, rank, _ = np.linalg.lstsq(problem.emg_scores, problem.cme_scores, rcond=None)
    R = solution.T
    seconds = time.perf_counter() - t0
    full = rank == problem.emg.n_components
    result = SolveResult(
        x=R.ravel(),
        status="optimal" if full else f"rank_deficient ({rank})",
        success=bool(full),
        solver="numpy.lstsq",
        objective=problem.objective(R),
        primal_residual=0.0,
        iterations=0,
        solve_seconds=seconds,
    )
    return problem.decoder(R), result


def _bounded(problem: EMGDecoderProblem, solver: str) -> tuple[EMGDecoder, SolveResult]:
    t0 = time.perf_counter()
    qp, r = problem.bounded_qp()
    setup = time.perf_counter() - t0
    message = ""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            qp.solve(solver=QP_SOLVERS[solver])
        status = qp.status
    except cp.error.SolverError as exc:
        status, message = "solver_error", str(exc).splitlines()[0]
    wall = time.perf_counter() - t0 - setup
    R = np.full(r.shape, np.nan) if r.value is None else np.asarray(r.value, dtype=float)
    stats = qp.solver_stats
    finite = bool(np.all(np.isfinite(R)))
    result = SolveResult(
        x=R.ravel(),
        status=str(status),
        success=status == cp.OPTIMAL and finite,
        solver=solver,
        objective=problem.objective(R) if finite else float("nan"),
        primal_residual=float(max(0.0, np.max(np.abs(R)) - problem.bound)) if finite else np.nan,
        iterations=int(stats.num_iters) if stats and stats.num_iters is not None else -1,
        solve_seconds=float(stats.solve_time) if stats and stats.solve_time else wall,
        setup_seconds=setup,
        message=message,
        extra={"at_bound": int(np.sum(np.abs(R) >= problem.bound * (1 - 1e-6)))} if finite else {},
    )
    return problem.decoder(R), result
