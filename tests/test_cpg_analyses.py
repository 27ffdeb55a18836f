"""Library analyses of the CPG (ocp.cpg.gait, ocp.cpg.sensitivity) against independent
computations."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ocp.cpg.gait import gait_statistics, stance_speed
from ocp.cpg.phenomenology import goslow_speed, halbertsma_stance, halbertsma_swing
from ocp.cpg.sensitivity import asymmetry_summary, jc_histogram


@given(st.floats(0.57, 1.91))
def test_stance_speed_inverts_halbertsma_stance(tc):
    assert stance_speed(halbertsma_stance(tc)) == pytest.approx(goslow_speed(tc), rel=1e-12)


def test_gait_statistics_of_an_exact_halbertsma_gait():
    tc = np.linspace(0.6, 1.9, 9)
    u = np.linspace(0.1, 1.5, 9)
    df = pd.DataFrame(
        {
            "u": u,
            "swing": halbertsma_swing(tc),
            "stance": halbertsma_stance(tc),
            "cycle_duration": tc,
            "multiplier": np.linspace(0.1, 0.5, 9),
            "speed": 0.5 * u + 0.2,  # an exact line: r^2 = 1
            "halbertsma_swing": halbertsma_swing(tc),
            "halbertsma_stance": halbertsma_stance(tc),
            "walking_range": True,
        }
    )
    s = gait_statistics(df)
    assert s.r2_swing == pytest.approx(1.0) and s.r2_stance == pytest.approx(1.0)
    assert (s.velocity_slope, s.velocity_intercept) == pytest.approx((0.5, 0.2))
    assert s.r2_velocity == pytest.approx(1.0) and s.max_multiplier == pytest.approx(0.5)
    assert s.n_walking == 9 and s.row("x")["parameters"] == "x"


def test_asymmetry_summary_counts_only_low_cost_points():
    grid = pd.DataFrame(
        {
            "family": ["a", "a", "a", "b"],
            "alpha": [0.9, 1.1, 3.0, 1.0],
            "walking_inputs": [6, 5, 6, 6],
            "turn_radius_m": [5.0, 4.0, 0.1, np.inf],
            "heading_deg_per_step": [-3.0, 2.0, 50.0, 0.0],
            "jc": [0.05, 0.1, 0.5, 0.01],
        }
    )
    summ = asymmetry_summary(grid).set_index("family")
    assert summ.loc["a", "points"] == 2 and summ.loc["a", "locked"] == 1
    assert (summ.loc["a", "alpha_min"], summ.loc["a", "alpha_max"]) == (0.9, 1.1)
    assert summ.loc["a", "min_turn_diameter_m"] == 8.0
    assert summ.loc["a", "max_heading_deg"] == 3.0


def test_jc_histogram_is_a_density():
    jc = np.random.default_rng(0).lognormal(size=1000)
    h = jc_histogram(0.1, jc, bins=20)
    assert ((h.bin_right - h.bin_left) * h.density).sum() == pytest.approx(1.0)
    assert h.bin_left.iloc[0] == jc.min() and h.bin_right.iloc[-1] == jc.max()
