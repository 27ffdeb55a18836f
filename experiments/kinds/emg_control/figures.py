"""The figures of the ``emg_control`` report (Fig. 3-10), from the saved tables alone."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from experiments.core.context import RunContext
from experiments.kinds.emg_control.config import emg_source
from experiments.kinds.emg_control.targets import SEED
from experiments.reporting.tools import (
    Tables,
    dof_labels,
    figure_legend,
    finish_angle_panels,
    panel_grid,
    pyplot,
)


def figures(config: Any, tables: Tables, ctx: RunContext) -> None:
    plt = pyplot()

    source = emg_source(config)
    if "trace_kinematics" in tables:
        _trace_figures(
            ctx, plt, tables["trace_kinematics"], tables["trace_excitation"], source, config.model
        )
    best = str(tables["emg_meta"].best.iloc[0])
    _histograms(ctx, plt, tables["emg_tracking"], best, source)
    if "noise_sweep" in tables:
        _sweep_figure(ctx, plt, tables["noise_sweep"])
    if "emg_example" in tables:
        label = str(tables["emg_meta"].example_label.iloc[0])
        _example_figure(ctx, plt, tables["emg_example"], tables["emg_example_processed"], label)


def _trace_figures(
    ctx, plt, kinematics: pd.DataFrame, excitation: pd.DataFrame, source: str, model: str
) -> None:
    """Fig. 3-10A (kinematic traces) and the CME reconstruction of the busiest muscles."""
    first = kinematics.iloc[0]
    labels = dof_labels(model)
    key, which = first.movement, f"repetition {first.repetition}, {first.selection}"
    dofs = list(dict.fromkeys(kinematics.dof))
    fig, axes = panel_grid(len(dofs))
    for ax, dof in zip(axes, dofs, strict=True):
        part = kinematics[kinematics.dof == dof]
        ax.plot(part.time, part.q_desired, "k", lw=2, label="desired")
        ax.plot(part.time, part.q_cme, color="grey", ls="--", label="CMEs")
        ax.plot(part.time, part.q_emg, "r", label=f"{source} EMG -> CMEs")
        ax.set_title(labels.get(dof, dof), fontsize=9)
    title = f"Fig. 3-10A: {key} ({which} selection), driven by {source} EMG"
    finish_angle_panels(ctx, fig, axes, title, "fig3_10a_trace")

    peak = excitation.groupby("muscle", sort=False).cme.max()
    top = peak.index[np.argsort(peak.to_numpy())[::-1][:8]]
    fig, axes = plt.subplots(2, 4, figsize=(14, 5.5), sharex=True, layout="constrained")
    for ax, muscle in zip(axes.ravel(), top, strict=False):
        part = excitation[excitation.muscle == muscle]
        ax.plot(part.time, part.cme, "k", label="CME")
        ax.plot(part.time, part.decoded, "r", label="decoded")
        ax.set_title(muscle, fontsize=9)
    for ax in axes.ravel()[len(top) :]:
        ax.set_visible(False)
    fig.suptitle(f"CME reconstruction from {source} EMG: {key} ({which} selection)")
    figure_legend(fig, axes[0, 0], fontsize=8)
    fig.supxlabel("time (s)")
    ctx.add_figure("cme_reconstruction_trace", fig)


def _histograms(ctx, plt, tracking: pd.DataFrame, best: str, source: str) -> None:
    """Fig. 3-10B/C: per-DOF mean deviation, static and dynamic, with and without selection."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.3), layout="constrained")
    for ax, kind, seed_key in zip(
        axes,
        ("static", "dynamic"),
        ("static_median_pct_rom", "dynamic_median_pct_rom"),
        strict=True,
    ):
        for selection, colour in (("none", "lightgrey"), (best, "tab:red")):
            part = tracking[(tracking.selection == selection) & (tracking.dof_kind == kind)]
            ax.hist(
                part.deviation_pct_rom,
                bins=30,
                range=(0, 60),
                color=colour,
                alpha=0.7,
                label=f"{selection} (median {part.deviation_pct_rom.median():.1f}%)",
            )
        ax.axvline(SEED[seed_key], color="k", ls="--", label=f"seed median {SEED[seed_key]}%")
        ax.set_xlabel(f"mean |deviation| of a {kind} DOF in a movement (% ROM)")
        ax.legend(fontsize=8)
    axes[0].set_ylabel("DOF x movement x repetition")
    fig.suptitle(f"Fig. 3-10B/C: static and dynamic DOFs, {source} EMG (train + test)")
    ctx.add_figure("fig3_10bc_deviation_histograms", fig)


def _sweep_figure(ctx, plt, sweep: pd.DataFrame) -> None:
    names = list(dict.fromkeys(sweep.parameter))
    fig, axes = plt.subplots(1, len(names), figsize=(5 * len(names), 4), sharey=True, squeeze=False)
    axes = axes[0]
    for ax, parameter in zip(axes, names, strict=True):
        part = sweep[sweep.parameter == parameter]
        ax.plot(part.value, part.static_median_pct_rom, "o-", label="static DOFs")
        ax.plot(part.value, part.dynamic_median_pct_rom, "s-", label="dynamic DOFs")
        ax.plot(part.value, part.reconstruction_mean_pct, "^:", label="CME reconstruction %")
        ax.set_xlabel(parameter.replace("_", " "))
        ax.legend(fontsize=8)
    axes[0].set_ylabel("median deviation (% ROM) / error (%)")
    fig.suptitle("Decoder limits on the SYNTHETIC subject (test repetitions)")
    fig.tight_layout()
    ctx.add_figure("noise_sweep", fig)


def _example_figure(ctx, plt, raw: pd.DataFrame, processed: pd.DataFrame, label: str) -> None:
    channels = [c for c in raw.columns if c not in ("data", "time")]
    fig, axes = plt.subplots(2, 1, figsize=(12, 6), sharex=True)
    for j, channel in enumerate(channels[:4]):
        axes[0].plot(raw.time, raw[channel] + 2 * j, lw=0.4)
        axes[1].plot(processed.time, processed[channel], label=channel)
    axes[0].set_title(f"raw, offset per channel ({label})", fontsize=8)
    axes[1].set_title("processed (demean, rectify, threshold, 10 Hz, 100 Hz)", fontsize=9)
    axes[1].legend(fontsize=7)
    axes[1].set_xlabel("time (s)")
    fig.tight_layout()
    ctx.add_figure("emg_example", fig)
