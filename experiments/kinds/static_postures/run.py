"""Experiment kind ``static_postures``: static CMEs over the postures (docs/spec.md, section 2).

Every posture of the 5^8 grid (``problems.static_dataset``), or a seeded random subset of
it, is solved at every stiffness level ("any", 0, 0.5, 1, 1.5, 2 x K*). Inverse dynamics
(``static_inverse_dynamics`` = ``mj_inverse`` at rest, gravity on, forearm fixed as
MyoHand is compiled) run once per posture for all levels. The rows come from the
polynomial kinematics with the exact stiffness derivative (``problems.static_stiffness``),
or from MuJoCo with the seed's central differences. The QPs go through the fast path
(``solvers.batch_qp.solve_static_levels``: all levels of a chunk in one native C call,
warm-started along the grid's neighbour chain and the levels,
``solvers.batch_qp.problem_sources``).
Chunks run on a process pool (``experiments.sweep.executor``), are written atomically and
resumed; a chunk's tables do not depend on the chunking.

Stages: setup, sweep (chunks), write, analysis, reference (fast path vs the CVXPY
reference, solver timings: ``solvers.static_reference``), derivative (exact vs
central-difference stiffness rows), figures. The analysis tables and
``report(config, tables, ctx)`` (figures and report text from the tables alone;
``experiments report DIR`` calls it on a result folder's saved tables) are in
``experiments.kinds.static_postures.report``.
Facts only the run knows go to tables first: ``static_meta`` (grid size, supinating group,
CME regression) and the ``timing`` table's ``note`` (recomputed chunks).
"""

from __future__ import annotations

import time

import numpy as np
import pandas as pd

from experiments.core.context import RunContext
from experiments.fields.model import (
    configured_k_star_table,
)
from experiments.kinds.static_postures.analysis import (
    cme_regression,
    coactivation_by_level,
    stiffness_regressions,
    summarize,
    timing_table,
)
from experiments.kinds.static_postures.config import SUPINATION_DOF, Config
from experiments.kinds.static_postures.report import report
from experiments.kinds.static_postures.sweep import (
    Setup,
    build_setup,
    cost,
    posture_rows,
    sweep,
)
from experiments.reporting.seed_figures import TORQUE_ERROR_PCT
from experiments.reporting.tools import write_tables

__all__ = ["Config", "report", "run"]


# ------------------------------------------------------------------- reference and FD


