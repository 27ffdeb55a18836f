"""Experiment kind ``cpg_fit``: fitting the CPG to cat walking (docs/spec.md, section 3.7).

The cost Jc of eq. 4-4 over the six inputs u = 0.1..1.5, minimised by two routes side by
side, each optimum validated by the event simulator:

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

import time
from typing import Literal

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, PositiveInt

from experiments.config import ExperimentConfig
from experiments.cpg_common import (
    SEED_R2,
    Tables,
    gait_figure,
    gait_statistics,
    gait_sweep,
    md_table,
    params_line,
    table1_jc,
    table1_tables,
    write_tables,
)
from experiments.runner import RunContext
from ocp.cpg.oscillator import CPGParams, periodic_cycle
from ocp.cpg.phenomenology import FIT_INPUTS
from problems.cpg_fit import (
    BOUNDS,
    FIT_NAMES,
    CostWeights,
    cost_jc,
    cpg_fit_nlp,
    fit_bounds,
    params_from_fit_vector,
    simulate_gait,
    validate,
)
from solvers.cpg_scipy import LOCAL_METHODS, ScipyRouteOptions, scipy_route
from solvers.multistart import multistart_nlp

NLP = "nlp_ipopt"
#: seed: of the best third of 160 optima, how many each local method found
SEED_BEST_THIRD = {"COBYLA": 30, "L-BFGS-B": 1, "Powell": 22, "TNC": 2}


class ScipyBudget(BaseModel):
    """Budget of the seed's route (the seed: 40 seeds x 200 basin-hopping iterations)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    n_seeds: PositiveInt = Field(1, description="random seeds, each runs the 4 local methods")
    n_brute: PositiveInt = Field(256, description="brute-force (Latin hypercube) points")
    niter: int = Field(3, ge=0, description="basin-hopping iterations per seed and method")
    local_maxiter: PositiveInt = Field(30, description="iterations of each local minimiser")


class Config(ExperimentConfig):
    kind: Literal["cpg_fit"]
    nlp_starts: PositiveInt = Field(20, description="IPOPT starts: Table 1 + uniform in the box")
    nlp_max_multiplier: PositiveFloat | None = Field(
        0.9, description="bound on the Poincare multiplier of every orbit (None: no bound)"
    )
    nlp_max_iter: PositiveInt = Field(
        500, description="IPOPT iteration limit per start (a start hitting it counts as failed)"
    )
    scipy: ScipyBudget = Field(default_factory=ScipyBudget)
    phase_inputs: int = Field(
        57, ge=3, description="inputs u in 0.1..1.5 of the dense sweep for R^2 vs Halbertsma"
    )
    outtakes: bool = Field(True, description="also fit without M (Fig. 4-9A)")


def run(config: Config, ctx: RunContext) -> None:
    """Both routes, validation, fitted phases, outtake; then :func:`report` on the tables."""
    seed = CPGParams.from_seed_table()
    tables = write_tables(ctx, table1_tables(seed, ("periodic",)))
    with ctx.stage("nlp"):
        nlp_rows, nlp_params, nlp_wall = _nlp_route(config, ctx)
    with ctx.stage("scipy"):
        sci_rows, sci_params, sci_wall = _scipy_route(config, ctx)
    runs = pd.DataFrame(nlp_rows + sci_rows)
    params = pd.DataFrame(nlp_params + sci_params)
    wall = pd.DataFrame({"route": [NLP, "scipy"], "wall_seconds": [nlp_wall, sci_wall]})
    tables |= write_tables(ctx, {"fit_runs": runs, "fit_params": params, "fit_wall": wall})
    with ctx.stage("phases"):
        best = _best_params(runs, params)
        tables |= write_tables(ctx, _phases(config, ctx, seed, best, runs, nlp_wall, sci_wall))
    if config.outtakes:
        with ctx.stage("outtakes"):
            tables |= write_tables(ctx, {"outtakes": _outtakes(config, ctx)})
    with ctx.stage("report"):
        report(config, tables, ctx)


def report(config: Config, tables: Tables, ctx: RunContext) -> None:
    """Figures and report text from the tables only (``experiments report DIR``)."""
    _report_model(config, tables, ctx)
    _report_fit(config, tables, ctx)
    _spread_figure(config, tables, ctx)
    if config.outtakes:
        _report_outtakes(config, tables, ctx)


# ---------------------------------------------------------------------------- the routes


def _ipopt_options(config: Config) -> dict:
    return {"ipopt": {"max_iter": config.nlp_max_iter}}


