"""Experiment kind ``movement_cmes``: CMEs for library movements by the seed's sequential
method and/or the trajectory optimisation, forward simulated in MuJoCo and compared with
the desired trajectory (``grasp.yaml``, ``movements.yaml``).

Stages: declare (inverse dynamics), sequential (per-frame QP, inverse ECC), ocp (CasADi
trajectory optimisation warm-started from the sequential solution), simulate (forward
check), diagnose (sequential re-runs with one source of deviation removed at a time),
report. The science is the library's: ``problems.MovementCMEProblem.declare``,
``solvers.movement.solve_movement`` and ``solvers.movement.forward_check``; this module
maps the config onto them and runs the movement x stiffness cases. The tables' rows and
the report (``report(config, tables, ctx)``, from the saved tables alone, so
``experiments report DIR`` rebuilds exactly what a run wrote) are in
``experiments/kinds/movement_cmes/report.py``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from experiments.core.context import RunContext
from experiments.fields.model import (
    configured_k_star_table,
    load_configured_model,
    load_configured_parameters,
)
from experiments.kinds.movement_cmes.config import Config, movement_models
from experiments.kinds.movement_cmes.report import report
from experiments.kinds.movement_cmes.tables import collect, diagnostic_row, stats_row
from experiments.reporting.gl import check_frame_size, check_gl
from experiments.reporting.tools import write_tables
from experiments.sweep.chunk_store import IncompleteResult, TableSetStore
from experiments.sweep.executor import make_executor, run_sweep
from experiments.sweep.ownership import owned_store
from ocp.kinematics_source import kinematics_provider
from ocp.movements import movement_keys
from ocp.movements.entries import (
    build_movements,
    movement_entry_keys,
)
from problems.movement_cme import MovementCMEProblem, stiffness_label
from problems.static_cme import CMEWeights
from solvers.forward_spread import forward_spread
from solvers.movement import (
    SequentialOptions,
    check_solves,
    forward_check,
    solve_movement,
)
from solvers.movement_solution import MovementSolution
from solvers.result import NoSolution


def _levels(config: Config) -> list[float | None]:
    return [None if s == "any" else float(s) for s in config.stiffness]


def sequential_options(config: Config) -> SequentialOptions:
    """The configured options of the sequential method."""
    return SequentialOptions(
        qp_solver=config.solver,
        qp_options=config.solver_options,
        activation_rate=config.activation_rate,
        inverse_ecc=config.inverse_ecc,
        torque_tracking=config.torque_tracking,
    )


def run_one(config: Config, model, params, kinematics, trajectory, level, **overrides):
    """Declare, solve by the sequential method and forward-check one movement at one
    stiffness level through the library (``solvers.movement``); returns (problem,
    solution, simulation). Failed frames are counted here; ``check_solves`` raises.

    ``overrides`` (the diagnosis): ``uncontrolled``, ``activation_rate``, ``inverse_ecc``,
    ``bypass_ecc`` (simulate the activations directly, no ECC)."""
    problem = MovementCMEProblem.declare(
        model,
        params,
        trajectory,
        level,
        CMEWeights(**config.weights.model_dump()),
        uncontrolled=overrides.get("uncontrolled", config.uncontrolled_dofs),
        kinematics=kinematics,
        excluded_muscles=tuple(config.exclude_muscles),
    )
    options = replace(
        sequential_options(config),
        activation_rate=overrides.get("activation_rate", config.activation_rate),
        inverse_ecc=overrides.get("inverse_ecc", config.inverse_ecc),
    )
    solution = solve_movement(problem, "sequential", sequential=options, on_failed="count")
    check = forward_check(problem, solution, bypass_ecc=overrides.get("bypass_ecc", False))
    return problem, solution, check.simulation


def check_solution(config: Config, solution: MovementSolution, context: str) -> None:
    """``solvers.movement.check_solves`` unless ``on_failed_solve: count``."""
    if config.on_failed_solve == "error":
        check_solves(solution, context)


@dataclass
class _CaseState:
    """What every case of a run shares: built once per process. ``models`` holds, per
    movement, the model with that movement's cDOFs (the same object for every library
    movement; a view with the moving columns of a joint-angle file unless
    ``controlled_dofs`` is configured); ``warnings`` the joint-angle files' warnings."""

    model: Any
    params: Any
    kinematics: Any
    trajectories: dict[str, Any]
    models: dict[str, Any]
    warnings: list[str]


