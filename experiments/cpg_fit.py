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

from typing import Literal

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, Field

from experiments.config import ExperimentConfig
from experiments.cpg_report import (
    SEED_R2,
    gait_figure,
    gait_measurements,
    params_line,
    table1_jc,
)
from experiments.report_tools import Tables, md_table, pyplot, write_tables
from experiments.runner import RunContext
from experiments.targets import report_targets
from ocp.cpg.cost import BOUNDS, FIT_NAMES, CostWeights
from ocp.cpg.gait import gait_statistics, gait_sweep, table1_tables
from ocp.cpg.oscillator import CPGParams
from ocp.cpg.phenomenology import FIT_INPUTS
from solvers.cpg_fit import ROUTE_NLP as NLP
from solvers.cpg_fit import best_gait, best_params, best_rows, fit_by_nlp, fit_by_scipy
from solvers.cpg_scipy import LOCAL_METHODS, ScipyRouteOptions

#: seed: of the best third of 160 optima, how many each local method found
SEED_BEST_THIRD = {"COBYLA": 30, "L-BFGS-B": 1, "Powell": 22, "TNC": 2}


class ScipyBudget(BaseModel):
    """Budget of the seed's route (the seed: 40 seeds x 200 basin-hopping iterations)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    n_seeds: int = Field(1, ge=1, le=100, description="random seeds, 1..100, each runs 4 methods")
    n_brute: int = Field(256, ge=1, le=100_000, description="brute-force points, 1..100000")
    niter: int = Field(3, ge=0, le=1000, description="basin-hopping iterations, 0..1000")
    local_maxiter: int = Field(30, ge=1, le=10_000, description="local iterations, 1..10000")


class Config(ExperimentConfig):
    """A ``cpg_fit`` experiment: the NLP multi-start, the SciPy budget, the phase sweep."""

    kind: Literal["cpg_fit"]
    nlp_starts: int = Field(
        20, ge=1, le=1000, description="IPOPT starts, 1..1000: Table 1 + uniform in the box"
    )
    nlp_max_multiplier: float | None = Field(
        0.9,
        gt=0,
        le=10.0,
        description="bound on the Poincare multiplier of every orbit, in (0, 10] (below 1: "
        "every orbit attracts; None: no bound)",
    )
    nlp_max_iter: int = Field(
        500, ge=1, le=100_000, description="IPOPT iteration limit per start, 1..100000"
    )
    scipy: ScipyBudget = Field(default_factory=ScipyBudget)
    phase_inputs: int = Field(
        57, ge=3, le=1000, description="inputs u in 0.1..1.5 of the dense sweep, 3..1000"
    )
    outtakes: bool = Field(True, description="also fit without M (Fig. 4-9A)")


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
    tables |= write_tables(ctx, {"fit_runs": runs, "fit_params": params, "fit_wall": wall})
    with ctx.stage("phases"):
        best = best_params(runs, params)
        tables |= write_tables(
            ctx, _phases(config, ctx, seed, best, runs, nlp.wall_seconds, sci.wall_seconds)
        )
    if config.outtakes:
        with ctx.stage("outtakes"):
            tables |= write_tables(ctx, {"outtakes": _outtakes(config, ctx)})
    with ctx.stage("report"):
        report(config, tables, ctx)


def report(config: Config, tables: Tables, ctx: RunContext) -> None:
    """Figures and report text from the tables only (``experiments report DIR``)."""
    phases = tables["fit_phases"]
    cases = {NLP: "NLP optimum", "scipy": "SciPy best"}
    report_targets(
        ctx,
        "cpg_fit",
        [
            m
            for route, case in cases.items()
            if route in set(phases.parameters)
            for m in gait_measurements(case, phases[phases.parameters == route])
        ],
    )
    _report_model(config, tables, ctx)
    _report_fit(config, tables, ctx)
    _spread_figure(config, tables, ctx)
    if config.outtakes:
        _report_outtakes(config, tables, ctx)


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
    nlp_wall: float,
    sci_wall: float,
) -> dict[str, pd.DataFrame]:
    """Dense gait sweeps of Table 1 and the best optima, the fit summary and targets."""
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
        "fit_targets": _targets(runs, st, nlp_wall, sci_wall),
    }


def _targets(
    runs: pd.DataFrame, st: pd.DataFrame, nlp_wall: float, sci_wall: float
) -> pd.DataFrame:
    """NLP against SciPy (best Jc, wall time) and the fitted R^2 against the seed's."""
    nlp_ok = runs[(runs.route == NLP) & runs.valid & runs.stable]
    sci = runs[runs.route == "scipy"]
    best_nlp = float(nlp_ok.validated_jc.min()) if len(nlp_ok) else np.nan
    best_sci = float(sci.validated_jc.min()) if len(sci) else np.nan
    fitted = st.set_index("parameters")
    r2 = fitted.loc[NLP] if NLP in fitted.index else None
    yes = {True: "met", False: "**missed**"}
    return pd.DataFrame(
        [
            {
                "target": "NLP best Jc <= SciPy best Jc",
                "ours": f"{best_nlp:.3g} vs {best_sci:.3g}",
                "status": yes[bool(best_nlp <= best_sci)],
            },
            {
                "target": "NLP wall < SciPy wall",
                "ours": f"{nlp_wall:.1f} s vs {sci_wall:.1f} s",
                "status": yes[bool(nlp_wall < sci_wall)],
            },
            {
                "target": f"fitted R^2 swing >= {SEED_R2} (walking range)",
                "ours": f"{r2.r2_swing:.5f}" if r2 is not None else "no NLP optimum",
                "status": yes[bool(r2 is not None and r2.r2_swing >= SEED_R2)],
            },
            {
                "target": f"fitted R^2 stance >= {SEED_R2} (walking range)",
                "ours": f"{r2.r2_stance:.5f}" if r2 is not None else "no NLP optimum",
                "status": yes[bool(r2 is not None and r2.r2_stance >= SEED_R2)],
            },
        ]
    )


