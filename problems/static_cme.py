"""The static computed-muscle-excitation problem (docs/spec.md 2.3-2.5; eq. 3-7, 3-9, 3-10).

One posture's bounded least squares, 0 <= a <= 1, over three blocks of rows:

- torque rows   A a = T1, A_ij = -(dL_j/dq_i) Fmax_j FL_j FV_j, T1 = tau_inv - tau_pass;
- metabolic rows diag(Fmax) a = 0 (always on; it favours weak muscles);
- stiffness rows (optional, eq. 3-9, 3-10) sum_j (dA_ij/dq_i) a_j + dtau_pass_i/dq_i = -K*_i.

Each block is normalized by its maximum expected magnitude: torque row i by the DOF's
maximum static torque (a = 1, FL = FV = 1), stiffness row i by the reference K*_i of the
DOF (the 1 x K* value of Table 3-2), and the metabolic block by ||Fmax||. The blocks are
then weighted (``CMEWeights``).

The cost is declared once, in ``StaticCMECost``; every backend is built from it: the CVXPY
problem here (``StaticCMEProblem``, DPP-parametrized: compiled once, re-solved per posture
by ``set_rows``), the stacked (C, d) and the (U, t, w) of the batch path
(``solvers.batch_qp``, ``solvers.box_lsq_native``) and the CasADi node cost of the dynamic
CMEs (``problems.dynamic_cme``, ``solvers.reachable``). The rows of one or many postures
are one type, ``StaticRows``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field, fields, replace

import cvxpy as cp
import numpy as np

from ocp.dynamics import inverse_dynamics
from ocp.kinematics import ExactKinematics, KinematicsProvider
from ocp.model import MusculoskeletalModel
from ocp.muscle import force_length, force_passive, force_velocity
from ocp.parameters import MuscleParameters, k_star, load_muscle_parameters

__all__ = [
    "STIFFNESS_FD_FRACTION",
    "TORQUE_TRACKING",
    "CMEWeights",
    "StaticCMECost",
    "StaticCMEProblem",
    "StaticRows",
    "central_difference_rows",
    "max_static_torque",
    "static_rows",
    "torque_rows",
]

STIFFNESS_FD_FRACTION = 0.01  # the seed's central-difference step: 1% of ROM


@dataclass(frozen=True)
class CMEWeights:
    """Block weights of the static CME cost after normalization (docs/spec.md section 2.4).

    Close to a lexicographic order: torque first (so its error stays far below the seed's
    0.15%), then stiffness, then metabolic cost. The values were chosen on grasp
    (docs/model.md): larger stiffness or metabolic weights traded torque error for them
    (p99 up to 24% at the thumb with stiffness = 0.1). Each field's ``metadata`` gives its
    allowed range (``gt``/``ge``), from which the experiments' config model is generated.

    Raises
    ------
    ValueError : a weight is not finite or outside its range.
    """

    torque: float = field(default=1.0, metadata={"gt": 0.0})
    metabolic: float = field(default=1e-4, metadata={"ge": 0.0})
    stiffness: float = field(default=1e-3, metadata={"ge": 0.0})

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            low_ok = value > f.metadata["gt"] if "gt" in f.metadata else value >= f.metadata["ge"]
            if not (math.isfinite(value) and low_ok):
                bound = f"> {f.metadata['gt']}" if "gt" in f.metadata else f">= {f.metadata['ge']}"
                raise ValueError(f"weights.{f.name}: {value!r}; allowed: a finite number {bound}")

    def scaled(self, alpha: float) -> CMEWeights:
        """Every weight times ``alpha`` (the minimizer is unchanged, the objective x alpha^2)."""
        return CMEWeights(**{f.name: alpha * getattr(self, f.name) for f in fields(self)})


@dataclass(frozen=True)
class StaticRows:
    """The numeric rows of one posture or of a batch of N postures, in physical units.

    Shapes: matrices (n_c, n_muscles) or (N, n_c, n_muscles), vectors (n_c,) or (N, n_c).

    Attributes
    ----------
    torque_matrix : A (N m per unit activation).
    torque_target : T1 = tau_inverse - tau_pass (N m).
    passive_torque : tau_pass (N m).
    stiffness_matrix : dA_i/dq_i (N m/rad), or None when not built.
    passive_stiffness : dtau_pass_i/dq_i (N m/rad), or None.
    k_target : the desired stiffness K* (n_c,) or (N, n_c) of ``stiffness_target()``, or None.
    moment_arms : dL/dq at the cDOFs (n_muscles, n_c) or (N, n_muscles, n_c), or None.
    """

    torque_matrix: np.ndarray
    torque_target: np.ndarray
    passive_torque: np.ndarray
    stiffness_matrix: np.ndarray | None = None
    passive_stiffness: np.ndarray | None = None
    k_target: np.ndarray | None = None
    moment_arms: np.ndarray | None = None

    @property
    def batched(self) -> bool:
        """True for a batch (a leading posture axis)."""
        return np.ndim(self.torque_matrix) == 3

    def __len__(self) -> int:
        if not self.batched:
            raise TypeError("StaticRows: a single posture has no length")
        return len(self.torque_matrix)

    def take(self, index: np.ndarray | int) -> StaticRows:
        """The rows of the postures ``index`` (an int gives one posture without the axis).

        A ``k_target`` without the posture axis is shared by all postures and kept as is.
        """
        if not self.batched:
            raise TypeError("StaticRows.take: the rows are of a single posture")
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            shared = f.name == "k_target" and value is not None and np.ndim(value) == 1
            out[f.name] = value if value is None or shared else value[index]
        return StaticRows(**out)

    def __getitem__(self, index: np.ndarray | int) -> StaticRows:
        return self.take(index)

    def __iter__(self) -> Iterator[StaticRows]:
        return (self.take(k) for k in range(len(self)))

    def at_stiffness(self, k_target: np.ndarray | None) -> StaticRows:
        """The same rows with the desired stiffness ``k_target`` (N m/rad per cDOF)."""
        return replace(self, k_target=None if k_target is None else np.asarray(k_target))

    def stiffness_target(self, k_target: np.ndarray | None = None) -> np.ndarray:
        """-K* - dtau_pass/dq (eq. 3-10), for ``k_target`` or else the rows' own K*.

        Raises
        ------
        ValueError : no stiffness rows were built, or no K* is given.
        """
        k = self.k_target if k_target is None else k_target
        if self.passive_stiffness is None:
            raise ValueError("rows: stiffness rows were asked for but none were built")
        if k is None:
            raise ValueError("k_target: the desired stiffness is needed for stiffness rows")
        k = np.asarray(k)
        if self.batched and k.ndim == 1:
            k = k[None, :]
        return -k - self.passive_stiffness

    def measured_stiffness(self, activation: np.ndarray) -> np.ndarray:
        """K_i = -dtau_i/dq_i = -(S a + dtau_pass/dq) (eq. 3-9) at the activations
        ((n_muscles,) or (N, n_muscles)) -> (n_c,) or (N, n_c)."""
        s = np.einsum("...im,...m->...i", self.stiffness_matrix, activation)
        return -(s + self.passive_stiffness)


def torque_rows(
    params: MuscleParameters,
    lengths: np.ndarray,
    moment_arms: np.ndarray,
    qdot: np.ndarray,
    dofs: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """A (n_dofs_c, n_muscles) and tau_pass (n_dofs_c,) at one posture (eq. 3-2 to 3-6).

    ``moment_arms`` is (n_muscles, n_dofs) = dL/dq; ``dofs`` selects the rows (the cDOFs).
    """
    length_rate = moment_arms @ qdot
    gain = params.f_max * force_length(lengths, params.l_min, params.l_max)
    gain = gain * force_velocity(length_rate, params.l_rest)
    passive = params.f_pass * force_passive(lengths, params.l_pass, params.l_min, params.l_max)
    rows = moment_arms[:, dofs].T
    return -rows * gain, -rows @ passive


def _check_finite(name: str, x: np.ndarray) -> None:
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name}: contains NaN or inf")


def _static_torque(params, lengths, m, length_rate=None):
    """A (N, n_c, n_m) and tau_pass (N, n_c) from lengths (N, n_m) and arms m (N, n_m, n_c)."""
    fl = force_length(lengths, params.l_min, params.l_max)
    fp = force_passive(lengths, params.l_pass, params.l_min, params.l_max)
    gain = params.f_max * fl
    if length_rate is not None:
        gain = gain * force_velocity(length_rate, params.l_rest)
    a_mat = -np.transpose(m, (0, 2, 1)) * gain[:, None, :]
    return a_mat, -np.einsum("nmi,nm->ni", m, params.f_pass * fp)


def central_difference_rows(
    kinematics: KinematicsProvider,
    params: MuscleParameters,
    q: np.ndarray,
    tau_inverse: np.ndarray,
    dofs: np.ndarray,
    range_of_motion: np.ndarray,
    fraction: float = STIFFNESS_FD_FRACTION,
    qdot: np.ndarray | None = None,
    stiffness: bool = True,
) -> StaticRows:
    """The seed's rows of a batch of postures: stiffness by central differences.

    Parameters
    ----------
    q : (N, n_dofs) postures; ``qdot`` (N, n_dofs) velocities (None: at rest, FV = 1).
    tau_inverse : (N, n_c) inverse-dynamics torque at ``dofs``.
    fraction : dq_i = fraction x ROM_i (d tau_inv/dq = 0), the seed's 1%.
    stiffness : False builds the torque rows only.

    Returns
    -------
    StaticRows of N postures (with ``moment_arms`` at the cDOFs).

    Raises
    ------
    ValueError : NaN or inf in ``q`` or ``tau_inverse``.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    _check_finite("q", q)
    _check_finite("tau_inverse", tau_inverse)
    dofs = np.asarray(dofs)
    n, n_c = q.shape[0], len(dofs)
    n_shift = 1 + 2 * n_c if stiffness else 1
    steps = fraction * np.asarray(range_of_motion)[dofs]
    shifted = np.repeat(q[:, None, :], n_shift, axis=1)
    if stiffness:
        for i, dof in enumerate(dofs):
            shifted[:, 1 + 2 * i, dof] += steps[i]
            shifted[:, 2 + 2 * i, dof] -= steps[i]
    lengths, moments = kinematics.evaluate(shifted.reshape(-1, q.shape[1]))
    lengths = lengths.reshape(n, n_shift, lengths.shape[-1])  # N = 0 has no -1 to infer
    moments = moments.reshape(n, n_shift, moments.shape[1], moments.shape[2])

    def rate(k: int):
        return None if qdot is None else np.einsum("nmd,nd->nm", moments[:, k], qdot)

    a_mat, tau_pass = _static_torque(params, lengths[:, 0], moments[:, 0][:, :, dofs], rate(0))
    arms = moments[:, 0][:, :, dofs]
    if not stiffness:
        return StaticRows(a_mat, tau_inverse - tau_pass, tau_pass, moment_arms=arms)
    s_mat = np.empty_like(a_mat)
    dpass = np.empty((n, n_c))
    for i in range(n_c):
        p, m = 1 + 2 * i, 2 + 2 * i
        a_p, p_p = _static_torque(params, lengths[:, p], moments[:, p][:, :, dofs], rate(p))
        a_m, p_m = _static_torque(params, lengths[:, m], moments[:, m][:, :, dofs], rate(m))
        s_mat[:, i] = (a_p[:, i] - a_m[:, i]) / (2 * steps[i])
        dpass[:, i] = (p_p[:, i] - p_m[:, i]) / (2 * steps[i])
    return StaticRows(a_mat, tau_inverse - tau_pass, tau_pass, s_mat, dpass, moment_arms=arms)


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
    """The rows of one posture (``central_difference_rows`` of a batch of one).

    Exact kinematics at q and, with ``k_star_target`` (the desired stiffness, N m/rad per
    cDOF), at q +- 1% ROM per cDOF for the stiffness rows. ``tau_inverse`` is the
    inverse-dynamics torque at ``dofs``; FV is evaluated at ``qdot``.
    """
    q = np.asarray(q, dtype=float)
    rows = central_difference_rows(
        kinematics,
        params,
        q[None],
        np.asarray(tau_inverse, dtype=float)[None],
        dofs,
        range_of_motion,
        qdot=np.asarray(qdot, dtype=float)[None],
        stiffness=k_star_target is not None,
    )
    return rows.take(0).at_stiffness(k_star_target)