TABLES = ("cmes", "torque_error", "tracking", "trajectories", "stiffness", "solves")
#: the wall-time columns of the tables (``experiments compare --ignore-timing``)
TIMING: dict[str, bool | list[str]] = {
    "solves": ["solve_seconds", "setup_seconds"],
    "ocp_stats": ["wall_seconds", "build_seconds", "solve_seconds"],
}


@dataclass
class MovementCaseTask:
    """The movement x stiffness grid as an executor task: chunk i is case i of ``cases()``.

    A chunk declares the movement at its level, solves it by the configured methods,
    forward-simulates each solution and returns its rows of every table (``TABLES``, plus
    ``ocp_stats`` and, for the first movement, the ``as configured`` rows of the diagnosis).
    The heavy state (model, muscle table, kinematics, trajectories) is built once per
    process by ``setup()`` and is not pickled.
    """

    config: Config
    state: _CaseState | None = field(default=None, repr=False, compare=False)

    def __getstate__(self) -> dict[str, Any]:
        return {"config": self.config, "state": None}  # each process builds its own

    def setup(self) -> None:
        if self.state is not None:
            return
        config = self.config
        model = load_configured_model(config, config.stiffness_unit)
        model.mj_model.dof_damping[:] *= config.joint_damping_scale
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            trajectories = build_movements(model, config.movements)
        models = movement_models(config, model, trajectories)
        self.state = _CaseState(
            model=model,
            params=load_configured_parameters(config, model),
            kinematics=kinematics_provider(model, config.kinematics),
            trajectories=trajectories,
            models=models,
            warnings=[str(w.message) for w in caught],
        )

    def cases(self) -> list[tuple[str, float | None]]:
        keys = movement_entry_keys(self.config.movements)
        return [(key, level) for key in keys for level in _levels(self.config)]

    def detail(self) -> set[str]:
        """Movements whose per-frame tables are written (the first one always)."""
        config = self.config
        keys = movement_entry_keys(config.movements)
        extra = [
            d if d in keys else movement_keys([d], "detail_movements")[0]
            for d in config.detail_movements or []
        ]
        return {keys[0], *extra}

    def run_chunk(self, chunk: int) -> dict[str, pd.DataFrame]:
        self.setup()
        config, state = self.config, self.state
        key, level = self.cases()[chunk]
        model = state.models[key]
        context = f"{key} stiffness {stiffness_label(level)}"
        problem, sequential, sim = run_one(
            config, model, state.params, state.kinematics, state.trajectories[key], level
        )
        check_solution(config, sequential, f"{context} sequential")
        cases = [(problem, sequential, sim)] if "sequential" in config.methods else []
        if "ocp" in config.methods:
            dynamic = solve_movement(
                problem,
                "ocp",
                ocp=config.ocp.options(),
                warm_start=sequential,
                on_failed="count",
            )
            check_solution(config, dynamic, f"{context} ocp")
            ocp_sim = None  # a failed OCP is reported, not simulated
            if not dynamic.failed_solves:
                ocp_sim = forward_check(problem, dynamic).simulation
            cases.append((problem, dynamic, ocp_sim))
        tables: dict[str, list[pd.DataFrame]] = {name: [] for name in TABLES}
        detail = key in self.detail()
        for case_problem, solution, case_sim in cases:
            if case_sim is not None:
                collect(tables, model, case_problem, solution, case_sim, detail)
        out = {name: pd.concat(parts, ignore_index=True) for name, parts in tables.items() if parts}
        out["ocp_stats"] = pd.DataFrame([stats_row(*case) for case in cases])
        spread = config.forward_spread
        if spread.repeats:
            out["forward_spread"] = pd.concat(
                [
                    forward_spread(
                        case_problem, solution, spread.noise, spread.repeats, config.seed
                    ).assign(movement=key, stiffness=case_problem.label, method=solution.method)
                    for case_problem, solution, case_sim in cases
                    if case_sim is not None
                ],
                ignore_index=True,
            )
        if key == movement_entry_keys(config.movements)[0] and config.diagnostics:
            out["diagnostics"] = pd.DataFrame(
                [diagnostic_row("as configured", model, problem, sequential, sim)]
            )
        return out


