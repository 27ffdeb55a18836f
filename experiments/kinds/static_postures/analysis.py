"""Analysis tables of the ``static_postures`` kind, made from the ``static_cmes`` table
(one row per solution) and the sweep log: ``static_summary``, ``stiffness_regression``
(seed Fig. 3-6, 3-7), ``coactivation``, the CME regression (Fig. 3-4) and ``timing``."""

from __future__ import annotations

import numpy as np
import pandas as pd

from experiments.reporting.seed_figures import TORQUE_ERROR_PCT

__all__ = [
    "cme_regression",
    "coactivation_by_level",
    "stiffness_regressions",
    "summarize",
    "timing_table",
]


def _regress(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if len(x) < 3 or np.std(x) == 0 or np.std(y) == 0:
        return float("nan"), float("nan"), float("nan")
    dx, dy = x - x.mean(), y - y.mean()  # the least-squares line in closed form
    sxx, sxy, syy = float(dx @ dx), float(dx @ dy), float(dy @ dy)
    slope = sxy / sxx
    return slope, float(y.mean() - slope * x.mean()), sxy / np.sqrt(sxx * syy)


def summarize(table: pd.DataFrame, dofs: list[str]) -> pd.DataFrame:
    """``static_summary``: one row per stiffness level."""
    rows = []
    for level, g in table.groupby("stiffness", sort=False):
        ok = g[g["success"]]
        err = ok["torque_error_max_pct"].to_numpy()
        u = ok[[c for c in ok.columns if c.startswith("u_")]].to_numpy()
        u_pct = np.percentile(u, [50, 95]) if u.size else None
        neg = (ok[[f"k_measured_{d}" for d in dofs]] < 0).to_numpy()
        rows.append(
            {
                "stiffness": level,
                "solutions": len(g),
                "failures": int((~g["success"]).sum()),
                "fallbacks": int((g["status"] == "optimal_fallback").sum()),
                "torque_error_p50_pct": float(np.percentile(err, 50)) if len(err) else np.nan,
                "torque_error_p99_pct": float(np.percentile(err, 99)) if len(err) else np.nan,
                "torque_error_max_pct": float(err.max()) if len(err) else np.nan,
                "unreachable_postures": int((err >= TORQUE_ERROR_PCT).sum()),
                "cme_mean_pct": 100.0 * float(u.mean(dtype=np.float64)) if u.size else np.nan,
                "cme_median_pct": 100.0 * float(u_pct[0]) if u.size else np.nan,
                "cme_p95_pct": 100.0 * float(u_pct[1]) if u.size else np.nan,
                "cme_max_pct": 100.0 * float(u.max()) if u.size else np.nan,
                "posture_mean_cme_median_pct": 100.0 * float(ok["cme_mean"].median()),
                "negative_stiffness_fraction": float(neg.any(axis=1).mean()) if len(neg) else 0.0,
                "iterations_median": float(ok["iterations"].median()),
            }
        )
    return pd.DataFrame(rows)


def stiffness_regressions(table: pd.DataFrame, dofs: list[str], k_star: np.ndarray):
    """Fig. 3-6 and 3-7: measured vs desired stiffness, coactivation vs measured stiffness."""
    rows = []
    with_k = table[table["success"] & table["multiple"].notna()]
    for k, d in enumerate(dofs):
        slope, intercept, r = _regress(
            with_k[f"k_desired_{d}"].to_numpy(), with_k[f"k_measured_{d}"].to_numpy()
        )
        c_slope, c_int, c_r = _regress(
            with_k[f"k_measured_{d}"].to_numpy(), with_k[f"coactivation_{d}"].to_numpy()
        )
        rows.append(
            {
                "dof": d,
                "k_star_nm_per_rad": float(k_star[k]),
                "slope": slope,
                "intercept_nm_per_rad": intercept,
                "r": r,
                "coactivation_vs_stiffness_r": c_r,
                "coactivation_vs_stiffness_slope": c_slope,
            }
        )
    return pd.DataFrame(rows)


def coactivation_by_level(table: pd.DataFrame, dofs: list[str]) -> pd.DataFrame:
    rows = []
    for level, g in table[table["success"]].groupby("stiffness", sort=False):
        for d in dofs:
            v = g[f"coactivation_{d}"].to_numpy()
            rows.append(
                {
                    "stiffness": level,
                    "dof": d,
                    "coactivation_mean": float(np.nanmean(v)),
                    "coactivation_median": float(np.nanmedian(v)),
                }
            )
    return pd.DataFrame(rows)


def cme_regression(table: pd.DataFrame) -> tuple[float, float, float]:
    """Fig. 3-4: posture mean CME (%) against the stiffness multiple (slope, intercept, r),
    over the successful solutions with stiffness rows."""
    with_k = table[table["success"] & table["multiple"].notna()]
    return _regress(with_k["multiple"].to_numpy(), 100 * with_k["cme_mean"].to_numpy())


def timing_table(
    config, n_post: int, n_qp: int, cpu: dict[str, float], log, sweep_s: float, grid_n: int
) -> pd.DataFrame:
    """``timing``: sweep counts, wall time, throughput and CPU seconds per stage; the
    ``note`` column names the recomputed chunks and why (wall times and run history live
    here only, so every other table is reproducible)."""
    throughput = n_post / sweep_s if log.computed else float("nan")
    projected = grid_n / throughput if log.computed else float("nan")
    rows = [
        {"quantity": "postures", "value": n_post},
        {"quantity": "qps", "value": n_qp},
        {"quantity": "chunks_computed", "value": len(log.computed)},
        {"quantity": "chunks_reused", "value": len(log.reused)},
        {"quantity": "chunks_recomputed_corrupt", "value": len(log.recomputed)},
        {"quantity": "workers", "value": config.executor.workers},
        {"quantity": "sweep_wall_s", "value": sweep_s},
        {"quantity": "postures_per_s", "value": throughput},
        {"quantity": "qps_per_s", "value": n_qp / sweep_s},
        {"quantity": "projected_full_sweep_s", "value": projected},
        *({"quantity": f"cpu_s_{k}", "value": v} for k, v in cpu.items()),
    ]
    out = pd.DataFrame(rows).assign(note="")
    if log.recomputed:
        out.loc[out["quantity"] == "chunks_recomputed_corrupt", "note"] = str(log.recomputed)
    return out
