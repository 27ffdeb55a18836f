"""Surface-EMG processing for EMG-driven control (docs/spec.md, section 2.10).

The seed's chain, each step a function: ``demean`` -> ``rectify`` -> ``apply_threshold``
(a value, or ``estimate_threshold`` from a quiet segment) -> ``lowpass`` (2nd-order
Butterworth at 10 Hz, zero phase) -> ``resample`` (2000 -> 100 Hz). ``process`` runs the
chain configured by ``ProcessingConfig`` (the ``processing`` block of an experiment YAML).

Recordings come from CSV (``read_emg_csv``: a ``time`` column plus one column per channel)
with a channel -> muscle mapping file (``read_channel_map``). NaN segments (electrode
drop-outs) are found with their time spans (``nan_segments``) and then, by config,
rejected (``EMGNaNError``) or linearly interpolated (``fill_nan``).

The zero-phase filter looks ahead, so this chain is for offline decoding; the control
loop timed in ``ocp/emg/loop_timing.py`` starts from processed frames.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Literal

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator
from scipy import signal

from ocp.errors import InputError
from ocp.input_files import float_columns, read_csv_file

TIME_COLUMN = "time"


class EMGError(InputError):
    """Bad EMG input; the message is one line naming the field and what is allowed."""


class EMGNaNError(EMGError):
    """A recording with NaN segments under ``nan_policy: reject``; carries the spans."""

    def __init__(self, source: str, segments: list[NaNSegment]) -> None:
        super().__init__(f"{source}: NaN segments (rejected): {format_segments(segments)}")
        self.segments = segments


@dataclass(frozen=True)
class NaNSegment:
    """One contiguous run of NaN samples in one channel, from ``start_s`` to ``end_s``."""

    channel: str
    start_s: float
    end_s: float
    samples: int


@dataclass(frozen=True)
class ChannelMap:
    """Channel names in recording order, the muscle each targets, and for the synthetic
    subject the model muscles feeding it (``sources``: model muscle -> weight)."""

    channels: tuple[str, ...]
    muscles: tuple[str, ...]
    sources: tuple[dict[str, float], ...] = ()

    def __post_init__(self) -> None:
        if len(set(self.channels)) != len(self.channels):
            raise EMGError(f"mapping: duplicate channel names in {list(self.channels)}")
        if len(self.muscles) != len(self.channels):
            raise EMGError("mapping: one muscle per channel is required")


@dataclass(frozen=True)
class EMGRecording:
    """Samples (T, n_channels) at uniformly spaced ``time`` (s); ``label`` says where they
    come from (a file name, or "synthetic ..." for the virtual subject)."""

    time: np.ndarray
    data: np.ndarray
    channels: tuple[str, ...]
    label: str = ""
    nan_segments: tuple[NaNSegment, ...] = field(default=())

    @property
    def rate_hz(self) -> float:
        return sampling_rate(self.time)


def sampling_rate(time: np.ndarray) -> float:
    """The rate of a uniformly sampled time column; a non-uniform one is an error."""
    time = np.asarray(time, dtype=float)
    if time.ndim != 1 or time.size < 2:
        raise EMGError("time: at least two samples are required")
    step = np.diff(time)
    dt = float(np.median(step))
    if not dt > 0 or np.max(np.abs(step - dt)) > 1e-3 * dt:
        raise EMGError("time: samples must be uniformly spaced and increasing")
    return 1.0 / dt


# ---------------------------------------------------------------- the chain, step by step


def demean(x: np.ndarray) -> np.ndarray:
    """Remove each channel's mean (the DC offset of the amplifier)."""
    return x - np.nanmean(x, axis=0)


def rectify(x: np.ndarray) -> np.ndarray:
    """Full-wave rectification, |x|."""
    return np.abs(x)


