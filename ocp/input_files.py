"""Reading the user's input files (muscle tables, EMG recordings, polynomial sets) so that
every failure is one line naming the field and the file.

Without this, pandas and Python name neither: a file that is not UTF-8 gave "'utf-8'
codec can't decode byte 0xff", an empty file "No columns to parse from file" and a bad
cell "could not convert string to float: 'abc'" (issue 17).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ocp.errors import InputError

__all__ = ["InputFileError", "float_columns", "read_csv_file", "read_text_file"]


class InputFileError(InputError):
    """An input file that cannot be read as what its field needs; one line naming both."""


def _undecodable(exc: UnicodeDecodeError) -> str:
    byte = exc.object[exc.start : exc.start + 1].hex()
    return f"not UTF-8 text (byte 0x{byte} at position {exc.start})"


def _check_regular(path: str | Path, field: str) -> None:
    """A path that exists but is not a regular file (a FIFO, whose reading would wait for a
    writer forever, a folder, a device) is one ``InputFileError``; a missing one is left to
    the reader's "no such file"."""
    target = Path(path)
    if target.exists() and not target.is_file():
        raise InputFileError(f"{field}: {path}: not a regular file (a FIFO, folder or device)")


def read_text_file(path: str | Path, field: str) -> str:
    """The UTF-8 text of the file that the config field ``field`` names.

    Parameters
    ----------
    path : the file.
    field : the config field that names it (``"polynomial_file"``), for the message.

    Returns
    -------
    str : the file's text.

    Raises
    ------
    InputFileError : "FIELD: PATH: no such file", "... not a regular file" (a FIFO would
        hang the read), "... cannot read (reason)" or "... not UTF-8 text (byte 0x.. at
        position N)".
    """
    _check_regular(path, field)
    try:
        return Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputFileError(f"{field}: no such file {path}") from None
    except UnicodeDecodeError as exc:
        raise InputFileError(f"{field}: {path}: {_undecodable(exc)}") from None
    except OSError as exc:
        raise InputFileError(f"{field}: {path}: cannot read ({exc.strerror})") from None


def read_csv_file(path: str | Path, field: str, **kwargs) -> pd.DataFrame:
    """``pandas.read_csv`` of the file that the config field ``field`` names.

    Parameters
    ----------
    path : the CSV file (UTF-8).
    field : the config field that names it (``"muscle_table"``, ``"recordings"``).
    **kwargs : passed to ``pandas.read_csv`` (``comment``, ``dtype``, ...).

    Returns
    -------
    pandas.DataFrame : the table, with at least one column.

    Raises
    ------
    InputFileError : no such file, not a regular file (a FIFO would hang the read), not
        UTF-8, empty (no header line), or malformed CSV (e.g. a row with more cells than
        the header), each naming the field and the file.
    """
    _check_regular(path, field)
    try:
        return pd.read_csv(path, encoding="utf-8", **kwargs)
    except FileNotFoundError:
        raise InputFileError(f"{field}: no such file {path}") from None
    except UnicodeDecodeError as exc:
        raise InputFileError(f"{field}: {path}: {_undecodable(exc)}") from None
    except pd.errors.EmptyDataError:
        raise InputFileError(f"{field}: {path}: empty (no header line of column names)") from None
    except pd.errors.ParserError as exc:
        detail = str(exc).strip().splitlines()[-1] if str(exc).strip() else "malformed"
        raise InputFileError(f"{field}: {path}: not a valid CSV table ({detail})") from None


def float_columns(table: pd.DataFrame, columns: list[str], where: str) -> np.ndarray:
    """The ``columns`` of ``table`` as a float array (rows, columns); a cell that is not a
    number is named by its column and row.

    Parameters
    ----------
    table : the table read from a file.
    columns : the columns that must be numbers.
    where : the file and field for the message (``"muscle table /x.csv"``).

    Returns
    -------
    numpy.ndarray : (len(table), len(columns)) floats (NaN cells stay NaN: the caller
        decides whether they are allowed).

    Raises
    ------
    InputFileError : "WHERE: C of muscle 'LABEL' is 'abc', not a number" (the index name
        and the row's label, or "data row N" for a table without an index).
    """
    out = np.empty((len(table), len(columns)))
    for k, column in enumerate(columns):
        values = pd.to_numeric(table[column], errors="coerce")
        bad = values.isna() & table[column].notna()
        if bad.any():
            i = int(np.argmax(bad.to_numpy()))
            label = table.index[i]
            if isinstance(table.index, pd.RangeIndex):
                row = f"data row {i + 1}"
            else:
                row = f"{table.index.name or 'row'} {label!r}"
            raise InputFileError(
                f"{where}: {column} of {row} is {table[column].iloc[i]!r}, not a number"
            )
        out[:, k] = values.to_numpy(dtype=float)
    return out
