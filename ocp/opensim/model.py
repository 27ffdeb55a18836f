"""An OpenSim ``.osim`` model as the toolkit sees it: its DOFs, ranges and muscles.

The DOFs are the model's independent coordinates: not locked, not prescribed, and not the
dependent coordinate of an enforced ``CoordinateCouplerConstraint`` (a coupled coordinate
follows its coupler function, ``scale_factor * f(independents)``, and its effect on a
muscle length is part of the derivative about the independent one). Locked and
prescribed coordinates stay at their default values; DOFs named in ``held_dofs`` are
held at neutral (0 clipped into the range, docs/spec.md section 0.3) and left out.
The muscles are the model's path actuators (``Muscle`` or plain ``PathActuator``).
Everything is read in the OpenSim worker process (``ocp.opensim.client``).
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ocp.model import ModelError
from ocp.opensim.client import WORKER, OpenSimInputError, worker

__all__ = ["AAH_MODEL", "OpenSimModel", "is_osim", "load_osim", "resolve_osim"]

BUNDLED = Path(__file__).resolve().parent.parent / "data" / "models"
#: the seed's arm-and-hand model (MIT licence, ocp/data/models/aah/README.md)
AAH_MODEL = BUNDLED / "aah" / "RightArmAndHand.osim"


def resolve_osim(source: str | Path) -> Path:
    """The file an ``.osim`` source names: the path itself when it exists, else a bundled
    model of that file name (``ocp/data/models/*/``, e.g. ``RightArmAndHand.osim``).

    Raises
    ------
    ModelError : neither exists, or the path is not a regular file.
    """
    path = Path(str(source)).expanduser()
    if path.is_file():
        return path.resolve()
    if path.exists():  # a folder, a FIFO (OpenSim's reader would wait forever), a device
        raise ModelError(f"model: OpenSim file {str(source)!r} is not a regular file")
    bundled = sorted(BUNDLED.glob(f"*/{path.name}"))
    if path.parent == Path(".") and bundled:
        return bundled[0]
    names = ", ".join(p.name for p in sorted(BUNDLED.glob("*/*.osim")))
    raise ModelError(
        f"model: OpenSim file {str(source)!r} does not exist (bundled .osim models: {names})"
    )


def is_osim(source: str | Path) -> bool:
    """True when ``source`` names an OpenSim model file (suffix ``.osim``)."""
    return Path(str(source)).suffix.lower() == ".osim"


def _neutral(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.where((lo <= 0) & (hi >= 0), 0.0, 0.5 * (lo + hi))


@dataclass
class OpenSimModel:
    """The DOFs and muscles of an ``.osim`` file.

    Attributes:
        name: the path as given.
        path: the resolved path of the file.
        dof_names, dof_range, neutral_posture: the sampled DOFs (independent
            coordinates, ``held_dofs`` removed), their ranges (rad or m) and neutral values.
        muscle_names, f_max: path actuators and their maximum isometric (optimal) force.
        held: values of the coordinates held fixed (``held_dofs`` at neutral).
        couplers: the enforced coordinate couplers (dependent, independent, function).
        locked: locked or prescribed coordinates (kept at their defaults).
        structural_dofs: per muscle, the DOFs that can change its length (the joints
            between its path's bodies and wrap objects, through the couplers); dL/dq is
            exactly 0 about the others.
        sha256: hash of the file; with the worker's source and ``opensim_version`` it
            keys the caches.
        opensim_version: the version of the opensim package that read the file.
    """

    name: str
    path: Path
    dof_names: list[str]
    dof_range: np.ndarray
    neutral_posture: np.ndarray
    muscle_names: list[str]
    f_max: np.ndarray
    held: dict[str, float] = field(default_factory=dict)
    couplers: list[dict] = field(default_factory=list)
    locked: list[str] = field(default_factory=list)
    structural_dofs: dict[str, list[str]] = field(default_factory=dict)
    sha256: str = ""
    opensim_version: str = ""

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
    def cache_key(self) -> str:
        """Name, file hash, held values, the worker's source and the opensim version: what
        the samples depend on."""
        worker_hash = hashlib.sha256(WORKER.read_bytes()).hexdigest()[:12]
        held = ",".join(f"{k}={v:.12g}" for k, v in sorted(self.held.items()))
        name = Path(self.name).name
        return f"{name}@{self.sha256[:16]}/{worker_hash}/opensim {self.opensim_version}/{held}"


def load_osim(
    source: str | Path, held_dofs: Sequence[str] = (), muscles: Sequence[str] | None = None
) -> OpenSimModel:
    """Read an ``.osim`` file's DOFs and muscles (in the OpenSim worker process).

    Parameters
    ----------
    source : path of the ``.osim`` file, or the file name of a bundled one
        (``resolve_osim``).
    held_dofs : independent coordinates to hold at neutral and leave out of the DOFs.
    muscles : the path actuators to keep (default: all); the others are left out.

    Returns
    -------
    OpenSimModel

    Raises
    ------
    ModelError : the file does not exist or is not a regular file, OpenSim cannot load it
        (the reason whole: not XML, empty, not an OpenSim model), it has no muscle, a held
        DOF is not an independent coordinate, or a muscle is not a path actuator of it.
    OpenSimInputError : opensim is not installed.
    """
    if not is_osim(source):
        raise ModelError(f"model: {str(source)!r} is not an OpenSim .osim file")
    path = resolve_osim(source)
    process = worker()  # OpenSimInputError: opensim is not installed
    try:
        info = process.request("describe", model=str(path))
    except OpenSimInputError as exc:
        raise ModelError(f"model: OpenSim file {str(source)!r} cannot be loaded: {exc}") from None
    if not info["muscles"]:  # was: "zero-size array to reduction operation" mid-run
        raise ModelError(
            f"model: OpenSim file {str(source)!r} has no muscles (no PathActuator in its "
            "ForceSet); allowed: a model with at least one muscle"
        )
    coords = info["coordinates"]
    free = [c for c in coords if not (c["locked"] or c["prescribed"] or c["dependent"])]
    names = [c["name"] for c in free]
    for h in held_dofs:
        if h not in names:
            raise ModelError(
                f"hold_dofs: {h!r} is not a DOF of {str(source)!r}; allowed: {', '.join(names)}"
            )
    rng = np.array([c["range"] for c in free], dtype=float).reshape(-1, 2)
    neutral = _neutral(rng[:, 0], rng[:, 1])
    keep = [k for k, n in enumerate(names) if n not in set(held_dofs)]
    held = {names[k]: float(neutral[k]) for k in range(len(names)) if names[k] in set(held_dofs)}
    kept = {names[k] for k in keep}
    available = info["muscles"]
    if muscles is None:
        chosen = available
    else:
        by_name = {m["name"]: m for m in available}
        for m in muscles:
            if m not in by_name:
                raise ModelError(f"muscles: unknown muscle {m!r}; allowed: {', '.join(by_name)}")
        chosen = [by_name[m] for m in muscles]
    return OpenSimModel(
        name=str(source),
        path=path,
        dof_names=[names[k] for k in keep],
        dof_range=rng[keep].copy(),
        neutral_posture=neutral[keep].copy(),
        muscle_names=[m["name"] for m in chosen],
        f_max=np.array([m["max_force"] for m in chosen], dtype=float),
        held=held,
        couplers=info["couplers"],
        locked=[c["name"] for c in coords if c["locked"] or c["prescribed"]],
        structural_dofs={m["name"]: [d for d in m["structural_dofs"] if d in kept] for m in chosen},
        sha256=info["sha256"],
        opensim_version=str(info.get("opensim_version", "")),
    )
