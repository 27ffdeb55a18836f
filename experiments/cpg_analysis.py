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

from typing import Literal

import numpy as np
import pandas as pd
from pydantic import Field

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
from experiments.targets import Measurement, report_targets
from ocp.cpg.gait import (
    first_cycle_phases,
    gait_statistics,
    gait_sweep,
    input_for_cycle,
    table1_tables,
)
from ocp.cpg.oscillator import CPGParams
from ocp.cpg.phenomenology import FIT_INPUTS
from ocp.cpg.precision import RK4_STEPS, precision_study
from ocp.cpg.sensitivity import (
    ASYMMETRY_FAMILIES,
    asymmetry_factors,
    asymmetry_study,
    asymmetry_summary,
    sensitivity_study,
    throughput_study,
)

Analysis = Literal["phenomenology", "precision", "throughput", "sensitivity", "asymmetry"]
SPEEDUP_TARGET = 10.0
THROUGHPUT_TARGET_S = 5.0
#: bins of the sensitivity histogram (table ``sensitivity_histogram``)
HIST_BINS = 100


class Config(ExperimentConfig):
    """A ``cpg_analysis`` experiment: which analyses, and the size of each."""

    kind: Literal["cpg_analysis"]
    analyses: list[Analysis] = Field(
        default_factory=lambda: [
            "phenomenology",
            "precision",
            "throughput",
            "sensitivity",
            "asymmetry",
        ]
    )
    velocity_inputs: int = Field(10, ge=3, le=1000, description="inputs u in 0.1..1.5, 3..1000")
    precision_sets: int = Field(30, ge=1, le=1000, description="sets per precision family, 1..1000")
    precision_cycle: float = Field(
        1.25,
        ge=0.57,
        le=1.91,
        description="step period (s) of the precision study, in Halbertsma's walking range "
        "0.57..1.91 s: the seed's 1.25 s sets u",
    )
    reference_digits: int = Field(40, ge=20, le=100, description="digits of the reference, 20..100")
    throughput_sets: int = Field(
        100_000, ge=1, le=1_000_000, description="sets of the batch, 1..10^6 (about 1 kB each)"
    )
    sensitivity_sets: int = Field(
        100_000, ge=1, le=200_000, description="samples per perturbation level, 1..200000"
    )
    sensitivity_periodic_sets: int = Field(
        5_000,
        ge=0,
        le=100_000,
        description="samples per level for the periodic-orbit Jc, 0..100000 (0: skip)",
    )
    asym_grid: int = Field(7, ge=1, le=51, description="grid points per side, 1..51, odd keeps 1.0")
    asym_span: float = Field(
        0.33, gt=0, le=0.5, description="relative variation of each side, in (0, 0.5]"
    )
    hip_width: float = Field(
        0.5, gt=0, le=5.0, description="L of eq. 4-5/4-6 in m, in (0, 5] (see docs)"
    )


def run(config: Config, ctx: RunContext) -> None:
    """Run the selected analyses, write their tables, then :func:`report` on them."""
    seed = CPGParams.from_seed_table()
    tables = write_tables(ctx, table1_tables(seed, ("periodic", "first")))
    for name in config.analyses:
        with ctx.stage(name):
            tables |= write_tables(ctx, globals()[f"_{name}"](config, ctx, seed))
    with ctx.stage("report"):
        report(config, tables, ctx)


def report(config: Config, tables: Tables, ctx: RunContext) -> None:
    """Figures and report text from the tables only (``experiments report DIR``)."""
    report_targets(ctx, "cpg_analysis", target_measurements(tables))
    ctx.report(
        "## Model\n\nSeed Table 1 (`ocp/data/cpg_params.csv`): "
        f"{params_line(tables['table1_params'].iloc[0])}."
    )
    for name in config.analyses:
        globals()[f"_report_{name}"](config, tables, ctx)


def target_measurements(tables: Tables) -> list[Measurement]:
    """The seed targets of ``cpg_analysis`` measured on the tables of the analyses run:
    Fig. 4-2/4-5 on the Table 1 sweep (``gait_seed``), Fig. 4-6/4-7 on
    ``asymmetry_summary`` (the largest alpha and the smallest turn over the families).

    Parameters
    ----------
    tables
        The run's tables; an analysis not run leaves its targets not measured.

    Returns
    -------
    list of Measurement
        One per target and case.
    """
    out = []
    if "gait_seed" in tables:
        out += gait_measurements("Table 1", tables["gait_seed"])
    if "asymmetry_summary" in tables:
        summary = tables["asymmetry_summary"]
        if len(summary):
            top = summary.loc[summary.alpha_max.idxmax()]
            tight = summary.loc[summary.min_turn_diameter_m.idxmin()]
            out += [
                Measurement(
                    "alpha_max",
                    float(top.alpha_max),
                    f"{top.family}",
                    f"over the grid points with Jc <= 0.1 ({int(top.points)} in this family)",
                ),
                Measurement(
                    "turn_diameter",
                    float(tight.min_turn_diameter_m),
                    f"{tight.family}",
                    f"heading change up to {float(tight.max_heading_deg):.1f} deg per step",
                ),
            ]
    return out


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
    df.insert(3, "target_seconds", THROUGHPUT_TARGET_S * n / 1e5)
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


