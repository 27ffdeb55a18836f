"""The two routes of the CPG fit (seed chapter 4), each optimum validated by simulation.

1. :func:`fit_by_nlp`: the CasADi NLP (``problems.cpg_fit.cpg_fit_nlp``) solved by IPOPT
   from Table 1 and random starts in the box (``solvers.multistart``), every optimum
   replayed by the event simulator (``problems.cpg_fit.validate``);
2. :func:`fit_by_scipy`: the seed's route, brute force then basin hopping with each local
   method (``solvers.cpg_scipy``), on Jc of eq. 4-4 from the simulator.

Both return a :class:`FitRoute` of tidy tables (one row per optimum).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from ocp.cpg.cost import (
    FIT_NAMES,
    CostWeights,
    Gait,
    cost_jc,
    fit_bounds,
    params_from_fit_vector,
    simulate_gait,
)
from ocp.cpg.oscillator import CPGParams, periodic_cycle
from ocp.cpg.phenomenology import FIT_INPUTS
from problems.cpg_fit import CPGFitNLP, cpg_fit_nlp, validate
from solvers.cpg_scipy import ScipyRouteOptions, scipy_route
from solvers.multistart import multistart_nlp
from solvers.result import SolveResult

__all__ = [
    "ROUTE_NLP",
    "ROUTE_SCIPY",
    "FitRoute",
    "nlp_starts",
    "fit_by_nlp",
    "fit_by_scipy",
    "best_rows",
    "best_params",
    "best_gait",
]

ROUTE_NLP = "nlp_ipopt"
ROUTE_SCIPY = "scipy"

#: ``(items, label)`` -> the items, e.g. under a progress bar
Progress = Callable[[Iterable[Any], str], Iterable[Any]]


def _plain(items: Iterable[Any], label: str) -> Iterable[Any]:
    return items


@dataclass(frozen=True)
class FitRoute:
    """The optima of one route.

    Attributes
    ----------
    runs
        One row per optimum: route, method, run, status, success, objective,
        validated_jc (Jc recomputed from the simulation), valid, stable,
        max_event_time_error, seconds, iterations, evaluations.
    params
        route, run and the ``FIT_NAMES`` values, row by row as ``runs``.
    wall_seconds
        Wall time of the whole route (NLP: with the declaration).
    """

    runs: pd.DataFrame
    params: pd.DataFrame
    wall_seconds: float


def nlp_starts(fit: CPGFitNLP, n_starts: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Initial guesses: the declared x0 (Table 1), then ``n_starts - 1`` uniform in the box.

    Parameters
    ----------
    fit
        The declared NLP.
    n_starts
        Number of starts (at least 1).
    rng
        Source of the random parameter sets (one uniform draw per start).

    Returns
    -------
    list of ndarray
        The start vectors (``CPGFitNLP.start`` of each random set).
    """
    lo, hi = fit_bounds()
    starts = [fit.program.x0]
    starts += [fit.start(params_from_fit_vector(rng.uniform(lo, hi))) for _ in range(n_starts - 1)]
    return starts


def _ipopt(max_iter: int) -> dict:
    return {"ipopt": {"max_iter": max_iter}}


def fit_by_nlp(
    n_starts: int,
    rng: np.random.Generator,
    max_multiplier: float | None = 0.9,
    max_iter: int = 500,
    progress: Progress | None = None,
) -> FitRoute:
    """Declare the fit NLP, solve it by IPOPT from every start, validate every optimum.

    Parameters
    ----------
    n_starts
        Starts (:func:`nlp_starts`).
    rng
        Source of the random starts.
    max_multiplier
        Bound on the Poincare multiplier of every orbit (None: no bound).
    max_iter
        IPOPT iteration limit per start (a start hitting it counts as failed).
    progress
        Optional ``(items, label)`` wrapper of the start and validation loops.

    Returns
    -------
    FitRoute
        One row per start (failed solves too: ``success`` False, NaN validation).
    """
    each = progress or _plain
    t0 = time.perf_counter()
    fit = cpg_fit_nlp(max_multiplier=max_multiplier)
    starts = nlp_starts(fit, n_starts, rng)
    results = multistart_nlp(fit.program, each(starts, "NLP starts"), options=_ipopt(max_iter))
    wall = time.perf_counter() - t0  # declaration, starts and all solves
    rows, prow = [], []
    for k, r in enumerate(each(results, "validate NLP optima")):
        v = validate(fit, r.x, r.objective) if r.success else None
        rows.append(
            {
                "route": ROUTE_NLP,
                "method": "IPOPT",
                "run": k,
                "status": r.status,
                "success": r.success,
                "objective": r.objective,
                "validated_jc": v.cost.total if v else np.nan,
                "valid": bool(v and v.valid),
                "stable": bool(v and v.stable),
                "max_event_time_error": v.max_event_time_error if v else np.nan,
                "seconds": r.solve_seconds + r.setup_seconds,
                "iterations": r.iterations,
                "evaluations": r.iterations,
            }
        )
        theta = fit.program.unpack(r.x)["theta"]
        prow.append({"route": ROUTE_NLP, "run": k, **dict(zip(FIT_NAMES, theta, strict=True))})
    return FitRoute(pd.DataFrame(rows), pd.DataFrame(prow), wall)


