"""A documented virtual subject: SYNTHETIC surface EMG made from computed muscle excitations.

The seed's recordings (16 Delsys Trigno channels over 14 muscles, 2000 Hz, 10 repetitions
of each movement of Table 3-1) are not public. This generator stands in for them and says
so: every recording it makes is labelled "synthetic".

Signal model, per movement and repetition r (all parameters in ``SubjectConfig``):

1. Drive of the muscle under electrode j: ``d_j(t) = A * sum_m S_jm u_m(t + delay + jitter_r)``,
   u = the CMEs of the movement (100 Hz, linearly interpolated), S = ``CHANNELS`` sources
   below, A = ``amplitude_mv``. EMG leads the CMEs by the electromechanical ``delay_s``;
   ``jitter_r`` ~ N(0, ``timing_jitter_s``) is the subject's timing error in repetition r.
2. Motor noise, signal dependent: ``d_j <- max(0, d_j (1 + motor_noise xi_j))``, xi white at
   100 Hz (linearly interpolated).
3. Rest and readiness: the drive is 0 for ``rest_s`` before the cue window and rises over
   ``ramp_s`` (minimum jerk) to its start value; the rest is the quiet segment from which
   the processing estimates its threshold.
4. Muscle signal: ``s_j = d_j n_j``, n_j unit-variance Gaussian noise band-passed at
   20-450 Hz (the surface-EMG band).
5. Volume conduction: electrode c records ``sum_k X_ck s_k`` with X = I + ``crosstalk`` *
   (adjacency of neighbouring electrodes, ``NEIGHBOURS``).
6. Electrode gain and drift: times ``g_c f_rc``, g_c log-normal (SD ``gain_sd``, fixed for
   the subject), f_rc = exp of a random walk over repetitions (step SD ``drift_sd``).
7. Sensor: plus white noise (SD ``sensor_noise_mv``) and a DC offset (SD ``offset_mv``).
8. Optional drop-outs: with probability ``dropout_probability`` a recording loses
   ``dropout_s`` of one channel (NaN), to exercise the NaN handling.

Channel -> muscle mapping on MyoHand (``CHANNELS``). MyoHand has neither the biceps nor
abductor pollicis brevis: the biceps channel has no source (it carries crosstalk and
noise only, as the seed's biceps would on these hand movements with MyoHand's missing
supinator), and the APB electrode over the thenar eminence records opponens pollicis
(OP_r), as does the OP electrode. Three FDS heads record FDS2, FDS3 and FDS4/5, two ED
heads EDC2/3 and EDC4/5, ECR both radial wrist extensors. The seed says "14 muscles", but
its list names 13 distinct muscles on the 16 electrodes; the 16 channels here follow the list.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator
from scipy import signal

from ocp.emg.processing import ChannelMap, EMGError, EMGRecording
from ocp.model import base_name
from ocp.movements import minimum_jerk

SYNTHETIC_LABEL = "SYNTHETIC EMG (virtual subject, ocp/emg/synthetic.py), not a recording"

# channel, seed muscle, MyoHand sources (muscle: weight); FDS_1..3 = index, middle, ring/little
# heads; ED_1, ED_2 = index/middle, ring/little
CHANNELS: tuple[tuple[str, str, dict[str, float]], ...] = (
    ("BIC", "biceps brachii", {}),
    ("FCU", "flexor carpi ulnaris", {"FCU_r": 1.0}),
    ("FCR", "flexor carpi radialis", {"FCR_r": 1.0}),
    ("FDS_1", "flexor digitorum superficialis", {"FDS2_r": 1.0}),
    ("FDS_2", "flexor digitorum superficialis", {"FDS3_r": 1.0}),
    ("FDS_3", "flexor digitorum superficialis", {"FDS4_r": 0.7, "FDS5_r": 0.3}),
    ("PT", "pronator teres", {"PT_r": 1.0}),
    ("ECR", "extensor carpi radialis", {"ECRL_r": 0.5, "ECRB_r": 0.5}),
    ("ECU", "extensor carpi ulnaris", {"ECU_r": 1.0}),
    ("ED_1", "extensor digitorum", {"EDC2_r": 0.5, "EDC3_r": 0.5}),
    ("ED_2", "extensor digitorum", {"EDC4_r": 0.5, "EDC5_r": 0.5}),
    ("APL", "abductor pollicis longus", {"APL_r": 1.0}),
    ("APB", "abductor pollicis brevis", {"OP_r": 1.0}),
    ("FPL", "flexor pollicis longus", {"FPL_r": 1.0}),
    ("EPB", "extensor pollicis brevis", {"EPB_r": 1.0}),
    ("OP", "opponens pollicis", {"OP_r": 1.0}),
)

# neighbouring electrodes around the forearm and on the thenar eminence (symmetric)
NEIGHBOURS: tuple[tuple[str, str], ...] = (
    ("PT", "FCR"),
    ("FCR", "FDS_1"),
    ("FDS_1", "FDS_2"),
    ("FDS_2", "FDS_3"),
    ("FDS_3", "FCU"),
    ("FCU", "ECU"),
    ("ECU", "ED_2"),
    ("ED_2", "ED_1"),
    ("ED_1", "ECR"),
    ("ECR", "APL"),
    ("APL", "EPB"),
    ("FPL", "FCR"),
    ("FPL", "FDS_1"),
    ("APB", "OP"),
)

CARRIER_BAND_HZ = (20.0, 450.0)


class SubjectConfig(BaseModel):
    """Parameters of the synthetic subject (the ``subject`` block of ``emg_control.yaml``).

    Every number is bounded by what is physically plausible for surface EMG and keeps a
    recording (rest + ramp + movement at ``rate_hz``) to a few MB; the bound is stated in
    each field's description.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    seed: int = Field(
        7,
        ge=0,
        le=2**32 - 1,
        description="fixes the subject's gains and every noise draw; 0 to 4294967295 (2^32 - 1)",
    )
    repetitions: int = Field(10, ge=1, le=100, description="repetitions per movement, 1 to 100")
    rate_hz: float = Field(
        2000.0, ge=500.0, le=20000.0, description="sampling rate (Hz), 500 to 20000"
    )
    amplitude_mv: float = Field(
        1.0, gt=0.0, le=100.0, description="EMG amplitude per unit excitation (mV), (0, 100]"
    )
    delay_s: float = Field(
        0.05, ge=0.0, le=0.5, description="electromechanical delay (s), EMG leads; 0 to 0.5"
    )
    timing_jitter_s: float = Field(
        0.03, ge=0.0, le=0.5, description="SD of the per-repetition timing (s), 0 to 0.5"
    )
    gain_sd: float = Field(0.3, ge=0.0, le=3.0, description="SD of log electrode gains, 0 to 3")
    drift_sd: float = Field(
        0.05, ge=0.0, le=1.0, description="SD of the log-gain step per repetition, 0 to 1"
    )
    crosstalk: float = Field(
        0.15, ge=0.0, le=1.0, description="fraction of each neighbour's signal, 0 to 1"
    )
    motor_noise: float = Field(
        0.2, ge=0.0, le=10.0, description="relative SD of the drive noise, 0 to 10"
    )
    sensor_noise_mv: float = Field(
        0.01, ge=0.0, le=100.0, description="SD of the sensor noise (mV), 0 to 100"
    )
    offset_mv: float = Field(
        0.05, ge=0.0, le=100.0, description="SD of the DC offsets (mV), 0 to 100"
    )
    rest_s: float = Field(
        0.5, gt=0.0, le=10.0, description="quiet segment before the ramp (s), (0, 10]"
    )
    ramp_s: float = Field(
        0.2, gt=0.0, le=10.0, description="rise of the drive before the movement (s), (0, 10]"
    )
    dropout_probability: float = Field(
        0.0, ge=0.0, le=1.0, description="chance of one NaN drop-out per recording, 0 to 1"
    )
    dropout_s: float = Field(
        0.05,
        gt=0.0,
        le=10.0,
        description="length of a drop-out (s), (0, 10] and shorter than rest_s + ramp_s",
    )

    @model_validator(mode="after")
    def _check(self) -> SubjectConfig:
        if self.dropout_s >= self.rest_s + self.ramp_s:
            raise ValueError(
                f"dropout_s: {self.dropout_s} s; allowed: shorter than rest_s + ramp_s = "
                f"{self.rest_s + self.ramp_s:g} s (the shortest recording)"
            )
        return self