def reference_check(config: Config, setup: Setup, rng: np.random.Generator, backend: str):
    """``solvers.static_reference.reference_check`` on random aligned blocks of
    n_levels^2 grid postures (the last two cDOFs over all their levels), so that, as in
    the sweep, every posture but the first of a block has its grid neighbour solved before
    it; returns (per-problem table, timing table)."""
    from solvers.batch_qp import problem_sources
    from solvers.static_reference import reference_check as check

    grid = setup.grid
    block = min(grid.n_levels**2, grid.n_postures)
    n_blocks = min(-(-config.reference_postures // block), grid.n_postures // block)
    starts = block * np.sort(rng.choice(grid.n_postures // block, size=n_blocks, replace=False))
    idx = (starts[:, None] + np.arange(block)[None, :]).ravel()
    rows = posture_rows(config, setup, grid.postures(idx), {})
    multiples = config.multiples()
    blocks = []
    for b in range(n_blocks):
        sel = np.arange(b * block, (b + 1) * block)
        blocks.append((sel, problem_sources(grid.warm_chain(idx[sel], idx[sel])[1], multiples)))
    return check(rows, cost(config, setup), setup.params, multiples, idx, blocks, backend)


def derivative_comparison(config: Config, setup: Setup, table: pd.DataFrame, rng) -> pd.DataFrame:
    """Exact vs central-difference stiffness rows on the same kinematics, per cDOF."""
    from problems.static_cme import central_difference_rows
    from problems.static_stiffness import compare_stiffness_rows, exact_rows

    n = min(config.derivative_postures, len(setup.indices))
    if setup.derivatives is None or n == 0:  # derivative_postures: 0 skips the comparison
        return pd.DataFrame()
    idx = np.sort(rng.choice(setup.indices, size=n, replace=False))
    q = setup.grid.postures(idx)
    c = setup.model.controlled_index
    tau = np.zeros((n, len(c)))
    lengths, moments, dmom = setup.derivatives.evaluate(q)
    ex = exact_rows(setup.params, lengths, moments, dmom, tau, c)
    fd = central_difference_rows(
        setup.kinematics, setup.params, q, tau, c, setup.model.range_of_motion
    )
    sol = table[(table["stiffness"] == "1") & table["posture"].isin(idx)].set_index("posture")
    u_cols = [f"u_{m}" for m in setup.model.muscle_names]
    a = sol.loc[idx, u_cols].to_numpy(dtype=float) if len(sol) == n else None
    dofs = setup.model.controlled_dofs
    return pd.DataFrame(compare_stiffness_rows(ex, fd, dofs, setup.k_star, a))


# ----------------------------------------------------------------------------- meta


def supinating_group(model) -> list[str]:
    """MyoHand has no supinator: every muscle whose moment arm on ``pro_sup_r`` at the
    neutral posture opposes PT/PQ (> 1e-4 m) stands in for it in Fig. 3-5."""
    from ocp.kinematics_source import kinematics_provider

    j_ps = model.dof_names.index(SUPINATION_DOF)
    _, m0 = kinematics_provider(model, "exact").at(model.neutral_posture)
    return [n for n, v in zip(model.muscle_names, m0[:, j_ps], strict=True) if v > 1e-4]


def static_meta(setup: Setup, table: pd.DataFrame) -> pd.DataFrame:
    """``static_meta``: the one-row facts the report needs beside the tables: the full
    grid's size, the supinating group of Fig. 3-5 and the CME regression of Fig. 3-4."""
    slope, intercept, r = cme_regression(table)
    return pd.DataFrame(
        [
            {
                "grid_postures": setup.grid.n_postures,
                "supinating_group": ",".join(supinating_group(setup.model)),
                "cme_slope_pct_per_kstar": slope,
                "cme_intercept_pct": intercept,
                "cme_r": r,
            }
        ]
    )


# ----------------------------------------------------------------------------- run


#: the wall-time columns of the table ``solver_comparison`` (``solver_comparison()``)
COMPARISON_TIMING = [
    "us_per_qp_median",
    "us_per_qp_p25",
    "us_per_qp_p75",
    "qps_per_s",
    "speedup_vs_cvxpy_clarabel",
]


def check_failures(config: Config, table: pd.DataFrame) -> None:
    """Fail the run (exit 3) when every QP failed, or with ``on_failed_solve: error`` when
    any did; otherwise failures stay counted rows (``success`` False).

    Raises
    ------
    NoSolution
        Naming the first failed posture, level and status, and how many failed.
    """
    from solvers.result import NoSolution

    failed = table[~table["success"].astype(bool)]
    if failed.empty or (config.on_failed_solve == "count" and len(failed) < len(table)):
        return
    first = failed.iloc[0]
    where = (
        f"posture {int(first['posture'])} stiffness {first['stiffness']}: status "
        f"{first['status']!r}, objective {float(first['objective']):g}"
    )
    if len(failed) == len(table):
        raise NoSolution(f"every one of the {len(table)} QPs failed (first: {where})")
    raise NoSolution(
        f"{len(failed)} of {len(table)} QPs failed (first: {where}); on_failed_solve: count "
        "keeps them as counted rows"
    )


def run(config: Config, ctx: RunContext) -> None:
    from solvers.batch_qp import check_batch_solver
    from solvers.static_reference import solver_comparison

    backend = check_batch_solver(config.solver)
    with ctx.stage("setup"):
        setup = build_setup(config)
    n_post = len(setup.indices)
    ctx.log(f"{n_post} postures x {len(config.stiffness_levels)} levels, backend {backend}")
    with ctx.stage("sweep"):
        t0 = time.perf_counter()
        table, log, _ = sweep(config, ctx)
        sweep_s = time.perf_counter() - t0
    check_failures(config, table)
    dofs = setup.model.controlled_dofs
    seconds = [c for c in table.columns if c.startswith("seconds_")]
    cpu = {c.removeprefix("seconds_"): float(table[c].sum()) for c in seconds}
    with ctx.stage("write"):  # wall times go to the `timing` table, so this one is reproducible
        table = table.drop(columns=seconds)
        ctx.write_table("static_cmes", table, csv=False)
    tables = {"static_cmes": table}
    with ctx.stage("analysis"):
        unreachable = table[table["success"] & (table["torque_error_max_pct"] >= TORQUE_ERROR_PCT)]
        tables |= write_tables(
            ctx,
            {
                "static_summary": summarize(table, dofs),
                "stiffness_regression": stiffness_regressions(table, dofs, setup.k_star),
                "coactivation": coactivation_by_level(table, dofs),
                "unreachable": unreachable[
                    ["posture", "stiffness", "torque_error_max_pct"] + [f"q_{d}" for d in dofs]
                ],
                "static_meta": static_meta(setup, table),
                "k_star": configured_k_star_table(setup.model),
            },
        )
    rng = np.random.default_rng(config.seed + 1)
    with ctx.stage("reference"):
        if config.reference_postures:
            ref, timing = reference_check(config, setup, rng, backend)
            if len(ref):
                tables |= write_tables(
                    ctx,
                    {
                        "reference_check": ref,
                        "solver_timing": timing,
                        "solver_comparison": solver_comparison(ref, timing),
                    },
                    timing={"solver_timing": True, "solver_comparison": COMPARISON_TIMING},
                )
    with ctx.stage("derivative"):
        deriv = derivative_comparison(config, setup, table, rng)
        if len(deriv):
            tables |= write_tables(ctx, {"stiffness_derivative": deriv})
    tables |= write_tables(
        ctx,
        {
            "timing": timing_table(
                config, n_post, len(table), cpu, log, sweep_s, setup.grid.n_postures
            )
        },
        timing={"timing": True},
    )
    with ctx.stage("figures"):
        report(config, tables, ctx)
