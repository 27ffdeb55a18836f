"""Experiment kind ``movement_cmes``: the seed's sequential CMEs for one movement, forward
simulated in MuJoCo and compared with the desired trajectory (``grasp.yaml``).

Stages: declare (inverse dynamics), solve (per-frame QP, inverse ECC), simulate (forward
check), diagnose (re-runs with one source of deviation removed at a time), report.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Annotated, Literal

import numpy as np
import pandas as pd
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, NonNegativeFloat, PositiveFloat

from experiments.config import ExperimentConfig
from experiments.runner import RunContext
from ocp.dynamics import MuscleDrivenSimulator
from ocp.measures import coactivation, deviation_pct_rom
from ocp.model import load_model
from ocp.movements import build_movement
from ocp.parameters import load_muscle_parameters
from problems.movement_cme import MovementCMEProblem, stiffness_label
from problems.static_cme import CMEWeights
from solvers.movement_solution import MovementSolution
from solvers.result import SolveError
from solvers.sequential import solve_sequential

THUMB = ("cmc_flexion_r", "cmc_abduction_r")


class Weights(BaseModel):
    """Block weights of the static CME rows after normalization."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    torque: PositiveFloat = 1.0
    metabolic: NonNegativeFloat = 1e-4
    stiffness: NonNegativeFloat = 1e-3


def _stiffness_level(value: object) -> str | float:
    if value == "any":
        return "any"
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
        raise ValueError(f"{value!r} is not allowed; use 'any' or a multiple of K* >= 0")
    return float(value)


StiffnessLevel = Annotated[str | float, BeforeValidator(_stiffness_level)]


class Config(ExperimentConfig):
    kind: Literal["movement_cmes"]
    model: str = Field("myohand_r", description="myo_sim model name or MJCF path")
    muscle_table: str | None = Field(None, description="muscle-parameter CSV (default: shipped)")
    joint_damping_scale: NonNegativeFloat = Field(1.0, description="scales the model's dof_damping")
    controlled_dofs: list[str] | None = Field(None, min_length=1)
    exclude_muscles: list[str] = Field(default_factory=list)
    movement: str = "grasp"
    variant: str = "neutral"
    stiffness: list[StiffnessLevel] = Field(
        default_factory=lambda: ["any", 0.0, 1.0],
        min_length=1,
        description="levels as multiples of K*, or 'any' for no stiffness rows",
    )
    uncontrolled_dofs: Literal["prescribed", "held", "free"] = "prescribed"
    solver: Literal["clarabel", "osqp"] = "clarabel"
    solver_options: dict[str, float | int | bool] = Field(default_factory=dict)
    weights: Weights = Weights()
    inverse_ecc: Literal["analytic", "discrete"] = "analytic"
    activation_rate: Literal["central", "forward"] = "central"
    diagnostics: bool = True
    on_failed_solve: Literal["error", "count"] = "error"


def _levels(config: Config) -> list[float | None]:
    return [None if s == "any" else float(s) for s in config.stiffness]


def _run_one(config, model, params, trajectory, level, **overrides):
    """Declare, solve and forward-simulate one stiffness level (with optional overrides)."""
    uncontrolled = overrides.get("uncontrolled", config.uncontrolled_dofs)
    problem = MovementCMEProblem.declare(
        model,
        params,
        trajectory,
        level,
        CMEWeights(**config.weights.model_dump()),
        uncontrolled=uncontrolled,
        excluded_muscles=tuple(config.exclude_muscles),
    )
    solution = solve_sequential(
        problem,
        config.solver,
        qp_options=config.solver_options,
        activation_rate=overrides.get("activation_rate", config.activation_rate),
        inverse_ecc=overrides.get("inverse_ecc", config.inverse_ecc),
    )
    simulator = MuscleDrivenSimulator(model, params, uncontrolled)
    if overrides.get("bypass_ecc"):
        sim = simulator.simulate(solution.activation, problem.desired, solution.activation[0], True)
    else:
        sim = simulator.simulate(solution.excitation, problem.desired, solution.activation[0])
    return problem, solution, sim


