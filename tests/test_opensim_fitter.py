"""OpenSim's PolynomialPathFitter run in the worker (``opensim_path_fitter``) on the tiny
planar model: its fit trains on our postures, has the dense term count of its order, and
matches plane geometry (length and dL/dq) at test postures."""

import itertools
from math import comb

import numpy as np
import pytest
from test_opensim import planar_lengths, tiny  # noqa: F401 (the fixture)

from ocp.opensim import opensim_path_fitter


def _grid(lo, hi, n):
    axes = [np.linspace(a, b, n) for a, b in zip(lo, hi, strict=True)]
    mids = [(x[1:] + x[:-1]) / 2 for x in axes]
    return np.array(list(itertools.product(*axes))), np.array(list(itertools.product(*mids)))


@pytest.mark.slow
def test_opensim_fitter_on_the_tiny_model_matches_plane_geometry(tiny):  # noqa: F811
    train, test = _grid([-1.0, 0.0], [1.2, 1.5], 7)
    res = opensim_path_fitter(tiny, "m1", ["q1", "q2"], {}, train, test, 5)
    assert res["coordinates"] == ["q1", "q2"] and res["terms"] == comb(2 + 5, 2)
    exact = planar_lengths(test)[:, 0]
    length_range = np.ptp(planar_lengths(train)[:, 0])
    assert np.abs(res["lengths"] - exact).max() < 2e-3 * length_range
    h = 1e-6
    for j in range(2):
        up, down = test.copy(), test.copy()
        up[:, j] += h
        down[:, j] -= h
        dl = (planar_lengths(up)[:, 0] - planar_lengths(down)[:, 0]) / (2 * h)
        assert np.abs(res["moment_arms"][:, j] - dl).max() < 2e-2 * np.abs(dl).max()
    # a held DOF is not an argument of the fitted function; the lengths follow its value
    train1, test1 = _grid([-1.0], [1.2], 9)
    held = opensim_path_fitter(tiny, "m1", ["q1"], {"q2": 0.7}, train1, test1, 4)
    assert held["coordinates"] == ["q1"] and held["terms"] == 5
    q = np.column_stack([test1[:, 0], np.full(len(test1), 0.7)])
    assert np.abs(held["lengths"] - planar_lengths(q)[:, 0]).max() < 2e-3 * length_range


def test_opensim_fitter_refuses_an_order_it_does_not_have():
    with pytest.raises(ValueError, match="order"):
        opensim_path_fitter("tiny.osim", "m1", ["q1"], {}, np.zeros((3, 1)), np.zeros((2, 1)), 10)
