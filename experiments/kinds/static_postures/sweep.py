"""The chunked sweep of ``static_postures``: the problem set-up, the static CME of every grid
posture at every level (a chunk per task), and the sweep over the executor."""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from experiments.core.config import ConfigError
from experiments.core.context import RunContext
from experiments.fields.model import (
    load_configured_model,
    load_configured_parameters,
)
from experiments.kinds.static_postures.config import Config, read_polynomial_file
from experiments.sweep.chunk_store import ChunkStore, read_sweep
from experiments.sweep.executor import make_executor, run_sweep
from experiments.sweep.ownership import owned_store
from problems.static_dataset import (
    PostureGrid,
    chunk_bounds,
    level_label,
)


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


def _quiet(message: str) -> None:
    """No log outside a run."""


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
    # this run owns the folder until its chunks are read back (experiments.sweep.ownership)
    store = owned_store(
        ChunkStore, folder, config.fingerprint(), not config.chunk_dir, ctx.log if ctx else _quiet
    )
    executor = make_executor(config.executor)

    try:
        with contextlib.ExitStack() as stack:
            bar = stack.enter_context(ctx.progress_bar("sweep chunks", n)) if ctx else None

            def progress(chunk: int, done: int, total: int) -> None:
                if bar is not None:
                    bar.advance(done - bar.done)

            log = run_sweep(
                task,
                range(n),
                store,
                executor,
                resume=config.resume and not store.private,
                on_chunk=progress,
            )
            progress(-1, len(log.reused) + len(log.computed), n)  # reused chunks count as done
        table = read_sweep(store, range(n))
    finally:
        store.release()
    kept = config.keep_chunks and not store.private
    if ctx is not None:
        ctx.record("sweep", log.as_dict() | {"chunk_dir": str(store.folder), "chunks_kept": kept})
        if not kept:
            ctx.after_success(store.remove)
        if log.recomputed:
            ctx.log(f"  recomputed chunks: {log.recomputed}")
    elif store.private:
        store.remove()
    return table, log, task
