"""Accuracy of fitted muscle polynomials against exact kinematics.

Per muscle: RMSE, Chebyshev MEE and the largest error on fitting and test postures in
normalised units (``ocp.polynomials.fit.normalised_errors``), with the postures off the
main smooth branch excluded (refitted) as a second figure; and the tensor-product cubic
spline baseline of the seed's Table 2-3. The targets against the seed's published Tables
2-2/2-3 are the ``polynomials`` experiment kind's (``experiments/kinds/polynomials/``).
"""

from __future__ import annotations

import time

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from ocp.polynomials.cache import fit_dataset
from ocp.polynomials.fit import MusclePolynomial, normalised_errors
from ocp.polynomials.sampling import MuscleDataset

__all__ = [
    "accuracy_row",
    "fit_rows",
    "main_branch_accuracy",
    "spline_baseline_row",
]


def _pct(x: float) -> float:
    """A fraction in percent."""
    return 100.0 * float(x)


def accuracy_row(ds: MuscleDataset, poly: MusclePolynomial, method: str) -> dict:
    """Accuracy of a fitted muscle on its fitting and test postures, one table row.

    Errors are in percent of the normalised units of ``normalised_errors`` (length: of
    the fitted range L_max - L_min; moment arms: of max |M_i| per DOF): RMSE on both
    sets; on the test set also the worst DOF's moment-arm RMSE, the Chebyshev MEE at 1%
    (|mean| + 10 sd) and the largest error.

    Parameters
    ----------
    ds
        The muscle's dataset (the polynomial was fitted on its fitting postures).
    poly
        The fitted polynomial.
    method
        Label of the row (the fitting mode).

    Returns
    -------
    dict
        muscle, method, n_dofs, dofs, design, sizes, terms, the errors (``*_pct``),
        AICc of length and moment arms, fit_seconds, outlier and branch counts, and
        memory_kb (8 bytes per coefficient).
    """
    fit = normalised_errors(poly, ds.q_fit, ds.length_fit, ds.moment_arms_fit)
    test = normalised_errors(poly, ds.q_test, ds.length_test, ds.moment_arms_test)
    info = poly.info
    if poly.mode == "exact":
        aicc_l = aicc_m = float(info["aicc"])
    else:
        aicc_l = float(info["aicc_length"])
        aicc_m = float(np.sum(info["aicc_moment_arm"]))
    n_l, n_m = poly.n_parameters
    return {
        "muscle": ds.muscle,
        "method": method,
        "n_dofs": ds.d,
        "dofs": " ".join(ds.dof_names),
        "design": ds.design if ds.design != "grid" else f"grid{ds.grid_points}",
        "n_fit": len(ds.q_fit),
        "n_test": len(ds.q_test),
        "terms_length": n_l,
        "terms_moment_arm": n_m,
        "rmse_length_fit_pct": _pct(fit["rmse_length"]),
        "rmse_moment_arm_fit_pct": _pct(fit["rmse_moment_arm"]),
        "rmse_length_test_pct": _pct(test["rmse_length"]),
        "rmse_moment_arm_test_pct": _pct(test["rmse_moment_arm"]),
        "rmse_moment_arm_worst_dof_test_pct": _pct(test["rmse_moment_arm_worst_dof"]),
        "mee_length_test_pct": _pct(test["mee_length"]),
        "mee_moment_arm_test_pct": _pct(test["mee_moment_arm"]),
        "max_abs_length_test_pct": _pct(test["max_abs_length"]),
        "max_abs_moment_arm_test_pct": _pct(test["max_abs_moment_arm"]),
        "aicc_length": aicc_l,
        "aicc_moment_arm": aicc_m,
        "fit_seconds": float(info["fit_seconds"]),
        "outliers_fit": ds.outliers_fit,
        "outliers_test": ds.outliers_test,
        "path_jumps": ds.path_jumps,
        "off_branch_fit": ds.off_branch_fit,
        "off_branch_test": ds.off_branch_test,
        "memory_kb": 8.0 * (n_l + n_m) / 1000.0,
    }


