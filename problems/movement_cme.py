"""The dynamic CME problem over a whole movement, declared without a solution method.

It holds what is to be achieved: the desired trajectory, the inverse-dynamics torques at
the cDOFs, the stiffness level, the block weights and the model's names (muscles, DOFs).
Solvers consume it: ``solvers.movement.solve_movement(problem, method="sequential")``
(the seed's per-frame method, ``solvers/sequential.py``) or ``method="ocp"`` (the
trajectory optimisation, ``solvers/dynamic.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ocp.dynamics import (
    UNCONTROLLED_MODES,
    UncontrolledMode,
    hold_uncontrolled,
    inverse_dynamics,
    lock_held,
)
from ocp.errors import InputError
from ocp.kinematics import ExactKinematics, KinematicsProvider
from ocp.model import MusculoskeletalModel
from ocp.movements import Trajectory
from ocp.parameters import MuscleParameters, k_star
from problems.static_cme import (
    CMEWeights,
    StaticCMECost,
    StaticRows,
    central_difference_rows,
    max_static_torque,
)

__all__ = ["MovementCMEProblem", "stiffness_label"]


def stiffness_label(level: float | None) -> str:
    """Stiffness as written in tables: the multiple of K*, or "any" for no stiffness rows.

    Parameters
    ----------
    level : multiple of K* (Table 3-2), or None for "any".

    Returns
    -------
    str : ``"any"`` or the level in ``%g`` form (``1.0 -> "1"``).
    """
    return "any" if level is None else f"{level:g}"


@dataclass(frozen=True)
class MovementCMEProblem:
    """Computed muscle excitations that reproduce ``desired`` at the cDOFs.

    Per frame k the CMEs solve the static CME problem (eq. 3-9, 3-10) at the desired
    posture and velocity, with the torques T1 = tau_inv(q_k, qdot_k, qddot_k) - tau_pass
    from inverse dynamics; a method then turns the activations into excitations through
    the ECC (eq. 3-1, inverted as eq. 3-8 by the sequential method). Build it with
    ``declare``; solve it with ``solvers.movement.solve_movement``.

    Attributes
    ----------
    stiffness : desired stiffness as a multiple of K* (None: no stiffness rows, "any").
    tau_inverse : (T, n_cdofs) inverse-dynamics torques at the cDOFs.
    k_star_reference : (n_cdofs,) the 1 x K* values (Table 3-2).
    max_static_torque : (n_cdofs,) normalization of torque rows and torque errors.
    muscle_names, dof_names, controlled_dofs : the model's names (properties), which
        label the columns of a solution's tables.
    """

    model: MusculoskeletalModel
    params: MuscleParameters
    kinematics: KinematicsProvider
    desired: Trajectory
    uncontrolled: UncontrolledMode
    stiffness: float | None
    tau_inverse: np.ndarray
    k_star_reference: np.ndarray
    max_static_torque: np.ndarray
    weights: CMEWeights
    excluded_muscles: tuple[str, ...] = ()

    @classmethod
    def declare(
        cls,
        model: MusculoskeletalModel,
        params: MuscleParameters,
        desired: Trajectory,
        stiffness: float | None,
        weights: CMEWeights = CMEWeights(),
        uncontrolled: UncontrolledMode = "prescribed",
        kinematics: KinematicsProvider | None = None,
        excluded_muscles: tuple[str, ...] = (),
    ) -> MovementCMEProblem:
        """Check the inputs, run inverse dynamics and return the declared problem.

        Parameters
        ----------
        model : the loaded model (``ocp.load_model``).
        params : its muscle table (``ocp.load_muscle_parameters``).
        desired : the desired trajectory (``ocp.build_movement``).
        stiffness : the level as a multiple of K*, or None for "any" (no stiffness rows).
        weights : block weights of the static CME rows.
        uncontrolled : ``"prescribed"`` (the non-controlled DOFs follow ``desired``),
            ``"held"`` (locked at their first value) or ``"free"``.
        kinematics : muscle kinematics (default: exact, MuJoCo).
        excluded_muscles : muscle names forced to zero activation.

        Returns
        -------
        MovementCMEProblem

        Raises
        ------
        ValueError : an unknown ``uncontrolled`` mode, a negative or non-finite stiffness,
            a non-finite or out-of-range desired trajectory, an unknown muscle name, every
            muscle excluded, a desired trajectory that moves a held DOF
            (``model.held_dofs`` are locked at ``model.held_posture`` and have no torque row).
        """
        if uncontrolled not in UNCONTROLLED_MODES:
            raise ValueError(
                f"uncontrolled: {uncontrolled!r}; allowed: {', '.join(UNCONTROLLED_MODES)}"
            )
        if stiffness is not None and not (np.isfinite(stiffness) and stiffness >= 0):
            raise ValueError(f"stiffness: {stiffness!r}; allowed: 'any' or a multiple of K* >= 0")
        desired = lock_held(model, desired)  # the model's held DOFs (ocp.dynamics.lock_held)
        if uncontrolled == "held":
            desired = hold_uncontrolled(model, desired)
        for name in ("q", "qdot", "qddot"):
            if not np.all(np.isfinite(getattr(desired, name))):
                raise ValueError(f"desired.{name}: contains NaN or inf")
        model.check_posture(desired.q, field_name="desired.q")
        model.muscle_index(excluded_muscles)  # validates the names
        if set(excluded_muscles) >= set(model.muscle_names):
            raise InputError(
                f"exclude_muscles: all {len(model.muscle_names)} muscles excluded; allowed: "
                "at least one muscle left to move the DOFs"
            )
        kinematics = kinematics or ExactKinematics(model)
        c = model.controlled_index
        tau = inverse_dynamics(model, desired.q, desired.qdot, desired.qddot)[:, c]
        _, moment_neutral = kinematics.evaluate(model.neutral_posture[None])
        return cls(
            model=model,
            params=params,
            kinematics=kinematics,
            desired=desired,
            uncontrolled=uncontrolled,
            stiffness=stiffness,
            tau_inverse=tau,
            k_star_reference=k_star(model),
            max_static_torque=max_static_torque(params, moment_neutral[0], c),
            weights=weights,
            excluded_muscles=tuple(excluded_muscles),
        )

    @property
    def label(self) -> str:
        """The stiffness level as written in tables (``stiffness_label``)."""
        return stiffness_label(self.stiffness)

    @property
    def muscle_names(self) -> tuple[str, ...]:
        """The model's muscle names, in the order of the activation columns."""
        return tuple(self.model.muscle_names)

    @property
    def dof_names(self) -> tuple[str, ...]:
        """The model's DOF names, in the order of the columns of ``desired.q``."""
        return tuple(self.model.dof_names)

    @property
    def controlled_dofs(self) -> tuple[str, ...]:
        """Names of the cDOFs, in the order of the torque and stiffness rows."""
        return tuple(self.model.dof_names[i] for i in self.model.controlled_index)

    @property
    def k_star_target(self) -> np.ndarray:
        """Desired stiffness per cDOF (zeros for "any", where it only serves measurement)."""
        return self.k_star_reference * (0.0 if self.stiffness is None else self.stiffness)

    @cached_property
    def batch_rows(self) -> StaticRows:
        """The static CME rows of all frames as one batch (a leading frame axis), at the
        desired posture and velocity, with stiffness rows always built (they measure
        stiffness even at the level "any"): one ``central_difference_rows`` call, the same
        rows as ``static_rows`` frame by frame. Built once per problem (the problem is
        frozen), so the sequential method, its use as the OCP's warm start and the OCP
        share them."""
        rows = central_difference_rows(
            self.kinematics,
            self.params,
            self.desired.q,
            self.tau_inverse,
            self.model.controlled_index,
            self.model.range_of_motion,
            qdot=self.desired.qdot,
        )
        return rows.at_stiffness(self.k_star_target)

    def frame_rows(self) -> list[StaticRows]:
        """``batch_rows`` frame by frame (one ``StaticRows`` per frame)."""
        return list(self.batch_rows)

    @property
    def stiffness_scale(self) -> np.ndarray | None:
        """Normalization of the stiffness rows, or None when the level is "any"."""
        return None if self.stiffness is None else self.k_star_reference

    @property
    def cost(self) -> StaticCMECost:
        """The static CME cost of every frame (``problems.static_cme.StaticCMECost``)."""
        return StaticCMECost.declare(
            self.params, self.max_static_torque, self.stiffness_scale, self.weights
        )
