"""``movements:`` entries of an experiment: library movements and joint-angle files.

An entry is a library movement (``grasp``, ``grasp/pronated``, or ``all`` alone, see
``ocp.movements.movement_keys``), the path of a joint-angle file (``elbow.mot``,
``trial.sto``, ``angles.csv``), or a mapping with the fields of
``ocp.movements.joint_angles.JointAngleFile`` (columns, time windows, out-of-range choice, ...).
Every entry becomes one or more desired ``ocp.movements.Trajectory`` by its key: the
library's ``name/variant``, or the file's ``name`` / ``name/window``.
"""

from __future__ import annotations

from pathlib import PurePosixPath
from typing import Annotated, Any

from pydantic import BeforeValidator, Discriminator, Tag

from ocp.model import ModelError, MusculoskeletalModel
from ocp.movements.joint_angles import JointAngleError, JointAngleFile, is_joint_angle_path
from ocp.movements.library import Trajectory, build_movement, movement_keys

__all__ = [
    "MovementEntry",
    "MovementEntryField",
    "build_movements",
    "file_controlled_dofs",
    "movement_entry_keys",
    "parse_movement_entry",
]

MovementEntry = str | JointAngleFile


def parse_movement_entry(value: Any) -> Any:
    """A ``movements:`` entry as written, before validation: a path to a joint-angle file
    becomes ``{"file": path}`` (validated as ``JointAngleFile``); anything else is
    returned as it is (a library name, or a mapping validated as ``JointAngleFile``).

    Parameters
    ----------
    value : Any
        The entry from YAML or Python.

    Returns
    -------
    Any
        ``{"file": value}`` for a string ending in .mot, .sto or .csv, else ``value``.
    """
    if isinstance(value, str) and is_joint_angle_path(value):
        return {"file": value}
    return value


def _path_like(entry: str, field: str | None) -> ModelError | None:
    """The error for a library entry that is written as a file path (``f/elbow.txt``,
    ``trial.trc``, ``/data/a/b``) but is not a joint-angle file: without this it was
    reported as the unknown movement ``'f'``. None for a library-like name."""
    suffix = PurePosixPath(entry).suffix
    if not (suffix or entry.count("/") > 1 or entry.startswith(("/", "~", "."))):
        return None
    where = f"{field}: " if field else ""
    what = f"the file type {suffix!r} is not" if suffix else "a path without a file type is not"
    return ModelError(
        f"{where}{entry!r}: {what} a joint-angle file; allowed: a .mot, .sto or .csv file, or "
        "a library movement name[/variant]"
    )


def _entry_kind(value: Any) -> str:
    return "file" if isinstance(value, (dict, JointAngleFile)) else "library"


MovementEntryField = Annotated[
    Annotated[str, Tag("library")] | Annotated[JointAngleFile, Tag("file")],
    Discriminator(_entry_kind),
    BeforeValidator(parse_movement_entry),
]
"""A ``movements:`` entry in a pydantic config: a library name (str), or a file path or
mapping validated as ``JointAngleFile`` (its errors are named ``movements.<i>.file.<field>``)."""


def _split(entries: list[MovementEntry]) -> tuple[list[str], list[JointAngleFile]]:
    return (
        [e for e in entries if isinstance(e, str)],
        [e for e in entries if isinstance(e, JointAngleFile)],
    )


def movement_entry_keys(entries: list[MovementEntry], field: str | None = "movements") -> list[str]:
    """The movement keys of ``entries`` in order, without reading any file.

    Parameters
    ----------
    entries : list of str or JointAngleFile
        Library entries (``movement_keys``) and joint-angle files (``JointAngleFile.keys``).
    field : str or None
        The config field named in messages.

    Returns
    -------
    list of str
        ``name/variant`` per library entry, ``name`` or ``name/window`` per file movement.

    Raises
    ------
    ModelError
        An unknown library movement or variant, an entry written as a path that is not a
        joint-angle file (``f/elbow.txt``), or two entries giving the same key.
    """
    library, _ = _split(entries)
    keys: list[str] = []
    for entry in entries:
        if isinstance(entry, JointAngleFile):
            keys.extend(entry.keys())
            continue
        path_like = _path_like(entry, field)
        if path_like is not None:
            raise path_like
        # 'all' expands only when it is the one library entry
        keys.extend(movement_keys(["all"] if library == ["all"] else [entry], field))
    seen = set()
    for key in keys:
        if key in seen:
            where = f"{field}: " if field else ""
            raise ModelError(
                f"{where}movement {key!r} is given twice; give a file entry its own name"
            )
        seen.add(key)
    return keys


def build_movements(
    model: MusculoskeletalModel,
    entries: list[MovementEntry],
    field: str | None = "movements",
) -> dict[str, Trajectory]:
    """Every desired trajectory of ``entries`` on ``model``, by key.

    Parameters
    ----------
    model : MusculoskeletalModel
        The model.
    entries : list of str or JointAngleFile
        The ``movements:`` entries.
    field : str or None
        The config field named in messages.

    Returns
    -------
    dict
        ``{key: Trajectory}`` in the order of ``movement_entry_keys``; library movements
        at the library's rate (``build_movement``), files by ``JointAngleFile.trajectories``.

    Raises
    ------
    ModelError
        An unknown movement, a duplicate key; ``JointAngleError`` for a bad file.
    """
    keys = movement_entry_keys(entries, field)
    built: dict[str, Trajectory] = {}
    library, files = _split(entries)
    if library:
        for key in movement_keys(library, field):
            built[key] = build_movement(model, *key.split("/", 1))
    for entry in files:
        built.update(entry.trajectories(model))
    return {key: built[key] for key in keys}


def file_controlled_dofs(
    model: MusculoskeletalModel,
    entries: list[MovementEntry],
    trajectories: dict[str, Trajectory],
) -> dict[str, list[str]]:
    """The default cDOFs of each file movement: the DOFs that move in any movement of its
    file entry (``Trajectory.moving_dofs``), in the model's DOF order.

    Parameters
    ----------
    model : MusculoskeletalModel
        Gives the DOF order.
    entries : list of str or JointAngleFile
        The ``movements:`` entries; library entries are skipped.
    trajectories : dict
        ``build_movements(model, entries)``.

    Returns
    -------
    dict
        ``{key: [DOF, ...]}`` for every movement of a file entry.

    Raises
    ------
    JointAngleError
        A file in which no column moves (nothing to control).
    """
    out: dict[str, list[str]] = {}
    for entry in _split(entries)[1]:
        moving = {d for key in entry.keys() for d in trajectories[key].moving_dofs}
        if not moving:
            raise JointAngleError(
                f"{entry.file}: no column moves by more than {entry.moving_threshold_pct_rom:g}% "
                "of its range of motion; give controlled_dofs"
            )
        out.update({key: [d for d in model.dof_names if d in moving] for key in entry.keys()})
    return out
