"""Experiment kind ``movement_cmes``: CMEs for library movements by the seed's sequential
method and/or the trajectory optimisation, forward simulated in MuJoCo and compared with
the desired trajectory (``grasp.yaml``, ``movements.yaml``).

Stages: declare (inverse dynamics), sequential (per-frame QP, inverse ECC), ocp (CasADi
trajectory optimisation warm-started from the sequential solution), simulate (forward
check), diagnose (sequential re-runs with one source of deviation removed at a time),
report. ``report(config, tables, ctx)`` draws every figure and writes every line of the
report from the saved tables alone, so ``experiments report DIR`` rebuilds exactly what a
run wrote.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Annotated, Any, Literal

import numpy as np
import pandas as pd
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    NonNegativeFloat,
    PositiveFloat,
    model_validator,
)

from experiments.config import ExperimentConfig, Weights
from experiments.executor import (
    ExecutorConfig,
    TableSetStore,
    config_fingerprint,
    make_executor,
    run_sweep,
)
from experiments.figures import finish_angle_panels, panel_grid
from experiments.runner import RunContext
from ocp.dynamics import MuscleDrivenSimulator
from ocp.kinematics_source import kinematics_provider
from ocp.measures import coactivation, deviation_pct_rom
from ocp.model import load_model
from ocp.movements import build_movement, library_movements
from ocp.parameters import load_muscle_parameters
from problems.dynamic_cme import DEFAULT_DRIFT_WEIGHT, DEFAULT_PRIOR_WEIGHT
from problems.movement_cme import MovementCMEProblem, stiffness_label
from problems.static_cme import CMEWeights
from solvers.dynamic import solve_dynamic
from solvers.movement_solution import MovementSolution
from solvers.reachable import IPOPT_TOL
from solvers.result import SolveError
from solvers.sequential import solve_sequential
from solvers.transcription import Transcription

THUMB = ("cmc_flexion_r", "cmc_abduction_r")


class OCPOptions(BaseModel):
    """The trajectory optimisation of dynamic CMEs (solvers/dynamic.py, docs/dynamic_cmes.md).

    ``formulation: reachable`` (excitations eliminated, exact ECC, IPOPT) uses
    ``drift_weight``, ``drift_at_any`` and ``prior_weight``; ``shooting`` uses solver,
    method, integrator, substeps, smoothing and excitation_weight.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    formulation: Literal["reachable", "shooting"] = "reachable"
    drift_weight: NonNegativeFloat = Field(
        DEFAULT_DRIFT_WEIGHT,
        description="weight of the linearised drift cost, per unit of ROM (reachable)",
    )
    drift_at_any: bool = Field(
        False, description="use the drift cost at stiffness 'any' too (reachable; unbounded there)"
    )
    prior_weight: NonNegativeFloat = Field(
        DEFAULT_PRIOR_WEIGHT,
        description="w of w^2 ||a - a_sequential||^2 per frame: the optimum nearest the seed's "
        "per-frame solution where the cost is flat (reachable)",
    )
    solver: Literal["ipopt", "fatrop"] = "ipopt"
    method: Literal["multiple_shooting", "trapezoidal"] = "multiple_shooting"
    integrator: Literal["model", "rk4"] = "model"
    substeps: int = Field(5, ge=1)
    smoothing: PositiveFloat = 100.0
    excitation_weight: NonNegativeFloat = 0.0
    max_iter: int = Field(
        300, ge=1, description="IPOPT iterations per attempt (converged OCPs took 20-250)"
    )
    tol: PositiveFloat = Field(IPOPT_TOL, description="IPOPT tolerance")
    fallback_tol: PositiveFloat | None = Field(
        1e-6,
        description="a stalled reachable solve is re-solved at this tolerance and reported "
        "with it (ocp_stats.tolerance); null: no second attempt",
    )
    stall_window: int = Field(
        50,
        ge=0,
        description="stop a reachable solve as 'Stalled' once its objective has settled (1e-6 "
        "relative) over this many feasible iterations; 0: off (solvers/stall_watch.py)",
    )

    @model_validator(mode="before")
    @classmethod
    def _fatrop_shoots(cls, data: Any) -> Any:
        """fatrop solves the shooting formulation only: choosing it implies that
        formulation unless another one is written (which is then an error)."""
        if isinstance(data, dict) and data.get("solver") == "fatrop":
            if data.get("formulation", "shooting") != "shooting":
                raise ValueError("ocp.solver 'fatrop' needs ocp.formulation: shooting")
            data = {**data, "formulation": "shooting"}
        return data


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
    kinematics: Literal["exact", "polynomial"] = Field(
        "exact", description="MuJoCo geometry, or the cached exact-mode polynomial set"
    )
    joint_damping_scale: NonNegativeFloat = Field(1.0, description="scales the model's dof_damping")
    controlled_dofs: list[str] | None = Field(None, min_length=1)
    exclude_muscles: list[str] = Field(default_factory=list)
    movements: list[str] = Field(
        default_factory=lambda: ["grasp/neutral"],
        min_length=1,
        description="'name' or 'name/variant' from the movement library, or 'all' (17)",
    )
    methods: list[Literal["sequential", "ocp"]] = Field(
        default_factory=lambda: ["sequential"], min_length=1
    )
    ocp: OCPOptions = OCPOptions()
    detail_movements: list[str] | None = Field(
        None,
        description="movements whose per-frame tables are written; the first movement is "
        "always included (the report's traces and heatmaps draw from it)",
    )
    stiffness: list[StiffnessLevel] = Field(
        default_factory=lambda: ["any", 0.0, 1.0],
        min_length=1,
        description="levels as multiples of K*, or 'any' for no stiffness rows",
    )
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

    def fingerprint(self) -> str:
        """What determines a case's tables: the config less how and where it runs, and the
        source of this module and of every toolkit module it imports."""
        exclude = {"name", "description", "executor", "resume", "chunk_dir"}
        return config_fingerprint(self, exclude, __name__)


