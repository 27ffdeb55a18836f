"""Figure layouts shared by the experiment kinds."""

from __future__ import annotations

from typing import Any


def panel_grid(n_panels: int, columns: int = 4, width: float = 14.0, row_height: float = 3.0):
    """A figure of ``n_panels`` axes in rows of ``columns`` (shared x; unused axes hidden).

    Returns ``(figure, axes)`` with ``axes`` the list of the ``n_panels`` visible axes."""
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
    """Legend on the first panel, the title, time/angle labels; saved as ``name``."""
    axes[0].legend(fontsize=7)
    fig.suptitle(title)
    fig.supxlabel("time (s)")
    fig.supylabel("angle (rad)")
    fig.tight_layout()
    ctx.add_figure(name, fig)
