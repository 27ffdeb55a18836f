"""The stiffness analyses of the movement report (seed Fig. 3-6B, 3-7B, 3-9), each against
an independent computation on tables built by hand."""

import numpy as np
import pandas as pd
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from experiments.kinds.movement_cmes.stiffness import correlations, slopes, stiffness_gain


def _frames(method, dof, level, movement, k, omega, k_desired=np.nan):
    return pd.DataFrame(
        {
            "method": method,
            "dof": dof,
            "stiffness": level,
            "movement": movement,
            "k_measured": k,
            "coactivation": omega,
            "k_desired": k_desired,
        }
    )


def test_correlation_is_pearson_per_method_and_dof_without_any():
    rng = np.random.default_rng(0)
    omega = rng.uniform(0, 1, 50)
    parts = [
        _frames("a", "x", "1", "m", 2 * omega + 1, omega),
        _frames("a", "x", "any", "m", -omega, omega),  # "any" has no stiffness rows: left out
        _frames("a", "y", "1", "m", -omega, omega),
        _frames("b", "x", "1", "m", omega, 0.5),
    ]
    corr = correlations(pd.concat(parts, ignore_index=True)).set_index(["method", "dof"])
    assert abs(corr.loc[("a", "x"), "r_frames"] - 1) < 1e-12
    assert abs(corr.loc[("a", "y"), "r_frames"] + 1) < 1e-12
    assert np.isnan(corr.loc[("b", "x"), "r_frames"])  # constant coactivation: undefined, not 0


def test_between_level_and_within_level_correlation_are_told_apart():
    """Within each level k and omega are unrelated noise; the level means move together.
    The pooled r then lies between the within-level r (about 0) and the r of the case
    means (1), as np.corrcoef of the same numbers says."""
    rng = np.random.default_rng(1)
    parts = []
    for level, shift in (("0", 0.0), ("1", 1.0), ("2", 2.0)):
        for movement in ("m1", "m2"):
            k, omega = shift + rng.normal(0, 0.5, 200), shift + rng.normal(0, 0.5, 200)
            parts.append(_frames("ocp", "x", level, movement, k, omega))
    table = pd.concat(parts, ignore_index=True)
    row = correlations(table).iloc[0]
    assert abs(row.r_frames - np.corrcoef(table.k_measured, table.coactivation)[0, 1]) < 1e-12
    assert abs(row.r_within_level) < 0.15
    means = table.groupby(["movement", "stiffness"])[["k_measured", "coactivation"]].mean()
    assert abs(row.r_case_means - np.corrcoef(means.k_measured, means.coactivation)[0, 1]) < 1e-12
    assert row.r_case_means > 0.95 and abs(row.r_within_level) < row.r_frames < row.r_case_means


@settings(max_examples=30, deadline=None)
@given(st.floats(0.1, 3.0), st.integers(0, 10_000))
def test_the_slope_through_the_origin_recovers_a_known_gain(gain, seed):
    assume(abs(abs(gain - 1) - 0.1) > 1e-6)  # not on the 10% boundary itself
    rng = np.random.default_rng(seed)
    kd = rng.uniform(0.05, 1.0, 40)
    table = _frames("s", "x", "1", "m", gain * kd, 0.1, k_desired=kd)
    row = slopes(table).iloc[0]
    assert abs(row.slope - gain) < 1e-9 * gain
    assert abs(row.median_ratio - gain) < 1e-9 * gain
    assert row.within_10pct == float(abs(gain - 1) <= 0.1)


def test_stiffness_gain_is_the_deviation_at_0_minus_at_the_level():
    rows = [
        ("m", level, method, dof, dev)
        for method, devs in (("ocp", (8.0, 4.0, 3.0)), ("sequential", (9.0, 6.0, 7.0)))
        for level, dev in zip(("any", "0", "1"), devs, strict=True)
        for dof in ("x", "y")
    ]
    tracking = pd.DataFrame(rows, columns=["movement", "stiffness", "method", "dof", "dev"])
    tracking = tracking.rename(columns={"dev": "mean_abs_dev_pct_rom"}).assign(controlled=True)
    gain = stiffness_gain(tracking).set_index("stiffness")
    assert gain.loc["1", "ocp vs 0"] == 1.0 and gain.loc["1", "sequential vs 0"] == -1.0
    assert gain.loc["1", "ocp vs any"] == 5.0 and gain.loc["0", "ocp"] == 4.0
