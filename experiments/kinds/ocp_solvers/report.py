"""The report of the ``ocp_solvers`` kind, drawn from the saved tables alone
(``experiments report DIR`` rebuilds exactly what a run wrote)."""

from __future__ import annotations

import pandas as pd

from experiments.core.context import RunContext
from experiments.kinds.ocp_solvers.config import Config, solver_runs
from experiments.kinds.ocp_solvers.targets import TARGETS
from experiments.reporting.targets import Measurement, report_targets
from experiments.reporting.tools import Tables, md_table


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
        f"load average (1, 5, 15 min) {table['load_average_start'].iloc[0]} at the "
        f"start, {table['load_average_end'].iloc[0]} at the end"
    )
    ctx.report(
        "## OCP solvers side by side\n\n"
        f"Reference of objective_rel_diff: {solver_runs(config)[1]}; {load}.\n\n"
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
    reference = solver_runs(config)[1]
    report_targets(ctx, TARGETS, target_measurements(summary, reference))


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