def _levels(config: Config) -> list[float | None]:
    return [None if s == "any" else float(s) for s in config.stiffness]


def run_one(config: Config, model, params, kinematics, trajectory, level, **overrides):
    """Declare, solve by the sequential method and forward-simulate one movement at one
    stiffness level; returns (problem, solution, simulation).

    ``overrides`` (the diagnosis): ``uncontrolled``, ``activation_rate``, ``inverse_ecc``,
    ``bypass_ecc`` (simulate the activations directly, no ECC)."""
    uncontrolled = overrides.get("uncontrolled", config.uncontrolled_dofs)
    problem = MovementCMEProblem.declare(
        model,
        params,
        trajectory,
        level,
        CMEWeights(**config.weights.model_dump()),
        uncontrolled=uncontrolled,
        kinematics=kinematics,
        excluded_muscles=tuple(config.exclude_muscles),
    )
    solution = solve_sequential(
        problem,
        config.solver,
        qp_options=config.solver_options,
        activation_rate=overrides.get("activation_rate", config.activation_rate),
        inverse_ecc=overrides.get("inverse_ecc", config.inverse_ecc),
        torque_tracking=config.torque_tracking,
    )
    simulator = MuscleDrivenSimulator(model, params, uncontrolled)
    if overrides.get("bypass_ecc"):
        sim = simulator.simulate(solution.activation, problem.desired, solution.activation[0], True)
    else:
        sim = simulator.simulate(solution.excitation, problem.desired, solution.activation[0])
    return problem, solution, sim


def movement_keys(config: Config) -> list[str]:
    """The configured movements as library keys ``name/variant`` (``all``: the 17)."""
    keys = library_movements() if config.movements == ["all"] else list(config.movements)
    return [k if "/" in k else f"{k}/neutral" for k in keys]