def estimate_threshold(
    x: np.ndarray, time: np.ndarray, quiet_segment_s: tuple[float, float], k_sd: float = 3.0
) -> np.ndarray:
    """Per-channel threshold mean + k_sd * SD of the rectified signal in a quiet segment.

    The seed chose its threshold by eye between the noise and the bursts of the raw
    distribution; mean + 3 SD of a rest segment is the usual automatic equivalent.
    """
    t0, t1 = quiet_segment_s
    inside = (time >= t0) & (time <= t1)
    if inside.sum() < 2:
        raise EMGError(
            f"threshold.quiet_segment_s: [{t0}, {t1}] holds fewer than 2 samples of a "
            f"recording spanning [{time[0]:.3f}, {time[-1]:.3f}] s"
        )
    quiet = np.abs(x[inside])
    return np.nanmean(quiet, axis=0) + k_sd * np.nanstd(quiet, axis=0)


def apply_threshold(x: np.ndarray, threshold: float | np.ndarray) -> np.ndarray:
    """Zero every (rectified) sample at or below the threshold (per channel or scalar)."""
    return np.where(x > threshold, x, 0.0)


def check_filter_rate(rate_hz: float, cutoff_hz: float) -> None:
    """A digital low-pass at ``cutoff_hz`` needs a Nyquist frequency above it."""
    if not rate_hz > 2.0 * cutoff_hz:
        raise EMGError(
            f"sampling rate {rate_hz:g} Hz is too low for a {cutoff_hz:g} Hz low-pass; "
            f"it must exceed {2 * cutoff_hz:g} Hz (twice the cut-off)"
        )


def lowpass(x: np.ndarray, rate_hz: float, cutoff_hz: float = 10.0, order: int = 2) -> np.ndarray:
    """Butterworth low-pass applied forward and backward (zero phase, ``sosfiltfilt``).

    The forward-backward pass squares the magnitude response: the gain at the cut-off is
    (1/sqrt(2))^2 = 1/2, and at f it is 1 / (1 + (tan(pi f/fs) / tan(pi fc/fs))^(2 order)).
    """
    check_filter_rate(rate_hz, cutoff_hz)
    sos = signal.butter(order, cutoff_hz, btype="low", fs=rate_hz, output="sos")
    return signal.sosfiltfilt(sos, x, axis=0)


def resample(
    x: np.ndarray, time: np.ndarray, rate_hz: float, target_hz: float
) -> tuple[np.ndarray, np.ndarray]:
    """Polyphase resampling (``resample_poly``, its own anti-alias FIR, linear edge padding)
    to ``target_hz``; returns (samples, time) with the first sample kept at ``time[0]``."""
    ratio = Fraction(target_hz / rate_hz).limit_denominator(1000)
    if not np.isclose(float(ratio), target_hz / rate_hz, rtol=1e-9):
        raise EMGError(f"target_rate_hz: {target_hz:g} Hz is not a simple ratio of {rate_hz:g} Hz")
    y = signal.resample_poly(x, ratio.numerator, ratio.denominator, axis=0, padtype="line")
    return y, time[0] + np.arange(y.shape[0]) / target_hz


def check_finite(x: np.ndarray, channels: tuple[str, ...], source: str) -> None:
    """Reject infinite samples; NaN stays allowed (an electrode drop-out, see ``nan_policy``).

    Parameters
    ----------
    x : numpy.ndarray
        Samples (T, n_channels).
    channels : tuple of str
        Channel names, in column order.
    source : str
        Where the samples come from (a file name), for the message.

    Raises
    ------
    EMGError
        One line naming the source, the first bad channel and its first bad time index.
    """
    bad = np.isinf(x)
    if bad.any():
        column = int(np.flatnonzero(bad.any(axis=0))[0])
        row = int(np.flatnonzero(bad[:, column])[0])
        raise EMGError(
            f"{source}: channel {channels[column]}: {int(bad[:, column].sum())} infinite "
            f"samples (first at sample {row}); allowed: finite values, or NaN for a drop-out"
        )


