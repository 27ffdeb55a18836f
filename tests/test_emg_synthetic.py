"""The synthetic subject (ocp/emg/synthetic.py): mapping, reproducibility, delay, gains,
crosstalk, drift and its labels."""

from __future__ import annotations

import numpy as np
import pytest

from ocp.emg.processing import ProcessingConfig, ThresholdConfig, at_times, process
from ocp.emg.synthetic import (
    NEIGHBOURS,
    SubjectConfig,
    VirtualSubject,
    channel_map,
    crosstalk_matrix,
)

QUIET = dict(
    motor_noise=0.0,
    sensor_noise_mv=0.0,
    offset_mv=0.0,
    crosstalk=0.0,
    gain_sd=0.0,
    drift_sd=0.0,
    timing_jitter_s=0.0,
)
FRAMES = np.arange(301) / 100.0  # 3 s at 100 Hz


def _cmes(model, bump_at=1.5):
    u = np.full((FRAMES.size, model.n_muscles), 0.05)
    u[:, model.muscle_names.index("OP_r")] = 0.1 + 0.5 * np.exp(-(((FRAMES - bump_at) / 0.1) ** 2))
    u[:, model.muscle_names.index("FCR_r")] = 0.3
    return u


def test_mapping_covers_the_seed_muscles(model):
    mapping = channel_map()
    assert len(mapping.channels) == 16 and len(set(mapping.muscles)) == 13  # the seed's list
    subject = VirtualSubject.create(SubjectConfig(), model.muscle_names)
    assert subject.sources.shape == (16, model.n_muscles)
    assert subject.sources[mapping.channels.index("BIC")].sum() == 0  # no biceps in MyoHand
    assert np.allclose(subject.sources[1:].sum(axis=1), 1.0)
    x = crosstalk_matrix(mapping.channels, 0.2)
    assert np.allclose(x, x.T) and np.count_nonzero(x - np.eye(16)) == 2 * len(NEIGHBOURS)


def test_reproducible_with_the_seed_and_labelled_synthetic(model):
    u = _cmes(model)
    a = VirtualSubject.create(SubjectConfig(seed=3), model.muscle_names).record("m", 2, FRAMES, u)
    b = VirtualSubject.create(SubjectConfig(seed=3), model.muscle_names).record("m", 2, FRAMES, u)
    c = VirtualSubject.create(SubjectConfig(seed=4), model.muscle_names).record("m", 2, FRAMES, u)
    assert np.array_equal(a.data, b.data) and not np.allclose(a.data, c.data)
    assert "SYNTHETIC" in a.label and a.rate_hz == pytest.approx(2000.0)
    assert a.time[0] == pytest.approx(-0.7) and a.data.shape[1] == 16


def test_drive_is_the_cmes_shifted_by_the_delay(model):
    config = SubjectConfig(**QUIET, delay_s=0.08)
    subject = VirtualSubject.create(config, model.muscle_names)
    u = _cmes(model)
    drive = subject.drive("m", 0, FRAMES, u)
    t = subject.time(FRAMES)
    after = t >= 0.0
    op = model.muscle_names.index("OP_r")
    expected = np.interp(t[after] + 0.08, FRAMES, u[:, op])
    assert np.allclose(drive[after, channel_map().channels.index("OP")], expected)
    # end to end: the processed envelope peaks one delay before the CME bump
    raw = subject.record("m", 0, FRAMES, u)
    out = process(raw, ProcessingConfig(threshold=ThresholdConfig(mode="off")))
    env = at_times(out, FRAMES)[:, channel_map().channels.index("OP")]
    assert FRAMES[np.argmax(env)] == pytest.approx(1.5 - 0.08, abs=0.03)


def test_gains_scale_channels_with_the_same_source(model):
    subject = VirtualSubject.create(SubjectConfig(**{**QUIET, "gain_sd": 0.5}), model.muscle_names)
    u = np.full((FRAMES.size, model.n_muscles), 0.4)
    raw = subject.record("m", 0, FRAMES, u)
    out = at_times(process(raw, ProcessingConfig(threshold=ThresholdConfig(mode="off"))), FRAMES)
    ch = channel_map().channels
    apb, op = ch.index("APB"), ch.index("OP")  # both record OP_r
    ratio = out[50:, apb].mean() / out[50:, op].mean()
    assert ratio == pytest.approx(subject.gains[apb] / subject.gains[op], rel=0.05)
    # rectified Gaussian carrier: mean |g A n| = g A sqrt(2/pi)
    assert out[50:, op].mean() == pytest.approx(
        subject.gains[op] * 0.4 * np.sqrt(2 / np.pi), rel=0.05
    )


def test_crosstalk_mixes_neighbours_exactly(model):
    subject = VirtualSubject.create(
        SubjectConfig(**{**QUIET, "crosstalk": 0.25}), model.muscle_names
    )
    u = np.zeros((FRAMES.size, model.n_muscles))
    u[:, model.muscle_names.index("PT_r")] = 0.5  # only PT; its one neighbour is FCR
    raw = subject.record("m", 0, FRAMES, u).data
    ch = channel_map().channels
    pt, fcr, fcu = ch.index("PT"), ch.index("FCR"), ch.index("FCU")
    assert np.allclose(raw[:, fcr], 0.25 * raw[:, pt])
    assert np.all(raw[:, fcu] == 0)


def test_drift_is_a_random_walk_over_repetitions(model):
    subject = VirtualSubject.create(SubjectConfig(drift_sd=0.1), model.muscle_names)
    f = subject.drift("grasp/neutral")
    assert f.shape == (10, 16) and np.all(f[0] == 1.0)
    steps = np.diff(np.log(f), axis=0)
    assert 0.07 < steps.std() < 0.13
    assert np.array_equal(f, subject.drift("grasp/neutral"))


def test_dropouts_and_bad_repetition(model):
    subject = VirtualSubject.create(SubjectConfig(dropout_probability=1.0), model.muscle_names)
    raw = subject.record("m", 0, FRAMES, _cmes(model))
    assert np.isnan(raw.data).sum() == 100  # 0.05 s at 2000 Hz in one channel
    with pytest.raises(ValueError, match="repetition: 10; allowed: 0 to 9"):
        subject.record("m", 10, FRAMES, _cmes(model))
