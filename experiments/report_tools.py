"""Report helpers shared by the experiment kinds: Markdown tables, figure setup and
layouts (``panel_grid``, ``finish_angle_panels``), tables.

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

__all__ = ["Tables", "finish_angle_panels", "md_table", "panel_grid", "pyplot", "write_tables"]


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


def panel_grid(n_panels: int, columns: int = 4, width: float = 14.0, row_height: float = 3.0):
    """A figure of ``n_panels`` axes in rows of ``columns`` (shared x; unused axes hidden).

    Parameters
    ----------
    n_panels
        How many axes are visible; the grid has ``ceil(n_panels / columns)`` rows.
    columns
        Axes per row.
    width, row_height
        Figure width and the height of one row, in inches.

    Returns
    -------
    tuple
        ``(figure, axes)`` with ``axes`` the list of the ``n_panels`` visible axes.
    """
    import matplotlib.pyplot as plt

    rows = -(-n_panels // columns)
    fig, grid = plt.subplots(
        rows, columns, figsize=(width, row_height * rows), sharex=True, squeeze=False
    )
    axes: list[Any] = list(grid.ravel())
    for ax in axes[n_panels:]:
        ax.set_visible(False)
    return fig, axes[:n_panels]


def finish_angle_panels(ctx: Any, fig: Any, axes: list, title: str, name: str) -> None:
    """Legend on the first panel, the title, time/angle labels; saved as ``name``.

    Parameters
    ----------
    ctx
        The run's context (``RunContext.add_figure``, which closes the figure).
    fig, axes
        A figure of joint-angle panels and its axes (``panel_grid``).
    title
        The figure title.
    name
        The figure's file name without ``.png``.
    """
    axes[0].legend(fontsize=7)
    fig.suptitle(title)
    fig.supxlabel("time (s)")
    fig.supylabel("angle (rad)")
    fig.tight_layout()
    ctx.add_figure(name, fig)
