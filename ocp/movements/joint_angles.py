"""Recorded joint angles as desired movements: OpenSim ``.mot``/``.sto`` files and CSV.

A file holds a ``time`` column and one column per joint coordinate. ``read_joint_angles``
parses and checks it (one-line ``JointAngleError`` naming the file and the line or
column), maps its columns onto the model's DOFs (by name, or through a ``columns`` table)
and converts degrees to radians. ``smooth_derivatives`` fits a cubic smoothing spline and
returns q, qdot and qddot at the frame times; ``movement_from_file`` (one call) and
``JointAngleFile.trajectories`` (several movements of one file, by time window) return
the ``ocp.movements.Trajectory`` the library movements use, so everything downstream is
unchanged.

Smoothing (docs/joint_angle_files.md). The spline f minimises
sum_i (y_i - f(t_i))^2 + lam * int f''(t)^2 dt (``scipy.interpolate.make_smoothing_spline``).
For samples h apart the sum is (1/h) int (y - f)^2 dt, so a sinusoid of angular frequency
w passes with the gain H(w) = 1 / (1 + lam h w^4): the magnitude response of a
second-order Butterworth low-pass applied forward and backward (zero lag), whose gain is
1/2 at the cut-off w_c = (lam h)^(-1/4). The cut-off is therefore given in Hz and turned
into lam = 1 / (h (2 pi f_c)^4) (``smoothing_lambda``). The default f_c = 6 Hz is the
cut-off Winter (Biomechanics and Motor Control of Human Movement, 2009) recommends for
kinematics of voluntary movement: a 1 Hz component keeps 99.9% of its amplitude
(1 / (1 + (1/6)^4)), while measurement noise above 10 Hz, which finite differences
amplify by w and w^2, is cut by more than 88%. Velocities and accelerations are the
spline's analytic derivatives, never finite differences of the samples.
"""

from __future__ import annotations

import csv
import math
import os
import stat
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator
from scipy.interpolate import make_smoothing_spline

from ocp.errors import InputError
from ocp.model import ModelError, MusculoskeletalModel
from ocp.movements.library import Trajectory, library_rate_hz
from ocp.movements.storage_files import write_storage

__all__ = [
    "DEFAULT_CUTOFF_HZ",
    "JOINT_ANGLE_SUFFIXES",
    "MIN_FRAMES",
    "JointAngleError",
    "JointAngleFile",
    "JointAngleWarning",
    "JointAngles",
    "is_joint_angle_path",
    "movement_from_file",
    "read_joint_angles",
    "smooth_derivatives",
    "smoothing_lambda",
    "write_joint_angles",
]

JOINT_ANGLE_SUFFIXES = (".mot", ".sto", ".csv")
DEFAULT_CUTOFF_HZ = 6.0
#: the lowest smoothing cut-off: a period of 100 s (1e-300 Hz gave an infinite smoothing
#: weight and scipy's "array must not contain infs or NaNs")
MIN_CUTOFF_HZ = 0.01
MIN_FRAMES = 5  # the fewest samples a cubic smoothing spline takes
MIN_WINDOW_FRAMES = 3
#: the most frames one movement of a file may have unless its entry raises ``max_frames``
#: (1,000 s at the library's 100 frames/s; q, qdot and qddot of myoarm_r's 38 DOFs: 87 MiB)
MAX_FRAMES = 100_000
#: the highest ``max_frames`` an entry may ask for
MAX_FRAMES_LIMIT = 10_000_000
MOVING_THRESHOLD_PCT_ROM = 1.0
_TOLERANCE = 1e-9


class JointAngleError(ModelError):
    """A joint-angle file that cannot be used; the message is one line naming the file and
    the line or column."""


class JointAngleWarning(UserWarning):
    """Values of a joint-angle file clipped into the model's joint range."""


def is_joint_angle_path(entry: str) -> bool:
    """Whether a movement entry names a joint-angle file (``.mot``, ``.sto``, ``.csv``).

    Parameters
    ----------
    entry : str
        A ``movements:`` entry.

    Returns
    -------
    bool
        True when the entry ends in one of ``JOINT_ANGLE_SUFFIXES`` (any case).
    """
    return str(entry).lower().endswith(JOINT_ANGLE_SUFFIXES)