def channel_map() -> ChannelMap:
    """The 16 channels, the seed muscle each targets and its MyoHand sources."""
    return ChannelMap(
        tuple(c for c, _, _ in CHANNELS),
        tuple(m for _, m, _ in CHANNELS),
        tuple(dict(s) for _, _, s in CHANNELS),
    )


def crosstalk_matrix(channels: tuple[str, ...], fraction: float) -> np.ndarray:
    """X = I + fraction * adjacency of ``NEIGHBOURS`` (n_channels x n_channels)."""
    index = {c: i for i, c in enumerate(channels)}
    x = np.eye(len(channels))
    for a, b in NEIGHBOURS:
        x[index[a], index[b]] = x[index[b], index[a]] = fraction
    return x


def source_matrix(mapping: ChannelMap, muscle_names: list[str]) -> np.ndarray:
    """S (n_channels x n_muscles): which model muscles drive each electrode.

    A source muscle is found by its name, or by its name without side suffix (the MyoHand
    ``FCU_r`` is myoarm_r's ``FCU``, ``ocp.model.base_name``)."""
    s = np.zeros((len(mapping.channels), len(muscle_names)))
    column = {base_name(m): j for j, m in enumerate(muscle_names)}
    column |= {m: j for j, m in enumerate(muscle_names)}
    for i, sources in enumerate(mapping.sources):
        for muscle, weight in sources.items():
            muscle = muscle if muscle in column else base_name(muscle)
            if muscle not in column:
                raise EMGError(f"channel {mapping.channels[i]}: unknown model muscle {muscle!r}")
            s[i, column[muscle]] = weight
    return s


