"""EMG processing chain (ocp/emg/processing.py): each step against an independent computation, the
configured chain, the CSV reader and the bad-input errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ocp.emg.processing import (
    ChannelMap,
    EMGError,
    EMGNaNError,
    EMGRecording,
    ProcessingConfig,
    ThresholdConfig,
    apply_threshold,
    at_times,
    demean,
    estimate_threshold,
    fill_nan,
    lowpass,
    nan_segments,
    process,
    read_channel_map,
    read_emg_csv,
    rectify,
    resample,
    write_channel_map,
    write_emg_csv,
)

FS = 2000.0


def _amplitude(y: np.ndarray, t: np.ndarray, f: float) -> float:
    """Amplitude of the f-Hz component by projection on sin and cos (interior only)."""
    mid = slice(len(t) // 4, 3 * len(t) // 4)
    s, c = np.sin(2 * np.pi * f * t[mid]), np.cos(2 * np.pi * f * t[mid])
    return float(np.hypot(y[mid] @ s / (s @ s), y[mid] @ c / (c @ c)))


@settings(max_examples=15, deadline=None)
@given(st.floats(0.5, 60.0))
def test_zero_phase_gain_is_the_squared_butterworth_response(f):
    t = np.arange(int(8 * FS)) / FS
    y = lowpass(np.sin(2 * np.pi * f * t)[:, None], FS, 10.0, 2)[:, 0]
    # bilinear Butterworth: |H|^2 = 1 / (1 + (tan(pi f/fs) / tan(pi fc/fs))^(2n)); filtfilt: |H|^2
    ratio = np.tan(np.pi * f / FS) / np.tan(np.pi * 10.0 / FS)
    assert _amplitude(y, t, f) == pytest.approx(1 / (1 + ratio**4), abs=2e-3)


def test_gain_at_cutoff_is_one_half_and_phase_is_zero():
    t = np.arange(int(8 * FS)) / FS
    x = np.sin(2 * np.pi * 10.0 * t)
    y = lowpass(x[:, None], FS)[:, 0]
    assert _amplitude(y, t, 10.0) == pytest.approx((1 / np.sqrt(2)) ** 2, abs=2e-3)
    mid = slice(len(t) // 4, 3 * len(t) // 4)
    lag = np.argmax(np.correlate(y[mid], x[mid], mode="full")) - (len(x[mid]) - 1)
    assert lag == 0


def test_resampling_preserves_a_slow_sine():
    t = np.arange(int(3 * FS)) / FS - 0.5
    x = np.column_stack([np.sin(2 * np.pi * 1.5 * t), 2 + np.cos(2 * np.pi * 0.7 * t)])
    y, ty = resample(x, t, FS, 100.0)
    assert ty[0] == t[0] and np.allclose(np.diff(ty), 0.01)
    inner = slice(5, -5)
    expected = np.column_stack([np.sin(2 * np.pi * 1.5 * ty), 2 + np.cos(2 * np.pi * 0.7 * ty)])
    assert np.max(np.abs(y[inner] - expected[inner])) < 2e-3


def test_demean_rectify_threshold():
    rng = np.random.default_rng(0)
    x = rng.normal(3.0, 1.0, (500, 3))
    d = demean(x)
    assert np.allclose(d.mean(axis=0), 0.0)
    r = rectify(d)
    assert np.array_equal(r, np.sqrt(d**2))
    thr = np.array([0.5, 1.0, 1.5])
    out = apply_threshold(r, thr)
    for c in range(3):
        keep = r[:, c] > thr[c]
        assert np.array_equal(out[keep, c], r[keep, c]) and np.all(out[~keep, c] == 0)


def test_threshold_from_a_quiet_segment():
    rng = np.random.default_rng(1)
    t = np.arange(4000) / FS
    x = rng.normal(0, 0.01, (4000, 2))
    x[2000:] += rng.normal(0, 1.0, (2000, 2))
    thr = estimate_threshold(x, t, (0.0, 0.5), k_sd=3.0)
    quiet = np.abs(x[t <= 0.5])
    assert np.allclose(thr, quiet.mean(0) + 3 * quiet.std(0))
    sigma = 0.01  # half-normal: mean sigma sqrt(2/pi), SD sigma sqrt(1 - 2/pi)
    assert np.allclose(thr, sigma * (np.sqrt(2 / np.pi) + 3 * np.sqrt(1 - 2 / np.pi)), rtol=0.1)
    with pytest.raises(EMGError, match="quiet_segment_s"):
        estimate_threshold(x, t, (5.0, 6.0))


def _recording(n=2000, channels=("a", "b")) -> EMGRecording:
    t = np.arange(n) / FS
    rng = np.random.default_rng(2)
    return EMGRecording(t, rng.normal(0, 1, (n, len(channels))), tuple(channels), "test")


def test_nan_segments_are_reported_then_rejected_or_interpolated():
    rec = _recording()
    data = rec.data.copy()
    data[100:150, 1] = np.nan
    data[1990:, 0] = np.nan
    rec = EMGRecording(rec.time, data, rec.channels, "rec.csv")
    spans = nan_segments(rec.data, rec.time, rec.channels)
    assert [(s.channel, s.samples) for s in spans] == [("a", 10), ("b", 50)]
    assert spans[1].start_s == pytest.approx(100 / FS) and spans[1].end_s == pytest.approx(149 / FS)
    message = r"rec.csv: NaN segments \(rejected\): a 0.9950-0.9995 s; b 0.0500-0.0745 s"
    with pytest.raises(EMGNaNError, match=message):
        process(rec, ProcessingConfig(nan_policy="reject"))
    filled = fill_nan(rec.data, rec.time)
    line = np.interp(rec.time[100:150], rec.time[[99, 150]], rec.data[[99, 150], 1])
    assert np.allclose(filled[100:150, 1], line)
    assert np.all(filled[1990:, 0] == rec.data[1989, 0])
    out = process(rec, ProcessingConfig(nan_policy="interpolate"))
    assert np.all(np.isfinite(out.data)) and len(out.nan_segments) == 2


def test_sampling_rate_too_low_for_the_filter():
    t = np.arange(100) / 15.0
    rec = EMGRecording(t, np.ones((100, 1)), ("a",))
    with pytest.raises(EMGError, match="sampling rate 15 Hz is too low for a 10 Hz low-pass"):
        process(rec, ProcessingConfig())
    with pytest.raises(EMGError, match="must exceed 20 Hz"):
        lowpass(np.ones((100, 1)), 20.0, 10.0)


def test_process_recovers_an_envelope_at_100_hz():
    t = np.arange(int(4 * FS)) / FS
    envelope = 0.5 + 0.4 * np.sin(2 * np.pi * 0.5 * t)
    carrier = np.random.default_rng(3).standard_normal(t.size)
    rec = EMGRecording(t, (envelope * carrier + 0.2)[:, None], ("a",))
    config = ProcessingConfig(threshold=ThresholdConfig(mode="off"))
    out = process(rec, config)
    assert out.rate_hz == pytest.approx(100.0)
    expected = np.sqrt(2 / np.pi) * (0.5 + 0.4 * np.sin(2 * np.pi * 0.5 * out.time))
    assert np.median(np.abs(out.data[20:-20, 0] - expected[20:-20])) < 0.05


def test_csv_round_trip_and_channel_count(tmp_path):
    mapping = ChannelMap(("c1", "c2"), ("FCR", "FCU"), ({"FCR_r": 1.0}, {}))
    write_channel_map(tmp_path / "map.csv", mapping, "synthetic mapping")
    back = read_channel_map(tmp_path / "map.csv")
    assert back == mapping
    rec = _recording(channels=mapping.channels)
    write_emg_csv(tmp_path / "emg.csv", rec, "SYNTHETIC test data")
    assert (tmp_path / "emg.csv").read_text().startswith("# SYNTHETIC")
    read = read_emg_csv(tmp_path / "emg.csv", mapping)
    assert read.channels == mapping.channels and read.rate_hz == pytest.approx(FS)
    assert np.allclose(read.data, rec.data, rtol=1e-8) and np.allclose(read.time, rec.time)
    three = ChannelMap(("c1", "c2", "c3"), ("a", "b", "c"))
    with pytest.raises(EMGError, match="2 channel columns but the mapping lists 3 channels"):
        read_emg_csv(tmp_path / "emg.csv", three)


def test_at_times_and_value_threshold_errors():
    rec = _recording()
    with pytest.raises(EMGError, match="time: the recording spans"):
        at_times(rec, np.array([0.0, 5.0]))
    bad = ProcessingConfig(threshold=ThresholdConfig(mode="value", value=[1.0, 2.0, 3.0]))
    with pytest.raises(EMGError, match="threshold.value: 3 values for 2 channels"):
        process(rec, bad)
    with pytest.raises(ValueError, match="threshold.value is required"):
        ThresholdConfig(mode="value")
