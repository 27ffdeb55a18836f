"""Report of the experiment kind ``emg_control``: figures, summary and findings (Fig. 3-10).

:func:`report` draws the figures and writes the summary and findings from the saved tables
and the config alone (``experiments report DIR``): the result tables plus
``trace_kinematics`` and ``trace_excitation`` (the Fig. 3-10A repetition),
``emg_example_processed`` and ``emg_meta`` (movement count, failed movements, the selection
shown, the example's label), written by ``experiments/kinds/emg_control/run.py``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from experiments.core.context import RunContext
from experiments.kinds.emg_control.config import emg_source
from experiments.kinds.emg_control.figures import figures
from experiments.kinds.emg_control.targets import LOOP_MS_GOAL, SEED, TARGETS
from experiments.reporting.targets import Measurement, report_targets
from experiments.reporting.tools import (
    Tables,
    md_table,
)
from ocp.emg.decoding import RECRUITED, deviation_medians
from ocp.emg.synthetic import SYNTHETIC_LABEL

__all__ = ["report", "target_measurements"]


def report(config: Any, tables: Tables, ctx: RunContext) -> None:
    """Figures, summary and findings from the tables only (``experiments report DIR``).

    Parameters
    ----------
    config : experiments.kinds.emg_control.run.Config
        The run's config (typed loosely: this module sits below the one defining it).
    tables : mapping of str to pandas.DataFrame
        The tables ``experiments.kinds.emg_control.run.run`` writes.
    ctx : RunContext
        Where figures, summary and report go.
    """
    figures(config, tables, ctx)
    meta = tables["emg_meta"].iloc[0]
    failed = [key for key in str(meta.failed_movements).split(", ") if key]
    headline = _headline(tables["emg_tracking"], tables["emg_reconstruction"])
    timing, decoders = tables["loop_timing"], tables["decoder"]
    report_targets(ctx, TARGETS, target_measurements(config, tables, headline))
    ctx.summary(_summary(headline, timing, decoders, failed, emg_source(config)))
    ctx.report(
        _findings(
            config,
            headline,
            timing,
            decoders,
            tables["regression_variants"],
            tables.get("noise_sweep"),
            tables.get("decoder_floor"),
            tables.get("selection"),
            tables.get("nan_segments"),
            failed,
            int(meta.movements),
        )
    )


def target_measurements(config: Any, tables: Tables, headline: pd.DataFrame) -> list[Measurement]:
    """The seed targets of ``emg_control`` (Fig. 3-10) measured on the saved tables.

    Parameters
    ----------
    config
        The run's config (SYNTHETIC or recorded EMG, named in each case).
    tables
        ``decoder``, ``loop_timing`` and, when written, ``decoder_floor``.
    headline
        Per selection and split: the medians of :func:`ocp.emg.decoding.deviation_medians`.

    Returns
    -------
    list of Measurement
        Deviations and reconstruction error for the seed selection (train: the seed's
        analogue, and test), PCs, the reference loop time; a missed deviation says what the
        CMEs alone and an ideal subject give (``decoder_floor``).
    """
    source = emg_source(config)
    best = "seed" if "seed" in set(headline.selection) else "none"
    floor = tables.get("decoder_floor")
    floor = floor.set_index("case") if floor is not None else None

    stages = {
        "CMEs (no decoding)": "CMEs alone",
        "CMEs through their PCA": "through their PCA",
        "ideal subject": "ideal subject",
        "configured subject": "configured subject",
    }

    def chain(column: str) -> str:
        """The medians along the decoding chain (``decoder_floor``), or ``""``."""
        if floor is None:
            return ""
        parts = [
            f"{short} {float(floor.loc[case, column]):.1f}"
            for case, short in stages.items()
            if case in floor.index
        ]
        return "along the chain (sweep movements): " + ", ".join(parts) if parts else ""

    out = []
    for split in ("train", "test"):
        row = headline[(headline.selection == best) & (headline.split == split)]
        if row.empty:
            continue
        case = f"{source}, {best} selection, {split}"
        for name, column in (
            ("static_median", "static_median_pct_rom"),
            ("dynamic_median", "dynamic_median_pct_rom"),
            ("reconstruction_mean", "reconstruction_mean_pct"),
        ):
            out.append(Measurement(name, float(row[column].iloc[0]), case, chain(column)))
    decoders = tables["decoder"].set_index("selection")
    if best in decoders.index:
        for name in ("emg_pcs", "cme_pcs"):
            out.append(
                Measurement(
                    name,
                    float(decoders.loc[best, f"n_{name}"]),
                    f"{source}, {best} selection",
                    "the synthetic subject's 16 channels and 39 muscles, not the seed's"
                    if config.recordings is None
                    else "",
                )
            )
    timing = (
        tables["loop_timing"]
        .set_index("key")
        .rename(
            index=lambda k: k.replace("_mujoco", "_exact")  # folders before 2026-12-17
        )
    )
    ms = timing.ms_per_frame_median
    load = f"; 1-min load {float(timing.load_1min.iloc[0]):.1f}" if "load_1min" in timing else ""
    for key, forward, case in (
        ("loop_reference", "forward_reference", "reference step"),
        ("loop_realtime_exact", "forward_realtime_exact", "real-time step"),
    ):
        if key in timing.index and forward in timing.index:
            reason = (
                f"the forward step takes {float(ms[forward]):.2f} ms of it, the decoder "
                f"{float(ms.get('decoder', np.nan)):.3f} ms{load}"
            )
            out.append(Measurement("loop_ms", float(ms[key]), case, reason))
    return out


def _headline(tracking: pd.DataFrame, reconstruction: pd.DataFrame) -> pd.DataFrame:
    """Per selection and split: static and dynamic median deviation, reconstruction error."""
    rows = []
    for (selection, split), part in tracking.groupby(["selection", "split"], sort=False):
        rec = reconstruction[
            (reconstruction.selection == selection) & (reconstruction.split == split)
        ]
        rows.append(
            {
                "selection": selection,
                "split": split,
                "movements": part.movement.nunique(),
                "repetitions": len(part.groupby(["movement", "repetition"])),
                **deviation_medians([part], [rec]),
                "unstable": int(part.groupby(["movement", "repetition"]).unstable.first().sum()),
            }
        )
    return pd.DataFrame(rows)


def _summary(headline, timing, decoders, failed, source: str) -> str:
    lines = [
        f"{source} EMG. Median deviation, % of ROM; reconstruction, % of each muscle's peak CME:",
        headline.to_string(index=False, float_format=lambda v: f"{v:.2f}"),
        "",
        decoders[["selection", "n_emg_pcs", "n_cme_pcs", "status", "objective"]].to_string(
            index=False
        ),
        "",
        timing[["component", "ms_per_frame_median", "ratio_to_seed"]].to_string(
            index=False, float_format=lambda v: f"{v:.4f}"
        ),
    ]
    if failed:
        lines.append(f"Movements left out (failed CME solves): {', '.join(failed)}")
    return "\n".join(lines)


def _verdict(loop_ms: float) -> str:
    if loop_ms <= LOOP_MS_GOAL:
        return f"the {LOOP_MS_GOAL:g} ms target is met."
    return f"the {LOOP_MS_GOAL:g} ms target is **missed**; the forward step is the bottleneck."


def _section(title: str, text: str, table: pd.DataFrame) -> list[str]:
    """A report subsection: heading, optional paragraph, the table in Markdown."""
    return ["", f"### {title}", "", *([text, ""] if text else []), md_table(table)]


def _findings(
    config, headline, timing, decoders, variants, sweep, floor, selection, nan, failed, n_movements
) -> str:
    def value(selection_name, split, column):
        part = headline[(headline.selection == selection_name) & (headline.split == split)]
        return float(part[column].iloc[0]) if len(part) else float("nan")

    best = "seed" if "seed" in set(headline.selection) else "none"
    # result folders written before 2026-12-17 spell the exact kinematics "mujoco"
    row_of = timing.set_index("key").rename(index=lambda k: k.replace("_mujoco", "_exact"))
    loop, forward = row_of.loc["loop_reference"], row_of.loc["forward_reference"]
    loop_rt, forward_rt = row_of.loc["loop_realtime_exact"], row_of.loc["forward_realtime_exact"]
    poly = row_of.loc["forward_realtime_polynomial"]
    bare_ms = row_of.loc["mj_step"].ms_per_frame_median
    decoder_ms = row_of.loc["decoder"].ms_per_frame_median
    lines = [
        "## Findings",
        "",
        (
            f"All EMG here is **synthetic**: {SYNTHETIC_LABEL}. {n_movements} movements x "
            f"{config.subject.repetitions} repetitions"
            if config.recordings is None
            else f"Recorded EMG from {config.recordings} ({n_movements} movements); the sweep "
            "and the floor below use the SYNTHETIC subject"
        )
        + f", test repetitions {config.test_repetitions}.",
        "",
        "### Seed vs ours (Fig. 3-10)",
        "",
        "| measure | seed | ours, seed selection, test | ours, seed selection, train "
        "| ours, all data, test |",
        "| --- | --- | --- | --- | --- |",
    ]
    for label, column in (
        ("static DOFs, median deviation (% ROM)", "static_median_pct_rom"),
        ("dynamic DOFs, median deviation (% ROM)", "dynamic_median_pct_rom"),
        ("CME reconstruction error, mean (%)", "reconstruction_mean_pct"),
        ("CME reconstruction error, SD (%)", "reconstruction_sd_pct"),
    ):
        lines.append(
            f"| {label} | {SEED[column]:g} | {value(best, 'test', column):.2f} | "
            f"{value(best, 'train', column):.2f} | {value('none', 'test', column):.2f} |"
        )
    row = decoders.set_index("selection")
    lines += [
        f"| EMG PCs (99% variance) | {SEED['emg_pcs']} | {row.n_emg_pcs.get(best)} | | "
        f"{row.n_emg_pcs.get('none')} |",
        f"| CME PCs (99% variance) | {SEED['cme_pcs']} | {row.n_cme_pcs.get(best)} | | "
        f"{row.n_cme_pcs.get('none')} |",
        f"| loop time per 10 ms frame (ms), reference / real-time step | < {SEED['loop_ms']:g} "
        f"| {loop.ms_per_frame_median:.3f} / {loop_rt.ms_per_frame_median:.3f} | | |",
        "",
        "The seed fitted and evaluated on the same selected data (its Fig. 3-10 is the "
        "'train' column's analogue); the test column holds repetitions the decoder never saw. "
        "Reconstruction error: mean |decoded - CME| over a movement, in % of that muscle's "
        f"peak CME over the movement set, per movement, repetition and recruited muscle "
        f"(peak >= {RECRUITED:g}). The seed does not define its 13 +- 15%; this is our reading.",
        "",
        "### Loop time (target <= 0.2 ms per 10 ms frame on one core; seed < 2 ms)",
        "",
        f"- decoder alone: {decoder_ms * 1e3:.1f} us per frame (one 39 x 16 matrix-vector product "
        "and a clip; PCA and R are folded into W).",
        f"- forward step of the reference `MuscleDrivenSimulator`: "
        f"{forward.ms_per_frame_median:.3f} ms per frame, "
        f"{forward.ms_per_frame_median / max(loop.ms_per_frame_median, 1e-12):.0%} of the loop; "
        f"a bare `mj_step` x 5 costs {bare_ms:.3f} ms "
        f"({row_of.loc['mj_step_no_contacts'].ms_per_frame_median:.3f} ms with contacts off); "
        f"`mj_fwdPosition` x 5 alone (kinematics and the 39 wrapped tendons) "
        f"{row_of.loc['fwd_position'].ms_per_frame_median:.3f} ms: five MuJoCo steps by "
        "themselves are " + ("above" if bare_ms > LOOP_MS_GOAL else "within") + " the target.",
        f"- reference loop: {loop.ms_per_frame_median:.3f} ms "
        f"({loop.ratio_to_seed:.2f} x the seed's 2 ms): " + _verdict(loop.ms_per_frame_median),
        f"- real-time step (`RealTimeSimulator`, one {loop.frame_ms:g} ms MuJoCo step per frame, "
        f"MuJoCo kinematics): {forward_rt.ms_per_frame_median:.3f} ms, "
        f"{forward.ms_per_frame_median / max(forward_rt.ms_per_frame_median, 1e-12):.1f} x "
        f"faster than the reference step; loop {loop_rt.ms_per_frame_median:.3f} ms: "
        + _verdict(loop_rt.ms_per_frame_median),
        f"- its accuracy cost, against the reference step on the same excitations "
        f"({loop.movement}, controlled DOFs): on the CMEs mean "
        f"{forward_rt.vs_reference_cme_mean_pct_rom:.2f}% ROM, max "
        f"{forward_rt.vs_reference_cme_max_pct_rom:.2f}%; on the decoded EMG mean "
        f"{forward_rt.vs_reference_decoded_mean_pct_rom:.2f}%, max "
        f"{forward_rt.vs_reference_decoded_max_pct_rom:.2f}%. Tracking of the desired "
        f"trajectory from the decoded EMG: reference {forward.vs_desired_decoded_mean_pct_rom:.2f}"
        f"% ROM, real-time {forward_rt.vs_desired_decoded_mean_pct_rom:.2f}% (mean).",
        f"- with polynomial kinematics instead of MuJoCo's tendons: "
        f"{poly.ms_per_frame_median:.3f} ms (MuJoCo still computes its tendons for the "
        f"dynamics, so nothing is saved), deviation from the reference on the CMEs mean "
        f"{poly.vs_reference_cme_mean_pct_rom:.2f}%, max {poly.vs_reference_cme_max_pct_rom:.2f}%"
        " (postures past the fitted range are clipped). The reference stays the default of "
        "every verification; the real-time step is an option.",
        f"- 1-min load average during timing: {loop.load_1min:.2f} (shared 2-core machine).",
    ]
    if selection is not None and len(selection):
        dropped = selection[selection.dropped == "movement"].movement.tolist()
        lines += [
            "",
            f"Seed selection: dropped movements {', '.join(dropped) or 'none'} and "
            f"{int((selection.dropped == 'repetition').sum())} repetitions (worst mean "
            "deviation), then PCA and regression refitted. The seed dropped thumb_pinch "
            "pronated/supinated and the three fist_fe.",
        ]
    lines += _section("Regression variants (all data, test repetitions)", "", variants)
    if sweep is not None:
        lines += _section(
            "Noise and crosstalk sweep",
            f"Movements {', '.join(config.sweep.movements)}; the subject regenerated at each "
            "level (the other parameters as configured), decoder refitted on the train "
            "repetitions, medians over the test repetitions.",
            sweep,
        )
    if floor is not None:
        lines += _section(
            "Where the deviation comes from (sweep movements, test repetitions)",
            "Each row removes one more stage of the chain: the CMEs themselves in the forward "
            "check, the CMEs through their PCA only, an ideal subject (no noise, crosstalk, "
            "delay, jitter, gain or drift: the EMG carrier and the muscles no electrode "
            "records remain), the subject as configured.",
            floor,
        )
    if nan is not None:
        lines += [
            "",
            f"NaN segments: {len(nan)} ({config.processing.nan_policy}); see table `nan_segments`.",
        ]
    if failed:
        lines += ["", f"Left out after failed CME solves: {', '.join(failed)}."]
    return "\n".join(lines)
