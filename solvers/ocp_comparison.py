"""The trajectory optimisation of one movement by several solvers, side by side.

Every solver starts from the same sequential solution (the seed's method, computed once)
and solves the same reachable-activation problem; each solution is forward simulated.
A row per solver: status, iterations, wall and CPU seconds, milliseconds per iteration,
the objective at the optimum and its relative difference from the first solver's (the
reference), and the tracking (mean |deviation| over the cDOFs, % of ROM). A benchmark, not
a test: nothing here asserts on time.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from problems.movement_cme import MovementCMEProblem
from solvers.movement import (
    OCPOptions,
    SequentialOptions,
    forward_check,
    solve_movement,
)

__all__ = ["compare_ocp_solvers"]


def compare_ocp_solvers(
    problem: MovementCMEProblem,
    runs: Mapping[str, OCPOptions],
    reference: str | None = None,
    sequential: SequentialOptions = SequentialOptions(),
) -> list[dict[str, Any]]:
    """Solve ``problem``'s OCP once per entry of ``runs``, all from the same warm start.

    Parameters
    ----------
    problem : the declared movement.
    runs : label -> the OCP options of that run (e.g. ``{"ipopt": OCPOptions(),
        "sqp_hpipm": OCPOptions(solver="sqp_hpipm")}``).
    reference : the label whose objective J_ref gives ``objective_rel_diff`` =
        (J - J_ref) / |J_ref| (default: the first run).
    sequential : the options of the warm start's sequential method.

    Returns
    -------
    list of dict : one row per run (``run``, ``solver``, ``status``, ``success``,
        ``iterations``, ``tolerance``, ``wall_seconds`` (the whole OCP: build, solve,
        recovery), ``cpu_seconds`` (this process), ``solve_seconds``, ``ms_per_iteration``
        (solve wall / iterations), ``cpu_ms_per_iteration``, ``objective``,
        ``objective_rel_diff``, ``primal_residual``, ``tracking_pct_rom`` (NaN for a
        failed solve), ``message``), then a ``"sequential"`` row with its tracking only.

    Raises
    ------
    ValueError : empty ``runs`` or a ``reference`` not among them.
    """
    if not runs:
        raise ValueError("runs: empty; allowed: one or more label -> OCPOptions")
    reference = next(iter(runs)) if reference is None else reference
    if reference not in runs:
        raise ValueError(f"reference: {reference!r}; allowed: {', '.join(runs)}")
    warm = solve_movement(problem, "sequential", sequential=sequential, on_failed="count")
    rows: list[dict[str, Any]] = []
    for label, options in runs.items():
        cpu0, wall0 = time.process_time(), time.perf_counter()
        solution = solve_movement(problem, "ocp", ocp=options, warm_start=warm, on_failed="count")
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        result = solution.solves[0]
        tracking = np.nan
        if not solution.failed_solves:
            tracking = float(forward_check(problem, solution).mean_deviation().mean())
        iterations = max(result.iterations, 1)
        rows.append(
            {
                "run": label,
                "solver": options.solver,
                "status": result.status,
                "success": result.success,
                "iterations": result.iterations,
                "tolerance": result.extra.get("tolerance", np.nan),
                "wall_seconds": wall,
                "cpu_seconds": cpu,
                "solve_seconds": result.solve_seconds,
                "ms_per_iteration": 1e3 * result.solve_seconds / iterations,
                "cpu_ms_per_iteration": 1e3 * cpu / iterations,
                "objective": result.objective,
                "primal_residual": result.primal_residual,
                "tracking_pct_rom": tracking,
                "message": result.message,
            }
        )
    j_ref = next(r["objective"] for r in rows if r["run"] == reference)
    for row in rows:
        row["objective_rel_diff"] = (row["objective"] - j_ref) / abs(j_ref)
    seq_tracking = float(forward_check(problem, warm).mean_deviation().mean())
    rows.append({"run": "sequential", "solver": "sequential", "tracking_pct_rom": seq_tracking})
    return rows
