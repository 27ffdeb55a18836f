"""Discontinuities of a MuJoCo model's muscle paths (spatial tendons that wrap over sphere
and cylinder geoms), found by the same line scans as OpenSim's (``ocp.path_discontinuities``).

A muscle's DOFs are those it spans (``ocp.spans.spanned_dofs``, the toolkit's one rule),
without the DOFs a joint coupling sets (they follow their independent DOF, as every
posture here does through ``MusculoskeletalModel.apply_couplings``). Its length is the
actuator length (``mj_kinematics``, ``mj_comPos``, ``mj_tendon``, ``mj_transmission``);
its wrap state comes from MuJoCo's tendon path (``ten_wrapadr``/``ten_wrapnum`` into
``wrap_obj`` and ``wrap_xpos``): a wrapping geom is active where the path has points on
it, and those two points (world frame) are its wrap points. MuJoCo does not report the
arc on a geom (``PathStates.arcs`` is 0) and has no conditional path points. Every other
DOF is held at neutral.

Only muscles whose tendon wraps a geom are scanned (a path of sites alone is piecewise
straight between points fixed to bodies: continuous wherever the kinematics are).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

import mujoco
import numpy as np

from ocp.kinematics import ExactKinematics
from ocp.model import MusculoskeletalModel, load_model
from ocp.path_check import PathCheck
from ocp.path_discontinuities import PathStates, ScanSettings, find_discontinuities, scan_plan
from ocp.spans import spanned_dofs

__all__ = ["MujocoPathProbe", "check_tendon_paths", "tendon_wrap_geoms"]

_GEOM_WRAPS = (int(mujoco.mjtWrap.mjWRAP_SPHERE), int(mujoco.mjtWrap.mjWRAP_CYLINDER))


def tendon_wrap_geoms(model: MusculoskeletalModel, muscle: str) -> list[int]:
    """The geom ids a muscle's tendon may wrap over, in path order ([] when the muscle
    does not act through a tendon)."""
    m = model.mj_model
    k = model.muscle_names.index(muscle)
    if int(m.actuator_trntype[k]) != int(mujoco.mjtTrn.mjTRN_TENDON):
        return []
    t = int(m.actuator_trnid[k, 0])
    start, count = int(m.tendon_adr[t]), int(m.tendon_num[t])
    geoms: list[int] = []
    for a in range(start, start + count):
        if int(m.wrap_type[a]) in _GEOM_WRAPS and int(m.wrap_objid[a]) not in geoms:
            geoms.append(int(m.wrap_objid[a]))
    return geoms


class MujocoPathProbe:
    """One muscle's path in MuJoCo (a ``PathProbe``).

    Parameters
    ----------
    model : the model (``ocp.model.load_model``).
    muscle : the muscle (an actuator on a spatial tendon).
    dofs : the DOFs a posture gives; every other DOF is held at neutral.
    """

    def __init__(self, model: MusculoskeletalModel, muscle: str, dofs: Sequence[str]) -> None:
        self.model = model
        self._m = model.mj_model
        self._d = mujoco.MjData(self._m)
        self._k = model.muscle_names.index(muscle)
        self._tendon = int(self._m.actuator_trnid[self._k, 0])
        self._geoms = tendon_wrap_geoms(model, muscle)
        self.dof_names = list(dofs)
        self.wrap_names = [
            mujoco.mj_id2name(self._m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom {g}"
            for g in self._geoms
        ]
        self.point_names: list[str] = []
        self._index = [model.dof_names.index(d) for d in dofs]
        self._neutral = np.asarray(model.neutral_posture, dtype=float)

    def states(self, q: np.ndarray) -> PathStates:
        """Lengths and wrap states at postures q (N, len(dof_names))."""
        q = np.asarray(q, dtype=float)
        q = q[None, :] if q.ndim == 1 else q
        n, w = len(q), len(self._geoms)
        lengths = np.empty(n)
        active = np.zeros((n, w), bool)
        tangents = np.full((n, w, 6), np.nan)
        full = np.tile(self._neutral, (n, 1))
        full[:, self._index] = q
        full = self.model.apply_couplings(full)
        m, d = self._m, self._d
        column = {g: c for c, g in enumerate(self._geoms)}
        for i in range(n):
            d.qpos[:] = full[i]
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_tendon(m, d)
            mujoco.mj_transmission(m, d)
            lengths[i] = d.actuator_length[self._k]
            start, count = int(d.ten_wrapadr[self._tendon]), int(d.ten_wrapnum[self._tendon])
            objects = d.wrap_obj.ravel()[start : start + count]
            points = d.wrap_xpos.reshape(-1, 3)[start : start + count]
            seen: dict[int, int] = {}
            for obj, point in zip(objects, points, strict=True):
                c = column.get(int(obj))
                if c is None:
                    continue
                active[i, c] = True
                first = seen.get(c, 0)
                if first < 2:
                    tangents[i, c, 3 * first : 3 * first + 3] = point
                seen[c] = first + 1
        return PathStates(lengths, active, tangents, np.zeros((n, w)), np.zeros((n, 0), bool))


def check_tendon_paths(
    model: str | MusculoskeletalModel,
    muscles: Sequence[str] | None = None,
    hold_dofs: Sequence[str] = (),
    settings: ScanSettings = ScanSettings(),
    progress: Callable[[list[str]], Iterable[str]] | None = None,
) -> PathCheck:
    """Find the discontinuities of a MuJoCo model's wrapping muscle paths.

    Parameters
    ----------
    model : a model name or MJCF path (``ocp.model.load_model``), or a loaded model.
    muscles : the muscles to check (default: every muscle whose tendon wraps a geom).
    hold_dofs : DOFs held at neutral and not scanned.
    settings : the scan's resolution and tolerances.
    progress : wraps the list of muscles (a progress bar); called once.

    Returns
    -------
    PathCheck
        As ``ocp.opensim.paths.check_paths``; ``wraps`` lists each muscle's wrap geoms.

    Raises
    ------
    ModelError : an unknown model, muscle or DOF.
    """
    from ocp.model import ModelError

    loaded = load_model(model) if isinstance(model, str) else model
    for name in hold_dofs:
        if name not in loaded.dof_names:
            allowed = ", ".join(loaded.dof_names)
            raise ModelError(f"hold_dofs: unknown DOF {name!r}; allowed: {allowed}")
    if muscles is None:
        names = [m for m in loaded.muscle_names if tendon_wrap_geoms(loaded, m)]
    else:
        for m in muscles:
            if m not in loaded.muscle_names:
                allowed = ", ".join(loaded.muscle_names)
                raise ModelError(f"muscles: unknown muscle {m!r}; allowed: {allowed}")
        names = list(muscles)
    rng = np.asarray(loaded.dof_range, dtype=float)
    neutral = np.asarray(loaded.neutral_posture, dtype=float)
    mask = spanned_dofs(ExactKinematics(loaded).evaluate, rng, neutral, seed=settings.seed)
    skip = set(hold_dofs) | {loaded.dof_names[c.dependent] for c in loaded.couplings}
    wraps: dict = {"muscles": {}}
    check = PathCheck(loaded, settings, {}, {}, {}, wraps)
    for m in progress(names) if progress is not None else names:
        k = loaded.muscle_names.index(m)
        dofs = [d for j, d in enumerate(loaded.dof_names) if mask[k, j] and d not in skip]
        probe = MujocoPathProbe(loaded, m, dofs)
        wraps["muscles"][m] = {"wraps": [{"wrap_object": n} for n in probe.wrap_names]}
        check.dofs[m] = dofs
        if not dofs:
            check.discontinuities[m] = []
            continue
        index = [loaded.dof_names.index(d) for d in dofs]
        lines = scan_plan(dofs, rng[index], neutral[index], settings)
        found, scan = find_discontinuities(probe, lines, settings)
        check.discontinuities[m] = found
        check.scans[m] = scan
    return check