def run(config: Config, ctx: RunContext) -> None:
    with ctx.stage("load"):
        model = load_model(config.model, config.controlled_dofs)
        model.mj_model.dof_damping[:] *= config.joint_damping_scale
        params = load_muscle_parameters(model, config.muscle_table)
        trajectory = build_movement(model, config.movement, config.variant)
    c = model.controlled_index
    cdofs = [model.dof_names[i] for i in c]
    tables: dict[str, list[pd.DataFrame]] = {
        k: [] for k in ("cmes", "torque_error", "tracking", "trajectories", "stiffness", "solves")
    }
    runs = {}
    for level in _levels(config):
        label = stiffness_label(level)
        with ctx.stage("solve and simulate"):
            problem, solution, sim = _run_one(config, model, params, trajectory, level)
        runs[label] = (problem, solution, sim)
        failed = solution.failed_solves
        if failed and config.on_failed_solve == "error":
            bad = next(r for r in solution.solves if not r.success)
            raise SolveError(
                bad, f"stiffness {label}: {failed} of {len(solution.solves)} frames failed"
            )
        _collect(tables, model, config, problem, solution, sim, label)
    with ctx.stage("write tables"):
        for name, parts in tables.items():
            ctx.write_table(name, pd.concat(parts, ignore_index=True))
    tracking = pd.concat(tables["tracking"], ignore_index=True)
    diagnostics = None
    if config.diagnostics:
        with ctx.stage("diagnose"):
            diagnostics = _diagnose(config, model, params, trajectory, runs)
        ctx.write_table("diagnostics", diagnostics)
    with ctx.stage("report"):
        _figures(ctx, model, runs, cdofs)
        ctx.summary(_summary(tracking, runs))
        ctx.report(_findings(config, model, tracking, runs, diagnostics))


def _collect(tables, model, config, problem, solution: MovementSolution, sim, label) -> None:
    desired = problem.desired
    c = model.controlled_index
    time = desired.time
    names = model.muscle_names
    n_t, n_m = solution.activation.shape
    tables["cmes"].append(
        pd.DataFrame(
            {
                "time": np.repeat(time, n_m),
                "stiffness": label,
                "muscle": np.tile(names, n_t),
                "excitation": solution.excitation.ravel(),
                "activation": solution.activation.ravel(),
                "simulated_activation": sim.activation.ravel(),
                "clipped": solution.clipped.ravel(),
            }
        )
    )
    cdofs = [model.dof_names[i] for i in c]
    tables["torque_error"].append(
        pd.DataFrame(
            {
                "time": np.repeat(time, len(c)),
                "stiffness": label,
                "dof": np.tile(cdofs, n_t),
                "error_pct_max_static_torque": solution.torque_error_pct.ravel(),
            }
        )
    )
    _, moment_arms = problem.kinematics.evaluate(desired.q)
    omega = coactivation(solution.excitation, moment_arms, c)
    tables["stiffness"].append(
        pd.DataFrame(
            {
                "time": np.repeat(time, len(c)),
                "stiffness": label,
                "dof": np.tile(cdofs, n_t),
                "k_desired": np.tile(
                    problem.k_star_target
                    if problem.stiffness is not None
                    else np.full(len(c), np.nan),
                    n_t,
                ),
                "k_measured": solution.stiffness_measured.ravel(),
                "coactivation": omega.ravel(),
            }
        )
    )
    deviation = deviation_pct_rom(sim.q, desired.q, model.range_of_motion)
    tracked = np.arange(model.n_dofs) if problem.uncontrolled == "free" else c
    tables["tracking"].append(
        pd.DataFrame(
            {
                "movement": desired.name,
                "stiffness": label,
                "dof": [model.dof_names[i] for i in tracked],
                "controlled": [i in set(c) for i in tracked],
                "mean_abs_dev_pct_rom": np.nanmean(deviation[:, tracked], axis=0),
                "max_abs_dev_pct_rom": np.nanmax(deviation[:, tracked], axis=0),
            }
        )
    )
    tables["trajectories"].append(
        pd.DataFrame(
            {
                "time": np.repeat(time, model.n_dofs),
                "stiffness": label,
                "dof": np.tile(model.dof_names, n_t),
                "q_desired": desired.q.ravel(),
                "q_simulated": sim.q.ravel(),
            }
        )
    )
    tables["solves"].append(
        pd.DataFrame(
            [
                {"time": t, "stiffness": label, **r.summary()}
                for t, r in zip(time, solution.solves, strict=True)
            ]
        )
    )


def _mean_dev(model, problem, sim, exclude=()) -> float:
    c = [i for i in model.controlled_index if model.dof_names[i] not in exclude]
    dev = deviation_pct_rom(sim.q, problem.desired.q, model.range_of_motion)
    return float(np.nanmean(dev[:, c]))


def _diagnose(config: Config, model, params, trajectory, runs) -> pd.DataFrame:
    """Re-run with one suspected source of deviation removed or changed at a time.

    The row "as configured" reuses the main runs.
    """
    low_damping = load_model(config.model, config.controlled_dofs)
    low_damping.mj_model.dof_damping[:] *= 0.1 * config.joint_damping_scale
    no_passive = replace(params, f_pass=np.zeros_like(params.f_pass))
    variants = [
        ("discrete inverse ECC", {"inverse_ecc": "discrete"}, params, model),
        ("no ECC (activations applied directly)", {"bypass_ecc": True}, params, model),
        ("non-controlled DOFs held", {"uncontrolled": "held"}, params, model),
        ("non-controlled DOFs free", {"uncontrolled": "free"}, params, model),
        ("no passive force (Fpass = 0)", {}, no_passive, model),
        ("joint damping x 0.1", {}, params, low_damping),
    ]
    rows = [_diagnostic_row("as configured", model, *run) for run in runs.values()]
    for variant, overrides, variant_params, variant_model in variants:
        for level in _levels(config):
            run = _run_one(config, variant_model, variant_params, trajectory, level, **overrides)
            rows.append(_diagnostic_row(variant, model, *run))
    return pd.DataFrame(rows)


