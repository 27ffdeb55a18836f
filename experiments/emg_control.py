"""Experiment kind ``emg_control``: EMG-driven offline control through CMEs (seed Fig. 3-10).

CMEs of the movement set at K* = 1 (the seed's sequential method, through
``solvers.movement``), a SYNTHETIC subject made from them (``ocp/emg/synthetic.py``;
the seed's recordings are not public), the seed's processing (``ocp/emg/processing.py``),
PCA + linear regression (``problems/emg_decoder.py``, ``solvers/emg_regression.py``), decoded CMEs
forward-simulated in MuJoCo, deviation in % of ROM for static and dynamic DOFs.

With ``recordings`` (a folder of CSV files, ``ocp.emg.read_recording_set``) real EMG
replaces the synthetic subject; the sweep and the floor stay synthetic.

Stages: cmes, emg, fit, simulate (all data, then the seed's selection: the
worst movements and repetitions dropped, PCA and regression redone), timing (decoder plus
forward step per 10 ms frame), sweep (motor noise, crosstalk, delay), write tables, report.
:func:`report` draws the figures and writes the summary and findings from the saved tables
and the config alone (``experiments report DIR``); what the figures need beyond the result
tables is written too: ``trace_kinematics`` and ``trace_excitation`` (the Fig. 3-10A
repetition), ``emg_example_processed`` and ``emg_meta`` (movement count, failed movements,
the selection shown, the example's label).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np
import pandas as pd
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    NonNegativeFloat,
    NonNegativeInt,
    PositiveFloat,
    PositiveInt,
    field_validator,
    model_validator,
)

import solvers.movement
from experiments.config import ExperimentConfig, Weights
from experiments.figures import finish_angle_panels, panel_grid
from experiments.runner import RunContext, SavedTables
from ocp.dynamics import MuscleDrivenSimulator, RealTimeSimulator
from ocp.emg.processing import EMGNaNError, ProcessingConfig, at_times, process, read_recording_set
from ocp.emg.synthetic import SYNTHETIC_LABEL, SubjectConfig, VirtualSubject
from ocp.kinematics_source import kinematics_provider
from ocp.measures import deviation_pct_rom
from ocp.model import load_model
from ocp.movements import Trajectory, build_movement, movement_keys
from ocp.parameters import load_muscle_parameters
from problems.emg_decoder import EMGDecoder, EMGDecoderProblem, fit_pca
from problems.movement_cme import MovementCMEProblem
from problems.static_cme import CMEWeights
from solvers.emg_regression import solve_regression

SEED = {  # the seed's published values (chapter 3, EMG part, Fig. 3-10)
    "static_median_pct_rom": 9.77,
    "dynamic_median_pct_rom": 18.99,
    "reconstruction_mean_pct": 13.0,
    "reconstruction_sd_pct": 15.0,
    "loop_ms": 2.0,
    "emg_pcs": 12,
    "cme_pcs": 22,
}
TARGET_LOOP_MS = 0.2
RECRUITED = 1e-3  # muscles whose peak CME stays below this are not scored in reconstruction
#: what ``report()`` reads: the tables a run just wrote, or a result folder's saved ones
Tables = Mapping[str, pd.DataFrame] | SavedTables


class RegressionOptions(BaseModel):
    """PCA and the regression R (seed eq. 3-12)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    variance: float = Field(0.99, gt=0.0, le=1.0, description="PCA variance kept")
    method: Literal["lstsq", "bounded"] = "lstsq"
    bound: PositiveFloat = Field(1.0, description="|R_ij| <= bound for the bounded variant")
    solver: Literal["clarabel", "osqp"] = "clarabel"


class SelectionOptions(BaseModel):
    """The seed's selection: drop the worst movements, then the worst repetitions of each."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    enabled: bool = True
    drop_worst_movements: NonNegativeInt = 5
    drop_worst_repetitions: NonNegativeInt = 2
    drop_movements: list[str] | None = Field(
        None, description="explicit 'name/variant' keys instead of the worst by deviation"
    )


class SweepOptions(BaseModel):
    """Deviation against subject parameters (subject regenerated, decoder refitted)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    enabled: bool = True
    movements: list[str] = Field(
        default_factory=lambda: [
            "grasp/neutral",
            "thumb_opposition/neutral",
            "wrist_fe/neutral",
            "fist_fe/neutral",
        ],
        min_length=1,
    )
    levels: dict[str, list[NonNegativeFloat]] = Field(
        default_factory=lambda: {
            "motor_noise": [0.0, 0.5, 1.0],
            "crosstalk": [0.0, 0.25, 0.5],
            "delay_s": [0.0, 0.05, 0.1],
        },
        description="subject parameter -> values; one curve each, the others as configured",
    )

    @field_validator("levels")
    @classmethod
    def _check_levels(cls, levels: dict[str, list[float]]) -> dict[str, list[float]]:
        allowed = [n for n, f in SubjectConfig.model_fields.items() if f.annotation is float]
        unknown = [n for n in levels if n not in allowed]
        if unknown:
            raise ValueError(f"unknown subject parameters {unknown}; allowed: {', '.join(allowed)}")
        if not levels or not all(levels.values()):
            raise ValueError("give at least one parameter with at least one value")
        return levels