def fit_by_scipy(
    n_seeds: int,
    seed: int,
    options: ScipyRouteOptions,
    progress: Progress | None = None,
) -> FitRoute:
    """The seed's SciPy route on Jc (eq. 4-4), once per random seed and local method.

    Parameters
    ----------
    n_seeds
        Random seeds ``seed``, ``seed + 1``, ...; each runs every local method.
    seed
        The first seed.
    options
        Budget of brute force and basin hopping.
    progress
        Optional ``(items, label)`` wrapper of the seed loop.

    Returns
    -------
    FitRoute
        One row per seed and method; ``stable``: every orbit's multiplier below 1.
    """
    each = progress or _plain
    lo, hi = fit_bounds()

    def cost(z: np.ndarray) -> float:
        return cost_jc(params_from_fit_vector(z)).total

    rows, prow = [], []
    t0 = time.perf_counter()
    for s in each(range(n_seeds), "SciPy seeds (4 local methods each)"):
        for r in scipy_route(cost, lo, hi, seed=seed + s, options=options):
            p = params_from_fit_vector(r.x)
            mults = [periodic_cycle(p, float(u)).multiplier for u in FIT_INPUTS]
            rows.append(
                {
                    "route": ROUTE_SCIPY,
                    "method": r.solver.split("+", 1)[1],
                    "run": s,
                    "status": r.status,
                    "success": r.success,
                    "objective": r.objective,
                    "validated_jc": cost(r.x),
                    "valid": True,
                    "stable": bool(np.all(np.abs(mults) < 1.0)),
                    "max_event_time_error": 0.0,
                    "seconds": r.solve_seconds + r.setup_seconds,
                    "iterations": r.iterations,
                    "evaluations": r.extra["nfev"],
                }
            )
            prow.append({"route": ROUTE_SCIPY, "run": s, **dict(zip(FIT_NAMES, r.x, strict=True))})
    return FitRoute(pd.DataFrame(rows), pd.DataFrame(prow), time.perf_counter() - t0)


def best_rows(runs: pd.DataFrame) -> dict[str, int]:
    """Row of the lowest validated Jc per route (NLP: valid and stable optima only).

    Parameters
    ----------
    runs
        The ``runs`` of both routes, concatenated.

    Returns
    -------
    dict
        Route name -> index label of its best row (routes without one are missing).
    """
    out = {}
    for route, ok in ((ROUTE_NLP, runs.valid & runs.stable), (ROUTE_SCIPY, runs.valid)):
        sub = runs[(runs.route == route) & ok & np.isfinite(runs.validated_jc)]
        if len(sub):
            out[route] = int(sub.validated_jc.idxmin())
    return out


def best_params(runs: pd.DataFrame, params: pd.DataFrame) -> dict[str, CPGParams]:
    """The parameters of :func:`best_rows` per route.

    Parameters
    ----------
    runs, params
        The ``runs`` and ``params`` of both routes, concatenated in the same order.

    Returns
    -------
    dict
        Route name -> its best CPG parameters.
    """
    return {
        route: params_from_fit_vector(params.loc[k, list(FIT_NAMES)].to_numpy(float))
        for route, k in best_rows(runs).items()
    }


def best_gait(
    weights: CostWeights,
    n_starts: int,
    rng: np.random.Generator,
    max_multiplier: float | None = 0.9,
    max_iter: int = 500,
) -> tuple[SolveResult, Gait] | None:
    """The best NLP optimum of a cost variant and its simulated gait (e.g. Fig. 4-9A).

    Parameters
    ----------
    weights
        (k1, k2, k3, k4) of the NLP's objective (e.g. ``k2 = 0``: without M).
    n_starts
        Starts (:func:`nlp_starts`).
    rng
        Source of the random starts.
    max_multiplier
        Bound on the Poincare multiplier of every orbit (None: no bound).
    max_iter
        IPOPT iteration limit per start.

    Returns
    -------
    tuple or None
        (the successful solve of lowest objective, the simulated gait at its parameters,
        the fixed-point search started at the NLP's states), None if no solve succeeded.
    """
    fit = cpg_fit_nlp(weights=weights, max_multiplier=max_multiplier)
    starts = nlp_starts(fit, n_starts, rng)
    res = [r for r in multistart_nlp(fit.program, starts, options=_ipopt(max_iter)) if r.success]
    if not res:
        return None
    r = min(res, key=lambda r: r.objective)
    ys = np.array([fit.program.unpack(r.x)[f"cycle_{k}"][2] for k in range(fit.inputs.size)])
    return r, simulate_gait(fit.params(r.x), y_guess=ys)
