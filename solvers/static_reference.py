"""Benchmark of the static-CME solvers on the same problems, and the reference check of
the fast path (docs/static_postures.md).

``reference_check`` solves given posture rows at every stiffness level with the fast path
(``solvers.batch_qp.solve_static_levels``), the stacked batch backends, CVXPY through
``solvers.qp.solve_qp`` at its defaults (Clarabel, OSQP) and the independent
interior-point check (CVXPY + Clarabel, tight, unrefined: good to ~1e-4 in activation);
``solver_comparison`` condenses the per-problem table into one row per solver.
"""

from __future__ import annotations

import time

import numpy as np
import pandas as pd

from ocp.parameters import MuscleParameters
from problems.static_cme import StaticCMECost, StaticCMEProblem, StaticRows
from problems.static_dataset import level_label
from solvers.batch_qp import (
    level_problems,
    reference_options,
    solve_box_lsq_batch,
    solve_static_levels,
)
from solvers.qp import solve_qp

__all__ = [
    "BASELINE",
    "FAST_PATH",
    "OSQP_DEFAULT",
    "REFERENCE",
    "meets_criteria",
    "reference_check",
    "solver_comparison",
]

FAST_PATH = "fast path: native, levels in one call"
BASELINE = "cvxpy+clarabel (default)"
#: an independent interior-point check (no active-set code shared with the fast path),
#: not the most accurate row: its activations are good to ~1e-4 only, by the conditioning;
#: the 40-digit certificates decide where it disagrees with the fast path
REFERENCE = "cvxpy+clarabel (tight, unrefined)"
OSQP_DEFAULT = "cvxpy+osqp (default)"
CERTIFY_MAX = 40  # 40-digit certificates per run (about 0.3 s each)
TIMING_BATCH = 25  # problems per timed call of the stacked batch solvers


