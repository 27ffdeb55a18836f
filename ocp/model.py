"""Load a musculoskeletal model and expose its DOFs, muscles and controlled DOFs.

The default is MyoHand from the ``myo-sim`` package (23 DOFs, 39 muscle-tendon units).
Any MJCF file whose actuators are tendon- or joint-driven muscles can be loaded by path.
Loading is quiet: MuJoCo's compile warning is captured (so no ``MUJOCO_LOG.TXT`` lands in
the user's working directory) and kept in ``MusculoskeletalModel.load_warnings``.
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
import pandas as pd

DEFAULT_MODEL = "myohand_r"
DATA_DIR = Path(__file__).parent / "data"


class ModelError(ValueError):
    """A model, DOF or muscle name that does not exist, or a posture out of range."""


@contextlib.contextmanager
def _captured_mujoco_warnings(sink: list[str]) -> Iterator[None]:
    """Route MuJoCo's C warnings and Python UserWarnings into ``sink`` for the duration."""
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(sink.append)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            yield
        sink.extend(str(w.message) for w in caught if str(w.message) not in sink)
    finally:
        mujoco.set_mju_user_warning(previous)


def _compile(source: str) -> tuple[mujoco.MjModel, list[str]]:
    messages: list[str] = []
    path = Path(source)
    if path.suffix == ".xml":
        if not path.is_file():
            raise ModelError(f"model: MJCF file {source!r} does not exist")
        with _captured_mujoco_warnings(messages):
            return mujoco.MjModel.from_xml_path(str(path)), messages
    import myo_sim

    known = sorted(set(myo_sim.FRAGMENT_SPEC_BUILDERS) | set(myo_sim.REGISTRY))
    if source not in known:
        raise ModelError(
            f"model: unknown model {source!r}; allowed: a path to an MJCF .xml file or one of "
            + ", ".join(known)
        )
    with _captured_mujoco_warnings(messages):
        return myo_sim.load_model(source), messages


@dataclass
class MusculoskeletalModel:
    """A compiled MuJoCo model with named DOFs and muscles.

    Attributes:
        name: registry name or file path it was loaded from.
        mj_model: the compiled ``mujoco.MjModel``.
        dof_names: joint names, one per DOF (hinge and slide joints only).
        dof_range: (n_dofs, 2) joint ranges in rad (or m).
        neutral_posture: (n_dofs,) 0 clipped into the range (docs/spec.md, section 0.3: 0, or the
            mid-range when 0 is outside the range).
        muscle_names: actuator names.
        f_max: (n_muscles,) peak isometric force from ``actuator_gainprm[:, 2]`` (N).
        controlled_dofs: names of the controlled DOFs (cDOFs).
        load_warnings: warnings MuJoCo printed while compiling.
    """

    name: str
    mj_model: mujoco.MjModel
    dof_names: list[str]
    dof_range: np.ndarray
    neutral_posture: np.ndarray
    muscle_names: list[str]
    f_max: np.ndarray
    controlled_dofs: list[str]
    load_warnings: list[str] = field(default_factory=list)

    @property
    def n_dofs(self) -> int:
        return len(self.dof_names)

    @property
    def n_muscles(self) -> int:
        return len(self.muscle_names)

    @property
    def range_of_motion(self) -> np.ndarray:
        """(n_dofs,) range of motion, hi - lo."""
        return self.dof_range[:, 1] - self.dof_range[:, 0]

    @property
    def controlled_index(self) -> np.ndarray:
        """Indices of the cDOFs in ``dof_names``."""
        return self.dof_index(self.controlled_dofs)

    def dof_index(self, names: Sequence[str]) -> np.ndarray:
        """Indices of DOFs by name; a one-line error lists the allowed names."""
        return _index(self.dof_names, names, "dof")

    def muscle_index(self, names: Sequence[str]) -> np.ndarray:
        """Indices of muscles by name; a one-line error lists the allowed names."""
        return _index(self.muscle_names, names, "muscle")

    def check_posture(self, q: np.ndarray, tolerance: float = 1e-9, field_name: str = "q") -> None:
        """Raise ``ModelError`` naming the first DOF of ``q`` (..., n_dofs) outside its range."""
        q = np.asarray(q, dtype=float)
        if q.shape[-1] != self.n_dofs:
            raise ModelError(f"{field_name}: expected {self.n_dofs} DOFs, got {q.shape[-1]}")
        if not np.all(np.isfinite(q)):
            raise ModelError(f"{field_name}: contains NaN or inf")
        lo, hi = self.dof_range[:, 0] - tolerance, self.dof_range[:, 1] + tolerance
        bad = np.nonzero(np.any((q < lo) | (q > hi), axis=tuple(range(q.ndim - 1))))[0]
        if bad.size:
            j = int(bad[0])
            worst = q[..., j].min() if np.any(q[..., j] < lo[j]) else q[..., j].max()
            raise ModelError(
                f"{field_name}: DOF {self.dof_names[j]!r} = {worst:.4g} is outside its range "
                f"[{self.dof_range[j, 0]:.4g}, {self.dof_range[j, 1]:.4g}]"
            )