def max_static_torque(
    params: MuscleParameters, moment_arms: np.ndarray, dofs: np.ndarray
) -> np.ndarray:
    """Maximum static torque per DOF: the larger of the flexing and extending sums of
    |dL/dq| Fmax (a = 1, FL = FV = 1), from moment arms (n_muscles, n_dofs) at one posture."""
    rows = -moment_arms[:, dofs].T * params.f_max
    return np.maximum(np.clip(rows, 0, None).sum(axis=1), np.clip(-rows, 0, None).sum(axis=1))


@dataclass(frozen=True)
class StaticCMECost:
    """The static CME cost, declared once (eq. 3-7, 3-10; docs/spec.md sections 2.3-2.5):

        J(a) = ||W_t (A a - T1)||^2 + ||w_m * a||^2 + ||W_k (S a + dtau_pass/dq + K*)||^2

    with W_t = diag(weights.torque / torque_scale), w_m = weights.metabolic Fmax/||Fmax||
    and W_k = diag(weights.stiffness / stiffness_scale) (no stiffness block when
    ``stiffness_scale`` is None, the level "any"). Every backend's data is made here.

    Attributes
    ----------
    f_max : (n_muscles,) maximum isometric forces (N).
    torque_scale : (n_c,) normalization of the torque rows (max static torque, N m).
    stiffness_scale : (n_c,) normalization of the stiffness rows (reference K*, N m/rad),
        or None.
    weights : the block weights.
    """

    f_max: np.ndarray
    torque_scale: np.ndarray
    stiffness_scale: np.ndarray | None = None
    weights: CMEWeights = CMEWeights()

    @classmethod
    def declare(
        cls,
        params: MuscleParameters,
        torque_scale: np.ndarray,
        stiffness_scale: np.ndarray | None = None,
        weights: CMEWeights = CMEWeights(),
    ) -> StaticCMECost:
        """The cost of ``params``' muscles (arrays converted to float)."""
        return cls(
            np.asarray(params.f_max, dtype=float),
            np.asarray(torque_scale, dtype=float),
            None if stiffness_scale is None else np.asarray(stiffness_scale),
            weights,
        )

    @property
    def with_stiffness(self) -> bool:
        """True when the stiffness block is part of the cost."""
        return self.stiffness_scale is not None

    def without_stiffness(self) -> StaticCMECost:
        """The same cost without the stiffness block (the level "any")."""
        return replace(self, stiffness_scale=None)

    def scaled(self, alpha: float) -> StaticCMECost:
        """Every block weight times ``alpha``: the same minimizer, J x alpha^2."""
        return replace(self, weights=self.weights.scaled(alpha))

    def conditioning_scale(self) -> float:
        """alpha that brings the optimal J to O(1) for generic solvers (a power of ten).

        At the default weights the optimal J is ~1e-13 without stiffness rows (the
        metabolic term alone, ~weights.metabolic^2) and ~1e-7..1e-5 with them
        (~weights.stiffness^2), below the absolute tolerances of Clarabel and OSQP; alpha =
        1e2 / weights.metabolic and 1e1 / weights.stiffness (1e6 and 1e4 at the defaults)
        were measured to bring it to ~0.1..1e3 (docs/static_postures.md).
        """
        w = self.weights
        target, weight = (1e1, w.stiffness) if self.with_stiffness else (1e2, w.metabolic)
        if weight <= 0:
            return 1.0
        return 10.0 ** round(math.log10(target / weight))

    def torque_row_weights(self) -> np.ndarray:
        """diag(W_t) = weights.torque / torque_scale (n_c,)."""
        return self.weights.torque / self.torque_scale

    def stiffness_row_weights(self) -> np.ndarray:
        """diag(W_k) = weights.stiffness / stiffness_scale (n_c,)."""
        if self.stiffness_scale is None:
            raise ValueError("stiffness_scale: the cost has no stiffness block")
        return self.weights.stiffness / np.asarray(self.stiffness_scale)

    def metabolic_diagonal(self) -> np.ndarray:
        """w_m = weights.metabolic Fmax / ||Fmax|| (n_muscles,)."""
        return self.weights.metabolic * self.f_max / np.linalg.norm(self.f_max)

    def torque_block(self, rows: StaticRows) -> tuple[np.ndarray, np.ndarray]:
        """(W_t A, W_t T1), with the rows' leading axes."""
        scale = self.torque_row_weights()
        return rows.torque_matrix * scale[:, None], rows.torque_target * scale

    def stiffness_block(self, rows: StaticRows) -> tuple[np.ndarray, np.ndarray] | None:
        """(W_k S, W_k (-K* - dtau_pass/dq)) at the rows' K*, or None without the block."""
        if self.stiffness_scale is None:
            return None
        if rows.stiffness_matrix is None:
            raise ValueError("rows: stiffness rows were asked for but none were built")
        k_scale = self.stiffness_row_weights()
        return rows.stiffness_matrix * k_scale[:, None], rows.stiffness_target() * k_scale

    def least_squares(self, rows: StaticRows) -> tuple[np.ndarray, np.ndarray]:
        """M, b: the torque block and (with stiffness) the stiffness block stacked, so that
        J(a) = ||M a - b||^2 + ||w_m * a||^2."""
        matrix, target = self.torque_block(rows)
        k_block = self.stiffness_block(rows)
        if k_block is None:
            return matrix, target
        return (
            np.concatenate([matrix, k_block[0]], axis=-2),
            np.concatenate([target, k_block[1]], axis=-1),
        )

    def stacked(self, rows: StaticRows) -> tuple[np.ndarray, np.ndarray]:
        """C, d with J(a) = ||C a - d||^2: torque rows, metabolic rows diag(w_m), stiffness
        rows; (m, n) and (m,), or (N, m, n) and (N, m) for a batch.

        Raises
        ------
        ValueError : NaN or inf in C or d.
        """
        t_mat, t_tgt = self.torque_block(rows)
        n = t_mat.shape[-1]
        lead = t_mat.shape[:-2]
        blocks = [t_mat, np.broadcast_to(np.diag(self.metabolic_diagonal()), (*lead, n, n))]
        targets = [t_tgt, np.zeros((*lead, n))]
        k_block = self.stiffness_block(rows)
        if k_block is not None:
            blocks.append(k_block[0])
            targets.append(k_block[1])
        matrix = np.concatenate(blocks, axis=-2)
        target = np.concatenate(targets, axis=-1)
        _check_finite("matrix", matrix)
        _check_finite("target", target)
        return matrix, target

    def gram(self, rows: StaticRows) -> tuple[np.ndarray, np.ndarray, float]:
        """(G, h, c) of one posture with J(a) = a' G a - 2 h' a + c (the Hessian is 2 G)."""
        matrix, target = self.least_squares(rows)
        gram = matrix.T @ matrix + np.diag(self.metabolic_diagonal() ** 2)
        return gram, matrix.T @ target, float(target @ target)

    def objective(self, activation: np.ndarray, rows: StaticRows) -> np.ndarray | float:
        """J(a) at activations (n_muscles,) or (N, n_muscles) for one or N postures."""
        matrix, target = self.least_squares(rows)
        residual = np.einsum("...im,...m->...i", matrix, activation) - target
        metabolic = self.metabolic_diagonal() * activation
        value = (residual**2).sum(axis=-1) + (metabolic**2).sum(axis=-1)
        return value if np.ndim(value) else float(value)

    def casadi_cost(self, activation, residual):
        """J as a CasADi expression of the activations and the residual r = M a - b
        (``least_squares``), e.g. a lifted variable: ||r||^2 + ||w_m * a||^2."""
        import casadi as ca

        return ca.sumsqr(residual) + ca.sumsqr(ca.DM(self.metabolic_diagonal()) * activation)


