"""Datasets for the polynomials: spans, designs, outliers and the on-disk cache."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from ocp.polynomials.sampling import (
    KinematicsSampler,
    SamplingConfig,
    choose_design,
    detect_outliers,
    grid_postures,
    random_postures,
)

RANGE = np.array([[-1.0, 1.0], [0.0, 1.5], [-0.5, 0.5], [0.2, 1.0]])


class FakeKinematics:
    """Three muscles: A spans DOFs 0 and 1, B spans DOF 2, C spans DOF 3 only weakly."""

    def __init__(self, spike_at: np.ndarray | None = None) -> None:
        self.calls = 0
        self.spike_at = spike_at

    def __call__(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.calls += 1
        n = q.shape[0]
        length = np.stack(
            [
                0.1 + 0.01 * np.sin(q[:, 0]) + 0.005 * q[:, 1] ** 2,
                0.2 + 0.02 * q[:, 2],
                0.3 + 5e-5 * q[:, 3],
            ],
            1,
        )
        m = np.zeros((n, 3, 4))
        m[:, 0, 0] = 0.01 * np.cos(q[:, 0])
        m[:, 0, 1] = 0.01 * q[:, 1]
        m[:, 1, 2] = 0.02
        m[:, 2, 3] = 5e-5
        if self.spike_at is not None:
            hit = np.all(np.isclose(q[:, :2], self.spike_at), axis=1)
            length[hit, 0] += 0.01
        return length, m


def _model() -> SimpleNamespace:
    return SimpleNamespace(
        name="fake",
        cache_key="fake@content",
        dof_names=["a", "b", "c", "d"],
        dof_range=RANGE,
        neutral_posture=np.array([0.0, 0.0, 0.0, 0.6]),
        muscle_names=["A", "B", "C"],
    )


def test_spans_grid_and_midpoints(tmp_path):
    kin = FakeKinematics()
    sampler = KinematicsSampler(_model(), kin, SamplingConfig(grid_points=5), cache_dir=tmp_path)
    spans = sampler.spans()
    assert spans.tolist() == [
        [True, True, False, False],
        [False, False, True, False],
        [False, False, False, False],
    ]
    ds = sampler.datasets()
    assert [d.muscle for d in ds] == ["A", "B"]  # C spans nothing: constant length
    a = ds[0]
    assert a.dof_names == ["a", "b"] and a.design == "grid" and a.grid_points == 5
    assert a.q_fit.shape == (25, 2) and a.q_test.shape == (16, 2)
    axis = np.unique(a.q_test[:, 0])
    np.testing.assert_allclose(axis, [-0.75, -0.25, 0.25, 0.75])
    np.testing.assert_allclose(a.length_fit, kin(_full(a.q_fit, [0, 1]))[0][:, 0])
    assert a.moment_arms_fit.shape == (25, 2)


def _full(q: np.ndarray, ix: list[int]) -> np.ndarray:
    out = np.tile(_model().neutral_posture, (q.shape[0], 1))
    out[:, ix] = q
    return out


def test_cache_is_reused_and_corrupt_file_regenerated(tmp_path):
    kin = FakeKinematics()
    cfg = SamplingConfig(grid_points=4)
    first = KinematicsSampler(_model(), kin, cfg, cache_dir=tmp_path).datasets(["A"])[0]
    calls = kin.calls
    again = KinematicsSampler(_model(), kin, cfg, cache_dir=tmp_path).datasets(["A"])[0]
    assert again.from_cache and not first.from_cache
    assert kin.calls == calls + 1  # only the span detection ran again
    np.testing.assert_array_equal(again.length_fit, first.length_fit)
    files = list(tmp_path.glob("*.npz"))
    assert len(files) == 1 and not list(tmp_path.glob("*.tmp"))
    files[0].write_bytes(b"garbage")
    with pytest.warns(UserWarning, match="corrupt"):
        third = KinematicsSampler(_model(), kin, cfg, cache_dir=tmp_path).datasets(["A"])[0]
    assert not third.from_cache
    np.testing.assert_array_equal(third.length_fit, first.length_fit)
    other = KinematicsSampler(_model(), kin, SamplingConfig(grid_points=6), cache_dir=tmp_path)
    assert other.datasets(["A"])[0].q_fit.shape == (36, 2)
    assert len(list(tmp_path.glob("*.npz"))) == 2


def test_design_choice_coarsens_then_goes_random():
    cfg = SamplingConfig(grid_points=9, min_grid_points=5, max_grid_size=5000)
    assert choose_design(3, cfg) == ("grid", 9)
    assert choose_design(4, cfg) == ("grid", 8)
    assert choose_design(5, cfg) == ("grid", 5)
    assert choose_design(6, cfg) == ("sobol", 0)
    assert choose_design(6, SamplingConfig(random_design="lhs", max_grid_size=10)) == ("lhs", 0)
    lo, hi = np.zeros(3), np.array([1.0, 2.0, 3.0])
    for design in ("sobol", "lhs"):
        q = random_postures(lo, hi, 100, design, seed=1)
        assert q.shape == (100, 3) and np.all(q >= lo) and np.all(q <= hi)
    fit, test = grid_postures(lo, hi, 3)
    assert fit.shape == (27, 3) and test.shape == (8, 3)


def test_outliers_are_detected_and_counted(tmp_path):
    spike = np.array([0.5, 0.75])
    kin = FakeKinematics(spike_at=spike)
    ds = KinematicsSampler(_model(), kin, SamplingConfig(grid_points=5), cache_dir=None)
    a = ds.datasets(["A"])[0]
    assert a.outliers_fit == 1 and a.outliers_test == 0
    assert not np.any(np.all(np.isclose(a.q_fit, spike), axis=1))
    clean = KinematicsSampler(_model(), FakeKinematics(), SamplingConfig(grid_points=5), None)
    assert clean.datasets(["A"])[0].outliers_fit == 0
    x = np.linspace(-1, 1, 50)[:, None]
    mask = detect_outliers(x, x[:, 0] ** 2, 2 * x, np.array([-1.0]), np.array([1.0]))
    assert not mask.any()


def test_bad_sampling_input():
    with pytest.raises(ValueError, match="^design: "):
        SamplingConfig(design="random")
    with pytest.raises(ValueError, match="^grid_points: "):
        SamplingConfig(grid_points=1)
    sampler = KinematicsSampler(_model(), FakeKinematics(), SamplingConfig(), cache_dir=None)
    with pytest.raises(ValueError, match="^muscles: unknown muscle 'Z'"):
        sampler.datasets(["Z"])
    held = KinematicsSampler(
        _model(), FakeKinematics(), SamplingConfig(hold_dofs=("x",)), cache_dir=None
    )
    with pytest.raises(ValueError, match="^hold_dofs: "):
        held.spans()


def test_held_dofs_are_not_sampled():
    cfg = SamplingConfig(grid_points=4, hold_dofs=("b",))
    a = KinematicsSampler(_model(), FakeKinematics(), cfg, cache_dir=None).datasets(["A"])[0]
    assert a.dof_names == ["a"] and a.q_fit.shape == (4, 1)


def test_path_jumps_find_a_discontinuous_length():
    from ocp.polynomials.sampling import path_jumps

    q, _ = grid_postures(np.array([-1.0, 0.0]), np.array([1.0, 1.0]), 9)
    smooth = 0.1 + 0.01 * np.sin(q[:, 0]) + 0.02 * q[:, 1] ** 2
    m = np.stack([0.01 * np.cos(q[:, 0]), 0.04 * q[:, 1]], 1)
    assert path_jumps(q, smooth, m, 9) == 0
    jumped = smooth + 0.01 * (q[:, 0] > 0.1)  # a wrap switching sides at q0 = 0.1
    assert path_jumps(q, jumped, m, 9) == 9  # one step per row of the other DOF
    assert path_jumps(q[:-1], smooth[:-1], m[:-1], 9) == -1
