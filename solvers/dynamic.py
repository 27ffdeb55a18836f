"""Solve the dynamic CME problem by trajectory optimisation, warm-started from the seed's
sequential solution.

Two formulations (docs/dynamic_cmes.md compares them):
- ``"reachable"`` (default): excitations eliminated, activations constrained to their
  reachable interval under the exact ECC step (``problems.dynamic_cme.ReachableCMEProblem``,
  ``solvers/reachable.py``), optionally with the linearised drift cost; IPOPT (the
  reference), ``"sqp_hpipm"``, a Gauss-Newton SQP on HPIPM (``solvers/reachable_sqp.py``), or
  ``"ipm"``, the structure-exploiting interior point (``solvers/reachable_ipm.py``).
- ``"shooting"``: states a, controls u and the smoothed ECC (``dynamic_cme_ocp``),
  transcribed by ``solvers/transcription.py``; IPOPT or fatrop.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from problems.dynamic_cme import (
    DEFAULT_DRIFT_WEIGHT,
    DEFAULT_PRIOR_WEIGHT,
    DEFAULT_SMOOTHING,
    dynamic_cme_ocp,
    reachable_cme_problem,
)
from problems.movement_cme import MovementCMEProblem
from solvers.movement_solution import MovementSolution, measure
from solvers.nlp import NLP_SOLVERS, solve_nlp
from solvers.reachable import solve_reachable
from solvers.reachable_ipm import solve_reachable_ipm
from solvers.reachable_sqp import solve_reachable_sqp
from solvers.sequential import solve_sequential
from solvers.transcription import Transcription, split_solution, transcribe

FORMULATIONS = ("reachable", "shooting")
REACHABLE_SOLVERS = ("ipopt", "sqp_hpipm", "ipm")


def default_solver(formulation: str) -> str:
    """The solver ``"auto"`` stands for: the structure-exploiting interior point ``"ipm"``
    for ``"reachable"`` (its optimum at or below IPOPT's on every measured case, 4-13x
    faster; docs/dynamic_cmes.md), IPOPT for ``"shooting"``."""
    return "ipm" if formulation == "reachable" else "ipopt"


def solve_dynamic(
    problem: MovementCMEProblem,
    solver: str = "auto",
    transcription: Transcription = Transcription(),
    smoothing: float = DEFAULT_SMOOTHING,
    excitation_weight: float = 0.0,
    warm_start: MovementSolution | None = None,
    options: dict[str, Any] | None = None,
    formulation: str = "reachable",
    drift_weight: float = DEFAULT_DRIFT_WEIGHT,
    prior_weight: float = DEFAULT_PRIOR_WEIGHT,
    drift_at_any: bool = False,
    fallback_tol: float | None = None,
    stall_window: int = 0,
) -> MovementSolution:
    """The CMEs of ``problem`` by trajectory optimisation.

    ``warm_start`` defaults to the seed's sequential solution (computed here if absent).
    The last frame's excitation repeats the last interval's. A failed solve is returned
    with its status in ``solves[0]``; callers count it and never treat it as a result.
    ``solver="auto"`` is ``default_solver(formulation)``: ``"ipm"`` for ``"reachable"``,
    ``"ipopt"`` for ``"shooting"``.
    ``transcription``, ``smoothing`` and ``excitation_weight`` apply to ``"shooting"``,
    ``drift_weight``, ``prior_weight`` and ``drift_at_any`` to ``"reachable"``
    (``problems.dynamic_cme.reachable_cme_problem``), as do ``fallback_tol`` and
    ``stall_window`` (``solvers.reachable.solve_reachable``; IPOPT only). ``solver``
    ``"sqp_hpipm"`` (reachable only) takes ``options["sqp_hpipm"]`` as the keyword
    arguments of ``solvers.reachable_sqp.solve_reachable_sqp`` (``max_iter``, ``tol``), and
    ``"ipm"`` ``options["ipm"]`` those of ``solvers.reachable_ipm.solve_reachable_ipm``.

    Raises
    ------
    ValueError : an unknown ``formulation``, or a ``solver`` the formulation does not take.
    """
    if formulation not in FORMULATIONS:
        raise ValueError(f"formulation: {formulation!r}; allowed: {', '.join(FORMULATIONS)}")
    if solver == "auto":
        solver = default_solver(formulation)
    if formulation == "reachable" and solver not in REACHABLE_SOLVERS:
        raise ValueError(
            f"solver: {solver!r} with formulation 'reachable'; allowed: "
            + ", ".join(REACHABLE_SOLVERS)
        )
    if formulation == "shooting" and solver not in NLP_SOLVERS:
        raise ValueError(
            f"solver: {solver!r} with formulation 'shooting'; allowed: {', '.join(NLP_SOLVERS)}"
        )
    t0 = time.perf_counter()
    rows = problem.frame_rows()
    if warm_start is None:
        warm_start = solve_sequential(problem)
    if formulation == "reachable":
        decl = reachable_cme_problem(
            problem, rows, warm_start.activation, drift_weight, prior_weight, drift_at_any
        )
        if solver == "sqp_hpipm":
            sqp = (options or {}).get("sqp_hpipm", {})
            activation, excitation, clipped, result = solve_reachable_sqp(decl, **sqp)
        elif solver == "ipm":
            ipm = (options or {}).get("ipm", {})
            activation, excitation, clipped, result = solve_reachable_ipm(decl, **ipm)
        else:
            activation, excitation, clipped, result = solve_reachable(
                decl, options, fallback_tol, stall_window
            )
        return measure(
            problem, rows, activation, method="ocp", excitation=excitation, clipped=clipped,
            solves=[result], wall_seconds=time.perf_counter() - t0,
        )  # fmt: skip
    ocp = dynamic_cme_ocp(
        problem, rows, warm_start.activation, warm_start.excitation, smoothing, excitation_weight
    )
    program = transcribe(ocp, transcription)
    result = solve_nlp(program, solver, options)
    activation, excitation = split_solution(ocp, result.x)
    activation = np.clip(activation, 0.0, 1.0)
    excitation = np.clip(np.vstack([excitation, excitation[-1:]]), 0.0, 1.0)
    return measure(
        problem,
        rows,
        activation,
        method="ocp",
        excitation=excitation,
        clipped=np.zeros(activation.shape, dtype=bool),
        solves=[result],
        wall_seconds=time.perf_counter() - t0,
    )