@dataclass(frozen=True)
class JointAngles:
    """The samples of a joint-angle file on the model's DOFs, in model units (rad, m).

    Attributes
    ----------
    path : Path
        The file read.
    time : np.ndarray
        (n,) sample times in s, strictly increasing.
    dofs : tuple of str
        The model DOF of each value column.
    columns : tuple of str
        The file's column name of each value column (same order as ``dofs``).
    values : np.ndarray
        (n, len(dofs)) joint angles in rad (hinge) or m (slide), inside the joint ranges.
    in_degrees : bool
        Whether the file's rotational values were in degrees.
    clipped : dict
        Per file column, the number of samples clipped into the range (``out_of_range:
        clip``).
    """

    path: Path
    time: np.ndarray
    dofs: tuple[str, ...]
    columns: tuple[str, ...]
    values: np.ndarray
    in_degrees: bool
    clipped: dict[str, int]


def _fail(path: Path, where: str, what: str) -> JointAngleError:
    return JointAngleError(f"{path}: {where}: {what}" if where else f"{path}: {what}")


_FILE_TYPES = {
    stat.S_ISDIR: "a folder",
    stat.S_ISFIFO: "a FIFO (named pipe)",
    stat.S_ISSOCK: "a socket",
    stat.S_ISCHR: "a character device",
    stat.S_ISBLK: "a block device",
}


def _decode(path: Path) -> str:
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise JointAngleError(f"{path}: no such file") from None
    except OSError as exc:
        raise JointAngleError(f"{path}: cannot read the file ({exc.strerror})") from None
    if not stat.S_ISREG(mode):  # reading a FIFO or a device would wait forever
        what = next((name for test, name in _FILE_TYPES.items() if test(mode)), "not a file")
        raise JointAngleError(
            f"{path}: {what}, not a regular file; allowed: a .mot, .sto or .csv file"
        )
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise JointAngleError(f"{path}: cannot read the file ({exc.strerror})") from None
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise _fail(
            path, f"line {line}", f"byte 0x{raw[exc.start]:02x} is not UTF-8 text"
        ) from None


def _split(line: str) -> list[str]:
    return [c.strip() for c in line.split("\t")] if "\t" in line else line.split()


def _read_opensim(path: Path, text: str) -> tuple[bool | None, list[str], list[tuple[int, list]]]:
    """(inDegrees or None, column names, [(line number, cells)]) of an OpenSim file."""
    lines = text.splitlines()
    end = next((i for i, s in enumerate(lines) if s.strip().lower() == "endheader"), None)
    if end is None:
        raise _fail(
            path,
            "",
            "no 'endheader' line; an OpenSim .mot/.sto file starts with a header "
            "(name, version=1, nRows=, nColumns=, inDegrees=yes|no) ended by endheader",
        )
    in_degrees, counts = None, {}
    degrees_line = 0
    for number, line in enumerate(lines[:end], start=1):
        key, sep, value = line.partition("=")
        key, value = key.strip().lower(), value.strip()
        if not sep:
            continue
        if key == "indegrees":
            if value.lower() not in ("yes", "no"):
                raise _fail(path, f"line {number}", f"inDegrees={value!r}; allowed: yes, no")
            if in_degrees is not None and in_degrees != (value.lower() == "yes"):
                raise _fail(
                    path,
                    f"line {number}",
                    f"inDegrees={value} contradicts inDegrees="
                    f"{'yes' if in_degrees else 'no'} at line {degrees_line}; allowed: one "
                    "inDegrees line",
                )
            in_degrees, degrees_line = value.lower() == "yes", number
        elif key in ("nrows", "ncolumns"):
            try:
                count = int(value)
            except ValueError:
                raise _fail(path, f"line {number}", f"{key}={value!r} is not an integer") from None
            if key in counts and counts[key][0] != count:
                raise _fail(
                    path,
                    f"line {number}",
                    f"{lines[number - 1].strip()} contradicts line {counts[key][1]} "
                    f"({lines[counts[key][1] - 1].strip()}); allowed: one {key} line",
                )
            counts[key] = (count, number)
    header = next((i for i in range(end + 1, len(lines)) if lines[i].strip()), None)
    if header is None:
        raise _fail(path, "", "no column names after endheader")
    names = _split(lines[header])
    rows = [(i + 1, _split(lines[i])) for i in range(header + 1, len(lines)) if lines[i].strip()]
    for key, actual in (("nrows", len(rows)), ("ncolumns", len(names))):
        if key in counts and counts[key][0] != actual:
            what = "data rows" if key == "nrows" else "columns"
            raise _fail(
                path,
                f"line {counts[key][1]}",
                f"the header says {key[0]}{key[1:].capitalize()}={counts[key][0]} "
                f"but the file has {actual} {what}",
            )
    return in_degrees, names, rows


