"""``experiments compare DIR1 DIR2``: two result folders, table by table and column by column.

Equality is pandas' (``pandas.testing.assert_series_equal`` with ``check_exact``): same
dtype, same values, NaN equal to NaN. What may differ is left out by ``ignore`` patterns
(``fnmatch``): ``TABLE`` leaves a whole table out, ``TABLE.COLUMN`` one column
(``*.solve_seconds``: that column in every table). ``TIMING`` is the preset for wall-time
tables and columns, which differ between any two runs.
"""

from __future__ import annotations

import glob
import json
from collections.abc import Sequence
from dataclasses import dataclass
from fnmatch import fnmatch
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from experiments.core.config import ConfigError
from experiments.core.result_folder import read_result_table

__all__ = ["TIMING", "Comparison", "compare_folders", "declared_timing", "format_comparison"]

#: the fields of ``Comparison.columns``
COLUMN_FIELDS = ["table", "column", "differing_rows", "first_row", "max_abs_diff", "detail"]

#: the wall-time tables and columns of the bundled kinds by name, for result folders written
#: before each table declared its timing (``declared_timing``); new folders never use it
TIMING = (
    "timing",
    "solver_timing",
    "loop_timing",
    "fit_wall",
    "throughput",
    "precision_speedup",
    "seed_targets_timing",
    "*.*seconds",
    "*.*_ms",
    "*.*cpu*",
    "*.*_us",
    "*.*us_per_*",
    "*.*_per_s",
    "*.speedup*",
)


def declared_timing(folder: Path) -> tuple[str, ...]:
    """The ``--ignore-timing`` patterns of a result folder: the tables (``TABLE``) and
    columns (``TABLE.COLUMN``) that its manifest declares as wall time (``timing``,
    written by ``RunContext.write_table``), or :data:`TIMING`'s name patterns for a folder
    written before tables declared their timing."""
    try:
        manifest = json.loads((Path(folder) / "manifest.json").read_text())
        declared = manifest["timing"]
    except (OSError, ValueError, KeyError, TypeError):
        return TIMING
    return tuple(  # glob.escape: the names are matched literally by the fnmatch patterns
        glob.escape(table) if column == "*" else f"{glob.escape(table)}.{glob.escape(column)}"
        for table, columns in declared.items()
        for column in columns
    )


@dataclass(frozen=True)
class Comparison:
    """The result of ``compare_folders``.

    Attributes
    ----------
    tables : one row per table: ``table``, ``status`` (identical, differs, ignored,
        only_first, only_second), ``rows_first``, ``rows_second``, ``differing_columns``
        and ``ignored_columns`` (comma-separated).
    columns : one row per differing column: ``table``, ``column``, ``differing_rows``
        (``-1`` when the tables' rows do not align), ``first_row`` (index of the first
        differing row, ``-1`` when none aligns), ``max_abs_diff`` (numeric columns, NaN
        otherwise) and ``detail`` (what differs: the row count, the dtype, or the two values
        at the first differing row).
    """

    tables: pd.DataFrame
    columns: pd.DataFrame

    @property
    def identical(self) -> bool:
        """True when every table not ignored is in both folders and equal."""
        return bool(self.tables.status.isin(["identical", "ignored"]).all())


def _ignored(name: str, patterns: Sequence[str]) -> bool:
    return any(fnmatch(name, p) for p in patterns)


def _plain(value: object) -> object:
    """A numpy scalar as the Python value it holds (so it prints as ``2.5``)."""
    return value.item() if isinstance(value, np.generic) else value


def _column_difference(table: str, column: str, a: pd.Series, b: pd.Series) -> dict | None:
    """None when equal, else the detail row of a differing column."""
    try:
        pd.testing.assert_series_equal(a, b, check_exact=True, check_names=False)
        return None
    except AssertionError:
        pass
    row = {"table": table, "column": column, "differing_rows": -1, "max_abs_diff": np.nan}
    row |= {"first_row": -1, "detail": ""}
    if len(a) != len(b):
        return row | {"detail": f"{len(a)} rows vs {len(b)}"}
    if a.dtype != b.dtype:
        row["detail"] = f"dtype {a.dtype} vs {b.dtype}"
    values_a, values_b = a.to_numpy(), b.to_numpy()
    with np.errstate(invalid="ignore"):
        same = np.asarray(values_a == values_b, dtype=bool) | (
            a.isna().to_numpy() & b.isna().to_numpy()
        )
    row["differing_rows"] = int((~same).sum())
    if (~same).any():
        first = int(np.argmax(~same))
        row["first_row"] = first
        shown = f"row {first}: {_plain(values_a[first])!r} vs {_plain(values_b[first])!r}"
        row["detail"] = f"{row['detail']}; {shown}" if row["detail"] else shown
    numeric = pd.api.types.is_numeric_dtype(a) and pd.api.types.is_numeric_dtype(b)
    if numeric and not pd.api.types.is_bool_dtype(a):
        diff = np.abs(a.to_numpy(float) - b.to_numpy(float))
        finite = diff[np.isfinite(diff)]
        row["max_abs_diff"] = float(finite.max()) if finite.size else np.nan
    return row