def nan_segments(x: np.ndarray, time: np.ndarray, channels: tuple[str, ...]) -> list[NaNSegment]:
    """Every contiguous NaN run per channel, with its first and last sample time."""
    found = []
    for c, name in enumerate(channels):
        bad = np.isnan(x[:, c]).astype(np.int8)
        edges = np.diff(np.concatenate([[0], bad, [0]]))
        starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        for start, stop in zip(starts, stops, strict=True):
            span = float(time[start]), float(time[stop - 1])
            found.append(NaNSegment(name, *span, int(stop - start)))
    return found


def format_segments(segments: list[NaNSegment]) -> str:
    return "; ".join(f"{s.channel} {s.start_s:.4f}-{s.end_s:.4f} s" for s in segments)


def fill_nan(x: np.ndarray, time: np.ndarray) -> np.ndarray:
    """Linear interpolation over NaN samples per channel (ends hold the nearest value)."""
    out = x.copy()
    for c in range(x.shape[1]):
        bad = np.isnan(x[:, c])
        if bad.all():
            raise EMGError(f"channel {c}: every sample is NaN, nothing to interpolate from")
        if bad.any():
            out[bad, c] = np.interp(time[bad], time[~bad], x[~bad, c])
    return out


# ---------------------------------------------------------------- the configured chain


class ThresholdConfig(BaseModel):
    """Threshold step: a fixed ``value`` (one number, or one per channel), or estimated as
    mean + ``k_sd`` SD of a quiet segment (``quiet_segment_s``, seconds); or off."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    mode: Literal["quiet_segment", "value", "off"] = "quiet_segment"
    value: float | list[float] | None = Field(
        None,
        description="with mode: value; mV of the rectified signal, 0 to 1000",
        json_schema_extra={"repeats_allowed": True},  # experiments.core.repeats.REPEATS_ALLOWED
    )
    quiet_segment_s: tuple[float, float] | None = Field(
        None,
        description="[start, end] in s, each within +-3600 s of the movement start; "
        "default: the first 0.4 s of the recording",
    )
    k_sd: float = Field(3.0, gt=0.0, le=100.0, description="SDs above the mean, (0, 100]")

    @field_validator("value")
    @classmethod
    def _check_value(cls, value: float | list[float] | None) -> float | list[float] | None:
        values = [] if value is None else np.atleast_1d(value)
        if not all(0.0 <= v <= 1000.0 for v in values):
            raise ValueError(f"{value}; allowed: mV from 0 to 1000 (one number or one per channel)")
        return value

    @field_validator("quiet_segment_s")
    @classmethod
    def _check_span(cls, span: tuple[float, float] | None) -> tuple[float, float] | None:
        if span is not None and not all(-3600.0 <= t <= 3600.0 for t in span):
            raise ValueError(f"{list(span)}; allowed: s from -3600 to 3600")
        return span

    @model_validator(mode="after")
    def _check(self) -> ThresholdConfig:
        if self.mode == "value" and self.value is None:
            raise ValueError("threshold.value is required with mode 'value'")
        span = self.quiet_segment_s
        if span is not None and not span[1] > span[0]:
            raise ValueError("threshold.quiet_segment_s: end must be after start")
        return self


class ProcessingConfig(BaseModel):
    """The seed's EMG processing chain; each step can be switched off."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    demean: bool = True
    rectify: bool = True
    threshold: ThresholdConfig = ThresholdConfig()
    lowpass_hz: float | None = Field(
        10.0, gt=0.0, le=1000.0, description="cut-off (Hz), (0, 1000]; None: no filter"
    )
    filter_order: int = Field(2, ge=1, le=8, description="Butterworth order, 1 to 8")
    target_rate_hz: float | None = Field(
        100.0, ge=1.0, le=20000.0, description="output rate (Hz), 1 to 20000; None: keep"
    )
    nan_policy: Literal["reject", "interpolate"] = "reject"


QUIET_DEFAULT_S = 0.4


