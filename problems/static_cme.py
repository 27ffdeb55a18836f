"""The static computed-muscle-excitation problem (docs/spec.md, section 2), declared in CVXPY.

One posture's bounded least squares, 0 <= a <= 1, over three blocks of rows:

- torque rows   A a = T1, A_ij = -(dL_j/dq_i) Fmax_j FL_j FV_j, T1 = tau_inv - tau_pass;
- metabolic rows diag(Fmax) a = 0 (always on; it favours weak muscles);
- stiffness rows (optional, eq. 3-9, 3-10) sum_j (dA_ij/dq_i) a_j + dtau_pass_i/dq_i = -K*_i.

Each block is normalized by its maximum expected magnitude: torque row i by the DOF's
maximum static torque (a = 1, FL = FV = 1), stiffness row i by the reference K*_i of the
DOF (the 1 x K* value of Table 3-2), and the metabolic block by ||Fmax||. The blocks are
then weighted (``CMEWeights``). The problem is DPP-parametrized: it is compiled once and
re-solved per posture by assigning the parameter values (``StaticCMEProblem.set_rows``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from ocp.kinematics import KinematicsProvider
from ocp.muscle import force_length, force_passive, force_velocity
from ocp.parameters import MuscleParameters

STIFFNESS_FD_FRACTION = 0.01  # the seed's central-difference step: 1% of ROM


@dataclass(frozen=True)
class CMEWeights:
    """Block weights after normalization, close to a lexicographic order: torque first (so
    its error stays far below the seed's 0.15%), then stiffness, then metabolic cost. The
    values were chosen on grasp (docs/model.md): larger stiffness or metabolic weights
    traded torque error for them (p99 up to 24% at the thumb with stiffness = 0.1)."""

    torque: float = 1.0
    metabolic: float = 1e-4
    stiffness: float = 1e-3


@dataclass(frozen=True)
class StaticRows:
    """The numeric rows of one posture, in physical units (N m, N m/rad).

    ``stiffness_matrix``/``stiffness_target`` are None when no stiffness is requested.
    """

    torque_matrix: np.ndarray
    torque_target: np.ndarray
    passive_torque: np.ndarray
    stiffness_matrix: np.ndarray | None = None
    stiffness_target: np.ndarray | None = None
    passive_stiffness: np.ndarray | None = None


def torque_rows(
    params: MuscleParameters,
    lengths: np.ndarray,
    moment_arms: np.ndarray,
    qdot: np.ndarray,
    dofs: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """A (n_dofs_c, n_muscles) and tau_pass (n_dofs_c,) at one posture (docs/spec.md, section 2.3).

    ``moment_arms`` is (n_muscles, n_dofs) = dL/dq; ``dofs`` selects the rows (the cDOFs).
    """
    length_rate = moment_arms @ qdot
    gain = params.f_max * force_length(lengths, params.l_min, params.l_max)
    gain = gain * force_velocity(length_rate, params.l_rest)
    passive = params.f_pass * force_passive(lengths, params.l_pass, params.l_min, params.l_max)
    rows = moment_arms[:, dofs].T
    return -rows * gain, -rows @ passive


def static_rows(
    kinematics: KinematicsProvider,
    params: MuscleParameters,
    q: np.ndarray,
    qdot: np.ndarray,
    tau_inverse: np.ndarray,
    dofs: np.ndarray,
    range_of_motion: np.ndarray,
    k_star_target: np.ndarray | None = None,
) -> StaticRows:
    """Build the rows of one posture with exact kinematics at q and at q +- 1% ROM per cDOF.

    ``tau_inverse`` is the inverse-dynamics torque at ``dofs``. With ``k_star_target`` the
    stiffness rows use the seed's central differences of A and tau_pass (d tau_inv/dq = 0).
    """
    q = np.asarray(q, dtype=float)
    postures = [q]
    steps = STIFFNESS_FD_FRACTION * range_of_motion[dofs]
    if k_star_target is not None:
        for i, dof in enumerate(dofs):
            for sign in (1.0, -1.0):
                shifted = q.copy()
                shifted[dof] += sign * steps[i]
                postures.append(shifted)
    lengths, moment_arms = kinematics.evaluate(np.array(postures))
    a_mat, tau_pass = torque_rows(params, lengths[0], moment_arms[0], qdot, dofs)
    rows = StaticRows(a_mat, tau_inverse - tau_pass, tau_pass)
    if k_star_target is None:
        return rows
    n = len(dofs)
    s_mat = np.empty_like(a_mat)
    d_pass = np.empty(n)
    for i in range(n):
        a_plus, p_plus = torque_rows(params, lengths[1 + 2 * i], moment_arms[1 + 2 * i], qdot, dofs)
        a_minus, p_minus = torque_rows(
            params, lengths[2 + 2 * i], moment_arms[2 + 2 * i], qdot, dofs
        )
        s_mat[i] = (a_plus[i] - a_minus[i]) / (2 * steps[i])
        d_pass[i] = (p_plus[i] - p_minus[i]) / (2 * steps[i])
    return StaticRows(
        a_mat, tau_inverse - tau_pass, tau_pass, s_mat, -np.asarray(k_star_target) - d_pass, d_pass
    )


def max_static_torque(
    params: MuscleParameters, moment_arms: np.ndarray, dofs: np.ndarray
) -> np.ndarray:
    """Maximum static torque per DOF: the larger of the flexing and extending sums of
    |dL/dq| Fmax (a = 1, FL = FV = 1), from moment arms (n_muscles, n_dofs) at one posture."""
    rows = -moment_arms[:, dofs].T * params.f_max
    return np.maximum(np.clip(rows, 0, None).sum(axis=1), np.clip(-rows, 0, None).sum(axis=1))


def metabolic_row_weights(params: MuscleParameters, weights: CMEWeights) -> np.ndarray:
    """Diagonal of the metabolic rows diag(Fmax) a = 0, normalized by ||Fmax|| and weighted."""
    return metabolic_diagonal(params.f_max, weights)


def metabolic_diagonal(f_max: np.ndarray, weights: CMEWeights) -> np.ndarray:
    """``metabolic_row_weights`` from the array of maximum forces (N)."""
    f_max = np.asarray(f_max, dtype=float)
    return weights.metabolic * f_max / np.linalg.norm(f_max)


def weighted_rows(
    rows: StaticRows,
    weights: CMEWeights,
    torque_scale: np.ndarray,
    stiffness_scale: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The torque rows (and, with ``stiffness_scale``, the stiffness rows) normalized and
    weighted, stacked as one least-squares system M a ~ b."""
    scale = weights.torque / np.asarray(torque_scale, dtype=float)
    matrix, target = [rows.torque_matrix * scale[:, None]], [rows.torque_target * scale]
    if stiffness_scale is not None:
        if rows.stiffness_matrix is None:
            raise ValueError("rows: stiffness rows were asked for but none were built")
        k_scale = weights.stiffness / np.asarray(stiffness_scale, dtype=float)
        matrix.append(rows.stiffness_matrix * k_scale[:, None])
        target.append(rows.stiffness_target * k_scale)
    return np.vstack(matrix), np.concatenate(target)


TORQUE_TRACKING = ("least_squares", "equality")


class StaticCMEProblem:
    """The DPP-parametrized CVXPY problem for one posture; re-solved with new rows.

    Args:
        params: muscle parameters (Fmax for the metabolic rows).
        torque_scale: per-row normalization of the torque block (max static torque, N m).
        stiffness_scale: per-row normalization of the stiffness block (reference K*,
            N m/rad), or None for a problem without stiffness rows (the level "any").
        weights: block weights.
        torque_tracking: ``"least_squares"`` (the seed's: torque rows are a cost, so an
            unreachable torque gives the nearest one) or ``"equality"`` (OpenSim Static
            Optimization's: A a = T1 is a hard constraint, so an unreachable torque makes
            the QP infeasible and the solve fails with that status).
    """

    def __init__(
        self,
        params: MuscleParameters,
        torque_scale: np.ndarray,
        stiffness_scale: np.ndarray | None = None,
        weights: CMEWeights = CMEWeights(),
        torque_tracking: str = "least_squares",
    ) -> None:
        if torque_tracking not in TORQUE_TRACKING:
            raise ValueError(
                f"torque_tracking: unknown {torque_tracking!r}; allowed: "
                f"{', '.join(TORQUE_TRACKING)}"
            )
        n_muscles, n_rows = len(params.f_max), len(torque_scale)
        self.params, self.weights = params, weights
        self.torque_tracking = torque_tracking
        self.torque_scale = np.asarray(torque_scale, dtype=float)
        self.stiffness_scale = None if stiffness_scale is None else np.asarray(stiffness_scale)
        self.activation = cp.Variable(n_muscles, name="activation")
        self.torque_matrix = cp.Parameter((n_rows, n_muscles), name="torque_matrix")
        self.torque_target = cp.Parameter(n_rows, name="torque_target")
        metabolic = metabolic_row_weights(params, weights)
        torque_residual = self.torque_matrix @ self.activation - self.torque_target
        cost = cp.sum_squares(cp.multiply(metabolic, self.activation))
        if torque_tracking == "least_squares":
            cost = cost + cp.sum_squares(torque_residual)
        if self.stiffness_scale is not None:
            self.stiffness_matrix = cp.Parameter((n_rows, n_muscles), name="stiffness_matrix")
            self.stiffness_target = cp.Parameter(n_rows, name="stiffness_target")
            cost = cost + cp.sum_squares(
                self.stiffness_matrix @ self.activation - self.stiffness_target
            )
        self.max_activation = cp.Parameter(n_muscles, name="max_activation", nonneg=True)
        self.max_activation.value = np.ones(n_muscles)
        constraints = [self.activation >= 0, self.activation <= self.max_activation]
        if torque_tracking == "equality":
            constraints.append(torque_residual == 0)
        self.problem = cp.Problem(cp.Minimize(cost), constraints)
        assert self.problem.is_dpp()

    @property
    def with_stiffness(self) -> bool:
        return self.stiffness_scale is not None

    def exclude_muscles(self, excluded: np.ndarray) -> None:
        """Knock muscles out (boolean mask or indices): their activation is bounded to 0."""
        upper = np.ones(self.activation.size)
        upper[excluded] = 0.0
        self.max_activation.value = upper

    def set_rows(self, rows: StaticRows) -> None:
        """Assign one posture's rows (normalized and weighted) to the parameters."""
        matrix, target = weighted_rows(rows, self.weights, self.torque_scale, self.stiffness_scale)
        n = len(self.torque_scale)
        self.torque_matrix.value, self.torque_target.value = matrix[:n], target[:n]
        if self.with_stiffness:
            self.stiffness_matrix.value, self.stiffness_target.value = matrix[n:], target[n:]