def compare_folders(first: Path, second: Path, ignore: Sequence[str] = ()) -> Comparison:
    """Compare every Parquet table of two result folders.

    Parameters
    ----------
    first, second : result folders (``results/<name>/``).
    ignore : ``fnmatch`` patterns of tables (``TABLE``) and columns (``TABLE.COLUMN``) to
        leave out, e.g. ``TIMING``.

    Raises
    ------
    ConfigError : a folder is not a result folder (a folder with ``manifest.json`` and
        ``config.yaml``, as ``experiments report`` requires; two folders of anything else
        were "identical"), or neither holds a table.
    """
    for folder in (first, second):
        folder = Path(folder)
        if not (folder / "manifest.json").is_file() or not (folder / "config.yaml").is_file():
            raise ConfigError(
                f"{folder}: not a result folder (needs manifest.json and config.yaml)"
            )
    names = sorted(
        {p.stem for p in Path(first).glob("*.parquet")}
        | {p.stem for p in Path(second).glob("*.parquet")}
    )
    if not names:
        raise ConfigError(f"{first}, {second}: no table (*.parquet) in either folder to compare")
    tables, columns = [], []
    for name in names:
        a_path, b_path = Path(first) / f"{name}.parquet", Path(second) / f"{name}.parquet"
        row: dict = {"table": name, "rows_first": -1, "rows_second": -1}
        row |= {"differing_columns": "", "ignored_columns": ""}
        if _ignored(name, ignore):
            tables.append(row | {"status": "ignored"})
            continue
        if not (a_path.is_file() and b_path.is_file()):
            side = "first" if a_path.is_file() else "second"
            rows = pq.ParquetFile(a_path if side == "first" else b_path).metadata.num_rows
            tables.append(row | {"status": f"only_{side}", f"rows_{side}": rows})
            continue
        a, b = read_result_table(a_path), read_result_table(b_path)
        row |= {"rows_first": len(a), "rows_second": len(b)}
        skipped = [c for c in {*a.columns, *b.columns} if _ignored(f"{name}.{c}", ignore)]
        differing = []
        for column in [c for c in a.columns if c not in skipped] + [
            c for c in b.columns if c not in skipped and c not in a.columns
        ]:
            if column not in a.columns or column not in b.columns:
                where = "only in the first" if column in a.columns else "only in the second"
                columns.append(
                    {"table": name, "column": column, "differing_rows": -1, "first_row": -1}
                    | {"max_abs_diff": np.nan, "detail": where}
                )
                differing.append(column)
                continue
            detail = _column_difference(name, column, a[column], b[column])
            if detail is not None:
                columns.append(detail)
                differing.append(column)
        status = "identical" if not differing and len(a) == len(b) else "differs"
        tables.append(
            row
            | {
                "status": status,
                "differing_columns": ", ".join(differing),
                "ignored_columns": ", ".join(sorted(skipped)),
            }
        )
    order = ["table", "status", "rows_first", "rows_second", "differing_columns"]
    table_frame = pd.DataFrame(tables, columns=[*order, "ignored_columns"])
    column_frame = pd.DataFrame(columns, columns=COLUMN_FIELDS)
    column_frame["detail"] = column_frame["detail"].fillna("")
    table_frame = table_frame.astype({"rows_first": int, "rows_second": int})
    column_frame = column_frame.astype({"differing_rows": int, "first_row": int})
    return Comparison(table_frame, column_frame)


def format_comparison(result: Comparison) -> str:
    """The text ``experiments compare`` prints: one line per table (status, row counts,
    differing columns) and, when any differ, one line per differing column (rows that
    differ, the first of them, the largest absolute difference, and what differs: the row
    count, the dtype, or the values at the first differing row).

    Parameters
    ----------
    result
        What ``compare_folders`` returned.

    Returns
    -------
    str
        The report, without a trailing newline.
    """
    tables = result.tables.drop(columns="ignored_columns").copy()
    for column in ("rows_first", "rows_second"):
        tables[column] = [str(n) if n >= 0 else "-" for n in tables[column]]
    lines = [tables.to_string(index=False)]
    if len(result.columns):
        columns = result.columns.copy()
        columns["differing_rows"] = [str(n) if n >= 0 else "all" for n in columns["differing_rows"]]
        columns["first_row"] = [str(n) if n >= 0 else "-" for n in columns["first_row"]]
        columns["max_abs_diff"] = [
            f"{v:.6g}" if np.isfinite(v) else "-" for v in columns["max_abs_diff"]
        ]
        lines += ["", "differing columns:", columns.to_string(index=False)]
    return "\n".join(lines)