def process(recording: EMGRecording, config: ProcessingConfig = ProcessingConfig()) -> EMGRecording:
    """Run the configured chain; NaN segments are rejected or interpolated, and kept in
    ``nan_segments`` of the result."""
    time, x = recording.time, np.asarray(recording.data, dtype=float)
    check_finite(x, recording.channels, recording.label or "recording")
    rate = recording.rate_hz
    if config.lowpass_hz is not None:
        check_filter_rate(rate, config.lowpass_hz)
    segments = nan_segments(x, time, recording.channels)
    if segments:
        if config.nan_policy == "reject":
            raise EMGNaNError(recording.label or "recording", segments)
        x = fill_nan(x, time)
    if config.demean:
        x = demean(x)
    if config.rectify:
        x = rectify(x)
    t = config.threshold
    if t.mode == "value":
        value = np.asarray(t.value, dtype=float)
        if value.ndim == 1 and value.size != x.shape[1]:
            raise EMGError(
                f"threshold.value: {value.size} values for {x.shape[1]} channels; "
                "give one number or one per channel"
            )
        x = apply_threshold(x, value)
    elif t.mode == "quiet_segment":
        span = t.quiet_segment_s or (float(time[0]), float(time[0]) + QUIET_DEFAULT_S)
        x = apply_threshold(x, estimate_threshold(x, time, span, t.k_sd))
    if config.lowpass_hz is not None:
        x = lowpass(x, rate, config.lowpass_hz, config.filter_order)
    if config.target_rate_hz is not None and not np.isclose(config.target_rate_hz, rate):
        x, time = resample(x, time, rate, config.target_rate_hz)
    return EMGRecording(time, x, recording.channels, recording.label, tuple(segments))


def at_times(recording: EMGRecording, times: np.ndarray) -> np.ndarray:
    """The recording linearly interpolated at ``times`` (T, n_channels), e.g. the frames of
    a desired trajectory; times outside the recording are an error."""
    span = recording.time[0] - 1e-9, recording.time[-1] + 1e-9
    if times[0] < span[0] or times[-1] > span[1]:
        raise EMGError(
            f"time: the recording spans [{span[0]:.3f}, {span[1]:.3f}] s but frames from "
            f"{times[0]:.3f} to {times[-1]:.3f} s are needed"
        )
    data = recording.data
    return np.column_stack(
        [np.interp(times, recording.time, data[:, c]) for c in range(data.shape[1])]
    )


# ---------------------------------------------------------------- files


def read_channel_map(path: str | Path) -> ChannelMap:
    """A mapping CSV with columns ``channel``, ``muscle`` and optionally ``sources``
    (space-separated ``model_muscle:weight`` pairs, used by the synthetic subject)."""
    table = read_csv_file(path, "recordings", comment="#", dtype=str, keep_default_na=False)
    missing = {"channel", "muscle"} - set(table.columns)
    if missing:
        raise EMGError(
            f"{path}: mapping needs the columns channel, muscle; missing {sorted(missing)}"
        )
    where = f"recordings: {path}"
    sources = tuple(_parse_sources(s, where) for s in table.get("sources", [""] * len(table)))
    return ChannelMap(tuple(table.channel), tuple(table.muscle), sources)


def _parse_sources(text: str, where: str) -> dict[str, float]:
    out = {}
    for item in text.split():
        name, _, weight = item.partition(":")
        try:
            out[name] = float(weight) if weight else 1.0
        except ValueError:
            raise EMGError(f"{where}: sources {item!r} is not model_muscle:weight") from None
    return out


def write_channel_map(path: str | Path, mapping: ChannelMap, header: str = "") -> None:
    sources = mapping.sources or tuple({} for _ in mapping.channels)
    table = pd.DataFrame(
        {
            "channel": mapping.channels,
            "muscle": mapping.muscles,
            "sources": [" ".join(f"{k}:{v:g}" for k, v in s.items()) for s in sources],
        }
    )
    _write_csv(path, table, header)


