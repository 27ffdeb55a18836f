"""Experiment kind ``cpg``: the bilateral Brown-type CPG of seed chapter 4 (SPEC 3).

Analyses (each optional, in this order):

- ``phenomenology``: Table 1 gait against Halbertsma and Goslow (Fig. 4-2), the velocity
  hypothesis V(u) with its linear r^2 (Fig. 4-5), Poincare multipliers of the orbits.
- ``precision``: event-time error and CPU time per step cycle of analytic, Maclaurin 2..9
  and RK4 (Fig. 4-3), near the optimum (1%) and across the fit box.
- ``throughput``: vectorized first-cycle evaluation of many parameter sets.
- ``fit``: the CasADi NLP multi-start (IPOPT) against the seed's SciPy route, each optimum
  validated by the simulator; parameter spread (Fig. 4-4).
- ``asymmetry``: uncoupled gains and intrinsic weights varied +-33% (Fig. 4-6/4-7).
- ``outtakes``: the NLP optimum without M (Fig. 4-9A).
"""

from __future__ import annotations

import time
from typing import Literal

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, PositiveInt

from experiments.config import ExperimentConfig
from experiments.runner import RunContext
from ocp.cpg import PARAM_NAMES, CPGParams, periodic_cycle, step_cycle
from ocp.cpg_batch import periodic_cycle_batch, step_cycle_batch
from ocp.cpg_phenomenology import (
    FIT_INPUTS,
    HALBERTSMA_TC_RANGE,
    goslow_speed,
    halbertsma_stance,
    halbertsma_swing,
    heading_change,
    linear_r_squared,
    r_squared,
    speed_ratio,
    turn_radius,
)
from problems.cpg_fit import (
    BOUNDS,
    FIT_NAMES,
    CostWeights,
    cost_from_gait,
    cost_jc,
    cpg_fit_nlp,
    fit_bounds,
    params_from_fit_vector,
    simulate_gait,
    validate,
)
from solvers.cpg_scipy import ScipyRouteOptions, scipy_route
from solvers.multistart import multistart_nlp

Analysis = Literal[
    "phenomenology", "precision", "throughput", "sensitivity", "fit", "asymmetry", "outtakes"
]
SEED_JC_NOTE = "seed: R^2 about 0.999 (phases), r^2 = 0.999 (velocity)"


