"""The stiffness-coactivation correlation of the movement report (seed Fig. 3-6B/3-7B)."""

import numpy as np
import pandas as pd

from experiments.movement_cmes_report import _stiffness_correlation


def test_correlation_is_pearson_per_method_and_dof():
    rng = np.random.default_rng(0)
    omega = rng.uniform(0, 1, 50)
    cases = [("a", "x", 2 * omega + 1, omega), ("a", "y", -omega, omega), ("b", "x", omega, 0.5)]
    frames = [
        pd.DataFrame({"method": m, "dof": d, "k_measured": k, "coactivation": c})
        for m, d, k, c in cases
    ]
    corr = _stiffness_correlation(pd.concat(frames, ignore_index=True)).set_index(["method", "dof"])
    assert abs(corr.loc[("a", "x"), "r"] - 1) < 1e-12
    assert abs(corr.loc[("a", "y"), "r"] + 1) < 1e-12
    assert np.isnan(corr.loc[("b", "x"), "r"])  # constant coactivation: undefined, not 0
