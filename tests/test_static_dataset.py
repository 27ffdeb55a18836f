"""The posture dataset (problems/static_dataset.py): levels, indexing, subsets, bad input."""

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ocp.dynamics import inverse_dynamics
from problems.static_dataset import (
    PostureGrid,
    chunk_bounds,
    level_label,
    parse_stiffness_level,
    static_inverse_dynamics,
)


def test_levels_span_90_percent_of_rom(model):
    grid = PostureGrid.from_model(model)
    c = model.controlled_index
    lo, hi = model.dof_range[c, 0], model.dof_range[c, 1]
    frac = (grid.levels - lo[:, None]) / (hi - lo)[:, None]
    np.testing.assert_allclose(frac, np.tile([0.05, 0.275, 0.5, 0.725, 0.95], (8, 1)))
    assert grid.n_postures == 5**8 == 390_625


def test_index_digits_and_postures(model):
    grid = PostureGrid.from_model(model)
    digits = grid.level_index(np.array([0, 1, 5, 5**7, grid.n_postures - 1]))
    assert digits[0].tolist() == [0] * 8
    assert digits[1].tolist() == [0] * 7 + [1]  # last cDOF is the least significant digit
    assert digits[2].tolist() == [0] * 6 + [1, 0]
    assert digits[3].tolist() == [1] + [0] * 7  # first cDOF is the most significant
    assert digits[4].tolist() == [4] * 8
    q = grid.postures(np.array([12345]))
    others = np.setdiff1d(np.arange(model.n_dofs), model.controlled_index)
    np.testing.assert_array_equal(q[0, others], model.neutral_posture[others])
    d = grid.level_index(np.array([12345]))[0]
    np.testing.assert_array_equal(q[0, model.controlled_index], grid.levels[np.arange(8), d])
    model.check_posture(grid.postures(np.arange(0, grid.n_postures, 997)))


def test_subset_is_reproducible_and_sorted(model):
    grid = PostureGrid.from_model(model)
    a, b = grid.subset(500, seed=3), grid.subset(500, seed=3)
    np.testing.assert_array_equal(a, b)
    assert np.all(np.diff(a) > 0) and a.size == 500
    assert not np.array_equal(a, grid.subset(500, seed=4))
    assert grid.subset(None, seed=0).size == grid.n_postures


def test_chunks_cover_everything_once():
    bounds = chunk_bounds(10, 4)
    assert bounds == [(0, 4), (4, 8), (8, 10)]
    with pytest.raises(ValueError, match="chunk_size"):
        chunk_bounds(10, 0)


@pytest.mark.parametrize(
    ("levels", "match"),
    [
        ({"wrist_bogus": [0, 0, 0, 0, 0]}, "unknown DOF 'wrist_bogus'"),
        ({"flexion_r": [0, 0, 0, 0, 5.0]}, "levels.flexion_r: .* outside the range"),
        ({"flexion_r": [0, 0, np.nan, 0, 0]}, "levels.flexion_r: contains NaN"),
        ({"flexion_r": [0, 0, 0]}, "levels.flexion_r: expected 5 values"),
    ],
)
def test_bad_levels(model, levels, match):
    with pytest.raises(ValueError, match=match):
        PostureGrid.from_model(model, levels=levels)


def test_index_out_of_range(model):
    grid = PostureGrid.from_model(model)
    with pytest.raises(ValueError, match="index"):
        grid.postures(np.array([grid.n_postures]))


def test_stiffness_levels():
    assert parse_stiffness_level("any") is None
    assert parse_stiffness_level("1.5") == 1.5 and parse_stiffness_level(2) == 2.0
    assert [level_label(v) for v in (None, 0.0, 0.5, 2.0)] == ["any", "0", "0.5", "2"]
    for bad in (-1, "nan", float("nan"), "stiff", float("inf")):
        with pytest.raises(ValueError, match="stiffness_levels"):
            parse_stiffness_level(bad)


@settings(max_examples=200, deadline=None)
@given(st.integers(min_value=1, max_value=5**8 - 1))
def test_neighbour_is_one_level_down_in_one_cdof(index):
    grid = PostureGrid(
        tuple(f"d{k}" for k in range(8)), np.arange(8), np.zeros((8, 5)), np.zeros(8)
    )
    nb = grid.neighbour(np.array([index]))
    assert 0 <= nb[0] < index
    diff = grid.level_index(np.array([index]))[0] - grid.level_index(nb)[0]
    assert sorted(diff.tolist()) == [0] * 7 + [1]  # one cDOF, one level lower
    assert grid.neighbour(np.array([0]))[0] == -1


def test_warm_chain_does_not_depend_on_the_chunking(model):
    grid = PostureGrid.from_model(model)
    indices = np.arange(3000, 3400)
    chunk = indices[137:151]
    postures, source = grid.warm_chain(chunk, indices)
    assert set(chunk) <= set(postures) and set(postures) <= set(indices)
    assert np.all(np.diff(postures) > 0) and np.all(source < np.arange(len(postures)))
    nb = grid.neighbour(postures)
    for s, n in zip(source, nb, strict=True):
        assert (s == -1 and n not in indices) or postures[s] == n
    # the same posture gets the same chain of warm starts from any chunk that holds it
    whole, src_whole = grid.warm_chain(indices, indices)
    for p, s in zip(postures, source, strict=True):
        k = np.searchsorted(whole, p)
        assert (s == -1) == (src_whole[k] == -1)
        if s >= 0:
            assert postures[s] == whole[src_whole[k]]


def test_static_inverse_dynamics_equals_mj_inverse(model):
    grid = PostureGrid.from_model(model)
    q = grid.postures(grid.subset(300, seed=2))
    j = model.controlled_index[0]
    q[:5, j] = model.dof_range[j, 1] + 0.05  # beyond the limit: the constraint path
    zero = np.zeros_like(q)
    ref = inverse_dynamics(model, q, zero, zero)
    np.testing.assert_allclose(static_inverse_dynamics(model, q), ref, rtol=0, atol=1e-12)
    d = mujoco.MjData(model.mj_model)  # the limit force is there, so the shortcut is not used
    d.qpos[:] = q[0]
    mujoco.mj_fwdPosition(model.mj_model, d)
    assert d.nefc > 0
