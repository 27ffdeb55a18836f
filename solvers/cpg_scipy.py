"""The seed's optimisation route for the CPG fit (seed chapter 4, "Optimization").

A coarse brute-force search (a Latin-hypercube sample of the box, evaluated in full)
gives the start of SciPy basin hopping, run with each of the local minimisers COBYLA,
L-BFGS-B, Powell and TNC. Every run returns a uniform ``SolveResult``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import basinhopping
from scipy.stats import qmc

from solvers.result import SolveResult

LOCAL_METHODS = ("COBYLA", "L-BFGS-B", "Powell", "TNC")


@dataclass(frozen=True)
class ScipyRouteOptions:
    """Budget of the seed's route (the seed: 40 seeds x 200 basin-hopping iterations)."""

    n_brute: int = 64
    niter: int = 3
    stepsize: float = 0.05  # fraction of each box width per basin-hopping step
    local_maxiter: int = 200
    methods: tuple[str, ...] = LOCAL_METHODS


def brute_force(
    cost: Callable[[np.ndarray], float],
    lower: np.ndarray,
    upper: np.ndarray,
    n: int,
    seed: int,
) -> tuple[np.ndarray, float, float]:
    """Best of a Latin-hypercube sample of size n in the box: (x, cost, seconds)."""
    if n < 1:
        raise ValueError(f"n_brute: must be at least 1, got {n}")
    t0 = time.perf_counter()
    pts = qmc.scale(qmc.LatinHypercube(d=lower.size, seed=seed).random(n), lower, upper)
    vals = np.array([cost(p) for p in pts])
    k = int(np.nanargmin(vals))
    return pts[k], float(vals[k]), time.perf_counter() - t0


def _local_options(method: str, maxiter: int, n_vars: int) -> dict:
    if method == "COBYLA":  # COBYLA needs at least n + 2 evaluations
        return {"maxiter": max(maxiter, 2 * n_vars + 2), "rhobeg": 0.05}
    if method == "Powell":
        return {"maxfev": maxiter * 10, "xtol": 1e-6, "ftol": 1e-9}
    if method == "TNC":
        return {"maxfun": maxiter * 10}
    return {"maxiter": maxiter}


def basin_hopping(
    cost: Callable[[np.ndarray], float],
    x0: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    method: str,
    options: ScipyRouteOptions,
    seed: int,
) -> SolveResult:
    """Basin hopping from x0 with one local method, bounded to the box."""
    if method not in LOCAL_METHODS:
        raise ValueError(
            f"method: unknown local method {method!r}; allowed: {', '.join(LOCAL_METHODS)}"
        )
    width = upper - lower
    rng = np.random.default_rng(seed)
    nfev = 0

    def bounded(x: np.ndarray) -> float:
        nonlocal nfev
        nfev += 1
        return float(cost(np.clip(x, lower, upper)))

    def take_step(x: np.ndarray) -> np.ndarray:
        return np.clip(x + rng.uniform(-1, 1, x.size) * options.stepsize * width, lower, upper)

    local = _local_options(method, options.local_maxiter, x0.size)
    kwargs: dict = {"method": method, "options": local}
    if method == "COBYLA":
        kwargs["constraints"] = [
            {"type": "ineq", "fun": lambda x: x - lower},
            {"type": "ineq", "fun": lambda x: upper - x},
        ]
    else:
        kwargs["bounds"] = list(zip(lower, upper, strict=True))
    t0 = time.perf_counter()
    res = basinhopping(
        bounded,
        np.clip(x0, lower, upper),
        niter=options.niter,
        minimizer_kwargs=kwargs,
        take_step=take_step,
        seed=seed,
    )
    seconds = time.perf_counter() - t0
    x = np.clip(np.asarray(res.x, dtype=float), lower, upper)
    msg = res.message[0] if isinstance(res.message, list | tuple) else str(res.message)
    return SolveResult(
        x=x,
        status=str(msg),
        success=bool(np.isfinite(res.fun)),
        solver=f"basinhopping+{method}",
        objective=float(res.fun),
        primal_residual=0.0,
        iterations=int(res.nit),
        solve_seconds=seconds,
        message=str(msg),
        extra={"nfev": nfev},
    )


def scipy_route(
    cost: Callable[[np.ndarray], float],
    lower: np.ndarray,
    upper: np.ndarray,
    seed: int = 0,
    options: ScipyRouteOptions | None = None,
) -> list[SolveResult]:
    """Brute force, then basin hopping with each local method; one result per method."""
    opts = options or ScipyRouteOptions()
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    x0, f0, t_brute = brute_force(cost, lower, upper, opts.n_brute, seed)
    out = []
    for k, method in enumerate(opts.methods):
        res = basin_hopping(cost, x0, lower, upper, method, opts, seed + 1000 * k)
        res.setup_seconds = t_brute
        res.extra |= {"brute_x": x0, "brute_cost": f0, "seed": seed}
        out.append(res)
    return out
