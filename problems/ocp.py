"""A declared optimal-control problem, independent of its transcription (rockit's split).

States x, controls u, continuous dynamics xdot = f(x, u), a cost per node, bounds, and an
initial guess. Nothing here says how the problem is discretised or solved:
``solvers/transcription.py`` turns it into a ``NonlinearProgram`` (multiple shooting with
RK4 or with the model's own step, or trapezoidal collocation) and ``solvers/nlp.py``
solves that.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass
class OptimalControlProblem:
    """min sum_k node_cost(x_k, p_k) + control_cost(u_k, x_k)  s.t.  x' = f(x, u), bounds.

    Attributes:
        dynamics: CasADi Function (x, u) -> xdot.
        node_cost: CasADi Function (x, p) -> scalar, evaluated at every node k = 0..N with
            the numeric row ``node_parameters[k]``.
        node_parameters: (N + 1, n_p) numeric data per node.
        dt: node spacing (s); the horizon is N dt.
        x_bounds, u_bounds: (lo, hi) arrays of the state and control bounds.
        x_guess: (N + 1, n_x) initial guess of the states; u_guess: (N, n_u).
        control_cost: optional Function (u, x) -> scalar on every interval k = 0..N-1.
        step: optional Function (x, u, h) -> x(h), the model's own one-step integrator
            (for example an exponential-Euler step that matches a forward simulator).
    """

    dynamics: ca.Function
    node_cost: ca.Function
    node_parameters: np.ndarray
    dt: float
    x_bounds: tuple[np.ndarray, np.ndarray]
    u_bounds: tuple[np.ndarray, np.ndarray]
    x_guess: np.ndarray
    u_guess: np.ndarray
    control_cost: ca.Function | None = None
    step: ca.Function | None = None

    @property
    def n_intervals(self) -> int:
        return self.node_parameters.shape[0] - 1

    @property
    def n_states(self) -> int:
        return self.dynamics.size1_in(0)

    @property
    def n_controls(self) -> int:
        return self.dynamics.size1_in(1)