class TimingOptions(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    decoder_frames: PositiveInt = 5000
    repeats: PositiveInt = 5


class Config(ExperimentConfig):
    kind: Literal["emg_control"]
    model: str = Field("myohand_r", description="myo_sim model name or MJCF path")
    movements: list[str] = Field(
        default_factory=lambda: ["all"],
        min_length=1,
        description="'name' or 'name/variant' from the movement library, or 'all' (17)",
    )
    stiffness: NonNegativeFloat = Field(1.0, description="CMEs at this multiple of K*")
    weights: Weights = Weights()
    solver: Literal["clarabel", "osqp"] = "clarabel"
    uncontrolled_dofs: Literal["prescribed", "held", "free"] = "prescribed"
    on_failed_solve: Literal["error", "count"] = "error"
    recordings: str | None = Field(
        None,
        description="folder of real CSV recordings (mapping.csv, name__variant__repNN.csv, "
        "time 0 at the movement start); default: the synthetic subject",
    )
    subject: SubjectConfig = SubjectConfig()
    processing: ProcessingConfig = ProcessingConfig()
    test_repetitions: list[PositiveInt] = Field(
        default_factory=lambda: [9, 10], description="1-based repetitions held out for testing"
    )
    regression: RegressionOptions = RegressionOptions()
    selection: SelectionOptions = SelectionOptions()
    sweep: SweepOptions = SweepOptions()
    timing: TimingOptions = TimingOptions()
    trace_movement: str = Field("grasp/neutral", description="movement of the Fig. 3-10A trace")

    @model_validator(mode="after")
    def _check(self) -> Config:
        n = self.subject.repetitions
        bad = [r for r in self.test_repetitions if r > n]
        if bad:
            raise ValueError(f"test_repetitions: {bad} exceed subject.repetitions = {n}")
        if len(set(self.test_repetitions)) >= n:
            raise ValueError("test_repetitions: at least one repetition must be left to train")
        return self


# ---------------------------------------------------------------- building blocks


@dataclass
class MovementCase:
    """One movement: the desired trajectory, its CMEs and their own forward check."""

    key: str
    desired: Trajectory
    excitation: np.ndarray
    q_cme: np.ndarray  # forward simulation of the CMEs themselves (the floor of decoding)


def solve_movement(config: Config, model, params, kinematics, desired, level: float):
    """CMEs of one movement by the seed's sequential method and their forward check, by
    the library (``solvers.movement``); returns (problem, solution, simulation).
    A failed frame raises or, with ``on_failed_solve: count``, is counted."""
    problem = MovementCMEProblem.declare(
        model,
        params,
        desired,
        level,
        CMEWeights(**config.weights.model_dump()),
        uncontrolled=config.uncontrolled_dofs,
        kinematics=kinematics,
    )
    solution = solvers.movement.solve_movement(
        problem,
        "sequential",
        sequential=solvers.movement.SequentialOptions(qp_solver=config.solver),
        on_failed="raise" if config.on_failed_solve == "error" else "count",
    )
    return problem, solution, solvers.movement.forward_check(problem, solution).simulation


def _source(config: Config) -> str:
    """What the EMG is, for every title and table: synthetic unless recordings are given."""
    return "SYNTHETIC" if config.recordings is None else "recorded"


def _dof_kinds(model, desired: Trajectory) -> tuple[list[str], list[str]]:
    names = [model.dof_names[i] for i in model.controlled_index]
    return names, ["dynamic" if d in desired.moving_dofs else "static" for d in names]


@dataclass
class Dataset:
    """Processed EMG per (movement, repetition) at the frames; rejected ones are absent."""

    emg: dict[tuple[str, int], np.ndarray]
    nan_rows: list[dict]
    example: tuple | None = None  # (raw recording, processed recording) of one repetition


def synthetic_recordings(subject: VirtualSubject, cases: dict[str, MovementCase]):
    """(movement, 1-based repetition, raw recording) of every repetition, generated lazily."""
    for key, case in cases.items():
        for rep in range(subject.config.repetitions):
            yield key, rep + 1, subject.record(key, rep, case.desired.time, case.excitation)


def make_dataset(
    recordings, cases: dict[str, MovementCase], processing: ProcessingConfig, bar=None
) -> Dataset:
    """Process and align (movement, repetition, raw recording) items to the frames."""
    emg, nan_rows, example = {}, [], None
    for key, rep, raw in recordings:
        case = cases[key]
        try:
            processed = process(raw, processing)
            outcome = "interpolated"
        except EMGNaNError as exc:
            processed, outcome = None, "rejected"
            segments = exc.segments
        else:
            segments = processed.nan_segments
        nan_rows += [
            {
                "movement": key,
                "repetition": rep,
                "channel": s.channel,
                "start_s": s.start_s,
                "end_s": s.end_s,
                "samples": s.samples,
                "outcome": outcome,
            }
            for s in segments
        ]
        if processed is not None:
            emg[key, rep] = at_times(processed, case.desired.time)
            if example is None:
                example = (raw, processed)
        if bar is not None:
            bar.advance()
    return Dataset(emg, nan_rows, example)


@dataclass
class DecodePass:
    """One fit-decode-simulate pass: its decoder table row, decoder, rows and simulations."""

    row: dict
    decoder: EMGDecoder
    tracking: list[pd.DataFrame]
    reconstruction: list[pd.DataFrame]
    sims: dict


def fit_decoder(
    config: Config, cases: dict[str, MovementCase], data: Dataset, pairs: list[tuple[str, int]]
):
    """PCA + regression on the training pairs; returns (problem, decoder, SolveResult)."""
    if not pairs:
        raise ValueError("test_repetitions: no training repetition is left after selection")
    emg = np.vstack([data.emg[p] for p in pairs])
    cme = np.vstack([cases[p[0]].excitation for p in pairs])
    r = config.regression
    problem = EMGDecoderProblem.declare(emg, cme, r.variance, r.bound)
    decoder, result = solve_regression(problem, r.method, r.solver)
    return problem, decoder, result


def evaluate(
    model, simulator, decoder: EMGDecoder, cases, data, pairs, peak, labels: Callable, bar=None
):
    """Decode and forward-simulate each pair; (tracking rows, reconstruction rows, sims).

    The simulation starts at the desired state with the decoded first frame as activation;
    ``labels(movement, repetition)`` gives the extra columns of each row."""
    tracking, reconstruction, sims = [], [], {}
    c = model.controlled_index
    for key, rep in pairs:
        case = cases[key]
        u = decoder.decode(data.emg[key, rep])
        sim = simulator.simulate(u, case.desired, u[0])
        sims[key, rep] = (u, sim)
        dev = deviation_pct_rom(sim.q, case.desired.q, model.range_of_motion)[:, c]
        names, kinds = _dof_kinds(model, case.desired)
        base = {"movement": key, "repetition": rep, **labels(key, rep)}
        tracking.append(
            pd.DataFrame(
                {
                    **base,
                    "dof": names,
                    "dof_kind": kinds,
                    "deviation_pct_rom": np.nanmean(dev, axis=0),
                    "max_deviation_pct_rom": np.nanmax(dev, axis=0),
                    "unstable": sim.unstable,
                }
            )
        )
        error = np.abs(u - case.excitation)
        reconstruction.append(
            pd.DataFrame(
                {
                    **base,
                    "muscle": model.muscle_names,
                    "recruited": peak >= RECRUITED,
                    "error_pct_peak": 100 * error.mean(axis=0) / np.maximum(peak, RECRUITED),
                    "rmse": np.sqrt((error**2).mean(axis=0)),
                }
            )
        )
        if bar is not None:
            bar.advance()
    return tracking, reconstruction, sims


def select(tracking: pd.DataFrame, options: SelectionOptions, keys: list[str]):
    """The seed's selection from a first evaluation: (kept movements, kept pairs, dropped)."""
    per_rep = tracking.groupby(["movement", "repetition"], sort=False).deviation_pct_rom.mean()
    per_movement = per_rep.groupby(level=0, sort=False).mean()
    if options.drop_movements is not None:
        unknown = sorted(set(options.drop_movements) - set(keys))
        if unknown:
            raise ValueError(f"selection.drop_movements: {unknown} are not in movements {keys}")
        dropped = list(options.drop_movements)
    else:
        dropped = list(
            per_movement.sort_values(ascending=False).index[: options.drop_worst_movements]
        )
    kept = [k for k in keys if k not in dropped]
    if not kept:
        raise ValueError("selection: every movement would be dropped")

    def row(key, repetition, what, deviation):
        return {
            "movement": key,
            "repetition": int(repetition),
            "dropped": what,
            "mean_deviation_pct_rom": float(deviation),
        }

    rows = [row(k, 0, "movement", per_movement.get(k, np.nan)) for k in dropped]
    pairs = []
    for key in kept:
        reps = per_rep.loc[key].sort_values(ascending=False)
        worst = set(reps.index[: options.drop_worst_repetitions])
        rows += [row(key, r, "repetition", reps[r]) for r in sorted(worst)]
        pairs += [(key, int(r)) for r in sorted(reps.index) if r not in worst]
    return kept, pairs, pd.DataFrame(rows)


# ---------------------------------------------------------------- run


def run(config: Config, ctx: RunContext) -> None:
    with ctx.stage("load"):
        model = load_model(config.model)
        params = load_muscle_parameters(model)
        keys = movement_keys(config.movements)
        if config.trace_movement not in keys:
            raise ValueError(f"trace_movement: {config.trace_movement!r} is not in movements")
        kinematics = kinematics_provider(model, "exact")
    cases: dict[str, MovementCase] = {}
    failed = []
    with ctx.stage("cmes"):
        for key in ctx.progress(keys, "CMEs at K* (sequential)"):
            desired = build_movement(model, *key.split("/", 1))
            _, solution, sim = solve_movement(
                config, model, params, kinematics, desired, config.stiffness
            )
            if solution.failed_solves or not np.all(np.isfinite(solution.excitation)):
                failed.append(key)  # counted and left out: NaN CMEs cannot be decoded
                continue
            cases[key] = MovementCase(key, desired, solution.excitation, sim.q)
    if not cases:
        raise ValueError("movements: every CME solve failed, nothing to decode")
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
        with ctx.progress_bar(f"{_source(config)} EMG", total) as bar:
            data = make_dataset(raws, cases, config.processing, bar)
    test = set(config.test_repetitions)
    peak = np.max(np.vstack([c.excitation for c in cases.values()]), axis=0)
    simulator = MuscleDrivenSimulator(model, params, config.uncontrolled_dofs)

    def decode_pass(label: str, pairs: list[tuple[str, int]]) -> DecodePass:
        with ctx.stage("fit"):
            train = [p for p in pairs if p[1] not in test]
            problem, decoder, result = fit_decoder(config, cases, data, train)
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
                    bar,
                )
        row = _decoder_row(label, problem, result, pairs, test)
        return DecodePass(row, decoder, track, recon, sims)

    passes = {"none": decode_pass("none", sorted(data.emg))}
    selection_table = None
    if config.selection.enabled:  # the seed's: ranked on the first pass, PCA and R refitted
        first = pd.concat(passes["none"].tracking, ignore_index=True)
        _, kept_pairs, selection_table = select(first, config.selection, keys)
        passes["seed"] = decode_pass("seed", kept_pairs)
    decoders = [p.row for p in passes.values()]
    sims = {label: p.sims for label, p in passes.items()}
    tracking = pd.concat([t for p in passes.values() for t in p.tracking], ignore_index=True)
    reconstruction = pd.concat(
        [t for p in passes.values() for t in p.reconstruction], ignore_index=True
    )
    with ctx.stage("regression variants"):
        variants = _regression_variants(config, cases, data, test, peak)
    with ctx.stage("timing"):
        timing = _loop_timing(config, model, simulator, passes["none"].decoder, cases, data)
    sweep = floor = None
    if config.sweep.enabled:
        with ctx.stage("sweep"):
            sweep = _sweep(config, ctx, model, simulator, cases, peak)
            floor = _floor(config, model, simulator, cases, peak)
    best = "seed" if "seed" in sims else "none"
    tables = {
        "emg_tracking": tracking,
        "emg_reconstruction": reconstruction,
        "cme_tracking": _cme_tracking(model, cases),
        "decoder": pd.DataFrame(decoders),
        "regression_variants": variants,
        "loop_timing": timing,
        "selection": selection_table,
        "nan_segments": pd.DataFrame(data.nan_rows) if data.nan_rows else None,
        "noise_sweep": sweep,
        "decoder_floor": floor,
        **_example_tables(data.example, _source(config)),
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
        for name, table in tables.items():
            ctx.write_table(name, table)
    with ctx.stage("report"):
        report(config, tables, ctx)


def report(config: Config, tables: Tables, ctx: RunContext) -> None:
    """Figures, summary and findings from the tables only (``experiments report DIR``)."""
    import matplotlib

    matplotlib.use("Agg")
    _figures(config, tables, ctx)
    meta = tables["emg_meta"].iloc[0]
    failed = [key for key in str(meta.failed_movements).split(", ") if key]
    headline = _headline(tables["emg_tracking"], tables["emg_reconstruction"])
    timing, decoders = tables["loop_timing"], tables["decoder"]
    ctx.summary(_summary(headline, timing, decoders, failed, _source(config)))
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


def _decoder_row(label, problem: EMGDecoderProblem, result, pairs, test) -> dict:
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


def _cme_tracking(model, cases: dict[str, MovementCase]) -> pd.DataFrame:
    """Deviation of the CMEs themselves in the forward check: what perfect decoding gives."""
    rows = []
    for key, case in cases.items():
        dev = deviation_pct_rom(case.q_cme, case.desired.q, model.range_of_motion)
        names, kinds = _dof_kinds(model, case.desired)
        mean = np.nanmean(dev[:, model.controlled_index], axis=0)
        rows.append(
            pd.DataFrame(
                {"movement": key, "dof": names, "dof_kind": kinds, "deviation_pct_rom": mean}
            )
        )
    return pd.concat(rows, ignore_index=True)


def _regression_variants(config, cases, data, test, peak) -> pd.DataFrame:
    """lstsq against the bounded QP on all data: fit statistics and test reconstruction."""
    pairs = sorted(data.emg)
    train = [p for p in pairs if p[1] not in test]
    held = [p for p in pairs if p[1] in test]
    rows = []
    for method in ("lstsq", "bounded"):
        variant = config.model_copy(
            update={"regression": config.regression.model_copy(update={"method": method})}
        )
        problem, decoder, result = fit_decoder(variant, cases, data, train)
        errors = []
        for p in held:
            u = decoder.decode(data.emg[p])
            e = 100 * np.abs(u - cases[p[0]].excitation).mean(0) / np.maximum(peak, RECRUITED)
            errors.append(e[peak >= RECRUITED])
        errors = np.concatenate(errors) if errors else np.array([np.nan])
        rows.append(
            {
                "method": method,
                "bound": config.regression.bound if method == "bounded" else np.nan,
                **result.summary(),
                "at_bound": result.extra.get("at_bound", 0),
                "test_reconstruction_mean_pct": float(np.mean(errors)),
                "test_reconstruction_sd_pct": float(np.std(errors)),
            }
        )
    return pd.DataFrame(rows)


def _timed(call, repeats: int) -> list[float]:
    """Wall seconds of ``repeats`` calls."""
    seconds = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        call()
        seconds.append(time.perf_counter() - t0)
    return seconds


def _per_frame(seconds: list[float], frames: int) -> tuple[float, float]:
    per = np.array(seconds) / frames * 1e3
    return float(np.median(per)), float(np.min(per))


def _loop_timing(config, model, simulator, decoder: EMGDecoder, cases, data) -> pd.DataFrame:
    """ms per 10 ms frame: the decoder called frame by frame, the forward step of the
    existing simulator (``simulate`` over a movement / frames), a bare ``mj_step`` x
    substeps as the floor of any MuJoCo step driven from Python, and the real-time step
    options (``RealTimeSimulator``) with their accuracy cost against the reference on the
    same excitations (the movement's CMEs and the decoded EMG), in % of ROM over the
    controlled DOFs. Column ``key`` names each row for the report; the reference loop
    stays the last row."""
    t = config.timing
    w, b = decoder.weights, decoder.offset
    key = config.trace_movement if config.trace_movement in cases else next(iter(cases))
    case = cases[key]
    emg = next(v for k, v in data.emg.items() if k[0] == key)
    frames = np.resize(emg, (t.decoder_frames, emg.shape[1]))
    out = np.empty(w.shape[0])

    def decode_frames():
        for e in frames:
            np.clip(w @ e + b, 0.0, 1.0, out=out)

    u = decoder.decode(emg)
    n = case.desired.q.shape[0] - 1
    m = model.mj_model
    d = mujoco.MjData(m)
    substeps = int(round(case.desired.frame_dt / m.opt.timestep))

    def mujoco_calls(function, disable: int = 0):
        def call():
            mujoco.mj_resetData(m, d)
            saved = m.opt.disableflags
            m.opt.disableflags |= disable
            try:
                for _ in range(n * substeps):
                    function(m, d)
            finally:
                m.opt.disableflags = saved

        return call

    frame_ms = case.desired.frame_dt * 1e3
    fast = {
        kinematics: RealTimeSimulator(
            model,
            simulator.params,
            simulator.uncontrolled,
            substeps=1,
            kinematics=kinematics,
            frame_dt=case.desired.frame_dt,
        )
        for kinematics in ("exact", "polynomial")
    }
    contacts_off = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    decode_s = _timed(decode_frames, t.repeats)
    forward_s = _timed(lambda: simulator.simulate(u, case.desired, u[0]), t.repeats)
    fast_s = {
        k: _timed(lambda sim=sim: sim.simulate(u, case.desired, u[0]), t.repeats)
        for k, sim in fast.items()
    }
    bare_s = _timed(mujoco_calls(mujoco.mj_step), t.repeats)
    bare_free_s = _timed(mujoco_calls(mujoco.mj_step, contacts_off), t.repeats)
    position_s = _timed(mujoco_calls(mujoco.mj_fwdPosition), t.repeats)
    load = os.getloadavg()[0]
    decoder_row = ("decoder", "decoder (W e + b, clip), per frame")
    rows = [
        (*decoder_row, *_per_frame(decode_s, t.decoder_frames)),
        (
            "forward_reference",
            f"forward step, MuscleDrivenSimulator ({substeps} x {m.opt.timestep * 1e3:g} ms)",
            *_per_frame(forward_s, n),
        ),
        ("mj_step", f"bare mujoco.mj_step x {substeps} (floor)", *_per_frame(bare_s, n)),
        (
            "mj_step_no_contacts",
            f"bare mujoco.mj_step x {substeps}, contacts off",
            *_per_frame(bare_free_s, n),
        ),
        (
            "fwd_position",
            f"mujoco.mj_fwdPosition x {substeps} (kinematics, tendons)",
            *_per_frame(position_s, n),
        ),
        *(
            (
                f"forward_realtime_{k}",
                f"forward step, RealTimeSimulator (1 x {frame_ms:g} ms, {k} kinematics)",
                *_per_frame(fast_s[k], n),
            )
            for k in fast
        ),
    ]
    table = pd.DataFrame(
        rows, columns=["key", "component", "ms_per_frame_median", "ms_per_frame_min"]
    )
    times = table.set_index("key")[["ms_per_frame_median", "ms_per_frame_min"]]
    for forward, label in (
        ("forward_realtime_exact", "loop = decoder + real-time step (exact kinematics)"),
        ("forward_reference", "loop = decoder + forward step"),
    ):
        loop = "loop_" + forward.removeprefix("forward_")
        table.loc[len(table)] = [loop, label, *(times.loc["decoder"] + times.loc[forward])]
    accuracy = _step_accuracy(model, simulator, fast, case, u)
    table = table.merge(accuracy, on="key", how="left")
    table["frame_ms"] = frame_ms
    table["target_ms"] = TARGET_LOOP_MS
    table["seed_ms"] = SEED["loop_ms"]
    table["ratio_to_seed"] = table.ms_per_frame_median / SEED["loop_ms"]
    table["load_1min"] = load
    table["movement"] = key
    return table


def _step_accuracy(model, simulator, fast: dict, case: MovementCase, decoded) -> pd.DataFrame:
    """Deviation (% ROM, controlled DOFs) of each real-time step from the reference step on
    the same excitations, and each step's own deviation from the desired trajectory."""
    c = model.controlled_index
    rom = model.range_of_motion

    def deviation(q, target):
        return deviation_pct_rom(q, target, rom)[:, c]

    rows = []
    inputs = {"cme": case.excitation, "decoded": decoded}
    reference = {name: simulator.simulate(x, case.desired, x[0]) for name, x in inputs.items()}
    steps = {"forward_reference": simulator}
    steps.update({f"forward_realtime_{k}": sim for k, sim in fast.items()})
    for key, sim in steps.items():
        row: dict = {"key": key}
        for name, x in inputs.items():
            result = reference[name] if sim is simulator else sim.simulate(x, case.desired, x[0])
            dev = deviation(result.q, reference[name].q)
            row[f"vs_reference_{name}_mean_pct_rom"] = float(np.nanmean(dev))
            row[f"vs_reference_{name}_max_pct_rom"] = float(np.nanmax(dev))
            row[f"vs_desired_{name}_mean_pct_rom"] = float(
                np.nanmean(deviation(result.q, case.desired.q))
            )
            row[f"unstable_{name}"] = bool(result.unstable)
        rows.append(row)
    return pd.DataFrame(rows)


IDEAL_SUBJECT = dict.fromkeys(
    [
        "delay_s",
        "timing_jitter_s",
        "gain_sd",
        "drift_sd",
        "crosstalk",
        "motor_noise",
        "sensor_noise_mv",
        "offset_mv",
        "dropout_probability",
    ],
    0.0,
)


def _sweep_cases(config: Config, all_cases: dict[str, MovementCase]) -> dict[str, MovementCase]:
    keys = [k for k in config.sweep.movements if k in all_cases]
    if not keys:
        raise ValueError("sweep.movements: none of them is among the solved movements")
    return {k: all_cases[k] for k in keys}


def _subject_point(config: Config, model, simulator, cases, peak, subject: SubjectConfig) -> dict:
    """Generate a subject, fit on its train repetitions, decode and simulate the test ones."""
    test = set(config.test_repetitions)
    virtual = VirtualSubject.create(subject, model.muscle_names)
    data = make_dataset(synthetic_recordings(virtual, cases), cases, config.processing)
    pairs = sorted(data.emg)
    problem, decoder, result = fit_decoder(
        config, cases, data, [p for p in pairs if p[1] not in test]
    )
    held = [p for p in pairs if p[1] in test]
    track, recon, _ = evaluate(model, simulator, decoder, cases, data, held, peak, lambda k, r: {})
    return {
        **_medians(track, recon),
        "n_emg_pcs": problem.emg.n_components,
        "n_cme_pcs": problem.cme.n_components,
        "status": result.status,
        "test_repetitions": len(held),
        "movements": len(cases),
    }


def _sweep(config: Config, ctx: RunContext, model, simulator, all_cases, peak) -> pd.DataFrame:
    """Regenerate the subject at each level, refit on train repetitions, test on the rest."""
    cases = _sweep_cases(config, all_cases)
    points = [(name, v) for name, values in config.sweep.levels.items() for v in values]
    rows = []
    for parameter, value in ctx.progress(points, "noise sweep"):
        subject = config.subject.model_copy(update={parameter: value})
        point = _subject_point(config, model, simulator, cases, peak, subject)
        rows.append({"parameter": parameter, "value": value, **point})
    return pd.DataFrame(rows)


def _floor(config: Config, model, simulator, all_cases, peak) -> pd.DataFrame:
    """Where the deviation comes from, on the sweep movements: the CMEs themselves, the
    CMEs through their 99% PCA only, an ideal subject (no noise, crosstalk, delay, jitter,
    gain or drift: only the EMG carrier and the unrecorded muscles remain), as configured."""
    cases = _sweep_cases(config, all_cases)
    c = model.controlled_index
    cme = np.vstack([case.excitation for case in cases.values()])
    basis = fit_pca(cme, config.regression.variance, "cme")
    rows = []
    for label, through_pca in (("CMEs (no decoding)", False), ("CMEs through their PCA", True)):
        track, errors = [], []
        for case in cases.values():
            u = case.excitation
            if through_pca:
                u = np.clip(basis.reconstruct(basis.scores(u)), 0.0, 1.0)
                q = simulator.simulate(u, case.desired, u[0]).q
            else:
                q = case.q_cme
            dev = np.nanmean(deviation_pct_rom(q, case.desired.q, model.range_of_motion)[:, c], 0)
            _, kinds = _dof_kinds(model, case.desired)
            track.append(pd.DataFrame({"dof_kind": kinds, "deviation_pct_rom": dev}))
            recruited = peak >= RECRUITED
            errors.append(
                pd.DataFrame(
                    {
                        "recruited": recruited,
                        "error_pct_peak": 100
                        * np.abs(u - case.excitation).mean(0)
                        / np.maximum(peak, RECRUITED),
                    }
                )
            )
        rows.append({"case": label, **_medians(track, errors), "n_cme_pcs": basis.n_components})
    ideal = config.subject.model_copy(update=IDEAL_SUBJECT)
    for label, subject in (("ideal subject", ideal), ("configured subject", config.subject)):
        rows.append(
            {"case": label, **_subject_point(config, model, simulator, cases, peak, subject)}
        )
    return pd.DataFrame(rows)


def _recording_table(recording, source: str) -> pd.DataFrame:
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
    key = config.trace_movement if config.trace_movement in cases else next(iter(cases))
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


# ---------------------------------------------------------------- report


def _medians(tracking: list[pd.DataFrame], reconstruction: list[pd.DataFrame]) -> dict:
    """Static and dynamic median deviation and the reconstruction error (NaN when empty)."""
    if not tracking:
        return dict.fromkeys(
            [
                "static_median_pct_rom",
                "dynamic_median_pct_rom",
                "reconstruction_mean_pct",
                "reconstruction_sd_pct",
            ],
            np.nan,
        )
    track, recon = pd.concat(tracking), pd.concat(reconstruction)
    error = recon[recon.recruited].error_pct_peak
    return {
        "static_median_pct_rom": track[track.dof_kind == "static"].deviation_pct_rom.median(),
        "dynamic_median_pct_rom": track[track.dof_kind == "dynamic"].deviation_pct_rom.median(),
        "reconstruction_mean_pct": error.mean(),
        "reconstruction_sd_pct": error.std(),
    }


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
                **_medians([part], [rec]),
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
    if loop_ms <= TARGET_LOOP_MS:
        return f"the {TARGET_LOOP_MS:g} ms target is met."
    return f"the {TARGET_LOOP_MS:g} ms target is **missed**; the forward step is the bottleneck."


def _section(title: str, text: str, table: pd.DataFrame) -> list[str]:
    """A report subsection: heading, optional paragraph, the table as a code block."""
    body = table.to_string(index=False, float_format=lambda v: f"{v:.4g}")
    return ["", f"### {title}", "", *([text, ""] if text else []), f"```\n{body}\n```"]


def _findings(
    config, headline, timing, decoders, variants, sweep, floor, selection, nan, failed, n_movements
) -> str:
    def value(selection_name, split, column):
        part = headline[(headline.selection == selection_name) & (headline.split == split)]
        return float(part[column].iloc[0]) if len(part) else float("nan")

    best = "seed" if "seed" in set(headline.selection) else "none"
    row_of = timing.set_index("key")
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
        "themselves are " + ("above" if bare_ms > TARGET_LOOP_MS else "within") + " the target.",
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


def _figures(config: Config, tables: Tables, ctx: RunContext) -> None:
    import matplotlib.pyplot as plt

    source = _source(config)
    if "trace_kinematics" in tables:
        _trace_figures(ctx, plt, tables["trace_kinematics"], tables["trace_excitation"], source)
    best = str(tables["emg_meta"].best.iloc[0])
    _histograms(ctx, plt, tables["emg_tracking"], best, source)
    if "noise_sweep" in tables:
        _sweep_figure(ctx, plt, tables["noise_sweep"])
    if "emg_example" in tables:
        label = str(tables["emg_meta"].example_label.iloc[0])
        _example_figure(ctx, plt, tables["emg_example"], tables["emg_example_processed"], label)


def _trace_figures(
    ctx, plt, kinematics: pd.DataFrame, excitation: pd.DataFrame, source: str
) -> None:
    """Fig. 3-10A (kinematic traces) and the CME reconstruction of the busiest muscles."""
    first = kinematics.iloc[0]
    key, which = first.movement, f"repetition {first.repetition}, {first.selection}"
    dofs = list(dict.fromkeys(kinematics.dof))
    fig, axes = panel_grid(len(dofs))
    for ax, dof in zip(axes, dofs, strict=True):
        part = kinematics[kinematics.dof == dof]
        ax.plot(part.time, part.q_desired, "k", lw=2, label="desired")
        ax.plot(part.time, part.q_cme, color="grey", ls="--", label="CMEs")
        ax.plot(part.time, part.q_emg, "r", label=f"{source} EMG -> CMEs")
        ax.set_title(dof, fontsize=9)
    title = f"Fig. 3-10A: {key} ({which} selection), driven by {source} EMG"
    finish_angle_panels(ctx, fig, axes, title, "fig3_10a_trace")

    peak = excitation.groupby("muscle", sort=False).cme.max()
    top = peak.index[np.argsort(peak.to_numpy())[::-1][:8]]
    fig, axes = plt.subplots(2, 4, figsize=(14, 5), sharex=True)
    for ax, muscle in zip(axes.ravel(), top, strict=True):
        part = excitation[excitation.muscle == muscle]
        ax.plot(part.time, part.cme, "k", label="CME")
        ax.plot(part.time, part.decoded, "r", label="decoded")
        ax.set_title(muscle, fontsize=9)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"CME reconstruction from {source} EMG: {key} ({which} selection)")
    fig.supxlabel("time (s)")
    fig.tight_layout()
    ctx.add_figure("cme_reconstruction_trace", fig)


def _histograms(ctx, plt, tracking: pd.DataFrame, best: str, source: str) -> None:
    """Fig. 3-10B/C: per-DOF mean deviation, static and dynamic, with and without selection."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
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
    fig.tight_layout()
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