def _read_csv(path: Path, text: str) -> tuple[list[str], list[tuple[int, list]]]:
    reader = csv.reader(text.splitlines())
    rows = []
    try:
        for number, row in enumerate(reader, start=1):
            rows.append((number, [c.strip() for c in row]))
    except csv.Error as exc:  # a cell over csv.field_size_limit() (131,072 characters)
        line = reader.line_num
        what = f"not valid CSV ({exc}); allowed: one number per cell"
        raise _fail(path, f"line {line}", what) from None
    rows = [(n, r) for n, r in rows if any(r)]
    if not rows:
        raise _fail(path, "", "empty file; expected a header line 'time,<joint>,...'")
    return rows[0][1], rows[1:]


def _numbers(path: Path, names: list[str], rows: list[tuple[int, list]]) -> np.ndarray:
    data = np.empty((len(rows), len(names)))
    for r, (number, cells) in enumerate(rows):
        if len(cells) != len(names):
            raise _fail(
                path, f"line {number}", f"{len(cells)} cells, expected {len(names)} (the columns)"
            )
        for c, cell in enumerate(cells):
            try:
                value = float(cell)
            except ValueError:
                raise _fail(
                    path, f"line {number}, column {names[c]!r}", f"{cell!r} is not a number"
                ) from None
            if not math.isfinite(value):
                raise _fail(
                    path,
                    f"line {number}, column {names[c]!r}",
                    f"{cell} (allowed: a finite number)",
                )
            data[r, c] = value
    return data


def _coordinate(name: str) -> str:
    """An OpenSim 4 state path ``/jointset/<joint>/<coordinate>/value`` as the coordinate."""
    parts = name.strip("/").split("/")
    return parts[-2] if len(parts) >= 3 and parts[-1] == "value" else name


def _map_columns(
    path: Path, model: MusculoskeletalModel, names: list[str], columns: dict[str, str | None]
) -> list[tuple[int, str]]:
    """(file column index, model DOF) of every used column."""
    for key in columns:
        if key not in names[1:]:
            raise _fail(
                path,
                f"columns: {key!r}",
                f"is not a column of the file; its columns: {', '.join(names[1:])}",
            )
    used, seen = [], {}
    for c, name in enumerate(names[1:], start=1):
        if name in columns:
            dof = columns[name]
            if dof is None:
                continue
            if dof not in model.dof_names:
                raise _fail(
                    path,
                    f"columns: {name!r}",
                    f"maps to {dof!r}, not a DOF of {model.name!r}; allowed: "
                    + ", ".join(model.dof_names),
                )
        else:
            dof = _coordinate(name)
            if dof not in model.dof_names:
                raise _fail(
                    path,
                    f"column {name!r}",
                    f"unknown column: not a DOF of {model.name!r}; map it with columns: "
                    f"{{{name}: <DOF>}} or leave it out with columns: {{{name}: null}}",
                )
        if dof in seen:
            raise _fail(
                path, f"column {name!r}", f"DOF {dof!r} is already given by column {seen[dof]!r}"
            )
        seen[dof] = name
        used.append((c, dof))
    if not used:
        raise _fail(path, "", "no joint column; expected time and one column per DOF")
    return used


