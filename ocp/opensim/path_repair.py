"""Repair of an OpenSim model's muscle-path discontinuities by a bounded search over the
wrap objects involved (docs/opensim.md, "Muscle-path discontinuities").

For each muscle that ``check_paths`` flags, ``repair_paths`` tries one property change at
a time on each of the muscle's wrap objects (those involved in its discontinuities
first; ``candidate_edits``): the quadrant, the size (cylinder and sphere radius,
ellipsoid dimensions, torus radii, by 15 factors from 0.5 to 1.5, finest (1%) near 1
so that a change can stay within the default-pose tolerance), the cylinder's length, the
PathWrap's method and its range of path points, or the wrap object switched off. Where
the length jumps because a conditional path point joins or leaves the path (AAH's BIClong,
BICshort and PT about ``ra_wr_sup_pro``), the candidate is that point's range widened to
its coordinate's whole range: the point then stays on the path on both sides, so the path
keeps the branch it follows where the point is active (``point_edits``). A
candidate is kept only if

- the muscle's length at the model's default pose changes by at most
  ``RepairTolerances.length`` (1 mm), and
- its moment-arm profile on the continuous region changes by at most
  ``RepairTolerances.moment_arm`` (5%) of the muscle's max |dL/dq| about each DOF: on
  every scan line, the longest piece between the original's length jumps (the branch
  the path follows over most of the line), one sample interval either side of every
  discontinuity left out.

Of the kept candidates the one leaving the fewest discontinuities on the test lines (the
lines that cross one, at most ``test_lines`` of them, and the neutral line of every
DOF) wins, then the smallest moment-arm change; it is applied and the search repeats
with it in place, at most once per wrap object of the muscle (a second wrap object may
hold the rest). A muscle whose test lines end free of discontinuities is scanned again on
all its lines; it is repaired when that full scan finds nothing and the tolerances hold
there too. Otherwise it is left unchanged and the reason is reported.

Wrap objects shared by several muscles (AAH's ``RA_Elbow_PT_ECRL`` is on the paths of
seven) are never changed in place: a repaired muscle gets its own copy,
``<object>_<muscle>``, on the same body, so every other muscle's path stays exactly as
it was and two repairs never conflict (checking every user of a changed shared object
instead would let one muscle's repair be refused for another's sake). The cost is one
more wrap object per repaired muscle.

The repaired model is written beside the original, never over it (``<name>_repaired.osim``
by default), through a temporary file renamed into place once OpenSim has loaded it and
every muscle's default-pose length has been compared with the original's.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ocp.errors import InputError
from ocp.opensim.client import worker
from ocp.opensim.model import OpenSimModel, load_osim, resolve_osim
from ocp.opensim.paths import OpenSimPathProbe, check_paths, default_posture
from ocp.path_check import PathCheck
from ocp.path_discontinuities import (
    Discontinuity,
    Lines,
    LineScan,
    ScanSettings,
    find_discontinuities,
    scan_lines,
)

__all__ = [
    "CANDIDATE_COLUMNS",
    "DIFF_COLUMNS",
    "MUSCLE_COLUMNS",
    "MuscleRepair",
    "PathRepair",
    "RepairTolerances",
    "WrapEdit",
    "candidate_edits",
    "continuous_region",
    "moment_arm_change",
    "point_edits",
    "repair_paths",
    "repaired_name",
]

#: the columns of ``PathRepair.diff``, in order
DIFF_COLUMNS = (
    "muscle",
    "wrap_object",
    "path_wrap",
    "path_point",
    "property",
    "before",
    "after",
    "written_as",
    "default_length_change_mm",
    "worst_moment_arm_change_pct",
)
#: the columns of ``PathRepair.candidates``, in order
CANDIDATE_COLUMNS = (
    "muscle",
    "edits",
    "scan",
    "default_length_change_mm",
    "worst_moment_arm_change_pct",
    "discontinuities_left",
)
#: the columns of ``PathRepair.muscle_table``, in order
MUSCLE_COLUMNS = (
    "muscle",
    "status",
    "discontinuities_before",
    "discontinuities_after",
    "default_length_change_mm",
    "worst_moment_arm_change_pct",
    "candidates_tried",
    "edits",
    "reason",
)

SIZE_FACTORS = (0.5, 0.7, 0.8, 0.9, 0.95, 0.97, 0.98, 0.99, 1.01, 1.02, 1.03, 1.05, 1.1, 1.2, 1.5)
LENGTH_FACTORS = (0.5, 2.0)
QUADRANTS = {
    "WrapCylinder": ("all", "+x", "-x", "+y", "-y"),
    "WrapSphere": ("all", "+x", "-x", "+y", "-y", "+z", "-z"),
    "WrapEllipsoid": ("all", "+x", "-x", "+y", "-y", "+z", "-z"),
}
METHODS = ("hybrid", "midpoint", "axial")


@dataclass(frozen=True)
class RepairTolerances:
    """What a repair may change.

    Attributes:
        length: the most the muscle's length at the default pose may change (m; 1 mm).
        moment_arm: the most its moment-arm profile on the continuous region may change,
            as a fraction of its max |dL/dq| about each DOF there (5%).
        test_lines: the most lines crossing a discontinuity that each candidate is
            scanned on (spread over them; the neutral line of every DOF is added).
        confirm: the most winning candidates confirmed by a full scan before a muscle is
            left unchanged.
    """

    length: float = 1e-3
    moment_arm: float = 0.05
    test_lines: int = 16
    confirm: int = 3

    def __post_init__(self) -> None:
        if not (math.isfinite(self.length) and self.length > 0):
            raise InputError(f"length tolerance: {self.length!r}; allowed: a positive number (m)")
        if not (math.isfinite(self.moment_arm) and 0 < self.moment_arm < 1):
            raise InputError(
                f"moment-arm tolerance: {self.moment_arm!r}; allowed: a fraction in (0, 1)"
            )
        for name in ("test_lines", "confirm"):
            if int(getattr(self, name)) < 1:
                raise InputError(f"{name}: {getattr(self, name)!r}; allowed: at least 1")


@dataclass(frozen=True)
class WrapEdit:
    """One property change of a muscle's path: of the wrap object its PathWrap uses
    (``target`` ``wrap_object``: ``radius``, ``length``, ``dimensions``,
    ``inner_radius``, ``outer_radius``, ``quadrant``, ``active``), of the PathWrap
    itself (``path_wrap``: ``method``, ``range``) or of one of its conditional path points
    (``path_point``: ``range``; ``path_wrap`` and ``wrap_object`` are then "")."""

    muscle: str
    path_wrap: str
    wrap_object: str
    target: str
    property: str
    before: Any
    after: Any
    path_point: str = ""

    @property
    def element(self) -> str:
        """What it changes: the conditional path point, or the PathWrap (with its wrap
        object)."""
        return self.path_point or self.path_wrap

    def request(self) -> dict:
        """The edit as the worker takes it."""
        return {
            "muscle": self.muscle,
            "path_wrap": self.path_wrap,
            "path_point": self.path_point,
            "target": self.target,
            "property": self.property,
            "value": self.after,
        }


def _scaled(value: Any, factor: float) -> Any:
    if isinstance(value, list):
        return [float(v) * factor for v in value]
    return float(value) * factor


def candidate_edits(muscle: str, wrap: dict, properties: dict, points: int) -> list[WrapEdit]:
    """The single property changes tried on one of a muscle's PathWraps.

    Parameters
    ----------
    muscle : the muscle.
    wrap : its PathWrap (``path_wrap``, ``wrap_object``, ``method``, ``range``).
    properties : the wrap object's properties (``class`` and the values).
    points : the number of path points of the muscle's path (for ``range``).

    Returns
    -------
    list of ``WrapEdit``: the other quadrants (cylinder: ``all``, +-x, +-y; sphere and
    ellipsoid: +-z too), the size by ``SIZE_FACTORS`` (a torus's inner radius kept below
    its outer one), a cylinder's length by ``LENGTH_FACTORS``, the other PathWrap methods,
    every other contiguous range of path points (1-based; -1 -1: all), and the wrap object
    switched off.
    """
    kind = properties["class"]
    name, pw = wrap["wrap_object"], wrap["path_wrap"]

    def edit(target: str, prop: str, before: Any, after: Any) -> WrapEdit:
        return WrapEdit(muscle, pw, name, target, prop, before, after)

    out: list[WrapEdit] = []
    quadrant = str(properties.get("quadrant", "all"))
    same = {"x": "+x", "y": "+y", "z": "+z"}
    for q in QUADRANTS.get(kind, ()):
        if q != same.get(quadrant, quadrant):
            out.append(edit("wrap_object", "quadrant", quadrant, q))
    sizes = {
        "WrapCylinder": ("radius",),
        "WrapSphere": ("radius",),
        "WrapEllipsoid": ("dimensions",),
        "WrapTorus": ("inner_radius", "outer_radius"),
    }
    for prop in sizes.get(kind, ()):
        for f in SIZE_FACTORS:
            after = _scaled(properties[prop], f)
            if kind == "WrapTorus":
                inner = after if prop == "inner_radius" else properties["inner_radius"]
                outer = after if prop == "outer_radius" else properties["outer_radius"]
                if not inner < outer:
                    continue
            out.append(edit("wrap_object", prop, properties[prop], after))
    if kind == "WrapCylinder":
        for f in LENGTH_FACTORS:
            out.append(
                edit("wrap_object", "length", properties["length"], properties["length"] * f)
            )
    for method in METHODS:
        if method != wrap["method"]:
            out.append(edit("path_wrap", "method", wrap["method"], method))
    current = [int(v) for v in wrap["range"]]
    ranges = [[-1, -1]] + [[i, k] for i in range(1, points) for k in range(i + 1, points + 1)]
    for r in ranges:
        if r != current and not (r == [1, points] and current == [-1, -1]):
            out.append(edit("path_wrap", "range", current, r))
    if properties.get("active", True):
        out.append(edit("wrap_object", "active", True, False))
    return out


def point_edits(muscle: str, point: dict, coordinate_range: Sequence[float]) -> list[WrapEdit]:
    """The change tried on a conditional path point where the length jumps as it joins or
    leaves the path: its range widened to its coordinate's whole range, so that it stays
    on the path (none when it already spans it).

    Parameters
    ----------
    muscle : the muscle.
    point : its conditional path point (``name``, ``coordinate``, ``range``).
    coordinate_range : (lower, upper) of that coordinate (rad or m).
    """
    before = [float(v) for v in point["range"]]
    after = [float(coordinate_range[0]), float(coordinate_range[1])]
    if before[0] <= after[0] and before[1] >= after[1]:
        return []
    return [WrapEdit(muscle, "", "", "path_point", "range", before, after, point["name"])]


def continuous_region(
    scan: LineScan, found: Sequence[Discontinuity], branch_jump: float, margin: int = 1
) -> list[np.ndarray]:
    """Per line, a mask of the sample intervals on the continuous region.

    Parameters
    ----------
    scan : the original's samples along its lines.
    found : its discontinuities there.
    branch_jump : a length jump bigger than this (m) starts another branch: the line's
        region is then its longest piece between such jumps; a smaller jump leaves the
        path within that much of where it was, on the same branch.
    margin : intervals left out either side of every discontinuity.

    Returns
    -------
    list of bool arrays, one per line (n_j - 1 intervals).
    """
    by_line: dict[int, list[Discontinuity]] = {}
    for dc in found:
        by_line.setdefault(dc.line, []).append(dc)
    masks = []
    for i in range(len(scan.lines)):
        x = scan.lines.grids[int(scan.lines.dof[i])]
        n = len(x) - 1
        mask = np.ones(n, bool)
        here = by_line.get(i, [])
        cuts = sorted(int(np.clip(np.searchsorted(x, dc.q) - 1, 0, n - 1)) for dc in here)
        jumps = sorted(
            int(np.clip(np.searchsorted(x, dc.q) - 1, 0, n - 1))
            for dc in here
            if dc.kind == "length_jump" and abs(dc.jump) > branch_jump
        )
        if jumps:
            edges = [0, *[k + 1 for k in jumps], n + 1]
            pieces = [(edges[p], edges[p + 1] - 1) for p in range(len(edges) - 1)]
            start, stop = max(pieces, key=lambda p: p[1] - p[0])  # samples start..stop
            mask[:] = False
            mask[start:stop] = True  # intervals between those samples
        for k in cuts:
            mask[max(0, k - margin) : k + margin + 1] = False
        masks.append(mask)
    return masks


def _slopes(scan: LineScan, i: int) -> np.ndarray:
    x = scan.lines.grids[int(scan.lines.dof[i])]
    return np.diff(scan.lengths[i]) / (x[1] - x[0])


def _region_scales(scan: LineScan, masks: list) -> np.ndarray:
    d = len(scan.lines.dof_names)
    scale = np.zeros(d)
    for i, mask in enumerate(masks):
        s = np.abs(_slopes(scan, i))[mask]
        if len(s):
            j = int(scan.lines.dof[i])
            scale[j] = max(scale[j], float(s.max()))
    return scale


def moment_arm_change(
    original: LineScan, changed: LineScan, masks: list, scales: np.ndarray
) -> float:
    """The worst change of dL/dq (secant slopes) on the continuous region, as a fraction
    of the original's max |dL/dq| there about the line's DOF (0 where the region is empty).

    Parameters
    ----------
    original, changed : scans of the same lines.
    masks : per line, the continuous region (``continuous_region`` of ``original``).
    scales : per DOF, the original's max |dL/dq| on that region.
    """
    worst = 0.0
    for i, mask in enumerate(masks):
        j = int(original.lines.dof[i])
        if not mask.any() or scales[j] <= 0:
            continue
        delta = np.abs(_slopes(changed, i) - _slopes(original, i))[mask]
        worst = max(worst, float(delta.max()) / float(scales[j]))
    return worst


def _subset(scan: LineScan, index: Sequence[int]) -> LineScan:
    return LineScan(
        scan.lines.subset(index),
        [scan.lengths[i] for i in index],
        [scan.active[i] for i in index],
        scan.wrap_names,
    )


def _relined(found: Sequence[Discontinuity], index: Sequence[int]) -> list[Discontinuity]:
    """The discontinuities on the lines ``index``, renumbered to their positions there."""
    position = {int(i): k for k, i in enumerate(index)}
    return [replace(dc, line=position[dc.line]) for dc in found if dc.line in position]


def _test_lines(
    lines: Lines, found: Sequence[Discontinuity], most: int, neutral: np.ndarray
) -> list[int]:
    """The lines a candidate is scanned on: at most ``most`` of those crossing a
    discontinuity (spread evenly over them), and per DOF the line through ``neutral``."""
    crossing = sorted({dc.line for dc in found})
    if len(crossing) > most:
        pick = np.linspace(0, len(crossing) - 1, most).round().astype(int)
        crossing = [crossing[k] for k in sorted(set(pick))]
    through = []
    for j in range(len(lines.dof_names)):
        of_j = np.nonzero(lines.dof == j)[0]
        if not len(of_j):
            continue
        others = [k for k in range(len(lines.dof_names)) if k != j]
        gap = np.abs(lines.base[of_j][:, others] - neutral[others]).sum(axis=1)
        through.append(int(of_j[int(np.argmin(gap))]))
    return sorted(set(crossing) | set(through))


@dataclass
class MuscleRepair:
    """The outcome for one muscle.

    Attributes:
        muscle: its name.
        status: ``repaired``, ``left`` (flagged, not repaired within the tolerances: left
            unchanged) or ``untouched`` (no discontinuity found).
        discontinuities_before, discontinuities_after: on all its scan lines (after: in
            the written model; the original's count when left or untouched).
        edits: the changes made (empty unless repaired).
        default_length_change: its length at the default pose, repaired minus original (m).
        worst_moment_arm_change: on the continuous region, fraction of max |dL/dq|.
        candidates_tried: candidates evaluated.
        reason: why it was left unchanged ("" otherwise).
        trials: every candidate evaluated, as rows of ``PathRepair.candidates``.
    """

    muscle: str
    status: str
    discontinuities_before: int
    discontinuities_after: int
    edits: list[WrapEdit] = field(default_factory=list)
    default_length_change: float = 0.0
    worst_moment_arm_change: float = 0.0
    candidates_tried: int = 0
    reason: str = ""
    trials: list[dict] = field(default_factory=list)


@dataclass
class PathRepair:
    """The repair of a model (``repair_paths``).

    Attributes:
        model: the original file.
        output: the repaired file written (None when nothing was repaired).
        tolerances: the tolerances.
        muscles: the outcome per muscle, in the order checked.
        before: the check of the original.
        after: the check of the written model, for the repaired muscles (None when
            nothing was written).
        clones: per repaired muscle and PathWrap ("muscle/path_wrap"), the copy of a
            shared wrap object it now uses.
        default_lengths: per muscle of the model, its default-pose length in the
            original and in the written file (m).
    """

    model: Path
    output: Path | None
    tolerances: RepairTolerances
    muscles: list[MuscleRepair]
    before: PathCheck
    after: PathCheck | None = None
    clones: dict[str, str] = field(default_factory=dict)
    default_lengths: pd.DataFrame | None = None

    def counts(self) -> dict[str, int]:
        """Muscles ``repaired``, ``left`` and ``untouched``."""
        out = {"repaired": 0, "left": 0, "untouched": 0}
        for m in self.muscles:
            out[m.status] += 1
        return out

    def diff(self) -> pd.DataFrame:
        """One row per property changed (``DIFF_COLUMNS``): the muscle, its wrap object
        and PathWrap, the property, from and to (JSON text), the wrap object it was
        written to (the muscle's own copy of a shared one), and the muscle's default-pose
        length change (mm) and worst moment-arm change on the continuous region (%)."""
        rows = []
        for m in self.muscles:
            for e in m.edits:
                key = f"{m.muscle}/{e.path_wrap}"
                rows.append(
                    {
                        "muscle": m.muscle,
                        "wrap_object": e.wrap_object,
                        "path_wrap": e.path_wrap,
                        "path_point": e.path_point,
                        "property": e.property,
                        "before": json.dumps(e.before),
                        "after": json.dumps(e.after),
                        "written_as": self.clones.get(key, e.wrap_object)
                        if e.target == "wrap_object"
                        else f"{m.muscle}/{e.element}",
                        "default_length_change_mm": 1e3 * m.default_length_change,
                        "worst_moment_arm_change_pct": 100 * m.worst_moment_arm_change,
                    }
                )
        return pd.DataFrame(rows, columns=list(DIFF_COLUMNS))

    def candidates(self) -> pd.DataFrame:
        """Every candidate evaluated (``CANDIDATE_COLUMNS``): the muscle, the changes
        (all applied so far, the last one new), the scan (``test`` lines or ``full``),
        the default-pose length change (mm), the worst moment-arm change on the
        continuous region (%; NaN when the length change already failed) and the
        discontinuities left on those lines (-1: not searched, a tolerance failed)."""
        rows = [row for m in self.muscles for row in m.trials]
        return pd.DataFrame(rows, columns=list(CANDIDATE_COLUMNS))

    def muscle_table(self) -> pd.DataFrame:
        """One row per muscle checked (``MUSCLE_COLUMNS``)."""
        rows = [
            {
                "muscle": m.muscle,
                "status": m.status,
                "discontinuities_before": m.discontinuities_before,
                "discontinuities_after": m.discontinuities_after,
                "default_length_change_mm": 1e3 * m.default_length_change,
                "worst_moment_arm_change_pct": 100 * m.worst_moment_arm_change,
                "candidates_tried": m.candidates_tried,
                "edits": _edits_text(m.edits),
                "reason": m.reason,
            }
            for m in self.muscles
        ]
        return pd.DataFrame(rows, columns=list(MUSCLE_COLUMNS))


def _edits_text(edits: Sequence[WrapEdit]) -> str:
    return "; ".join(
        f"{e.path_point or e.wrap_object}.{e.property} {json.dumps(e.before)} -> "
        f"{json.dumps(e.after)}"
        for e in edits
    )


def repaired_name(model: str | Path) -> Path:
    """``<folder>/<stem>_repaired.osim`` beside the model file (a bundled model's name
    resolves to its file; write elsewhere with ``output``)."""
    path = resolve_osim(model)
    return path.with_name(f"{path.stem}_repaired.osim")


@dataclass
class _Trial:
    """One candidate, evaluated: ``found`` is None when the default-pose length failed
    (the lines were not scanned; ``change`` NaN) or the moment-arm change failed (they
    were not searched for discontinuities)."""

    edits: list[WrapEdit]
    length_change: float
    found: list[Discontinuity] | None = None
    change: float = math.nan

    def key(self) -> tuple[int, float, float]:
        """Fewest discontinuities left, then smallest moment-arm and length change."""
        return (len(self.found or ()), self.change, abs(self.length_change))


class _MuscleSearch:
    """The bounded search of one flagged muscle (module docstring)."""

    def __init__(
        self,
        check: PathCheck,
        muscle: str,
        defaults: dict[str, float],
        tolerances: RepairTolerances,
    ) -> None:
        self.muscle = muscle
        self.model = check.model
        self.settings = check.settings
        self.tolerances = tolerances
        self.info = check.wraps["muscles"][muscle]
        self.wrap_objects = check.wraps["wrap_objects"]
        self.dofs = check.dofs[muscle]
        self.scan = check.scans[muscle]
        self.found = check.discontinuities[muscle]
        self.defaults = defaults
        self.points = [p["name"] for p in self.info["conditional_points"]]
        self.masks = continuous_region(self.scan, self.found, tolerances.length)
        self.scales = _region_scales(self.scan, self.masks)
        index = [self.model.dof_names.index(d) for d in self.dofs]
        neutral = np.asarray(self.model.neutral_posture, dtype=float)[index]
        self.test_index = _test_lines(self.scan.lines, self.found, tolerances.test_lines, neutral)
        self.test_scan = _subset(self.scan, self.test_index)
        self.test_masks = [self.masks[i] for i in self.test_index]
        self.test_found = _relined(self.found, self.test_index)
        self.log: list[tuple[_Trial, bool]] = []
        self.default_length = self._default_length([])

    def _probe(self, edits: Sequence[WrapEdit], dofs: Sequence[str], **kw: Any):
        return OpenSimPathProbe(
            self.model,
            self.muscle,
            dofs,
            self.info["wraps"],
            [e.request() for e in edits],
            conditional_points=self.points,
            **kw,
        )

    def _default_length(self, edits: Sequence[WrapEdit]) -> float:
        probe = self._probe(edits, [], held=self.defaults)
        return float(probe.states(np.zeros((1, 0))).lengths[0])

    def trial(self, edits: list[WrapEdit], full: bool = False, screen: bool = True) -> _Trial:
        """Evaluate ``edits`` on the test lines (``full``: on all lines).

        With ``screen``, a candidate that already fails a tolerance is not searched for
        discontinuities: the lines are not scanned when the default-pose length fails,
        and their flagged intervals are not narrowed when the moment-arm change, which
        the samples alone decide, fails. Neither can pass then, so the search's outcome
        is the same; the narrowing is most of a scan's cost (24 halvings of each flagged
        interval: FPL's test lines hold 222)."""
        t = _Trial(edits, self._default_length(edits) - self.default_length)
        if not (screen and abs(t.length_change) > self.tolerances.length):
            probe = self._probe(edits, self.dofs)
            lines = self.scan.lines if full else self.test_scan.lines
            original = self.scan if full else self.test_scan
            masks = self.masks if full else self.test_masks
            changed = scan_lines(probe, lines)
            t.change = moment_arm_change(original, changed, masks, self.scales)
            if not (screen and t.change > self.tolerances.moment_arm):
                t.found, _ = find_discontinuities(
                    probe, lines, self.settings, scan=changed, scales=self.scan.scales
                )
        self.log.append((t, full))
        return t

    def passes(self, t: _Trial) -> bool:
        """Within both tolerances."""
        return (
            t.found is not None
            and abs(t.length_change) <= self.tolerances.length
            and t.change <= self.tolerances.moment_arm
        )

    def elements(self) -> list[tuple[str, list[WrapEdit]]]:
        """What the search may change, each with its candidates: the muscle's PathWraps,
        those involved in most discontinuities first (``candidate_edits``), then the
        conditional path points where its length jumps (``point_edits``; none whose
        coordinate is not sampled)."""
        involved: dict[str, int] = {}
        for dc in self.found:
            involved[dc.wrap_object] = involved.get(dc.wrap_object, 0) + 1
        wraps = sorted(self.info["wraps"], key=lambda w: -involved.get(w["wrap_object"], 0))
        points = int(self.info["path_points"])
        objects = self.wrap_objects
        out = [
            (w["path_wrap"], candidate_edits(self.muscle, w, objects[w["wrap_object"]], points))
            for w in wraps
        ]
        joining = {d.path_point for d in self.found if d.path_point and not d.wrap_object}
        for point in self.info["conditional_points"]:
            if point["name"] in joining and point["coordinate"] in self.model.dof_names:
                j = self.model.dof_names.index(point["coordinate"])
                out.append(
                    (point["name"], point_edits(self.muscle, point, self.model.dof_range[j]))
                )
        return out

    def _left(self, reason: str) -> MuscleRepair:
        n = len(self.found)
        return MuscleRepair(
            self.muscle,
            "left",
            n,
            n,
            candidates_tried=len(self.log),
            reason=reason,
            trials=self.trials(),
        )

    def _closest(self, rejected: list[_Trial]) -> str:
        """Why nothing passed: the rejected candidate nearest the tolerances that removes
        every discontinuity of the test lines (of the 40 with the smallest default-pose
        change, searched now where a tolerance screened them out)."""
        by_length = sorted(rejected, key=lambda r: abs(r.length_change))[:40]
        cleared = []
        for r in by_length:
            if r.found is None:
                r = self.trial(r.edits, screen=False)
            if r.found == []:
                cleared.append(r)
        tol_l, tol_m = 1e3 * self.tolerances.length, 100 * self.tolerances.moment_arm
        if not cleared:
            return (
                "no single change of its wrap objects removes its discontinuities within "
                f"{tol_l:g} mm at the default pose and {tol_m:g}% in moment arm"
            )
        best = min(
            cleared,
            key=lambda r: max(
                abs(r.length_change) / self.tolerances.length,
                r.change / self.tolerances.moment_arm,
            ),
        )
        return (
            f"{_edits_text(best.edits)} removes them on its test lines but changes the "
            f"default-pose length by {1e3 * best.length_change:.3g} mm (allowed {tol_l:g}) "
            f"and the moment arms by {100 * best.change:.3g}% (allowed {tol_m:g})"
        )

    def run(self) -> MuscleRepair:
        """Search, confirm, and return the outcome."""
        applied: list[WrapEdit] = []
        remaining = len(self.test_found)
        changed: set[str] = set()
        finalists: list[_Trial] = []
        rejected: list[_Trial] = []
        elements = self.elements()
        for _ in range(len(elements)):
            passing = []
            for element, candidates in elements:
                if element in changed:
                    continue
                for edit in candidates:
                    t = self.trial([*applied, edit])
                    (passing if self.passes(t) else rejected).append(t)
            passing.sort(key=_Trial.key)
            if not passing or len(passing[0].found or ()) >= remaining:
                break
            best = passing[0]
            applied = best.edits
            changed.add(applied[-1].element)
            remaining = len(best.found or ())
            if remaining == 0:
                finalists = [p for p in passing if not p.found]
                break
            rejected = []
        if not finalists:
            if remaining < len(self.test_found):
                return self._left(
                    f"the best changes ({_edits_text(applied)}) leave {remaining} of its "
                    f"{len(self.test_found)} discontinuities on its test lines"
                )
            return self._left(self._closest(rejected))
        last = ""
        for finalist in finalists[: self.tolerances.confirm]:
            full = self.trial(finalist.edits, full=True, screen=False)
            if self.passes(full) and not full.found:
                n = len(self.found)
                return MuscleRepair(
                    self.muscle,
                    "repaired",
                    n,
                    0,
                    list(finalist.edits),
                    full.length_change,
                    full.change,
                    len(self.log),
                    trials=self.trials(),
                )
            last = (
                f"{_edits_text(finalist.edits)} clears its test lines, but on all its lines it "
                f"leaves {len(full.found or ())} discontinuities and changes the moment arms "
                f"by {100 * full.change:.3g}%"
            )
        return self._left(last)

    def trials(self) -> list[dict]:
        """The log as rows of ``PathRepair.candidates``."""
        return [
            {
                "muscle": self.muscle,
                "edits": _edits_text(t.edits),
                "scan": "full" if full else "test",
                "default_length_change_mm": 1e3 * t.length_change,
                "worst_moment_arm_change_pct": 100 * t.change,
                "discontinuities_left": -1 if t.found is None else len(t.found),
            }
            for t, full in self.log
        ]


def _write(model: OpenSimModel, output: Path, edits: list[WrapEdit]) -> dict[str, str]:
    """Write the repaired model to a temporary file beside ``output``; OpenSim loads it;
    then it is renamed into place. Returns the clones made."""
    tmp = output.with_name(f".{output.stem}.tmp-{os.getpid()}.osim")
    try:
        reply = worker().request(
            "write_repaired",
            model=str(model.path),
            output=str(tmp),
            edits=[e.request() for e in edits],
        )
        load_osim(tmp)  # OpenSim loads it (ModelError otherwise)
        os.replace(tmp, output)
    finally:
        if tmp.exists():
            tmp.unlink()
    return dict(reply["clones"])


def _decided(
    finished: str | Path | None, muscle: str, search: Callable[[], MuscleRepair]
) -> MuscleRepair:
    """``search()``, or its outcome kept in ``finished`` by an earlier call."""
    if finished is None:
        return search()
    file = Path(finished) / f"{muscle}.json"
    if file.is_file():
        data = json.loads(file.read_text())
        data["edits"] = [WrapEdit(**e) for e in data["edits"]]
        return MuscleRepair(**data)
    outcome = search()
    file.parent.mkdir(parents=True, exist_ok=True)
    partial = file.with_name(f".{file.name}.{os.getpid()}")
    partial.write_text(json.dumps(asdict(outcome)))
    os.replace(partial, file)
    return outcome


def repair_paths(
    model: str | Path,
    output: str | Path | None = None,
    muscles: Sequence[str] | None = None,
    hold_dofs: Sequence[str] = (),
    settings: ScanSettings = ScanSettings(),
    tolerances: RepairTolerances = RepairTolerances(),
    check: PathCheck | None = None,
    overwrite: bool = False,
    progress: Callable[[list[str]], Iterable[str]] | None = None,
    finished: str | Path | None = None,
) -> PathRepair:
    """Find and repair the discontinuities of a model's muscle paths (module docstring).

    Parameters
    ----------
    model : an ``.osim`` file, or the name of a bundled one.
    output : the repaired file (default ``repaired_name(model)``, beside the original);
        never the original itself.
    muscles : the muscles to check and repair (default: all path actuators).
    hold_dofs : DOFs held at neutral and not scanned.
    settings : the scan's resolution and tolerances.
    tolerances : what a repair may change (``RepairTolerances``: 1 mm at the default
        pose, 5% of max |dL/dq| on the continuous region).
    check : the check of ``model`` with these muscles, hold_dofs and settings, when
        already done.
    overwrite : replace an existing ``output`` (never the original).
    progress : wraps each list of muscles (a progress bar).
    finished : a folder that keeps each muscle's outcome as it is decided
        (``<muscle>.json``, written atomically), read back instead of searching again: a
        repair stopped midway resumes from its finished muscles (AAH's FPL alone searches
        for more than 45 minutes). It is only valid for the same model, muscles, held DOFs,
        settings and tolerances (``ocp.opensim.repaired_model`` keys it so).

    Returns
    -------
    PathRepair
        ``muscle_table()``: per muscle ``repaired``, ``left`` (with the reason) or
        ``untouched``; ``diff()``: the properties changed; ``counts()``; ``after``: the
        check of the written model; ``default_lengths``: every muscle's default-pose
        length in both files. Nothing is written when no muscle is repaired.

    Raises
    ------
    ModelError : the model cannot be loaded, or a muscle or DOF is not in it.
    InputError : ``output`` is the original, not an ``.osim`` name, or exists (without
        ``overwrite``), or its folder does not exist.
    """
    source = resolve_osim(model)
    out = Path(output).expanduser() if output is not None else repaired_name(model)
    if out.suffix.lower() != ".osim":
        raise InputError(f"--out: {str(out)!r}; allowed: a file name ending in .osim")
    if out.resolve() == source.resolve():
        raise InputError(f"--out: {str(out)!r} is the original model; allowed: a new file")
    if not out.resolve().parent.is_dir():
        raise InputError(f"--out: the folder {str(out.resolve().parent)!r} does not exist")
    if out.exists() and not overwrite:
        raise InputError(f"--out: {str(out)!r} exists; allowed: a new file (or --overwrite)")
    if check is None:
        check = check_paths(source, muscles, hold_dofs, settings, progress)
    defaults = default_posture(check.model)
    outcomes: list[MuscleRepair] = []
    names = check.muscles
    for m in progress(names) if progress is not None else names:
        found = check.discontinuities.get(m, [])
        if not found:
            outcomes.append(MuscleRepair(m, "untouched", 0, 0))
            continue
        outcomes.append(
            _decided(finished, m, lambda m=m: _MuscleSearch(check, m, defaults, tolerances).run())
        )
    edits = [e for o in outcomes if o.status == "repaired" for e in o.edits]
    result = PathRepair(source, None, tolerances, outcomes, check)
    if not edits:
        return result
    result.clones = _write(check.model, out.resolve(), edits)
    result.output = out.resolve()
    repaired = [o.muscle for o in outcomes if o.status == "repaired"]
    written = load_osim(result.output, list(check.model.held), None)
    result.after = check_paths(written, repaired, (), settings, progress)
    for o in outcomes:
        if o.status == "repaired":
            o.discontinuities_after = len(result.after.discontinuities.get(o.muscle, []))
    everyone = written.muscle_names
    before = worker().request("path_wraps", model=str(source), muscles=everyone)
    after = worker().request("path_wraps", model=str(result.output), muscles=everyone)
    result.default_lengths = pd.DataFrame(
        {
            "muscle": everyone,
            "original_m": [before["default_lengths"][m] for m in everyone],
            "repaired_m": [after["default_lengths"][m] for m in everyone],
        }
    )
    return result
