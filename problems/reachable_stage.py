"""One stage of the reachable-activation NLP, declared once for every route that solves it.

A :class:`problems.dynamic_cme.ReachableCMEProblem` is an optimal-control problem over the
frames k = 0..N. Its stage variables: the activations ``a`` (states), the position ``s``
of a_{k+1} in its reachable interval (controls, in [0, 1]), the drift states ``dq``,
``dv`` of the cDOFs (with a :class:`~problems.dynamic_cme.DriftModel`), and the residual
``r`` = M_k a_k - b_k of the static CME rows for a route that lifts it (IPOPT's does; the
SQP route uses the residual map in place).

The per-stage parameters, the dynamics (eq. 3-1 stepped exactly; the drift recursion of
docs/dynamic_cmes.md), the stage cost (the static CME cost of eq. 3-7 and 3-10, the prior,
the drift penalty), the bounds and the initial guess, and the recovery of the eliminated
excitations are written here and nowhere else. A route (``solvers/reachable.py``,
``solvers/reachable_sqp.py``, ``solvers/reachable_ipm.py``) chooses the order of the
variables in a stage (:class:`StageLayout`), whether to lift the residual, and how to
assemble derivatives.
The drift functions use ``@`` and ``*`` only, so the same code evaluates them on casadi
SX (a route's stage) and on numpy arrays (the guess's recursion, and the interior point's
recursion frame by frame or batched over a leading stage axis with column vectors). The
interior point's own derivatives of the recursion (its Jacobian E_k and the exact
bilinear second-order term of the line search's rollout, K-4) are that route's assembly,
checked against these functions by ``tests/test_reachable_ipm.py``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ocp.muscle import excitation_for_step, integrate_frame
from problems.dynamic_cme import ReachableCMEProblem

__all__ = [
    "REACHED_TOLERANCE",
    "ReachableStage",
    "StageLayout",
    "StageParameters",
    "StageVariable",
    "drift_position",
    "drift_velocity",
    "recover_excitation",
    "torque_error",
]

REACHED_TOLERANCE = 1e-6  # |F(a_k, u_k) - a_{k+1}| above this counts as clipped


@dataclass(frozen=True)
class StageParameters:
    """The per-stage data of frame k: casadi SX read from a parameter vector
    (:meth:`ReachableStage.parameters`) or numpy arrays (:meth:`ReachableStage.frame`).

    Attributes
    ----------
    residual_matrix : M_k (n_r, n_m), the static CME rows (eq. 3-7, 3-10), weighted.
    residual_target : b_k (n_r,).
    prior : g_k (n_m,), the activation guess of the prior term.
    torque_matrix, torque_target : A_k (n_c, n_m) and T1_k (n_c,) (eq. 3-7); None without
        a drift model, as are the four below.
    stiffness_matrix, passive_stiffness : S_k (n_c, n_m) and dtau_pass/dq (n_c,) (eq. 3-9).
    velocity_gain, torque_gain : V_k = (M + dt D)^-1 M and T_k = dt (M + dt D)^-1 (n_c, n_c).
    """

    residual_matrix: Any
    residual_target: Any
    prior: Any
    torque_matrix: Any = None
    torque_target: Any = None
    stiffness_matrix: Any = None
    passive_stiffness: Any = None
    velocity_gain: Any = None
    torque_gain: Any = None


#: the fields of a DriftModel that are per-stage data, named alike in StageParameters
_DRIFT_FIELDS = ("torque_matrix", "torque_target", "stiffness_matrix", "passive_stiffness",
                 "velocity_gain", "torque_gain")  # fmt: skip


def torque_error(par: StageParameters, a: Any, dq: Any) -> Any:
    """dtau_k = A_k a_k - T1_k + (S_k a_k + dtau_pass/dq_k) * dq_k, the torque error of the
    drift model (eq. 3-2 to 3-5 through the torque rows, eq. 3-9 through the stiffness
    rows); SX or numpy."""
    return (
        par.torque_matrix @ a
        - par.torque_target
        + (par.stiffness_matrix @ a + par.passive_stiffness) * dq
    )


def drift_velocity(par: StageParameters, a: Any, dq: Any, dv: Any) -> Any:
    """dv_{k+1} = V_k dv_k + T_k dtau_k: the implicit-Euler velocity step of the drift,
    (M + dt D) dv_{k+1} = M dv_k + dt dtau_k; SX or numpy."""
    return par.velocity_gain @ dv + par.torque_gain @ torque_error(par, a, dq)


def drift_position(dq: Any, dv_next: Any, frame_dt: float) -> Any:
    """dq_{k+1} = dq_k + dt dv_{k+1}; SX or numpy."""
    return dq + frame_dt * dv_next


@dataclass(frozen=True)
class StageVariable:
    """Bounds and initial guess of one variable group at every frame, each (T, n)."""

    lower: np.ndarray
    upper: np.ndarray
    guess: np.ndarray


class StageLayout:
    """Named variable groups laid side by side in one stage vector, in a route's order.

    Parameters
    ----------
    sizes : the size of every group (``ReachableStage.sizes``).
    order : the groups a route keeps, in its order (e.g. ``("a", "s", "r", "dq", "dv")``).
    """

    def __init__(self, sizes: Mapping[str, int], order: Sequence[str]) -> None:
        self.order = tuple(order)
        self.slices: dict[str, slice] = {}
        offset = 0
        for name in self.order:
            self.slices[name] = slice(offset, offset + sizes[name])
            offset += sizes[name]
        self.width = offset

    def __getitem__(self, name: str) -> slice:
        return self.slices[name]

    def stack(self, arrays: Mapping[str, np.ndarray]) -> np.ndarray:
        """(T, width): the (T, n) arrays of the groups side by side in this order."""
        return np.hstack([arrays[name] for name in self.order])

    def stack_variables(
        self, variables: Mapping[str, StageVariable]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lower, upper, guess), each (T, width), of ``ReachableStage.variables``."""
        return tuple(
            self.stack({name: getattr(v, field) for name, v in variables.items()})
            for field in ("lower", "upper", "guess")
        )