def _diagnostic_row(variant: str, model, problem, solution, sim) -> dict:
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


def _summary(tracking: pd.DataFrame, runs) -> str:
    controlled = tracking[tracking.controlled]
    table = controlled.pivot_table(
        index="dof", columns="stiffness", values="mean_abs_dev_pct_rom", sort=False
    )
    table.loc["MEAN"] = table.mean()
    lines = [
        "Tracking: mean |deviation| per controlled DOF, % of ROM (columns: stiffness x K*)",
        table.to_string(float_format=lambda v: f"{v:7.2f}"),
    ]
    stats = ["", "stiffness  clipped%  torque-err p99%  failed-solves"]
    for label, (_, sol, _) in runs.items():
        stats.append(
            f"{label:>9}  {100 * sol.clipping_fraction:8.1f}  "
            f"{np.percentile(sol.torque_error_pct, 99):15.3f}  {sol.failed_solves:13d}"
        )
    return "\n".join(lines + stats)


def _findings(config, model, tracking, runs, diagnostics) -> str:
    c = [model.dof_names[i] for i in model.controlled_index]
    lines = ["## Findings", ""]
    means = (
        tracking[tracking.controlled].groupby("stiffness", sort=False).mean_abs_dev_pct_rom.mean()
    )
    lines.append("Mean deviation over the controlled DOFs (% of ROM; seed: < 5% on most DOFs):")
    lines += [f"- stiffness {k}: {v:.2f}%" for k, v in means.items()]
    lines.append("")
    non_thumb = [i for i, d in enumerate(c) if d not in THUMB]
    lines.append(
        "Torque reconstruction error at the cDOFs, 99th percentile (% of max static "
        "torque; seed: < 0.15%):"
    )
    for label, (_, sol, _) in runs.items():
        err = sol.torque_error_pct
        lines.append(
            f"- stiffness {label}: all cDOFs {np.percentile(err, 99):.3f}%, without the "
            f"thumb CMC {np.percentile(err[:, non_thumb], 99):.4f}%"
        )
    lines += [
        "",
        "Clipping of the analytic inverse ECC (fraction of muscle-frames outside [0, 1]):",
    ]
    lines += [f"- stiffness {k}: {100 * s.clipping_fraction:.1f}%" for k, (_, s, _) in runs.items()]
    if diagnostics is not None:
        lines += [
            "",
            "### Where the deviation comes from",
            "",
            "Each row re-runs the method with one suspected source removed or changed.",
            "",
            "```\n" + diagnostics.to_string(index=False, float_format="{:.3f}".format) + "\n```",
        ]
    return "\n".join(lines)


def _figures(ctx: RunContext, model, runs, cdofs) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c = model.controlled_index
    rows = -(-len(c) // 4)
    fig, axes = plt.subplots(rows, 4, figsize=(14, 3 * rows), sharex=True, squeeze=False)
    desired = next(iter(runs.values()))[0].desired
    for ax in axes.ravel()[len(c) :]:
        ax.set_visible(False)
    for ax, i, name in zip(axes.ravel(), c, cdofs, strict=False):
        ax.plot(desired.time, desired.q[:, i], "k--", lw=2, label="desired")
        for label, (_, _, sim) in runs.items():
            ax.plot(desired.time, sim.q[:, i], lw=1.2, label=f"K = {label}")
        ax.set_title(name, fontsize=9)
    axes[0, 0].legend(fontsize=7)
    fig.supxlabel("time (s)")
    fig.supylabel("angle (rad)")
    fig.tight_layout()
    ctx.add_figure("kinematic_traces", fig)
    label, (problem, sol, _) = list(runs.items())[-1]
    fig, ax = plt.subplots(figsize=(8, 8))
    im = ax.imshow(
        sol.excitation.T,
        aspect="auto",
        cmap="viridis",
        vmin=0,
        vmax=1,
        extent=[problem.desired.time[0], problem.desired.time[-1], model.n_muscles, 0],
    )
    ax.set_yticks(np.arange(model.n_muscles) + 0.5, model.muscle_names, fontsize=6)
    ax.set_xlabel("time (s)")
    ax.set_title(f"CMEs at stiffness {label} x K*")
    fig.colorbar(im, ax=ax, label="excitation")
    fig.tight_layout()
    ctx.add_figure("cme_heatmap", fig)