def main_branch_accuracy(
    ds: MuscleDataset, poly: MusclePolynomial, max_power_length: int, max_power_moment_arm: int
) -> dict:
    """Test RMSE with the postures off the main smooth branch excluded from fit and test.

    Muscles with no such postures keep their fit and test set (the same figures); the
    others are refitted (``fit_dataset``, same mode and powers) on their main-branch
    fitting postures.

    Parameters
    ----------
    ds
        The muscle's dataset.
    poly
        Its polynomial fitted on all fitting postures.
    max_power_length, max_power_moment_arm
        The powers of the refit.

    Returns
    -------
    dict
        rmse_length_test_main_branch_pct and rmse_moment_arm_test_main_branch_pct.
    """
    if ds.off_branch_fit == 0 and ds.off_branch_test == 0:
        main, fitted = ds, poly
    else:
        main = ds.main_branch()
        fitted = fit_dataset(main, poly.mode, max_power_length, max_power_moment_arm)
    test = normalised_errors(fitted, main.q_test, main.length_test, main.moment_arms_test)
    return {
        "rmse_length_test_main_branch_pct": _pct(test["rmse_length"]),
        "rmse_moment_arm_test_main_branch_pct": _pct(test["rmse_moment_arm"]),
    }


def fit_rows(
    datasets: list[MuscleDataset],
    polys: list[MusclePolynomial],
    method: str,
    max_power_length: int,
    max_power_moment_arm: int,
) -> list[dict]:
    """One row per muscle: ``accuracy_row`` with ``main_branch_accuracy`` beside it."""
    lp, mp = max_power_length, max_power_moment_arm
    return [
        accuracy_row(ds, poly, method) | main_branch_accuracy(ds, poly, lp, mp)
        for ds, poly in zip(datasets, polys, strict=True)
    ]


def spline_baseline_row(ds: MuscleDataset, max_dofs: int) -> dict:
    """Tensor-product cubic spline (RegularGridInterpolator) of L and each M_i on the grid.

    The baseline of the seed's Table 2-3: one spline for L and one per M_i through the
    fitting grid, evaluated on the test postures; errors in the units of
    :func:`accuracy_row`.

    Parameters
    ----------
    ds
        The muscle's dataset.
    max_dofs
        Splines are built only up to this many DOFs (their memory grows as (d + 1) p^d).

    Returns
    -------
    dict
        A row like :func:`accuracy_row` with ``eval_us_per_posture``; where no spline is
        built (too many DOFs, a random design, outliers removed or fewer than 4 grid
        points) only the name, size and memory columns, and ``design`` says why.
    """
    base = {
        "muscle": ds.muscle,
        "method": "cubic_spline",
        "n_dofs": ds.d,
        "dofs": " ".join(ds.dof_names),
    }
    p = ds.grid_points if ds.design == "grid" else 9
    values = (ds.d + 1) * p**ds.d
    base["memory_kb"] = 8.0 * values / 1000.0
    feasible = ds.design == "grid" and ds.d <= max_dofs and ds.outliers_fit == 0 and p >= 4
    if not feasible:
        why = (
            f"not fitted: {p}^{ds.d} grid x {ds.d + 1} functions = {values:.3g} values"
            if ds.d > max_dofs
            else "not fitted: needs a complete grid (random design or outliers removed)"
        )
        return base | {"design": why}
    t0 = time.perf_counter()
    axes = [np.linspace(a, b, p) for a, b in zip(ds.q_min, ds.q_max, strict=True)]
    shape = (p,) * ds.d
    interps = [RegularGridInterpolator(axes, ds.length_fit.reshape(shape), method="cubic")]
    interps += [
        RegularGridInterpolator(axes, ds.moment_arms_fit[:, i].reshape(shape), method="cubic")
        for i in range(ds.d)
    ]
    build = time.perf_counter() - t0
    t0 = time.perf_counter()
    pl = interps[0](ds.q_test)
    pm = np.stack([f(ds.q_test) for f in interps[1:]], 1)
    eval_us = 1e6 * (time.perf_counter() - t0) / len(ds.q_test)
    ls = np.ptp(ds.length_fit) or 1.0
    ms = np.abs(ds.moment_arms_fit).max(axis=0)
    el = (pl - ds.length_test) / ls
    em = (pm - ds.moment_arms_test) / np.where(ms > 0, ms, 1.0)
    return base | {
        "design": f"grid{p}",
        "n_fit": len(ds.q_fit),
        "n_test": len(ds.q_test),
        "terms_length": p**ds.d,
        "terms_moment_arm": ds.d * p**ds.d,
        "rmse_length_test_pct": _pct(np.sqrt(np.mean(el**2))),
        "rmse_moment_arm_test_pct": _pct(np.sqrt(np.mean(em**2))),
        "rmse_moment_arm_worst_dof_test_pct": _pct(np.sqrt(np.mean(em**2, axis=0)).max()),
        "mee_length_test_pct": _pct(abs(el.mean()) + 10 * el.std()),
        "mee_moment_arm_test_pct": _pct(abs(em.mean()) + 10 * em.std()),
        "fit_seconds": build,
        "eval_us_per_posture": eval_us,
        "outliers_fit": ds.outliers_fit,
        "outliers_test": ds.outliers_test,
    }