def read_joint_angles(
    path: str | Path,
    model: MusculoskeletalModel,
    columns: dict[str, str | None] | None = None,
    in_degrees: bool | None = None,
    out_of_range: Literal["error", "clip"] = "error",
) -> JointAngles:
    """Read an OpenSim ``.mot``/``.sto`` file or a CSV of joint angles onto ``model``.

    ``.mot``/``.sto``: a header (free text and ``key=value`` lines such as ``version=1``,
    ``nRows=``, ``nColumns=``, ``inDegrees=yes|no``) ended by ``endheader``, then a line
    of tab- or space-separated column names and one line per sample. CSV: a header line,
    then one line per sample. The first column is ``time`` (s); every other column is a
    model DOF by name (an OpenSim 4 path ``/jointset/j/<coordinate>/value`` counts as the
    coordinate) or is mapped by ``columns``.

    Parameters
    ----------
    path : str or Path
        The file (UTF-8 text).
    model : MusculoskeletalModel
        Gives the DOF names, which DOFs are rotational (hinge: converted from degrees) and
        the joint ranges.
    columns : dict, optional
        ``{file column: model DOF}``; a DOF of None leaves the column out. Columns not in
        the table must be named by their DOF.
    in_degrees : bool, optional
        Units of the rotational columns. An OpenSim file's ``inDegrees`` header line
        decides; this is used only when the header has none. A CSV is in radians unless
        this is True.
    out_of_range : {"error", "clip"}
        A value outside its DOF's range: a ``JointAngleError``, or clipped into the range
        with one ``JointAngleWarning`` per column.

    Returns
    -------
    JointAngles
        Time and the used columns' values in rad (m for slide joints).

    Raises
    ------
    JointAngleError
        One line naming the file and the line or column: not UTF-8, a missing or wrong
        header (no ``endheader``, bad ``inDegrees``, ``nRows``/``nColumns`` not matching
        the data, a first column other than ``time``), a duplicate or unknown column, a
        cell that is not a number, NaN or inf, time not strictly increasing, fewer than
        ``MIN_FRAMES`` samples, or (``out_of_range: error``) a value outside its range.
    """
    path = Path(path)
    if out_of_range not in ("error", "clip"):
        raise ValueError(f"out_of_range: {out_of_range!r}; allowed: error, clip")
    text = _decode(path)
    suffix = path.suffix.lower()
    if suffix in (".mot", ".sto"):
        header_degrees, names, rows = _read_opensim(path, text)
        if header_degrees is None and in_degrees is None:
            raise _fail(
                path,
                "",
                "the header has no inDegrees line; add inDegrees=yes|no before endheader "
                "or give in_degrees",
            )
        degrees = header_degrees if header_degrees is not None else bool(in_degrees)
    elif suffix == ".csv":
        names, rows = _read_csv(path, text)
        degrees = bool(in_degrees)
    else:
        raise _fail(path, "", f"unknown file type {path.suffix!r}; allowed: .mot, .sto, .csv")
    if not names or names[0].lower() != "time":
        raise _fail(
            path, "header", f"the first column is {names[0] if names else ''!r}; expected 'time'"
        )
    duplicate = next((n for i, n in enumerate(names) if n in names[:i]), None)
    if duplicate is not None:
        raise _fail(path, f"column {duplicate!r}", "appears twice")
    used = _map_columns(path, model, names, dict(columns or {}))
    data = _numbers(path, names, rows)
    lines = [number for number, _ in rows]
    if len(rows) < MIN_FRAMES:
        raise _fail(
            path, "", f"{len(rows)} frames; at least {MIN_FRAMES} are needed (smoothing spline)"
        )
    time = data[:, 0]
    back = np.nonzero(np.diff(time) <= 0)[0]
    if back.size:
        r = int(back[0]) + 1
        raise _fail(
            path,
            f"line {lines[r]}",
            f"time {time[r]:g} is not after {time[r - 1]:g} (time must increase)",
        )
    index = model.dof_index([dof for _, dof in used])
    values = data[:, [c for c, _ in used]]
    hinge = model.mj_model.jnt_type[index] == int(mujoco.mjtJoint.mjJNT_HINGE)
    if degrees:
        values[:, hinge] = np.radians(values[:, hinge])
    lo, hi = model.dof_range[index, 0], model.dof_range[index, 1]
    outside = (values < lo - _TOLERANCE) | (values > hi + _TOLERANCE)
    clipped: dict[str, int] = {}
    for k in np.nonzero(outside.any(axis=0))[0]:
        column, dof = names[used[k][0]], used[k][1]
        unit = np.degrees if hinge[k] and degrees else (lambda x: x)
        name = "deg" if hinge[k] and degrees else ("rad" if hinge[k] else "m")
        r = int(np.nonzero(outside[:, k])[0][0])
        span = f"[{unit(lo[k]):.4g}, {unit(hi[k]):.4g}] {name} of DOF {dof!r}"
        if out_of_range == "error":
            raise _fail(
                path,
                f"line {lines[r]}, column {column!r}",
                f"{unit(values[r, k]):.6g} is outside the range {span} "
                "(out_of_range: clip clips it)",
            )
        clipped[column] = int(outside[:, k].sum())
        warnings.warn(
            f"{path}: column {column!r}: {clipped[column]} of {len(time)} values outside the "
            f"range {span} clipped into it (first at line {lines[r]})",
            JointAngleWarning,
            stacklevel=2,
        )
    values = np.clip(values, lo, hi)
    return JointAngles(
        path=path,
        time=time,
        dofs=tuple(dof for _, dof in used),
        columns=tuple(names[c] for c, _ in used),
        values=values,
        in_degrees=degrees,
        clipped=clipped,
    )


