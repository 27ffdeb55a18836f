"""Dynamic CMEs as an optimal-control problem over a whole movement (docs/spec.md, section 2.8).

States a(t) (activations), controls u(t) (excitations), both in [0, 1]; dynamics the
excitation-contraction ODE (eq. 3-1) with its branches blended smoothly by
w = (1 + tanh(b (u - a)))/2 so that gradients exist. The cost at every node is the static
CME cost at the desired posture and velocity: the normalized torque-tracking residual
(inverse-dynamics torque through the Hill model with FL, FV and passive force), the
metabolic term and, unless the level is "any", the stiffness term with the chosen K*.
Because a(t) must obey eq. 3-1, every activation is reachable: nothing is clipped.

Two declarations of it: ``dynamic_cme_ocp`` (the shooting form above, an
``OptimalControlProblem``) and ``reachable_cme_problem`` (the default: u eliminated, the
exact ECC step, optionally the linearised drift cost of :class:`DriftModel`); see
docs/dynamic_cmes.md for the comparison.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ocp.dynamics import mass_matrix
from ocp.muscle import activation_rate, integrate_activation
from problems.movement_cme import MovementCMEProblem
from problems.ocp import OptimalControlProblem
from problems.static_cme import StaticCMECost, StaticRows

DEFAULT_SMOOTHING = 100.0  # b of the branch blend, 1/activation units
DEFAULT_DRIFT_WEIGHT = 1.0  # measured on 7 movements at 1 x K*, docs/dynamic_cmes.md
DEFAULT_PRIOR_WEIGHT = 0.01  # measured on the 17 movements at "any" and 1 x K*, same file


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
    cost = problem.cost
    parameters = []
    for r in rows:
        gram, linear, constant = cost.gram(r)
        parameters.append(np.concatenate([gram.ravel(), linear, [constant]]))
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


@dataclass(frozen=True)
class DriftModel:
    """Linearised open-loop drift of the cDOFs about the desired trajectory.

    The forward check integrates any torque error; this is its first-order model per frame
    k (docs/spec.md, section 2.9), with the other DOFs following the desired motion:
    (M_cc + dt D) dv_{k+1} = M_cc dv_k + dt dtau_k and dq_{k+1} = dq_k + dt dv_{k+1}, where
    dtau_k = A_k a_k - T1_k + (S_k a_k + dtau_pass/dq) * dq_k is the torque error through
    the Hill model (eq. 3-2 to 3-5) and its stiffness rows (eq. 3-9, -K = S a + dtau_pass/dq).

    Attributes (T frames, c cDOFs, m muscles): torque_matrix (T, c, m) = A, torque_target
    (T, c) = T1, stiffness_matrix (T, c, m) = S, passive_stiffness (T, c), velocity_gain
    (T, c, c) = (M + dt D)^-1 M, torque_gain (T, c, c) = dt (M + dt D)^-1, and
    range_of_motion (c,), the scale of the cost weight^2 ||dq / ROM||^2.
    """

    torque_matrix: np.ndarray
    torque_target: np.ndarray
    stiffness_matrix: np.ndarray
    passive_stiffness: np.ndarray
    velocity_gain: np.ndarray
    torque_gain: np.ndarray
    range_of_motion: np.ndarray
    weight: float


@dataclass(frozen=True)
class ReachableCMEProblem:
    """Dynamic CMEs with the activations as the only free trajectory (controls eliminated).

    Eq. 3-1 integrated exactly as the forward simulator does (exponential Euler, hard
    branches, ``substeps`` steps per frame with u held) is increasing in u, so u in [0, 1]
    over frame k is the same as a_{k+1} in [F(a_k, 0), F(a_k, 1)]; the excitation follows
    from the two activations by inverting the step. The problem is

        min sum_k ||M_k a_k - b_k||^2 + ||m * a_k||^2 (+ drift weight^2 ||dq_k / ROM||^2)
        s.t. F(a_k, 0) <= a_{k+1} <= F(a_k, 1),  0 <= a_k <= upper,

    with the static CME rows (torque, stiffness; eq. 3-9, 3-10) in M_k, b_k and the
    metabolic weights m of ``cost`` (``StaticCMECost.least_squares``, ``casadi_cost``), and
    the optional :class:`DriftModel`. No smoothing is needed: F(., 0) and
    F(., 1) each use one branch of eq. 3-1. ``prior_weight`` w adds w^2 ||a_k - g_k||^2 with
    g the activation guess (the seed's per-frame solution): where the cost is flat in a
    muscle direction this picks the optimum nearest the per-frame one.
    """

    residual_matrices: np.ndarray  # (T, n_rows, n_muscles)
    residual_targets: np.ndarray  # (T, n_rows)
    cost: StaticCMECost  # the static CME cost of every frame
    upper: np.ndarray  # (n_muscles,) 0 for excluded muscles, else 1
    frame_dt: float
    substeps: int
    activation_guess: np.ndarray  # (T, n_muscles)
    step: ca.Function  # (a, u, h) -> a(h), one exact exponential-Euler step
    drift: DriftModel | None = None
    prior_weight: float = 0.0  # w of w^2 ||a_k - activation_guess_k||^2 per frame

    @property
    def n_frames(self) -> int:
        return self.residual_matrices.shape[0]

    @property
    def n_muscles(self) -> int:
        return self.residual_matrices.shape[2]


def reachable_cme_problem(
    problem: MovementCMEProblem,
    rows: list[StaticRows],
    activation_guess: np.ndarray,
    drift_weight: float = DEFAULT_DRIFT_WEIGHT,
    prior_weight: float = DEFAULT_PRIOR_WEIGHT,
    drift_at_any: bool = False,
) -> ReachableCMEProblem:
    """Declare ``problem`` with eliminated excitations.

    ``drift_weight`` > 0 adds the drift cost of :class:`DriftModel` (0: the static CME cost
    at every frame only). At stiffness "any" the drift cost is left out unless
    ``drift_at_any``: without the stiffness rows nothing keeps the linearised open-loop
    drift bounded (at the seed's solution it predicts drifts of thousands of ROMs on
    thumb_opposition, while the forward simulation drifts 1.5% of ROM), and with it the OCP
    took 5,485 IPOPT iterations over the 17 movements at "any" against 488 without
    (docs/dynamic_cmes.md). ``prior_weight``: see :class:`ReachableCMEProblem`.
    """
    for name, value in (("drift_weight", drift_weight), ("prior_weight", prior_weight)):
        if not (np.isfinite(value) and value >= 0):
            raise ValueError(f"{name}: {value!r}; allowed: a number >= 0")
    model = problem.model
    n_m = model.n_muscles
    cost = problem.cost
    pairs = [cost.least_squares(r) for r in rows]
    upper = np.ones(n_m)
    if problem.excluded_muscles:
        upper[model.muscle_index(problem.excluded_muscles)] = 0.0
    timestep = float(model.mj_model.opt.timestep)
    substeps = int(round(problem.desired.frame_dt / timestep))
    a, u, h = ca.SX.sym("a", n_m), ca.SX.sym("u", n_m), ca.SX.sym("h")
    drift = None
    if drift_weight > 0 and (problem.stiffness is not None or drift_at_any):
        drift = _drift_model(problem, rows, drift_weight)
    return ReachableCMEProblem(
        residual_matrices=np.array([m for m, _ in pairs]),
        residual_targets=np.array([b for _, b in pairs]),
        cost=cost,
        upper=upper,
        frame_dt=problem.desired.frame_dt,
        substeps=max(substeps, 1),
        activation_guess=np.clip(activation_guess, 0.0, upper),
        step=ca.Function("ecc_exact_step", [a, u, h], [integrate_activation(a, u, h)]),
        drift=drift,
        prior_weight=float(prior_weight),
    )


def _drift_model(problem: MovementCMEProblem, rows: list[StaticRows], weight: float) -> DriftModel:
    """Per-frame mass matrices of the cDOFs at the desired posture, with MuJoCo's damping."""
    model = problem.model
    c = model.controlled_index
    dt = problem.desired.frame_dt
    damping = np.diag(model.mj_model.dof_damping[c])
    velocity_gain, torque_gain = [], []
    for mass in mass_matrix(model, problem.desired.q, c):
        implicit = np.linalg.inv(mass + dt * damping)
        velocity_gain.append(implicit @ mass)
        torque_gain.append(dt * implicit)
    return DriftModel(
        torque_matrix=np.array([r.torque_matrix for r in rows]),
        torque_target=np.array([r.torque_target for r in rows]),
        stiffness_matrix=np.array([r.stiffness_matrix for r in rows]),
        passive_stiffness=np.array([r.passive_stiffness for r in rows]),
        velocity_gain=np.array(velocity_gain),
        torque_gain=np.array(torque_gain),
        range_of_motion=model.range_of_motion[c],
        weight=float(weight),
    )
