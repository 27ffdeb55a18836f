"""Experiment kind ``cpg_analysis``: the seed's chapter-4 CPG analysed (docs/spec.md, section 3).

Analyses (each optional, in this order; the science is in ``ocp.cpg``):

- ``phenomenology``: Table 1 gait against Halbertsma and Goslow (Fig. 4-2), the velocity
  hypothesis V(u) with its linear r^2 (Fig. 4-5), Poincare multipliers of the orbits
  (``ocp.cpg.gait``).
- ``precision``: event-time error against a 40-digit reference and CPU time per step
  cycle of analytic, Maclaurin 2..9 and RK4 (Fig. 4-3), near the optimum (1%) and
  across the fit box; the analytic/RK4 speed-up at the seed's 1 ms and at equal error
  (``ocp.cpg.precision``).
- ``throughput``: vectorized first-cycle evaluation of 10^5 parameter sets.
- ``sensitivity``: Jc of 10^5 samples at 1% and 10% perturbation of Table 1.
- ``asymmetry``: uncoupled gains and intrinsic weights varied +-33% (Fig. 4-6/4-7)
  (these three: ``ocp.cpg.sensitivity``).

Each analysis ``_<name>`` returns its tables; :func:`report` draws the figures and writes
the text from the saved tables and the config alone (``experiments report DIR``), and
``run`` ends by calling it on the tables it wrote.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from experiments.core.context import RunContext
from experiments.kinds.cpg_analysis.config import Config
from experiments.kinds.cpg_analysis.report import report
from experiments.kinds.cpg_analysis.targets import THROUGHPUT_SECONDS
from experiments.reporting.tools import write_tables
from ocp.cpg.gait import (
    first_cycle_phases,
    gait_sweep,
    input_for_cycle,
    table1_tables,
)
from ocp.cpg.oscillator import CPGParams
from ocp.cpg.precision import precision_study
from ocp.cpg.sensitivity import (
    asymmetry_factors,
    asymmetry_study,
    asymmetry_summary,
    sensitivity_study,
    throughput_study,
)

#: bins of the sensitivity histogram (table ``sensitivity_histogram``)
HIST_BINS = 100


#: the wall-time content of the analyses' tables (``experiments compare --ignore-timing``)
TIMING: dict[str, bool | list[str]] = {
    "precision": ["cpu_seconds", "x_analytic_cpu"],
    "precision_summary": ["cpu_ms", "x_analytic_cpu"],
    "precision_speedup": True,
    "throughput": True,
    "sensitivity": ["seconds", "periodic_seconds"],
}


def run(config: Config, ctx: RunContext) -> None:
    """Run the selected analyses, write their tables, then :func:`report` on them."""
    seed = CPGParams.from_seed_table()
    tables = write_tables(ctx, table1_tables(seed, ("periodic", "first")))
    for name in config.analyses:
        with ctx.stage(name):
            tables |= write_tables(ctx, globals()[f"_{name}"](config, ctx, seed), TIMING)
    with ctx.stage("report"):
        report(config, tables, ctx)


def _phenomenology(config: Config, ctx: RunContext, seed: CPGParams) -> dict[str, pd.DataFrame]:
    inputs = np.linspace(0.1, 1.5, config.velocity_inputs)
    df = gait_sweep(seed, inputs, lambda xs: ctx.progress(xs, "Table 1 gait"))
    return {"gait_seed": pd.concat([df, first_cycle_phases(seed, inputs)], axis=1)}


def _precision(config: Config, ctx: RunContext, seed: CPGParams) -> dict[str, pd.DataFrame]:
    u = input_for_cycle(seed, config.precision_cycle)
    n = config.precision_sets
    with ctx.progress_bar("precision sets", 2 * n) as bar:
        study = precision_study(seed, u, n, ctx.rng, config.reference_digits, bar.advance)
    return {
        "precision": study.runs,
        "precision_summary": study.summary,
        "precision_speedup": study.speedup,
        "precision_sets": study.sets,
    }


def _throughput(config: Config, ctx: RunContext, seed: CPGParams) -> dict[str, pd.DataFrame]:
    n = config.throughput_sets
    df = throughput_study(
        seed, n, ctx.rng, progress=lambda xs: ctx.progress(xs, "throughput levels")
    )
    df.insert(3, "target_seconds", THROUGHPUT_SECONDS * n / 1e5)
    return {"throughput": df}


def _sensitivity(config: Config, ctx: RunContext, seed: CPGParams) -> dict[str, pd.DataFrame]:
    df, hist = sensitivity_study(
        seed,
        config.sensitivity_sets,
        ctx.rng,
        config.sensitivity_periodic_sets,
        bins=HIST_BINS,
        progress=lambda xs: ctx.progress(xs, "sensitivity levels"),
    )
    return {"sensitivity": df, "sensitivity_histogram": hist}


def _asymmetry(config: Config, ctx: RunContext, seed: CPGParams) -> dict[str, pd.DataFrame]:
    factors = asymmetry_factors(config.asym_span, config.asym_grid)
    df = asymmetry_study(
        seed, factors, config.hip_width, progress=lambda xs: ctx.progress(xs, "asymmetry grid")
    )
    return {"asymmetry": df, "asymmetry_summary": asymmetry_summary(df)}


# ----------------------------------------------------------------------------- reports
