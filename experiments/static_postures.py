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
Chunks run on a process pool (``experiments.executor``), are written atomically and
resumed; a chunk's tables do not depend on the chunking.

Stages: setup, sweep (chunks), write, analysis, reference (fast path vs the CVXPY
reference, solver timings: ``solvers.static_reference``), derivative (exact vs
central-difference stiffness rows), figures. The analysis tables and
``report(config, tables, ctx)`` (figures and report text from the tables alone;
``experiments report DIR`` calls it on a result folder's saved tables) are in
``experiments.static_postures_report``.
Facts only the run knows go to tables first: ``static_meta`` (grid size, supinating group,
CME regression) and the ``timing`` table's ``note`` (recomputed chunks).
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from experiments.chunk_store import ChunkStore, read_sweep
from experiments.config import ConfigError
from experiments.executor import make_executor, run_sweep
from experiments.model_fields import (
    configured_k_star_table,
    load_configured_model,
    load_configured_parameters,
)
from experiments.report_tools import write_tables
from experiments.runner import RunContext
from experiments.static_postures_analysis import (
    cme_regression,
    coactivation_by_level,
    stiffness_regressions,
    summarize,
    timing_table,
)
from experiments.static_postures_config import SUPINATION_DOF, Config, read_polynomial_file
from experiments.static_postures_report import report
from problems.static_dataset import (
    PostureGrid,
    chunk_bounds,
    level_label,
)

__all__ = ["Config", "report", "run"]


@dataclass
class Setup:
    """What every worker builds once: model, parameters, kinematics, grid, scales."""

    model: Any
    params: Any
    grid: PostureGrid
    indices: np.ndarray
    k_star: np.ndarray
    torque_scale: np.ndarray
    derivatives: Any = None  # PolynomialDerivatives
    kinematics: Any = None  # a KinematicsProvider for central differences


def build_setup(config: Config) -> Setup:
    """Load the model and everything the chunks need (deterministic from the config)."""
    from ocp.kinematics_source import kinematics_provider
    from ocp.parameters import k_star
    from problems.static_cme import max_static_torque

    model = load_configured_model(config, config.stiffness_unit)
    if not config.gravity:
        model.mj_model.opt.gravity[:] = 0.0
    params = load_configured_parameters(config, model)
    grid = PostureGrid.from_model(model, config.n_levels, config.level_fraction, config.levels)
    if not config.full and config.n_postures > grid.n_postures:
        raise ConfigError(
            f"n_postures: {config.n_postures} is more than the grid's {grid.n_postures} "
            f"postures; allowed: 1 to {grid.n_postures}, or full: true for all of them"
        )
    indices = grid.subset(None if config.full else config.n_postures, config.seed)
    c = model.controlled_index
    exact = kinematics_provider(model, "exact")
    scale = max_static_torque(params, exact.at(model.neutral_posture)[1], c)
    setup = Setup(model, params, grid, indices, k_star(model), scale, kinematics=exact)
    if config.kinematics == "polynomial":
        from ocp.polynomials.cache import cached_polynomial_set
        from problems.static_stiffness import PolynomialDerivatives

        if config.polynomial_file:
            pset = read_polynomial_file(config.polynomial_file)
        else:
            pset = cached_polynomial_set(model, config.polynomial_mode)
        setup.derivatives = PolynomialDerivatives(pset, c)
        setup.kinematics = kinematics_provider(model, "polynomial", pset, compiled=False)
    return setup


def cost(config: Config, setup: Setup):
    """The static CME cost of the sweep (``StaticCMECost``; stiffness scale K*)."""
    from problems.static_cme import StaticCMECost

    return StaticCMECost.declare(
        setup.params, setup.torque_scale, setup.k_star, config.weights.cme()
    )


def posture_rows(config: Config, setup: Setup, q: np.ndarray, timing: dict[str, float]):
    """Inverse dynamics and the static rows of a batch of postures (``StaticRows``; its
    ``moment_arms`` are those at the cDOFs, all the measures need)."""
    from problems.static_cme import central_difference_rows
    from problems.static_dataset import static_inverse_dynamics
    from problems.static_stiffness import exact_rows

    c = setup.model.controlled_index
    t0 = time.process_time()
    tau = static_inverse_dynamics(setup.model, q)[:, c]
    t1 = time.process_time()
    if config.stiffness_derivative == "exact":
        lengths, moments, dmom = setup.derivatives.evaluate_controlled(q)
        rows = exact_rows(setup.params, lengths, moments, dmom, tau, np.arange(len(c)))
    else:
        rows = central_difference_rows(
            setup.kinematics, setup.params, q, tau, c, setup.model.range_of_motion
        )
    t2 = time.process_time()
    timing["inverse_dynamics"] = timing.get("inverse_dynamics", 0.0) + t1 - t0
    timing["rows"] = timing.get("rows", 0.0) + t2 - t1
    return rows


@dataclass
class StaticSweepTask:
    """One chunk = ``chunk_size`` consecutive entries of the (sorted) posture index list."""

    config: Config
    _setup: Setup | None = field(default=None, repr=False)

    def setup(self) -> None:
        if self._setup is None:
            self._setup = build_setup(self.config)

    def __getstate__(self) -> dict:  # the heavy state is rebuilt in each worker
        return {"config": self.config, "_setup": None}

    def n_chunks(self) -> int:
        self.setup()
        return len(chunk_bounds(len(self._setup.indices), self.config.chunk_size))

    def run_chunk(self, chunk: int) -> pd.DataFrame:
        from ocp.measures import coactivation
        from solvers.batch_qp import check_batch_solver, problem_sources, solve_static_levels

        self.setup()
        s, cfg = self._setup, self.config
        start, stop = chunk_bounds(len(s.indices), cfg.chunk_size)[chunk]
        index = s.indices[start:stop]
        multiples = cfg.multiples()
        n_lev = len(multiples)
        backend = check_batch_solver(cfg.solver)
        if backend == "native":  # warm starts along the grid's fixed neighbour chain
            postures, source = s.grid.warm_chain(index, s.indices)
        else:
            postures, source = index, np.full(len(index), -1)
        keep = np.searchsorted(postures, index)
        q_all = s.grid.postures(postures)
        timing: dict[str, float] = {}
        rows = posture_rows(cfg, s, q_all, timing)
        t0 = time.process_time()
        sol = solve_static_levels(
            rows, cost(cfg, s), multiples, problem_sources(source, multiples), backend
        )
        t_qp = time.process_time() - t0
        rows, q = rows.take(keep), q_all[keep]
        shape = (len(postures), n_lev)
        pick = {
            name: getattr(sol, name).reshape(*shape, *getattr(sol, name).shape[1:])[keep]
            for name in ("x", "objective", "status", "success", "iterations")
        }
        c = s.model.controlled_index
        names = s.model.controlled_dofs
        t1 = time.process_time()
        x = pick["x"]  # (N, L, n)
        torque = np.einsum("nim,nlm->nli", rows.torque_matrix, x)
        err_pct = 100.0 * np.abs(torque - rows.torque_target[:, None]) / s.torque_scale
        k_meas = -(
            np.einsum("nim,nlm->nli", rows.stiffness_matrix, x) + rows.passive_stiffness[:, None]
        )
        omega = coactivation(x, rows.moment_arms)
        cme_median = np.median(x, axis=2)
        tables = []
        for lev, multiple in enumerate(multiples):
            a = x[:, lev]
            table = {
                "posture": index,
                "stiffness": level_label(multiple),
                "multiple": np.nan if multiple is None else multiple,
                "status": pick["status"][:, lev],
                "success": pick["success"][:, lev],
                "objective": pick["objective"][:, lev],
                "iterations": pick["iterations"][:, lev],
                "torque_error_max_pct": err_pct[:, lev].max(axis=1),
                "cme_mean": a.mean(axis=1),
                "cme_max": a.max(axis=1),
                "cme_median": cme_median[:, lev],
            }
            for k, dof in enumerate(names):
                table[f"q_{dof}"] = q[:, c[k]]
            for k, dof in enumerate(names):
                table[f"torque_error_pct_{dof}"] = err_pct[:, lev, k]
                table[f"k_measured_{dof}"] = k_meas[:, lev, k]
                table[f"k_desired_{dof}"] = np.full(
                    len(index), np.nan if multiple is None else multiple * s.k_star[k]
                )
                table[f"coactivation_{dof}"] = omega[:, lev, k]
            for j, muscle in enumerate(s.model.muscle_names):
                table[f"u_{muscle}"] = a[:, j].astype(np.float32)
            tables.append(pd.DataFrame(table))
        out = pd.concat(tables, ignore_index=True)
        per_row = 1.0 / (len(index) * n_lev)
        out["seconds_qp"] = t_qp * per_row
        out["seconds_measures"] = (time.process_time() - t1) * per_row
        out["seconds_inverse_dynamics"] = timing["inverse_dynamics"] * per_row
        out["seconds_rows"] = timing["rows"] * per_row
        return out


def default_chunk_dir(config: Config) -> Path:
    from ocp.native.cache import cache_root

    return cache_root("static_postures") / config.fingerprint()


def sweep(
    config: Config, ctx: RunContext | None = None
) -> tuple[pd.DataFrame, Any, StaticSweepTask]:
    """Run (or resume) the chunked sweep; return the concatenated table and the sweep log."""
    task = StaticSweepTask(config)
    n = task.n_chunks()
    folder = Path(config.chunk_dir) if config.chunk_dir else default_chunk_dir(config)
    store = ChunkStore(folder, config.fingerprint())
    executor = make_executor(config.executor)

    with contextlib.ExitStack() as stack:
        bar = stack.enter_context(ctx.progress_bar("sweep chunks", n)) if ctx else None

        def progress(chunk: int, done: int, total: int) -> None:
            if bar is not None:
                bar.advance(done - bar.done)

        log = run_sweep(task, range(n), store, executor, resume=config.resume, on_chunk=progress)
        progress(-1, len(log.reused) + len(log.computed), n)  # reused chunks count as done
    if ctx is not None:
        ctx.record(
            "sweep", log.as_dict() | {"chunk_dir": str(folder), "chunks_kept": config.keep_chunks}
        )
        if not config.keep_chunks:
            ctx.after_success(store.remove)
        if log.recomputed:
            ctx.log(f"  recomputed chunks: {log.recomputed}")
    return read_sweep(store, range(n)), log, task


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
    dofs = setup.model.controlled_dofs
    seconds = [c for c in table.columns if c.startswith("seconds_")]
    cpu = {c.removeprefix("seconds_"): float(table[c].sum()) for c in seconds}
    with ctx.stage("write"):  # wall times go to the `timing` table, so this one is reproducible
        table = table.drop(columns=seconds)
        ctx.write_table("static_cmes", table, csv=False)
    tables = {"static_cmes": table}
    with ctx.stage("analysis"):
        unreachable = table[table["success"] & (table["torque_error_max_pct"] >= 0.15)]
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
    )
    with ctx.stage("figures"):
        report(config, tables, ctx)