TORQUE_TRACKING = ("least_squares", "equality")


class StaticCMEProblem:
    """The DPP-parametrized CVXPY problem of one posture, re-solved with new rows.

    It is built from ``StaticCMECost.scaled(alpha)`` with alpha =
    ``cost.conditioning_scale()`` (same minimizer, well-scaled objective; the value of
    ``problem`` is alpha^2 J, ``solvers.qp.solve_qp`` reports J).

    Parameters
    ----------
    params : muscle parameters (names and Fmax).
    torque_scale : per-row normalization of the torque block (max static torque, N m).
    stiffness_scale : per-row normalization of the stiffness block (reference K*, N m/rad),
        or None for a problem without stiffness rows (the level "any").
    weights : block weights.
    torque_tracking : ``"least_squares"`` (the seed's: torque rows are a cost, so an
        unreachable torque gives the nearest one) or ``"equality"`` (OpenSim Static
        Optimization's: A a = T1 is a hard constraint, so an unreachable torque makes the
        QP infeasible and the solve fails with that status).

    Raises
    ------
    ValueError : unknown ``torque_tracking``.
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
        self.cost = StaticCMECost.declare(params, torque_scale, stiffness_scale, weights)
        self.alpha = self.cost.conditioning_scale()
        self._scaled = self.cost.scaled(self.alpha)
        self.muscle_names = tuple(params.names)
        self.params, self.weights = params, weights
        self.torque_tracking = torque_tracking
        self.torque_scale = self.cost.torque_scale
        self.stiffness_scale = self.cost.stiffness_scale
        self.rows: StaticRows | None = None
        self.model: MusculoskeletalModel | None = None
        self.kinematics: KinematicsProvider | None = None
        self.k_target: np.ndarray | None = None
        n_muscles, n_rows = len(params.f_max), len(torque_scale)
        self.activation = cp.Variable(n_muscles, name="activation")
        self.torque_matrix = cp.Parameter((n_rows, n_muscles), name="torque_matrix")
        self.torque_target = cp.Parameter(n_rows, name="torque_target")
        metabolic = self._scaled.metabolic_diagonal()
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

    @classmethod
    def declare(
        cls,
        model: MusculoskeletalModel,
        stiffness: float | None = 1.0,
        params: MuscleParameters | None = None,
        kinematics: KinematicsProvider | None = None,
        weights: CMEWeights = CMEWeights(),
        torque_tracking: str = "least_squares",
    ) -> StaticCMEProblem:
        """The problem of ``model`` at ``stiffness`` x K* (Table 3-2; None: "any").

        The torque rows are normalized by the maximum static torque at the neutral posture,
        the stiffness rows by K*. ``params`` default to the model's muscle table and
        ``kinematics`` to its exact (MuJoCo) kinematics; both are kept for
        ``posture_rows`` and ``set_posture``.

        Raises
        ------
        ValueError : a negative or non-finite ``stiffness``.
        """
        if stiffness is not None and not (math.isfinite(stiffness) and stiffness >= 0):
            raise ValueError(f"stiffness: {stiffness!r}; allowed: None ('any') or a number >= 0")
        params = params or load_muscle_parameters(model)
        kinematics = kinematics or ExactKinematics(model)
        c = model.controlled_index
        _, arms = kinematics.evaluate(model.neutral_posture[None])
        reference = k_star(model)
        problem = cls(
            params,
            max_static_torque(params, arms[0], c),
            None if stiffness is None else reference,
            weights,
            torque_tracking,
        )
        problem.model, problem.kinematics = model, kinematics
        problem.k_target = None if stiffness is None else stiffness * reference
        return problem

    def posture_rows(self, q: np.ndarray, qdot: np.ndarray | None = None) -> StaticRows:
        """The rows of postures q ((n_dofs,) or (N, n_dofs)) held by inverse dynamics
        (gravity, qddot = 0) at the declared stiffness (``central_difference_rows``).

        Raises
        ------
        ValueError : the problem was not made by ``declare``.
        """
        if self.model is None:
            raise ValueError("model: posture_rows needs a problem made by StaticCMEProblem.declare")
        single = np.ndim(q) == 1
        q = np.atleast_2d(np.asarray(q, dtype=float))
        self.model.check_posture(q, field_name="q")
        qdot = np.zeros_like(q) if qdot is None else np.atleast_2d(np.asarray(qdot, dtype=float))
        c = self.model.controlled_index
        tau = inverse_dynamics(self.model, q, qdot, np.zeros_like(q))[:, c]
        rows = central_difference_rows(
            self.kinematics,
            self.params,
            q,
            tau,
            c,
            self.model.range_of_motion,
            qdot=qdot,
            stiffness=self.k_target is not None,
        ).at_stiffness(self.k_target)
        return rows.take(0) if single else rows

    def set_posture(self, q: np.ndarray, qdot: np.ndarray | None = None) -> None:
        """``set_rows(posture_rows(q, qdot))`` for one posture."""
        self.set_rows(self.posture_rows(np.asarray(q, dtype=float), qdot))

    @property
    def with_stiffness(self) -> bool:
        """True when the problem has stiffness rows."""
        return self.stiffness_scale is not None

    def exclude_muscles(self, excluded: np.ndarray) -> None:
        """Knock muscles out (boolean mask or indices): their activation is bounded to 0."""
        upper = np.ones(self.activation.size)
        upper[excluded] = 0.0
        self.max_activation.value = upper

    def set_rows(self, rows: StaticRows) -> None:
        """Assign one posture's rows (normalized, weighted and scaled) to the parameters.

        Raises
        ------
        ValueError : the rows are a batch, or stiffness rows are missing.
        """
        if rows.batched:
            raise ValueError("rows: one posture expected; use rows.take(k) of a batch")
        self.torque_matrix.value, self.torque_target.value = self._scaled.torque_block(rows)
        k_block = self._scaled.stiffness_block(rows)
        if k_block is not None:
            self.stiffness_matrix.value, self.stiffness_target.value = k_block
        self.rows = rows

    def objective(self, activation: np.ndarray) -> float:
        """J(a) (unscaled, ``StaticCMECost.objective``) at the current rows."""
        if self.rows is None:
            raise ValueError("rows: set_rows was not called")
        return float(self.cost.objective(activation, self.rows))
