"""The line-scan detector of muscle-path discontinuities (ocp/path_discontinuities.py) on
length functions with known jumps and kinks: every one is found where it is, with its
size, and a smooth length gives nothing (hypothesis, over random smooth functions,
positions and sizes). Pure numpy: no model, a few seconds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ocp.path_discontinuities import (
    DISCONTINUITY_COLUMNS,
    ScanSettings,
    discontinuity_table,
    find_discontinuities,
    function_probe,
    line_candidates,
    scan_plan,
)

RANGE = np.array([[-1.0, 1.2], [0.0, 1.5]])
NEUTRAL = np.array([0.0, 0.0])


def smooth(coefficients: tuple[float, ...]):
    """A smooth length (m) of two DOFs: a quadratic plus a sine, of moment arms up to a
    few cm per rad, the size of a muscle's."""
    a1, a2, b11, b12, b22, c, w = coefficients

    def length(q: np.ndarray) -> np.ndarray:
        x, y = q[:, 0], q[:, 1]
        return 0.3 + a1 * x + a2 * y + b11 * x**2 + b12 * x * y + b22 * y**2 + c * np.sin(w * x)

    return length


coefficient = st.floats(-0.03, 0.03)
smooth_coefficients = st.tuples(
    coefficient, coefficient, coefficient, coefficient, coefficient, coefficient, st.floats(0.5, 4)
)


def run(length, step_deg: float = 1.0):
    config = ScanSettings(step=math.radians(step_deg))
    lines = scan_plan(["a", "b"], RANGE, NEUTRAL, config)
    found, scan = find_discontinuities(function_probe(length, ["a", "b"]), lines, config)
    return found, scan, lines


@settings(max_examples=25, deadline=None)
@given(smooth_coefficients)
def test_a_smooth_length_has_no_discontinuity(coefficients):
    found, _, _ = run(smooth(coefficients))
    assert found == []


@settings(max_examples=25, deadline=None)
@given(
    smooth_coefficients,
    st.floats(-0.8, 1.0),
    st.floats(2e-5, 0.2) | st.floats(-0.2, -2e-5),
)
def test_a_jump_is_found_where_it_is_with_its_size(coefficients, at, size):
    """L jumps by ``size`` across a = at - 0.1 b: every line that crosses that plane (all
    the lines along a, the lines along b at a in (at - 0.15, at)) is found to cross it
    once, there to 1e-7 rad, with the jump to 1e-9 m."""
    base = smooth(coefficients)

    def length(q):
        return base(q) + size * (q[:, 0] > at - 0.1 * q[:, 1])

    found, _, lines = run(length)
    must, may = set(), set()  # lines crossing it inside their range; near an end
    margin = 2 * math.radians(1.0)
    for k in range(len(lines)):
        a, b = lines.base[k]
        # a's range holds a = at - 0.1 b for every b; b's holds it at a in (at - 0.15, at)
        where = at - 0.1 * b if lines.dof[k] == 0 else (at - a) / 0.1
        lo, hi = RANGE[lines.dof[k]]
        if lo + margin < where < hi - margin:
            must.add(k)
        elif lo - margin < where < hi + margin:
            may.add(k)
    lines_found = [d.line for d in found]
    assert len(lines_found) == len(set(lines_found))  # once per line
    assert must <= set(lines_found) <= must | may
    for d in found:
        assert d.kind == "length_jump"
        assert d.posture["a"] + 0.1 * d.posture["b"] == pytest.approx(at, abs=1e-7)
        assert d.jump == pytest.approx(size, abs=1e-9)


@settings(max_examples=25, deadline=None)
@given(smooth_coefficients, st.floats(0.05, 1.4), st.floats(0.003, 0.05), st.booleans())
def test_a_moment_arm_step_is_found_with_its_size(coefficients, at, step, negative):
    """dL/db steps by ``step`` at b = at (a kink, no jump): found on every line along b,
    as a moment-arm step of that size (one-sided differences: to 1e-5 m)."""
    base = smooth(coefficients)
    step = -step if negative else step

    def length(q):
        return base(q) + step * np.maximum(0.0, q[:, 1] - at)

    found, _, lines = run(length)
    along_b = sorted(k for k in range(len(lines)) if lines.dof[k] == 1)
    assert sorted(d.line for d in found) == along_b
    for d in found:
        assert d.kind == "moment_arm_step" and d.dof == "b"
        assert d.q == pytest.approx(at, abs=1e-6)
        assert d.moment_arm_step == pytest.approx(step, abs=1e-5)
        assert abs(d.jump) < 1e-8