def smoothing_lambda(cutoff_hz: float, step: float) -> float:
    """The smoothing-spline weight lam whose gain is 1/2 at ``cutoff_hz``.

    With samples ``step`` apart, the spline of ``smooth_derivatives`` passes a sinusoid of
    frequency f with the gain 1 / (1 + lam * step * (2 pi f)^4) (the zero-lag
    second-order Butterworth response), so lam = 1 / (step * (2 pi f_c)^4).

    Parameters
    ----------
    cutoff_hz : float
        The cut-off f_c > 0 in Hz.
    step : float
        The sample spacing h > 0 in s.

    Returns
    -------
    float
        lam in s^3 (the units of sum (y - f)^2 / int f''^2).

    Raises
    ------
    InputError
        A cut-off or step that is not positive and finite, or whose weight is not
        (1e-300 Hz: infinite).
    """
    for name, value in (("cutoff_hz", cutoff_hz), ("step", step)):
        if not (math.isfinite(value) and value > 0):
            raise InputError(f"{name}: {value!r}; allowed: a positive number")
    with np.errstate(over="ignore", under="ignore", divide="ignore"):  # inf and 0 are caught
        lam = float(1.0 / (np.float64(step) * (2 * np.pi * np.float64(cutoff_hz)) ** 4))
    if not (math.isfinite(lam) and lam > 0):
        raise InputError(
            f"cutoff_hz: {cutoff_hz:g} Hz with samples {step:g} s apart gives the smoothing "
            f"weight {lam:g}; allowed: a cut-off from {MIN_CUTOFF_HZ:g} Hz whose weight "
            "1 / (step (2 pi cutoff)^4) is a positive finite number"
        )
    return lam


