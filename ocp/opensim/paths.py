"""Discontinuities of an OpenSim model's muscle paths: where a path jumps, bends, or
switches wrap objects (docs/opensim.md, "Muscle-path discontinuities").

``check_paths`` scans every muscle over the DOFs it structurally spans (the joints
between the bodies of its path points and wrap objects, through the couplers: the exact
set of DOFs that can change its length) with the line scans of
``ocp.path_discontinuities`` (1 degree along each line, base postures on a 3-level grid
of the other DOFs). OpenSim runs in the worker process: ``path_states`` gives each
posture's length and, from ``GeometryPath.getCurrentPath``, which of the muscle's
PathWraps are part of the path and where its two wrap points lie in the wrap object's
body frame. Every other DOF of the model is held at neutral, as the polynomials hold it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np

from ocp.opensim.client import worker
from ocp.opensim.model import OpenSimModel, load_osim
from ocp.path_check import PathCheck
from ocp.path_discontinuities import (
    Lines,
    PathStates,
    ScanSettings,
    find_discontinuities,
    scan_plan,
)

__all__ = [
    "OpenSimPathProbe",
    "check_paths",
    "default_posture",
    "muscle_dofs",
]


class OpenSimPathProbe:
    """One muscle's path in the OpenSim worker (a ``PathProbe``).

    Parameters
    ----------
    model : the model (``load_osim``).
    muscle : the muscle.
    dofs : the DOFs a posture gives (in this order); every other DOF of ``model`` is
        held at ``held`` or else at neutral, ``model.held`` as loaded.
    wraps : the muscle's PathWraps (``path_wraps`` of the worker): their wrap objects
        name the columns of the states.
    conditional_points : the names of its conditional path points.
    edits : wrap-object and PathWrap changes applied to the muscle's reduced model
        (``ocp.opensim.path_repair``).
    held : values for DOFs not in ``dofs`` (default: neutral).
    """

    def __init__(
        self,
        model: OpenSimModel,
        muscle: str,
        dofs: Sequence[str],
        wraps: Sequence[dict],
        edits: Sequence[dict] = (),
        held: dict[str, float] | None = None,
        conditional_points: Sequence[str] = (),
    ) -> None:
        self.model = model
        self.muscle = muscle
        self.dof_names = list(dofs)
        self.wrap_names = [w["wrap_object"] for w in wraps]
        self.point_names = list(conditional_points)
        self.edits = [dict(e) for e in edits]
        neutral = dict(zip(model.dof_names, map(float, model.neutral_posture), strict=True))
        fixed = {**neutral, **(held or {})}
        self.held = {
            **dict(model.held),
            **{n: v for n, v in fixed.items() if n not in set(self.dof_names)},
        }
        self.evaluations = 0

    def states(self, q: np.ndarray) -> PathStates:
        """Lengths and wrap states at postures q (N, len(dof_names))."""
        q = np.asarray(q, dtype=float)
        q = q[None, :] if q.ndim == 1 else q
        w = worker()
        out = str(w.file("path_states"))
        w.request(
            "path_states",
            model=str(self.model.path),
            muscles=[self.muscle],
            dofs=self.dof_names,
            held=self.held,
            postures=w.save("postures", q=q),
            output=out,
            edits=self.edits,
        )
        arrays = w.load(out)
        n_w = len(self.wrap_names)
        self.evaluations += len(q)
        return PathStates(
            arrays["lengths"][:, 0],
            arrays["active"][:, 0, :n_w].astype(bool),
            arrays["tangents"][:, 0, :n_w],
            arrays["arc"][:, 0, :n_w],
            arrays["conditional"][:, 0, : len(self.point_names)].astype(bool),
        )


def muscle_dofs(model: OpenSimModel, muscle: str) -> list[str]:
    """The DOFs of ``model`` that can change ``muscle``'s length (its structural DOFs, in
    the model's DOF order)."""
    spanned = set(model.structural_dofs.get(muscle, []))
    return [d for d in model.dof_names if d in spanned]


def default_posture(model: OpenSimModel) -> dict[str, float]:
    """Every independent coordinate of ``model``'s file at its default value."""
    info = worker().request("describe", model=str(model.path))
    return {
        c["name"]: float(c["default"])
        for c in info["coordinates"]
        if not (c["locked"] or c["prescribed"] or c["dependent"])
    }


def _as_model(
    model: str | Path | OpenSimModel, hold_dofs: Sequence[str], muscles: Sequence[str] | None
) -> OpenSimModel:
    if isinstance(model, OpenSimModel):
        return model
    return load_osim(model, hold_dofs, muscles)


def check_paths(
    model: str | Path | OpenSimModel,
    muscles: Sequence[str] | None = None,
    hold_dofs: Sequence[str] = (),
    settings: ScanSettings = ScanSettings(),
    progress: Callable[[list[str]], Iterable[str]] | None = None,
) -> PathCheck:
    """Find the discontinuities of an OpenSim model's muscle paths.

    Parameters
    ----------
    model : an ``.osim`` file (a path, or the name of a bundled model such as
        ``RightArmAndHand.osim``), or a loaded ``OpenSimModel``.
    muscles : the muscles to check (default: every path actuator).
    hold_dofs : DOFs held at neutral and not scanned (as ``sampling.hold_dofs``).
    settings : the scan's resolution and tolerances (``ScanSettings``; the module
        docstring of ``ocp.path_discontinuities`` justifies the defaults).
    progress : wraps the list of muscles (a progress bar); called once.

    Returns
    -------
    PathCheck
        ``wraps`` is the worker's ``path_wraps`` reply (per muscle its PathWraps and
        conditional path points, every wrap object's properties, the lengths at the
        default pose); ``table()``: one row per discontinuity (muscle, kind, the DOF it
        lies across and the posture, jump and moment-arm step in mm, the wrap object
        whose state changes and how, the conditional path point that joins or leaves,
        the wrap objects active on either side); ``summary()``: one row per muscle.

    Raises
    ------
    ModelError : the file cannot be loaded, or a muscle or DOF name is not in it.
    OpenSimInputError : opensim is not installed.
    """
    loaded = _as_model(model, hold_dofs, muscles)
    names = list(loaded.muscle_names if muscles is None else muscles)
    wraps = worker().request("path_wraps", model=str(loaded.path), muscles=names)
    check = PathCheck(loaded, settings, {}, {}, {}, wraps)
    for m in progress(names) if progress is not None else names:
        dofs = muscle_dofs(loaded, m)
        check.dofs[m] = dofs
        if not dofs:
            check.discontinuities[m] = []
            continue
        index = [loaded.dof_names.index(d) for d in dofs]
        lines: Lines = scan_plan(
            dofs, loaded.dof_range[index], loaded.neutral_posture[index], settings
        )
        info = wraps["muscles"][m]
        points = [p["name"] for p in info["conditional_points"]]
        probe = OpenSimPathProbe(loaded, m, dofs, info["wraps"], conditional_points=points)
        found, scan = find_discontinuities(probe, lines, settings)
        check.discontinuities[m] = found
        check.scans[m] = scan
    return check
