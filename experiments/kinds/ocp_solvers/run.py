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

import pandas as pd

from experiments.core.context import RunContext
from experiments.kinds.ocp_solvers.config import Config, solver_runs
from experiments.kinds.ocp_solvers.report import report
from ocp.kinematics_source import kinematics_provider
from ocp.model import load_model
from ocp.movements import build_movement, movement_keys
from ocp.parameters import load_muscle_parameters
from problems.movement_cme import MovementCMEProblem, stiffness_label
from solvers.ocp_comparison import compare_ocp_solvers

__all__ = ["Config", "report", "run"]


#: what of ``ocp_solver_comparison`` differs between two runs: wall and CPU time, and the
#: machine's load around them (``solvers.ocp_comparison.compare_ocp_solvers``)
TIMING = [
    "wall_seconds",
    "cpu_seconds",
    "solve_seconds",
    "ms_per_iteration",
    "cpu_ms_per_iteration",
    "load_average_start",
    "load_average_end",
]


def _load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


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
        for row in compare_ocp_solvers(problem, *solver_runs(config)):
            rows.append({"movement": key, "stiffness": stiffness_label(level), **row})
    # written once, when every case is solved: an interrupted run keeps nothing (the
    # runner removes its partial folder) and its cases are not resumable: rerun it
    table = pd.DataFrame(rows)
    table["load_average_start"] = load_before
    table["load_average_end"] = _load()
    ctx.write_table("ocp_solver_comparison", table, timing=TIMING)
    report(config, {"ocp_solver_comparison": table}, ctx)