def _pattern(matrices: np.ndarray) -> np.ndarray:
    """The union over frames of the nonzeros of (T, rows, cols) matrices (muscles that do
    not span a DOF have zero moment arm in every frame: about half of the entries)."""
    return np.any(matrices != 0, axis=0)


def _nonzeros(matrices: np.ndarray) -> np.ndarray:
    """(T, nnz): each frame's matrix on its pattern, column-major (CasADi's order)."""
    return matrices.transpose(0, 2, 1)[:, _pattern(matrices).T]


class ReachableStage:
    """The stage declaration of a reachable-activation problem (see the module docstring).

    Parameters
    ----------
    decl : the declared problem (``problems.dynamic_cme.reachable_cme_problem``).

    Attributes
    ----------
    decl : that problem.
    sizes : dict of the sizes of the variable groups ``a``, ``s``, ``r``, ``dq``, ``dv``
        (``dq`` and ``dv`` are 0 without a drift model).
    """

    def __init__(self, decl: ReachableCMEProblem) -> None:
        self.decl = decl
        nm, nr = decl.n_muscles, decl.residual_matrices.shape[1]
        nc = 0 if decl.drift is None else decl.drift.torque_matrix.shape[1]
        self.sizes = {"a": nm, "s": nm, "r": nr, "dq": nc, "dv": nc}
        matrices = [decl.residual_matrices]
        if decl.drift is not None:
            matrices += [decl.drift.torque_matrix, decl.drift.stiffness_matrix]
        self._patterns = [_pattern(m) for m in matrices]

    @property
    def has_drift(self) -> bool:
        """True with a drift model on at least one cDOF (states ``dq``, ``dv``)."""
        return self.sizes["dq"] > 0

    # -- per-stage parameters -------------------------------------------------------------

    def parameter_values(self) -> np.ndarray:
        """(n_p, T): the per-stage data, one column per frame, in the order
        :meth:`parameters` reads them; matrices as the nonzeros of their pattern (the
        union over frames) in column-major order (CasADi's)."""
        decl = self.decl
        t = decl.n_frames
        parts = [_nonzeros(decl.residual_matrices), decl.residual_targets, decl.activation_guess]
        if decl.drift is not None:
            d = decl.drift
            parts += [_nonzeros(d.torque_matrix), d.torque_target]
            parts += [_nonzeros(d.stiffness_matrix), d.passive_stiffness]
            parts += [g.transpose(0, 2, 1).reshape(t, -1) for g in (d.velocity_gain, d.torque_gain)]
        return np.hstack(parts).T

    @property
    def n_parameters(self) -> int:
        """n_p, the length of one stage's parameter vector."""
        return self.parameter_values().shape[0]

    def parameters(self, p: ca.SX) -> StageParameters:
        """The blocks of one stage's parameter vector ``p`` (n_p,) as SX, the matrices
        sparse on their pattern (the order of :meth:`parameter_values`)."""
        offset = 0

        def take(rows: int, cols: int = 1, pattern: np.ndarray | None = None) -> ca.SX:
            nonlocal offset
            if pattern is None:
                pattern = np.ones((rows, cols), dtype=bool)
            col_idx, row_idx = np.nonzero(pattern.T)  # column-major, as CasADi stores them
            sparsity = ca.Sparsity.triplet(rows, cols, row_idx.tolist(), col_idx.tolist())
            block = ca.SX(sparsity, p[offset : offset + sparsity.nnz()])
            offset += sparsity.nnz()
            return block if cols > 1 else ca.densify(block)

        nm, nr, nc = self.sizes["a"], self.sizes["r"], self.sizes["dq"]
        blocks = [take(nr, nm, self._patterns[0]), take(nr), take(nm)]
        if nc:
            blocks += [take(nc, nm, self._patterns[1]), take(nc)]
            blocks += [take(nc, nm, self._patterns[2]), take(nc), take(nc, nc), take(nc, nc)]
        return StageParameters(*blocks)

    def frame(self, k: int) -> StageParameters:
        """The numeric per-stage data of frame ``k`` (numpy arrays, dense)."""
        decl, d = self.decl, self.decl.drift
        drift = {} if d is None else {name: getattr(d, name)[k] for name in _DRIFT_FIELDS}
        return StageParameters(
            decl.residual_matrices[k], decl.residual_targets[k], decl.activation_guess[k], **drift
        )

    # -- dynamics -------------------------------------------------------------------------

    def reachable_range(self, a: Any) -> tuple[Any, Any]:
        """(lo, hi): the activations reachable in one frame from ``a``, the exact ECC step
        of eq. 3-1 with excitation 0 and 1 over the frame's substeps."""
        decl = self.decl
        h = decl.frame_dt / decl.substeps
        lo, hi = a, a
        for _ in range(decl.substeps):
            lo = decl.step(lo, 0.0, h)
            hi = decl.step(hi, 1.0, h)
        return lo, hi

    def next_activation(self, a: Any, s: Any) -> Any:
        """a_{k+1} = lo_k + s_k (hi_k - lo_k) with (lo_k, hi_k) = :meth:`reachable_range`."""
        lo, hi = self.reachable_range(a)
        return lo + s * (hi - lo)

    def next_drift(self, par: StageParameters, a: Any, dq: Any, dv: Any) -> tuple[Any, Any]:
        """(dq_{k+1}, dv_{k+1}) of the drift recursion (:func:`drift_velocity`,
        :func:`drift_position`)."""
        dv_next = drift_velocity(par, a, dq, dv)
        return drift_position(dq, dv_next, self.decl.frame_dt), dv_next

    # -- cost -----------------------------------------------------------------------------

    @staticmethod
    def residual(par: StageParameters, a: Any) -> Any:
        """r_k = M_k a_k - b_k, the residual of the static CME rows (eq. 3-7, 3-10)."""
        return par.residual_matrix @ a - par.residual_target

    def cost(self, par: StageParameters, a: ca.SX, dq: ca.SX, residual: ca.SX | None = None):
        """The stage cost (SX): ||r||^2 + ||w_m * a||^2 (``StaticCMECost.casadi_cost``)
        + prior_weight^2 ||a - g||^2 (+ drift weight^2 ||dq / ROM||^2 with a drift model).

        ``residual``: a lifted variable standing for r = :meth:`residual` (the route adds
        the constraint), or None for the direct form M a - b.
        """
        decl = self.decl
        r = self.residual(par, a) if residual is None else residual
        cost = decl.cost.casadi_cost(a, r)
        cost = cost + decl.prior_weight**2 * ca.sumsqr(a - par.prior)
        if self.has_drift:
            cost = cost + decl.drift.weight**2 * ca.sumsqr(dq / ca.DM(decl.drift.range_of_motion))
        return cost

    def functions(self) -> tuple[ca.Function, ca.Function]:
        """``stage_cost(a, dq, p)`` (direct form) and ``stage_dynamics(a, dq, dv, s, p)`` ->
        (a_{k+1}, dq_{k+1}, dv_{k+1}) as casadi Functions of one stage (for checks and new
        routes; ``dq``, ``dv`` are empty without a drift model)."""
        nm, nc = self.sizes["a"], self.sizes["dq"]
        a, s, p = ca.SX.sym("a", nm), ca.SX.sym("s", nm), ca.SX.sym("p", self.n_parameters)
        dq, dv = ca.SX.sym("dq", nc), ca.SX.sym("dv", nc)
        par = self.parameters(p)
        cost = ca.Function("stage_cost", [a, dq, p], [self.cost(par, a, dq)])
        dq_next, dv_next = self.next_drift(par, a, dq, dv) if nc else (dq, dv)
        dynamics = ca.Function(
            "stage_dynamics", [a, dq, dv, s, p], [self.next_activation(a, s), dq_next, dv_next]
        )
        return cost, dynamics

    # -- numeric twins: the guess, the residual, the static cost ---------------------------

    def residual_values(self, activation: np.ndarray) -> np.ndarray:
        """(T, n_r): r_k = M_k a_k - b_k at activations (T, n_m)."""
        decl = self.decl
        return np.einsum("trm,tm->tr", decl.residual_matrices, activation) - decl.residual_targets

    def static_cost(self, activation: np.ndarray) -> float:
        """sum_k ||M_k a_k - b_k||^2 + ||w_m * a_k||^2: the static CME cost (eq. 3-7, 3-10)
        of activations (T, n_m) summed over the frames (no prior, no drift)."""
        r = self.residual_values(activation)
        metabolic = self.decl.cost.metabolic_diagonal() * activation
        return float(np.sum(r**2) + np.sum(metabolic**2))

    def reachable_guess(self) -> np.ndarray:
        """(T, n_m): the activation guess made reachable, each a_{k+1} clipped into
        [F(a_k, 0), F(a_k, 1)]."""
        decl = self.decl
        target = decl.activation_guess
        a = np.empty_like(target)
        a[0] = target[0]
        for k in range(len(target) - 1):
            low = integrate_frame(a[k], np.zeros_like(a[k]), decl.frame_dt, decl.substeps)
            high = integrate_frame(a[k], np.ones_like(a[k]), decl.frame_dt, decl.substeps)
            a[k + 1] = np.clip(target[k + 1], low, high)
        return a

    def drift_guess(self, activation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(dq, dv), each (T, n_c): the drift states of ``activation`` by the recursion
        (:meth:`next_drift`), from dq_0 = dv_0 = 0."""
        nc = self.sizes["dq"]
        dq, dv = np.zeros((len(activation), nc)), np.zeros((len(activation), nc))
        for k in range(len(activation) - 1):
            dq[k + 1], dv[k + 1] = self.next_drift(self.frame(k), activation[k], dq[k], dv[k])
        return dq, dv

    def variables(self) -> dict[str, StageVariable]:
        """Bounds and a feasible initial point of every variable group, each (T, n).

        - a_0 in [0, upper]; later activations are in [F(a, 0), F(a, 1)], inside [0, 1],
          through s in [0, 1], so they are left unbounded: their own bounds would be active
          together with s's wherever a muscle rests at 0 (F(0, 0) = 0), degenerate
          constraints (grasp/pronated at 1 x K*: 100 IPOPT iterations with them, 74
          without; docs/dynamic_cmes.md). Excluded muscles are fixed at 0 (a and s).
        - s_N = 0 (the last frame has no interval); r is free; dq_0 = dv_0 = 0.
        - The guess: :meth:`reachable_guess`, its s, its residual and its drift states,
          clipped into the bounds.
        """
        decl = self.decl
        t = decl.n_frames
        box = {name: (np.full((t, n), -np.inf), np.full((t, n), np.inf))
               for name, n in self.sizes.items()}  # fmt: skip
        excluded = np.flatnonzero(decl.upper == 0.0)
        (a_lo, a_hi), (s_lo, s_hi) = box["a"], box["s"]
        a_lo[0], a_hi[0] = 0.0, decl.upper
        s_lo[:], s_hi[:] = 0.0, 1.0
        a_lo[:, excluded], a_hi[:, excluded], s_hi[:, excluded] = 0.0, 0.0, 0.0
        s_hi[-1] = 0.0
        for name in ("dq", "dv"):
            box[name][0][0], box[name][1][0] = 0.0, 0.0
        guess = {name: np.zeros((t, n)) for name, n in self.sizes.items()}
        activation = self.reachable_guess()
        guess["a"] = activation
        start = activation[:-1]
        low, high = (
            integrate_frame(start, np.full_like(start, u), decl.frame_dt, decl.substeps)
            for u in (0.0, 1.0)
        )
        span = np.maximum(high - low, 1e-12)
        guess["s"][:-1] = np.clip((activation[1:] - low) / span, 0, 1)
        guess["r"] = self.residual_values(activation)
        if self.has_drift:
            guess["dq"], guess["dv"] = self.drift_guess(activation)
        return {
            name: StageVariable(lo, hi, np.clip(guess[name], lo, hi))
            for name, (lo, hi) in box.items()
        }


def recover_excitation(
    decl: ReachableCMEProblem, activation: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The excitations the reachable problem eliminated, and where they fail.

    Parameters
    ----------
    decl : the declared problem (its frame dt and substeps).
    activation : (T, n_m) activations, e.g. a route's solution.

    Returns
    -------
    tuple : excitation (T, n_m), the u in [0, 1] that takes a_k to a_{k+1} through the exact
        step (bisection; the last frame repeats the last interval's), and the mask (T, n_m)
        of steps u in [0, 1] cannot reach to ``REACHED_TOLERANCE`` (empty at a converged
        solve).
    """
    u = excitation_for_step(activation[:-1], activation[1:], decl.frame_dt, decl.substeps)
    reached = integrate_frame(activation[:-1], u, decl.frame_dt, decl.substeps)
    clipped = np.abs(reached - activation[1:]) > REACHED_TOLERANCE
    return np.vstack([u, u[-1:]]), np.vstack([clipped, clipped[-1:]])
