"""A declared nonlinear program, independent of any solver.

Problems that need CasADi (the dynamic CME trajectory optimisation, the CPG fit) declare
themselves as a :class:`NonlinearProgram`: decision variables, parameters, objective,
constraints, bounds and an initial guess. ``solvers.nlp.solve_nlp`` transcribes nothing;
it only hands the declaration to IPOPT or fatrop and returns a ``SolveResult``.

Transcription of an optimal-control problem (states, controls, dynamics) into this form
lives in ``solvers/`` as well, so a problem never knows how it will be discretised.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np


@dataclass
class NonlinearProgram:
    """min_x f(x, p)  s.t.  lbg <= g(x, p) <= ubg,  lbx <= x <= ubx.

    Attributes:
        x: decision variables (CasADi SX or MX column).
        f: scalar objective expression.
        g: constraint expression (column; may be empty).
        lbx, ubx, lbg, ubg: bounds as flat arrays.
        x0: initial guess.
        p: optional parameter symbol with its value ``p_value``.
        variable_names: optional block names for unpacking, ``{name: slice}``.
        hessian: optional Function (x, p, lam_f, lam_g) -> upper triangle of the Hessian of
            lam_f f + lam_g' g, for problems whose structure makes it cheap to assemble.
        jacobian: optional Function (x, p) -> (g, dg/dx), likewise (IPOPT's ``jac_g``).
        ocp_structure: True when variables are stage-wise and every constraint is a
            gap-closing condition x_{k+1} - F(x_k, u_k) (fatrop then exploits it).
    """

    x: ca.SX | ca.MX
    f: ca.SX | ca.MX
    g: ca.SX | ca.MX
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    x0: np.ndarray
    p: ca.SX | ca.MX | None = None
    p_value: np.ndarray | None = None
    variable_names: dict[str, slice] = field(default_factory=dict)
    ocp_structure: bool = False
    hessian: ca.Function | None = None
    jacobian: ca.Function | None = None

    def __post_init__(self) -> None:
        n, m = self.x.numel(), self.g.numel()
        for name, arr, size in (
            ("lbx", self.lbx, n),
            ("ubx", self.ubx, n),
            ("x0", self.x0, n),
            ("lbg", self.lbg, m),
            ("ubg", self.ubg, m),
        ):
            arr = np.broadcast_to(np.asarray(arr, dtype=float).ravel(), (size,)).copy()
            setattr(self, name, arr)

    def unpack(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Split a flat solution into the named blocks of ``variable_names``."""
        x = np.asarray(x).ravel()
        return {name: x[s] for name, s in self.variable_names.items()}