@dataclass(frozen=True)
class VirtualSubject:
    """A synthetic subject: its electrode gains, offsets and mixing are fixed by the seed."""

    config: SubjectConfig
    mapping: ChannelMap
    sources: np.ndarray  # S, (n_channels, n_muscles)
    crosstalk: np.ndarray  # X, (n_channels, n_channels)
    gains: np.ndarray  # g, (n_channels,)
    offsets: np.ndarray  # (n_channels,) mV

    @classmethod
    def create(cls, config: SubjectConfig, muscle_names: list[str]) -> VirtualSubject:
        mapping = channel_map()
        rng = np.random.default_rng([config.seed, 0])
        n = len(mapping.channels)
        return cls(
            config=config,
            mapping=mapping,
            sources=source_matrix(mapping, muscle_names),
            crosstalk=crosstalk_matrix(mapping.channels, config.crosstalk),
            gains=np.exp(config.gain_sd * rng.standard_normal(n)),
            offsets=config.offset_mv * rng.standard_normal(n),
        )

    def _rng(self, movement: str, *tags: int) -> np.random.Generator:
        return np.random.default_rng([self.config.seed, zlib.crc32(movement.encode()), *tags])

    def drift(self, movement: str) -> np.ndarray:
        """Gain factors f (repetitions, n_channels): exp of a random walk over repetitions."""
        c = self.config
        steps = c.drift_sd * self._rng(movement, 1).standard_normal(
            (c.repetitions, len(self.mapping.channels))
        )
        steps[0] = 0.0
        return np.exp(np.cumsum(steps, axis=0))

    def time(self, frame_time: np.ndarray) -> np.ndarray:
        """Sample times of a recording: rest and ramp before the first frame, to the last."""
        c = self.config
        start = frame_time[0] - c.rest_s - c.ramp_s
        n = int(np.floor((frame_time[-1] - start) * c.rate_hz + 1e-9)) + 1
        return start + np.arange(n) / c.rate_hz

    def timing_offset(self, movement: str, repetition: int) -> float:
        """delay + jitter (s) of one repetition: the drive at t is the CME at t + offset."""
        jitter = self.config.timing_jitter_s * self._rng(movement, 2, repetition).standard_normal()
        return self.config.delay_s + float(jitter)

    def drive(
        self, movement: str, repetition: int, frame_time: np.ndarray, excitation: np.ndarray
    ) -> np.ndarray:
        """Noiseless drive A * S u(t + offset) with rest and ramp, (T_samples, n_channels)."""
        c = self.config
        t = self.time(frame_time)
        shifted = t + self.timing_offset(movement, repetition)
        u = np.column_stack(
            [np.interp(shifted, frame_time, excitation[:, m]) for m in range(excitation.shape[1])]
        )
        readiness, _, _ = minimum_jerk((t - (frame_time[0] - c.ramp_s)) / c.ramp_s)
        return c.amplitude_mv * (u @ self.sources.T) * readiness[:, None]

    def record(
        self, movement: str, repetition: int, frame_time: np.ndarray, excitation: np.ndarray
    ) -> EMGRecording:
        """One synthetic recording (raw, mV) of ``movement``, repetition 0 .. repetitions-1.

        ``excitation`` (n_frames, n_muscles) are the CMEs at ``frame_time``.
        """
        c = self.config
        if not 0 <= repetition < c.repetitions:
            raise EMGError(f"repetition: {repetition}; allowed: 0 to {c.repetitions - 1}")
        rng = self._rng(movement, 3, repetition)
        t = self.time(frame_time)
        n_ch = len(self.mapping.channels)
        drive = self.drive(movement, repetition, frame_time, excitation)
        if c.motor_noise > 0:
            xi = c.motor_noise * rng.standard_normal((frame_time.size, n_ch))
            noise = np.column_stack([np.interp(t, frame_time, xi[:, j]) for j in range(n_ch)])
            drive = np.maximum(0.0, drive * (1.0 + noise))
        carrier = _carrier(rng, t.size, n_ch, c.rate_hz)
        raw = (drive * carrier) @ self.crosstalk.T
        raw *= self.gains * self.drift(movement)[repetition]
        raw += c.sensor_noise_mv * rng.standard_normal(raw.shape) + self.offsets
        if c.dropout_probability > 0 and rng.random() < c.dropout_probability:
            channel = int(rng.integers(n_ch))
            length = int(round(c.dropout_s * c.rate_hz))
            start = int(rng.integers(0, t.size - length))
            raw[start : start + length, channel] = np.nan
        label = f"{SYNTHETIC_LABEL}: {movement} repetition {repetition + 1}, seed {c.seed}"
        return EMGRecording(t, raw, self.mapping.channels, label)


def _carrier(rng: np.random.Generator, n: int, n_channels: int, rate_hz: float) -> np.ndarray:
    """Unit-variance Gaussian noise band-passed to the surface-EMG band (per channel)."""
    low, high = CARRIER_BAND_HZ
    high = min(high, 0.45 * rate_hz)
    sos = signal.butter(4, (low, high), btype="band", fs=rate_hz, output="sos")
    white = rng.standard_normal((n + 400, n_channels))
    band = signal.sosfilt(sos, white, axis=0)[400:]  # drop the filter's start-up
    return band / band.std(axis=0)
