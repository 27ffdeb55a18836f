"""Experiment kind ``cpg_analysis``: the seed's chapter-4 CPG analysed (docs/spec.md, section 3).

Analyses (each optional, in this order):

- ``phenomenology``: Table 1 gait against Halbertsma and Goslow (Fig. 4-2), the velocity
  hypothesis V(u) with its linear r^2 (Fig. 4-5), Poincare multipliers of the orbits.
- ``precision``: event-time error against a 40-digit reference and CPU time per step
  cycle of analytic, Maclaurin 2..9 and RK4 (Fig. 4-3), near the optimum (1%) and
  across the fit box; the analytic/RK4 speed-up at the seed's 1 ms and at equal error.
- ``throughput``: vectorized first-cycle evaluation of 10^5 parameter sets.
- ``sensitivity``: Jc of 10^5 samples at 1% and 10% perturbation of Table 1.
- ``asymmetry``: uncoupled gains and intrinsic weights varied +-33% (Fig. 4-6/4-7).

Each analysis ``_<name>`` computes and returns its tables; :func:`report` draws the
figures and writes the text from the saved tables and the config alone (``experiments
report DIR``), and ``run`` ends by calling it on the tables it wrote.
"""

from __future__ import annotations

import time
from typing import Literal

import numpy as np
import pandas as pd
from pydantic import Field, PositiveFloat, PositiveInt
from scipy.optimize import brentq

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
from ocp.cpg.batch import periodic_cycle_batch, step_cycle_batch
from ocp.cpg.oscillator import PARAM_NAMES, CPGParams, periodic_cycle, step_cycle
from ocp.cpg.phenomenology import (
    FIT_INPUTS,
    goslow_speed,
    heading_change,
    speed_ratio,
    turn_radius,
)
from ocp.cpg.reference import reference_first_cycle
from problems.cpg_fit import (
    BOUNDS,
    CostWeights,
    cost_arrays,
    cost_from_gait,
    simulate_gait,
)

Analysis = Literal["phenomenology", "precision", "throughput", "sensitivity", "asymmetry"]
#: RK4 steps of the precision study (s); the seed's is 1 ms
RK4_STEPS = (1e-2, 5e-3, 2e-3, 1e-3, 5e-4, 3e-4, 1e-4, 3e-5)
ERROR_TARGETS = (1e-6, 1e-9, 1e-12)
SPEEDUP_TARGET = 10.0
THROUGHPUT_TARGET_S = 5.0
#: asymmetry families: the parameters varied on each side
ASYM_FAMILIES = {
    "gu_both": ("guf", "gue"),
    "guf": ("guf",),
    "gue": ("gue",),
    "rfe": ("rfe",),
    "ref": ("ref",),
    "ree": ("ree",),
}
#: bins of the sensitivity histogram (table ``sensitivity_histogram``)
HIST_BINS = 100


class Config(ExperimentConfig):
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
    velocity_inputs: PositiveInt = Field(10, description="inputs u in 0.1..1.5 for Fig. 4-5")
    precision_sets: PositiveInt = Field(30, description="parameter sets per precision family")
    precision_cycle: PositiveFloat = Field(
        1.25, description="step period (s) of the precision study: the seed's 1.25 s sets u"
    )
    reference_digits: int = Field(40, ge=20, le=100, description="digits of the reference")
    throughput_sets: PositiveInt = 100_000
    sensitivity_sets: PositiveInt = Field(100_000, description="samples per perturbation level")
    sensitivity_periodic_sets: int = Field(
        5_000, ge=0, description="samples per level for the periodic-orbit Jc (0: skip)"
    )
    asym_grid: PositiveInt = Field(7, description="grid points per side, odd keeps 1.0")
    asym_span: PositiveFloat = Field(0.33, description="relative variation of each side")
    hip_width: PositiveFloat = Field(0.5, description="L of eq. 4-5/4-6 in m (see docs)")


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
    ctx.report(
        "## Model\n\nSeed Table 1 (`ocp/data/cpg_params.csv`): "
        f"{params_line(tables['table1_params'].iloc[0])}."
    )
    for name in config.analyses:
        globals()[f"_report_{name}"](config, tables, ctx)


# ------------------------------------------------------------------------- phenomenology


