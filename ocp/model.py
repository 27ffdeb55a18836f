"""Load a musculoskeletal model and expose its DOFs, muscles and DOF roles.

The default is MyoHand from the ``myo-sim`` package (23 DOFs, 39 muscle-tendon units).
Any other ``myo-sim`` model name (``myoarm_r``: 38 DOFs, 63 muscles; ``myoelbow``: 1 DOF,
6 muscles) or any MJCF file whose actuators are tendon- or joint-driven muscles can be
loaded. Loading is quiet: MuJoCo's compile warning is captured (so no ``MUJOCO_LOG.TXT``
lands in the user's working directory) and kept in ``MusculoskeletalModel.load_warnings``.

The DOF table (``derive_dof_table``; ``dof_table`` reads a shipped one) is derived for any
model by these rules (docs/model.md):

- a DOF maps to a seed DOF (Table 3-2, ``data/seed_dofs_ch3.csv``) when its joint name
  without the side suffix (``_r``/``_l``) is the seed DOF's MyoHand joint
  (``pro_sup_r`` and ``pro_sup`` -> ``ra_wr_s_p``); it then carries the seed's K* and cDOF
  flag;
- controlled DOFs default to the seed cDOFs present in the model, or to every DOF that
  is neither held nor driven by an equality constraint when there is none;
- held DOFs default to every DOF outside the kinematic subtree of the most proximal seed
  DOF (on ``myoarm_r``: the 14 shoulder DOFs and the elbow), none when the model has no
  seed DOF. They are locked at ``held_posture`` (``neutral``, a keyframe of the model, or a
  mapping of DOF values);
- a shipped ``data/dofs_<model>.csv`` or a user CSV (``dof_table=``) overrides the
  derived values row by row (columns ``dof`` plus any of ``seed_name``,
  ``k_star_nm_per_rad``, ``controlled``, ``held``).

DOF names given by the user resolve exactly, or by their name without side suffix
(``cmc_flexion_r`` on ``myoarm_r`` is its ``cmc_flexion``), so the bundled movement
library, written in MyoHand names, applies to every model carrying the same hand.
"""

from __future__ import annotations

import contextlib
import copy
import functools
import hashlib
import importlib.metadata
import warnings
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import overload

import mujoco
import numpy as np
import pandas as pd

from ocp.errors import InputError

DEFAULT_MODEL = "myohand_r"
DATA_DIR = Path(__file__).parent / "data"
SEED_DOFS = DATA_DIR / "seed_dofs_ch3.csv"
DOF_COLUMNS = [
    "dof",
    "seed_id",
    "seed_name",
    "seed_description",
    "k_star_nm_per_rad",
    "controlled",
    "held",
]


class ModelError(InputError):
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


@functools.cache
def _compiled_myo_sim(source: str) -> tuple[mujoco.MjModel, tuple[str, ...]]:
    """A ``myo_sim`` model composed and compiled (about 0.8 s for MyoHand), memoised per
    process; callers take a copy."""
    import myo_sim

    messages: list[str] = []
    with _captured_mujoco_warnings(messages):
        model = myo_sim.load_model(source)
    return model, tuple(messages)


def _compile(source: str) -> tuple[mujoco.MjModel, list[str]]:
    """The compiled model of ``source`` and MuJoCo's compile warnings. A ``myo_sim`` model
    is composed and compiled once per process (about 0.8 s for MyoHand) and every call
    gets its own copy (``mj_copyModel``), so a caller may change its copy."""
    messages: list[str] = []
    path = Path(source)
    if path.suffix == ".xml":
        if not path.is_file():
            if path.exists():  # a folder, a FIFO (reading it would wait forever), a device
                raise ModelError(f"model: MJCF file {source!r} is not a regular file")
            raise ModelError(f"model: MJCF file {source!r} does not exist")
        try:
            with _captured_mujoco_warnings(messages):
                # by its absolute path: MuJoCo 3 joins a nested include's path onto a
                # relative main path twice ('inc/parts/inc/parts/tendons.xml')
                return mujoco.MjModel.from_xml_path(str(path.resolve())), messages
        except ValueError as exc:  # MuJoCo's parse and compile errors, over several lines
            reason = " ".join(str(exc).split()) or type(exc).__name__
            raise ModelError(f"model: MJCF file {source!r}: {reason}") from None

    known = myo_sim_model_names()
    if source not in known:
        raise ModelError(
            f"model: unknown model {source!r}; allowed: a path to an MJCF .xml file or one of "
            + ", ".join(known)
        )
    compiled, compile_warnings = _compiled_myo_sim(source)
    return copy.copy(compiled), list(compile_warnings)


