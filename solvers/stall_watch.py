"""An IPOPT iteration callback that stops a solve whose objective has settled while IPOPT
keeps iterating.

The stall it catches (wrist_ps at 0-2 x K*, docs/dynamic_cmes.md): the constraints are met
and the objective moves only in its 7th-8th digit, but the dual infeasibility stays
at 0.3-0.4, so IPOPT takes steps of 1e-7 until its iteration cap. The watch asks for a
stop when, over the last ``window`` iterations, the objective moved by at most
``rtol * max(1, |f|)`` and the constraint violation stayed below ``feasibility``. A
converging solve settles its objective only in its last few iterations, far fewer than
``window``; the caller reports a stopped solve as ``"Stalled"`` and never as converged.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

STALLED_STATUS = "Stalled"


class StallWatch(ca.Callback):
    """``iteration_callback`` for ``casadi.nlpsol``; ``stopped`` says whether it fired."""

    def __init__(
        self,
        n_x: int,
        lbg: np.ndarray,
        ubg: np.ndarray,
        n_p: int,
        window: int = 50,
        rtol: float = 1e-6,
        feasibility: float = 1e-6,
    ) -> None:
        ca.Callback.__init__(self)
        self.n_x, self.n_p = n_x, n_p
        self.lbg, self.ubg = np.asarray(lbg, dtype=float), np.asarray(ubg, dtype=float)
        self.window, self.rtol, self.feasibility = window, rtol, feasibility
        self.objective: list[float] = []
        self.violation: list[float] = []
        self.stopped = False
        self.construct("stall_watch", {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        sizes = {"f": 1, "x": self.n_x, "lam_x": self.n_x, "g": len(self.lbg)}
        sizes |= {"lam_g": len(self.lbg), "p": self.n_p, "lam_p": self.n_p}
        return ca.Sparsity.dense(sizes[ca.nlpsol_out(i)], 1)

    def eval(self, arg: list) -> list:
        f = float(arg[1])
        g = np.asarray(arg[2]).ravel()
        violation = np.maximum(0.0, np.maximum(self.lbg - g, g - self.ubg))
        self.objective.append(f)
        self.violation.append(float(violation.max()) if violation.size else 0.0)
        self.stopped = self.settled()
        return [1 if self.stopped else 0]

    def settled(self) -> bool:
        """True when the last ``window`` iterations were feasible with a settled objective."""
        if len(self.objective) < self.window:
            return False
        recent = np.array(self.objective[-self.window :])
        spread = recent.max() - recent.min()
        feasible = max(self.violation[-self.window :]) <= self.feasibility
        return bool(feasible and spread <= self.rtol * max(1.0, abs(recent[-1])))
