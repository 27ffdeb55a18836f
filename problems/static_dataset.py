"""The static posture dataset of chapter 3 (docs/spec.md, section 2.7).

All ``n_levels ** n_cdofs`` combinations (5^8 = 390,625 on MyoHand) of ``n_levels`` levels
per controlled DOF, with qdot = qddot = 0. The levels of a cDOF are spread evenly over
``fraction`` (default 90%) of its range, centred on the middle of the range: for 5 levels
and 90% they sit at 5%, 27.5%, 50%, 72.5% and 95% of the range. Non-controlled DOFs are at
the model's neutral posture.

A posture is named by its flat index: the level of cDOF k is digit k of the index in
base ``n_levels``, the first cDOF being the most significant digit. A chunk is a range
of indices, so any chunk (or any random subset) is reproducible from the indices alone.

Stiffness levels are "any" (no stiffness rows) or a non-negative multiple of K*.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ocp.errors import InputError
from ocp.model import MusculoskeletalModel

STIFFNESS_LEVELS: tuple[str, ...] = ("any", "0", "0.5", "1", "1.5", "2")


def parse_stiffness_level(level: str | float, field_name: str = "stiffness_levels") -> float | None:
    """ "any" -> None (no stiffness rows), else the multiple of K* (finite, >= 0)."""
    if isinstance(level, str) and level.strip().lower() == "any":
        return None
    try:
        value = float(level)
    except (TypeError, ValueError):
        raise InputError(f"{field_name}: {level!r} is neither 'any' nor a number") from None
    if not math.isfinite(value) or value < 0:
        raise InputError(f"{field_name}: {level!r} must be 'any' or a finite multiple of K* >= 0")
    return value


def level_label(multiple: float | None) -> str:
    """The label of a stiffness level in tables: "any", "0", "0.5", "1", ..."""
    return "any" if multiple is None else f"{multiple:g}"


@dataclass(frozen=True)
class PostureGrid:
    """The full-factorial grid of cDOF levels.

    Attributes:
        dof_names: the model's DOF names (n_dofs).
        controlled: indices of the cDOFs in ``dof_names`` (the grid's digits, most
            significant first).
        levels: (n_cdofs, n_levels) joint angles (rad) of each cDOF's levels.
        neutral: (n_dofs,) the posture of the non-controlled DOFs.
    """

    dof_names: tuple[str, ...]
    controlled: np.ndarray
    levels: np.ndarray
    neutral: np.ndarray

    @classmethod
    def from_model(
        cls,
        model: MusculoskeletalModel,
        n_levels: int = 5,
        fraction: float = 0.9,
        levels: dict[str, Sequence[float]] | None = None,
    ) -> PostureGrid:
        """Levels evenly over ``fraction`` of each cDOF's range, or given per DOF name.

        ``levels`` overrides the levels of named cDOFs (each needs ``n_levels`` values
        inside the range); an unknown or non-controlled DOF name is an ``InputError``.
        """
        if n_levels < 1:
            raise InputError(f"n_levels: must be >= 1, got {n_levels}")
        if not 0.0 <= fraction <= 1.0:
            raise InputError(f"fraction: must be in [0, 1], got {fraction}")
        c = model.controlled_index
        lo, hi = model.dof_range[c, 0], model.dof_range[c, 1]
        mid, half = 0.5 * (lo + hi), 0.5 * fraction * (hi - lo)
        steps = np.linspace(-1.0, 1.0, n_levels) if n_levels > 1 else np.zeros(1)
        grid = mid[:, None] + half[:, None] * steps[None, :]
        for name, values in (levels or {}).items():
            if name not in model.controlled_dofs:
                raise InputError(
                    f"levels: unknown DOF {name!r}; allowed: {', '.join(model.controlled_dofs)}"
                )
            row = np.asarray(values, dtype=float)
            if row.shape != (n_levels,):
                raise InputError(f"levels.{name}: expected {n_levels} values, got {row.size}")
            grid[model.controlled_dofs.index(name)] = row
        # every other DOF at neutral, held DOFs at their held posture (ocp.model)
        out = cls(tuple(model.dof_names), np.asarray(c), grid, model.held_posture.copy())
        out.check(model)
        return out

    def check(self, model: MusculoskeletalModel) -> None:
        """Raise a one-line ValueError when a level is NaN or outside its DOF's range."""
        for k, j in enumerate(self.controlled):
            row = self.levels[k]
            name = self.dof_names[j]
            if not np.all(np.isfinite(row)):
                raise InputError(f"levels.{name}: contains NaN or inf")
            lo, hi = model.dof_range[j]
            if np.any(row < lo - 1e-12) or np.any(row > hi + 1e-12):
                raise InputError(
                    f"levels.{name}: {row.min():.4g}..{row.max():.4g} is outside the range "
                    f"[{lo:.4g}, {hi:.4g}]"
                )

    @property
    def n_cdofs(self) -> int:
        return len(self.controlled)

    @property
    def n_levels(self) -> int:
        return self.levels.shape[1]

    @property
    def n_postures(self) -> int:
        return self.n_levels**self.n_cdofs

    def level_index(self, index: np.ndarray) -> np.ndarray:
        """Flat posture indices (N,) -> level numbers (N, n_cdofs), first cDOF most significant."""
        index = np.asarray(index, dtype=np.int64)
        if index.size and (index.min() < 0 or index.max() >= self.n_postures):
            raise ValueError(f"index: posture indices must be in [0, {self.n_postures})")
        digits = np.empty((index.size, self.n_cdofs), dtype=np.int64)
        rest = index.copy()
        for k in range(self.n_cdofs - 1, -1, -1):
            digits[:, k] = rest % self.n_levels
            rest //= self.n_levels
        return digits

    def postures(self, index: np.ndarray) -> np.ndarray:
        """Flat posture indices (N,) -> q (N, n_dofs): cDOFs at their levels, others neutral."""
        digits = self.level_index(index)
        q = np.tile(self.neutral, (digits.shape[0], 1))
        q[:, self.controlled] = self.levels[np.arange(self.n_cdofs)[None, :], digits]
        return q

    def neighbour(self, index: np.ndarray) -> np.ndarray:
        """The warm-start neighbour of each posture: p - n_levels^k, k the number of trailing
        zero digits of p, i.e. the posture one level lower in the least significant cDOF
        that is not at level 0 (every other cDOF equal); -1 for posture 0. Following it
        from any posture reaches 0, so the chain is fixed by the grid alone."""
        index = np.asarray(index, dtype=np.int64)
        out = np.full(index.shape, -1, dtype=np.int64)
        if self.n_levels == 1:
            return out
        step = np.ones_like(index)
        rest = index.copy()
        zero = (rest % self.n_levels == 0) & (rest > 0)
        while zero.any():
            step[zero] *= self.n_levels
            rest[zero] //= self.n_levels
            zero = (rest % self.n_levels == 0) & (rest > 0)
        out[index > 0] = (index - step)[index > 0]
        return out

    def warm_chain(self, chunk: np.ndarray, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The postures to solve for ``chunk`` so that every warm start is the same whatever
        the chunking: (postures, source) with postures = ``chunk`` plus the chain of its
        ``neighbour``s that are in ``indices`` (sorted, so a source comes first), and
        source[i] the position of the neighbour of postures[i] (-1: none in ``indices``)."""
        indices = np.asarray(indices, dtype=np.int64)

        def member(x: np.ndarray) -> np.ndarray:
            pos = np.minimum(np.searchsorted(indices, x), len(indices) - 1)
            return (x >= 0) & (indices[pos] == x) if len(indices) else np.zeros(x.shape, bool)

        have = np.unique(np.asarray(chunk, dtype=np.int64))
        frontier = have
        while frontier.size:
            nb = self.neighbour(frontier)
            frontier = np.setdiff1d(nb[member(nb)], have)
            have = np.union1d(have, frontier)
        nb = self.neighbour(have)
        source = np.where(member(nb), np.searchsorted(have, nb), -1)
        return have, source

    def subset(self, n: int | None, seed: int) -> np.ndarray:
        """All indices (n None or >= n_postures), or n of them drawn without replacement,
        sorted; the draw depends on ``seed`` only."""
        if n is None or n >= self.n_postures:
            return np.arange(self.n_postures, dtype=np.int64)
        if n < 1:
            raise ValueError(f"n_postures: must be >= 1, got {n}")
        rng = np.random.default_rng(seed)
        return np.sort(rng.choice(self.n_postures, size=n, replace=False)).astype(np.int64)


def _static_shortcut_ok(mj_model: Any) -> bool:
    """True when, at qvel = qacc = 0 and without constraints, qfrc_inverse = qfrc_bias:
    no spring, gravity compensation, fluid, equality, friction-loss or tendon-limit term."""
    m = mj_model
    return bool(
        not np.any(m.tendon_stiffness)
        and not np.any(m.jnt_stiffness)
        and not np.any(m.body_gravcomp)
        and m.opt.viscosity == 0
        and m.opt.density == 0
        and m.neq == 0
        and not np.any(m.dof_frictionloss)
        and not np.any(m.tendon_limited)
        and m.nplugin == 0
    )


def static_inverse_dynamics(model: MusculoskeletalModel, q: np.ndarray) -> np.ndarray:
    """Generalized forces (N, n_dofs) that hold the postures q (N, n_dofs) still
    (qdot = qddot = 0), equal to ``mj_inverse``'s ``qfrc_inverse`` (docs/spec.md, section 0.4).

    At rest and without active constraints ``mj_inverse`` reduces to the bias force, i.e.
    gravity: ``mj_kinematics`` + ``mj_comPos`` + ``mj_rne`` cost about a third of it (no
    tendon wrapping, inertia or constraint assembly; joint damping is zero at rest). A
    posture with a contact (``mj_collision``) or an active joint limit (distance to the
    limit below its margin, as MuJoCo tests it) gets the full ``mj_inverse``, and so does
    every posture of a model with any force term the shortcut omits.
    """
    import mujoco

    m = model.mj_model
    d = mujoco.MjData(m)
    q = np.atleast_2d(np.asarray(q, dtype=float))
    tau = np.empty((q.shape[0], m.nv))
    limited = np.nonzero(
        m.jnt_limited.astype(bool)
        & np.isin(m.jnt_type, (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE))
    )[0]
    adr, lo, hi = m.jnt_qposadr[limited], m.jnt_range[limited, 0], m.jnt_range[limited, 1]
    margin = m.jnt_margin[limited]
    at_limit = (((q[:, adr] - lo) < margin) | ((hi - q[:, adr]) < margin)).any(axis=1)
    shortcut = _static_shortcut_ok(m) and m.nq == m.nv
    out = np.empty(m.nv)
    d.qvel[:] = 0.0
    for k in range(q.shape[0]):
        d.qpos[:] = q[k]
        if shortcut and not at_limit[k]:
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_collision(m, d)
            if d.ncon == 0:
                mujoco.mj_rne(m, d, 0, out)
                tau[k] = out
                continue
        d.qacc[:] = 0.0
        mujoco.mj_inverse(m, d)
        tau[k] = d.qfrc_inverse
    return tau


def chunk_bounds(n_items: int, chunk_size: int) -> list[tuple[int, int]]:
    """[start, stop) positions of consecutive chunks of ``chunk_size`` items (last shorter)."""
    if chunk_size < 1:
        raise ValueError(f"chunk_size: must be >= 1, got {chunk_size}")
    return [(s, min(s + chunk_size, n_items)) for s in range(0, n_items, chunk_size)]