def _same_compiled_model(a: mujoco.MjModel, b: mujoco.MjModel) -> bool:
    """Whether two compiled models are the same model: every array of ``MjModel`` (sizes,
    geometry, tendons, actuators, their gains, the name buffer) is equal."""
    for name in dir(a):
        if name.startswith("_"):
            continue
        try:
            x, y = getattr(a, name), getattr(b, name)
        except Exception:  # noqa: BLE001 - an attribute that cannot be read is not compared
            continue
        if isinstance(x, np.ndarray):
            if not (isinstance(y, np.ndarray) and np.array_equal(x, y)):
                return False
        elif isinstance(x, (int, float, str)) and x != y:
            return False
    return True


def shipped_model_name(source: str, mj_model: mujoco.MjModel | None = None) -> str | None:
    """The ``myo_sim`` model whose shipped tables (``data/muscles_<name>.csv``,
    ``data/dofs_<name>.csv``) apply to the model loaded from ``source``, or None.

    A shipped table belongs to the shipped model, identified by its content, never by a
    file name: a ``myo_sim`` model name gets its own tables, and an MJCF file gets them
    only when it compiles to exactly that model (a user's ``myoarm_r.xml`` with forces
    x10 derives its own; issue 26 item 3).

    Parameters
    ----------
    source
        A ``myo_sim`` model name or an MJCF path.
    mj_model
        The compiled model of ``source`` (compiled here when None and ``source`` is a
        path whose stem names a ``myo_sim`` model).

    Returns
    -------
    str or None
        The ``myo_sim`` name, or None (derive every table).
    """
    path = Path(source)
    if path.suffix != ".xml":
        return source if source in myo_sim_model_names() else None
    if path.stem not in myo_sim_model_names() or not path.is_file():
        return None
    if mj_model is None:
        mj_model = _compile(source)[0]
    return path.stem if _same_compiled_model(mj_model, _compiled_myo_sim(path.stem)[0]) else None


def model_content_key(mj_model: mujoco.MjModel) -> str:
    """What a compiled model's cached results depend on: the SHA-256 of the model itself
    (its MJB bytes, ``mujoco.mj_saveModel``: every array, tendon path and mesh) and the
    versions of mujoco and myo-sim that compiled it.

    A cache keyed on this refits when an MJCF file changes at the same path (a muscle
    added, a tendon site moved) or when a new myo-sim or mujoco composes the model
    differently, and never serves results of another model under the same name.

    Parameters
    ----------
    mj_model : the compiled model.

    Returns
    -------
    str : ``"<sha256 prefix>/mujoco <version>/myo-sim <version>"``.
    """
    buffer = np.zeros(mujoco.mj_sizeModel(mj_model), dtype=np.uint8)
    mujoco.mj_saveModel(mj_model, None, buffer)
    digest = hashlib.sha256(buffer.data).hexdigest()[:32]
    try:
        myo_sim_version = importlib.metadata.version("myo-sim")
    except importlib.metadata.PackageNotFoundError:
        myo_sim_version = "absent"
    return f"{digest}/mujoco {mujoco.__version__}/myo-sim {myo_sim_version}"


def source_content_key(source: str) -> str:
    """``model_content_key`` of the model ``source`` names (a myo-sim name or an MJCF
    path), compiled as ``load_model`` compiles it.

    Raises
    ------
    ModelError : an unknown model name or a missing MJCF file.
    """
    mj_model, _ = _compile(str(source))
    return model_content_key(mj_model)


