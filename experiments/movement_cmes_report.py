"""The tables of ``movement_cmes`` and its report.

``stats_row``, ``collect`` and ``diagnostic_row`` turn one case (problem, solution,
forward simulation) into rows of the tables (README "Tables of movement_cmes");
``report`` draws the figures and writes the summary and findings from the saved tables
alone (``tracking``, ``ocp_stats``, ``stiffness``, the first movement's ``trajectories``,
``cmes`` and ``torque_error``, and ``diagnostics`` when written), so ``experiments report
DIR`` rebuilds exactly what a run wrote.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from experiments.config import ExperimentConfig
from experiments.report_tools import finish_angle_panels, panel_grid, pyplot
from experiments.runner import RunContext
from ocp.measures import coactivation, deviation_pct_rom
from ocp.movements import movement_keys
from problems.movement_cme import MovementCMEProblem
from solvers.movement_solution import MovementSolution

THUMB = ("cmc_flexion_r", "cmc_abduction_r")


def _first_key(config: ExperimentConfig) -> str:
    return movement_keys(config.movements)[0]


def report(config: ExperimentConfig, tables, ctx: RunContext) -> None:
    """Figures, summary and findings from the saved tables only (``tracking``,
    ``ocp_stats``, ``stiffness``, the first movement's ``trajectories``, ``cmes`` and
    ``torque_error``, and ``diagnostics`` when written)."""
    pyplot()  # the Agg backend before any figure is made
    for method in dict.fromkeys(m for m, _ in _first_cases(config, tables)):
        _trace_figure(config, tables, ctx, method)
        _heatmap_figure(config, tables, ctx, method)
    _deviation_boxplots(tables["tracking"], ctx)
    _stiffness_figure(ctx, tables["stiffness"])
    ctx.summary(_summary(tables["tracking"], tables["ocp_stats"]))
    ctx.report(_findings(config, tables))
    ctx.report(_stiffness_findings(tables["stiffness"]))


def _first_cases(config: ExperimentConfig, tables) -> list[tuple[str, str]]:
    """(method, stiffness) of the first movement's simulated cases, in run order."""
    tracking = tables["tracking"]
    first = tracking[tracking.movement == _first_key(config)]
    return list(dict.fromkeys(zip(first.method, first.stiffness, strict=True)))


def _case_rows(
    config: ExperimentConfig, table: pd.DataFrame, method: str, label: str
) -> pd.DataFrame:
    """The rows of one case of the first movement in a per-frame table."""
    key = _first_key(config)
    return table[(table.movement == key) & (table.method == method) & (table.stiffness == label)]


def stats_row(problem: MovementCMEProblem, solution: MovementSolution, sim) -> dict:
    solves = solution.solves
    ocp = solution.method == "ocp"
    return {
        "movement": problem.desired.name,
        "stiffness": problem.label,
        "method": solution.method,
        "status": solves[0].status if ocp else f"{len(solves) - solution.failed_solves} optimal",
        "success": solution.failed_solves == 0,
        "iterations": int(sum(r.iterations for r in solves)),
        "wall_seconds": solution.wall_seconds,
        "build_seconds": float(sum(r.setup_seconds for r in solves)),
        "solve_seconds": float(sum(r.solve_seconds for r in solves)),
        "primal_residual": float(max(r.primal_residual for r in solves)),
        "objective": float(sum(r.objective for r in solves)),
        "tolerance": solves[0].extra.get("tolerance", np.nan) if ocp else np.nan,
        "message": solves[0].message if ocp else "",
        "clipped_fraction": solution.clipping_fraction,
        "torque_error_p99_pct": float(np.percentile(solution.torque_error_pct, 99)),
        "simulated": sim is not None and not sim.unstable,
    }