def _nlp_route(config: Config, ctx: RunContext) -> tuple[list[dict], list[dict], float]:
    t0 = time.perf_counter()
    fit = cpg_fit_nlp(max_multiplier=config.nlp_max_multiplier)
    lo, hi = fit_bounds()
    starts = [fit.program.x0]  # Table 1
    starts += [
        fit.start(params_from_fit_vector(ctx.rng.uniform(lo, hi)))
        for _ in range(config.nlp_starts - 1)
    ]
    results = multistart_nlp(
        fit.program, ctx.progress(starts, "NLP starts"), options=_ipopt_options(config)
    )
    wall = time.perf_counter() - t0  # declaration, starts and all solves
    rows, prow = [], []
    for k, r in enumerate(ctx.progress(results, "validate NLP optima")):
        v = validate(fit, r.x, r.objective) if r.success else None
        rows.append(
            {
                "route": NLP,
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
        prow.append(
            {
                "route": NLP,
                "run": k,
                **dict(zip(FIT_NAMES, fit.program.unpack(r.x)["theta"], strict=True)),
            }
        )
    failed = sum(not r.success for r in results)
    ctx.log(f"NLP: {len(results)} starts, {failed} failed solves, {wall:.1f} s wall")
    return rows, prow, wall


def _scipy_route(config: Config, ctx: RunContext) -> tuple[list[dict], list[dict], float]:
    lo, hi = fit_bounds()

    def cost(z: np.ndarray) -> float:
        return cost_jc(params_from_fit_vector(z)).total

    b = config.scipy
    opts = ScipyRouteOptions(n_brute=b.n_brute, niter=b.niter, local_maxiter=b.local_maxiter)
    rows, prow = [], []
    t0 = time.perf_counter()
    for s in ctx.progress(range(b.n_seeds), "SciPy seeds (4 local methods each)"):
        for r in scipy_route(cost, lo, hi, seed=config.seed + s, options=opts):
            p = params_from_fit_vector(r.x)
            mults = [periodic_cycle(p, float(u)).multiplier for u in FIT_INPUTS]
            rows.append(
                {
                    "route": "scipy",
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
            prow.append({"route": "scipy", "run": s, **dict(zip(FIT_NAMES, r.x, strict=True))})
    return rows, prow, time.perf_counter() - t0


def _best_rows(runs: pd.DataFrame) -> dict[str, int]:
    """Row of the lowest validated Jc per route (NLP: valid and stable optima only)."""
    out = {}
    for route, ok in ((NLP, runs.valid & runs.stable), ("scipy", runs.valid)):
        sub = runs[(runs.route == route) & ok & np.isfinite(runs.validated_jc)]
        if len(sub):
            out[route] = int(sub.validated_jc.idxmin())
    return out


def _best_params(runs: pd.DataFrame, params: pd.DataFrame) -> dict[str, CPGParams]:
    """The parameters of :func:`_best_rows`."""
    return {
        route: params_from_fit_vector(params.loc[k, list(FIT_NAMES)].to_numpy(float))
        for route, k in _best_rows(runs).items()
    }


# ------------------------------------------------------------------ phases and targets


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


# ----------------------------------------------------------------------------- reporting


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
            for route, k in _best_rows(runs).items()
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

### Targets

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
    import matplotlib.pyplot as plt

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


def _outtakes(config: Config, ctx: RunContext) -> pd.DataFrame:
    """Fig. 4-9A: the NLP optimum with and without M (half the starts)."""
    rows = []
    lo, hi = fit_bounds()
    for label, w in ctx.progress(
        [("full", CostWeights()), ("without_M", CostWeights(k2=0.0))], "outtake fits"
    ):
        fit = cpg_fit_nlp(weights=w, max_multiplier=config.nlp_max_multiplier)
        starts = [fit.program.x0] + [
            fit.start(params_from_fit_vector(ctx.rng.uniform(lo, hi)))
            for _ in range(max(1, config.nlp_starts // 2) - 1)
        ]
        res = [
            r
            for r in multistart_nlp(fit.program, starts, options=_ipopt_options(config))
            if r.success
        ]
        if not res:
            ctx.log(f"outtake {label}: no successful solve")
            continue
        r = min(res, key=lambda r: r.objective)
        ys = np.array([fit.program.unpack(r.x)[f"cycle_{k}"][2] for k in range(fit.inputs.size)])
        gait = simulate_gait(fit.params(r.x), y_guess=ys)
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


def _report_outtakes(config: Config, tables: Tables, ctx: RunContext) -> None:
    ctx.report(
        "## Outtake (Fig. 4-9A): the optimum without M\n\nThe seed: without M the "
        "optimum is the trivial slow walk. Ours, speeds per input:\n\n"
        + md_table(tables["outtakes"])
    )
