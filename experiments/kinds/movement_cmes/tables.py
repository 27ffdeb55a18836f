"""The movement_cmes result tables of one solved movement: solve statistics, the rows of
every table (``collect``) and the diagnostic variants' rows (tracking without the thumb)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ocp.measures import coactivation, deviation_pct_rom
from ocp.model import base_name
from problems.movement_cme import MovementCMEProblem
from solvers.movement_solution import MovementSolution

__all__ = ["FINGERS", "THUMB", "case_tracking", "collect", "diagnostic_row", "stats_row"]

THUMB = ("cmc_flexion", "cmc_abduction")
FINGERS = ("mcp2_flexion", "mcp3_flexion", "mcp4_flexion", "mcp5_flexion")


def case_tracking(
    tracking: pd.DataFrame, keys: tuple[str, ...] = ("movement", "stiffness", "method")
) -> pd.Series:
    """Each case's tracking from the ``tracking`` table: the mean |deviation| over its
    cDOFs (% of ROM), indexed by ``keys`` in the order the cases come."""
    controlled = tracking[tracking.controlled]
    return controlled.groupby(list(keys), sort=False).mean_abs_dev_pct_rom.mean()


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
    c = [i for i in model.controlled_index if base_name(model.dof_names[i]) not in exclude]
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
