"""Polynomials on real MyoHand muscles (small grids): test-data RMSE against MuJoCo."""

from __future__ import annotations

import numpy as np
import pytest

from ocp.polynomials.fit import fit_muscle, normalised_errors
from ocp.polynomials.sampling import KinematicsSampler, SamplingConfig
from ocp.polynomials.sets import PolynomialSet

MUSCLES = ["PL_r", "OP_r", "LU_RB3_r"]


@pytest.fixture(scope="module")
def myohand():
    from ocp.kinematics import ExactKinematics
    from ocp.model import load_model

    model = load_model("myohand_r")
    return model, ExactKinematics(model)


@pytest.fixture(scope="module")
def datasets(myohand, tmp_path_factory):
    model, exact = myohand
    cfg = SamplingConfig(grid_points=7)
    cache = tmp_path_factory.mktemp("datasets")
    return KinematicsSampler(model, exact.evaluate, cfg, cache_dir=cache).datasets(MUSCLES)


def test_spans_of_known_muscles(datasets):
    spans = {d.muscle: d.dof_names for d in datasets}
    assert spans["OP_r"] == ["cmc_flexion_r", "cmc_abduction_r"]
    assert set(spans["PL_r"]) == {"pro_sup_r", "deviation_r", "flexion_r"}
    assert "mcp3_flexion_r" in spans["LU_RB3_r"]


@pytest.mark.parametrize("mode", ["unconstrained", "constrained", "exact"])
def test_test_rmse_is_small(datasets, mode):
    for ds in datasets:
        poly = fit_muscle(
            ds.q_fit, ds.length_fit, ds.moment_arms_fit, ds.q_min, ds.q_max, mode=mode
        )
        err = normalised_errors(poly, ds.q_test, ds.length_test, ds.moment_arms_test)
        assert err["rmse_length"] < 2e-3, (ds.muscle, err)
        assert err["rmse_moment_arm"] < 2e-2, (ds.muscle, err)


def test_whole_set_matches_mujoco_at_random_postures(myohand, datasets):
    model, exact = myohand
    polys = [
        fit_muscle(
            d.q_fit,
            d.length_fit,
            d.moment_arms_fit,
            d.q_min,
            d.q_max,
            mode="exact",
            name=d.muscle,
            dof_names=d.dof_names,
        )
        for d in datasets
    ]
    pset = PolynomialSet.from_muscles(
        polys, model.dof_names, model.dof_range[:, 0], model.dof_range[:, 1]
    )
    rng = np.random.default_rng(0)
    q = np.tile(model.neutral_posture, (50, 1))
    for d in datasets:  # vary only the spanned DOFs, the others stay neutral as in the data
        lo, hi = d.q_min, d.q_max
        q[:, d.dof_index] = lo + rng.random((50, d.d)) * (hi - lo)
    lengths, moments = pset.evaluate(q)
    exact_l, exact_m = exact.evaluate(q)
    ix = model.muscle_index(MUSCLES)
    scale = np.array([p.length_scale for p in polys])
    assert np.max(np.abs(lengths - exact_l[:, ix]) / scale) < 1e-2
    assert np.max(np.abs(moments - exact_m[:, ix])) < 1e-3  # m, against arms of ~1-2 cm
