"""Exact muscle kinematics from MuJoCo: musculotendon lengths and the dense moment-arm matrix.

``moment_arms[j, i] = dL_j / dq_i`` (m per rad), the MuJoCo ``actuator_moment`` of a tendon
actuator expanded to a dense (n_muscles, n_dofs) matrix. By the sign convention of
docs/spec.md, section 0.3, a muscle pulling with tension F >= 0 gives ``tau = -moment_arms.T @ F``.
"""

from __future__ import annotations

from typing import Protocol

import mujoco
import numpy as np

from ocp.model import MusculoskeletalModel


class KinematicsProvider(Protocol):
    """Anything that gives muscle lengths and moment arms: exact (``ExactKinematics``),
    a fitted ``PolynomialSet`` or its compiled form.

    ``moment_arms[j, i] = dL_j/dq_i`` in m per rad (m per m for a slide joint).
    """

    def at(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One posture q (n_dofs,) -> lengths (n_muscles,), moment_arms (n_muscles, n_dofs)."""
        ...

    def evaluate(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """q (N, n_dofs) -> lengths (N, n_muscles), moment_arms (N, n_muscles, n_dofs)."""
        ...


class ExactKinematics:
    """Lengths and moment arms computed by MuJoCo's own transmission pipeline.

    Only the position stages that lengths need are run (kinematics, com positions,
    tendons, transmission), which is cheaper than a full ``mj_fwdPosition``.
    """

    def __init__(self, model: MusculoskeletalModel) -> None:
        self.model = model
        self._m = model.mj_model
        self._d = mujoco.MjData(self._m)
        self._dense = np.zeros((self._m.nu, self._m.nv))

    def _position_stage(self, q: np.ndarray) -> None:
        self._d.qpos[:] = q
        mujoco.mj_kinematics(self._m, self._d)
        mujoco.mj_comPos(self._m, self._d)
        mujoco.mj_tendon(self._m, self._d)
        mujoco.mj_transmission(self._m, self._d)

    def at(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One posture: lengths (n_muscles,), moment_arms (n_muscles, n_dofs)."""
        self._position_stage(np.asarray(q, dtype=float))
        mujoco.mju_sparse2dense(
            self._dense,
            self._d.actuator_moment,
            self._d.moment_rownnz,
            self._d.moment_rowadr,
            self._d.moment_colind,
        )
        return self._d.actuator_length.copy(), self._dense.copy()

    def evaluate(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A batch: q (N, n_dofs) -> lengths (N, n_muscles), moment_arms (N, n_muscles, n_dofs)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if q.shape[1] != self.model.n_dofs:
            raise ValueError(f"q: expected shape (N, {self.model.n_dofs}), got {q.shape}")
        lengths = np.empty((q.shape[0], self._m.nu))
        moment_arms = np.empty((q.shape[0], self._m.nu, self._m.nv))
        for k in range(q.shape[0]):
            lengths[k], moment_arms[k] = self.at(q[k])
        return lengths, moment_arms