def reference_check(
    rows: StaticRows,
    cost: StaticCMECost,
    params: MuscleParameters,
    multiples: list[float | None],
    postures: np.ndarray,
    blocks: list[tuple[np.ndarray, np.ndarray]],
    backend: str,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Every static-CME solver on the same problems, against the CVXPY reference.

    - The fast path runs as in a sweep (``solve_static_levels``: all levels of a block of
      postures in one call, warm-started by the block's sources), timed per block.
    - The stacked batch backends (native cold, DAQP + polish, BVLS) per level, timed per
      call of ``TIMING_BATCH`` problems.
    - CVXPY (DPP ``StaticCMEProblem``, re-solved per posture; the parameter update is not
      timed) through ``solvers.qp.solve_qp`` at its defaults with Clarabel and with OSQP
      (the "default" rows: scaled problem, backend defaults, refinement), and the
      independent check ``REFERENCE``: Clarabel on the scaled problem at tight
      tolerances (``reference_options``), without refinement, so that it shares no code
      with the fast path. It is not the most accurate row (an interior-point point
      resolves the activations to ~1e-4 only, cond(H) ~ 1e11): where it reports optimal
      but misses the criteria (``meets_criteria``), a 40-digit solve on the fast path's
      active set decides.

    Parameters
    ----------
    rows : StaticRows of the P postures (with stiffness rows).
    cost : the cost declaration (``stiffness_scale`` = the reference K*).
    params : the muscle parameters of the CVXPY problems.
    multiples : the stiffness levels (None = "any").
    postures : (P,) posture ids written to the table.
    blocks : (positions into the P postures, ``problem_sources`` of the block) per block.
    backend : the fast path's backend.

    Returns
    -------
    (per-problem table, per-call timing table in µs per QP).
    """
    n = len(postures)
    n_lev = len(multiples)
    out, timing = [], []
    parts = []
    certified = 0
    for sel, sources in blocks:  # one call per block, warm-started inside it as in a sweep
        t0 = time.perf_counter()
        parts.append(solve_static_levels(rows.take(sel), cost, multiples, sources, backend))
        per = (time.perf_counter() - t0) / (len(sel) * n_lev)
        timing.append({"solver": FAST_PATH, "stiffness": "all", "us_per_qp": 1e6 * per})
    fast_x = np.concatenate([p.x for p in parts]).reshape(n, n_lev, -1)
    fast_obj = np.concatenate([p.objective for p in parts]).reshape(n, n_lev)
    fast_status = np.concatenate([p.status for p in parts]).reshape(n, n_lev)

    def record(label, level, k, status, x, obj, violation):
        act = lambda v: (v <= 1e-6).astype(int) + 2 * (v >= 1 - 1e-6)  # noqa: E731
        out.append(
            {
                "solver": label,
                "stiffness": level_label(multiples[level]),
                "posture": int(postures[k]),
                "status": str(status),
                "objective_fast": float(fast_obj[k, level]),
                "objective_solver": float(obj),
                "objective_rel_gap": float((obj - fast_obj[k, level]) / fast_obj[k, level]),
                "max_abs_activation_diff": float(np.abs(x - fast_x[k, level]).max()),
                "active_set_equal": bool(np.array_equal(act(x), act(fast_x[k, level]))),
                "max_bound_violation": violation,
            }
        )

    for lev, multiple in enumerate(multiples):
        matrix, target = level_problems(rows, cost, multiple)
        for k in range(n):
            record(FAST_PATH, lev, k, fast_status[k, lev], fast_x[k, lev], fast_obj[k, lev], 0.0)
        labels = {
            "native": "native, stacked C, cold",
            "daqp": "daqp+polish",
            "bvls": "scipy bvls (no polish)",
        }
        for solver, label in labels.items():
            try:
                results = []
                for s in range(0, n, TIMING_BATCH):
                    t0 = time.perf_counter()
                    results.append(
                        solve_box_lsq_batch(
                            matrix[s : s + TIMING_BATCH],
                            target[s : s + TIMING_BATCH],
                            solver=solver,
                            polish=solver != "bvls",
                        )
                    )
                    per = (time.perf_counter() - t0) / len(results[-1].x)
                    timing.append(
                        {
                            "solver": label,
                            "stiffness": level_label(multiple),
                            "us_per_qp": 1e6 * per,
                        }
                    )
            except ValueError:  # backend not available here
                continue
            for k, (status, x, obj) in enumerate(
                zip(
                    np.concatenate([r.status for r in results]),
                    np.concatenate([r.x for r in results]),
                    np.concatenate([r.objective for r in results]),
                    strict=True,
                )
            ):
                record(label, lev, k, status, x, obj, 0.0)
        ks = None if multiple is None else cost.stiffness_scale
        level_rows = rows if ks is None else rows.at_stiffness(multiple * np.asarray(ks))
        for label, solver, opts, refine in (
            (REFERENCE, "clarabel", reference_options(multiple is not None), False),
            (BASELINE, "clarabel", {}, True),
            (OSQP_DEFAULT, "osqp", {}, True),
        ):
            prob = StaticCMEProblem(params, cost.torque_scale, ks, cost.weights)
            for k in range(n):
                prob.set_rows(level_rows.take(k))
                t0 = time.perf_counter()
                res = solve_qp(prob, solver=solver, options=opts, refine=refine)
                per = time.perf_counter() - t0
                timing.append(
                    {"solver": label, "stiffness": level_label(multiple), "us_per_qp": 1e6 * per}
                )
                x = np.clip(np.nan_to_num(res.x), 0.0, 1.0)
                viol = (
                    float(np.max(np.maximum(0, np.maximum(-res.x, res.x - 1))))
                    if np.all(np.isfinite(res.x))
                    else np.nan
                )
                obj = float(np.sum((matrix[k] @ x - target[k]) ** 2))
                record(label, lev, k, res.status, x, obj, viol)
                if label == REFERENCE:
                    certified += _certify_disagreement(
                        out[-1], matrix[k], target[k], fast_x[k, lev], x, certified < CERTIFY_MAX
                    )
    table = pd.DataFrame(out)
    best = table.groupby(["stiffness", "posture"])["objective_solver"].transform("min")
    table["objective_gap_vs_best"] = (table["objective_solver"] - best) / best
    return table, pd.DataFrame(timing)


def meets_criteria(row: dict | pd.Series) -> bool:
    """The issue's check against the reference: objective to 1e-6 relative, the same active
    set (bounds at 1e-6) and activations to 1e-5."""
    return bool(
        abs(row["objective_rel_gap"]) <= 1e-6
        and row["active_set_equal"]
        and row["max_abs_activation_diff"] <= 1e-5
    )


def _certify_disagreement(row: dict, matrix, target, fast_x, ref_x, allowed: bool) -> bool:
    """Where the reference reports optimal but misses the criteria, decide who is right by
    a 40-digit solve on the fast path's active set (``solvers.kkt_certificate``); fills the
    row's certificate columns and returns whether a certificate was computed."""
    import solvers.kkt_certificate as kkt_certificate

    row["certified_fast_optimal"] = None
    row["certified_fast_x_error"] = np.nan
    row["certified_reference_x_error"] = np.nan
    if row["status"] != "optimal" or meets_criteria(row) or not allowed:
        return False
    if not kkt_certificate.available():
        return False
    cert = kkt_certificate.certify(matrix, target, fast_x)
    row["certified_fast_optimal"] = cert.optimal
    row["certified_fast_x_error"] = cert.x_error
    row["certified_reference_x_error"] = float(np.abs(ref_x - cert.exact).max())
    return True


def solver_comparison(ref: pd.DataFrame, timing: pd.DataFrame) -> pd.DataFrame:
    """One row per solver: µs per QP (median, IQR), QPs/s, worst objective gap against the
    best of all solvers on the same problem (over the problems it reports optimal),
    activation difference to the fast path, bound violation, problems not reported optimal,
    and speed-up against CVXPY + Clarabel (ratio of the medians)."""
    rows = []
    for solver, t in timing.groupby("solver", sort=False):
        r = ref[ref["solver"] == solver]
        ok = r[r["status"].isin(["optimal", "optimal_fallback"])]
        us = t["us_per_qp"].to_numpy()
        rows.append(
            {
                "solver": solver,
                "problems": len(r),
                "us_per_qp_median": float(np.median(us)),
                "us_per_qp_p25": float(np.percentile(us, 25)),
                "us_per_qp_p75": float(np.percentile(us, 75)),
                "qps_per_s": 1e6 / float(np.mean(us)),
                "max_objective_gap_vs_best": float(ok["objective_gap_vs_best"].max()),
                "max_activation_diff_vs_fast": float(r["max_abs_activation_diff"].max()),
                "max_bound_violation": float(r["max_bound_violation"].max()),
                "not_optimal": int((~r["status"].isin(["optimal", "optimal_fallback"])).sum()),
            }
        )
    table = pd.DataFrame(rows)
    base = table.loc[table["solver"] == BASELINE, "us_per_qp_median"]
    table["speedup_vs_cvxpy_clarabel"] = (
        float(base.iloc[0]) / table["us_per_qp_median"] if len(base) else np.nan
    )
    return table