def _run_ocp(config: Config, problem: MovementCMEProblem, warm_start: MovementSolution):
    """Solve the OCP and simulate it; a failed solve comes back with ``sim = None``."""
    o = config.ocp
    solution = solve_dynamic(
        problem,
        o.solver,
        Transcription(o.method, o.integrator, o.substeps),
        o.smoothing,
        o.excitation_weight,
        warm_start=warm_start,
        options={
            o.solver: {"max_iter": o.max_iter, **({"tol": o.tol} if o.solver == "ipopt" else {})}
        },
        formulation=o.formulation,
        drift_weight=o.drift_weight,
        prior_weight=o.prior_weight,
        drift_at_any=o.drift_at_any,
        fallback_tol=o.fallback_tol,
        stall_window=o.stall_window,
    )
    if solution.failed_solves:
        return solution, None
    simulator = MuscleDrivenSimulator(problem.model, problem.params, problem.uncontrolled)
    return solution, simulator.simulate(
        solution.excitation, problem.desired, solution.activation[0]
    )


def check_solution(config: Config, solution: MovementSolution, context: str) -> None:
    """Raise the one-line ``SolveError`` (``... N of M frames failed: ... status ...``) for
    a solution with failed solves, unless ``on_failed_solve: count``."""
    failed = solution.failed_solves
    if failed and config.on_failed_solve == "error":
        bad = next(r for r in solution.solves if not r.success)
        unit = "frames" if solution.method == "sequential" else "solves"
        raise SolveError(bad, f"{context}: {failed} of {len(solution.solves)} {unit} failed")