def _index(all_names: list[str], names: Sequence[str], kind: str) -> np.ndarray:
    lookup = {n: i for i, n in enumerate(all_names)}
    out = []
    for n in names:
        if n not in lookup:
            raise ModelError(f"{kind}: unknown {kind} {n!r}; allowed: {', '.join(all_names)}")
        out.append(lookup[n])
    return np.asarray(out, dtype=int)


def dof_table(model_name: str = DEFAULT_MODEL) -> pd.DataFrame:
    """The DOF table shipped for a model: seed name, K*, controlled flag, a readable
    ``label`` for figures and reports (``data/``)."""
    path = DATA_DIR / f"dofs_{Path(model_name).stem}.csv"
    if not path.is_file():
        return pd.DataFrame(columns=["dof", "seed_name", "k_star_nm_per_rad", "controlled"])
    return pd.read_csv(path)


def load_model(
    source: str = DEFAULT_MODEL, controlled_dofs: Sequence[str] | None = None
) -> MusculoskeletalModel:
    """Load MyoHand (default), another ``myo_sim`` model, or an MJCF file by path.

    ``controlled_dofs`` defaults to the cDOFs marked in the model's DOF table (the 8 of
    docs/spec.md, section 0.3, for MyoHand), or all DOFs when the model has no table.
    """
    mj_model, messages = _compile(str(source))
    jnt_types = set(int(t) for t in mj_model.jnt_type)
    allowed = {int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)}
    if not jnt_types <= allowed or mj_model.nq != mj_model.nv:
        raise ModelError(f"model: {source!r} has free or ball joints; only hinge/slide supported")
    dof_names = [
        mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(mj_model.njnt)
    ]
    dof_range = np.array(mj_model.jnt_range, dtype=float).copy()
    unlimited = ~np.asarray(mj_model.jnt_limited, dtype=bool)
    if np.any(unlimited):
        names = [dof_names[j] for j in np.nonzero(unlimited)[0]]
        raise ModelError(f"model: DOFs without a range are not supported: {', '.join(names)}")
    neutral = np.where((dof_range[:, 0] <= 0) & (dof_range[:, 1] >= 0), 0.0, dof_range.mean(axis=1))
    muscle_names = [
        mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in range(mj_model.nu)
    ]
    table = dof_table(str(source))
    if controlled_dofs is None:
        controlled = (
            table.loc[table["controlled"].astype(bool), "dof"].tolist() if len(table) else []
        )
        controlled = controlled or list(dof_names)
    else:
        controlled = list(controlled_dofs)
        if not controlled:
            raise ModelError("controlled_dofs: empty list; give at least one DOF name")
    model = MusculoskeletalModel(
        name=str(source),
        mj_model=mj_model,
        dof_names=dof_names,
        dof_range=dof_range,
        neutral_posture=neutral,
        muscle_names=muscle_names,
        f_max=np.array(mj_model.actuator_gainprm[:, 2], dtype=float).copy(),
        controlled_dofs=controlled,
        load_warnings=messages,
    )
    model.dof_index(controlled)  # validates the names
    return model
