"""EMG-driven offline control, evaluated (docs/spec.md, section 2.10; seed Fig. 3-10).

The data of one decoding study: per movement a ``MovementCase`` (desired trajectory, its
CMEs and their own forward simulation), per (movement, repetition) the processed EMG at the
trajectory's frames (``Dataset``, from ``make_dataset``). ``evaluate`` decodes each
repetition with any decoder (``Decoder``: ``decode(emg) -> excitation``), forward-simulates
the decoded excitations from the desired initial state and scores

* tracking: per controlled DOF, the mean (and max) over frames of
  ``|q - q_desired| / ROM * 100`` (``ocp.measures.deviation_pct_rom``), each DOF labelled
  ``dynamic`` when the movement moves it, else ``static``;
* reconstruction: per muscle, ``100 * mean_t |u_decoded - u_cme| / max(peak, RECRUITED)``
  with ``peak`` the muscle's peak CME over the movement set (``error_pct_peak``); muscles
  whose peak stays below ``RECRUITED`` are not scored.

``deviation_medians`` gives the Fig. 3-10 numbers (median static and dynamic deviation, mean
and SD of the reconstruction error) and ``select_worst`` the seed's selection (the worst
movements, then the worst repetitions of each, by mean deviation).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pandas as pd

from ocp.dynamics import MuscleDrivenSimulator, SimulationResult
from ocp.emg.processing import EMGNaNError, EMGRecording, ProcessingConfig, at_times, process
from ocp.emg.synthetic import VirtualSubject
from ocp.errors import InputError
from ocp.measures import deviation_pct_rom
from ocp.model import MusculoskeletalModel
from ocp.movements import Trajectory

__all__ = [
    "RECRUITED",
    "Dataset",
    "Decoder",
    "MovementCase",
    "cme_tracking",
    "deviation_medians",
    "dof_deviation",
    "dof_kinds",
    "error_pct_peak",
    "evaluate",
    "make_dataset",
    "select_worst",
    "split_pairs",
    "synthetic_recordings",
]

#: muscles whose peak CME stays below this are not scored in reconstruction
RECRUITED = 1e-3

Pair = tuple[str, int]  # (movement key 'name/variant', 1-based repetition)


@dataclass
class MovementCase:
    """One movement: the desired trajectory, its CMEs and their own forward check.

    Attributes
    ----------
    key : str
        Library key ``name/variant``.
    desired : Trajectory
        The desired trajectory (frames at ``desired.time``).
    excitation : numpy.ndarray
        CMEs (n_frames, n_muscles) at the frames.
    q_cme : numpy.ndarray
        Forward simulation of the CMEs themselves (n_frames, n_dofs): the floor of decoding.
    """

    key: str
    desired: Trajectory
    excitation: np.ndarray
    q_cme: np.ndarray


@dataclass
class Dataset:
    """Processed EMG per (movement, repetition) at the frames; rejected ones are absent.

    Attributes
    ----------
    emg : dict
        (movement, 1-based repetition) -> processed EMG (n_frames, n_channels).
    nan_rows : list of dict
        One row per NaN segment: movement, repetition, channel, start_s, end_s, samples and
        outcome (``interpolated`` or ``rejected``).
    example : tuple or None
        (raw, processed) ``EMGRecording`` of the first processed repetition.
    """

    emg: dict[Pair, np.ndarray]
    nan_rows: list[dict]
    example: tuple[EMGRecording, EMGRecording] | None = None


class Decoder(Protocol):
    """Anything that maps processed EMG (T, n_channels) to excitations (T, n_muscles)."""

    def decode(self, emg: np.ndarray) -> np.ndarray:
        """Excitations for processed EMG."""
        ...


def synthetic_recordings(
    subject: VirtualSubject, cases: Mapping[str, MovementCase]
) -> Iterator[tuple[str, int, EMGRecording]]:
    """Every repetition of every movement recorded from a synthetic subject, lazily.

    Parameters
    ----------
    subject : VirtualSubject
        The synthetic subject (``ocp.emg.synthetic``).
    cases : mapping of str to MovementCase
        The movements, with their CMEs at the frames.

    Returns
    -------
    iterator of (str, int, EMGRecording)
        (movement, 1-based repetition, raw recording), movement by movement.
    """
    for key, case in cases.items():
        for rep in range(subject.config.repetitions):
            yield key, rep + 1, subject.record(key, rep, case.desired.time, case.excitation)


def make_dataset(
    recordings: Iterable[tuple[str, int, EMGRecording]],
    cases: Mapping[str, MovementCase],
    processing: ProcessingConfig,
    advance: Callable[[], None] | None = None,
) -> Dataset:
    """Process raw recordings and align them to their movement's frames.

    Parameters
    ----------
    recordings : iterable of (str, int, EMGRecording)
        (movement, 1-based repetition, raw recording).
    cases : mapping of str to MovementCase
        The movements; each recording is interpolated at its movement's ``desired.time``.
    processing : ProcessingConfig
        The chain (``ocp.emg.processing.process``).
    advance : callable, optional
        Called once per recording (a progress bar).

    Returns
    -------
    Dataset
        A recording rejected for NaN segments (``nan_policy: reject``) is left out of
        ``emg`` and listed in ``nan_rows``.

    Raises
    ------
    EMGError
        Bad samples or a recording that does not cover its frames.
    """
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
        if advance is not None:
            advance()
    return Dataset(emg, nan_rows, example)


def split_pairs(pairs: Iterable[Pair], test: Iterable[int]) -> tuple[list[Pair], list[Pair]]:
    """(train, test) pairs: a pair is a test pair when its repetition is in ``test``.

    Parameters
    ----------
    pairs : iterable of (str, int)
        (movement, 1-based repetition).
    test : iterable of int
        The held-out repetitions.

    Returns
    -------
    (list, list)
        Train and test pairs, each in the given order.
    """
    held = set(test)
    pairs = list(pairs)
    return [p for p in pairs if p[1] not in held], [p for p in pairs if p[1] in held]


def dof_kinds(model: MusculoskeletalModel, desired: Trajectory) -> tuple[list[str], list[str]]:
    """Names of the controlled DOFs and their kind: ``dynamic`` if the movement moves it.

    Parameters
    ----------
    model : MusculoskeletalModel
        The model (``controlled_index`` picks the DOFs).
    desired : Trajectory
        The movement (``moving_dofs``).

    Returns
    -------
    (list of str, list of str)
        DOF names and ``static`` / ``dynamic`` per controlled DOF.
    """
    names = [model.dof_names[i] for i in model.controlled_index]
    return names, ["dynamic" if d in desired.moving_dofs else "static" for d in names]


def dof_deviation(model: MusculoskeletalModel, q: np.ndarray, q_desired: np.ndarray) -> np.ndarray:
    """``|q - q_desired| / ROM * 100`` per frame on the controlled DOFs, (T, n_controlled).

    Parameters
    ----------
    model : MusculoskeletalModel
        Gives the range of motion and the controlled DOFs.
    q, q_desired : numpy.ndarray
        Simulated and desired angles (T, n_dofs).

    Returns
    -------
    numpy.ndarray
        Deviation in % of each DOF's range of motion.
    """
    return deviation_pct_rom(q, q_desired, model.range_of_motion)[:, model.controlled_index]


def error_pct_peak(decoded: np.ndarray, excitation: np.ndarray, peak: np.ndarray) -> np.ndarray:
    """Reconstruction error per muscle: ``100 * mean_t |decoded - excitation| / max(peak,
    RECRUITED)``.

    Parameters
    ----------
    decoded, excitation : numpy.ndarray
        Decoded and reference excitations (T, n_muscles).
    peak : numpy.ndarray
        Each muscle's peak CME over the movement set (n_muscles,).

    Returns
    -------
    numpy.ndarray
        Error in % of each muscle's peak (n_muscles,).
    """
    return 100 * np.abs(decoded - excitation).mean(axis=0) / np.maximum(peak, RECRUITED)


def evaluate(
    model: MusculoskeletalModel,
    simulator: MuscleDrivenSimulator,
    decoder: Decoder,
    cases: Mapping[str, MovementCase],
    data: Dataset,
    pairs: Iterable[Pair],
    peak: np.ndarray,
    labels: Callable[[str, int], dict],
    advance: Callable[[], None] | None = None,
) -> tuple[list[pd.DataFrame], list[pd.DataFrame], dict[Pair, tuple[np.ndarray, SimulationResult]]]:
    """Decode and forward-simulate each (movement, repetition); score tracking and
    reconstruction.

    The simulation starts at the desired state with the decoded first frame as activation.

    Parameters
    ----------
    model : MusculoskeletalModel
        The model.
    simulator : MuscleDrivenSimulator
        The forward simulation of decoded excitations.
    decoder : Decoder
        Processed EMG -> excitations.
    cases : mapping of str to MovementCase
        The movements.
    data : Dataset
        The processed EMG of each pair.
    pairs : iterable of (str, int)
        Which (movement, repetition) to evaluate.
    peak : numpy.ndarray
        Each muscle's peak CME over the movement set (n_muscles,).
    labels : callable
        ``labels(movement, repetition)``: extra columns of each row.
    advance : callable, optional
        Called once per pair (a progress bar).

    Returns
    -------
    tracking : list of pandas.DataFrame
        Per pair, one row per controlled DOF: dof, dof_kind, deviation_pct_rom (mean over
        frames), max_deviation_pct_rom, unstable.
    reconstruction : list of pandas.DataFrame
        Per pair, one row per muscle: recruited, error_pct_peak, rmse.
    sims : dict
        (movement, repetition) -> (decoded excitations, simulation).
    """
    tracking, reconstruction, sims = [], [], {}
    for key, rep in pairs:
        case = cases[key]
        u = decoder.decode(data.emg[key, rep])
        sim = simulator.simulate(u, case.desired, u[0])
        sims[key, rep] = (u, sim)
        dev = dof_deviation(model, sim.q, case.desired.q)
        names, kinds = dof_kinds(model, case.desired)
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
                    "error_pct_peak": error_pct_peak(u, case.excitation, peak),
                    "rmse": np.sqrt((error**2).mean(axis=0)),
                }
            )
        )
        if advance is not None:
            advance()
    return tracking, reconstruction, sims


def cme_tracking(model: MusculoskeletalModel, cases: Mapping[str, MovementCase]) -> pd.DataFrame:
    """Deviation of the CMEs themselves in the forward check: what perfect decoding gives.

    Parameters
    ----------
    model : MusculoskeletalModel
        The model.
    cases : mapping of str to MovementCase
        The movements (``q_cme`` against ``desired.q``).

    Returns
    -------
    pandas.DataFrame
        movement, dof, dof_kind, deviation_pct_rom (mean over frames) per controlled DOF.
    """
    rows = []
    for key, case in cases.items():
        names, kinds = dof_kinds(model, case.desired)
        mean = np.nanmean(dof_deviation(model, case.q_cme, case.desired.q), axis=0)
        rows.append(
            pd.DataFrame(
                {"movement": key, "dof": names, "dof_kind": kinds, "deviation_pct_rom": mean}
            )
        )
    return pd.concat(rows, ignore_index=True)


MEDIANS = (
    "static_median_pct_rom",
    "dynamic_median_pct_rom",
    "reconstruction_mean_pct",
    "reconstruction_sd_pct",
)


def deviation_medians(
    tracking: list[pd.DataFrame], reconstruction: list[pd.DataFrame]
) -> dict[str, float]:
    """The Fig. 3-10 numbers: median static and dynamic deviation, reconstruction error.

    Parameters
    ----------
    tracking : list of pandas.DataFrame
        Rows with ``dof_kind`` and ``deviation_pct_rom`` (as from ``evaluate``).
    reconstruction : list of pandas.DataFrame
        Rows with ``recruited`` and ``error_pct_peak``.

    Returns
    -------
    dict
        static_median_pct_rom, dynamic_median_pct_rom (medians of the per-DOF deviations),
        reconstruction_mean_pct, reconstruction_sd_pct (mean and sample SD of the recruited
        muscles' errors); all NaN when ``tracking`` is empty.
    """
    if not tracking:
        return dict.fromkeys(MEDIANS, np.nan)
    track, recon = pd.concat(tracking), pd.concat(reconstruction)
    error = recon[recon.recruited].error_pct_peak
    return {
        "static_median_pct_rom": track[track.dof_kind == "static"].deviation_pct_rom.median(),
        "dynamic_median_pct_rom": track[track.dof_kind == "dynamic"].deviation_pct_rom.median(),
        "reconstruction_mean_pct": error.mean(),
        "reconstruction_sd_pct": error.std(),
    }


def select_worst(
    tracking: pd.DataFrame,
    keys: list[str],
    drop_worst_movements: int,
    drop_worst_repetitions: int,
    drop_movements: list[str] | None = None,
) -> tuple[list[str], list[Pair], pd.DataFrame]:
    """The seed's selection from a first evaluation: drop the worst movements, then the
    worst repetitions of each kept movement, by mean deviation over DOFs (and repetitions).

    Parameters
    ----------
    tracking : pandas.DataFrame
        Rows movement, repetition, deviation_pct_rom (as from ``evaluate``).
    keys : list of str
        The movements, in order.
    drop_worst_movements, drop_worst_repetitions : int
        How many movements, and repetitions per kept movement, to drop.
    drop_movements : list of str, optional
        Drop these movements instead of the worst ones.

    Returns
    -------
    kept : list of str
        Kept movements, in the order of ``keys``.
    pairs : list of (str, int)
        Kept (movement, repetition) pairs.
    dropped : pandas.DataFrame
        movement, repetition (0 for a whole movement), dropped (``movement`` or
        ``repetition``), mean_deviation_pct_rom.

    Raises
    ------
    ValueError
        ``drop_movements`` names a movement not in ``keys``, or every movement is dropped.
    """
    per_rep = tracking.groupby(["movement", "repetition"], sort=False).deviation_pct_rom.mean()
    per_movement = per_rep.groupby(level=0, sort=False).mean()
    if drop_movements is not None:
        unknown = sorted(set(drop_movements) - set(keys))
        if unknown:
            raise InputError(f"drop_movements: {unknown} are not in movements {keys}")
        dropped = list(drop_movements)
    else:
        dropped = list(per_movement.sort_values(ascending=False).index[:drop_worst_movements])
    kept = [k for k in keys if k not in dropped]
    if not kept:
        raise InputError("selection: every movement would be dropped")

    def row(key: str, repetition: int, what: str, deviation: float) -> dict:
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
        worst = set(reps.index[:drop_worst_repetitions])
        rows += [row(key, r, "repetition", reps[r]) for r in sorted(worst)]
        pairs += [(key, int(r)) for r in sorted(reps.index) if r not in worst]
    return kept, pairs, pd.DataFrame(rows)