def myo_sim_model_names() -> list[str]:
    """Every model name ``myo_sim.load_model`` accepts: its static registry, its composed
    models (``myoarm_r``, ``myohand_r``, ...) and their aliases.

    Returns
    -------
    list of str : sorted names.
    """
    import myo_sim
    from myo_sim.build.compose import ALIASES, MODEL_REGISTRY

    names = set(myo_sim.FRAGMENT_SPEC_BUILDERS) | set(myo_sim.REGISTRY)
    return sorted(names | set(MODEL_REGISTRY) | set(ALIASES))


def base_name(name: str) -> str:
    """A joint or muscle name without its side suffix: ``pro_sup_r`` -> ``pro_sup``.

    Parameters
    ----------
    name : the name.

    Returns
    -------
    str : ``name`` less a trailing ``_r`` or ``_l``.
    """
    return name[:-2] if name.endswith(("_r", "_l")) else name


@dataclass(frozen=True)
class JointCoupling:
    """A MuJoCo joint equality: q[dependent] = q0_d + sum_k c_k (q[independent] - q0_i)^k.

    Attributes
    ----------
    dependent, independent : DOF indices (independent is None for a fixed joint).
    coefficients : the five polynomial coefficients ``eq_data[:5]``.
    reference : (q0_dependent, q0_independent) from ``qpos0``.
    """

    dependent: int
    independent: int | None
    coefficients: tuple[float, ...]
    reference: tuple[float, float]

    def value(self, q_independent: np.ndarray | float) -> np.ndarray:
        """The dependent DOF's value for the independent one's (same shape)."""
        x = np.asarray(q_independent, dtype=float) - self.reference[1]
        if self.independent is None:
            x = np.zeros_like(x)
        return self.reference[0] + sum(c * x**k for k, c in enumerate(self.coefficients))


