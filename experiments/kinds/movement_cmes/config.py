"""The configuration of the ``movement_cmes`` kind: YAML in, validated by pydantic."""

from __future__ import annotations

import hashlib
import warnings
from dataclasses import replace
from pathlib import Path
from typing import Literal

from pydantic import (
    Field,
)

from experiments.core.config import ConfigError, ExperimentConfig, FieldError, checking
from experiments.fields.model import (
    ModelFields,
    StiffnessUnitField,
    check_model_fields,
    model_fingerprint,
)
from experiments.fields.ocp import OCPOptions
from experiments.fields.stiffness import StiffnessLevel
from experiments.fields.weights import Weights
from experiments.kinds.movement_cmes.options import ForwardSpreadOptions, RenderOptions
from experiments.sweep.chunk_store import HOW_AND_WHERE, config_fingerprint
from experiments.sweep.executor import ExecutorConfig
from ocp.dynamics import lock_held
from ocp.movements import movement_keys
from ocp.movements.entries import (
    MovementEntryField,
    build_movements,
    file_controlled_dofs,
)
from solvers.sequential import sequential_backend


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
    render: RenderOptions = Field(
        RenderOptions(),
        description="filmstrips (and animations) of the movements in the report: true, or "
        "{frames, size, colour_by, video, fps}; needs OpenGL (MUJOCO_GL)",
    )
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
    solver: Literal["auto", "native", "daqp", "bvls", "clarabel", "osqp"] = Field(
        "auto",
        description="the sequential method's per-frame QP backend: auto (native, the "
        "compiled batch box-LSQ, where a C compiler works; clarabel for torque_tracking "
        "equality), native, daqp or bvls (all frames in one batch call), clarabel or osqp "
        "(CVXPY, frame by frame; solver_options are theirs)",
    )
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
        model = check_model_fields(self)
        with checking("solver"):
            sequential_backend(self.solver, self.torque_tracking)
        with checking("solver_options"):
            sequential_backend(self.solver, self.torque_tracking, self.solver_options)
        with checking("exclude_muscles"):
            model.muscle_index(self.exclude_muscles)
        with checking("movements"), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a clipped file: run() logs it, once
            trajectories = build_movements(model, self.movements, None)
            for key, trajectory in trajectories.items():
                model.check_posture(trajectory.q, field_name=f"movement {key}")
        # the cDOFs and held DOFs each movement runs with, as run() builds them: a file
        # whose columns do not move, or that moves only held DOFs, or a held DOF that a
        # movement moves (lock_held), is rejected here too (issue 26 item 12)
        roles = "held_dofs" if self.held_dofs is not None else "controlled_dofs"
        with checking("movements"):
            file_controlled_dofs(model, self.movements, trajectories)
        with checking(roles):
            models = movement_models(self, model, trajectories)
        with checking("held_dofs"):
            for key, trajectory in trajectories.items():
                lock_held(models[key], trajectory)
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
        exclude = HOW_AND_WHERE | {"render"}  # render changes only the report
        extra = {**_file_hashes(self), **model_fingerprint(self)}  # contents, not names
        return config_fingerprint(self, exclude, "experiments.kinds.movement_cmes.run", extra)


def _file_hashes(config: Config) -> dict[str, str]:
    """SHA-256 of every joint-angle file among the movements (their contents, not their
    names, determine the cases); empty for library movements only, so their fingerprint
    is unchanged."""
    files = sorted({e.file for e in config.movements if not isinstance(e, str)})
    if not files:
        return {}
    return {"movement_files": {f: hashlib.sha256(Path(f).read_bytes()).hexdigest() for f in files}}


def movement_models(config: Config, model, trajectories: dict) -> dict:
    """The model each movement runs on, by key: ``model`` itself for a library movement or
    when ``controlled_dofs`` is configured, else the joint-angle file's view
    (``_file_model``: its moving columns are the cDOFs).

    Raises
    ------
    JointAngleError
        A file in which no column moves (``file_controlled_dofs``).
    ValueError
        A file that moves only held or coupled DOFs (``controlled_dofs: ...``).
    """
    models = dict.fromkeys(trajectories, model)
    if config.controlled_dofs is None:
        for key, dofs in file_controlled_dofs(model, config.movements, trajectories).items():
            models[key] = _file_model(model, dofs, config.held_dofs is not None)
    return models


def _file_model(model, moving: list[str], held_configured: bool):
    """The model a joint-angle file's movement runs on: its moving columns are the cDOFs,
    less DOFs that follow another by an equality constraint and, when ``held_dofs`` is
    configured, the held ones (which then stay locked); by default a DOF the file moves
    is not held. Shares ``model``'s compiled MuJoCo model."""
    dependents = {model.dof_names[c.dependent] for c in model.couplings}
    held = model.held_dofs if held_configured else [d for d in model.held_dofs if d not in moving]
    controlled = [d for d in moving if d not in dependents and d not in held]
    if not controlled:
        raise ConfigError(
            f"controlled_dofs: the joint-angle file moves only held or coupled DOFs "
            f"({', '.join(moving)}); give controlled_dofs"
        )
    return replace(model, controlled_dofs=controlled, held_dofs=list(held))
