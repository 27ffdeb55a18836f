"""Multi-start of a declared NonlinearProgram: the same program from many initial guesses."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import replace
from typing import Any

import numpy as np

from problems.nlp import NonlinearProgram
from solvers.nlp import solve_nlp
from solvers.result import SolveResult


def multistart_nlp(
    program: NonlinearProgram,
    starts: Iterable[np.ndarray],
    solver: str = "ipopt",
    options: dict[str, Any] | None = None,
) -> list[SolveResult]:
    """Solve ``program`` once per initial guess; every result is kept (failures too).

    ``extra["start"]`` holds the index of the start that produced each result.
    """
    results = []
    for k, x0 in enumerate(starts):
        res = solve_nlp(replace(program, x0=np.asarray(x0, dtype=float)), solver, options)
        res.extra["start"] = k
        results.append(res)
    return results


def best(results: list[SolveResult]) -> SolveResult | None:
    """The successful result with the lowest objective (None if none succeeded)."""
    ok = [r for r in results if r.success and np.isfinite(r.objective)]
    return min(ok, key=lambda r: r.objective) if ok else None
