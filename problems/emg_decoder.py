"""The EMG -> CME decoder, declared (docs/spec.md, section 2.10; seed eq. 3-12).

Principal components keeping ``variance`` (99%) of the processed EMG and of the CMEs,
then a regression ``scores(CME) = R scores(EMG)``, R (N_CME x N_EMG), by multiple linear
regression over the training frames. The bounded variant adds ``|R_ij| <= bound`` and is
a QP (the seed solved each row of R with an interior-point method); it is declared here
in CVXPY (``EMGDecoderProblem.bounded_qp``) and solved in ``solvers/emg_regression.py``.

The fitted decoder folds the three linear maps into one:
``u = clip(W e + b, 0, 1)``, ``W = V_cme R V_emg^T``, ``b = mean_cme - W mean_emg``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np


@dataclass(frozen=True)
class PCABasis:
    """Centered PCA: ``scores = (x - mean) @ components``; components (n_features, k) are
    orthonormal; ``explained`` is the fraction of total variance each keeps."""

    mean: np.ndarray
    components: np.ndarray
    explained: np.ndarray

    @property
    def n_components(self) -> int:
        return self.components.shape[1]

    def scores(self, x: np.ndarray) -> np.ndarray:
        return (x - self.mean) @ self.components

    def reconstruct(self, scores: np.ndarray) -> np.ndarray:
        return self.mean + scores @ self.components.T


def fit_pca(x: np.ndarray, variance: float = 0.99, field_name: str = "data") -> PCABasis:
    """The fewest principal components of ``x`` (samples, features) whose explained variance
    reaches ``variance`` (SVD of the centered data)."""
    if not 0.0 < variance <= 1.0:
        raise ValueError(f"variance: {variance}; allowed: a fraction in (0, 1]")
    if x.ndim != 2 or x.shape[0] < 2 or not np.all(np.isfinite(x)):
        raise ValueError(f"{field_name}: need a finite (samples, features) array, 2+ samples")
    mean = x.mean(axis=0)
    _, sv, vt = np.linalg.svd(x - mean, full_matrices=False)
    power = sv**2
    total = power.sum()
    if total == 0:
        raise ValueError(f"{field_name}: every feature is constant, no variance to explain")
    ratio = power / total
    k = int(np.searchsorted(np.cumsum(ratio), variance - 1e-12) + 1)
    k = min(k, len(ratio))
    return PCABasis(mean, vt[:k].T.copy(), ratio[:k])


@dataclass(frozen=True)
class EMGDecoder:
    """EMG (n_channels) -> CMEs (n_muscles) through the PCA scores and R."""

    emg: PCABasis
    cme: PCABasis
    R: np.ndarray  # (N_CME, N_EMG)

    @property
    def weights(self) -> np.ndarray:
        """W = V_cme R V_emg^T, (n_muscles, n_channels)."""
        return self.cme.components @ self.R @ self.emg.components.T

    @property
    def offset(self) -> np.ndarray:
        return self.cme.mean - self.weights @ self.emg.mean

    def decode(self, emg: np.ndarray) -> np.ndarray:
        """CMEs (T, n_muscles) for processed EMG (T, n_channels), clipped to [0, 1]."""
        scores = self.emg.scores(emg) @ self.R.T
        return np.clip(self.cme.reconstruct(scores), 0.0, 1.0)


@dataclass(frozen=True)
class EMGDecoderProblem:
    """Fit R: minimise ||S_emg R^T - S_cme||_F^2 over the training frames, optionally with
    ``|R_ij| <= bound``."""

    emg: PCABasis
    cme: PCABasis
    emg_scores: np.ndarray  # (T, N_EMG)
    cme_scores: np.ndarray  # (T, N_CME)
    bound: float | None = None

    @classmethod
    def declare(
        cls,
        emg: np.ndarray,
        cme: np.ndarray,
        variance: float = 0.99,
        bound: float | None = None,
    ) -> EMGDecoderProblem:
        """PCA of both (frames, channels) and (frames, muscles) arrays, row-aligned."""
        if emg.shape[0] != cme.shape[0]:
            raise ValueError(
                f"emg: {emg.shape[0]} frames but cme has {cme.shape[0]}; they must align"
            )
        if bound is not None and not bound > 0:
            raise ValueError(f"bound: {bound}; allowed: a positive number or None")
        emg_basis = fit_pca(emg, variance, "emg")
        cme_basis = fit_pca(cme, variance, "cme")
        return cls(emg_basis, cme_basis, emg_basis.scores(emg), cme_basis.scores(cme), bound)

    def objective(self, R: np.ndarray) -> float:
        return float(np.sum((self.emg_scores @ R.T - self.cme_scores) ** 2))

    def gram(self) -> tuple[np.ndarray, np.ndarray]:
        """G = S_emg^T S_emg (N_EMG x N_EMG), H = S_emg^T S_cme (N_EMG x N_CME)."""
        return self.emg_scores.T @ self.emg_scores, self.emg_scores.T @ self.cme_scores

    def bounded_qp(self) -> tuple[cp.Problem, cp.Variable]:
        """The bounded regression as a QP over R in compressed form: with G = L L^T,
        ||S R^T - C||^2 = ||L^T R^T - L^{-1} H||^2 + const; returns (problem, R)."""
        if self.bound is None:
            raise ValueError("bound: the bounded QP needs a bound")
        g, h = self.gram()
        chol = np.linalg.cholesky(g)
        target = np.linalg.solve(chol, h)
        constant = float(np.sum(self.cme_scores**2) - np.sum(target**2))
        r = cp.Variable((self.cme.n_components, self.emg.n_components), name="R")
        objective = cp.sum_squares(chol.T @ r.T - target) + constant
        return cp.Problem(cp.Minimize(objective), [cp.abs(r) <= self.bound]), r

    def decoder(self, R: np.ndarray) -> EMGDecoder:
        return EMGDecoder(self.emg, self.cme, np.asarray(R, dtype=float))
