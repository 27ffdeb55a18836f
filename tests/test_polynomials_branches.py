"""Main smooth branch of a sampled path: postures across a length jump are found exactly."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ocp.polynomials.sampling import grid_postures, random_postures, smooth_branches

LO, HI = np.array([-1.0, 0.0, -0.5]), np.array([1.0, 1.5, 0.5])


def _path(q: np.ndarray, jump: float, region) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """L = 0.05 + 0.01 sum sin(q_i) + jump on a region; M = dL/dq off the jump."""
    length = 0.05 + 0.01 * np.sin(q).sum(axis=1) + jump * region(q)
    return length, 0.01 * np.cos(q), region(q)


def test_smooth_grid_is_one_branch():
    q, qt = grid_postures(LO, HI, 7)
    lf, mf, _ = _path(q, 0.0, lambda q: q[:, 0] > 0.3)
    lt, mt, _ = _path(qt, 0.0, lambda q: q[:, 0] > 0.3)
    b = smooth_branches(q, lf, mf, qt, lt, mt, LO, HI)
    assert b.off_fit == 0 and b.off_test == 0


def test_grid_postures_across_a_jump_are_off_the_main_branch():
    """A 9-mm step on a corner of a 9 x 9 grid, like RI2_r's wrap switch."""
    lo, hi = LO[:2], HI[:2]
    region = lambda q: (q[:, 0] < -0.45) & (q[:, 1] < 0.55)  # noqa: E731
    q, qt = grid_postures(lo, hi, 9)
    lf, mf, off = _path(q, 0.009, region)
    lt, mt, off_t = _path(qt, 0.009, region)
    b = smooth_branches(q, lf, mf, qt, lt, mt, lo, hi)
    assert 0 < off.sum() < len(q) / 2
    np.testing.assert_array_equal(~b.main_fit, off)
    np.testing.assert_array_equal(~b.main_test, off_t)


@given(st.floats(0.004, 0.05), st.floats(-0.4, 0.4))
@settings(max_examples=15, deadline=None)
def test_random_design_jump_region_is_found_for_any_step(jump, edge):
    """Sobol postures in 3-D: the off-branch mask is exactly the jumped region."""
    region = lambda q: q[:, 0] > 0.5 + edge  # noqa: E731
    q = random_postures(LO, HI, 1024, "sobol", 0)
    qt = random_postures(LO, HI, 256, "sobol", 1)
    lf, mf, off = _path(q, jump, region)
    lt, mt, off_t = _path(qt, jump, region)
    b = smooth_branches(q, lf, mf, qt, lt, mt, LO, HI)
    np.testing.assert_array_equal(~b.main_fit, off)
    np.testing.assert_array_equal(~b.main_test, off_t)