def smooth_derivatives(
    time: np.ndarray,
    values: np.ndarray,
    at: np.ndarray,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q, qdot, qddot at ``at`` from a cubic smoothing spline through the samples.

    The spline minimises sum_i (y_i - f(t_i))^2 + lam int f''^2 dt with lam from
    ``smoothing_lambda(cutoff_hz, mean step)``; qdot and qddot are its first and second
    derivatives (exact for the spline, no finite differences).

    Parameters
    ----------
    time : np.ndarray
        (n,) strictly increasing sample times, n >= ``MIN_FRAMES``.
    values : np.ndarray
        (n,) or (n, m) samples.
    at : np.ndarray
        Times to evaluate at, inside [time[0], time[-1]].
    cutoff_hz : float
        Half-gain frequency of the smoothing (default 6 Hz, see the module docstring).

    Returns
    -------
    tuple of np.ndarray
        q, qdot, qddot at ``at``, each of shape (len(at),) + values.shape[1:].

    Raises
    ------
    ValueError
        Fewer than ``MIN_FRAMES`` samples, a time that does not increase, or a bad cut-off.
    """
    time = np.asarray(time, dtype=float)
    if time.size < MIN_FRAMES or np.any(np.diff(time) <= 0):
        raise ValueError(
            f"time: {time.size} samples; allowed: at least {MIN_FRAMES}, strictly increasing"
        )
    step = (time[-1] - time[0]) / (time.size - 1)
    spline = make_smoothing_spline(time, values, lam=smoothing_lambda(cutoff_hz, step))
    at = np.asarray(at, dtype=float)
    return spline(at), spline.derivative(1)(at), spline.derivative(2)(at)


def _frame_count(start: float, stop: float, rate_hz: float) -> float:
    """The number of frames ``1 / rate_hz`` apart from ``start`` to ``stop`` (inclusive), as
    a float: ``inf`` when the span overflows (times near 1e306), never an OverflowError."""
    span = (stop - start) * rate_hz
    return math.floor(span + 1e-9) + 1.0 if math.isfinite(span) else math.inf


def _frames(start: float, stop: float, rate_hz: float) -> np.ndarray:
    n = int(_frame_count(start, stop, rate_hz))
    return start + np.arange(n) / rate_hz


def _trajectory(
    model: MusculoskeletalModel,
    angles: JointAngles,
    name: str,
    window: tuple[float, float],
    rate_hz: float,
    cutoff_hz: float,
    threshold_pct_rom: float,
) -> Trajectory:
    at = _frames(window[0], window[1], rate_hz)
    q_file, qdot_file, qddot_file = smooth_derivatives(angles.time, angles.values, at, cutoff_hz)
    index = model.dof_index(angles.dofs)
    lo, hi = model.dof_range[index, 0], model.dof_range[index, 1]
    q_file = np.clip(q_file, lo, hi)  # the spline may overshoot a sample at a limit
    ptp = np.ptp(q_file, axis=0)
    moving = ptp > threshold_pct_rom / 100 * model.range_of_motion[index]
    q = np.tile(model.neutral_posture, (len(at), 1))
    qdot, qddot = np.zeros_like(q), np.zeros_like(q)
    q[:, index] = np.where(moving, q_file, q_file[0])
    qdot[:, index] = np.where(moving, qdot_file, 0.0)
    qddot[:, index] = np.where(moving, qddot_file, 0.0)
    moving_dofs = tuple(d for d in model.dof_names if d in set(np.array(angles.dofs)[moving]))
    return Trajectory(name, np.arange(len(at)) / rate_hz, q, qdot, qddot, moving_dofs)


class JointAngleFile(BaseModel):
    """A ``movements:`` entry that is a joint-angle file (docs/joint_angle_files.md).

    Written as the path alone (``elbow.mot``) or as a mapping, for example
    ``{file: trial.mot, columns: {elbow: r_elbow_flex}, windows: {flex: [0, 2], ext: [2,
    4]}}``. Each window (or the whole file) is one movement named ``<name>/<window>`` (or
    ``<name>``), its time starting at 0.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    file: str = Field(description="path of a .mot, .sto or .csv file (relative: to the cwd)")
    name: str | None = Field(
        None, description="movement name in the tables (default: the file name without suffix)"
    )
    columns: dict[str, str | None] = Field(
        default_factory=dict,
        description="{file column: model DOF}, null leaves a column out; other columns must "
        "be named by their DOF",
    )
    windows: dict[str, tuple[float, float]] | None = Field(
        None, description="{movement: [start_s, end_s]}: several movements of one file"
    )
    out_of_range: Literal["error", "clip"] = Field(
        "error", description="a value outside its joint range: an error, or clipped (warning)"
    )
    in_degrees: bool | None = Field(
        None,
        description="units of a CSV's rotational columns (default radians); an OpenSim "
        "file's inDegrees header decides",
    )
    cutoff_hz: float = Field(
        DEFAULT_CUTOFF_HZ,
        ge=MIN_CUTOFF_HZ,
        le=1000,
        description="smoothing-spline cut-off (half gain), Hz",
    )
    rate_hz: float | None = Field(
        None,
        gt=0,
        le=10_000,
        description="frame rate of the movement (default: the movement library's, 100)",
    )
    moving_threshold_pct_rom: float = Field(
        MOVING_THRESHOLD_PCT_ROM,
        ge=0,
        le=100,
        description="a column moves when its range over the movement exceeds this % of ROM; "
        "others are held at their first value",
    )
    max_frames: int = Field(
        MAX_FRAMES,
        ge=MIN_WINDOW_FRAMES,
        le=MAX_FRAMES_LIMIT,
        description="the most frames a movement of this file may have (checked before "
        "anything is allocated); raise it for a longer recording",
    )

    @field_validator("file")
    @classmethod
    def _suffix(cls, value: str) -> str:
        if not is_joint_angle_path(value):
            raise ValueError(f"{value!r}: allowed: a path ending in .mot, .sto or .csv")
        return value

    @field_validator("name")
    @classmethod
    def _name(cls, value: str | None) -> str | None:
        if value is not None and (not value or "/" in value):
            raise ValueError(f"{value!r}: allowed: a non-empty name without '/'")
        return value

    @field_validator("windows")
    @classmethod
    def _windows(cls, value: dict | None) -> dict | None:
        if value is None:
            return value
        if not value:
            raise ValueError("empty; give at least one {movement: [start_s, end_s]}")
        for key, (start, stop) in value.items():
            if not key or "/" in key:
                raise ValueError(f"{key!r}: allowed: a non-empty name without '/'")
            if not (math.isfinite(start) and math.isfinite(stop) and stop > start):
                raise ValueError(f"{key}: [{start}, {stop}]; allowed: [start, end], end > start")
        return value

    @property
    def movement_name(self) -> str:
        """The name of the file's movement(s) in tables: ``name`` or the file's stem."""
        return self.name or Path(self.file).stem

    def keys(self) -> list[str]:
        """The movement names this entry gives (no file is read): ``<name>/<window>`` per
        window, or ``<name>``."""
        if self.windows is None:
            return [self.movement_name]
        return [f"{self.movement_name}/{w}" for w in self.windows]

    def read(self, model: MusculoskeletalModel) -> JointAngles:
        """The file's samples on ``model`` (``read_joint_angles`` with these options)."""
        return read_joint_angles(self.file, model, self.columns, self.in_degrees, self.out_of_range)

    def trajectories(self, model: MusculoskeletalModel) -> dict[str, Trajectory]:
        """One desired ``Trajectory`` per window (or of the whole file), by ``keys()``.

        Frames are ``1 / rate_hz`` apart from the window's start to its end (the last
        frame at or before it); q, qdot, qddot come from ``smooth_derivatives``. Columns
        whose smoothed range over the window exceeds ``moving_threshold_pct_rom`` are the
        trajectory's ``moving_dofs``; the other columns are held at their first-frame
        value, DOFs without a column at the model's neutral posture.

        Parameters
        ----------
        model : MusculoskeletalModel
            The model the movement is for.

        Returns
        -------
        dict
            ``{key: Trajectory}`` in the order of ``keys()``.

        Raises
        ------
        JointAngleError
            A bad file (``read_joint_angles``), a window outside the file's time span, a
            window with fewer than 3 frames, or with more than ``max_frames`` (checked
            before the frames are allocated; a span that overflows counts as too many).
        """
        angles = self.read(model)
        rate = float(self.rate_hz or library_rate_hz())
        span = (float(angles.time[0]), float(angles.time[-1]))
        windows = self.windows or {None: span}
        out = {}
        for key, (name, window) in zip(self.keys(), windows.items(), strict=True):
            where = f"windows: {name}" if name is not None else ""
            if window[0] < span[0] - _TOLERANCE or window[1] > span[1] + _TOLERANCE:
                raise _fail(
                    angles.path,
                    where,
                    f"[{window[0]:g}, {window[1]:g}] s is outside the file's time span "
                    f"[{span[0]:g}, {span[1]:g}] s",
                )
            window = (max(window[0], span[0]), min(window[1], span[1]))
            count = _frame_count(*window, rate)
            if count < MIN_WINDOW_FRAMES:
                raise _fail(
                    angles.path,
                    where or "time",
                    f"{window[1] - window[0]:g} s at {rate:g} frames/s is fewer than "
                    f"{MIN_WINDOW_FRAMES} frames",
                )
            if count > self.max_frames:  # checked before anything is allocated
                gib = count * model.n_dofs * 3 * 8 / 2**30
                memory = f"{gib:.3g} GiB" if math.isfinite(gib) else "more memory than exists"
                dofs = f"{model.n_dofs} DOF{'' if model.n_dofs == 1 else 's'}"
                raise _fail(
                    angles.path,
                    where or "time",
                    f"{window[1] - window[0]:g} s at {rate:g} frames/s is {count:.4g} frames "
                    f"({memory} for q, qdot and qddot of {dofs} alone); "
                    f"allowed: at most max_frames = {self.max_frames} frames (raise it in the "
                    f"entry, up to {MAX_FRAMES_LIMIT}: {{file: ..., max_frames: N}})",
                )
            out[key] = _trajectory(
                model,
                angles,
                key,
                window,
                rate,
                self.cutoff_hz,
                self.moving_threshold_pct_rom,
            )
        return out


def movement_from_file(
    model: MusculoskeletalModel, file: str | Path, **options: object
) -> Trajectory:
    """The desired trajectory of a whole joint-angle file (one call).

    Parameters
    ----------
    model : MusculoskeletalModel
        The model the movement is for.
    file : str or Path
        A ``.mot``, ``.sto`` or ``.csv`` file (``read_joint_angles``).
    **options
        Fields of ``JointAngleFile`` other than ``file`` and ``windows`` (``columns``,
        ``out_of_range``, ``in_degrees``, ``cutoff_hz``, ``rate_hz``, ``name``, ...).

    Returns
    -------
    Trajectory
        q, qdot, qddot at the frame rate (``JointAngleFile.trajectories``).

    Raises
    ------
    JointAngleError
        A bad file. ``pydantic.ValidationError`` for an unknown option, ValueError for
        ``windows``.
    """
    if "windows" in options:
        raise ValueError("windows: use JointAngleFile(...).trajectories(model) for windows")
    entry = JointAngleFile(file=str(file), **options)
    return next(iter(entry.trajectories(model).values()))


def write_joint_angles(
    path: str | Path,
    model: MusculoskeletalModel,
    time: np.ndarray,
    q: np.ndarray,
    dofs: list[str] | None = None,
    in_degrees: bool = True,
) -> Path:
    """Write joint angles as an OpenSim ``.mot``/``.sto`` file or a CSV (by suffix).

    The OpenSim header is ``<name>``, ``version=1``, ``nRows``, ``nColumns``,
    ``inDegrees``, ``endheader``, then tab-separated ``time`` and DOF columns. A CSV has
    no header for the units: write it with ``in_degrees=False`` (radians) unless the reader
    is told ``in_degrees: true``.

    Parameters
    ----------
    path : str or Path
        Where to write (``.mot``, ``.sto`` or ``.csv``).
    model : MusculoskeletalModel
        Says which DOFs are rotational (converted to degrees when ``in_degrees``).
    time : np.ndarray
        (n,) times in s.
    q : np.ndarray
        (n, len(dofs)) values in rad / m (or (n, n_dofs) with ``dofs`` None: all DOFs).
    dofs : list of str, optional
        The DOF of each column of ``q`` (default: every model DOF).
    in_degrees : bool
        Write rotational columns in degrees.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        A shape that does not match, an unknown DOF or file type.
    """
    path = Path(path)
    dofs = list(model.dof_names if dofs is None else dofs)
    q = np.array(q, dtype=float)
    time = np.asarray(time, dtype=float)
    if q.shape != (time.size, len(dofs)):
        raise ValueError(f"q: shape {q.shape}; expected {(time.size, len(dofs))} (time, dofs)")
    index = model.dof_index(dofs)
    hinge = model.mj_model.jnt_type[index] == int(mujoco.mjtJoint.mjJNT_HINGE)
    if in_degrees:
        q[:, hinge] = np.degrees(q[:, hinge])
    suffix = path.suffix.lower()
    if suffix in (".mot", ".sto"):
        return write_storage(path, time, dofs, q, in_degrees=in_degrees)
    if suffix != ".csv":
        raise ValueError(f"path: {path.name!r}; allowed: a .mot, .sto or .csv file")
    body = [",".join(["time", *dofs])]
    body += [",".join(repr(float(v)) for v in row) for row in np.column_stack([time, q])]
    path.write_text("\n".join(body) + "\n", encoding="utf-8")
    return path
