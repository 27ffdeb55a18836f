"""Solve the EMG decoder regression (``problems/emg_decoder.py``; docs/spec.md, section 2.10;
seed eq. 3-12): unbounded multiple linear regression by least squares, or the bounded QP
with Clarabel/OSQP via CVXPY.

``fit_decoder`` declares and solves the decoder from processed EMG and CMEs of training
(movement, repetition) pairs with the ``RegressionSettings`` (PCA variance, method, bound,
solver); ``regression_variants`` compares the least-squares and the bounded fit on the same
training pairs by their fit statistics and their reconstruction error on held-out pairs.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Mapping, Sequence
from typing import Literal

import cvxpy as cp
import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, Field

from ocp.emg.decoding import RECRUITED, error_pct_peak
from problems.emg_decoder import EMGDecoder, EMGDecoderProblem
from solvers.qp import QP_SOLVERS, check_qp_solver
from solvers.result import SolveResult

__all__ = ["RegressionSettings", "fit_decoder", "regression_variants", "solve_regression"]

RegressionMethod = Literal["lstsq", "bounded"]
Pair = tuple[str, int]


class RegressionSettings(BaseModel):
    """PCA and the regression R (seed eq. 3-12): the ``regression`` block of
    ``emg_control.yaml``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    variance: float = Field(
        0.99, gt=0.0, le=1.0, description="PCA variance kept, a fraction in (0, 1]"
    )
    method: RegressionMethod = "lstsq"
    bound: float = Field(
        1.0, gt=0.0, le=1e6, description="|R_ij| <= bound for the bounded variant; (0, 1e6]"
    )
    solver: Literal["clarabel", "osqp"] = "clarabel"


def fit_decoder(
    emg: Mapping[Pair, np.ndarray],
    excitation: Mapping[str, np.ndarray],
    pairs: Sequence[Pair],
    settings: RegressionSettings,
) -> tuple[EMGDecoderProblem, EMGDecoder, SolveResult]:
    """PCA + regression on the training pairs (seed eq. 3-12).

    The frames of all pairs are stacked: processed EMG against the movement's CMEs, frame
    by frame, then declared (``EMGDecoderProblem.declare``) and solved
    (``solve_regression``).

    Parameters
    ----------
    emg : mapping of (str, int) to numpy.ndarray
        Processed EMG (n_frames, n_channels) per (movement, repetition).
    excitation : mapping of str to numpy.ndarray
        CMEs (n_frames, n_muscles) per movement, at the same frames.
    pairs : sequence of (str, int)
        The training (movement, repetition) pairs.
    settings : RegressionSettings
        PCA variance, method, bound and solver.

    Returns
    -------
    (EMGDecoderProblem, EMGDecoder, SolveResult)
        The declared problem, the fitted decoder and the solve's result.

    Raises
    ------
    ValueError
        No pair is given, or the data cannot be fitted (``EMGDecoderProblem.declare``).
    """
    if not pairs:
        raise ValueError("pairs: no training (movement, repetition) pair is given")
    stacked_emg = np.vstack([emg[p] for p in pairs])
    cme = np.vstack([excitation[p[0]] for p in pairs])
    problem = EMGDecoderProblem.declare(stacked_emg, cme, settings.variance, settings.bound)
    decoder, result = solve_regression(problem, settings.method, settings.solver)
    return problem, decoder, result


