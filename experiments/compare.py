"""``experiments compare DIR1 DIR2``: two result folders, table by table."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from experiments.config import ConfigError


def compare_folders(first: Path, second: Path) -> pd.DataFrame:
    """One row per table: present in which folder, rows, columns, identical, and the largest
    absolute difference of the numeric columns where the shapes match."""
    for folder in (first, second):
        if not folder.is_dir():
            raise ConfigError(f"{folder}: not a result folder")
    names = sorted(
        {p.stem for p in first.glob("*.parquet")} | {p.stem for p in second.glob("*.parquet")}
    )
    rows = []
    for name in names:
        a_path, b_path = first / f"{name}.parquet", second / f"{name}.parquet"
        row = {"table": name, "in_first": a_path.is_file(), "in_second": b_path.is_file()}
        if row["in_first"] and row["in_second"]:
            a, b = pd.read_parquet(a_path), pd.read_parquet(b_path)
            row |= {"rows_first": len(a), "rows_second": len(b), "identical": a.equals(b)}
            same_shape = a.shape == b.shape and list(a.columns) == list(b.columns)
            numeric = a.select_dtypes("number").columns if same_shape else []
            diffs = [
                np.nanmax(np.abs(a[c].to_numpy(float) - b[c].to_numpy(float)))
                for c in numeric
                if len(a)
            ]
            row["max_abs_numeric_diff"] = float(max(diffs)) if diffs else float("nan")
            row["same_columns"] = list(a.columns) == list(b.columns)
        rows.append(row)
    return pd.DataFrame(rows)
