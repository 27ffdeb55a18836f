"""Experiment kind ``emg_control``: EMG-driven offline control through CMEs (seed Fig. 3-10).

Config and run; the report is ``experiments/kinds/emg_control/report.py``. CMEs of the movement
set at K* = 1 (the seed's sequential method, through ``solvers.movement``), a
SYNTHETIC subject made from them (``ocp/emg/synthetic.py``; the seed's recordings are not
public), the seed's processing (``ocp/emg/processing.py``), PCA + linear regression
(``problems/emg_decoder.py``, ``solvers/emg_regression.py``), decoded CMEs
forward-simulated in MuJoCo and scored (``ocp/emg/decoding.py``).

With ``recordings`` (a folder of CSV files, ``ocp.emg.processing.read_recording_set``) real
EMG replaces the synthetic subject; the sweep and the floor stay synthetic.

Stages: cmes, emg, fit, simulate (all data, then the seed's selection: the worst movements
and repetitions dropped, PCA and regression redone), regression variants, timing
(``ocp/emg/loop_timing.py``), sweep and floor (``solvers/emg_sweep.py``), write tables,
report. Beyond the result tables the report needs ``trace_kinematics`` and
``trace_excitation`` (the Fig. 3-10A repetition), ``emg_example_processed`` and
``emg_meta`` (movement count, failed movements, the selection shown, the example's label).
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np
import pandas as pd

import solvers.movement
from experiments.core.config import ConfigError
from experiments.core.context import RunContext
from experiments.fields.model import (
    load_configured_model,
    load_configured_parameters,
)
from experiments.kinds.emg_control.config import Config, emg_source
from experiments.kinds.emg_control.report import report
from experiments.kinds.emg_control.targets import LOOP_MS_GOAL, SEED
from experiments.reporting.tools import write_tables
from ocp.dynamics import MuscleDrivenSimulator
from ocp.emg.decoding import (
    Dataset,
    MovementCase,
    cme_tracking,
    evaluate,
    make_dataset,
    select_worst,
    split_pairs,
    synthetic_recordings,
)
from ocp.emg.loop_timing import time_control_loop
from ocp.emg.processing import (
    EMGRecording,
    read_recording_set,
)
from ocp.emg.synthetic import VirtualSubject
from ocp.kinematics_source import kinematics_provider
from ocp.movements import movement_keys
from ocp.movements.entries import build_movements
from problems.emg_decoder import EMGDecoder, EMGDecoderProblem
from problems.movement_cme import MovementCMEProblem
from problems.static_cme import CMEWeights
from solvers.emg_regression import fit_decoder, regression_variants
from solvers.emg_sweep import DecodingSetup, decoder_floor, subject_sweep
from solvers.result import NoSolution, SolveResult

__all__ = ["Config", "report", "run"]


# ---------------------------------------------------------------- run


class _Pass(NamedTuple):
    """One fit-decode-simulate pass: its decoder table row, decoder, rows and simulations."""

    row: dict
    decoder: EMGDecoder
    tracking: list[pd.DataFrame]
    reconstruction: list[pd.DataFrame]
    sims: dict


#: the wall-time content of the tables (``experiments compare --ignore-timing``)
TIMING: dict[str, bool | list[str]] = {
    "loop_timing": True,
    "decoder": ["solve_seconds", "setup_seconds"],
    "regression_variants": ["solve_seconds", "setup_seconds"],
}


def run(config: Config, ctx: RunContext) -> None:
    """All stages of the experiment; writes the tables and the report."""
    with ctx.stage("load"):
        model = load_configured_model(config)
        params = load_configured_parameters(config, model)
        kinematics = kinematics_provider(model, "exact")
    cases: dict[str, MovementCase] = {}
    failed = []
    with ctx.stage("cmes"):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            trajectories = build_movements(model, config.movements)
        for line in caught:
            ctx.log(f"[{config.name}] warning: {line.message}")
        for key in ctx.progress(list(trajectories), "CMEs at K* (sequential)"):
            desired = trajectories[key]
            problem = MovementCMEProblem.declare(
                model,
                params,
                desired,
                config.stiffness,
                CMEWeights(**config.weights.model_dump()),
                uncontrolled=config.uncontrolled_dofs,
                kinematics=kinematics,
            )
            solution = solvers.movement.solve_movement(  # the library's, as movement_cmes
                problem,
                "sequential",
                sequential=solvers.movement.SequentialOptions(qp_solver=config.solver),
                on_failed="raise" if config.on_failed_solve == "error" else "count",
            )
            sim = solvers.movement.forward_check(problem, solution).simulation
            if solution.failed_solves or not np.all(np.isfinite(solution.excitation)):
                failed.append(key)  # counted and left out: NaN CMEs cannot be decoded
                continue
            cases[key] = MovementCase(key, desired, solution.excitation, sim.q)
    if not cases:
        raise NoSolution("movements: every CME solve failed, nothing to decode")
    keys = list(cases)
    with ctx.stage("emg"):
        if config.recordings is None:
            subject = VirtualSubject.create(config.subject, model.muscle_names)
            raws, total = (
                synthetic_recordings(subject, cases),
                len(keys) * subject.config.repetitions,
            )
        else:
            found = read_recording_set(config.recordings, keys)
            raws, total = [(k, r, rec) for (k, r), rec in found.items()], len(found)
        with ctx.progress_bar(f"{emg_source(config)} EMG", total) as bar:
            data = make_dataset(raws, cases, config.processing, bar.advance)
    test = set(config.test_repetitions)
    excitation = {k: c.excitation for k, c in cases.items()}
    peak = np.max(np.vstack(list(excitation.values())), axis=0)
    simulator = MuscleDrivenSimulator(model, params, config.uncontrolled_dofs)

    def decode_pass(label: str, pairs: list[tuple[str, int]]) -> _Pass:
        """Fit on the train pairs, decode and simulate all of them."""
        with ctx.stage("fit"):
            train, _ = split_pairs(pairs, test)
            if not train:
                raise ConfigError(
                    "test_repetitions: no training repetition is left after selection"
                )
            problem, decoder, result = fit_decoder(data.emg, excitation, train, config.regression)
        with ctx.stage("simulate"):
            with ctx.progress_bar(f"decode + simulate ({label})", len(pairs)) as bar:
                track, recon, sims = evaluate(
                    model,
                    simulator,
                    decoder,
                    cases,
                    data,
                    pairs,
                    peak,
                    lambda key, rep: {
                        "split": "test" if rep in test else "train",
                        "selection": label,
                    },
                    bar.advance,
                )
        return _Pass(_decoder_row(label, problem, result, pairs, test), decoder, track, recon, sims)

    passes = {"none": decode_pass("none", sorted(data.emg))}
    selection_table = None
    if config.selection.enabled:  # the seed's: ranked on the first pass, PCA and R refitted
        s = config.selection
        first = pd.concat(passes["none"].tracking, ignore_index=True)
        _, kept_pairs, selection_table = select_worst(
            first, keys, s.drop_worst_movements, s.drop_worst_repetitions, s.drop_movements
        )
        passes["seed"] = decode_pass("seed", kept_pairs)
    sims = {label: p.sims for label, p in passes.items()}
    with ctx.stage("regression variants"):
        train, held = split_pairs(sorted(data.emg), test)
        variants = regression_variants(data.emg, excitation, train, held, peak, config.regression)
    with ctx.stage("timing"):
        timing = _loop_timing(config, model, simulator, passes["none"].decoder, cases, data)
    sweep = floor = None
    if config.sweep.enabled:
        with ctx.stage("sweep"):
            chosen = [k for k in movement_keys(config.sweep.movements) if k in cases]
            if not chosen:
                raise ConfigError("sweep.movements: none of them is among the solved movements")
            setup = DecodingSetup(
                model,
                simulator,
                {k: cases[k] for k in chosen},
                peak,
                config.processing,
                config.regression,
                tuple(config.test_repetitions),
            )
            sweep = subject_sweep(
                config.subject, ctx.progress(config.sweep.points(), "noise sweep"), setup
            )
            floor = decoder_floor(config.subject, setup)
    best = "seed" if "seed" in sims else "none"
    tables = {
        "emg_tracking": pd.concat(
            [t for p in passes.values() for t in p.tracking], ignore_index=True
        ),
        "emg_reconstruction": pd.concat(
            [t for p in passes.values() for t in p.reconstruction], ignore_index=True
        ),
        "cme_tracking": cme_tracking(model, cases),
        "decoder": pd.DataFrame([p.row for p in passes.values()]),
        "regression_variants": variants,
        "loop_timing": timing,
        "selection": selection_table,
        "nan_segments": pd.DataFrame(data.nan_rows) if data.nan_rows else None,
        "noise_sweep": sweep,
        "decoder_floor": floor,
        **_example_tables(data.example, emg_source(config)),
        **_trace_tables(config, model, cases, sims, best),
        "emg_meta": pd.DataFrame(
            [
                {
                    "movements": len(keys),
                    "failed_movements": ", ".join(failed),
                    "best": best,
                    "example_label": "" if data.example is None else data.example[0].label,
                }
            ]
        ),
    }
    tables = {name: table for name, table in tables.items() if table is not None}
    with ctx.stage("write tables"):
        write_tables(ctx, tables, TIMING)
    with ctx.stage("report"):
        report(config, tables, ctx)


def _decoder_row(
    label: str, problem: EMGDecoderProblem, result: SolveResult, pairs: list, test: set[int]
) -> dict:
    """The ``decoder`` table's row of one pass: data, PCA sizes, the solve's summary."""
    return {
        "selection": label,
        "movements": len({p[0] for p in pairs}),
        "train_repetitions": sum(p[1] not in test for p in pairs),
        "train_frames": problem.emg_scores.shape[0],
        "n_emg_pcs": problem.emg.n_components,
        "n_cme_pcs": problem.cme.n_components,
        "emg_variance_kept": float(problem.emg.explained.sum()),
        "cme_variance_kept": float(problem.cme.explained.sum()),
        **result.summary(),
        "max_abs_R": float(np.nanmax(np.abs(result.x))),
    }


def _loop_timing(config: Config, model, simulator, decoder, cases, data: Dataset) -> pd.DataFrame:
    """``time_control_loop`` on the trace movement's first processed repetition, with the
    target and the seed's time per frame."""
    key = config.trace_key() if config.trace_key() in cases else next(iter(cases))
    emg = next(v for k, v in data.emg.items() if k[0] == key)
    t = config.timing
    table = time_control_loop(
        model,
        simulator,
        decoder.weights,
        decoder.offset,
        cases[key],
        emg,
        decoder.decode(emg),
        t.decoder_frames,
        t.repeats,
    )
    at = table.columns.get_loc("load_1min")
    table.insert(at, "target_ms", LOOP_MS_GOAL)
    table.insert(at + 1, "seed_ms", SEED["loop_ms"])
    table.insert(at + 2, "ratio_to_seed", table.ms_per_frame_median / SEED["loop_ms"])
    return table