def _couplings(mj_model: mujoco.MjModel) -> list[JointCoupling]:
    out = []
    for e in range(mj_model.neq):
        if int(mj_model.eq_type[e]) != int(mujoco.mjtEq.mjEQ_JOINT) or not mj_model.eq_active0[e]:
            continue
        dep, ind = int(mj_model.eq_obj1id[e]), int(mj_model.eq_obj2id[e])
        dep_adr = int(mj_model.jnt_qposadr[dep])
        ind_adr = int(mj_model.jnt_qposadr[ind]) if ind >= 0 else None
        ref = (
            float(mj_model.qpos0[dep_adr]),
            float(mj_model.qpos0[ind_adr]) if ind_adr is not None else 0.0,
        )
        coefficients = tuple(float(c) for c in mj_model.eq_data[e, :5])
        out.append(JointCoupling(dep, ind if ind >= 0 else None, coefficients, ref))
    return out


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
        held_dofs: names of the DOFs locked at ``held_posture`` (never controlled).
        held_posture: (n_dofs,) ``neutral_posture`` with the held DOFs at the posture
            they are locked at (a keyframe's or the named values, else neutral).
        couplings: the model's joint equality constraints (``JointCoupling``).
        dofs: the DOF table (``derive_dof_table``), one row per DOF in model order.
        derived: memo of derived quantities (the K* rule's sums), filled on demand.
        shipped_name: the ``myo_sim`` model this is, by content, whose shipped tables
            apply (``shipped_model_name``); None for any other model.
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
    held_dofs: list[str] = field(default_factory=list)
    held_posture: np.ndarray | None = None
    couplings: list[JointCoupling] = field(default_factory=list)
    dofs: pd.DataFrame | None = field(default=None, repr=False)
    derived: dict = field(default_factory=dict, repr=False)
    shipped_name: str | None = None

    def __post_init__(self) -> None:
        if self.held_posture is None:
            self.held_posture = self.neutral_posture.copy()

    @property
    def cache_key(self) -> str:
        """The file or registry name and ``model_content_key`` of the compiled model: what
        cached samples and fits of this model depend on (not its name alone). Computed
        anew on each call (about 0.1 s on MyoHand), so a changed ``mj_model`` is seen."""
        return f"{Path(self.name).name}@{model_content_key(self.mj_model)}"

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

    @property
    def held_index(self) -> np.ndarray:
        """Indices of the held DOFs in ``dof_names``."""
        return self.dof_index(self.held_dofs)

    @overload
    def dof_index(self, names: str) -> int: ...

    @overload
    def dof_index(self, names: Sequence[str]) -> np.ndarray: ...

    def dof_index(self, names: str | Sequence[str]) -> int | np.ndarray:
        """Index of one DOF by name (``"flexion_r"``: an int), or indices of several (a list:
        an int array), exact or without side suffix (``cmc_flexion_r`` finds
        ``cmc_flexion``); a one-line ``ModelError`` lists the allowed names."""
        if isinstance(names, str):
            return int(_index(self.dof_names, [self.resolve_dof(names)], "dof")[0])
        return _index(self.dof_names, [self.resolve_dof(n) for n in names], "dof")

    def resolve_dof(self, name: str) -> str:
        """The model's DOF name for ``name``: itself, or the unique DOF with the same
        name without side suffix; ``name`` unchanged when there is none (so that
        ``dof_index`` reports it)."""
        if name in self.dof_names:
            return name
        matches = [d for d in self.dof_names if base_name(d) == base_name(name)]
        return matches[0] if len(matches) == 1 else name

    def apply_couplings(self, q: np.ndarray) -> np.ndarray:
        """``q`` (..., n_dofs) with every coupled DOF set from its independent DOF by the
        model's joint equalities (``JointCoupling.value``) and clipped into its range."""
        q = np.array(q, dtype=float, copy=True)
        for c in self.couplings:
            source = q[..., c.independent] if c.independent is not None else 0.0
            lo, hi = self.dof_range[c.dependent]
            q[..., c.dependent] = np.clip(c.value(source), lo, hi)
        return q

    @overload
    def muscle_index(self, names: str) -> int: ...

    @overload
    def muscle_index(self, names: Sequence[str]) -> np.ndarray: ...

    def muscle_index(self, names: str | Sequence[str]) -> int | np.ndarray:
        """Index of one muscle by name (an int), or indices of several (a list: an int
        array); a one-line ``ModelError`` lists the allowed names."""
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


def _index(all_names: list[str], names: str | Sequence[str], kind: str) -> int | np.ndarray:
    """The index of ``names`` (one name) or the int array of indices (a sequence) in
    ``all_names``; a name not there raises ``ModelError`` listing the allowed ones."""
    if isinstance(names, str):
        return int(_index(all_names, [names], kind)[0])
    lookup = {n: i for i, n in enumerate(all_names)}
    out = []
    for n in names:
        if n not in lookup:
            raise ModelError(f"{kind}: unknown {kind} {n!r}; allowed: {', '.join(all_names)}")
        out.append(lookup[n])
    return np.asarray(out, dtype=int)


def _distinct_dofs(
    field_name: str, given: Sequence[str], index: np.ndarray, dof_names: list[str]
) -> list[str]:
    """The DOF names at ``index`` (``given``, resolved); a ``ModelError`` naming
    ``field_name`` when two given names are one DOF (``flexion_r`` and its alias
    ``flexion``), which would give it two rows."""
    first: dict[int, str] = {}
    for name, i in zip(given, index.tolist(), strict=True):
        if i in first:
            raise ModelError(
                f"{field_name}: {first[i]!r} and {name!r} name the same DOF {dof_names[i]!r}; "
                "allowed: each DOF once"
            )
        first[i] = name
    return [dof_names[i] for i in index]


def dof_table(model_name: str = DEFAULT_MODEL) -> pd.DataFrame:
    """The DOF table shipped for a model: seed name, K*, controlled flag, a readable
    ``label`` for figures and reports (``data/``); empty for a model that is not a shipped
    one (``shipped_model_name``)."""
    shipped = shipped_model_name(str(model_name))
    path = DATA_DIR / f"dofs_{shipped}.csv"
    if shipped is None or not path.is_file():
        return pd.DataFrame(columns=["dof", "seed_name", "k_star_nm_per_rad", "controlled"])
    return pd.read_csv(path)


def _seed_rows(dof_names: list[str]) -> pd.DataFrame:
    """The seed mapping of ``dof_names`` (one row per DOF, NaN where there is no seed DOF)."""
    seed = pd.read_csv(SEED_DOFS)
    by_joint = {str(r.myohand_joint): r for r in seed.itertuples()}
    rows = []
    for d in dof_names:
        r = by_joint.get(base_name(d))
        rows.append(
            {
                "dof": d,
                "seed_id": float(r.id) if r is not None else np.nan,
                "seed_name": r.name if r is not None else "",
                "seed_description": r.description if r is not None else "",
                "k_star_nm_per_rad": float(r.k_star_nm_per_rad) if r is not None else np.nan,
                "controlled": bool(r is not None and r.controlled == "yes"),
            }
        )
    return pd.DataFrame(rows)


def _subtree_dofs(mj_model: mujoco.MjModel, root_body: int) -> set[int]:
    """Joint indices whose body lies in the subtree rooted at ``root_body``."""
    inside = set()
    for j in range(mj_model.njnt):
        b = int(mj_model.jnt_bodyid[j])
        while b > 0 and b != root_body:
            b = int(mj_model.body_parentid[b])
        if b == root_body:
            inside.add(j)
    return inside


def _flag(value: object, where: str) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    text = str(value).strip().lower()
    if text in ("true", "yes", "1", "1.0"):
        return True
    if text in ("false", "no", "0", "0.0", "", "nan"):
        return False
    raise ModelError(f"{where}: {value!r} is not allowed; use true/false or yes/no")


def derive_dof_table(
    mj_model: mujoco.MjModel, source: str, path: str | Path | None = None
) -> pd.DataFrame:
    """The DOF table of a compiled model by the rules of the module doc.

    Parameters
    ----------
    mj_model : the compiled model.
    source : the name or path it was loaded from (picks ``data/dofs_<name>.csv`` for a
        shipped model, by content: ``shipped_model_name``).
    path : a user DOF CSV overriding the derived and shipped values row by row.

    Returns
    -------
    pandas.DataFrame : columns ``DOF_COLUMNS`` plus ``k_star_from``
        (``seed table 3-2``, ``table`` for a shipped/user value, or ``rule`` where
        ``k_star_nm_per_rad`` is NaN and ``ocp.parameters.k_star`` applies the rule).

    Raises
    ------
    ModelError : a named ``path`` that is not a file, a row for an unknown DOF, a bad
        flag or a non-positive K*.
    """
    names = [
        mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(mj_model.njnt)
    ]
    table = _seed_rows(names)
    table["k_star_from"] = np.where(table["k_star_nm_per_rad"].notna(), "seed table 3-2", "rule")
    coupled = {c.dependent for c in _couplings(mj_model)}
    seeded = table.index[table["seed_name"] != ""].tolist()
    if seeded:
        proximal = min(seeded, key=lambda j: _depth(mj_model, int(mj_model.jnt_bodyid[j])))
        inside = _subtree_dofs(mj_model, int(mj_model.jnt_bodyid[proximal]))
        table["held"] = [j not in inside for j in range(len(names))]
    else:
        table["held"] = False
        table["controlled"] = [j not in coupled for j in range(len(names))]
    table.loc[table["held"], "controlled"] = False
    if path is not None and not Path(path).is_file():
        raise ModelError(f"dof_table: no such file {path}")
    name = shipped_model_name(source, mj_model)
    shipped = DATA_DIR / f"dofs_{name}.csv" if name is not None else None
    for override in [shipped if shipped is not None and shipped.is_file() else None, path]:
        if override is not None:
            table = _override(table, Path(override))
    return table


def _depth(mj_model: mujoco.MjModel, body: int) -> int:
    depth = 0
    while body > 0:
        body, depth = int(mj_model.body_parentid[body]), depth + 1
    return depth


def _override(table: pd.DataFrame, path: Path) -> pd.DataFrame:
    """``table`` with the values of the CSV at ``path`` written over it row by row."""
    user = pd.read_csv(path)
    if "dof" not in user.columns:
        raise ModelError(f"dof_table {path}: missing column 'dof'")
    table = table.set_index("dof")
    for row in user.to_dict("records"):
        d = str(row["dof"])
        if d not in table.index:
            raise ModelError(
                f"dof_table {path}: unknown dof {d!r}; allowed: {', '.join(table.index)}"
            )
        for col in ("seed_name", "seed_description", "label"):
            if col in row and isinstance(row[col], str):
                table.loc[d, col] = row[col]
        if "k_star_nm_per_rad" in row and pd.notna(row["k_star_nm_per_rad"]):
            value = float(row["k_star_nm_per_rad"])
            if not (np.isfinite(value) and value > 0):
                raise ModelError(
                    f"dof_table {path}: k_star_nm_per_rad of {d!r} is {value}; allowed: > 0"
                )
            if table.loc[d, "k_star_nm_per_rad"] != value or table.loc[d, "k_star_from"] != (
                "seed table 3-2"
            ):
                table.loc[d, "k_star_from"] = "table"
            table.loc[d, "k_star_nm_per_rad"] = value
        for col in ("controlled", "held"):
            if col in row and pd.notna(row[col]):
                table.loc[d, col] = _flag(row[col], f"dof_table {path}: {col} of {d!r}")
    return table.reset_index()


def _held_posture(model: MusculoskeletalModel, posture: str | Mapping[str, float]) -> np.ndarray:
    """The posture named by ``posture``: ``neutral``, a keyframe name, or DOF values."""
    mj_model, neutral = model.mj_model, model.neutral_posture
    if isinstance(posture, Mapping):
        q = neutral.copy()
        for d, v in posture.items():
            name = model.resolve_dof(str(d))
            if name not in model.dof_names:
                raise ModelError(
                    f"held_posture: unknown dof {d!r}; allowed: {', '.join(model.dof_names)}"
                )
            q[model.dof_names.index(name)] = float(v)
        return q
    if posture == "neutral":
        return neutral.copy()
    keys = [mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_KEY, k) for k in range(mj_model.nkey)]
    if posture not in keys:
        raise ModelError(
            f"held_posture: unknown posture {posture!r}; allowed: neutral, a mapping of DOF "
            "values" + ("".join(f", {k}" for k in keys if k))
        )
    return np.array(mj_model.key_qpos[keys.index(posture)], dtype=float)


def _check_muscle_actuators(mj_model: mujoco.MjModel, source: str) -> None:
    """Every actuator of the model must be a named muscle (MuJoCo ``<muscle>``, or
    ``<general>`` with muscle dynamics, gain and bias): the toolkit reads Fmax from
    ``actuator_gainprm[:, 2]`` and the Hill model needs muscles. A motor gave "Parameter
    value must be real." after three RuntimeWarnings (issue 26 item 13).

    Raises
    ------
    ModelError
        A model without actuators, an actuator that is not a muscle, or one without a name.
    """
    if mj_model.nu == 0:
        raise ModelError(
            f"model: {source!r} has no actuators; allowed: a model whose actuators are muscles"
        )
    muscle = (
        (mj_model.actuator_dyntype == int(mujoco.mjtDyn.mjDYN_MUSCLE))
        & (mj_model.actuator_gaintype == int(mujoco.mjtGain.mjGAIN_MUSCLE))
        & (mj_model.actuator_biastype == int(mujoco.mjtBias.mjBIAS_MUSCLE))
    )
    for a in range(mj_model.nu):
        name = mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_ACTUATOR, a)
        label = repr(name) if name else f"number {a} (unnamed)"
        if not muscle[a]:
            raise ModelError(
                f"model: {source!r}: actuator {label} is not a muscle; allowed: a model whose "
                "actuators are all muscles (MuJoCo <muscle>, or <general> with muscle "
                "dyntype, gaintype and biastype)"
            )
        if not name:
            raise ModelError(
                f"model: {source!r}: muscle {label} has no name; allowed: named muscles"
            )


