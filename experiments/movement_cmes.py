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
``experiments/movement_cmes_report.py``.
"""

from __future__ import annotations

import hashlib
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import pandas as pd
from pydantic import (
    BeforeValidator,
    Field,
)

from experiments.chunk_store import TableSetStore, config_fingerprint
from experiments.config import MAX_STIFFNESS, ExperimentConfig, FieldError, checking
from experiments.executor import ExecutorConfig, make_executor, run_sweep
from experiments.model_fields import (
    ModelFields,
    StiffnessUnitField,
    configured_k_star_table,
    load_configured_model,
    load_configured_parameters,
    model_fingerprint,
)
from experiments.movement_cmes_report import report
from experiments.movement_cmes_tables import collect, diagnostic_row, stats_row
from experiments.movement_options import ForwardSpreadOptions, OCPOptions
from experiments.runner import RunContext
from experiments.weights import Weights
from ocp.kinematics_source import kinematics_provider
from ocp.movement_entries import (
    MovementEntryField,
    build_movements,
    file_controlled_dofs,
    movement_entry_keys,
)
from ocp.movements import movement_keys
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


def _stiffness_level(value: object) -> str | float:
    if value == "any":
        return "any"
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if not number or not 0 <= value <= MAX_STIFFNESS:
        raise ValueError(
            f"{value!r} is not allowed; use 'any' or a multiple of K* from 0 to {MAX_STIFFNESS:g}"
        )
    return float(value)


StiffnessLevel = Annotated[str | float, BeforeValidator(_stiffness_level)]


class Config(ModelFields, ExperimentConfig):
    kind: Literal["movement_cmes"]
    kinematics: Literal["exact", "polynomial"] = Field(
        "exact", description="MuJoCo geometry, or the cached exact-mode polynomial set"
    )
    joint_damping_scale: float = Field(
        1.0, ge=0.0, le=100.0, description="scales the model's dof_damping, 0..100"
    )
    exclude_muscles: list[str] = Field(default_factory=list)
    movements: list[MovementEntryField] = Field(
        default_factory=lambda: ["grasp/neutral"],
        min_length=1,
        description="'name' or 'name/variant' from the movement library, or 'all' (17), or a "
        "joint-angle file: a .mot/.sto/.csv path or {file, columns, windows, out_of_range, "
        "...} (docs/joint_angle_files.md)",
    )
    methods: list[Literal["sequential", "ocp"]] = Field(
        default_factory=lambda: ["sequential"], min_length=1
    )
    ocp: OCPOptions = OCPOptions()
    forward_spread: ForwardSpreadOptions = ForwardSpreadOptions()
    detail_movements: list[str] | None = Field(
        None,
        description="movements whose per-frame tables are written; the first movement is "
        "always included (the report's traces and heatmaps draw from it)",
    )
    stiffness: list[StiffnessLevel] = Field(
        default_factory=lambda: ["any", 0.0, 1.0],
        min_length=1,
        description="levels as multiples of K* (0 to 10), or 'any' for no stiffness rows",
    )
    stiffness_unit: StiffnessUnitField = "k_star"
    uncontrolled_dofs: Literal["prescribed", "held", "free"] = "prescribed"
    solver: Literal["clarabel", "osqp"] = "clarabel"
    torque_tracking: Literal["least_squares", "equality"] = Field(
        "least_squares",
        description="least_squares is the seed form; equality is OpenSim Static Optimization "
        "form where A a = T1 is a hard constraint so an unreachable torque makes the QP "
        "infeasible",
    )
    solver_options: dict[str, float | int | bool] = Field(default_factory=dict)
    weights: Weights = Weights()
    inverse_ecc: Literal["analytic", "discrete"] = "analytic"
    activation_rate: Literal["central", "forward"] = "central"
    diagnostics: bool = True
    on_failed_solve: Literal["error", "count"] = "error"
    executor: ExecutorConfig = Field(
        ExecutorConfig(workers=1),
        description="where the movement x stiffness cases run (one case per chunk); "
        "workers 1 runs them in this process",
    )
    resume: bool = Field(
        False, description="reuse the finished cases of an earlier run of the same config"
    )
    chunk_dir: str | None = Field(None, description="case folder (default: user cache)")
    keep_chunks: bool = Field(
        False, description="keep the finished cases once the result folder is written"
    )

    def check(self) -> None:
        """The model, the controlled DOFs, the excluded muscles, the muscle table, and the
        movements (names in the library, every frame inside the joint ranges), and the
        detail movements among them: what ``run`` would reject, before it solves.

        Raises
        ------
        FieldError
            The first field that fails.
        """
        from ocp.model import load_model
        from ocp.parameters import load_muscle_parameters

        with checking("model"):
            named = load_model(self.model)
        if self.controlled_dofs is not None:
            with checking("controlled_dofs"):
                named.dof_index(self.controlled_dofs)
        with checking("exclude_muscles"):
            named.muscle_index(self.exclude_muscles)
        model = load_configured_model(self)  # its ModelError names the DOF-role field
        with checking("muscle_table"):
            load_muscle_parameters(model, self.muscle_table)
        with checking("movements"):
            trajectories = build_movements(model, self.movements, None)
            for key, trajectory in trajectories.items():
                model.check_posture(trajectory.q, field_name=f"movement {key}")
        keys = list(trajectories)
        if self.detail_movements:
            with checking("detail_movements"):
                detail = [
                    d if d in keys else movement_keys([d], None)[0] for d in self.detail_movements
                ]
            absent = [k for k in detail if k not in keys]
            if absent:
                raise FieldError(
                    "detail_movements", f"{absent[0]!r} is not in movements ({', '.join(keys)})"
                )

    def fingerprint(self) -> str:
        """What determines a case's tables: the config less how and where it runs, and the
        source of this module and of every toolkit module it imports."""
        exclude = {"name", "description", "executor", "resume", "chunk_dir", "keep_chunks"}
        extra = {**_file_hashes(self), **model_fingerprint(self)}  # contents, not names
        return config_fingerprint(self, exclude, __name__, extra)


def _file_hashes(config: Config) -> dict[str, str]:
    """SHA-256 of every joint-angle file among the movements (their contents, not their
    names, determine the cases); empty for library movements only, so their fingerprint
    is unchanged."""
    files = sorted({e.file for e in config.movements if not isinstance(e, str)})
    if not files:
        return {}
    return {"movement_files": {f: hashlib.sha256(Path(f).read_bytes()).hexdigest() for f in files}}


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


def _file_model(model, moving: list[str], held_configured: bool):
    """The model a joint-angle file's movement runs on: its moving columns are the cDOFs,
    less DOFs that follow another by an equality constraint and, when ``held_dofs`` is
    configured, the held ones (which then stay locked); by default a DOF the file moves
    is not held. Shares ``model``'s compiled MuJoCo model."""
    dependents = {model.dof_names[c.dependent] for c in model.couplings}
    held = model.held_dofs if held_configured else [d for d in model.held_dofs if d not in moving]
    controlled = [d for d in moving if d not in dependents and d not in held]
    if not controlled:
        raise ValueError(
            f"controlled_dofs: the joint-angle file moves only held or coupled DOFs "
            f"({', '.join(moving)}); give controlled_dofs"
        )
    return replace(model, controlled_dofs=controlled, held_dofs=list(held))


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
        models = dict.fromkeys(trajectories, model)
        if config.controlled_dofs is None:
            for key, dofs in file_controlled_dofs(model, config.movements, trajectories).items():
                models[key] = _file_model(model, dofs, config.held_dofs is not None)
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
    folder = config.chunk_dir or cache_root("movement_cmes") / fingerprint
    store = TableSetStore(folder, fingerprint)
    methods = " + ".join(config.methods)
    with ctx.progress_bar(f"movements x stiffness levels ({methods})", len(cases)) as bar:

        def progress(chunk: int, done: int, total: int) -> None:
            key, level = cases[chunk]
            ctx.log(f"[{config.name}] {key} stiffness {stiffness_label(level)} done")
            bar.advance(done - bar.done)

        log = run_sweep(
            task, range(len(cases)), store, make_executor(config.executor), config.resume, progress
        )
        bar.advance(len(cases) - bar.done)  # reused cases count as done
    ctx.record(
        "sweep", log.as_dict() | {"chunk_dir": str(folder), "chunks_kept": config.keep_chunks}
    )
    if not config.keep_chunks:
        ctx.after_success(store.remove)
    if log.recomputed:
        ctx.log(f"  recomputed cases: {log.recomputed}")
    merged: dict[str, list[pd.DataFrame]] = {}
    for chunk in range(len(cases)):
        for name, table in store.read(chunk).items():
            merged.setdefault(name, []).append(table)
    return merged


def run(config: Config, ctx: RunContext) -> None:
    task = MovementCaseTask(config)
    with ctx.stage("load"):
        task.setup()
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
        for name, table in written.items():  # per-frame tables only where a detail movement ran
            ctx.write_table(name, table)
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
