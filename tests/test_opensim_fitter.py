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


def test_target_measurements_are_the_worst_muscle_ratios():
    import pandas as pd

    from experiments.kinds.opensim_fitter.report import target_measurements

    table = pd.DataFrame(
        {
            "muscle": ["a", "a", "b", "b"],
            "method": ["exact 7/6", "PolynomialPathFitter order 6 (x y)"] * 2,
            "terms": ["20", "84", "30/40", "56"],
            "rmse_length_test_pct": [0.05, 0.1, 0.3, 0.2],
            "rmse_moment_arm_worst_dof_test_pct": [1.0, 2.0, 1.0, 4.0],
            "fit_seconds": [1.0, 100.0, 1.0, 300.0],
        }
    )
    got = {m.target: m.measured for m in target_measurements(table, "exact 7/6")}
    assert got == pytest.approx(
        {
            "length_vs_opensim6": 1.5,
            "moment_arm_vs_opensim6": 0.5,
            "terms_vs_opensim6": 30 / 56,
            "fit_speedup_vs_opensim6": 200.0,
        }
    )
    assert target_measurements(table, "unconstrained 5/4") == []


@pytest.mark.slow
def test_the_opensim_fitter_kind_runs_on_a_small_grid(tmp_path, tiny):  # noqa: F811
    import pandas as pd

    from experiments.cli import main

    path = tmp_path / "oft.yaml"
    path.write_text(
        "name: oft\nkind: opensim_fitter\n"
        "muscles: {RA_EIP: [ra_mcp2_e_f, ra_pip2_e_f, ra_dip2_e_f]}\n"
        "grid_points: 3\nopensim_orders: [2]\n"
        "ours: [{mode: exact, max_power_length: 2, max_power_moment_arm: 1}]\n"
    )
    assert main(["run", str(path), "--out", str(tmp_path / "r"), "--quiet"]) == 0
    table = pd.read_parquet(tmp_path / "r" / "oft" / "comparison.parquet")
    assert list(table.fitter) == ["ours", "opensim"]
    assert table.terms.iloc[1] == str(comb(3 + 2, 3)) and (table.n_fit == 27).all()
    assert (table.rmse_length_test_pct > 0).all() and (table.evaluation_us > 0).all()
