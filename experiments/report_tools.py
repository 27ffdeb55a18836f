"""Report helpers shared by the experiment kinds: Markdown tables, figure setup, tables.

Every kind's ``report(config, tables, ctx)`` reads its tables either from the run that
just wrote them or from a result folder (``experiments report DIR``); :data:`Tables` is
the type of both.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from experiments.runner import RunContext, SavedTables

#: what ``report()`` reads: the tables a run just wrote, or a result folder's saved ones
Tables = Mapping[str, pd.DataFrame] | SavedTables

__all__ = ["Tables", "md_table", "pyplot", "write_tables"]


def md_table(df: pd.DataFrame, floatfmt: str = ".4g") -> str:
    """A Markdown (pipe) table of ``df`` without its index, by ``DataFrame.to_markdown``.

    Parameters
    ----------
    df
        The table; floats are written with ``floatfmt``, missing values (NaN, None) as
        empty cells.
    floatfmt
        A ``format`` spec for floating-point cells (4 significant digits by default).

    Returns
    -------
    str
        The table, one line per row after the header and separator lines.
    """
    cells = df.astype(object).where(df.notna(), None)
    cells = cells.apply(lambda column: column.map(_plain))  # numpy scalars as Python ones
    return cells.to_markdown(index=False, floatfmt=floatfmt, missingval="")


def _plain(value: Any) -> Any:
    return value.item() if isinstance(value, np.generic) else value


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the non-interactive Agg backend (figures go to files).

    Returns
    -------
    module
        ``matplotlib.pyplot``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_tables(ctx: RunContext, tables: dict[str, pd.DataFrame]) -> dict[str, pd.DataFrame]:
    """Write each table of a run (Parquet and CSV) and return them, for ``report()``.

    Parameters
    ----------
    ctx
        The run's context (``RunContext.write_table``).
    tables
        Tables by name.

    Returns
    -------
    dict
        ``tables`` itself.
    """
    for name, table in tables.items():
        ctx.write_table(name, table)
    return tables