def collect(tables, model, problem, solution: MovementSolution, sim, detail: bool) -> None:
    """Append one case's rows; per-frame tables only for the detail movements."""
    desired, c = problem.desired, model.controlled_index
    cdofs = [model.dof_names[i] for i in c]
    key = {"movement": desired.name, "stiffness": problem.label, "method": solution.method}
    deviation = deviation_pct_rom(sim.q, desired.q, model.range_of_motion)
    tracked = np.arange(model.n_dofs) if problem.uncontrolled == "free" else c
    tables["tracking"].append(
        pd.DataFrame(
            {
                **key,
                "dof": [model.dof_names[i] for i in tracked],
                "controlled": [i in set(c) for i in tracked],
                "motion": [  # the DOFs the movement moves, and those it holds
                    "dynamic" if model.dof_names[i] in desired.moving_dofs else "static"
                    for i in tracked
                ],
                "mean_abs_dev_pct_rom": np.nanmean(deviation[:, tracked], axis=0),
                "max_abs_dev_pct_rom": np.nanmax(deviation[:, tracked], axis=0),
            }
        )
    )
    _, moment_arms = problem.kinematics.evaluate(desired.q)
    omega = coactivation(solution.excitation, moment_arms, c)
    k_desired = problem.k_star_target if problem.stiffness is not None else np.full(len(c), np.nan)
    n_t, n_m = solution.activation.shape
    per_dof = {"time": np.repeat(desired.time, len(c)), **key, "dof": np.tile(cdofs, n_t)}
    tables["stiffness"].append(
        pd.DataFrame(
            {
                **per_dof,
                "k_desired": np.tile(k_desired, n_t),
                "k_measured": solution.stiffness_measured.ravel(),
                "coactivation": omega.ravel(),
            }
        )
    )
    if not detail:
        return
    tables["cmes"].append(
        pd.DataFrame(
            {
                "time": np.repeat(desired.time, n_m),
                **key,
                "muscle": np.tile(model.muscle_names, n_t),
                "excitation": solution.excitation.ravel(),
                "activation": solution.activation.ravel(),
                "simulated_activation": sim.activation.ravel(),
                "clipped": solution.clipped.ravel(),
            }
        )
    )
    tables["torque_error"].append(
        pd.DataFrame({**per_dof, "error_pct_max_static_torque": solution.torque_error_pct.ravel()})
    )
    tables["trajectories"].append(
        pd.DataFrame(
            {
                "time": np.repeat(desired.time, model.n_dofs),
                **key,
                "dof": np.tile(model.dof_names, n_t),
                "q_desired": desired.q.ravel(),
                "q_simulated": sim.q.ravel(),
            }
        )
    )
    times = desired.time if len(solution.solves) == n_t else [np.nan] * len(solution.solves)
    tables["solves"].append(
        pd.DataFrame(
            [{"time": t, **key, **r.summary()} for t, r in zip(times, solution.solves, strict=True)]
        )
    )


def _mean_dev(model, problem, sim, exclude=()) -> float:
    c = [i for i in model.controlled_index if model.dof_names[i] not in exclude]
    dev = deviation_pct_rom(sim.q, problem.desired.q, model.range_of_motion)
    return float(np.nanmean(dev[:, c]))


def diagnostic_row(variant: str, model, problem, solution, sim) -> dict:
    return {
        "variant": variant,
        "stiffness": problem.label,
        "mean_abs_dev_pct_rom": _mean_dev(model, problem, sim),
        "mean_abs_dev_pct_rom_without_thumb": _mean_dev(model, problem, sim, THUMB),
        "clipping_fraction": solution.clipping_fraction,
        "torque_error_p99_pct": float(np.percentile(solution.torque_error_pct, 99)),
        "failed_solves": solution.failed_solves,
        "unstable": sim.unstable,
    }


