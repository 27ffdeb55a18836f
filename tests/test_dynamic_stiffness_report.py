"""The stiffness analyses of the movement report (seed Fig. 3-6B, 3-7B, 3-9), each against
an independent computation on tables built by hand."""

import re

import numpy as np
import pandas as pd
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from experiments.kinds.movement_cmes.stiffness import (
    SEED_COLUMN,
    SEED_R,
    correlations,
    level_table,
    r_side_by_side,
    slopes,
    stiffness_findings,
    stiffness_gain,
)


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


def _two_methods():
    """Two methods x two cDOFs x two levels: on x the sequential k follows omega (r = 1)
    and the OCP's falls with it (r = -1); on y both are noise against omega."""
    rng = np.random.default_rng(2)
    parts = []
    for level in ("0", "1"):
        omega = rng.uniform(0, 1, 30)
        parts += [
            _frames("sequential", "x", level, "m", 3 * omega, omega, 1.0),
            _frames("ocp", "x", level, "m", 1 - omega, omega, 1.0),
            _frames("sequential", "y", level, "m", rng.normal(size=30), omega, 1.0),
            _frames("ocp", "y", level, "m", rng.normal(size=30), omega, 1.0),
        ]
    return pd.concat(parts, ignore_index=True)


def test_r_side_by_side_puts_each_method_in_its_column_beside_the_seed():
    stiffness = _two_methods()
    corr = correlations(stiffness)
    wide = r_side_by_side(corr, {"x": "the x"}).set_index("cDOF")
    assert list(wide.index) == ["the x", "y", "**mean**"]
    assert abs(wide.loc["the x", "sequential r_frames"] - 1) < 1e-12
    assert abs(wide.loc["the x", "ocp r_frames"] + 1) < 1e-12
    y = corr.set_index(["method", "dof"]).loc[("ocp", "y")]
    assert wide.loc["y", "ocp r_within_level"] == y.r_within_level
    assert np.isnan(wide.loc["y", "ocp r_case_means"])  # 2 case means: r undefined
    for column in ("sequential r_frames", "ocp r_within_level"):
        assert abs(wide.loc["**mean**", column] - wide[column].iloc[:2].mean()) < 1e-12
    assert SEED_R == 0.77 and wide.loc["**mean**", SEED_COLUMN] == SEED_R
    assert wide[SEED_COLUMN].iloc[:2].isna().all()
    text = stiffness_findings(stiffness, _tracking(), _stats(), {})
    header = next(line for line in text.splitlines() if line.startswith("| cDOF"))
    assert re.sub(" +", " ", header).startswith("| cDOF | sequential r_frames | ocp r_frames |")
    mean_row = next(line for line in text.splitlines() if line.startswith("| **mean**"))
    assert mean_row.rstrip(" |").endswith("0.77")


def _tracking():
    """Per (level, movement, method) the mean |deviation| over two cDOFs; the OCP of m2 at
    level 1 failed (not simulated, so no rows)."""
    devs = {
        ("0", "m1"): {"sequential": (2.0, 4.0), "ocp": (1.0, 1.0)},
        ("0", "m2"): {"sequential": (1.0, 1.0), "ocp": (2.0, 2.0)},
        ("1", "m1"): {"sequential": (6.0, 6.0), "ocp": (5.0, 7.0)},
        ("1", "m2"): {"sequential": (8.0, 8.0)},
    }
    rows = [
        (movement, level, method, dof, dev, True)
        for (level, movement), per_method in devs.items()
        for method, values in per_method.items()
        for dof, dev in zip(("x", "y"), values, strict=True)
    ]
    rows.append(("m1", "0", "ocp", "free", 99.0, False))  # not a cDOF: left out
    columns = ["movement", "stiffness", "method", "dof", "mean_abs_dev_pct_rom", "controlled"]
    return pd.DataFrame(rows, columns=columns)


def _stats():
    rows = [
        ("m1", 0, "sequential", True, 1.0, 10),
        ("m1", 0, "ocp", True, 4.0, 40),
        ("m2", 0, "sequential", True, 1.0, 10),
        ("m2", 0, "ocp", True, 8.0, 50),
        ("m1", 1, "sequential", True, 1.0, 10),
        ("m1", 1, "ocp", True, 3.0, 30),
        ("m2", 1, "sequential", True, 1.0, 10),
        ("m2", 1, "ocp", False, 20.0, 300),
    ]
    columns = ["movement", "stiffness", "method", "success", "wall_seconds", "iterations"]
    return pd.DataFrame(rows, columns=columns)  # levels as numbers: matched by their text


def test_level_table_gives_tracking_and_ocp_solves_per_level():
    table = level_table(_tracking(), _stats()).set_index("stiffness")
    assert list(table.index) == ["0", "1"]
    assert table.loc["0", "sequential"] == 2.0 and table.loc["0", "ocp"] == 1.5
    assert table.loc["1", "sequential"] == 7.0 and table.loc["1", "ocp"] == 6.0
    assert table.loc["0", "ocp <= sequential"] == "1 of 2"
    assert table.loc["1", "ocp <= sequential"] == "1 of 1"  # m2 has no OCP tracking
    assert table.loc["1", "ocp converged"] == "1 of 2"
    assert table.loc["0", "ocp wall s median"] == 6.0 and table.loc["1", "ocp wall s max"] == 20
    assert table.loc["0", "ocp iterations max"] == 50
    sequential_only = _stats()[lambda t: t.method == "sequential"]
    tracking = _tracking()[lambda t: t.method == "sequential"]
    assert list(level_table(tracking, sequential_only).columns) == ["stiffness", "sequential"]