def _run_cases(config: Config, task: MovementCaseTask, ctx: RunContext) -> dict[str, list]:
    """Every case on the configured executor, each written to the case store as it
    finishes (``resume`` reuses the intact ones); tables in case order."""
    from ocp.native.cache import cache_root

    cases = task.cases()
    fingerprint = config.fingerprint()
    folder = Path(config.chunk_dir or cache_root("movement_cmes") / fingerprint)
    # this run owns the folder until its cases are read back (experiments.sweep.ownership)
    store = owned_store(TableSetStore, folder, fingerprint, not config.chunk_dir, ctx.log)
    methods = " + ".join(config.methods)

    def case_name(chunk: int) -> str:
        key, level = cases[chunk]
        return f"case {key} stiffness {stiffness_label(level)}"

    merged: dict[str, list[pd.DataFrame]] = {}
    try:
        with ctx.progress_bar(f"movements x stiffness levels ({methods})", len(cases)) as bar:

            def progress(chunk: int, done: int, total: int) -> None:
                key, level = cases[chunk]
                ctx.log(f"[{config.name}] {key} stiffness {stiffness_label(level)} done")
                bar.advance(done - bar.done)

            log = run_sweep(
                task,
                range(len(cases)),
                store,
                make_executor(config.executor),
                config.resume and not store.private,
                progress,
                case_name,
            )
            bar.advance(len(cases) - bar.done)  # reused cases count as done
        for chunk in range(len(cases)):
            try:
                tables = store.read(chunk)
            except IncompleteResult:
                raise IncompleteResult(
                    f"{case_name(chunk)} is missing from {store.folder} (removed while the "
                    "run used it); nothing was written"
                ) from None
            for name, table in tables.items():
                merged.setdefault(name, []).append(table)
    finally:
        store.release()
    kept = config.keep_chunks and not store.private
    ctx.record("sweep", log.as_dict() | {"chunk_dir": str(store.folder), "chunks_kept": kept})
    if not kept:
        ctx.after_success(store.remove)
    if log.recomputed:
        ctx.log(f"  recomputed cases: {log.recomputed}")
    return merged


def run(config: Config, ctx: RunContext) -> None:
    if config.render.enabled:
        check_gl()  # before the cases: a machine without OpenGL fails now, not after them
    task = MovementCaseTask(config)
    with ctx.stage("load"):
        task.setup()
        if config.render.enabled:  # a frame the model cannot hold fails now, not after
            size = config.render.size
            check_frame_size(task.state.model.mj_model, size, size)
        for line in task.state.warnings:
            ctx.log(f"[{config.name}] warning: {line}")
    with ctx.stage("cases"):
        parts = _run_cases(config, task, ctx)
    if not parts.get("tracking"):
        raise NoSolution("methods: no case could be simulated, every solve failed")
    written = {name: pd.concat(tables, ignore_index=True) for name, tables in parts.items()}
    if config.diagnostics and "sequential" in config.methods:
        with ctx.stage("diagnose"):
            state = task.state
            first = movement_entry_keys(config.movements)[0]
            written["diagnostics"] = _diagnose(
                config,
                state.models[first],
                state.params,
                state.kinematics,
                state.trajectories[first],
                written.get("diagnostics", pd.DataFrame()),
                lambda grid: ctx.progress(grid, "diagnosis variants x levels"),
            )
    else:
        written.pop("diagnostics", None)
    written["k_star"] = configured_k_star_table(task.state.model)
    with ctx.stage("write tables"):
        write_tables(ctx, written, TIMING)  # per-frame tables only where a detail movement ran
    with ctx.stage("report"):
        report(config, written, ctx)


def _diagnose(
    config: Config, model, params, kinematics, trajectory, configured, progress=iter
) -> pd.DataFrame:
    """Re-run with one suspected source of deviation removed or changed at a time.

    The rows "as configured" (``configured``) come from the main sequential runs of the
    first movement.
    """
    low_damping = replace(
        load_configured_model(config, config.stiffness_unit),
        controlled_dofs=model.controlled_dofs,
        held_dofs=model.held_dofs,
    )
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
    rows = configured.to_dict("records")
    grid = [(v, level) for v in variants for level in _levels(config)]
    for (variant, overrides, variant_params, variant_model), level in progress(grid):
        run = run_one(
            config, variant_model, variant_params, kinematics, trajectory, level, **overrides
        )
        rows.append(diagnostic_row(variant, model, *run))
    return pd.DataFrame(rows)
