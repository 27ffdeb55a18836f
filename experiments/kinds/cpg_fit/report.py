"""The report of the ``cpg_fit`` kind, drawn from the saved tables alone
(``experiments report DIR`` rebuilds exactly what a run wrote)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from experiments.core.context import RunContext
from experiments.kinds.cpg_fit.config import Config
from experiments.kinds.cpg_fit.targets import TARGETS
from experiments.reporting.cpg import (
    SEED_R2,
    gait_figure,
    gait_measurements,
    params_line,
    table1_jc,
)
from experiments.reporting.targets import Measurement, report_targets
from experiments.reporting.tools import Tables, md_table, pyplot
from ocp.cpg.cost import BOUNDS, FIT_NAMES
from solvers.cpg_fit import ROUTE_NLP as NLP
from solvers.cpg_fit import best_rows
from solvers.cpg_scipy import LOCAL_METHODS

#: seed: of the best third of 160 optima, how many each local method found
SEED_BEST_THIRD = {"COBYLA": 30, "L-BFGS-B": 1, "Powell": 22, "TNC": 2}


def report(config: Config, tables: Tables, ctx: RunContext) -> None:
    """Figures and report text from the tables only (``experiments report DIR``)."""
    phases = tables["fit_phases"]
    cases = {NLP: "NLP optimum", "scipy": "SciPy best"}
    gait = [
        m
        for route, case in cases.items()
        if route in set(phases.parameters)
        for m in gait_measurements(case, phases[phases.parameters == route])
    ]
    report_targets(ctx, TARGETS, gait + route_measurements(tables))
    _report_model(config, tables, ctx)
    _report_fit(config, tables, ctx)
    _spread_figure(config, tables, ctx)
    if config.outtakes:
        _report_outtakes(config, tables, ctx)


def route_measurements(tables: Tables) -> list[Measurement]:
    """The NLP route against the seed's SciPy route: the ratios of the best validated Jc
    (valid, stable optima of the NLP; every SciPy optimum) and of the wall times."""
    runs = tables["fit_runs"]
    nlp_ok = runs[(runs.route == NLP) & runs.valid & runs.stable]
    sci = runs[runs.route == "scipy"]
    best_nlp = float(nlp_ok.validated_jc.min()) if len(nlp_ok) else np.nan
    best_sci = float(sci.validated_jc.min()) if len(sci) else np.nan
    wall = tables["fit_wall"].set_index("route").wall_seconds
    return [
        Measurement("nlp_vs_scipy_jc", best_nlp / best_sci, "NLP best / SciPy best"),
        Measurement("nlp_vs_scipy_wall", float(wall[NLP]) / float(wall["scipy"]), "NLP / SciPy"),
    ]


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