def _summary(tracking: pd.DataFrame, stats: pd.DataFrame) -> str:
    controlled = tracking[tracking.controlled]
    first = controlled[controlled.movement == controlled.movement.iloc[0]]
    lines = []
    for method, part in first.groupby("method", sort=False):
        table = part.pivot_table(
            index="dof", columns="stiffness", values="mean_abs_dev_pct_rom", sort=False
        )
        table.loc["MEAN"] = table.mean()
        lines += [
            f"Tracking of {part.movement.iloc[0]} by the {method} method: mean |deviation| per "
            "controlled DOF, % of ROM (columns: stiffness x K*)",
            table.to_string(float_format=lambda v: f"{v:7.2f}"),
            "",
        ]
    if controlled.movement.nunique() > 1:
        means = controlled.pivot_table(
            index="movement",
            columns=["method", "stiffness"],
            values="mean_abs_dev_pct_rom",
            sort=False,
        )
        lines += [
            "Mean over the cDOFs per movement, % of ROM",
            means.to_string(float_format=lambda v: f"{v:6.2f}"),
            "",
        ]
    columns = [
        "movement",
        "stiffness",
        "method",
        "status",
        "iterations",
        "wall_seconds",
        "clipped_fraction",
        "torque_error_p99_pct",
    ]
    lines.append(stats[columns].to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    return "\n".join(lines)


def _findings(config: ExperimentConfig, tables) -> str:
    tracking, stats = tables["tracking"], tables["ocp_stats"]
    controlled = tracking[tracking.controlled]
    means = controlled.groupby(["method", "stiffness"], sort=False).mean_abs_dev_pct_rom.mean()
    lines = [
        "## Findings",
        "",
        "Mean deviation over the controlled DOFs and movements (% of ROM; seed: < 5% on "
        "most DOFs):",
    ]
    lines += [f"- {m}, stiffness {k}: {v:.2f}%" for (m, k), v in means.items()]
    if "motion" in controlled:  # result folders written before the column existed lack it
        by_motion = controlled.pivot_table(
            index=["method", "stiffness"],
            columns="motion",
            values="mean_abs_dev_pct_rom",
            sort=False,
        )
        lines += [
            "",
            "The same split into the cDOFs each movement moves (dynamic) and those it holds "
            "(static), % of ROM:",
            "",
            "```\n" + by_motion.to_string(float_format=lambda v: f"{v:6.2f}") + "\n```",
        ]
    failed = stats[~stats.success]
    lines += ["", f"Failed solves: {len(failed)} of {len(stats)} cases."]
    lines += [f"- {r.movement} {r.stiffness} {r.method}: {r.status}" for r in failed.itertuples()]
    lines += _ocp_targets(controlled, stats)
    lines += [
        "",
        "Torque reconstruction error at the cDOFs, 99th percentile (% of max static "
        "torque; seed: < 0.15%), first movement:",
    ]
    for method, label in _first_cases(config, tables):
        err = _case_rows(config, tables["torque_error"], method, label)
        values = err.error_pct_max_static_torque.to_numpy()
        non_thumb = err[~err.dof.isin(THUMB)].error_pct_max_static_torque.to_numpy()
        clipped = _case_rows(config, stats, method, label).clipped_fraction.iloc[0]
        lines.append(
            f"- {method}, stiffness {label}: all cDOFs {np.percentile(values, 99):.3f}%, without "
            f"the thumb CMC {np.percentile(non_thumb, 99):.4f}%; clipped excitations "
            f"{100 * clipped:.1f}%"
        )
    diagnostics = tables.get("diagnostics")
    if diagnostics is not None:
        lines += [
            "",
            "### Where the deviation of the sequential method comes from",
            "",
            "Each row re-runs the method with one suspected source removed or changed.",
            "",
            "```\n" + diagnostics.to_string(index=False, float_format="{:.3f}".format) + "\n```",
        ]
    return "\n".join(lines)


def _ocp_targets(controlled: pd.DataFrame, stats: pd.DataFrame) -> list[str]:
    """The issue's OCP targets measured on this run (nothing when no OCP ran)."""
    ocp = stats[stats.method == "ocp"]
    if ocp.empty:
        return []
    wall = ocp.wall_seconds
    lines = [
        "",
        "### The trajectory optimisation against its targets",
        "",
        f"- Converged: {int(ocp.success.sum())} of {len(ocp)} OCPs.",
    ]
    if "message" in ocp:
        retried = ocp[ocp.message.fillna("").str.contains("re-solved")]
        lines += [f"  - {r.movement} {r.stiffness}: {r.message}" for r in retried.itertuples()]
    lines += [
        f"- OCP wall seconds (build, solve, recovery; one core each): median {wall.median():.1f},"
        f" p90 {wall.quantile(0.9):.1f}, max {wall.max():.1f}, sum {wall.sum():.0f} "
        f"(target: <= 2 s per second of movement).",
        f"- Clipped excitations: OCP max {100 * ocp.clipped_fraction.max():.2f}%, sequential "
        f"{100 * stats[stats.method == 'sequential'].clipped_fraction.min():.1f}-"
        f"{100 * stats[stats.method == 'sequential'].clipped_fraction.max():.1f}%.",
    ]
    per_movement = controlled.pivot_table(
        index=["stiffness", "movement"], columns="method", values="mean_abs_dev_pct_rom"
    )
    if {"ocp", "sequential"} <= set(per_movement.columns) and "1" in per_movement.index:
        at_k = per_movement.loc["1"].dropna(subset=["ocp"])
        n = controlled[controlled.stiffness == "1"].movement.nunique()
        below = at_k.index[at_k.ocp < 5].tolist()
        worse = at_k[at_k.ocp > at_k.sequential]
        lines += [
            f"- At 1 x K*: OCP mean deviation < 5% of ROM on {len(below)} of {n} movements; "
            f"at least as good as the sequential method on {len(at_k) - len(worse)} of {n}.",
        ]
        lines += [
            f"  - worse: {m} (OCP {r.ocp:.2f}%, sequential {r.sequential:.2f}%)"
            for m, r in worse.iterrows()
        ]
    return lines


def _trace_figure(config: ExperimentConfig, tables, ctx: RunContext, method: str) -> None:
    """Desired and simulated angles of the first movement's cDOFs, one line per level."""
    labels = [k for m, k in _first_cases(config, tables) if m == method]
    traces = {k: _case_rows(config, tables["trajectories"], method, k) for k in labels}
    first = traces[labels[0]]
    cdofs = list(pd.unique(_case_rows(config, tables["stiffness"], method, labels[0]).dof))
    time = pd.unique(first.time)
    fig, axes = panel_grid(len(cdofs))
    for ax, name in zip(axes, cdofs, strict=True):
        ax.plot(time, first[first.dof == name].q_desired, "k--", lw=2, label="desired")
        for label, trace in traces.items():
            ax.plot(time, trace[trace.dof == name].q_simulated, lw=1.2, label=f"K = {label}")
        ax.set_title(name, fontsize=9)
    title = f"{_first_key(config)}, {method}"
    finish_angle_panels(ctx, fig, axes, title, f"kinematic_traces_{method}")


def _heatmap_figure(config: ExperimentConfig, tables, ctx: RunContext, method: str) -> None:
    """Excitations of the first movement at the method's last stiffness level."""
    plt = pyplot()

    label = [k for m, k in _first_cases(config, tables) if m == method][-1]
    cmes = _case_rows(config, tables["cmes"], method, label)
    muscles, time = list(pd.unique(cmes.muscle)), pd.unique(cmes.time)
    excitation = cmes.excitation.to_numpy().reshape(len(time), len(muscles))
    fig, ax = plt.subplots(figsize=(8, 8))
    extent = [time[0], time[-1], len(muscles), 0]
    im = ax.imshow(excitation.T, aspect="auto", cmap="viridis", vmin=0, vmax=1, extent=extent)
    ax.set_yticks(np.arange(len(muscles)) + 0.5, muscles, fontsize=6)
    ax.set_xlabel("time (s)")
    ax.set_title(f"CMEs of {_first_key(config)}, {method}, stiffness {label} x K*")
    fig.colorbar(im, ax=ax, label="excitation")
    fig.tight_layout()
    ctx.add_figure(f"cme_heatmap_{method}", fig)


def _deviation_boxplots(tracking: pd.DataFrame, ctx: RunContext) -> None:
    """Mean deviation per cDOF and movement, one box per stiffness level and method."""
    plt = pyplot()

    controlled = tracking[tracking.controlled]
    groups = list(controlled.groupby(["stiffness", "method"], sort=False))
    fig, ax = plt.subplots(figsize=(max(6, len(groups)), 4))
    ax.boxplot([g.mean_abs_dev_pct_rom.to_numpy() for _, g in groups])
    ax.set_xticks(range(1, len(groups) + 1), [f"{k}\n{m}" for (k, m), _ in groups], fontsize=8)
    ax.axhline(5.0, color="grey", ls=":", label="seed: < 5%")
    ax.set_ylabel("mean |deviation| per cDOF and movement (% ROM)")
    ax.set_xlabel("stiffness (x K*) and method")
    ax.legend()
    fig.tight_layout()
    ctx.add_figure("deviation_boxplots", fig)


def _stiffness_correlation(stiffness: pd.DataFrame) -> pd.DataFrame:
    """Pearson r between measured stiffness and coactivation (eq. 3-11) per method and cDOF,
    over every frame, movement and level (seed Fig. 3-6B/3-7B: mean r about 0.77)."""
    rows = []
    for (method, dof), part in stiffness.groupby(["method", "dof"], sort=False):
        k, omega = part.k_measured.to_numpy(), part.coactivation.to_numpy()
        ok = np.isfinite(k) & np.isfinite(omega)
        varied = ok.sum() > 2 and np.std(omega[ok]) > 0 and np.std(k[ok]) > 0
        r = np.corrcoef(k[ok], omega[ok])[0, 1] if varied else np.nan
        rows.append({"method": method, "dof": dof, "r": r})
    return pd.DataFrame(rows)


def _stiffness_findings(stiffness: pd.DataFrame) -> str:
    corr = _stiffness_correlation(stiffness)
    means = stiffness.groupby(["method", "stiffness"], sort=False)[["k_measured", "coactivation"]]
    lines = [
        "### Stiffness and coactivation during the movements (seed Fig. 3-6B, 3-7B)",
        "",
        "Correlation of measured stiffness with coactivation over frames, movements and "
        "levels, mean over the cDOFs (seed: mean r = 0.77):",
    ]
    for method, part in corr.groupby("method", sort=False):
        lines.append(f"- {method}: r = {np.nanmean(part.r):.2f}")
    lines += [
        "",
        "Mean measured stiffness (N m/rad) and coactivation per method and level:",
        "",
        "```\n" + means.mean().to_string(float_format="{:.3f}".format) + "\n```",
    ]
    return "\n".join(lines)


def _stiffness_figure(ctx: RunContext, stiffness: pd.DataFrame) -> None:
    """Measured stiffness against coactivation per method (seed Fig. 3-6B/3-7B)."""
    plt = pyplot()

    methods = list(dict.fromkeys(stiffness.method))
    fig, axes = plt.subplots(1, len(methods), figsize=(6 * len(methods), 4.5), squeeze=False)
    for ax, method in zip(axes[0], methods, strict=True):
        part = stiffness[stiffness.method == method]
        for level, group in part.groupby("stiffness", sort=False):
            ax.scatter(group.coactivation, group.k_measured, s=2, alpha=0.3, label=f"K = {level}")
        ax.set_title(method)
        ax.set_xlabel("coactivation (eq. 3-11)")
        ax.set_ylabel("measured stiffness (N m/rad)")
        ax.legend(fontsize=7, markerscale=4)
    fig.tight_layout()
    ctx.add_figure("stiffness_coactivation", fig)
