"""Discontinuities of one muscle path, found by line scans through its DOFs.

A muscle path that wraps over obstacles (OpenSim wrap objects, MuJoCo wrapping geoms) can
jump: when the path slips off a wrap object or switches sides of it, the length L(q)
jumps (a step in L) or bends (a step in the moment arm dL/dq). Such postures spoil every
smooth surrogate fitted through them (docs/opensim.md, "Muscle-path discontinuities").
This module finds them for any model through a ``PathProbe``: the length of one muscle
and the state of its wrap objects (active or not, and where the path touches them) at a
batch of postures of the DOFs it spans.

The scan (``scan_lines``) samples lines: each line moves one DOF j over its whole range
in steps of ``ScanSettings.step`` (1 degree; at least ``min_points`` points), the other
DOFs held at a base posture: every point of a ``base_levels``-level grid over the other
DOFs (their lower end, middle and upper end by default), or 64 scrambled Sobol points
when that grid holds more than ``max_lines`` (81: up to 5 DOFs), plus the neutral
posture. A smooth L sampled at spacing h has secant slopes s_k = (L_{k+1} - L_k)/h whose
differences e_k = s_{k+1} - s_k are h L'' and vary slowly; a jump J between two samples
makes a spike of +J/h, -J/h in e, a moment-arm step dM a single e of up to dM.
``line_candidates`` flags every e_k that differs from the median of its five neighbours
by more than half the moment-arm tolerance, or by more than half ``jump_tolerance``/h.

Each flagged interval [x_k, x_{k+2}] is then narrowed (``locate``) by ``bisections``
halvings: of its left half, middle half and right half the one whose second difference
|L(a) + L(b) - 2 L((a + b)/2)| is largest is kept. That quantity is the jump J for an
interval holding a jump, dM times the distance from the kink to the interval's nearer end
for a kink (largest for the half that centres it), and ((b - a)/2)^2 L'' for smooth
curvature, which vanishes fastest, so the discontinuity is kept to within
2 h / 2^bisections (2e-9 rad by default). A located interval [a, b] is then measured:
the jump L(b) - L(a), the one-sided moment arms (L(a) - L(a - delta))/delta and
(L(b + delta) - L(b))/delta (delta = 1e-4 rad), the wrap objects whose state differs
between a and b (``wrap_change``: "on", "off", "jump": its wrap points or the arc
between them jump, i.e. the path slips, switches side or goes the other way around,
"kink": their velocity changes), and the conditional path point that joins or leaves the
path there. It is a ``length_jump`` when |J| >= ``jump_tolerance`` (10 um), a
``moment_arm_step`` when |dM| >= max(``moment_arm_floor``, ``moment_arm_tolerance`` x
the muscle's max |dL/dq| about that DOF over the scan), and nothing otherwise (a flagged
interval of smooth high curvature, such as a wrap object's onset).

The resolution. The flagging threshold is at most half of both tolerances, so every jump
of at least ``jump_tolerance`` (its spike J/h is at least jump_tolerance/h) and every
step of at least the moment-arm tolerance (it puts at least dM/2 into one e) is flagged
whatever the spacing h; the spacing decides what lies between two samples. Two
discontinuities between the same two samples are found as one, or not at all when they
cancel (an island of wrong length narrower than h). 1 degree (h = 0.0175 rad) resolves
islands down to a degree wide; AAH's are wider (ED3's narrowest piece is 4.6 degrees) except where a
torus or ellipsoid wrap fails over a whole region (ECRL, FPL): there the discontinuities
come a few hundredths of a radian apart and their count is a lower bound (docs/opensim.md
gives the counts at 0.5 and 2 degrees). A finer h costs in proportion (1/h samples per
line) and finds no smaller steps: the median leaves a smooth residual of order
h^2 |L'''| in e. The base grid limits where in the other DOFs a discontinuity is found:
one that exists only in a corner smaller than the grid spacing is missed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pandas as pd
from scipy.stats import qmc

__all__ = [
    "DISCONTINUITY_COLUMNS",
    "Discontinuity",
    "LineScan",
    "Lines",
    "PathProbe",
    "PathStates",
    "ScanSettings",
    "discontinuity_table",
    "dof_scales",
    "find_discontinuities",
    "function_probe",
    "line_candidates",
    "locate",
    "scan_lines",
    "scan_plan",
]

#: the columns of ``discontinuity_table``, in order
DISCONTINUITY_COLUMNS = (
    "muscle",
    "kind",
    "dof",
    "q",
    "jump_mm",
    "moment_arm_step_mm",
    "moment_arm_before_mm",
    "moment_arm_after_mm",
    "wrap_object",
    "wrap_change",
    "path_point",
    "wraps_before",
    "wraps_after",
    "posture",
    "line",
)


@dataclass(frozen=True)
class ScanSettings:
    """How finely a muscle's path is scanned, and what counts as a discontinuity.

    Attributes:
        step: spacing of the samples along a line, in the DOF's unit (rad; 1 degree).
        min_points: the fewest samples of a line (a short range still gets these).
        base_levels: grid levels per other DOF for the base postures (3: lower end,
            middle, upper end).
        max_lines: the most base postures per DOF; a larger grid is replaced by
            2^floor(log2(max_lines)) scrambled Sobol points (64 of the default 81; the
            neutral posture is always added).
        jump_tolerance: a jump in L of at least this much is a ``length_jump`` (m).
        moment_arm_tolerance: a step in dL/dq of at least this fraction of the muscle's
            max |dL/dq| about the DOF (over the scan) is a ``moment_arm_step``.
        moment_arm_floor: ... and of at least this much (m; the span threshold of
            docs/spec.md section 0.3, so a step no DOF would be spanned by never counts).
        bisections: halvings that narrow a flagged interval (2 h / 2^24 = 2e-9 rad).
        side_step: delta of the one-sided moment arms at a located discontinuity.
        wrap_jump: wrap points that move by more than this across a located interval
            have jumped (m).
        seed: the Sobol scrambling seed of the base postures.
    """

    step: float = math.radians(1.0)
    min_points: int = 33
    base_levels: int = 3
    max_lines: int = 81
    jump_tolerance: float = 1e-5
    moment_arm_tolerance: float = 0.02
    moment_arm_floor: float = 1e-4
    bisections: int = 24
    side_step: float = 1e-4
    wrap_jump: float = 1e-5
    seed: int = 0

    def __post_init__(self) -> None:
        positive = ("step", "jump_tolerance", "moment_arm_floor", "side_step", "wrap_jump")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: {value!r}; allowed: a positive number")
        if not 0 <= self.moment_arm_tolerance < 1:
            raise ValueError(
                f"moment_arm_tolerance: {self.moment_arm_tolerance!r}; allowed: 0 <= x < 1"
            )
        for name, low in (("min_points", 5), ("base_levels", 1), ("max_lines", 1)):
            if int(getattr(self, name)) < low:
                raise ValueError(f"{name}: {getattr(self, name)!r}; allowed: at least {low}")
        if not 1 <= self.bisections <= 60:
            raise ValueError(f"bisections: {self.bisections!r}; allowed: 1 to 60")


@dataclass(frozen=True)
class PathStates:
    """One muscle's path at a batch of postures.

    Attributes:
        lengths: (N,) path lengths (m).
        active: (N, W) True where wrap object w is part of the path.
        tangents: (N, W, 6) the two points where the path touches wrap object w (NaN
            where it does not); any frame fixed to the wrap object, or the world frame.
        arcs: (N, W) the length of the path on wrap object w (0 where it does not touch
            it); a path that goes the other way around keeps its wrap points but not its
            arc.
        points: (N, P) True where conditional path point p (a via point that joins the
            path over a range of one coordinate) is part of the path.
    """

    lengths: np.ndarray
    active: np.ndarray
    tangents: np.ndarray
    arcs: np.ndarray
    points: np.ndarray


class PathProbe(Protocol):
    """One muscle's path as a function of the DOFs it spans.

    ``dof_names`` are those DOFs, ``wrap_names`` the wrap objects of its path (the W
    columns of ``PathStates``), ``point_names`` its conditional path points (the P
    columns); ``states(q)`` takes postures (N, len(dof_names)).
    """

    dof_names: Sequence[str]
    wrap_names: Sequence[str]
    point_names: Sequence[str]

    def states(self, q: np.ndarray) -> PathStates: ...


@dataclass(frozen=True)
class Lines:
    """Scan lines: line i moves DOF ``dof[i]`` through ``grids[dof[i]]``, the other DOFs
    at ``base[i]``.

    Attributes:
        dof_names: the muscle's DOFs (the columns of a posture).
        grids: per DOF, its sample values along a line (n_j,).
        dof: (n_lines,) the DOF each line moves.
        base: (n_lines, d) the posture each line passes through (its own DOF's entry is
            overwritten by the grid).
    """

    dof_names: tuple[str, ...]
    grids: tuple[np.ndarray, ...]
    dof: np.ndarray
    base: np.ndarray

    def __len__(self) -> int:
        return int(len(self.dof))

    def postures(self, i: int) -> np.ndarray:
        """The (n_j, d) postures of line ``i``."""
        j = int(self.dof[i])
        q = np.tile(self.base[i], (len(self.grids[j]), 1))
        q[:, j] = self.grids[j]
        return q

    def subset(self, index: Sequence[int] | np.ndarray) -> Lines:
        """The lines at ``index``, in that order."""
        index = np.asarray(index, dtype=int)
        return Lines(self.dof_names, self.grids, self.dof[index], self.base[index])


def scan_plan(
    dof_names: Sequence[str],
    dof_range: np.ndarray,
    neutral: np.ndarray,
    settings: ScanSettings = ScanSettings(),
) -> Lines:
    """The scan lines of a muscle over its DOFs (module docstring).

    Parameters
    ----------
    dof_names : the muscle's DOFs.
    dof_range : (d, 2) their ranges.
    neutral : (d,) the neutral posture (one extra base posture per DOF).
    settings : the resolution.

    Returns
    -------
    Lines
        For each DOF, one line per base posture: the ``base_levels`` grid over the other
        DOFs (or ``max_lines`` Sobol points when it is larger), then the neutral posture
        (unless the grid holds it).
    """
    dof_range = np.asarray(dof_range, dtype=float).reshape(-1, 2)
    neutral = np.asarray(neutral, dtype=float)
    d = len(dof_names)
    grids = []
    for lo, hi in dof_range:
        n = max(settings.min_points, int(math.ceil((hi - lo) / settings.step - 1e-9)) + 1)
        grids.append(np.linspace(lo, hi, n))
    dofs, bases = [], []
    for j in range(d):
        others = [k for k in range(d) if k != j]
        if not others:
            base = np.zeros((0, d))
        elif settings.base_levels ** len(others) <= settings.max_lines:
            levels = [
                np.linspace(dof_range[k, 0], dof_range[k, 1], settings.base_levels)
                if settings.base_levels > 1
                else np.array([neutral[k]])
                for k in others
            ]
            mesh = np.meshgrid(*levels, indexing="ij")
            base = np.tile(neutral, (mesh[0].size, 1))
            for pos, k in enumerate(others):
                base[:, k] = mesh[pos].ravel()
        else:
            sobol = qmc.Sobol(len(others), scramble=True, seed=settings.seed + j)
            u = sobol.random_base2(int(math.log2(settings.max_lines)))
            base = np.tile(neutral, (len(u), 1))
            base[:, others] = qmc.scale(u, dof_range[others, 0], dof_range[others, 1])
        if not np.any(np.all(np.isclose(base, neutral[None, :], rtol=0, atol=1e-12), axis=1)):
            base = np.vstack([base, neutral[None, :]])
        dofs.append(np.full(len(base), j))
        bases.append(base)
    return Lines(
        tuple(dof_names),
        tuple(grids),
        np.concatenate(dofs).astype(int),
        np.vstack(bases).reshape(-1, d),
    )


@dataclass
class LineScan:
    """The samples of a probe along its scan lines.

    Attributes:
        lines: the lines.
        lengths: per line, the lengths at its grid (n_j,).
        active: per line, the wrap objects active at its grid (n_j, W).
        wrap_names: the probe's wrap objects.
        point_names: the probe's conditional path points.
        scales: per DOF, the max |dL/dq| the relative moment-arm tolerance was taken of
            (``dof_scales``; set by ``find_discontinuities``).
    """

    lines: Lines
    lengths: list[np.ndarray]
    active: list[np.ndarray]
    wrap_names: tuple[str, ...] = ()
    point_names: tuple[str, ...] = ()
    scales: np.ndarray | None = None


_FIELDS = ("lengths", "active", "tangents", "arcs", "points")


def _batched(probe: PathProbe, q: np.ndarray, batch: int = 20_000) -> PathStates:
    parts = [probe.states(q[k : k + batch]) for k in range(0, len(q), batch)]
    if not parts:
        w, p = len(probe.wrap_names), len(probe.point_names)
        return PathStates(
            np.zeros(0),
            np.zeros((0, w), bool),
            np.zeros((0, w, 6)),
            np.zeros((0, w)),
            np.zeros((0, p), bool),
        )
    return PathStates(*(np.concatenate([getattr(s, f) for s in parts]) for f in _FIELDS))


def scan_lines(probe: PathProbe, lines: Lines) -> LineScan:
    """Evaluate ``probe`` along every line (one batch for all of them).

    Parameters
    ----------
    probe : the muscle's path.
    lines : the lines (``scan_plan``).

    Returns
    -------
    LineScan
    """
    postures = [lines.postures(i) for i in range(len(lines))]
    sizes = np.cumsum([0] + [len(p) for p in postures])
    q = np.vstack(postures) if postures else np.zeros((0, len(lines.dof_names)))
    states = _batched(probe, q)
    lengths = [states.lengths[sizes[i] : sizes[i + 1]] for i in range(len(lines))]
    active = [np.asarray(states.active[sizes[i] : sizes[i + 1]], bool) for i in range(len(lines))]
    return LineScan(lines, lengths, active, tuple(probe.wrap_names), tuple(probe.point_names))


def line_candidates(x: np.ndarray, lengths: np.ndarray, threshold: float) -> np.ndarray:
    """Indices k of the intervals [x_k, x_{k+2}] that may hold a discontinuity.

    Parameters
    ----------
    x : (n,) equally spaced sample values of the line's DOF.
    lengths : (n,) the lengths there.
    threshold : the least departure (m per unit of q) of a slope difference e_k from the
        median of its five neighbours that flags it.

    Returns
    -------
    numpy.ndarray
        Sorted int indices k (0 <= k <= n - 3).
    """
    h = float(x[1] - x[0])
    s = np.diff(lengths) / h
    e = np.diff(s)
    if len(e) == 0:
        return np.zeros(0, dtype=int)
    padded = np.pad(e, 2, mode="edge")
    windows = np.lib.stride_tricks.sliding_window_view(padded, 5)
    baseline = np.median(windows, axis=1)
    return np.nonzero(np.abs(e - baseline) > threshold)[0].astype(int)


def _flag_threshold(scale: float, settings: ScanSettings, h: float) -> float:
    tol_m = max(settings.moment_arm_floor, settings.moment_arm_tolerance * scale)
    return 0.5 * min(tol_m, settings.jump_tolerance / h)


def dof_scales(scan: LineScan, crossings: Iterable[tuple[int, float]] = ()) -> np.ndarray:
    """Per DOF, the max |secant slope| over the scan's intervals, the intervals within one
    of a crossing left out: the muscle's max |dL/dq| about it, the scale of the relative
    moment-arm tolerance.

    Parameters
    ----------
    scan : the samples along the muscle's lines.
    crossings : (line, q) where a line crosses a discontinuity.

    Returns
    -------
    numpy.ndarray : (d,) m per unit of q.
    """
    near: dict[int, list[float]] = {}
    for line, value in crossings:
        near.setdefault(int(line), []).append(float(value))
    scale = np.zeros(len(scan.lines.dof_names))
    for i in range(len(scan.lines)):
        j = int(scan.lines.dof[i])
        x = scan.lines.grids[j]
        s = np.abs(np.diff(scan.lengths[i]) / (x[1] - x[0]))
        keep = np.ones(len(s), bool)
        for value in near.get(i, []):
            k = int(np.clip(np.searchsorted(x, value) - 1, 0, len(s) - 1))
            keep[max(0, k - 1) : k + 2] = False
        if keep.any():
            scale[j] = max(scale[j], float(np.max(s[keep])))
    return scale


@dataclass(frozen=True)
class _Located:
    line: int
    a: float
    b: float


def locate(
    probe: PathProbe,
    lines: Lines,
    intervals: Sequence[tuple[int, float, float, float]],
    bisections: int,
) -> list[_Located]:
    """Narrow each interval to the discontinuity it holds (module docstring).

    Parameters
    ----------
    probe : the muscle's path.
    lines : the lines the intervals lie on.
    intervals : (line, a, m, b): the interval [a, b] on that line (m, its middle, is
        evaluated again here).
    bisections : the number of halvings.

    Returns
    -------
    list of ``_Located``: line, and the final interval [a, b].
    """
    if not intervals:
        return []
    line = np.array([iv[0] for iv in intervals], dtype=int)
    a = np.array([iv[1] for iv in intervals], dtype=float)
    b = np.array([iv[3] for iv in intervals], dtype=float)
    j = lines.dof[line]
    base = lines.base[line]

    def lengths_at(values: np.ndarray) -> np.ndarray:
        """Lengths at stacked blocks of values, one block per interval each."""
        blocks = len(values) // len(base)
        q = np.tile(base, (blocks, 1))
        q[np.arange(len(q)), np.tile(j, blocks)] = values
        return _batched(probe, q).lengths

    m = 0.5 * (a + b)
    la, lm, lb = np.split(lengths_at(np.concatenate([a, m, b])), 3)
    for _ in range(bisections):
        q1, q3 = 0.5 * (a + m), 0.5 * (m + b)
        l1, l3 = np.split(lengths_at(np.concatenate([q1, q3])), 2)
        d_left = np.abs(la + lm - 2 * l1)
        d_mid = np.abs(l1 + l3 - 2 * lm)
        d_right = np.abs(lm + lb - 2 * l3)
        pick = np.argmax(np.stack([d_left, d_mid, d_right]), axis=0)
        left, mid = pick == 0, pick == 1
        a, la, m, lm, b, lb = (
            np.where(left, a, np.where(mid, q1, m)),
            np.where(left, la, np.where(mid, l1, lm)),
            np.where(left, q1, np.where(mid, m, q3)),
            np.where(left, l1, np.where(mid, lm, l3)),
            np.where(left, m, np.where(mid, q3, b)),
            np.where(left, lm, np.where(mid, l3, lb)),
        )
    return [_Located(int(line[k]), float(a[k]), float(b[k])) for k in range(len(line))]


@dataclass(frozen=True)
class Discontinuity:
    """A discontinuity of one muscle's path, where a scan line crosses it.

    Attributes:
        dof: the DOF the line moves (the discontinuity lies across it).
        q: its value there (rad, or m).
        posture: the values of all the muscle's DOFs there.
        kind: ``length_jump`` or ``moment_arm_step``.
        jump: L just above q minus L just below (m).
        moment_arm_before, moment_arm_after: dL/dq about ``dof`` just below and just
            above q (m; the toolkit's sign, docs/spec.md section 0.3).
        wrap_object: the wrap object whose state changes there ("" when none does).
        wrap_change: "on" or "off" (it joins or leaves the path), "jump" (its wrap
            points or its arc jump: the path slips, switches side or goes the other way
            around), "kink" (their velocity changes), "" (no wrap object changes).
        path_point: the conditional path point that joins or leaves the path there ("":
            none does).
        wraps_before, wraps_after: the wrap objects active just below and just above.
        line: the index of the scan line.
    """

    dof: str
    q: float
    posture: dict[str, float]
    kind: str
    jump: float
    moment_arm_before: float
    moment_arm_after: float
    wrap_object: str
    wrap_change: str
    path_point: str
    wraps_before: tuple[str, ...]
    wraps_after: tuple[str, ...]
    line: int

    @property
    def moment_arm_step(self) -> float:
        """dL/dq just above minus just below (m)."""
        return self.moment_arm_after - self.moment_arm_before


def _attribute(
    states: PathStates, names: Sequence[str], settings: ScanSettings
) -> tuple[str, str, tuple[str, ...], tuple[str, ...]]:
    """Which wrap object changes between a (row 1) and b (row 2) of the four states at
    a - delta, a, b, b + delta."""
    act = np.asarray(states.active, bool)
    before = tuple(n for n, on in zip(names, act[1], strict=True) if on)
    after = tuple(n for n, on in zip(names, act[2], strict=True) if on)
    toggled = [w for w in range(len(names)) if act[1, w] != act[2, w]]
    if toggled:
        w = toggled[0]
        return names[w], "on" if act[2, w] else "off", before, after
    # per wrap object, the tangent points and the arc as one vector (m)
    v = np.concatenate([states.tangents, states.arcs[..., None]], axis=-1)
    with np.errstate(invalid="ignore"):
        jumps = np.linalg.norm(v[2] - v[1], axis=-1)
        speed_before = (v[1] - v[0]) / settings.side_step
        speed_after = (v[3] - v[2]) / settings.side_step
        kinks = np.linalg.norm(speed_after - speed_before, axis=-1)
    jumps = np.where(np.isfinite(jumps), jumps, 0.0)
    if len(jumps) and jumps.max() > settings.wrap_jump:
        w = int(np.argmax(jumps))
        return names[w], "jump", before, after
    kinks = np.where(np.isfinite(kinks), kinks, 0.0)
    if len(kinks) and kinks.max() > settings.moment_arm_floor:
        w = int(np.argmax(kinks))
        return names[w], "kink", before, after
    return "", "", before, after


def find_discontinuities(
    probe: PathProbe,
    lines: Lines,
    settings: ScanSettings = ScanSettings(),
    scan: LineScan | None = None,
    scales: np.ndarray | None = None,
) -> tuple[list[Discontinuity], LineScan]:
    """Every discontinuity of one muscle's path that its scan lines cross.

    Parameters
    ----------
    probe : the muscle's path.
    lines : the scan lines (``scan_plan``).
    settings : the tolerances.
    scan : the samples along ``lines``, when already evaluated.
    scales : (d,) max |dL/dq| per DOF for the relative moment-arm tolerance (default:
        from this scan, the intervals holding a located discontinuity left out).

    Returns
    -------
    discontinuities : list of ``Discontinuity``, by line, then by q.
    scan : the samples along ``lines``.
    """
    if scan is None:
        scan = scan_lines(probe, lines)
    d = len(lines.dof_names)
    rough = np.zeros(d)  # a robust first scale for flagging: the 90th percentile of |s|
    for j in range(d):
        h = lines.grids[j][1] - lines.grids[j][0]
        slopes = [np.abs(np.diff(scan.lengths[i])) / h for i in np.nonzero(lines.dof == j)[0]]
        if slopes:
            rough[j] = float(np.percentile(np.concatenate(slopes), 90))
    flag_scale = rough if scales is None else np.minimum(rough, scales)
    intervals = []
    for i in range(len(lines)):
        j = int(lines.dof[i])
        x = lines.grids[j]
        h = float(x[1] - x[0])
        for k in line_candidates(x, scan.lengths[i], _flag_threshold(flag_scale[j], settings, h)):
            intervals.append((i, float(x[k]), float(x[k + 1]), float(x[k + 2])))
    located = locate(probe, lines, intervals, settings.bisections)
    found: list[tuple[_Located, PathStates]] = []
    if located:
        delta = settings.side_step
        q = []
        for loc in located:
            base = lines.base[loc.line].copy()
            j = int(lines.dof[loc.line])
            for value in (loc.a - delta, loc.a, loc.b, loc.b + delta):
                p = base.copy()
                p[j] = value
                q.append(p)
        states = _batched(probe, np.array(q))
        for k, loc in enumerate(located):
            s = slice(4 * k, 4 * k + 4)
            part = PathStates(*(getattr(states, f)[s] for f in _FIELDS))
            found.append((loc, part))
    if scales is None:
        scales = dof_scales(scan, [(loc.line, 0.5 * (loc.a + loc.b)) for loc, _ in found])
    scan.scales = np.asarray(scales, dtype=float)
    out: list[Discontinuity] = []
    seen: dict[int, list[float]] = {}
    for loc, st in sorted(found, key=lambda f: (f[0].line, f[0].a)):
        j = int(lines.dof[loc.line])
        lo, hi = lines.grids[j][0], lines.grids[j][-1]
        if any(abs(loc.a - other) <= 1e-6 * (hi - lo) for other in seen.get(loc.line, [])):
            continue
        delta = settings.side_step
        m_before = (st.lengths[1] - st.lengths[0]) / delta
        m_after = (st.lengths[3] - st.lengths[2]) / delta
        jump = st.lengths[2] - st.lengths[1] - 0.5 * (m_before + m_after) * (loc.b - loc.a)
        tol_m = max(settings.moment_arm_floor, settings.moment_arm_tolerance * scales[j])
        if abs(jump) >= settings.jump_tolerance:
            kind = "length_jump"
        elif abs(m_after - m_before) >= tol_m:
            kind = "moment_arm_step"
        else:
            continue
        seen.setdefault(loc.line, []).append(loc.a)
        wrap, change, before, after = _attribute(st, scan.wrap_names, settings)
        toggled = np.nonzero(st.points[1] != st.points[2])[0]
        point = scan.point_names[int(toggled[0])] if len(toggled) else ""
        at = 0.5 * (loc.a + loc.b)
        posture = dict(zip(lines.dof_names, map(float, lines.base[loc.line]), strict=True))
        posture[lines.dof_names[j]] = float(at)
        out.append(
            Discontinuity(
                dof=lines.dof_names[j],
                q=float(at),
                posture=posture,
                kind=kind,
                jump=float(jump),
                moment_arm_before=float(m_before),
                moment_arm_after=float(m_after),
                wrap_object=wrap,
                wrap_change=change,
                path_point=point,
                wraps_before=before,
                wraps_after=after,
                line=int(loc.line),
            )
        )
    return out, scan


def _posture_text(posture: dict[str, float]) -> str:
    return ", ".join(f"{name}={value:.6g}" for name, value in posture.items())


def discontinuity_table(
    found: dict[str, Sequence[Discontinuity]] | Sequence[tuple[str, Discontinuity]],
) -> pd.DataFrame:
    """One row per discontinuity, columns ``DISCONTINUITY_COLUMNS`` (mm for lengths and
    moment arms; ``wraps_before``/``wraps_after`` joined by ``+``; ``posture`` as
    ``dof=value`` pairs).

    Parameters
    ----------
    found : muscle -> its discontinuities (or (muscle, discontinuity) pairs).

    Returns
    -------
    pandas.DataFrame
    """
    pairs = (
        [(m, dc) for m, items in found.items() for dc in items]
        if isinstance(found, dict)
        else list(found)
    )
    rows = [
        {
            "muscle": muscle,
            "kind": dc.kind,
            "dof": dc.dof,
            "q": dc.q,
            "jump_mm": 1e3 * dc.jump,
            "moment_arm_step_mm": 1e3 * dc.moment_arm_step,
            "moment_arm_before_mm": 1e3 * dc.moment_arm_before,
            "moment_arm_after_mm": 1e3 * dc.moment_arm_after,
            "wrap_object": dc.wrap_object,
            "wrap_change": dc.wrap_change,
            "path_point": dc.path_point,
            "wraps_before": "+".join(dc.wraps_before),
            "wraps_after": "+".join(dc.wraps_after),
            "posture": _posture_text(dc.posture),
            "line": dc.line,
        }
        for muscle, dc in pairs
    ]
    return pd.DataFrame(rows, columns=list(DISCONTINUITY_COLUMNS))


def function_probe(
    length: Callable[[np.ndarray], np.ndarray],
    dof_names: Sequence[str],
) -> PathProbe:
    """A ``PathProbe`` of a length function q (N, d) -> (N,) with no wrap objects (for
    tests and for models whose wrap state is not exposed)."""

    class _FunctionProbe:
        def __init__(self) -> None:
            self.dof_names = list(dof_names)
            self.wrap_names: list[str] = []
            self.point_names: list[str] = []

        def states(self, q: np.ndarray) -> PathStates:
            q = np.atleast_2d(np.asarray(q, dtype=float))
            n = len(q)
            return PathStates(
                np.asarray(length(q), dtype=float).reshape(n),
                np.zeros((n, 0), bool),
                np.zeros((n, 0, 6)),
                np.zeros((n, 0)),
                np.zeros((n, 0), bool),
            )

    return _FunctionProbe()
