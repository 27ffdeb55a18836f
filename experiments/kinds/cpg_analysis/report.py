"""The report of the ``cpg_analysis`` kind, drawn from the saved tables alone
(``experiments report DIR`` rebuilds exactly what a run wrote)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from experiments.core.context import RunContext
from experiments.kinds.cpg_analysis.config import Config
from experiments.kinds.cpg_analysis.targets import TARGETS, THROUGHPUT_SECONDS
from experiments.reporting.cpg import (
    SEED_R2,
    gait_figure,
    gait_measurements,
    params_line,
    table1_jc,
)
from experiments.reporting.targets import Measurement, find_target, report_targets
from experiments.reporting.tools import Tables, md_table, pyplot
from ocp.cpg.gait import (
    gait_statistics,
)
from ocp.cpg.phenomenology import FIT_INPUTS
from ocp.cpg.precision import RK4_STEPS
from ocp.cpg.sensitivity import (
    ASYMMETRY_FAMILIES,
    asymmetry_factors,
)


def report(config: Config, tables: Tables, ctx: RunContext) -> None:
    """Figures and report text from the tables only (``experiments report DIR``)."""
    report_targets(ctx, TARGETS, target_measurements(tables))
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
    if "precision_speedup" in tables:
        speed = tables["precision_speedup"]
        eq = speed[(speed.family == "near_optimum_1pct") & (speed.comparison == "equal_error")]
        if len(eq):
            out.append(Measurement("precision_speedup", float(eq.speedup.min()), "near optimum"))
    if "throughput" in tables:
        df = tables["throughput"]
        if len(df):
            per_1e5 = df.seconds / df.target_seconds * THROUGHPUT_SECONDS
            out.append(Measurement("throughput_seconds", float(per_1e5.max()), "slowest level"))
    return out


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
    speedup = find_target(TARGETS, "precision_speedup").threshold
    met = bool(len(eq) and eq.speedup.min() >= speedup)
    ctx.report(f"""## Precision against CPU time (Fig. 4-3)

Input u = {u:.4f}: the Table 1 steady cycle lasts {config.precision_cycle} s (the seed's CPU
figure is for a full step period of 1.25 s). Error = RMS of the four first-cycle phase
durations against a {config.reference_digits}-digit reference (`ocp/cpg/reference.py`:
decimal matrix exponential of the augmented system, Newton-refined event times). CPU =
best-of-3 wall time of one `step_cycle(steady=False)` call (Python, one core); `x
analytic` = median over sets of the per-set ratio to the analytic solver (same set, same
minute). Sets kept: {n} per family (skipped: {skipped}).

### Speed-up of the analytic solution over RK4

Target: >= {speedup:g}x at equal error, near the optimum: {"met" if met else "**missed**"}.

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
        f"process (target: 10^5 sets in <= {THROUGHPUT_SECONDS:g} s on 2 cores: "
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
