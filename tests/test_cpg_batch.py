"""Vectorized CPG evaluation against the scalar event loop; phenomenology formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ocp.cpg.batch import step_cycle_batch
from ocp.cpg.oscillator import CPGParams, step_cycle
from ocp.cpg.phenomenology import (
    goslow_cycle,
    goslow_speed,
    halbertsma_stance,
    halbertsma_swing,
    heading_change,
    linear_r_squared,
    r_squared,
    turn_radius,
)

SEED = CPGParams.from_seed_table()
STATUS = {"ok": 0, "no_event": 1, "incomplete": 2}


@pytest.mark.parametrize("scale, u", [(0.01, 0.1), (0.1, 1.0), (0.5, 0.6)])
def test_batch_matches_scalar_step_cycle(scale, u):
    rng = np.random.default_rng(7)
    rows = SEED.to_vector() * (1.0 + scale * rng.standard_normal((150, 11)))
    batch = step_cycle_batch(rows, u)
    for k, row in enumerate(rows):
        ref = step_cycle(CPGParams.from_vector(row), u, steady=False)
        assert batch.status[k] == STATUS[ref.status]
        if ref.status == "ok":
            got = (
                batch.swing_left[k],
                batch.stance_left[k],
                batch.swing_right[k],
                batch.stance_right[k],
                batch.flexor_overlap[k],
            )
            want = (
                ref.left.swing,
                ref.left.stance,
                ref.right.swing,
                ref.right.stance,
                ref.first_flexor_overlap,
            )
            np.testing.assert_allclose(got, want, atol=1e-10)


def test_batch_uncoupled_rows_and_per_row_inputs():
    lr = SEED.uncoupled().with_side("right", gue=2.0)
    rows = np.tile(lr.to_vector(), (3, 1))
    u = np.array([[0.3, 0.3], [0.9, 0.5], [1.4, 1.4]])
    batch = step_cycle_batch(rows, u)
    for k in range(3):
        ref = step_cycle(lr, tuple(u[k]), steady=False)
        assert batch.swing_right[k] == pytest.approx(ref.right.swing, abs=1e-10)
        assert batch.stance_left[k] == pytest.approx(ref.left.stance, abs=1e-10)


def test_batch_no_event_rows_are_flagged():
    weak = CPGParams(0.0, 0.0, 0.1, 0.1, -2.0, -2.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    rows = np.stack([weak.to_vector(), SEED.to_vector()])
    batch = step_cycle_batch(rows, 0.5, max_time=50.0)
    assert list(batch.status) == [1, 0]
    assert math.isnan(batch.swing_left[0]) and batch.swing_left[1] > 0


def test_batch_rejects_bad_shapes():
    with pytest.raises(ValueError, match="^params:"):
        step_cycle_batch(np.ones((4, 5)), 1.0)
    with pytest.raises(ValueError, match="^max_time:"):
        step_cycle_batch(SEED.to_vector()[None, :], 1.0, max_time=-1.0)


def test_phenomenology_formulas():
    tc = np.array([0.57, 1.0, 1.91])
    np.testing.assert_allclose(halbertsma_swing(tc) + halbertsma_stance(tc), tc)
    np.testing.assert_allclose(goslow_cycle(goslow_speed(tc)), tc)
    assert goslow_speed(1.0 / 1.84) == pytest.approx(1.0)
    assert r_squared(tc, tc) == 1.0
    a, b, r2 = linear_r_squared(tc, 2 * tc + 1)
    assert (a, b, r2) == (pytest.approx(2.0), pytest.approx(1.0), pytest.approx(1.0))
    assert turn_radius(1.1, 0.5) == pytest.approx(5.0)
    assert math.isinf(turn_radius(1.0, 0.5))
    assert heading_change(1.0, 1.0 + 0.5 / 0.5, 0.5, 0.5) == pytest.approx(45.0)


def test_periodic_batch_matches_scalar_fixed_point():
    from ocp.cpg.batch import periodic_cycle_batch
    from ocp.cpg.oscillator import periodic_cycle

    rng = np.random.default_rng(11)
    rows = SEED.to_vector() * (1.0 + 0.05 * rng.standard_normal((40, 11)))
    for u in (0.1, 1.2):
        batch = periodic_cycle_batch(rows, u)
        for k, row in enumerate(rows):
            ref = periodic_cycle(CPGParams.from_vector(row), u, with_multiplier=False)
            assert batch.ok[k] == (ref.status == "ok")
            if ref.status == "ok":
                assert batch.y[k] == pytest.approx(ref.y, abs=1e-9)
                assert batch.swing[k] == pytest.approx(ref.left.swing, abs=1e-10)
                assert batch.stance[k] == pytest.approx(ref.left.stance, abs=1e-10)
    weak = CPGParams(0.0, 0.0, 0.1, 0.1, -2.0, -2.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert not periodic_cycle_batch(weak.to_vector()[None, :], 0.5).ok[0]