class ScipyBudget(BaseModel):
    """Budget of the seed's route (the seed: 40 seeds x 200 basin-hopping iterations)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    n_seeds: PositiveInt = 1
    n_brute: PositiveInt = 32
    niter: int = Field(1, ge=0)
    local_maxiter: PositiveInt = 30


class Config(ExperimentConfig):
    kind: Literal["cpg"]
    analyses: list[Analysis] = Field(
        default_factory=lambda: ["phenomenology", "precision", "throughput", "sensitivity",
                                 "fit", "asymmetry"]
    )
    velocity_inputs: PositiveInt = Field(10, description="inputs u in 0.1..1.5 for Fig. 4-5")
    precision_sets: PositiveInt = Field(40, description="parameter sets per precision family")
    precision_u: PositiveFloat = Field(0.4, description="input of the precision study")
    throughput_sets: PositiveInt = 100_000
    sensitivity_sets: PositiveInt = Field(100_000, description="samples per perturbation level")
    sensitivity_periodic_sets: int = Field(
        10_000, ge=0, description="samples per level for the periodic-orbit Jc (0: skip)"
    )
    nlp_starts: PositiveInt = 20
    nlp_max_multiplier: PositiveFloat | None = Field(
        0.9, description="bound on the Poincare multiplier of every orbit (None: no bound)"
    )
    scipy: ScipyBudget = Field(default_factory=ScipyBudget)
    asym_grid: PositiveInt = Field(7, description="grid points per side, odd keeps 1.0")
    asym_span: PositiveFloat = Field(0.33, description="relative variation of each side")
    hip_width: PositiveFloat = Field(0.5, description="L of eq. 4-5/4-6 in m (see docs)")


def run(config: Config, ctx: RunContext) -> None:
    """Run the selected analyses and write tables, figures and the report."""
    seed = CPGParams.from_seed_table()
    ctx.report("## Model\n\nSeed Table 1 (`ocp/data/cpg_params.csv`): "
               + ", ".join(f"{n} = {getattr(seed, n)}" for n in PARAM_NAMES) + ".")
    for name in config.analyses:
        with ctx.stage(name):
            globals()[f"_{name}"](config, ctx, seed)


def _md(df: pd.DataFrame) -> str:
    """A markdown table (no tabulate dependency)."""
    def cell(v: object) -> str:
        return f"{v:.4g}" if isinstance(v, float | np.floating) else str(v)

    head = "| " + " | ".join(map(str, df.columns)) + " |"
    sep = "| " + " | ".join("---" for _ in df.columns) + " |"
    body = ["| " + " | ".join(cell(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join([head, sep, *body])


# ------------------------------------------------------------------------- phenomenology


def _phenomenology(config: Config, ctx: RunContext, seed: CPGParams) -> None:
    inputs = np.linspace(0.1, 1.5, config.velocity_inputs)
    rows = []
    for u in inputs:
        cyc = periodic_cycle(seed, float(u))
        first = step_cycle(seed, float(u), steady=False)
        rows.append({
            "u": u, "swing": cyc.left.swing, "stance": cyc.left.stance,
            "cycle_duration": cyc.left.cycle_duration, "multiplier": cyc.multiplier,
            "first_swing_left": first.left.swing, "first_stance_left": first.left.stance,
            "first_swing_right": first.right.swing, "first_stance_right": first.right.stance,
        })
    df = pd.DataFrame(rows)
    df["speed"] = goslow_speed(df["cycle_duration"])
    df["halbertsma_swing"] = halbertsma_swing(df["cycle_duration"])
    df["halbertsma_stance"] = halbertsma_stance(df["cycle_duration"])
    ctx.write_table("gait_seed", df)
    walk = df["cycle_duration"].between(*HALBERTSMA_TC_RANGE)
    r2_sw = r_squared(df.loc[walk, "swing"], df.loc[walk, "halbertsma_swing"])
    r2_st = r_squared(df.loc[walk, "stance"], df.loc[walk, "halbertsma_stance"])
    slope, icpt, r2_v = linear_r_squared(df["u"], df["speed"])
    jc = cost_jc(seed)
    jc_first = cost_jc(seed, cycle="first")
    vel = f"a = {slope:.3f}, b = {icpt:.3f}, r^2 = {r2_v:.4f}"
    parts = f"{jc.total:.4g} ({jc.H:.3g}, {jc.M:.3g}, {jc.O:.3g}, {jc.C:.3g})"
    mult = f"{df['multiplier'].iloc[0]:.3f} / {df['multiplier'].iloc[-1]:.3f}"
    ctx.report(f"""## Phenomenology (Fig. 4-2, 4-5)

Table 1, steady walking orbit (fixed point of the Poincare map), u = 0.1..1.5:

| quantity | ours | seed |
| --- | --- | --- |
| R^2 swing vs Halbertsma (Tc in 0.57..1.91 s, {int(walk.sum())} inputs) | {r2_sw:.4f} | ~0.999 |
| R^2 stance vs Halbertsma | {r2_st:.4f} | ~0.999 |
| velocity hypothesis V = a u + b | {vel} | r^2 = 0.999 |
| Jc (periodic cycle) H, M, O, C | {parts} | - |
| Jc (seed's first cycle from x0) | {jc_first.total:.4g} | - |
| Poincare multiplier at u = 0.1 / 1.5 | {mult} | - |

A multiplier above 1 means the walking orbit exists but repels transients.
""")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(13, 4))
    tc = np.linspace(*HALBERTSMA_TC_RANGE, 50)
    ax[0].plot(tc, halbertsma_swing(tc), "b-", label="Halbertsma swing")
    ax[0].plot(tc, halbertsma_stance(tc), "r-", label="Halbertsma stance")
    ax[0].plot(df["cycle_duration"], df["swing"], "bo", label="CPG swing")
    ax[0].plot(df["cycle_duration"], df["stance"], "ro", label="CPG stance")
    ax[0].set(xlabel="cycle duration Tc (s)", ylabel="phase duration (s)", title="Fig. 4-2 top")
    ax[0].legend(fontsize=7)
    ax[1].plot(tc, goslow_speed(tc), "k-", label="Goslow")
    ax[1].plot(df["cycle_duration"], df["speed"], "ko", label="CPG")
    ax[1].axhline(0.1, ls="--", c="gray")
    ax[1].axhline(1.5, ls="--", c="gray")
    ax[1].set(xlabel="Tc (s)", ylabel="speed (m/s)", title="Fig. 4-2 bottom")
    ax[2].plot(df["u"], df["speed"], "ko", label=f"CPG, r^2 = {r2_v:.4f}")
    ax[2].plot([0, 1.6], [0, 1.6], "k-", lw=0.8, label="identity")
    ax[2].set(xlabel="input u", ylabel="speed (m/s)", title="Fig. 4-5")
    ax[2].legend(fontsize=7)
    fig.tight_layout()
    ctx.add_figure("fig4_2_fig4_5", fig)


# ----------------------------------------------------------------------------- precision


def _precision(config: Config, ctx: RunContext, seed: CPGParams) -> None:
    rng = ctx.rng
    z = seed.to_vector()
    lo = np.array([BOUNDS[n][0] for n in PARAM_NAMES])
    hi = np.array([BOUNDS[n][1] for n in PARAM_NAMES])
    families = {
        "near_optimum_1pct": z * (1.0 + 0.01 * rng.standard_normal((config.precision_sets, 11))),
        "feasible_range": rng.uniform(lo, hi, (4 * config.precision_sets, 11)),
    }
    variants = [("analytic", "analytic", {})]
    variants += [(f"maclaurin_{n}", "maclaurin", {"order": n}) for n in range(2, 10)]
    for dt in (1e-2, 3e-3, 1e-3, 3e-4, 1e-4):
        variants.append((f"rk4_linear_{dt:g}", "rk4", {"dt": dt, "interpolation": "linear"}))
        variants.append((f"rk4_hermite_{dt:g}", "rk4", {"dt": dt}))
    rows = []
    for fam, sets in families.items():
        kept = 0
        for row in sets:
            p = CPGParams.from_vector(row)
            ref = step_cycle(p, config.precision_u, steady=False)
            if ref.status != "ok" or kept >= config.precision_sets:
                continue
            kept += 1
            want = np.array([ref.left.swing, ref.left.stance, ref.right.swing, ref.right.stance])
            for name, method, kw in variants:
                reps = 3 if method != "rk4" or kw["dt"] >= 1e-3 else 1
                t0 = time.perf_counter()
                for _ in range(reps):
                    got = step_cycle(p, config.precision_u, method=method, steady=False, **kw)
                cpu = (time.perf_counter() - t0) / reps
                vals = np.array([got.left.swing, got.left.stance, got.right.swing,
                                 got.right.stance])
                err = float(np.sqrt(np.mean((vals - want) ** 2))) if got.status == "ok" else np.nan
                rows.append({"family": fam, "variant": name, "method": method,
                             "knob": kw.get("order", kw.get("dt", np.nan)),
                             "rms_error_s": err, "same_status": got.status == ref.status,
                             "cpu_seconds": cpu})
    df = pd.DataFrame(rows)
    ctx.write_table("precision", df)
    summ = (df.groupby(["family", "variant"], sort=False)
            .agg(rms_error_s=("rms_error_s", "median"), failed=("rms_error_s",
                 lambda s: int(s.isna().sum())), cpu_ms=("cpu_seconds", lambda s: 1e3 * s.mean()))
            .reset_index())
    ctx.write_table("precision_summary", summ)
    near = summ[summ.family == "near_optimum_1pct"].set_index("variant")
    ana = near.loc["analytic", "cpu_ms"]
    lines = ["| variant | median RMS error near opt. (s) | CPU ms / step cycle | "
             "x analytic time |", "| --- | --- | --- | --- |"]
    for v, r in near.iterrows():
        lines.append(f"| {v} | {r.rms_error_s:.2e} | {r.cpu_ms:.3f} | {r.cpu_ms / ana:.1f} |")
    feas = summ[summ.family == "feasible_range"].set_index("variant")
    flines = ["| variant | median RMS error, feasible range (s) | failed |", "| --- | --- | --- |"]
    for v, r in feas.iterrows():
        flines.append(f"| {v} | {r.rms_error_s:.2e} | {r.failed} |")
    ctx.report("## Precision against CPU time (Fig. 4-3)\n\nError = RMS over the four "
               "first-cycle phase durations against the analytic solution (itself checked "
               f"against DOP853 at 1e-13 in the tests), u = {config.precision_u}.\n\n"
               + "\n".join(lines) + "\n\n" + "\n".join(flines))
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(14, 4))
    for k, fam in enumerate(families):
        s = summ[summ.family == fam]
        for kind, style in (("rk4_linear", "b.-"), ("rk4_hermite", "c.-")):
            sub = s[s.variant.str.startswith(kind)]
            ax[k].loglog([float(v.rsplit("_", 1)[1]) for v in sub.variant],
                         sub.rms_error_s, style, label=kind)
        mac = s[s.variant.str.startswith("maclaurin")]
        for v, e in zip(mac.variant, mac.rms_error_s, strict=True):
            ax[k].axhline(e, color="gray", lw=0.6)
            ax[k].text(1e-2, e, v.split("_")[1], fontsize=7, color="gray")
        ax[k].axhline(float(s[s.variant == "analytic"].rms_error_s.iloc[0]) + 1e-16, c="r",
                      label="analytic")
        ax[k].axvline(1e-3, ls="--", c="k")
        ax[k].set(xlabel="RK4 dt (s)", ylabel="RMS event error (s)", title=fam)
        ax[k].legend(fontsize=7)
    ax[2].bar(near.index, near.cpu_ms)
    ax[2].set_yscale("log")
    ax[2].set(ylabel="CPU ms per step cycle", title="Fig. 4-3C")
    ax[2].tick_params(axis="x", rotation=90, labelsize=6)
    fig.tight_layout()
    ctx.add_figure("fig4_3_precision", fig)


# ---------------------------------------------------------------------------- throughput


def _throughput(config: Config, ctx: RunContext, seed: CPGParams) -> None:
    rows = []
    z = seed.to_vector()
    for scale in (0.01, 0.1):
        sets = z * (1.0 + scale * ctx.rng.standard_normal((config.throughput_sets, 11)))
        t0 = time.perf_counter()
        b = step_cycle_batch(sets, 1.0)
        sec = time.perf_counter() - t0
        rows.append({"perturbation": scale, "sets": config.throughput_sets, "seconds": sec,
                     "ok_fraction": float(np.mean(b.status == 0)),
                     "cycle_mean": float(np.nanmean(b.cycle_left)),
                     "cycle_std": float(np.nanstd(b.cycle_left))})
    df = pd.DataFrame(rows)
    ctx.write_table("throughput", df)
    ctx.report("## Vectorized evaluation\n\nFirst step cycle (seed's algorithm) of "
               f"{config.throughput_sets} parameter sets at u = 1 in one numpy batch "
               "(target: 10^5 sets in <= 5 s on 2 cores):\n\n" + _md(df))


# --------------------------------------------------------------------------- sensitivity


def _sensitivity(config: Config, ctx: RunContext, seed: CPGParams) -> None:
    from problems.cpg_fit import cost_arrays

    z = seed.to_vector()
    n, k = config.sensitivity_sets, FIT_INPUTS.size
    ref = step_cycle_batch(np.tile(z, (k, 1)), FIT_INPUTS)
    ref_jc = cost_arrays(*(a.reshape(1, k) for a in (
        ref.swing_left, ref.stance_left, ref.swing_right, ref.stance_right,
        ref.flexor_overlap, ref.status == 0)))[4][0]
    rows, hist = [], {}
    for scale in (0.01, 0.1):
        sets = z * (1.0 + scale * ctx.rng.standard_normal((n, 11)))
        t0 = time.perf_counter()
        b = step_cycle_batch(np.repeat(sets, k, axis=0), np.tile(FIT_INPUTS, n))
        sec = time.perf_counter() - t0
        arrs = [a.reshape(n, k) for a in (b.swing_left, b.stance_left, b.swing_right,
                                          b.stance_right, b.flexor_overlap)]
        ok = (b.status == 0).reshape(n, k)
        h_part, _, o_part, _, jc = cost_arrays(*arrs, ok)
        hist[scale] = jc
        cyc = arrs[0] + arrs[1]
        rows.append({"perturbation": scale, "sets": n, "seconds": sec,
                     "all_inputs_ok": float(ok.all(axis=1).mean()),
                     "jc_seed_first_cycle": ref_jc, "jc_p05": np.quantile(jc, 0.05),
                     "jc_median": np.median(jc), "jc_p95": np.quantile(jc, 0.95),
                     "within_2x_seed": float(np.mean(jc <= 2 * ref_jc)),
                     "cycle_cv_mid_u": float(np.nanstd(cyc[:, k // 2])
                                             / np.nanmean(cyc[:, k // 2])),
                     "H_median": np.median(h_part), "O_mean": float(o_part.mean())})
        if config.sensitivity_periodic_sets:
            m = min(n, config.sensitivity_periodic_sets)
            t0 = time.perf_counter()
            pb = periodic_cycle_batch(np.repeat(sets[:m], k, axis=0), np.tile(FIT_INPUTS, m))
            sec_p = time.perf_counter() - t0
            sw, st = pb.swing.reshape(m, k), pb.stance.reshape(m, k)
            okp = pb.ok.reshape(m, k)
            jcp = cost_arrays(sw, st, sw, st, np.zeros((m, k)), okp)[4]
            rows[-1] |= {"periodic_sets": m, "periodic_seconds": sec_p,
                         "periodic_all_ok": float(okp.all(axis=1).mean()),
                         "periodic_jc_p05": np.quantile(jcp, 0.05),
                         "periodic_jc_median": np.median(jcp),
                         "periodic_jc_p95": np.quantile(jcp, 0.95)}
    df = pd.DataFrame(rows)
    ctx.write_table("sensitivity", df)
    ctx.report("## Sensitivity (10^5 samples, normal 1% and 10% around Table 1)\n\n"
               f"Seed's first step cycle at the six inputs ({n * k} batch rows per level); "
               "Jc of eq. 4-4 on those first cycles (Table 1 itself: "
               f"{ref_jc:.4g}); `periodic_*`: Jc on the symmetric walking orbit "
               f"(vectorized fixed point; Table 1: {cost_jc(seed).total:.4g}) for the first "
               f"{config.sensitivity_periodic_sets} samples.\n\n" + _md(df))
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for scale, jc in hist.items():
        ax.hist(jc, bins=100, histtype="step", density=True, label=f"{scale:.0%}")
    ax.axvline(ref_jc, c="k", lw=0.8)
    ax.set(xlabel="Jc (first cycle)", ylabel="density", xscale="log")
    ax.legend()
    fig.tight_layout()
    ctx.add_figure("sensitivity_jc", fig)


# ----------------------------------------------------------------------------------- fit


def _fit(config: Config, ctx: RunContext, seed: CPGParams) -> None:
    fit = cpg_fit_nlp(max_multiplier=config.nlp_max_multiplier)
    lo, hi = fit_bounds()
    rows, params_rows = [], []
    starts = [fit.program.x0]  # Table 1
    starts += [fit.start(params_from_fit_vector(ctx.rng.uniform(lo, hi)))
               for _ in range(config.nlp_starts - 1)]
    t0 = time.perf_counter()
    results = multistart_nlp(fit.program, starts)
    nlp_wall = time.perf_counter() - t0
    for k, r in enumerate(results):
        v = validate(fit, r.x, r.objective) if r.success else None
        rows.append({"route": "nlp_ipopt", "run": k, "status": r.status, "success": r.success,
                     "objective": r.objective, "validated_jc": v.cost.total if v else np.nan,
                     "valid": bool(v and v.valid), "stable": bool(v and v.stable),
                     "seconds": r.solve_seconds + r.setup_seconds, "iterations": r.iterations})
        params_rows.append({"route": "nlp_ipopt", "run": k, "objective": r.objective,
                            **dict(zip(FIT_NAMES, fit.program.unpack(r.x)["theta"], strict=True))})

    def cost(zv: np.ndarray) -> float:
        return cost_jc(params_from_fit_vector(zv)).total

    opts = ScipyRouteOptions(n_brute=config.scipy.n_brute, niter=config.scipy.niter,
                             local_maxiter=config.scipy.local_maxiter)
    t0 = time.perf_counter()
    for s in range(config.scipy.n_seeds):
        for r in scipy_route(cost, lo, hi, seed=config.seed + s, options=opts):
            rows.append({"route": r.solver, "run": s, "status": r.status, "success": r.success,
                         "objective": r.objective, "validated_jc": cost(r.x), "valid": True,
                         "stable": bool(np.all(np.abs([periodic_cycle(
                             params_from_fit_vector(r.x), float(u)).multiplier
                             for u in FIT_INPUTS]) < 1.0)),
                         "seconds": r.solve_seconds + r.setup_seconds,
                         "iterations": r.extra["nfev"]})
            params_rows.append({"route": r.solver, "run": s, "objective": r.objective,
                                **dict(zip(FIT_NAMES, r.x, strict=True))})
    scipy_wall = time.perf_counter() - t0
    df = pd.DataFrame(rows)
    ctx.write_table("fit_runs", df)
    pdf = pd.DataFrame(params_rows)
    ctx.write_table("fit_params", pdf)
    seed_jc = cost_jc(seed).total
    nlp = df[(df.route == "nlp_ipopt") & df.valid]
    sci = df[df.route != "nlp_ipopt"]
    best_nlp = nlp.validated_jc.min() if len(nlp) else np.nan
    best_sci = sci.validated_jc.min() if len(sci) else np.nan
    lines = df.groupby("route").agg(runs=("run", "size"), valid=("valid", "sum"),
                                    stable=("stable", "sum"), best_jc=("validated_jc", "min"),
                                    median_jc=("validated_jc", "median"),
                                    seconds=("seconds", "sum")).reset_index()
    ctx.report(f"""## Fit: CasADi NLP multi-start vs the seed's SciPy route

Jc of Table 1 (periodic cycle): {seed_jc:.4g}. NLP orbits constrained to Poincare
multiplier <= {config.nlp_max_multiplier}. Best validated Jc: NLP {best_nlp:.4g}
({nlp_wall:.1f} s wall for {config.nlp_starts} starts incl. setup), SciPy route
{best_sci:.4g} ({scipy_wall:.1f} s wall for {config.scipy.n_seeds} seed(s) x 4 methods,
brute force {config.scipy.n_brute}, basin hopping niter = {config.scipy.niter}, local
maxiter = {config.scipy.local_maxiter}). Every NLP optimum is replayed by the simulator
(`valid`: its mode sequence and event times occur to 1e-6 s; `validated_jc` is recomputed
from the simulation); `stable`: all six orbits attract (|multiplier| < 1).

{_md(lines)}
""")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(FIT_NAMES) + 1, figsize=(16, 3.5))
    good = pdf.merge(df[["route", "run", "validated_jc", "valid"]], on=["route", "run"])
    good = good[good.valid & (good.validated_jc <= good.validated_jc.quantile(0.34) + 1e-12)]
    for ax, name in zip(axes, [*FIT_NAMES, "validated_jc"], strict=True):
        g = good.groupby("route")[name].agg(["mean", "std"]).reset_index()
        ax.errorbar(range(len(g)), g["mean"], yerr=g["std"].fillna(0), fmt="o")
        ax.set_xticks(range(len(g)), g["route"].str.replace("basinhopping+", ""), rotation=90,
                      fontsize=6)
        if name in BOUNDS:
            ax.set_ylim(*BOUNDS[name])
            ax.axhline(getattr(seed, name), c="k", lw=0.6)
        ax.set_title(name, fontsize=8)
    fig.tight_layout()
    ctx.add_figure("fig4_4_parameter_spread", fig)


# ----------------------------------------------------------------------------- asymmetry


def _stance_speed(stance: np.ndarray) -> np.ndarray:
    """Limb speed from its stance duration: Goslow at the Halbertsma-equivalent cycle."""
    return goslow_speed((np.asarray(stance) + 0.168) / 0.9062)


def _asymmetry(config: Config, ctx: RunContext, seed: CPGParams) -> None:
    families = {"gu_both": ("guf", "gue"), "guf": ("guf",), "gue": ("gue",),
                "rfe": ("rfe",), "ref": ("ref",), "ree": ("ree",)}
    factors = np.linspace(1 - config.asym_span, 1 + config.asym_span, config.asym_grid)
    weights = CostWeights.asymmetric()
    mid = FIT_INPUTS.size // 2
    rows = []
    for fam, names in families.items():
        for fl in factors:
            for fr in factors:
                lr = seed.uncoupled()
                lr = lr.with_side("left", **{n: getattr(seed, n) * fl for n in names})
                lr = lr.with_side("right", **{n: getattr(seed, n) * fr for n in names})
                gait = simulate_gait(lr)
                jc = cost_from_gait(gait, weights)
                vl, vr = _stance_speed(gait.stance_left), _stance_speed(gait.stance_right)
                alpha = speed_ratio(vl, vr)
                tc = gait.cycle_left
                rows.append({"family": fam, "factor_left": fl, "factor_right": fr,
                             "u": FIT_INPUTS[mid], "alpha": alpha[mid],
                             "walking_inputs": int(gait.walking.sum()),
                             "turn_radius_m": float(turn_radius(alpha[mid], config.hip_width)),
                             "heading_deg_per_step": float(heading_change(
                                 vl[mid], vr[mid], tc[mid], config.hip_width)),
                             "jc": jc.total, "H": jc.H, "O": jc.O})
    df = pd.DataFrame(rows)
    ctx.write_table("asymmetry", df)
    low = df[df.jc <= 0.1]
    summ = (low.groupby("family")
            .agg(points=("alpha", "size"),
                 locked=("walking_inputs", lambda s: int((s == FIT_INPUTS.size).sum())),
                 alpha_min=("alpha", "min"), alpha_max=("alpha", "max"),
                 min_turn_diameter_m=("turn_radius_m", lambda s: 2 * s.min()),
                 max_heading_deg=("heading_deg_per_step", lambda s: s.abs().max()))
            .reset_index())
    ctx.write_table("asymmetry_summary", summ)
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

{_md(summ)}

Seed: alpha up to 1.1-1.2, turn diameter about 10 m, 10-20 deg per step.
""")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(families), figsize=(18, 6))
    for c, fam in enumerate(families):
        sub = df[df.family == fam]
        a = sub.pivot(index="factor_left", columns="factor_right", values="alpha")
        j = sub.pivot(index="factor_left", columns="factor_right", values="jc")
        ext = [factors[0], factors[-1], factors[0], factors[-1]]
        im = axes[0, c].imshow(a.values, origin="lower", extent=ext, cmap="coolwarm")
        fig.colorbar(im, ax=axes[0, c])
        axes[0, c].set(title=f"alpha, {fam}", xlabel="right factor", ylabel="left factor")
        im = axes[1, c].imshow(j.values, origin="lower", extent=ext, cmap="viridis")
        fig.colorbar(im, ax=axes[1, c])
        axes[1, c].set(title=f"Jc, {fam}", xlabel="right factor", ylabel="left factor")
    fig.tight_layout()
    ctx.add_figure("fig4_6_fig4_7_asymmetry", fig)


