"""Report helpers shared by the experiment kinds: Markdown tables, figure setup and
layouts (``panel_grid``, ``finish_angle_panels``, ``figure_legend``), readable DOF names
(``dof_labels``), tables.

Every kind's ``report(config, tables, ctx)`` reads its tables either from the run that
just wrote them or from a result folder (``experiments report DIR``); :data:`Tables` is
the type of both.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from experiments.core.context import RunContext, SavedTables
from ocp.model import dof_table

#: what ``report()`` reads: the tables a run just wrote, or a result folder's saved ones
Tables = Mapping[str, pd.DataFrame] | SavedTables

__all__ = [
    "Tables",
    "dof_labels",
    "figure_legend",
    "finish_angle_panels",
    "md_table",
    "panel_grid",
    "range_text",
    "pyplot",
    "write_tables",
]


def md_table(df: pd.DataFrame, floatfmt: str = ".4g") -> str:
    """A Markdown (pipe) table of ``df`` without its index, by ``tabulate`` (as
    ``DataFrame.to_markdown``, but missing values stay empty in every column).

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
    from tabulate import tabulate

    rows = [[_plain(v) for v in row] for row in df.itertuples(index=False, name=None)]
    headers = [str(c) for c in df.columns]
    return tabulate(rows, headers=headers, tablefmt="pipe", floatfmt=floatfmt, missingval="")


def range_text(values: pd.Series, names: pd.Series, labels: Mapping[str, str]) -> str:
    """``from -0.12 (wrist flexion) to 0.73 (...)``: the lowest and highest of ``values``
    (the finite ones) with the name beside each, readable by ``labels``; ``""`` when none
    is finite."""
    ok = values.notna().to_numpy()
    v, n = values.to_numpy()[ok], names.to_numpy()[ok]
    if not len(v):
        return ""
    lo, hi = int(np.argmin(v)), int(np.argmax(v))
    return (
        f"from {v[lo]:.2f} ({labels.get(n[lo], n[lo])}) to {v[hi]:.2f} ({labels.get(n[hi], n[hi])})"
    )


def _plain(value: Any) -> Any:
    """A cell as tabulate takes it: numpy scalars as Python ones, NaN / None / NA as None
    (an empty cell)."""
    if value is None or (not isinstance(value, str) and pd.isna(value) is True):
        return None
    return value.item() if isinstance(value, np.generic) else value


def dof_labels(model: str) -> dict[str, str]:
    """Readable DOF names for figure titles and tables, from the model's DOF table.

    Parameters
    ----------
    model
        The model name of the config (``myohand_r``) or an MJCF path.

    Returns
    -------
    dict
        ``label`` by DOF name (``flexion_r`` -> ``wrist flexion``); a DOF without a label
        (or a model without a table) is absent: look names up with ``.get(name, name)``.
    """
    table = dof_table(str(model))
    if "label" not in table:
        return {}
    labelled = table[table.label.notna()]
    return dict(zip(labelled.dof.astype(str), labelled.label.astype(str), strict=True))


def figure_legend(fig: Any, ax: Any, ncols: int | None = None, **kwargs: Any) -> None:
    """One legend for the whole figure, right of its panels (constrained layout makes room
    for it inside the canvas, clear of a suptitle or supxlabel), from the handles of ``ax``.

    Parameters
    ----------
    fig
        A figure made with ``layout="constrained"`` (room for the legend is made there).
    ax
        The axes whose labelled artists the legend shows (they are the same in every panel).
    ncols
        Legend columns (default: one).
    **kwargs
        Passed to ``Figure.legend`` (``fontsize``, ``markerscale``, ...).
    """
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside right upper", ncols=ncols or 1, **kwargs)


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


def write_tables(
    ctx: RunContext,
    tables: dict[str, pd.DataFrame],
    timing: dict[str, bool | list[str]] | None = None,
) -> dict[str, pd.DataFrame]:
    """Write each table of a run (Parquet and CSV) and return them, for ``report()``.

    Parameters
    ----------
    ctx
        The run's context (``RunContext.write_table``).
    tables
        Tables by name.
    timing
        By table name, its wall-time content (``RunContext.write_table``'s ``timing``): True
        for the whole table, or its wall-time columns; a declared column the table lacks is
        left out (an empty table has no columns, a run without an option no column of it).

    Returns
    -------
    dict
        ``tables`` itself.
    """
    for name, table in tables.items():
        declared = (timing or {}).get(name, False)
        if declared is not True and declared:
            declared = [c for c in declared if c in table.columns]
        ctx.write_table(name, table, timing=declared)
    return tables


def panel_grid(n_panels: int, columns: int = 4, width: float = 14.0, row_height: float = 3.0):
    """A figure of ``n_panels`` axes in rows of ``columns`` (shared x; unused axes hidden;
    constrained layout, so titles, labels and a figure legend stay inside the canvas).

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
        rows,
        columns,
        figsize=(width, row_height * rows + 0.8),
        sharex=True,
        squeeze=False,
        layout="constrained",
    )
    axes: list[Any] = list(grid.ravel())
    for ax in axes[n_panels:]:
        ax.set_visible(False)
    return fig, axes[:n_panels]


def finish_angle_panels(ctx: Any, fig: Any, axes: list, title: str, name: str) -> None:
    """One legend for the figure (right of the panels), the title, time/angle labels; saved
    as ``name``.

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
    fig.suptitle(title)
    figure_legend(fig, axes[0], fontsize=8)
    fig.supxlabel("time (s)")
    fig.supylabel("angle (rad)")
    ctx.add_figure(name, fig)
