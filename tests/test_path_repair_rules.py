"""The repair's rules without OpenSim (ocp/opensim/path_repair.py): the continuous region
a repair must keep, the moment-arm change measured on it, the candidates tried on each
kind of wrap object, and the tolerances' bounds. Pure numpy, under a second."""

from __future__ import annotations

import numpy as np
import pytest

from ocp.errors import InputError
from ocp.opensim.path_repair import (
    RepairTolerances,
    candidate_edits,
    continuous_region,
    moment_arm_change,
)
from ocp.path_discontinuities import ScanSettings, find_discontinuities, function_probe, scan_plan

RANGE = np.array([[0.0, 1.0]])


def scan_of(length):
    lines = scan_plan(["a"], RANGE, np.zeros(1), ScanSettings())
    return find_discontinuities(function_probe(length, ["a"]), lines)


def smooth(q):
    return 0.2 + 0.02 * q[:, 0] + 0.01 * q[:, 0] ** 2


def test_the_continuous_region_is_the_longest_piece_between_big_jumps():
    """An island of +50 mm over a in (0.2, 0.35): the region is the longer piece after it,
    one interval kept clear of each jump; a 0.2 mm jump (below the 1 mm branch jump)
    splits nothing and only its own neighbourhood is left out."""
    found, scan = scan_of(lambda q: smooth(q) + 0.05 * ((q[:, 0] > 0.2) & (q[:, 0] < 0.35)))
    x = scan.lines.grids[0]
    (mask,) = continuous_region(scan, found, branch_jump=1e-3)
    middle = 0.5 * (x[:-1] + x[1:])
    assert not mask[middle < 0.36].any() and mask[middle > 0.39].all()
    found, scan = scan_of(lambda q: smooth(q) + 2e-4 * (q[:, 0] > 0.5))
    (mask,) = continuous_region(scan, found, branch_jump=1e-3)
    assert (~mask).sum() == 3 and not mask[np.searchsorted(x, 0.5) - 1]


def test_the_moment_arm_change_is_a_fraction_of_the_max_on_the_region():
    found, original = scan_of(smooth)
    masks = continuous_region(original, found, branch_jump=1e-3)
    assert moment_arm_change(original, original, masks, np.array([0.04])) == 0.0
    _, changed = scan_of(lambda q: smooth(q) + 0.001 * q[:, 0])  # dL/da + 1 mm
    change = moment_arm_change(original, changed, masks, np.array([0.04]))
    assert change == pytest.approx(0.001 / 0.04)


def test_candidates_per_wrap_object_kind():
    wrap = {"path_wrap": "pw", "wrap_object": "w", "method": "hybrid", "range": [-1, -1]}
    cylinder = {"class": "WrapCylinder", "radius": 0.01, "length": 0.04, "quadrant": "-x"}
    edits = candidate_edits("m", wrap, {**cylinder, "active": True}, points=3)
    by = {}
    for e in edits:
        by.setdefault(e.property, []).append(e.after)
    assert by["quadrant"] == ["all", "+x", "+y", "-y"]
    assert len(by["radius"]) == 15 and min(by["radius"]) == pytest.approx(0.005)
    assert by["length"] == [0.02, 0.08] and by["method"] == ["midpoint", "axial"]
    assert by["range"] == [[1, 2], [2, 3]] and by["active"] == [False]
    torus = {"class": "WrapTorus", "inner_radius": 0.008, "outer_radius": 0.01}
    torus_edits = candidate_edits("m", wrap, {**torus, "quadrant": "all"}, points=2)
    inner = [e.after for e in torus_edits if e.property == "inner_radius"]
    assert inner and max(inner) < 0.01  # never at or above the outer radius
    ellipsoid = {"class": "WrapEllipsoid", "dimensions": [0.02, 0.01, 0.01], "quadrant": "x"}
    quadrants = [
        e.after for e in candidate_edits("m", wrap, ellipsoid, 2) if e.property == "quadrant"
    ]
    assert "+x" not in quadrants and {"-z", "+z", "all"} <= set(quadrants)


@pytest.mark.parametrize(("field", "value"), [("length", 0.0), ("moment_arm", 1.0), ("confirm", 0)])
def test_bad_tolerances_are_input_errors(field, value):
    with pytest.raises(InputError):
        RepairTolerances(**{field: value})
