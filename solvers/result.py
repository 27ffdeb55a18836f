"""The one result type every backend returns.

A solve never fails silently: ``status`` says what happened in the backend's own words,
``success`` says whether the numbers can be trusted, and the timings, iteration count,
primal residual and objective travel with the solution. A solve whose objective or
solution is not finite is never a success, whatever the backend said: ``SolveResult``
decides that once, for every backend (``finite_failure``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["NoSolution", "SolveError", "SolveResult", "finite_failure"]


@dataclass
class SolveResult:
    """Outcome of one solve, uniform across Clarabel, OSQP, IPOPT, fatrop and SciPy.

    Attributes:
        x: primal solution (flat vector; problems unpack it into named quantities).
        status: the backend's status string, for example ``"optimal"`` or ``"Solve_Succeeded"``.
        success: True when the status is an accepted optimum and both ``objective`` and
            every entry of ``x`` are finite (a backend's success with a NaN or inf objective
            or solution is turned into a failure on construction, and ``message`` says so).
        solver: backend name, for example ``"clarabel"``.
        objective: objective value at ``x`` (``nan`` when unavailable).
        primal_residual: max constraint violation at ``x`` (0 for pure box-bounded problems
            solved inside the box; ``nan`` when the backend does not expose it).
        iterations: backend iteration count (-1 when unavailable).
        solve_seconds: wall time spent inside the backend.
        setup_seconds: wall time spent building or updating the backend's data.
        message: free-text detail, for errors and warnings.
        extra: backend-specific extras (dual variables, per-part costs, ...).
    """

    x: np.ndarray
    status: str
    success: bool
    solver: str
    objective: float = float("nan")
    primal_residual: float = float("nan")
    iterations: int = -1
    solve_seconds: float = float("nan")
    setup_seconds: float = 0.0
    message: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        reason = finite_failure(self.objective, self.x) if self.success else ""
        if reason:
            self.success = False
            self.message = f"{self.message}; {reason}" if self.message else reason

    def named(self, names: list[str] | tuple[str, ...], name: str = "activation") -> Any:
        """``x`` as a pandas Series indexed by ``names`` (e.g. the problem's muscle names).

        Raises
        ------
        ValueError : ``names`` does not have one entry per element of ``x``.
        """
        import pandas as pd

        if len(names) != np.size(self.x):
            raise ValueError(f"names: {len(names)} given for {np.size(self.x)} values of x")
        return pd.Series(np.asarray(self.x), index=list(names), name=name)

    def summary(self) -> dict[str, Any]:
        """The scalar fields, as one row of a tidy solver-statistics table."""
        return {
            "solver": self.solver,
            "status": self.status,
            "success": self.success,
            "objective": self.objective,
            "primal_residual": self.primal_residual,
            "iterations": self.iterations,
            "solve_seconds": self.solve_seconds,
            "setup_seconds": self.setup_seconds,
        }


def finite_failure(objective: float, x: np.ndarray) -> str:
    """Why a solve with this objective and solution cannot be a success ("" when both are
    finite).

    Parameters
    ----------
    objective : the objective value at ``x``.
    x : the primal solution.

    Returns
    -------
    str : "" when ``objective`` and every entry of ``x`` are finite, else a short reason
        ("objective is nan", "solution has 3 non-finite entries").
    """
    if not np.isfinite(objective):
        return f"objective is {objective!r}"
    bad = int(np.size(x) - np.count_nonzero(np.isfinite(x)))
    return f"solution has {bad} non-finite entries" if bad else ""


class SolveError(RuntimeError):
    """Raised when a caller asked for a successful solve and did not get one."""

    def __init__(self, result: SolveResult, context: str = "") -> None:
        where = f"{context}: " if context else ""
        super().__init__(
            f"{where}solver {result.solver!r} returned status {result.status!r}"
            + (f" ({result.message})" if result.message else "")
        )
        self.result, self.context = result, context

    def __reduce__(self):  # rebuilt from its parts when it crosses a process boundary
        return type(self), (self.result, self.context)


class NoSolution(SolveError):
    """Raised when every solve of a run failed (each one counted, as ``on_failed_solve:
    count`` asks), so that nothing is left to report: a failed solve, not bad input.

    ``result`` is None; the message says what was left without a solution."""

    def __init__(self, message: str) -> None:
        RuntimeError.__init__(self, message)
        self.result, self.context = None, message

    def __reduce__(self):
        return type(self), (self.context,)