# ------------------------------------------------------------------------------ outtakes


def _outtakes(config: Config, ctx: RunContext, seed: CPGParams) -> None:
    rows = []
    for label, w in (("full", CostWeights()), ("without_M", CostWeights(k2=0.0))):
        fit = cpg_fit_nlp(weights=w, max_multiplier=config.nlp_max_multiplier)
        lo, hi = fit_bounds()
        starts = [fit.program.x0] + [fit.start(params_from_fit_vector(ctx.rng.uniform(lo, hi)))
                                     for _ in range(max(1, config.nlp_starts // 2) - 1)]
        res = [r for r in multistart_nlp(fit.program, starts) if r.success]
        if not res:
            continue
        r = min(res, key=lambda r: r.objective)
        p = fit.params(r.x)
        ys = np.array([fit.program.unpack(r.x)[f"cycle_{k}"][2] for k in range(fit.inputs.size)])
        gait = simulate_gait(p, y_guess=ys)
        for k, u in enumerate(FIT_INPUTS):
            rows.append({"fit": label, "u": u, "swing": gait.swing_left[k],
                         "stance": gait.stance_left[k], "cycle": gait.cycle_left[k],
                         "speed": gait.speed_left[k], "objective": r.objective})
    df = pd.DataFrame(rows)
    ctx.write_table("outtakes", df)
    ctx.report("## Outtakes (Fig. 4-9A): the optimum without M\n\n"
               + _md(df))
