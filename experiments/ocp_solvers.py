"""Kind ``ocp_solvers``: the trajectory optimisation of dynamic CMEs by several solvers,
side by side in one run on the same movements and stiffness levels (a benchmark: it writes
a timing table, nothing asserts on time).

Per movement and level, the sequential solution is computed once and every solver starts
from it (``solvers.ocp_comparison.compare_ocp_solvers``). Table ``ocp_solver_comparison``:
iterations, wall and CPU seconds, ms per iteration, the objective at the optimum and its
relative difference from the first solver's (the reference, IPOPT), and the tracking in %
of ROM, with the machine's load average at the start and end of the run.
"""

from __future__ import annotations

import os
from dataclasses import replace
from typing import Literal

import pandas as pd
from pydantic import Field

from experiments.config import ExperimentConfig, checking
from experiments.movement_cmes import StiffnessLevel
from experiments.movement_options import OCPOptions
from experiments.report_tools import Tables, md_table
from experiments.runner import RunContext
from experiments.targets import Measurement, report_targets
from ocp.kinematics_source import kinematics_provider
from ocp.model import load_model
from ocp.movements import build_movement, movement_keys
from ocp.parameters import load_muscle_parameters
from problems.movement_cme import MovementCMEProblem, stiffness_label
from solvers.ocp_comparison import compare_ocp_solvers

__all__ = ["Config", "report", "run", "target_measurements"]


class Config(ExperimentConfig):
    kind: Literal["ocp_solvers"]
    model: str = Field("myohand_r", description="myo_sim model name or MJCF path")
    movements: list[str] = Field(
        default_factory=lambda: ["grasp/neutral"],
        min_length=1,
        description="'name' or 'name/variant' from the movement library, or 'all' (17)",
    )
    stiffness: list[StiffnessLevel] = Field(
        default_factory=lambda: [0.0, 1.0],
        min_length=1,
        description="levels as multiples of K*, or 'any' for no stiffness rows",
    )
    solvers: list[Literal["ipopt", "sqp_hpipm"]] = Field(
        default_factory=lambda: ["ipopt", "sqp_hpipm"],
        min_length=1,
        description="OCP solvers of the reachable formulation; the first is the reference "
        "of objective_rel_diff",
    )
    reference_tol: float | None = Field(
        1e-10,
        ge=1e-14,
        le=1.0,
        description="also solve by IPOPT at this tolerance (max_iter 1000, no fallback; the "
        "stall watch stops it as 'Stalled' once its objective has settled to 1e-6 over "
        "ocp.stall_window iterations): the reference optimum of objective_rel_diff "
        "(IPOPT's default 1e-8 is absolute and stops early on small objectives); null: the "
        "first solver is the reference; 1e-14..1",
    )
    ocp: OCPOptions = OCPOptions()

    def check(self) -> None:
        """The model and the movements (names in the library, every frame inside the joint
        ranges): what ``run`` would reject, before it solves.

        Raises
        ------
        FieldError
            The first field that fails.
        """
        with checking("model"):
            model = load_model(self.model)
        with checking("movements"):
            for key in movement_keys(self.movements, None):
                trajectory = build_movement(model, *key.split("/", 1))
                model.check_posture(trajectory.q, field_name=f"movement {key}")


def _load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def _runs(config: Config) -> tuple[dict, str]:
    """The runs by label and the reference label."""
    base = config.ocp.options()
    runs = {solver: replace(base, solver=solver) for solver in config.solvers}
    if config.reference_tol is None:
        return runs, config.solvers[0]
    label = f"ipopt_tol_{config.reference_tol:g}"
    runs[label] = replace(
        base, solver="ipopt", tol=config.reference_tol, max_iter=1000, fallback_tol=None
    )
    return runs, label