def regression_variants(
    emg: Mapping[Pair, np.ndarray],
    excitation: Mapping[str, np.ndarray],
    train: Sequence[Pair],
    held: Sequence[Pair],
    peak: np.ndarray,
    settings: RegressionSettings,
) -> pd.DataFrame:
    """Least squares against the bounded QP: fit statistics and held-out reconstruction.

    Parameters
    ----------
    emg, excitation : mapping
        As for ``fit_decoder``.
    train, held : sequence of (str, int)
        Training and held-out (movement, repetition) pairs.
    peak : numpy.ndarray
        Each muscle's peak CME over the movement set (n_muscles,).
    settings : RegressionSettings
        Variance, bound and solver; ``method`` is set to each variant in turn.

    Returns
    -------
    pandas.DataFrame
        One row per method (``lstsq``, ``bounded``): method, bound (NaN for lstsq), the
        ``SolveResult.summary()`` columns, at_bound (entries of R at the bound), and the mean
        and SD over held-out pairs and recruited muscles of ``error_pct_peak``
        (test_reconstruction_mean_pct, test_reconstruction_sd_pct; NaN without held-out
        pairs).
    """
    rows = []
    for method in ("lstsq", "bounded"):
        variant = settings.model_copy(update={"method": method})
        _, decoder, result = fit_decoder(emg, excitation, train, variant)
        errors = []
        for p in held:
            e = error_pct_peak(decoder.decode(emg[p]), excitation[p[0]], peak)
            errors.append(e[peak >= RECRUITED])
        errors = np.concatenate(errors) if errors else np.array([np.nan])
        rows.append(
            {
                "method": method,
                "bound": settings.bound if method == "bounded" else np.nan,
                **result.summary(),
                "at_bound": result.extra.get("at_bound", 0),
                "test_reconstruction_mean_pct": float(np.mean(errors)),
                "test_reconstruction_sd_pct": float(np.std(errors)),
            }
        )
    return pd.DataFrame(rows)


def solve_regression(
    problem: EMGDecoderProblem, method: RegressionMethod = "lstsq", solver: str = "clarabel"
) -> tuple[EMGDecoder, SolveResult]:
    """R for ``problem``: least squares, or the bounded QP.

    Parameters
    ----------
    problem : EMGDecoderProblem
        The declared regression ``min ||S_emg R^T - S_cme||_F^2``.
    method : {"lstsq", "bounded"}
        ``lstsq`` ignores the bound; ``bounded`` adds ``|R_ij| <= bound``.
    solver : {"clarabel", "osqp"}
        QP backend of the bounded variant.

    Returns
    -------
    (EMGDecoder, SolveResult)
        Never raises on a failed solve: the decoder of a failed bounded solve holds NaN and
        the result says so.

    Raises
    ------
    ValueError
        An unknown method or solver.
    """
    if method == "lstsq":
        return _lstsq(problem)
    if method == "bounded":
        return _bounded(problem, check_qp_solver(solver))
    raise ValueError(f"method: {method!r}; allowed: lstsq, bounded")


def _lstsq(problem: EMGDecoderProblem) -> tuple[EMGDecoder, SolveResult]:
    t0 = time.perf_counter()
    solution, _, rank, _ = np.linalg.lstsq(problem.emg_scores, problem.cme_scores, rcond=None)
    R = solution.T
    seconds = time.perf_counter() - t0
    full = rank == problem.emg.n_components
    result = SolveResult(
        x=R.ravel(),
        status="optimal" if full else f"rank_deficient ({rank})",
        success=bool(full),
        solver="numpy.lstsq",
        objective=problem.objective(R),
        primal_residual=0.0,
        iterations=0,
        solve_seconds=seconds,
    )
    return problem.decoder(R), result


def _bounded(problem: EMGDecoderProblem, solver: str) -> tuple[EMGDecoder, SolveResult]:
    t0 = time.perf_counter()
    qp, r = problem.bounded_qp()
    setup = time.perf_counter() - t0
    message = ""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            qp.solve(solver=QP_SOLVERS[solver])
        status = qp.status
    except cp.error.SolverError as exc:
        status, message = "solver_error", str(exc).splitlines()[0]
    wall = time.perf_counter() - t0 - setup
    R = np.full(r.shape, np.nan) if r.value is None else np.asarray(r.value, dtype=float)
    stats = qp.solver_stats
    finite = bool(np.all(np.isfinite(R)))
    result = SolveResult(
        x=R.ravel(),
        status=str(status),
        success=status == cp.OPTIMAL and finite,
        solver=solver,
        objective=problem.objective(R) if finite else float("nan"),
        primal_residual=float(max(0.0, np.max(np.abs(R)) - problem.bound)) if finite else np.nan,
        iterations=int(stats.num_iters) if stats and stats.num_iters is not None else -1,
        solve_seconds=float(stats.solve_time) if stats and stats.solve_time else wall,
        setup_seconds=setup,
        message=message,
        extra={"at_bound": int(np.sum(np.abs(R) >= problem.bound * (1 - 1e-6)))} if finite else {},
    )
    return problem.decoder(R), result