def _phenomenology(config: Config, ctx: RunContext, seed: CPGParams) -> dict[str, pd.DataFrame]:
    inputs = np.linspace(0.1, 1.5, config.velocity_inputs)
    df = gait_sweep(seed, inputs, lambda xs: ctx.progress(xs, "Table 1 gait"))
    first = [step_cycle(seed, float(u), steady=False) for u in inputs]
    df["first_swing_left"] = [c.left.swing for c in first]
    df["first_stance_left"] = [c.left.stance for c in first]
    df["first_swing_right"] = [c.right.swing for c in first]
    df["first_stance_right"] = [c.right.stance for c in first]
    return {"gait_seed": df}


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


# ----------------------------------------------------------------------------- precision


def _input_for_cycle(params: CPGParams, cycle: float) -> float:
    """The input u whose steady walking cycle lasts ``cycle`` seconds (bisection)."""

    def g(u: float) -> float:
        return periodic_cycle(params, u, with_multiplier=False).left.cycle_duration - cycle

    return float(brentq(g, 0.1, 1.5, xtol=1e-6))


def _timed(fn, budget: float = 3e-3, repeats: int = 3):  # type: ignore[no-untyped-def]
    """(fn(), seconds per call): best of ``repeats`` means over about ``budget`` s each.

    Calls slower than 50 ms are timed once.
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


def _variants() -> list[tuple[str, str, dict]]:
    out: list[tuple[str, str, dict]] = [
        ("analytic", "analytic", {}),
        ("analytic_brent", "analytic", {"root": "brent"}),
    ]
    out += [(f"maclaurin_{n}", "maclaurin", {"order": n}) for n in range(2, 10)]
    for dt in RK4_STEPS:
        out.append((f"rk4_hermite_{dt:g}", "rk4", {"dt": dt}))
        out.append((f"rk4_linear_{dt:g}", "rk4", {"dt": dt, "interpolation": "linear"}))
    return out


def _precision(config: Config, ctx: RunContext, seed: CPGParams) -> dict[str, pd.DataFrame]:
    rng = ctx.rng
    u = _input_for_cycle(seed, config.precision_cycle)
    z = seed.to_vector()
    lo = np.array([BOUNDS[n][0] for n in PARAM_NAMES])
    hi = np.array([BOUNDS[n][1] for n in PARAM_NAMES])
    n = config.precision_sets
    families = {
        "near_optimum_1pct": z * (1.0 + 0.01 * rng.standard_normal((4 * n, 11))),
        "feasible_range": rng.uniform(lo, hi, (20 * n, 11)),
    }
    variants = _variants()
    rows, skipped, kept_sets = [], {}, {}
    with ctx.progress_bar("precision sets", 2 * n) as bar:
        for fam, sets in families.items():
            kept, skipped[fam] = 0, 0
            for row in sets:
                if kept >= n:
                    break
                p = CPGParams.from_vector(row)
                try:
                    want = np.array(reference_first_cycle(p, u, config.reference_digits))
                except ValueError:  # no full first cycle, or simultaneous resets
                    skipped[fam] += 1
                    continue
                kept += 1
                bar.advance()
                for name, method, kw in variants:
                    got, cpu = _timed(
                        lambda p=p, m=method, kw=kw: step_cycle(p, u, method=m, steady=False, **kw)
                    )
                    vals = np.array(
                        [got.left.swing, got.left.stance, got.right.swing, got.right.stance]
                    )
                    ok = got.status == "ok"
                    err = float(np.sqrt(np.mean((vals - want) ** 2))) if ok else np.nan
                    rows.append(
                        {
                            "family": fam,
                            "set": kept - 1,
                            "variant": name,
                            "method": method,
                            "knob": kw.get("order", kw.get("dt", np.nan)),
                            "interpolation": kw.get("interpolation", "hermite")
                            if method == "rk4"
                            else "",
                            "rms_error_s": err,
                            "max_error_s": float(np.max(np.abs(vals - want))) if ok else np.nan,
                            "same_status": ok,
                            "cpu_seconds": cpu,
                        }
                    )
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
    return {
        "precision": df,
        "precision_summary": summ,
        "precision_speedup": _speedups(summ),
        "precision_sets": counts,
    }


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


def _speedups(summ: pd.DataFrame) -> pd.DataFrame:
    """Analytic vs RK4: at the seed's 1 ms, at equal error, at fixed error targets."""
    rows = []
    for fam, s in summ.groupby("family", sort=False):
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


def _precision_figure(ctx: RunContext, summ: pd.DataFrame) -> None:
    import matplotlib.pyplot as plt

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


# ---------------------------------------------------------------------------- throughput