def _report_model(config: Config, tables: Tables, ctx: RunContext) -> None:
    jc = table1_jc(tables, "periodic")
    ctx.report(
        f"## Model\n\nSeed Table 1 (`ocp/data/cpg_params.csv`): "
        f"{params_line(tables['table1_params'].iloc[0])}. "
        f"Its Jc (eq. 4-4, steady walking orbit) here: {jc.Jc:.4g} "
        f"(H {jc.H:.3g}, M {jc.M:.3g}, O {jc.O:.3g}, C {jc.C:.3g}). "
        "Search box: " + ", ".join(f"{n} {BOUNDS[n]}" for n in FIT_NAMES) + "."
    )


def _report_fit(config: Config, tables: Tables, ctx: RunContext) -> None:
    runs, params, st = tables["fit_runs"], tables["fit_params"], tables["fit_phase_statistics"]
    if NLP in set(st.parameters):
        phases = tables["fit_phases"]
        gait_figure(ctx, "fig4_2_fitted_nlp", phases[phases.parameters == NLP], "NLP optimum")
    wall = tables["fit_wall"].set_index("route").wall_seconds
    nlp_wall, sci_wall = float(wall[NLP]), float(wall["scipy"])
    # the seed's "best third" statistic beside ours (SciPy route)
    sci = runs[runs.route == "scipy"]
    third = sci[sci.validated_jc <= sci.validated_jc.quantile(1 / 3)] if len(sci) else sci
    counts = third.method.value_counts()
    bt = pd.DataFrame(
        [
            {"method": m, "ours": int(counts.get(m, 0)), "seed (of 160)": SEED_BEST_THIRD[m]}
            for m in LOCAL_METHODS
        ]
    )
    pnames = list(FIT_NAMES)
    table1 = tables["table1_params"].iloc[0]
    ptab = pd.DataFrame(
        [{"parameters": "table1 (seed)", **{n: table1[n] for n in pnames}}]
        + [
            {"parameters": route, **{n: params.loc[k, n] for n in pnames}}
            for route, k in best_rows(runs).items()
        ]
    )
    b = config.scipy
    ctx.report(f"""## Fit: CasADi NLP multi-start vs the seed's SciPy route

NLP: {config.nlp_starts} IPOPT starts (Table 1 and uniform in the box), orbits constrained
to Poincare multiplier <= {config.nlp_max_multiplier}; wall {nlp_wall:.1f} s including the
declaration. SciPy: {b.n_seeds} seed(s) x 4 local methods, brute force {b.n_brute} points,
basin hopping niter = {b.niter}, local maxiter = {b.local_maxiter}; wall {sci_wall:.1f} s
(the seed: 40 seeds x 200 iterations). Every optimum is replayed by the simulator
(`valid`: the NLP's mode sequence and event times occur, to 1e-6 s; `validated_jc`: Jc
recomputed from the simulation; `stable`: all six orbits attract). Failed solves are
counted in `solved`.

{md_table(tables["fit_summary"])}

### The fit's own targets (table `fit_targets`)

{md_table(tables["fit_targets"])}

### Fitted phases against Halbertsma (Fig. 4-2), dense sweep of {config.phase_inputs} inputs

R^2 over the inputs whose cycle lies in Halbertsma's walking range (Tc 0.57..1.91 s); the
seed reports about {SEED_R2} for phases and r^2 = {SEED_R2} for V(u) (Fig. 4-5).

{md_table(st)}

{md_table(ptab)}

### Which SciPy local method finds the best third of the optima

{md_table(bt)}
""")


def _spread_figure(config: Config, tables: Tables, ctx: RunContext) -> None:
    """Fig. 4-4: parameter spread of the best third of the valid optima, per method."""
    plt = pyplot()
    runs, params, table1 = tables["fit_runs"], tables["fit_params"], tables["table1_params"]
    good = params.join(
        runs[["method", "validated_jc", "valid"]].rename(columns={"method": "label"})
    )
    good = good[good.valid & (good.validated_jc <= good.validated_jc.quantile(1 / 3) + 1e-12)]
    fig, axes = plt.subplots(1, len(FIT_NAMES) + 1, figsize=(16, 3.5))
    for ax, name in zip(axes, [*FIT_NAMES, "validated_jc"], strict=True):
        g = good.groupby("label")[name].agg(["mean", "std"]).reset_index()
        ax.errorbar(range(len(g)), g["mean"], yerr=g["std"].fillna(0), fmt="o")
        ax.set_xticks(range(len(g)), g["label"], rotation=90, fontsize=6)
        if name in BOUNDS:
            ax.set_ylim(*BOUNDS[name])
            ax.axhline(table1[name].iloc[0], c="k", lw=0.6)
        ax.set_title(name, fontsize=8)
    fig.tight_layout()
    ctx.add_figure("fig4_4_parameter_spread", fig)


def _report_outtakes(config: Config, tables: Tables, ctx: RunContext) -> None:
    ctx.report(
        "## Outtake (Fig. 4-9A): the optimum without M\n\nThe seed: without M the "
        "optimum is the trivial slow walk. Ours, speeds per input:\n\n"
        + md_table(tables["outtakes"])
    )