def _report_phenomenology(config: Config, tables: Tables, ctx: RunContext) -> None:
    df = tables["gait_seed"]
    s = gait_statistics(df)
    jc, jc_first = table1_jc(tables, "periodic"), table1_jc(tables, "first")
    ctx.report(f"""## Phenomenology (Fig. 4-2, 4-5)

Table 1, steady walking orbit (fixed point of the Poincare map), u = 0.1..1.5:

| quantity | ours | seed |
| --- | --- | --- |
| R^2 swing vs Halbertsma (Tc in 0.57..1.91 s, {s.n_walking} inputs) | {s.r2_swing:.4f} | ~{SEED_R2} |
| R^2 stance vs Halbertsma | {s.r2_stance:.4f} | ~{SEED_R2} |
| velocity hypothesis V = a u + b | a = {s.velocity_slope:.3f}, b = {s.velocity_intercept:.3f}, r^2 = {s.r2_velocity:.4f} | r^2 = {SEED_R2} |
| Jc (periodic cycle) H, M, O, C | {jc.Jc:.4g} ({jc.H:.3g}, {jc.M:.3g}, {jc.O:.3g}, {jc.C:.3g}) | - |
| Jc (seed's first cycle from x0) | {jc_first.Jc:.4g} | - |
| Poincare multiplier at u = 0.1 / 1.5 | {df["multiplier"].iloc[0]:.3f} / {df["multiplier"].iloc[-1]:.3f} | - |

A multiplier above 1 means the walking orbit exists but repels transients. The fitted
parameters (`cpg_fit.yaml`) meet R^2 >= 0.999; Table 1 does not reach it for the swing.
""")  # noqa: E501
    gait_figure(ctx, "fig4_2_fig4_5", df, "Table 1")


def _report_precision(config: Config, tables: Tables, ctx: RunContext) -> None:
    summ, speed, sets = (
        tables[n] for n in ("precision_summary", "precision_speedup", "precision_sets")
    )
    u, n = float(sets.u.iloc[0]), config.precision_sets
    skipped = {str(f): int(k) for f, k in zip(sets.family, sets.skipped, strict=True)}
    near = summ[summ.family == "near_optimum_1pct"]
    feas = summ[summ.family == "feasible_range"]
    cols = ["variant", "rms_error_s", "failed", "cpu_ms", "x_analytic_cpu"]
    eq = speed[(speed.family == "near_optimum_1pct") & (speed.comparison == "equal_error")]
    met = bool(len(eq) and eq.speedup.min() >= SPEEDUP_TARGET)
    ctx.report(f"""## Precision against CPU time (Fig. 4-3)

Input u = {u:.4f}: the Table 1 steady cycle lasts {config.precision_cycle} s (the seed's CPU
figure is for a full step period of 1.25 s). Error = RMS of the four first-cycle phase
durations against a {config.reference_digits}-digit reference (`ocp/cpg/reference.py`:
decimal matrix exponential of the augmented system, Newton-refined event times). CPU =
best-of-3 wall time of one `step_cycle(steady=False)` call (Python, one core); `x
analytic` = median over sets of the per-set ratio to the analytic solver (same set, same
minute). Sets kept: {n} per family (skipped: {skipped}).

### Speed-up of the analytic solution over RK4

Target: >= {SPEEDUP_TARGET:g}x at equal error, near the optimum: {"met" if met else "**missed**"}.

`equal_error`: the cheapest RK4 step whose median error is at most the analytic one; when
no step on the grid {RK4_STEPS} gets there (RK4's rounding floor), the most precise RK4
step, which is then still less precise than the analytic solution. `target_1e-x`: the
cheapest RK4 variant (either interpolation) within that error.

{md_table(speed)}

### Near the optimum (1% perturbation)

{md_table(near[cols])}

### Across the fit box (uniform)

{md_table(feas[cols])}
""")
    _precision_figure(ctx, summ)


def _precision_figure(ctx: RunContext, summ: pd.DataFrame) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(1, 3, figsize=(15, 4))
    for k, (fam, s) in enumerate(summ.groupby("family", sort=False)):
        for interp, style in (("linear", "b.-"), ("hermite", "c.-")):
            sub = s[(s.method == "rk4") & (s.interpolation == interp)]
            ax[k].loglog(sub.knob, sub.rms_error_s, style, label=f"RK4, {interp} events")
        for _, r in s[s.method == "maclaurin"].iterrows():
            ax[k].axhline(r.rms_error_s, color="gray", lw=0.6)
            ax[k].text(2e-5, r.rms_error_s, str(int(r.knob)), fontsize=7, color="gray")
        ax[k].axhline(
            float(s[s.variant == "analytic"].rms_error_s.iloc[0]), c="r", label="analytic"
        )
        ax[k].axvline(1e-3, ls="--", c="k")
        ax[k].set(xlabel="RK4 dt (s)", ylabel="median RMS event error (s)", title=fam)
        ax[k].legend(fontsize=7)
        if k == 0:
            ax[2].bar(s.variant, s.cpu_ms)
    ax[2].set_yscale("log")
    ax[2].set(ylabel="CPU ms per step cycle", title="Fig. 4-3C (near optimum)")
    ax[2].tick_params(axis="x", rotation=90, labelsize=6)
    fig.tight_layout()
    ctx.add_figure("fig4_3_precision", fig)


