"""Inverse dynamics (``mj_inverse``) and the muscle-driven forward simulation.

The forward simulation drives MuJoCo with *our* muscle model, not MuJoCo's: excitations
go through excitation-contraction coupling (eq. 3-1) to activations, through the Hill
model (eq. 3-2) to forces, and through ``tau = -(dL/dq)^T F`` to generalized forces
applied via ``qfrc_applied``. MuJoCo's own actuators are disabled.

What the non-controlled DOFs do is a choice (``UncontrolledMode``):

- ``prescribed`` (default): they follow the desired trajectory exactly (a kinematic
  constraint; the controlled DOFs are integrated with the partitioned equations of motion
  ``M_cc qacc_c = f_c - M_cn qacc_n``, where f is every force but inertia).
- ``held``: they are locked at their starting posture, in the inverse dynamics and the
  forward simulation alike (the desired trajectory of those DOFs is replaced by a constant).
- ``free``: every DOF is integrated under muscle, passive, gravity and joint-limit forces;
  only the cDOFs are tracked by the inverse problem.

Held DOFs (``MusculoskeletalModel.held_dofs``, ``lock_held``) are prescribed at their
held posture in every mode: their qpos and qvel are reset each step (a kinematic lock).

The integrator is MuJoCo's semi-implicit Euler at the model's timestep (joint damping
implicit), with excitations held constant over each frame of the desired trajectory.

``RealTimeSimulator`` is an option for control loops (one 10 ms step per frame by
default); ``MuscleDrivenSimulator`` stays the reference of every verification.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np

from ocp.kinematics_source import KINEMATICS_KINDS, kinematics_provider
from ocp.model import ModelError, MusculoskeletalModel
from ocp.movements import Trajectory
from ocp.muscle import generalized_force, integrate_activation, muscle_force
from ocp.parameters import MuscleParameters

UncontrolledMode = Literal["prescribed", "held", "free"]
UNCONTROLLED_MODES = ("prescribed", "held", "free")


def inverse_dynamics(
    model: MusculoskeletalModel, q: np.ndarray, qdot: np.ndarray, qddot: np.ndarray
) -> np.ndarray:
    """Generalized forces (T, n_dofs) that realise q, qdot, qddot (``qfrc_inverse``).

    Gravity, Coriolis, joint damping and armature are included; MuJoCo's actuators are not.
    """
    m = model.mj_model
    d = mujoco.MjData(m)
    q, qdot, qddot = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qdot, qddot))
    tau = np.empty_like(q)
    for k in range(q.shape[0]):
        d.qpos[:], d.qvel[:], d.qacc[:] = q[k], qdot[k], qddot[k]
        mujoco.mj_inverse(m, d)
        tau[k] = d.qfrc_inverse
    return tau


def mass_matrix(
    model: MusculoskeletalModel, q: np.ndarray, dofs: np.ndarray | None = None
) -> np.ndarray:
    """Joint-space mass matrices (T, k, k) at the postures q (T, n_dofs), restricted to
    ``dofs`` (default all), armature included (``mj_fullM`` after the position stages)."""
    m = model.mj_model
    d = mujoco.MjData(m)
    q = np.atleast_2d(np.asarray(q, dtype=float))
    dofs = np.arange(m.nv) if dofs is None else np.asarray(dofs, dtype=int)
    full = np.zeros((m.nv, m.nv))
    out = np.empty((q.shape[0], len(dofs), len(dofs)))
    for k in range(q.shape[0]):
        d.qpos[:] = q[k]
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fullM(m, d, full)
        out[k] = full[np.ix_(dofs, dofs)]
    return out


def lock_held(model: MusculoskeletalModel, trajectory: Trajectory) -> Trajectory:
    """The trajectory with the model's held DOFs locked at ``model.held_posture``.

    q[:, held] = held_posture[held], qdot = qddot = 0 there. The forward simulation keeps
    them there exactly: held DOFs are always in the prescribed partition of
    ``MuscleDrivenSimulator`` (their qpos and qvel are reset to the desired values at every
    step, in every ``uncontrolled`` mode), and they are never cDOFs, so the CMEs have no
    torque or stiffness row for them.

    Parameters
    ----------
    model : the loaded model (``held_dofs``, ``held_posture``).
    trajectory : the desired trajectory.

    Returns
    -------
    Trajectory : ``trajectory`` itself when the model holds no DOF, else a locked copy.

    Raises
    ------
    ModelError : the trajectory moves a held DOF (the user's ``held_dofs``: bad input).
    """
    held = model.held_index
    if held.size == 0:
        return trajectory
    moved = [d for d in trajectory.moving_dofs if model.resolve_dof(d) in model.held_dofs]
    if moved:
        raise ModelError(
            f"held_dofs: DOF {model.resolve_dof(moved[0])!r} is held but movement "
            f"{trajectory.name!r} moves it; leave it out of held_dofs"
        )
    q, qdot, qddot = trajectory.q.copy(), trajectory.qdot.copy(), trajectory.qddot.copy()
    q[:, held] = model.held_posture[held]
    qdot[:, held] = 0.0
    qddot[:, held] = 0.0
    return Trajectory(trajectory.name, trajectory.time, q, qdot, qddot, trajectory.moving_dofs)


def hold_uncontrolled(model: MusculoskeletalModel, trajectory: Trajectory) -> Trajectory:
    """The trajectory with every non-controlled DOF locked at its first value (mode ``held``)."""
    free = np.setdiff1d(np.arange(model.n_dofs), model.controlled_index)
    q, qdot, qddot = trajectory.q.copy(), trajectory.qdot.copy(), trajectory.qddot.copy()
    q[:, free] = q[0, free]
    qdot[:, free] = 0.0
    qddot[:, free] = 0.0
    moving = tuple(d for d in trajectory.moving_dofs if d in model.controlled_dofs)
    return Trajectory(trajectory.name, trajectory.time, q, qdot, qddot, moving)


@dataclass
class SimulationResult:
    """Forward-simulated states at the frames of the desired trajectory."""

    time: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    activation: np.ndarray
    unstable: bool = False


class MuscleDrivenSimulator:
    """Forward simulation of excitations through ECC -> Hill -> tau -> MuJoCo."""

    def __init__(
        self,
        model: MusculoskeletalModel,
        params: MuscleParameters,
        uncontrolled: UncontrolledMode = "prescribed",
    ) -> None:
        if uncontrolled not in UNCONTROLLED_MODES:
            raise ValueError(
                f"uncontrolled: {uncontrolled!r}; allowed: {', '.join(UNCONTROLLED_MODES)}"
            )
        self.model, self.params, self.uncontrolled = model, params, uncontrolled
        m = model.mj_model
        self._m = m
        self._d = mujoco.MjData(m)
        # The partition of the step: ``_others`` follow the desired trajectory exactly
        # (every non-controlled DOF, or only the held ones when ``free``); ``_controlled``
        # are integrated (the cDOFs, or every DOF but the held ones when ``free``).
        everything = np.arange(model.n_dofs)
        if uncontrolled == "free":
            self._others = np.sort(model.held_index)
        else:
            self._others = np.setdiff1d(everything, model.controlled_index)
        self._controlled = (
            model.controlled_index
            if uncontrolled != "free"
            else np.setdiff1d(everything, self._others)
        )
        self._dense_moment = np.zeros((m.nu, m.nv))
        self._full_mass = np.zeros((m.nv, m.nv))

    def _muscle_torque(self, activation: np.ndarray) -> np.ndarray:
        """tau = -(dL/dq)^T F(a, L, Ldot) at the current state, Ldot = (dL/dq) qdot.

        The length rate is computed here, not read from ``actuator_velocity``: MuJoCo
        leaves that at zero while actuation is disabled (as it is during ``simulate``), which
        silently dropped force-velocity (FV = 1) from the forward simulation while the
        inverse model (``problems.static_cme.torque_rows``) has it.
        """
        d = self._d
        mujoco.mju_sparse2dense(
            self._dense_moment, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind
        )
        length_rate = self._dense_moment @ d.qvel
        force = muscle_force(activation, d.actuator_length, length_rate, self.params)
        return generalized_force(self._dense_moment, force)

    def simulate(
        self,
        excitation: np.ndarray,
        desired: Trajectory,
        initial_activation: np.ndarray,
        bypass_ecc: bool = False,
    ) -> SimulationResult:
        """Simulate ``excitation`` (T, n_muscles), held constant over each frame.

        With ``bypass_ecc`` the excitation is applied as the activation itself (no ECC
        dynamics): a diagnostic that isolates the activation-dynamics part of a deviation.

        Starts at the desired state of frame 0. Non-controlled DOFs follow ``self.uncontrolled``
        (``held`` expects ``desired`` to come from ``hold_uncontrolled``).
        """
        m, d = self._m, self._d
        dt = m.opt.timestep
        frame_dt = desired.frame_dt
        substeps = int(round(frame_dt / dt))
        if abs(substeps * dt - frame_dt) > 1e-9:
            raise ValueError(f"frame_dt {frame_dt} is not a multiple of the model timestep {dt}")
        n_frames = desired.q.shape[0]
        saved_flags = m.opt.disableflags
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
        try:
            mujoco.mj_resetData(m, d)
            d.qpos[:], d.qvel[:] = desired.q[0], desired.qdot[0]
            a = np.asarray(initial_activation, dtype=float).copy()
            q_out = np.empty((n_frames, m.nv))
            qdot_out = np.empty((n_frames, m.nv))
            a_out = np.empty((n_frames, m.nu))
            unstable = False
            for k in range(n_frames):
                q_out[k], qdot_out[k], a_out[k] = d.qpos, d.qvel, a
                if k == n_frames - 1:
                    break
                for s in range(substeps):
                    r = (s + 1) / substeps
                    if bypass_ecc:
                        a = excitation[k] + r * (excitation[k + 1] - excitation[k])
                    self._step(a, desired, k, r, dt)
                    if not bypass_ecc:
                        a = integrate_activation(a, excitation[k], dt)
                if not np.all(np.isfinite(d.qpos)) or np.any(np.abs(d.qvel) > 1e3):
                    unstable = True
                    q_out[k + 1 :], qdot_out[k + 1 :], a_out[k + 1 :] = np.nan, np.nan, np.nan
                    break
        finally:
            m.opt.disableflags = saved_flags
        return SimulationResult(desired.time, q_out, qdot_out, a_out, unstable)

    def _step(self, activation: np.ndarray, desired: Trajectory, k: int, r: float, dt: float):
        """One model timestep from frame k towards k+1 (ending at fraction r of the frame)."""
        m, d = self._m, self._d
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fwdVelocity(m, d)
        d.qfrc_applied[:] = self._muscle_torque(activation)
        mujoco.mj_fwdActuation(m, d)
        mujoco.mj_fwdAcceleration(m, d)
        mujoco.mj_fwdConstraint(m, d)
        if self._others.size == 0:
            mujoco.mj_Euler(m, d)
            return
        # Partitioned dynamics: the other DOFs follow the desired trajectory exactly.
        c, o = self._controlled, self._others
        mujoco.mj_fullM(m, d, self._full_mass)
        mass_cc, mass_co = self._mass_blocks(dt)
        force = d.qfrc_smooth + d.qfrc_constraint
        qacc_o = (1 - r) * desired.qddot[k, o] + r * desired.qddot[k + 1, o]
        qacc_c = np.linalg.solve(mass_cc, force[c] - mass_co @ qacc_o)
        d.qvel[c] += dt * qacc_c
        d.qpos[c] += dt * d.qvel[c]
        d.qpos[o], d.qvel[o] = _hermite(desired, k, r, o)

    def _mass_blocks(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(M_cc, M_co) of ``M + dt diag(damping)`` (implicit damping, as ``mj_Euler``),
        from ``self._full_mass`` filled by ``mj_fullM``."""
        c, o = self._controlled, self._others
        mass = self._full_mass + dt * np.diag(self._m.dof_damping)
        return mass[np.ix_(c, c)], mass[np.ix_(c, o)]


def _hermite(desired: Trajectory, k: int, r: float, dofs: np.ndarray):
    """Cubic Hermite interpolation of q and qdot between frames k and k+1 at fraction r.

    At r = 1 the basis is exactly (0, 0, 1, 0) and its derivative (0, 0, 0, 1): the end
    frame is returned directly (the same floats, without 20 array operations; the one
    substep of ``RealTimeSimulator`` always ends there)."""
    if r == 1.0:
        return desired.q[k + 1, dofs], desired.qdot[k + 1, dofs]
    h = desired.frame_dt
    q0, q1 = desired.q[k, dofs], desired.q[k + 1, dofs]
    v0, v1 = desired.qdot[k, dofs], desired.qdot[k + 1, dofs]
    h00, h10, h01, h11 = (
        2 * r**3 - 3 * r**2 + 1,
        r**3 - 2 * r**2 + r,
        -2 * r**3 + 3 * r**2,
        r**3 - r**2,
    )
    q = h00 * q0 + h10 * h * v0 + h01 * q1 + h11 * h * v1
    d00, d10, d01, d11 = 6 * r**2 - 6 * r, 3 * r**2 - 4 * r + 1, -6 * r**2 + 6 * r, 3 * r**2 - 2 * r
    qdot = (d00 * q0 + d01 * q1) / h + d10 * v0 + d11 * v1
    return q, qdot


KinematicsSource = Literal["exact", "polynomial"]


class RealTimeSimulator(MuscleDrivenSimulator):
    """A real-time option of the forward step (issue 7's loop target); never the default.

    Same equations as ``MuscleDrivenSimulator`` (ECC eq. 3-1 by exponential Euler, Hill
    eq. 3-2 to 3-5, ``tau = -(dL/dq)^T F``, MuJoCo semi-implicit Euler with implicit joint
    damping, the same partitioned dynamics for non-controlled DOFs), with two speed choices:

    - ``substeps`` model steps per frame of ``frame_dt`` (default 1: one 10 ms step per
      frame instead of 5 x 2 ms); the timestep is set on a private copy of the MjModel,
      the shared model is not touched;
    - ``kinematics``: ``"exact"`` (default) reads lengths and moment arms from MuJoCo's
      tendons as the reference does; ``"polynomial"`` takes them from the model's compiled
      polynomial set (about 1 us) with the length rate ``moment_arms @ qdot`` as in MuJoCo,
      postures clipped to the fitted range first (the polynomials are not extrapolated).

    MuJoCo still runs its full position stage (tendons included) for the mass matrix,
    bias forces and joint-limit contacts, so ``"polynomial"`` saves no MuJoCo work; on
    grasp it was slower and less accurate (simulated postures leave the fitted range,
    docs/emg.md, Loop time). The partitioned-dynamics index grids and ``dt diag(damping)``
    are built once. With ``substeps`` equal to the reference's and ``kinematics="exact"``
    the result equals ``MuscleDrivenSimulator``'s to round-off.
    """

    def __init__(
        self,
        model: MusculoskeletalModel,
        params: MuscleParameters,
        uncontrolled: UncontrolledMode = "prescribed",
        substeps: int = 1,
        kinematics: KinematicsSource = "exact",
        frame_dt: float = 0.01,
    ) -> None:
        super().__init__(model, params, uncontrolled)
        if not isinstance(substeps, int) or substeps < 1:
            raise ValueError(f"substeps: {substeps!r}; allowed: an integer >= 1")
        if kinematics not in KINEMATICS_KINDS:
            raise ValueError(f"kinematics: {kinematics!r}; allowed: {', '.join(KINEMATICS_KINDS)}")
        if not frame_dt > 0:
            raise ValueError(f"frame_dt: {frame_dt!r}; allowed: a positive number of seconds")
        self.substeps, self.kinematics = substeps, kinematics
        self._m = copy.deepcopy(model.mj_model)
        self._m.opt.timestep = frame_dt / substeps
        self._d = mujoco.MjData(self._m)
        self._polynomial = None
        if kinematics == "polynomial":
            self._polynomial = kinematics_provider(model, "polynomial")
            pset = getattr(self._polynomial, "pset", self._polynomial)
            self._q_lo, self._q_hi = np.asarray(pset.q_min), np.asarray(pset.q_max)
            self._q_clipped = np.empty(self._m.nv)
            self._length_rate = np.empty(self._m.nu)
        c, o = self._controlled, self._others
        self._ix_cc, self._ix_co = np.ix_(c, c), np.ix_(c, o)
        self._implicit_damping = self._m.opt.timestep * np.diag(self._m.dof_damping)
        self._mass = np.empty((self._m.nv, self._m.nv))

    def _mass_blocks(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """As the reference, with the index grids and ``dt diag(damping)`` built once."""
        if dt != self._m.opt.timestep:
            raise ValueError(f"dt: {dt} is not this simulator's timestep {self._m.opt.timestep}")
        np.add(self._full_mass, self._implicit_damping, out=self._mass)
        return self._mass[self._ix_cc], self._mass[self._ix_co]

    def _muscle_torque(self, activation: np.ndarray) -> np.ndarray:
        if self._polynomial is None:
            return super()._muscle_torque(activation)
        d = self._d
        np.clip(d.qpos, self._q_lo, self._q_hi, out=self._q_clipped)
        lengths, moment_arms = self._polynomial.evaluate_one(self._q_clipped)
        np.matmul(moment_arms, d.qvel, out=self._length_rate)
        force = muscle_force(activation, lengths, self._length_rate, self.params)
        return generalized_force(moment_arms, force)