def run(config: Config, ctx: RunContext) -> None:
    """Solve every movement x level by every solver; write the table, then the report."""
    model = load_model(config.model)
    params = load_muscle_parameters(model)
    kinematics = kinematics_provider(model, "exact")
    cases = [
        (key, None if s == "any" else float(s))
        for key in movement_keys(config.movements)
        for s in config.stiffness
    ]
    load_before = _load()
    rows: list[dict] = []
    for key, level in ctx.progress(cases, "movements x levels"):
        trajectory = build_movement(model, *key.split("/", 1))
        problem = MovementCMEProblem.declare(
            model, params, trajectory, level, kinematics=kinematics
        )
        for row in compare_ocp_solvers(problem, *_runs(config)):
            rows.append({"movement": key, "stiffness": stiffness_label(level), **row})
        table = pd.DataFrame(rows)  # rewritten after every case: an interrupted run keeps
        table["load_average_start_seconds"] = load_before  # its finished cases
        table["load_average_end_seconds"] = _load()  # '*seconds': a timing column
        ctx.write_table("ocp_solver_comparison", table)
    report(config, {"ocp_solver_comparison": table}, ctx)


def report(config: Config, tables: Tables, ctx: RunContext) -> None:
    """The side-by-side table (``experiments report DIR`` rebuilds it from the table)."""
    table = tables["ocp_solver_comparison"]
    solved = table[table["run"] != "sequential"]
    columns = [
        "movement", "stiffness", "run", "status", "iterations", "ms_per_iteration",
        "wall_seconds", "cpu_seconds", "objective", "objective_rel_diff", "tracking_pct_rom",
    ]  # fmt: skip
    sequential = table[table["run"] == "sequential"][["movement", "stiffness", "tracking_pct_rom"]]
    load = (
        f"load average (1, 5, 15 min) {table['load_average_start_seconds'].iloc[0]} at the "
        f"start, {table['load_average_end_seconds'].iloc[0]} at the end"
    )
    ctx.report(
        "## OCP solvers side by side\n\n"
        f"Reference of objective_rel_diff: {_runs(config)[1]}; {load}.\n\n"
        + md_table(solved[columns], ".4g")
    )
    ctx.report(
        "## Sequential tracking (the warm start)\n\n"
        + md_table(sequential.rename(columns={"tracking_pct_rom": "sequential_pct_rom"}))
    )
    by_solver = solved.groupby("run", sort=False)
    summary = by_solver.agg(
        converged=("success", "sum"),
        n=("success", "size"),
        iterations=("iterations", "median"),
        ms_per_iteration=("ms_per_iteration", "median"),
        wall_seconds=("wall_seconds", "sum"),
        cpu_seconds=("cpu_seconds", "sum"),
        max_abs_objective_rel_diff=("objective_rel_diff", lambda s: s.abs().max()),
        tracking_pct_rom=("tracking_pct_rom", "mean"),
    ).reset_index()
    ctx.report("## Per solver (medians, sums)\n\n" + md_table(summary))
    ctx.summary(md_table(summary))
    reference = _runs(config)[1]
    report_targets(ctx, "ocp_solvers", target_measurements(summary, reference))


def target_measurements(summary: pd.DataFrame, reference: str) -> list[Measurement]:
    """Issue 16 item 1's goal per solver run (the reference run left out): the same optima
    (``max_abs_objective_rel_diff``) and every solve converged.

    Parameters
    ----------
    summary
        One row per run: ``run``, ``converged``, ``n`` (solves) and
        ``max_abs_objective_rel_diff``.
    reference
        The run whose optimum the others are measured against.

    Returns
    -------
    list of Measurement
        Two per run.
    """
    rows = summary[summary["run"] != reference]
    return [
        measurement
        for _, row in rows.iterrows()
        for measurement in (
            Measurement(
                "objective_vs_reference",
                float(row.max_abs_objective_rel_diff),
                row.run,
                "see the side-by-side table: an objective below the reference's means the "
                "reference stopped early",
            ),
            Measurement("converged_fraction", float(row.converged / row.n), row.run),
        )
    ]
