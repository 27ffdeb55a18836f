"""Readers of the saved tables of ``static_postures``, shared by its report and figures."""

from __future__ import annotations

import pandas as pd

from experiments.reporting.tools import Tables

__all__ = ["PRONATORS", "first", "meta_row", "solved", "supinating_muscles", "timing"]

PRONATORS = ("PT_r", "PQ_r")


def timing(tables: Tables) -> dict[str, float]:
    t = tables["timing"]
    return dict(zip(t["quantity"], t["value"], strict=True))


def meta_row(tables: Tables) -> pd.Series:
    return tables["static_meta"].iloc[0]


def supinating_muscles(tables: Tables) -> list[str]:
    return [m for m in str(meta_row(tables)["supinating_group"]).split(",") if m]


def solved(tables: Tables) -> pd.DataFrame:
    """The successful solutions of ``static_cmes``."""
    table = tables["static_cmes"]
    return table[table["success"]]


def first(df: pd.DataFrame, column: str) -> float:
    return float(df[column].iloc[0]) if len(df) else float("nan")