def _throughput(config: Config, ctx: RunContext, seed: CPGParams) -> dict[str, pd.DataFrame]:
    rows = []
    z = seed.to_vector()
    for scale in ctx.progress((0.01, 0.1), "throughput levels"):
        sets = z * (1.0 + scale * ctx.rng.standard_normal((config.throughput_sets, 11)))
        t0 = time.perf_counter()
        b = step_cycle_batch(sets, 1.0)
        sec = time.perf_counter() - t0
        rows.append(
            {
                "perturbation": scale,
                "sets": config.throughput_sets,
                "seconds": sec,
                "target_seconds": THROUGHPUT_TARGET_S * config.throughput_sets / 1e5,
                "ok_fraction": float(np.mean(b.status == 0)),
                "cycle_mean": float(np.nanmean(b.cycle_left)),
                "cycle_std": float(np.nanstd(b.cycle_left)),
            }
        )
    return {"throughput": pd.DataFrame(rows)}


def _report_throughput(config: Config, tables: Tables, ctx: RunContext) -> None:
    df = tables["throughput"]
    met = bool((df.seconds <= df.target_seconds).all())
    ctx.report(
        "## Vectorized evaluation\n\nFirst step cycle (seed's algorithm) of "
        f"{config.throughput_sets} parameter sets at u = 1 in one numpy batch, one "
        f"process (target: 10^5 sets in <= {THROUGHPUT_TARGET_S:g} s on 2 cores: "
        f"{'met' if met else '**missed**'}):\n\n" + md_table(df)
    )


# --------------------------------------------------------------------------- sensitivity