def test_a_step_below_the_tolerance_is_not_a_discontinuity():
    """A kink of 1% of the max moment arm (the tolerance is 2%) and a jump of 5 um (the
    tolerance is 10 um) are not reported; twice as big they are."""
    base = smooth((0.02, 0.01, 0.0, 0.0, 0.0, 0.0, 1.0))  # max |dL/da| = 0.02

    def small(q):
        return base(q) + 2e-4 * np.maximum(0.0, q[:, 0] - 0.3) + 5e-6 * (q[:, 1] > 0.7)

    def big(q):
        return base(q) + 8e-4 * np.maximum(0.0, q[:, 0] - 0.3) + 2e-5 * (q[:, 1] > 0.7)

    assert run(small)[0] == []
    kinds = {(d.dof, d.kind) for d in run(big)[0]}
    assert kinds == {("a", "moment_arm_step"), ("b", "length_jump")}


def test_two_jumps_closer_than_two_samples_are_both_found():
    """An island of wrong length around one sample, narrower than the spacing (AAH's ED3
    has wider ones): both of its ends are found."""
    base = smooth((0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0))
    x = scan_plan(["a", "b"], RANGE, NEUTRAL).grids[0]
    k = int(np.searchsorted(x, 0.3))
    lo, hi = x[k] - 0.3 * (x[1] - x[0]), x[k] + 0.4 * (x[1] - x[0])

    def island(q):
        return base(q) + 0.1 * ((q[:, 0] > lo) & (q[:, 0] < hi))

    found = [d for d in run(island)[0] if d.line == 0]
    assert [d.q for d in found] == [pytest.approx(lo, abs=1e-7), pytest.approx(hi, abs=1e-7)]
    assert [d.jump for d in found] == [pytest.approx(0.1), pytest.approx(-0.1)]


def test_line_candidates_flag_a_spike_and_a_kink_but_not_curvature():
    x = np.linspace(0, 1, 101)
    curved = 0.05 * x**2
    assert len(line_candidates(x, curved, 1e-4)) == 0
    jumped = curved + 1e-3 * (x > 0.505)
    assert set(line_candidates(x, jumped, 1e-4)) >= {49, 50}
    kinked = curved + 0.01 * np.maximum(0, x - 0.505)
    assert 49 in set(line_candidates(x, kinked, 1e-4)) or 50 in set(
        line_candidates(x, kinked, 1e-4)
    )


def test_the_scan_plan_covers_every_dof_from_a_grid_of_base_postures():
    config = ScanSettings()
    lines = scan_plan(["a", "b", "c"], np.array([[-1, 1.2], [0, 2], [-0.5, 0.5]]), np.zeros(3))
    for j in range(3):
        # the 3 x 3 grid of the other two, and the neutral posture where it is not on it
        # (a's levels are -1, 0.1, 1.2)
        assert (lines.dof == j).sum() == (9 if j == 0 else 10)
        grid = lines.grids[j]
        assert grid[1] - grid[0] <= config.step + 1e-12 and len(grid) >= config.min_points
    wide = scan_plan([f"d{k}" for k in range(6)], np.tile([-1.0, 1.0], (6, 1)), np.zeros(6))
    assert (wide.dof == 0).sum() == 65  # 3^5 = 243 > 81: 64 Sobol points and neutral


def test_the_table_has_its_columns_in_mm():
    base = smooth((0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0))
    found, _, _ = run(lambda q: base(q) + 0.002 * (q[:, 0] > 0.2))
    table = discontinuity_table({"m": found})
    assert list(table.columns) == list(DISCONTINUITY_COLUMNS)
    assert np.allclose(table.jump_mm, 2.0) and (table.muscle == "m").all()
    assert table.posture.str.startswith("a=0.2").all()


@pytest.mark.parametrize(
    ("field", "value"),
    [("step", 0.0), ("jump_tolerance", -1.0), ("moment_arm_tolerance", 1.5), ("bisections", 0)],
)
def test_bad_settings_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        ScanSettings(**{field: value})
