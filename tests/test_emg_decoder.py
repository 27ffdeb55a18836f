"""PCA and the EMG -> CME regression (problems/emg_decoder.py, solvers/emg_regression.py)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import lsq_linear

from problems.emg_decoder import EMGDecoderProblem, fit_pca
from solvers.emg_regression import solve_regression


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.5, 0.999))
def test_pca_keeps_the_fewest_components_reaching_the_variance(seed, variance):
    rng = np.random.default_rng(seed)
    x = (
        rng.standard_normal((200, 12))
        @ np.diag(np.geomspace(5, 0.1, 12))
        @ rng.standard_normal((12, 12))
    )
    basis = fit_pca(x, variance)
    centered = x - x.mean(0)
    total = np.sum(centered**2)
    kept = np.sum((centered @ basis.components) ** 2) / total
    assert kept >= variance - 1e-9
    assert basis.explained.sum() == pytest.approx(kept)
    if basis.n_components > 1:  # one fewer would not do
        assert np.sum((centered @ basis.components[:, :-1]) ** 2) / total < variance
    assert np.allclose(basis.components.T @ basis.components, np.eye(basis.n_components))


def test_pca_with_every_component_round_trips():
    x = np.random.default_rng(0).standard_normal((50, 6))
    basis = fit_pca(x, 1.0)
    assert basis.n_components == 6
    assert np.allclose(basis.reconstruct(basis.scores(x)), x)
    with pytest.raises(ValueError, match="variance"):
        fit_pca(x, 1.5)
    with pytest.raises(ValueError, match="every feature is constant"):
        fit_pca(np.ones((5, 3)), 0.99)


def _linear_data(seed=1):
    """EMG and CMEs that share a 5-dimensional latent drive: CME = latent map of EMG."""
    rng = np.random.default_rng(seed)
    z = rng.standard_normal((400, 5))
    emg = z @ rng.standard_normal((5, 16)) + rng.uniform(1, 2, 16)
    cme = 0.5 + 0.03 * z @ rng.standard_normal((5, 39))
    return emg, cme


def test_regression_recovers_a_known_linear_map():
    emg, cme = _linear_data()
    problem = EMGDecoderProblem.declare(emg, cme, 0.99)
    assert problem.emg.n_components == 5 and problem.cme.n_components == 5
    decoder, result = solve_regression(problem, "lstsq")
    assert result.success and result.objective == pytest.approx(0.0, abs=1e-18)
    assert np.allclose(decoder.decode(emg), cme, atol=1e-10)
    # the folded single-matrix form gives the same CMEs
    assert np.allclose(emg @ decoder.weights.T + decoder.offset, cme, atol=1e-10)


def test_bounded_regression_respects_the_bound_and_matches_bvls():
    emg, cme = _linear_data(2)
    free = EMGDecoderProblem.declare(emg, cme, 0.99)
    R_free = solve_regression(free)[0].R
    bound = 0.5 * np.abs(R_free).max()
    problem = EMGDecoderProblem.declare(emg, cme, 0.99, bound)
    decoder, result = solve_regression(problem, "bounded")
    assert result.success and result.extra["at_bound"] > 0
    assert np.max(np.abs(decoder.R)) <= bound + 1e-7
    rows = [
        lsq_linear(problem.emg_scores, problem.cme_scores[:, i], (-bound, bound), method="bvls").x
        for i in range(problem.cme.n_components)
    ]
    reference = np.array(rows)
    assert result.objective == pytest.approx(problem.objective(reference), rel=1e-5)
    assert np.allclose(decoder.R, reference, atol=1e-4)
    loose = EMGDecoderProblem.declare(emg, cme, 0.99, 10 * np.abs(R_free).max())
    assert np.allclose(solve_regression(loose, "bounded")[0].R, R_free, atol=1e-6)


def test_decoder_bad_input():
    emg, cme = _linear_data()
    with pytest.raises(ValueError, match="emg: 400 frames but cme has 399"):
        EMGDecoderProblem.declare(emg, cme[:-1])
    with pytest.raises(ValueError, match="bound"):
        EMGDecoderProblem.declare(emg, cme, 0.99, -1.0)
    with pytest.raises(ValueError, match="method"):
        solve_regression(EMGDecoderProblem.declare(emg, cme), "ridge")
