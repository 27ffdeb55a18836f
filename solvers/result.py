"""The one result type every backend returns.

A solve never fails silently: ``status`` says what happened in the backend's own words,
``success`` says whether the numbers can be trusted, and the timings, iteration count,
primal residual and objective travel with the solution.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class SolveResult:
    """Outcome of one solve, uniform across Clarabel, OSQP, IPOPT, fatrop and SciPy.

    Attributes:
        x: primal solution (flat vector; problems unpack it into named quantities).
        status: the backend's status string, for example ``"optimal"`` or ``"Solve_Succeeded"``.
        success: True when the status is an accepted optimum.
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