def read_emg_csv(path: str | Path, mapping: ChannelMap) -> EMGRecording:
    """A CSV recording: a ``time`` column (s) and one column per channel of ``mapping``.

    Lines starting with ``#`` are comments. A channel count or names that do not match the
    mapping are one-line errors.
    """
    table = read_csv_file(path, "recordings", comment="#")
    if TIME_COLUMN not in table.columns:
        raise EMGError(f"{path}: no '{TIME_COLUMN}' column; columns are {list(table.columns)}")
    channels = [c for c in table.columns if c != TIME_COLUMN]
    if len(channels) != len(mapping.channels):
        raise EMGError(
            f"{path}: {len(channels)} channel columns but the mapping lists "
            f"{len(mapping.channels)} channels ({', '.join(mapping.channels)})"
        )
    unknown = [c for c in channels if c not in mapping.channels]
    if unknown:
        raise EMGError(
            f"{path}: channels {unknown} are not in the mapping; allowed: {list(mapping.channels)}"
        )
    where = f"recordings: {path}"
    time = float_columns(table, [TIME_COLUMN], where)[:, 0]
    try:
        sampling_rate(time)
    except EMGError as exc:
        raise EMGError(f"{where}: {exc}") from None
    data = float_columns(table, list(mapping.channels), where)
    check_finite(data, mapping.channels, str(path))
    return EMGRecording(time, data, mapping.channels, Path(path).name)


def write_emg_csv(path: str | Path, recording: EMGRecording, header: str = "") -> None:
    """Write a recording in the format ``read_emg_csv`` reads; ``header`` becomes ``#`` lines."""
    table = pd.DataFrame(recording.data, columns=list(recording.channels))
    table.insert(0, TIME_COLUMN, recording.time)
    _write_csv(path, table, header)


def _write_csv(path: str | Path, table: pd.DataFrame, header: str) -> None:
    with open(path, "w") as f:
        for line in header.splitlines():
            f.write(f"# {line}\n")
        table.to_csv(f, index=False, float_format="%.9g")


# ---------------------------------------------------------------- a folder of recordings

MAPPING_FILE = "mapping.csv"
_REPETITION_TAG = "__rep"


def recording_file(movement: str, repetition: int) -> str:
    """File name of one repetition of a 'name/variant' movement: ``name__variant__rep01.csv``."""
    return f"{movement.replace('/', '__')}{_REPETITION_TAG}{repetition:02d}.csv"


def write_recording_set(
    folder: str | Path,
    recordings: dict[tuple[str, int], EMGRecording],
    mapping: ChannelMap,
    header: str = "",
) -> None:
    """Write ``mapping.csv`` and one CSV per (movement, 1-based repetition) into ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    write_channel_map(folder / MAPPING_FILE, mapping, header)
    for (movement, repetition), recording in recordings.items():
        write_emg_csv(folder / recording_file(movement, repetition), recording, header)


def read_recording_set(
    folder: str | Path, movements: list[str]
) -> dict[tuple[str, int], EMGRecording]:
    """Every ``name__variant__repNN.csv`` of ``movements`` in ``folder``, read against its
    ``mapping.csv``; time 0 is the start of the movement (the first desired frame)."""
    folder = Path(folder)
    if not (folder / MAPPING_FILE).is_file():
        raise EMGError(f"recordings: {folder} has no {MAPPING_FILE} (columns channel, muscle)")
    mapping = read_channel_map(folder / MAPPING_FILE)
    found = {}
    for movement in movements:
        stem = movement.replace("/", "__") + _REPETITION_TAG
        for path in sorted(folder.glob(f"{stem}*.csv")):
            tag = path.stem[len(stem) :]
            if not tag.isdigit():
                raise EMGError(f"recordings: {path}: expected {stem}NN.csv")
            found[movement, int(tag)] = read_emg_csv(path, mapping)
    if not found:
        raise EMGError(f"recordings: no file like {recording_file(movements[0], 1)} in {folder}")
    return found