def load_model(
    source: str = DEFAULT_MODEL,
    controlled_dofs: Sequence[str] | None = None,
    held_dofs: Sequence[str] | None = None,
    held_posture: str | Mapping[str, float] = "neutral",
    dof_table_path: str | Path | None = None,
) -> MusculoskeletalModel:
    """Load MyoHand (default), another ``myo_sim`` model, or an MJCF file by path.

    Parameters
    ----------
    source : a ``myo_sim`` model name (``myo_sim_model_names``) or a path to an ``.xml``.
    controlled_dofs : the cDOFs (default: the DOF table's, the 8 of docs/spec.md,
        section 0.3, for MyoHand and myoarm_r; every free DOF for a model without seed DOF).
    held_dofs : DOFs locked at ``held_posture`` (default: the DOF table's; on myoarm_r
        the shoulder and elbow). An explicit list replaces the default.
    held_posture : ``"neutral"``, a keyframe name of the model, or {dof: value}.
    dof_table_path : a user DOF CSV (``derive_dof_table``).

    Returns
    -------
    MusculoskeletalModel

    Raises
    ------
    ModelError : an unknown model, DOF or posture; a DOF both controlled and held; a
        controlled DOF driven by an equality constraint; a held posture out of range.
    """
    mj_model, messages = _compile(str(source))
    _check_muscle_actuators(mj_model, str(source))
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
    table = derive_dof_table(mj_model, str(source), dof_table_path)
    model = MusculoskeletalModel(
        name=str(source),
        mj_model=mj_model,
        dof_names=dof_names,
        dof_range=dof_range,
        neutral_posture=neutral,
        muscle_names=muscle_names,
        f_max=np.array(mj_model.actuator_gainprm[:, 2], dtype=float).copy(),
        controlled_dofs=[],
        load_warnings=messages,
        couplings=_couplings(mj_model),
        shipped_name=shipped_model_name(str(source), mj_model),
    )
    model.neutral_posture = model.apply_couplings(neutral)
    if held_dofs is None:
        held = table.loc[table["held"].astype(bool), "dof"].tolist()
    else:
        held = _distinct_dofs("held_dofs", held_dofs, model.dof_index(held_dofs), dof_names)
    if controlled_dofs is None:
        controlled = table.loc[table["controlled"].astype(bool), "dof"].tolist()
        controlled = [d for d in controlled if d not in held]
        if not controlled:
            coupled = {dof_names[c.dependent] for c in model.couplings}
            controlled = [d for d in dof_names if d not in held and d not in coupled]
    else:
        if not list(controlled_dofs):
            raise ModelError("controlled_dofs: empty list; give at least one DOF name")
        index = model.dof_index(controlled_dofs)
        controlled = _distinct_dofs("controlled_dofs", controlled_dofs, index, dof_names)
    both = [d for d in controlled if d in held]
    if both:
        raise ModelError(f"held_dofs: DOF {both[0]!r} is also controlled; a DOF has one role")
    coupled = [
        dof_names[c.dependent] for c in model.couplings if dof_names[c.dependent] in controlled
    ]
    if coupled:
        raise ModelError(
            f"controlled_dofs: DOF {coupled[0]!r} follows another by an equality constraint; "
            "it cannot be controlled"
        )
    model.controlled_dofs, model.held_dofs = controlled, held
    named = _held_posture(model, held_posture)
    if isinstance(held_posture, Mapping):
        loose = [model.resolve_dof(str(d)) for d in held_posture]
        loose = [d for d in loose if d not in held]
        if loose:
            raise ModelError(f"held_posture: DOF {loose[0]!r} is not held; name held DOFs only")
    posture = model.neutral_posture.copy()
    posture[model.dof_index(held)] = named[model.dof_index(held)]
    posture = model.apply_couplings(posture)
    model.check_posture(posture, field_name="held_posture")
    model.held_posture = posture
    table["controlled"] = table["dof"].isin(controlled)
    table["held"] = table["dof"].isin(held)
    model.dofs = table
    return model