def _report_throughput(config: Config, tables: Tables, ctx: RunContext) -> None:
    df = tables["throughput"]
    met = bool((df.seconds <= df.target_seconds).all())
    ctx.report(
        "## Vectorized evaluation\n\nFirst step cycle (seed's algorithm) of "
        f"{config.throughput_sets} parameter sets at u = 1 in one numpy batch, one "
        f"process (target: 10^5 sets in <= {THROUGHPUT_TARGET_S:g} s on 2 cores: "
        f"{'met' if met else '**missed**'}):\n\n" + md_table(df)
    )


def _report_sensitivity(config: Config, tables: Tables, ctx: RunContext) -> None:
    df, hist = tables["sensitivity"], tables["sensitivity_histogram"]
    n, k = config.sensitivity_sets, FIT_INPUTS.size
    ref_jc = float(df.jc_seed_first_cycle.iloc[0])
    periodic_jc = table1_jc(tables, "periodic").Jc
    ctx.report(
        "## Sensitivity (10^5 samples, normal 1% and 10% around Table 1)\n\n"
        f"Seed's first step cycle at the six inputs ({n * k} batch rows per level); "
        "Jc of eq. 4-4 on those first cycles (Table 1 itself: "
        f"{ref_jc:.4g}); `periodic_*`: Jc on the symmetric walking orbit "
        f"(vectorized fixed point; Table 1: {periodic_jc:.4g}) for the first "
        f"{config.sensitivity_periodic_sets} samples.\n\n" + md_table(df)
    )
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    for scale, h in hist.groupby("perturbation", sort=False):
        edges = np.append(h.bin_left.to_numpy(), h.bin_right.iloc[-1])
        ax.hist(h.bin_left, bins=edges, weights=h.density, histtype="step", label=f"{scale:.0%}")
    ax.axvline(ref_jc, c="k", lw=0.8)
    ax.set(xlabel="Jc (first cycle)", ylabel="density", xscale="log")
    ax.legend()
    fig.tight_layout()
    ctx.add_figure("sensitivity_jc", fig)


def _report_asymmetry(config: Config, tables: Tables, ctx: RunContext) -> None:
    df, summ = tables["asymmetry"], tables["asymmetry_summary"]
    factors, mid = asymmetry_factors(config.asym_span, config.asym_grid), FIT_INPUTS.size // 2
    ctx.report(f"""## Asymmetry and steering (Fig. 4-6, 4-7)

Left and right factors in {factors[0]:.2f}..{factors[-1]:.2f} on the named parameters of
the uncoupled model (`UncoupledCPGParams`), steady walking orbit per input. In a
phase-locked orbit both limbs share one cycle duration, so Goslow(Tc) cannot tell the
limbs apart; each limb's speed is therefore Goslow at the cycle duration that Halbertsma
assigns to its own stance, Tc = (stance + 0.168) / 0.9062. alpha = V_left / V_right at
u = {FIT_INPUTS[mid]:.2f}, L = {config.hip_width} m, Jc without M and C (seed). Where no
periodic walking orbit exists (other mode sequences, e.g. double stepping) the last
cycle of the iterated steady state is used. Grid points with Jc <= 0.1 (`locked`: of
them, those with a phase-locked walking orbit at all six inputs):

{md_table(summ)}

Seed: alpha up to 1.1-1.2, turn diameter about 10 m, 10-20 deg per step.
""")
    plt = pyplot()
    fig, axes = plt.subplots(2, len(ASYMMETRY_FAMILIES), figsize=(18, 6))
    ext = [factors[0], factors[-1], factors[0], factors[-1]]
    for c, fam in enumerate(ASYMMETRY_FAMILIES):
        sub = df[df.family == fam]
        for r, (col, cmap) in enumerate((("alpha", "coolwarm"), ("jc", "viridis"))):
            m = sub.pivot(index="factor_left", columns="factor_right", values=col)
            im = axes[r, c].imshow(m.values, origin="lower", extent=ext, cmap=cmap)
            fig.colorbar(im, ax=axes[r, c])
            axes[r, c].set(title=f"{col}, {fam}", xlabel="right factor", ylabel="left factor")
    fig.tight_layout()
    ctx.add_figure("fig4_6_fig4_7_asymmetry", fig)
