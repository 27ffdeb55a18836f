"""The movement_cmes report's figures: the first movement's traces, the CME heat map, the
deviation box plots and the desired-vs-measured stiffness scatter (seed Fig. 3-8, 3-9)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from experiments.core.config import ExperimentConfig
from experiments.core.context import RunContext
from experiments.reporting.tools import (
    figure_legend,
    finish_angle_panels,
    panel_grid,
    pyplot,
)
from ocp.movements.entries import movement_entry_keys

__all__ = ["deviation_boxplots", "heatmap_figure", "stiffness_figure", "trace_figure"]


def _first_key(config: ExperimentConfig) -> str:
    return movement_entry_keys(config.movements)[0]


def _level(label: str) -> str:
    """A stiffness label as the report writes it: ``"any"``, ``1 x K*``."""
    return '"any"' if label == "any" else f"{label} x K*"


def _first_cases(config: ExperimentConfig, tables) -> list[tuple[str, str]]:
    """(method, stiffness) of the first movement's simulated cases, in run order."""
    tracking = tables["tracking"]
    first = tracking[tracking.movement == _first_key(config)]
    return list(dict.fromkeys(zip(first.method, first.stiffness, strict=True)))


def _case_rows(
    config: ExperimentConfig, table: pd.DataFrame, method: str, label: str
) -> pd.DataFrame:
    """The rows of one case of the first movement in a per-frame table."""
    key = _first_key(config)
    return table[(table.movement == key) & (table.method == method) & (table.stiffness == label)]


def trace_figure(
    config: ExperimentConfig, tables, ctx: RunContext, method: str, labels: dict
) -> None:
    """Desired and simulated angles of the first movement's cDOFs, one line per level."""
    levels = [k for m, k in _first_cases(config, tables) if m == method]
    traces = {k: _case_rows(config, tables["trajectories"], method, k) for k in levels}
    first = traces[levels[0]]
    cdofs = list(pd.unique(_case_rows(config, tables["stiffness"], method, levels[0]).dof))
    time = pd.unique(first.time)
    fig, axes = panel_grid(len(cdofs))
    for ax, name in zip(axes, cdofs, strict=True):
        ax.plot(time, first[first.dof == name].q_desired, "k--", lw=2, label="desired")
        for label, trace in traces.items():
            ax.plot(time, trace[trace.dof == name].q_simulated, lw=1.2, label=_level(label))
        ax.set_title(labels.get(name, name), fontsize=9)
    title = f"{_first_key(config)}, {method}"
    finish_angle_panels(ctx, fig, axes, title, f"kinematic_traces_{method}")


def heatmap_figure(config: ExperimentConfig, tables, ctx: RunContext, method: str) -> None:
    """Excitations of the first movement at the method's last stiffness level."""
    plt = pyplot()

    label = [k for m, k in _first_cases(config, tables) if m == method][-1]
    cmes = _case_rows(config, tables["cmes"], method, label)
    muscles, time = list(pd.unique(cmes.muscle)), pd.unique(cmes.time)
    excitation = cmes.excitation.to_numpy().reshape(len(time), len(muscles))
    fig, ax = plt.subplots(figsize=(8, 8), layout="constrained")
    extent = [time[0], time[-1], len(muscles), 0]
    im = ax.imshow(excitation.T, aspect="auto", cmap="viridis", vmin=0, vmax=1, extent=extent)
    ax.set_yticks(np.arange(len(muscles)) + 0.5, muscles, fontsize=6)
    ax.set_xlabel("time (s)")
    levels = [k for m, k in _first_cases(config, tables) if m == method]
    shown = "" if len(levels) == 1 else f" (the last of the levels {', '.join(levels)})"
    ax.set_title(
        f"CMEs of {_first_key(config)}, {method}, at {_level(label)} only{shown}", fontsize=10
    )
    fig.colorbar(im, ax=ax, label="excitation")
    ctx.add_figure(f"cme_heatmap_{method}", fig)


def deviation_boxplots(tracking: pd.DataFrame, ctx: RunContext) -> None:
    """Mean deviation per cDOF and movement, one box per stiffness level and method."""
    plt = pyplot()

    controlled = tracking[tracking.controlled]
    groups = list(controlled.groupby(["stiffness", "method"], sort=False))
    fig, ax = plt.subplots(figsize=(max(6, len(groups)), 4.5), layout="constrained")
    ax.boxplot([g.mean_abs_dev_pct_rom.to_numpy() for _, g in groups])
    ax.set_xticks(
        range(1, len(groups) + 1), [f"{_level(k)}\n{m}" for (k, m), _ in groups], fontsize=8
    )
    ax.axhline(5.0, color="grey", ls=":", label="seed: < 5%")
    ax.set_ylabel("mean |deviation| (% ROM)\nper cDOF and movement")
    ax.set_xlabel("stiffness level and method")
    ax.legend()
    ctx.add_figure("deviation_boxplots", fig)


def stiffness_figure(ctx: RunContext, stiffness: pd.DataFrame, labels: dict) -> None:
    """Measured stiffness against coactivation (seed Fig. 3-6B/3-7B): one panel per method
    and level (a method's levels together), one colour per cDOF, one legend for the figure."""
    plt = pyplot()

    methods = list(dict.fromkeys(stiffness.method))
    cases = sorted(  # each method's levels in run order, one method after the other
        dict.fromkeys(zip(stiffness.method, stiffness.stiffness, strict=True)),
        key=lambda case: methods.index(case[0]),
    )
    dofs = list(dict.fromkeys(stiffness.dof))
    colours = dict(zip(dofs, plt.get_cmap("tab10").colors, strict=False))
    columns = min(len(cases), 3)
    rows = -(-len(cases) // columns)
    fig, axes = plt.subplots(
        rows,
        columns,
        figsize=(4.6 * columns + 2.0, 3.6 * rows + 0.6),
        squeeze=False,
        sharex=True,
        sharey=True,
        layout="constrained",
    )
    flat = list(axes.ravel())
    for ax in flat[len(cases) :]:
        ax.set_visible(False)
    for ax, (method, level) in zip(flat, cases, strict=False):
        part = stiffness[(stiffness.method == method) & (stiffness.stiffness == level)]
        for dof in dofs:
            group = part[part.dof == dof]
            ax.scatter(
                group.coactivation,
                group.k_measured,
                s=3,
                alpha=0.4,
                color=colours.get(dof),
                label=labels.get(dof, dof),
            )
        ax.axhline(0.0, color="grey", lw=0.6)
        ax.set_title(f"{method}, {_level(level)}", fontsize=9)
    fig.supxlabel("coactivation (eq. 3-11)")
    fig.supylabel("measured stiffness (N m/rad)")
    fig.suptitle("Measured stiffness against coactivation, per cDOF (below 0: see the text)")
    figure_legend(fig, flat[0], fontsize=8, markerscale=4)
    ctx.add_figure("stiffness_coactivation", fig)
