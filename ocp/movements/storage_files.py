"""OpenSim storage files (``.sto``, ``.mot``): time series with named columns.

The format (OpenSim's ``Storage`` and ``STOFileAdapter``, version 1): a header of
``key=value`` lines, the first line the table's name, then ``version=1``,
``nRows=<data rows>``, ``nColumns=<columns including time>``, ``inDegrees=yes|no``, ended
by a line ``endheader``; then one tab-separated line of column labels starting with
``time``, and one tab-separated line of numbers per frame. A controls file (what OpenSim's
``ControlSetController`` and CMC read and write) is such a table with one column per
actuator, named by the actuator, and ``inDegrees=no``.

Values are written with ``repr`` (17 significant digits), so a file read back gives the
same doubles.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ocp.errors import InputError

__all__ = ["StorageTable", "read_storage", "write_storage"]


@dataclass(frozen=True)
class StorageTable:
    """A time series read from an OpenSim storage file.

    Attributes
    ----------
    name : str
        The header's first line.
    time : np.ndarray
        (n,) times in s.
    labels : list of str
        The column labels after ``time``.
    values : np.ndarray
        (n, len(labels)) the columns, as written (degrees stay degrees).
    in_degrees : bool
        The header's ``inDegrees``.
    """

    name: str
    time: np.ndarray
    labels: list[str]
    values: np.ndarray
    in_degrees: bool


def write_storage(
    path: str | Path,
    time: np.ndarray,
    labels: list[str],
    values: np.ndarray,
    in_degrees: bool = False,
    name: str | None = None,
) -> Path:
    """Write a time series as an OpenSim storage file (``.sto`` or ``.mot``).

    Parameters
    ----------
    path : str or Path
        The file to write (suffix ``.sto`` or ``.mot``).
    time : np.ndarray
        (n,) strictly increasing times in s.
    labels : list of str
        One label per column (no tabs, not ``time``, unique).
    values : np.ndarray
        (n, len(labels)) finite values, written as given.
    in_degrees : bool
        The header's ``inDegrees`` (whether rotational columns are in degrees).
    name : str, optional
        The header's first line (default: the file's stem).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        A suffix other than .sto/.mot, shapes that do not match, bad labels, times not
        strictly increasing, or values that are not finite.
    """
    path = Path(path)
    if path.suffix.lower() not in (".sto", ".mot"):
        raise ValueError(f"path: {path.name!r}; allowed: a .sto or .mot file")
    time = np.asarray(time, dtype=float)
    values = np.asarray(values, dtype=float)
    labels = [str(label) for label in labels]
    if time.ndim != 1 or values.shape != (time.size, len(labels)):
        raise ValueError(
            f"values: shape {values.shape}; expected {(time.size, len(labels))} (time, labels)"
        )
    bad = [s for s in labels if not s or s.strip() != s or "\t" in s or "\n" in s]
    if bad or len(set(labels)) != len(labels) or "time" in labels:
        raise ValueError(
            f"labels: {bad or labels!r}; allowed: unique, non-empty, no tabs, no 'time'"
        )
    if time.size and np.any(np.diff(time) <= 0):
        raise ValueError("time: not strictly increasing")
    if not (np.isfinite(time).all() and np.isfinite(values).all()):
        raise ValueError("values: not all finite")
    lines = [
        name or path.stem,
        "version=1",
        f"nRows={time.size}",
        f"nColumns={len(labels) + 1}",
        f"inDegrees={'yes' if in_degrees else 'no'}",
        "endheader",
        "\t".join(["time", *labels]),
    ]
    lines += ["\t".join(repr(float(v)) for v in row) for row in np.column_stack([time, values])]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def read_storage(path: str | Path) -> StorageTable:
    """Read an OpenSim storage file written by ``write_storage`` (or by OpenSim).

    Parameters
    ----------
    path : str or Path
        A ``.sto``/``.mot`` file.

    Returns
    -------
    StorageTable
        Its name, time, labels, values and ``inDegrees`` (no when the header omits it).

    Raises
    ------
    InputError
        No ``endheader``, no ``time`` column, rows whose length differs from the labels',
        or ``nRows``/``nColumns`` that disagree with the data.
    """
    path = Path(path)
    lines = path.read_text(encoding="utf-8").splitlines()
    end = next((i for i, s in enumerate(lines) if s.strip().lower() == "endheader"), None)
    if end is None:
        raise InputError(f"{path}: no 'endheader' line")
    header = {}
    for line in lines[:end]:
        key, sep, value = line.partition("=")
        if sep:
            header[key.strip().lower()] = value.strip()
    body = [s for s in lines[end + 1 :] if s.strip()]
    if not body:
        raise InputError(f"{path}: no column labels after endheader")
    names = body[0].split("\t")
    if names[0].strip().lower() != "time":
        raise InputError(f"{path}: the first column is {names[0]!r}; expected 'time'")
    rows = [s.split("\t") for s in body[1:]]
    if any(len(r) != len(names) for r in rows):
        raise InputError(f"{path}: a data row does not have {len(names)} columns")
    data = np.array(rows, dtype=float).reshape(len(rows), len(names))
    for key, actual in (("nrows", len(rows)), ("ncolumns", len(names))):
        if key in header and int(header[key]) != actual:
            raise InputError(f"{path}: {key}={header[key]} but the file has {actual}")
    return StorageTable(
        name=lines[0].strip() if end > 0 else "",
        time=data[:, 0],
        labels=[s.strip() for s in names[1:]],
        values=data[:, 1:],
        in_degrees=header.get("indegrees", "no").lower() == "yes",
    )