def _sensitivity(config: Config, ctx: RunContext, seed: CPGParams) -> dict[str, pd.DataFrame]:
    z = seed.to_vector()
    n, k = config.sensitivity_sets, FIT_INPUTS.size
    ref = step_cycle_batch(np.tile(z, (k, 1)), FIT_INPUTS)
    ref_jc = cost_arrays(
        *(
            a.reshape(1, k)
            for a in (
                ref.swing_left,
                ref.stance_left,
                ref.swing_right,
                ref.stance_right,
                ref.flexor_overlap,
                ref.status == 0,
            )
        )
    )[4][0]
    rows, hist = [], []
    for scale in ctx.progress((0.01, 0.1), "sensitivity levels"):
        sets = z * (1.0 + scale * ctx.rng.standard_normal((n, 11)))
        t0 = time.perf_counter()
        b = step_cycle_batch(np.repeat(sets, k, axis=0), np.tile(FIT_INPUTS, n))
        sec = time.perf_counter() - t0
        arrs = [
            a.reshape(n, k)
            for a in (b.swing_left, b.stance_left, b.swing_right, b.stance_right, b.flexor_overlap)
        ]
        ok = (b.status == 0).reshape(n, k)
        h_part, _, o_part, _, jc = cost_arrays(*arrs, ok)
        hist.append(_histogram(scale, jc))
        cyc = arrs[0] + arrs[1]
        rows.append(
            {
                "perturbation": scale,
                "sets": n,
                "seconds": sec,
                "all_inputs_ok": float(ok.all(axis=1).mean()),
                "jc_seed_first_cycle": ref_jc,
                "jc_p05": np.quantile(jc, 0.05),
                "jc_median": np.median(jc),
                "jc_p95": np.quantile(jc, 0.95),
                "within_2x_seed": float(np.mean(jc <= 2 * ref_jc)),
                "cycle_cv_mid_u": float(np.nanstd(cyc[:, k // 2]) / np.nanmean(cyc[:, k // 2])),
                "H_median": np.median(h_part),
                "O_mean": float(o_part.mean()),
            }
        )
        if config.sensitivity_periodic_sets:
            m = min(n, config.sensitivity_periodic_sets)
            t0 = time.perf_counter()
            pb = periodic_cycle_batch(np.repeat(sets[:m], k, axis=0), np.tile(FIT_INPUTS, m))
            sec_p = time.perf_counter() - t0
            sw, st = pb.swing.reshape(m, k), pb.stance.reshape(m, k)
            okp = pb.ok.reshape(m, k)
            jcp = cost_arrays(sw, st, sw, st, np.zeros((m, k)), okp)[4]
            rows[-1] |= {
                "periodic_sets": m,
                "periodic_seconds": sec_p,
                "periodic_all_ok": float(okp.all(axis=1).mean()),
                "periodic_jc_p05": np.quantile(jcp, 0.05),
                "periodic_jc_median": np.median(jcp),
                "periodic_jc_p95": np.quantile(jcp, 0.95),
            }
    return {"sensitivity": pd.DataFrame(rows), "sensitivity_histogram": pd.concat(hist)}


def _histogram(scale: float, jc: np.ndarray) -> pd.DataFrame:
    """Density histogram of the Jc samples of one level: bin edges and densities."""
    density, edges = np.histogram(jc, bins=HIST_BINS, density=True)
    return pd.DataFrame(
        {"perturbation": scale, "bin_left": edges[:-1], "bin_right": edges[1:], "density": density}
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
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for scale, h in hist.groupby("perturbation", sort=False):
        edges = np.append(h.bin_left.to_numpy(), h.bin_right.iloc[-1])
        ax.hist(h.bin_left, bins=edges, weights=h.density, histtype="step", label=f"{scale:.0%}")
    ax.axvline(ref_jc, c="k", lw=0.8)
    ax.set(xlabel="Jc (first cycle)", ylabel="density", xscale="log")
    ax.legend()
    fig.tight_layout()
    ctx.add_figure("sensitivity_jc", fig)


# ----------------------------------------------------------------------------- asymmetry


def _stance_speed(stance: np.ndarray) -> np.ndarray:
    """Limb speed from its stance duration: Goslow at the Halbertsma-equivalent cycle."""
    return goslow_speed((np.asarray(stance) + 0.168) / 0.9062)


def _asymmetry_factors(config: Config) -> np.ndarray:
    return np.linspace(1 - config.asym_span, 1 + config.asym_span, config.asym_grid)


def _asymmetry(config: Config, ctx: RunContext, seed: CPGParams) -> dict[str, pd.DataFrame]:
    families = ASYM_FAMILIES
    factors = _asymmetry_factors(config)
    weights = CostWeights.asymmetric()
    mid = FIT_INPUTS.size // 2
    grid = [(fam, fl, fr) for fam in families for fl in factors for fr in factors]
    rows = []
    for fam, fl, fr in ctx.progress(grid, "asymmetry grid"):
        names = families[fam]
        lr = seed.uncoupled()
        lr = lr.with_side("left", **{n: getattr(seed, n) * fl for n in names})
        lr = lr.with_side("right", **{n: getattr(seed, n) * fr for n in names})
        gait = simulate_gait(lr)
        jc = cost_from_gait(gait, weights)
        vl, vr = _stance_speed(gait.stance_left), _stance_speed(gait.stance_right)
        alpha = speed_ratio(vl, vr)
        rows.append(
            {
                "family": fam,
                "factor_left": fl,
                "factor_right": fr,
                "u": FIT_INPUTS[mid],
                "alpha": alpha[mid],
                "walking_inputs": int(gait.walking.sum()),
                "turn_radius_m": float(turn_radius(alpha[mid], config.hip_width)),
                "heading_deg_per_step": float(
                    heading_change(vl[mid], vr[mid], gait.cycle_left[mid], config.hip_width)
                ),
                "jc": jc.total,
                "H": jc.H,
                "O": jc.O,
            }
        )
    df = pd.DataFrame(rows)
    low = df[df.jc <= 0.1]
    summ = (
        low.groupby("family")
        .agg(
            points=("alpha", "size"),
            locked=("walking_inputs", lambda s: int((s == FIT_INPUTS.size).sum())),
            alpha_min=("alpha", "min"),
            alpha_max=("alpha", "max"),
            min_turn_diameter_m=("turn_radius_m", lambda s: 2 * s.min()),
            max_heading_deg=("heading_deg_per_step", lambda s: s.abs().max()),
        )
        .reset_index()
    )
    return {"asymmetry": df, "asymmetry_summary": summ}


def _report_asymmetry(config: Config, tables: Tables, ctx: RunContext) -> None:
    df, summ = tables["asymmetry"], tables["asymmetry_summary"]
    factors, mid = _asymmetry_factors(config), FIT_INPUTS.size // 2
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
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(ASYM_FAMILIES), figsize=(18, 6))
    ext = [factors[0], factors[-1], factors[0], factors[-1]]
    for c, fam in enumerate(ASYM_FAMILIES):
        sub = df[df.family == fam]
        for r, (col, cmap) in enumerate((("alpha", "coolwarm"), ("jc", "viridis"))):
            m = sub.pivot(index="factor_left", columns="factor_right", values=col)
            im = axes[r, c].imshow(m.values, origin="lower", extent=ext, cmap=cmap)
            fig.colorbar(im, ax=axes[r, c])
            axes[r, c].set(title=f"{col}, {fam}", xlabel="right factor", ylabel="left factor")
    fig.tight_layout()
    ctx.add_figure("fig4_6_fig4_7_asymmetry", fig)
