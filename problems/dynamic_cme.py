"""Dynamic CMEs as an optimal-control problem over a whole movement (SPEC section 2).

States a(t) (activations), controls u(t) (excitations), both in [0, 1]; dynamics the
excitation-contraction ODE (eq. 3-1) with its branches blended smoothly by
w = (1 + tanh(b (u - a)))/2 so that gradients exist. The cost at every node is the static
CME cost at the desired posture and velocity: the normalized torque-tracking residual
(inverse-dynamics torque through the Hill model with FL, FV and passive force), the
metabolic term and, unless the level is "any", the stiffness term with the chosen K*.
Because a(t) must obey eq. 3-1, every activation is reachable: nothing is clipped.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ocp.muscle import activation_rate, integrate_activation
from problems.movement_cme import MovementCMEProblem
from problems.ocp import OptimalControlProblem
from problems.static_cme import StaticRows, metabolic_row_weights, weighted_rows

DEFAULT_SMOOTHING = 100.0  # b of the branch blend, 1/activation units


def dynamic_cme_ocp(
    problem: MovementCMEProblem,
    rows: list[StaticRows],
    activation_guess: np.ndarray,
    excitation_guess: np.ndarray,
    smoothing: float = DEFAULT_SMOOTHING,
    excitation_weight: float = 0.0,
) -> OptimalControlProblem:
    """Declare the OCP of ``problem`` from its frame rows and an initial guess.

    ``excitation_weight`` adds w^2 ||u - a||^2 per interval (0 by default: the excitation
    is then whatever eq. 3-1 needs to produce the optimal activations).
    """
    if not smoothing > 0:
        raise ValueError(f"smoothing: {smoothing!r}; allowed: a number > 0")
    n_m = problem.model.n_muscles
    a, u, h = ca.SX.sym("a", n_m), ca.SX.sym("u", n_m), ca.SX.sym("h")
    # The node cost ||M a - b||^2 + ||m * a||^2 is passed as its Gram form
    # a' G a - 2 h' a + c, so the Hessian blocks are data, not sums of products.
    metabolic = metabolic_row_weights(problem.params, problem.weights)
    parameters = []
    for r in rows:
        m_mat, b = weighted_rows(
            r, problem.weights, problem.max_static_torque, problem.stiffness_scale
        )
        gram = m_mat.T @ m_mat + np.diag(metabolic**2)
        parameters.append(np.concatenate([gram.ravel(), m_mat.T @ b, [b @ b]]))
    parameters = np.array(parameters)
    p = ca.SX.sym("p", parameters.shape[1])
    gram = ca.reshape(p[: n_m * n_m], n_m, n_m)
    linear = p[n_m * n_m : n_m * n_m + n_m]
    cost = ca.bilin(gram, a, a) - 2 * ca.dot(linear, a) + p[-1]
    node_cost = ca.Function("node_cost", [a, p], [cost])
    control_cost = None
    if excitation_weight > 0:
        regulariser = excitation_weight**2 * ca.sumsqr(u - a)
        control_cost = ca.Function("control_cost", [u, a], [regulariser])
    upper = np.ones(n_m)
    if problem.excluded_muscles:
        upper[problem.model.muscle_index(problem.excluded_muscles)] = 0.0
    return OptimalControlProblem(
        dynamics=ca.Function("ecc", [a, u], [activation_rate(u, a, smoothing)]),
        node_cost=node_cost,
        node_parameters=parameters,
        dt=problem.desired.frame_dt,
        x_bounds=(np.zeros(n_m), upper),
        u_bounds=(np.zeros(n_m), upper),
        x_guess=np.clip(activation_guess, 0, upper),
        u_guess=np.clip(excitation_guess[:-1], 0, upper),
        control_cost=control_cost,
        step=ca.Function("ecc_step", [a, u, h], [integrate_activation(a, u, h, smoothing)]),
    )