def _recording_table(recording: EMGRecording, source: str) -> pd.DataFrame:
    """A recording as a table: ``data`` (synthetic or recorded), ``time``, one column per
    channel."""
    table = pd.DataFrame(recording.data, columns=list(recording.channels))
    table.insert(0, "time", recording.time)
    table.insert(0, "data", source.lower())
    return table


def _example_tables(example, source: str) -> dict[str, pd.DataFrame]:
    """``emg_example`` (raw) and ``emg_example_processed`` of the first processed
    repetition, for the example figure; none without an example."""
    if example is None:
        return {}
    raw, processed = example
    return {
        "emg_example": _recording_table(raw, source),
        "emg_example_processed": _recording_table(processed, source),
    }


def _trace_tables(config: Config, model, cases, sims, best: str) -> dict[str, pd.DataFrame]:
    """The Fig. 3-10A trace: one repetition of the trace movement (a test one first, from
    the ``best`` selection when it kept the movement): desired, CME-driven and EMG-driven
    angle per cDOF (``trace_kinematics``), CME and decoded excitation per muscle
    (``trace_excitation``); none when the movement has no decoded repetition."""
    key = config.trace_key() if config.trace_key() in cases else next(iter(cases))
    test = sorted(config.test_repetitions)
    label = best if any(k == key for k, _ in sims[best]) else "none"
    runs = sims[label]
    reps = sorted((r not in test, r) for k, r in runs if k == key)  # a test repetition first
    if not reps:
        return {}
    rep = reps[0][1]
    (u, sim), case = runs[key, rep], cases[key]
    base = {"movement": key, "repetition": rep, "selection": label, "time": case.desired.time}
    kinematics = [
        pd.DataFrame(
            {
                **base,
                "dof": model.dof_names[i],
                "q_desired": case.desired.q[:, i],
                "q_cme": case.q_cme[:, i],
                "q_emg": sim.q[:, i],
            }
        )
        for i in model.controlled_index
    ]
    excitation = [
        pd.DataFrame({**base, "muscle": name, "cme": case.excitation[:, j], "decoded": u[:, j]})
        for j, name in enumerate(model.muscle_names)
    ]
    return {
        "trace_kinematics": pd.concat(kinematics, ignore_index=True),
        "trace_excitation": pd.concat(excitation, ignore_index=True),
    }
