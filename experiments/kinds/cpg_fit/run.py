"""Experiment kind ``cpg_fit``: fitting the CPG to cat walking (docs/spec.md, section 3.7).

The cost Jc of eq. 4-4 (``ocp.cpg.cost``) over the six inputs u = 0.1..1.5, minimised by
two routes side by side (``solvers.cpg_fit``), each optimum validated by the event
simulator:

1. the CasADi NLP (``problems.cpg_fit.cpg_fit_nlp``) solved by IPOPT from many starts;
2. the seed's SciPy route: a coarse brute-force (Latin-hypercube) search, then basin
   hopping with COBYLA, L-BFGS-B, Powell and TNC (``solvers.cpg_scipy``).

Then the fitted phases against Halbertsma over the walking range (Fig. 4-2, dense input
sweep), the parameter spread (Fig. 4-4), and the Fig. 4-9A outtake (the optimum
without M).

``run`` computes and writes the tables; :func:`report` draws the figures and writes the
text from the saved tables and the config alone (``experiments report DIR``), and ``run``
ends by calling it on the tables it wrote.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from experiments.core.context import RunContext
from experiments.kinds.cpg_fit.config import Config
from experiments.kinds.cpg_fit.report import report
from experiments.reporting.tools import write_tables
from ocp.cpg.cost import CostWeights
from ocp.cpg.gait import gait_statistics, gait_sweep, table1_tables
from ocp.cpg.oscillator import CPGParams
from ocp.cpg.phenomenology import FIT_INPUTS
from solvers.cpg_fit import ROUTE_NLP as NLP
from solvers.cpg_fit import best_gait, best_params, fit_by_nlp, fit_by_scipy
from solvers.cpg_scipy import ScipyRouteOptions


def run(config: Config, ctx: RunContext) -> None:
    """Both routes, validation, fitted phases, outtake; then :func:`report` on the tables."""
    seed = CPGParams.from_seed_table()
    tables = write_tables(ctx, table1_tables(seed, ("periodic",)))
    with ctx.stage("nlp"):
        nlp = fit_by_nlp(
            config.nlp_starts,
            ctx.rng,
            config.nlp_max_multiplier,
            config.nlp_max_iter,
            progress=ctx.progress,
        )
        failed = int((~nlp.runs.success).sum())
        ctx.log(
            f"NLP: {len(nlp.runs)} starts, {failed} failed solves, {nlp.wall_seconds:.1f} s wall"
        )
    with ctx.stage("scipy"):
        b = config.scipy
        opts = ScipyRouteOptions(n_brute=b.n_brute, niter=b.niter, local_maxiter=b.local_maxiter)
        sci = fit_by_scipy(b.n_seeds, config.seed, opts, progress=ctx.progress)
    runs = pd.concat([nlp.runs, sci.runs], ignore_index=True)
    params = pd.concat([nlp.params, sci.params], ignore_index=True)
    wall = pd.DataFrame(
        {"route": [NLP, "scipy"], "wall_seconds": [nlp.wall_seconds, sci.wall_seconds]}
    )
    tables |= write_tables(
        ctx,
        {"fit_runs": runs, "fit_params": params, "fit_wall": wall},
        timing={"fit_runs": ["seconds"], "fit_wall": True},
    )
    with ctx.stage("phases"):
        best = best_params(runs, params)
        phases = _phases(config, ctx, seed, best, runs)
        tables |= write_tables(ctx, phases, timing={"fit_summary": ["seconds"]})
    if config.outtakes:
        with ctx.stage("outtakes"):
            tables |= write_tables(ctx, {"outtakes": _outtakes(config, ctx)})
    with ctx.stage("report"):
        report(config, tables, ctx)


def _outtakes(config: Config, ctx: RunContext) -> pd.DataFrame:
    """Fig. 4-9A: the NLP optimum with and without M (half the starts)."""
    rows = []
    for label, w in ctx.progress(
        [("full", CostWeights()), ("without_M", CostWeights(k2=0.0))], "outtake fits"
    ):
        n = max(1, config.nlp_starts // 2)
        out = best_gait(w, n, ctx.rng, config.nlp_max_multiplier, config.nlp_max_iter)
        if out is None:
            ctx.log(f"outtake {label}: no successful solve")
            continue
        r, gait = out
        for k, u in enumerate(FIT_INPUTS):
            rows.append(
                {
                    "fit": label,
                    "u": u,
                    "swing": gait.swing_left[k],
                    "stance": gait.stance_left[k],
                    "cycle": gait.cycle_left[k],
                    "speed": gait.speed_left[k],
                    "objective": r.objective,
                }
            )
    return pd.DataFrame(rows)


def _phases(
    config: Config,
    ctx: RunContext,
    seed: CPGParams,
    best: dict[str, CPGParams],
    runs: pd.DataFrame,
) -> dict[str, pd.DataFrame]:
    """Dense gait sweeps of Table 1 and the best optima, and the fit summary."""
    inputs = np.linspace(0.1, 1.5, config.phase_inputs)
    sweeps, stats = [], []
    for label, p in [("table1", seed), *best.items()]:
        df = gait_sweep(p, inputs, lambda xs, label=label: ctx.progress(xs, f"sweep {label}"))
        df.insert(0, "parameters", label)
        sweeps.append(df)
        stats.append(gait_statistics(df).row(label))
    st = pd.DataFrame(stats)
    summ = (
        runs.groupby(["route", "method"])
        .agg(
            runs=("run", "size"),
            solved=("success", "sum"),
            valid=("valid", "sum"),
            stable=("stable", "sum"),
            best_jc=("validated_jc", "min"),
            median_jc=("validated_jc", "median"),
            seconds=("seconds", "sum"),
            evaluations=("evaluations", "sum"),
        )
        .reset_index()
    )
    return {
        "fit_phases": pd.concat(sweeps, ignore_index=True),
        "fit_phase_statistics": st,
        "fit_summary": summ,
    }
