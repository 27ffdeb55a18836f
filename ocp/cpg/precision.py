"""Precision against CPU time of the CPG's event-time solvers (seed Fig. 4-3).

Every variant (analytic with Newton or Brent roots, Maclaurin series of order 2..9, RK4
at ``RK4_STEPS`` with Hermite or linear event interpolation) computes the four phase
durations of the seed's first step cycle; the error is their RMS against a high-precision
reference (``ocp.cpg.reference.reference_first_cycle``), the CPU time the best-of-3 wall
time of one call. :func:`speedups` then compares the analytic solution with RK4 at the
seed's 1 ms step, at equal error and at fixed error targets.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from ocp.cpg.cost import BOUNDS
from ocp.cpg.oscillator import PARAM_NAMES, CPGParams, step_cycle
from ocp.cpg.reference import reference_first_cycle

__all__ = [
    "RK4_STEPS",
    "ERROR_TARGETS",
    "PrecisionStudy",
    "solver_variants",
    "timed",
    "precision_study",
    "speedups",
]

#: RK4 steps of the precision study (s); the seed's is 1 ms
RK4_STEPS = (1e-2, 5e-3, 2e-3, 1e-3, 5e-4, 3e-4, 1e-4, 3e-5)
#: event-time errors (s) at which the cheapest RK4 variant is reported
ERROR_TARGETS = (1e-6, 1e-9, 1e-12)


def timed(fn: Callable[[], Any], budget: float = 3e-3, repeats: int = 3) -> tuple[Any, float]:
    """Call ``fn`` and time it: the best of ``repeats`` means over about ``budget`` s each.

    Parameters
    ----------
    fn
        The call to time (no arguments).
    budget
        Seconds per repetition (at most 50 calls each); calls slower than 50 ms are
        timed once.
    repeats
        Repetitions; the fastest mean counts.

    Returns
    -------
    tuple
        (the first call's result, seconds per call).
    """
    t0 = time.perf_counter()
    out = fn()
    best = time.perf_counter() - t0
    if best < 0.05:
        n = int(min(50, max(1, budget / max(best, 1e-9))))
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(n):
                fn()
            best = min(best, (time.perf_counter() - t0) / n)
    return out, best


def solver_variants() -> list[tuple[str, str, dict]]:
    """The solver variants of the study as (name, method, ``step_cycle`` keywords).

    Returns
    -------
    list of tuple
        analytic (Newton), analytic_brent, maclaurin_2..9, then per RK4 step
        rk4_hermite_<dt> and rk4_linear_<dt>.
    """
    out: list[tuple[str, str, dict]] = [
        ("analytic", "analytic", {}),
        ("analytic_brent", "analytic", {"root": "brent"}),
    ]
    out += [(f"maclaurin_{n}", "maclaurin", {"order": n}) for n in range(2, 10)]
    for dt in RK4_STEPS:
        out.append((f"rk4_hermite_{dt:g}", "rk4", {"dt": dt}))
        out.append((f"rk4_linear_{dt:g}", "rk4", {"dt": dt, "interpolation": "linear"}))
    return out


@dataclass(frozen=True)
class PrecisionStudy:
    """The tables of :func:`precision_study`.

    Attributes
    ----------
    runs
        One row per family, set and variant: errors (s), status, CPU seconds, and
        ``x_analytic_cpu`` (the CPU time over the analytic one on the same set).
    summary
        Medians per family and variant (error, CPU ms, ratio) and the failures.
    speedup
        :func:`speedups` of ``summary``.
    sets
        Per family: the input u, sets kept and skipped (no reference cycle).
    """

    runs: pd.DataFrame
    summary: pd.DataFrame
    speedup: pd.DataFrame
    sets: pd.DataFrame


def precision_study(
    params: CPGParams,
    u: float,
    n_sets: int,
    rng: np.random.Generator,
    digits: int = 40,
    on_set: Callable[[], None] | None = None,
) -> PrecisionStudy:
    """Event-time error and CPU time of every solver variant on two families of sets.

    Families: ``near_optimum_1pct`` (``params`` times 1 + 0.01 N(0, 1) per parameter) and
    ``feasible_range`` (uniform in the fit box ``BOUNDS``). Candidates are drawn first
    (4 n and 20 n rows, in that order, from ``rng``); the first ``n_sets`` of each family
    with a reference first cycle are kept.

    Parameters
    ----------
    params
        The centre of the near-optimum family (the seed's Table 1).
    u
        The input of every step cycle.
    n_sets
        Sets kept per family.
    rng
        Source of the random sets.
    digits
        Decimal digits of the reference.
    on_set
        Called after each kept set (e.g. a progress bar's advance).

    Returns
    -------
    PrecisionStudy
        Per-run rows, the summary, the speed-ups and the set counts.
    """
    z = params.to_vector()
    lo = np.array([BOUNDS[n][0] for n in PARAM_NAMES])
    hi = np.array([BOUNDS[n][1] for n in PARAM_NAMES])
    families = {
        "near_optimum_1pct": z * (1.0 + 0.01 * rng.standard_normal((4 * n_sets, 11))),
        "feasible_range": rng.uniform(lo, hi, (20 * n_sets, 11)),
    }
    variants = solver_variants()
    rows, skipped, kept_sets = [], {}, {}
    for fam, sets in families.items():
        kept, skipped[fam] = 0, 0
        for row in sets:
            if kept >= n_sets:
                break
            p = CPGParams.from_vector(row)
            try:
                want = np.array(reference_first_cycle(p, u, digits))
            except ValueError:  # no full first cycle, or simultaneous resets
                skipped[fam] += 1
                continue
            kept += 1
            if on_set is not None:
                on_set()
            for name, method, kw in variants:
                rows.append(_variant_row(p, u, want, fam, kept - 1, name, method, kw))
        kept_sets[fam] = kept
    df = pd.DataFrame(rows)
    ana = df[df.variant == "analytic"].set_index(["family", "set"]).cpu_seconds
    df["x_analytic_cpu"] = (
        df.cpu_seconds.to_numpy() / ana.loc[list(zip(df.family, df.set, strict=True))].to_numpy()
    )
    summ = (
        df.groupby(["family", "variant"], sort=False)
        .agg(
            method=("method", "first"),
            knob=("knob", "first"),
            interpolation=("interpolation", "first"),
            rms_error_s=("rms_error_s", "median"),
            failed=("rms_error_s", lambda s: int(s.isna().sum())),
            cpu_ms=("cpu_seconds", lambda s: 1e3 * s.median()),
            x_analytic_cpu=("x_analytic_cpu", "median"),
        )
        .reset_index()
    )
    counts = pd.DataFrame(
        [{"family": f, "u": u, "kept": kept_sets[f], "skipped": k} for f, k in skipped.items()]
    )
    return PrecisionStudy(df, summ, speedups(summ), counts)


def _variant_row(
    p: CPGParams,
    u: float,
    want: np.ndarray,
    family: str,
    index: int,
    name: str,
    method: str,
    kw: dict,
) -> dict:
    """One timed ``step_cycle(steady=False)`` of a variant against the reference."""
    got, cpu = timed(lambda: step_cycle(p, u, method=method, steady=False, **kw))
    vals = np.array([got.left.swing, got.left.stance, got.right.swing, got.right.stance])
    ok = got.status == "ok"
    return {
        "family": family,
        "set": index,
        "variant": name,
        "method": method,
        "knob": kw.get("order", kw.get("dt", np.nan)),
        "interpolation": kw.get("interpolation", "hermite") if method == "rk4" else "",
        "rms_error_s": float(np.sqrt(np.mean((vals - want) ** 2))) if ok else np.nan,
        "max_error_s": float(np.max(np.abs(vals - want))) if ok else np.nan,
        "same_status": ok,
        "cpu_seconds": cpu,
    }


def speedups(summary: pd.DataFrame) -> pd.DataFrame:
    """Analytic vs RK4 per family: at the seed's 1 ms, at equal error, at error targets.

    ``equal_error``: the cheapest RK4 (Hermite) step whose median error is at most the
    analytic one, else the most precise RK4 step (``rk4_reaches_analytic_error`` False);
    ``equal_error_linear`` the same for linear interpolation; ``target_<e>``: the cheapest
    RK4 variant (either interpolation) within ``e`` seconds (``ERROR_TARGETS``).

    Parameters
    ----------
    summary
        The ``summary`` of a :class:`PrecisionStudy` (family, variant, method, knob,
        interpolation, rms_error_s, cpu_ms, x_analytic_cpu).

    Returns
    -------
    pandas.DataFrame
        One row per family and comparison: the RK4 variant, both errors and CPU times,
        and ``speedup`` (RK4 CPU over analytic CPU).
    """
    rows = []
    for fam, s in summary.groupby("family", sort=False):
        a = s[s.variant == "analytic"].iloc[0]
        rk = s[s.method == "rk4"]
        picks: list[tuple[str, pd.Series]] = []
        for interp in ("hermite", "linear"):
            r = rk[rk.interpolation == interp]
            picks.append((f"seed_1ms_{interp}", r[r.knob == 1e-3].iloc[0]))
            ok = r[r.rms_error_s <= a.rms_error_s]
            picks.append(
                (
                    "equal_error" if interp == "hermite" else "equal_error_linear",
                    ok.sort_values("cpu_ms").iloc[0]
                    if len(ok)
                    else r.sort_values("rms_error_s").iloc[0],
                )
            )
        for target in ERROR_TARGETS:
            ok = rk[rk.rms_error_s <= target]
            if len(ok):
                picks.append((f"target_{target:g}", ok.sort_values("cpu_ms").iloc[0]))
        for label, r in picks:
            rows.append(
                {
                    "family": fam,
                    "comparison": label,
                    "rk4_variant": r.variant,
                    "rk4_error_s": r.rms_error_s,
                    "analytic_error_s": a.rms_error_s,
                    "rk4_reaches_analytic_error": bool(r.rms_error_s <= a.rms_error_s),
                    "rk4_cpu_ms": r.cpu_ms,
                    "analytic_cpu_ms": a.cpu_ms,
                    "speedup": r.x_analytic_cpu,
                }
            )
    return pd.DataFrame(rows)