@dataclass
class _CaseState:
    """What every case of a run shares: built once per process."""

    model: Any
    params: Any
    kinematics: Any
    trajectories: dict[str, Any]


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
        model = load_model(config.model, config.controlled_dofs)
        model.mj_model.dof_damping[:] *= config.joint_damping_scale
        self.state = _CaseState(
            model=model,
            params=load_muscle_parameters(model, config.muscle_table),
            kinematics=kinematics_provider(model, config.kinematics),
            trajectories={
                k: build_movement(model, *k.split("/", 1)) for k in movement_keys(config)
            },
        )

    def cases(self) -> list[tuple[str, float | None]]:
        keys = movement_keys(self.config)
        return [(key, level) for key in keys for level in _levels(self.config)]

    def detail(self) -> set[str]:
        """Movements whose per-frame tables are written (the first one always)."""
        config = self.config
        extra = config.model_copy(update={"movements": config.detail_movements})
        return {movement_keys(config)[0]} | (
            set(movement_keys(extra)) if config.detail_movements else set()
        )

    def run_chunk(self, chunk: int) -> dict[str, pd.DataFrame]:
        self.setup()
        config, state = self.config, self.state
        model = state.model
        key, level = self.cases()[chunk]
        context = f"{key} stiffness {stiffness_label(level)}"
        problem, sequential, sim = run_one(
            config, model, state.params, state.kinematics, state.trajectories[key], level
        )
        check_solution(config, sequential, f"{context} sequential")
        cases = [(problem, sequential, sim)] if "sequential" in config.methods else []
        if "ocp" in config.methods:
            dynamic, ocp_sim = _run_ocp(config, problem, sequential)
            check_solution(config, dynamic, f"{context} ocp")
            cases.append((problem, dynamic, ocp_sim))
        tables: dict[str, list[pd.DataFrame]] = {name: [] for name in TABLES}
        detail = key in self.detail()
        for case_problem, solution, case_sim in cases:
            if case_sim is not None:
                _collect(tables, model, case_problem, solution, case_sim, detail)
        out = {name: pd.concat(parts, ignore_index=True) for name, parts in tables.items() if parts}
        out["ocp_stats"] = pd.DataFrame([_stats_row(*case) for case in cases])
        if key == movement_keys(config)[0] and config.diagnostics:
            out["diagnostics"] = pd.DataFrame(
                [_diagnostic_row("as configured", model, problem, sequential, sim)]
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
    ctx.record("sweep", log.as_dict())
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
    with ctx.stage("cases"):
        parts = _run_cases(config, task, ctx)
    if not parts.get("tracking"):
        raise ValueError("methods: no case could be simulated, every solve failed")
    written = {name: pd.concat(tables, ignore_index=True) for name, tables in parts.items()}
    if config.diagnostics and "sequential" in config.methods:
        with ctx.stage("diagnose"):
            state = task.state
            written["diagnostics"] = _diagnose(
                config,
                state.model,
                state.params,
                state.kinematics,
                state.trajectories[movement_keys(config)[0]],
                written.get("diagnostics", pd.DataFrame()),
                lambda grid: ctx.progress(grid, "diagnosis variants x levels"),
            )
    else:
        written.pop("diagnostics", None)
    with ctx.stage("write tables"):
        for name, table in written.items():  # per-frame tables only where a detail movement ran
            ctx.write_table(name, table)
    with ctx.stage("report"):
        report(config, written, ctx)


def report(config: Config, tables, ctx: RunContext) -> None:
    """Figures, summary and findings from the saved tables only (``tracking``,
    ``ocp_stats``, ``stiffness``, the first movement's ``trajectories``, ``cmes`` and
    ``torque_error``, and ``diagnostics`` when written)."""
    import matplotlib

    matplotlib.use("Agg")
    for method in dict.fromkeys(m for m, _ in _first_cases(config, tables)):
        _trace_figure(config, tables, ctx, method)
        _heatmap_figure(config, tables, ctx, method)
    _deviation_boxplots(tables["tracking"], ctx)
    _stiffness_figure(ctx, tables["stiffness"])
    ctx.summary(_summary(tables["tracking"], tables["ocp_stats"]))
    ctx.report(_findings(config, tables))
    ctx.report(_stiffness_findings(tables["stiffness"]))


def _first_cases(config: Config, tables) -> list[tuple[str, str]]:
    """(method, stiffness) of the first movement's simulated cases, in run order."""
    tracking = tables["tracking"]
    first = tracking[tracking.movement == movement_keys(config)[0]]
    return list(dict.fromkeys(zip(first.method, first.stiffness, strict=True)))


def _case_rows(config: Config, table: pd.DataFrame, method: str, label: str) -> pd.DataFrame:
    """The rows of one case of the first movement in a per-frame table."""
    key = movement_keys(config)[0]
    return table[(table.movement == key) & (table.method == method) & (table.stiffness == label)]


def _stats_row(problem: MovementCMEProblem, solution: MovementSolution, sim) -> dict:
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


def _collect(tables, model, problem, solution: MovementSolution, sim, detail: bool) -> None:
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
    c = [i for i in model.controlled_index if model.dof_names[i] not in exclude]
    dev = deviation_pct_rom(sim.q, problem.desired.q, model.range_of_motion)
    return float(np.nanmean(dev[:, c]))


def _diagnose(
    config: Config, model, params, kinematics, trajectory, configured, progress=iter
) -> pd.DataFrame:
    """Re-run with one suspected source of deviation removed or changed at a time.

    The rows "as configured" (``configured``) come from the main sequential runs of the
    first movement.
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
    rows = configured.to_dict("records")
    grid = [(v, level) for v in variants for level in _levels(config)]
    for (variant, overrides, variant_params, variant_model), level in progress(grid):
        run = run_one(
            config, variant_model, variant_params, kinematics, trajectory, level, **overrides
        )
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


def _summary(tracking: pd.DataFrame, stats: pd.DataFrame) -> str:
    controlled = tracking[tracking.controlled]
    first = controlled[controlled.movement == controlled.movement.iloc[0]]
    lines = []
    for method, part in first.groupby("method", sort=False):
        table = part.pivot_table(
            index="dof", columns="stiffness", values="mean_abs_dev_pct_rom", sort=False
        )
        table.loc["MEAN"] = table.mean()
        lines += [
            f"Tracking of {part.movement.iloc[0]} by the {method} method: mean |deviation| per "
            "controlled DOF, % of ROM (columns: stiffness x K*)",
            table.to_string(float_format=lambda v: f"{v:7.2f}"),
            "",
        ]
    if controlled.movement.nunique() > 1:
        means = controlled.pivot_table(
            index="movement",
            columns=["method", "stiffness"],
            values="mean_abs_dev_pct_rom",
            sort=False,
        )
        lines += [
            "Mean over the cDOFs per movement, % of ROM",
            means.to_string(float_format=lambda v: f"{v:6.2f}"),
            "",
        ]
    columns = [
        "movement",
        "stiffness",
        "method",
        "status",
        "iterations",
        "wall_seconds",
        "clipped_fraction",
        "torque_error_p99_pct",
    ]
    lines.append(stats[columns].to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    return "\n".join(lines)


def _findings(config: Config, tables) -> str:
    tracking, stats = tables["tracking"], tables["ocp_stats"]
    controlled = tracking[tracking.controlled]
    means = controlled.groupby(["method", "stiffness"], sort=False).mean_abs_dev_pct_rom.mean()
    lines = [
        "## Findings",
        "",
        "Mean deviation over the controlled DOFs and movements (% of ROM; seed: < 5% on "
        "most DOFs):",
    ]
    lines += [f"- {m}, stiffness {k}: {v:.2f}%" for (m, k), v in means.items()]
    if "motion" in controlled:  # result folders written before the column existed lack it
        by_motion = controlled.pivot_table(
            index=["method", "stiffness"],
            columns="motion",
            values="mean_abs_dev_pct_rom",
            sort=False,
        )
        lines += [
            "",
            "The same split into the cDOFs each movement moves (dynamic) and those it holds "
            "(static), % of ROM:",
            "",
            "```\n" + by_motion.to_string(float_format=lambda v: f"{v:6.2f}") + "\n```",
        ]
    failed = stats[~stats.success]
    lines += ["", f"Failed solves: {len(failed)} of {len(stats)} cases."]
    lines += [f"- {r.movement} {r.stiffness} {r.method}: {r.status}" for r in failed.itertuples()]
    lines += _ocp_targets(controlled, stats)
    lines += [
        "",
        "Torque reconstruction error at the cDOFs, 99th percentile (% of max static "
        "torque; seed: < 0.15%), first movement:",
    ]
    for method, label in _first_cases(config, tables):
        err = _case_rows(config, tables["torque_error"], method, label)
        values = err.error_pct_max_static_torque.to_numpy()
        non_thumb = err[~err.dof.isin(THUMB)].error_pct_max_static_torque.to_numpy()
        clipped = _case_rows(config, stats, method, label).clipped_fraction.iloc[0]
        lines.append(
            f"- {method}, stiffness {label}: all cDOFs {np.percentile(values, 99):.3f}%, without "
            f"the thumb CMC {np.percentile(non_thumb, 99):.4f}%; clipped excitations "
            f"{100 * clipped:.1f}%"
        )
    diagnostics = tables.get("diagnostics")
    if diagnostics is not None:
        lines += [
            "",
            "### Where the deviation of the sequential method comes from",
            "",
            "Each row re-runs the method with one suspected source removed or changed.",
            "",
            "```\n" + diagnostics.to_string(index=False, float_format="{:.3f}".format) + "\n```",
        ]
    return "\n".join(lines)


def _ocp_targets(controlled: pd.DataFrame, stats: pd.DataFrame) -> list[str]:
    """The issue's OCP targets measured on this run (nothing when no OCP ran)."""
    ocp = stats[stats.method == "ocp"]
    if ocp.empty:
        return []
    wall = ocp.wall_seconds
    lines = [
        "",
        "### The trajectory optimisation against its targets",
        "",
        f"- Converged: {int(ocp.success.sum())} of {len(ocp)} OCPs.",
    ]
    if "message" in ocp:
        retried = ocp[ocp.message.fillna("").str.contains("re-solved")]
        lines += [f"  - {r.movement} {r.stiffness}: {r.message}" for r in retried.itertuples()]
    lines += [
        f"- OCP wall seconds (build, solve, recovery; one core each): median {wall.median():.1f},"
        f" p90 {wall.quantile(0.9):.1f}, max {wall.max():.1f}, sum {wall.sum():.0f} "
        f"(target: <= 2 s per second of movement).",
        f"- Clipped excitations: OCP max {100 * ocp.clipped_fraction.max():.2f}%, sequential "
        f"{100 * stats[stats.method == 'sequential'].clipped_fraction.min():.1f}-"
        f"{100 * stats[stats.method == 'sequential'].clipped_fraction.max():.1f}%.",
    ]
    per_movement = controlled.pivot_table(
        index=["stiffness", "movement"], columns="method", values="mean_abs_dev_pct_rom"
    )
    if {"ocp", "sequential"} <= set(per_movement.columns) and "1" in per_movement.index:
        at_k = per_movement.loc["1"].dropna(subset=["ocp"])
        n = controlled[controlled.stiffness == "1"].movement.nunique()
        below = at_k.index[at_k.ocp < 5].tolist()
        worse = at_k[at_k.ocp > at_k.sequential]
        lines += [
            f"- At 1 x K*: OCP mean deviation < 5% of ROM on {len(below)} of {n} movements; "
            f"at least as good as the sequential method on {len(at_k) - len(worse)} of {n}.",
        ]
        lines += [
            f"  - worse: {m} (OCP {r.ocp:.2f}%, sequential {r.sequential:.2f}%)"
            for m, r in worse.iterrows()
        ]
    return lines


def _trace_figure(config: Config, tables, ctx: RunContext, method: str) -> None:
    """Desired and simulated angles of the first movement's cDOFs, one line per level."""
    labels = [k for m, k in _first_cases(config, tables) if m == method]
    traces = {k: _case_rows(config, tables["trajectories"], method, k) for k in labels}
    first = traces[labels[0]]
    cdofs = list(pd.unique(_case_rows(config, tables["stiffness"], method, labels[0]).dof))
    time = pd.unique(first.time)
    fig, axes = panel_grid(len(cdofs))
    for ax, name in zip(axes, cdofs, strict=True):
        ax.plot(time, first[first.dof == name].q_desired, "k--", lw=2, label="desired")
        for label, trace in traces.items():
            ax.plot(time, trace[trace.dof == name].q_simulated, lw=1.2, label=f"K = {label}")
        ax.set_title(name, fontsize=9)
    title = f"{movement_keys(config)[0]}, {method}"
    finish_angle_panels(ctx, fig, axes, title, f"kinematic_traces_{method}")


def _heatmap_figure(config: Config, tables, ctx: RunContext, method: str) -> None:
    """Excitations of the first movement at the method's last stiffness level."""
    import matplotlib.pyplot as plt

    label = [k for m, k in _first_cases(config, tables) if m == method][-1]
    cmes = _case_rows(config, tables["cmes"], method, label)
    muscles, time = list(pd.unique(cmes.muscle)), pd.unique(cmes.time)
    excitation = cmes.excitation.to_numpy().reshape(len(time), len(muscles))
    fig, ax = plt.subplots(figsize=(8, 8))
    extent = [time[0], time[-1], len(muscles), 0]
    im = ax.imshow(excitation.T, aspect="auto", cmap="viridis", vmin=0, vmax=1, extent=extent)
    ax.set_yticks(np.arange(len(muscles)) + 0.5, muscles, fontsize=6)
    ax.set_xlabel("time (s)")
    ax.set_title(f"CMEs of {movement_keys(config)[0]}, {method}, stiffness {label} x K*")
    fig.colorbar(im, ax=ax, label="excitation")
    fig.tight_layout()
    ctx.add_figure(f"cme_heatmap_{method}", fig)


def _deviation_boxplots(tracking: pd.DataFrame, ctx: RunContext) -> None:
    """Mean deviation per cDOF and movement, one box per stiffness level and method."""
    import matplotlib.pyplot as plt

    controlled = tracking[tracking.controlled]
    groups = list(controlled.groupby(["stiffness", "method"], sort=False))
    fig, ax = plt.subplots(figsize=(max(6, len(groups)), 4))
    ax.boxplot([g.mean_abs_dev_pct_rom.to_numpy() for _, g in groups])
    ax.set_xticks(range(1, len(groups) + 1), [f"{k}\n{m}" for (k, m), _ in groups], fontsize=8)
    ax.axhline(5.0, color="grey", ls=":", label="seed: < 5%")
    ax.set_ylabel("mean |deviation| per cDOF and movement (% ROM)")
    ax.set_xlabel("stiffness (x K*) and method")
    ax.legend()
    fig.tight_layout()
    ctx.add_figure("deviation_boxplots", fig)


def _stiffness_correlation(stiffness: pd.DataFrame) -> pd.DataFrame:
    """Pearson r between measured stiffness and coactivation (eq. 3-11) per method and cDOF,
    over every frame, movement and level (seed Fig. 3-6B/3-7B: mean r about 0.77)."""
    rows = []
    for (method, dof), part in stiffness.groupby(["method", "dof"], sort=False):
        k, omega = part.k_measured.to_numpy(), part.coactivation.to_numpy()
        ok = np.isfinite(k) & np.isfinite(omega)
        varied = ok.sum() > 2 and np.std(omega[ok]) > 0 and np.std(k[ok]) > 0
        r = np.corrcoef(k[ok], omega[ok])[0, 1] if varied else np.nan
        rows.append({"method": method, "dof": dof, "r": r})
    return pd.DataFrame(rows)


def _stiffness_findings(stiffness: pd.DataFrame) -> str:
    corr = _stiffness_correlation(stiffness)
    means = stiffness.groupby(["method", "stiffness"], sort=False)[["k_measured", "coactivation"]]
    lines = [
        "### Stiffness and coactivation during the movements (seed Fig. 3-6B, 3-7B)",
        "",
        "Correlation of measured stiffness with coactivation over frames, movements and "
        "levels, mean over the cDOFs (seed: mean r = 0.77):",
    ]
    for method, part in corr.groupby("method", sort=False):
        lines.append(f"- {method}: r = {np.nanmean(part.r):.2f}")
    lines += [
        "",
        "Mean measured stiffness (N m/rad) and coactivation per method and level:",
        "",
        "```\n" + means.mean().to_string(float_format="{:.3f}".format) + "\n```",
    ]
    return "\n".join(lines)


def _stiffness_figure(ctx: RunContext, stiffness: pd.DataFrame) -> None:
    """Measured stiffness against coactivation per method (seed Fig. 3-6B/3-7B)."""
    import matplotlib.pyplot as plt

    methods = list(dict.fromkeys(stiffness.method))
    fig, axes = plt.subplots(1, len(methods), figsize=(6 * len(methods), 4.5), squeeze=False)
    for ax, method in zip(axes[0], methods, strict=True):
        part = stiffness[stiffness.method == method]
        for level, group in part.groupby("stiffness", sort=False):
            ax.scatter(group.coactivation, group.k_measured, s=2, alpha=0.3, label=f"K = {level}")
        ax.set_title(method)
        ax.set_xlabel("coactivation (eq. 3-11)")
        ax.set_ylabel("measured stiffness (N m/rad)")
        ax.legend(fontsize=7, markerscale=4)
    fig.tight_layout()
    ctx.add_figure("stiffness_coactivation", fig)
