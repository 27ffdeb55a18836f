"""The configuration of the ``movement_cmes`` kind: YAML in, validated by pydantic."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Literal

from pydantic import (
    Field,
)

from experiments.core.config import ExperimentConfig, FieldError, checking
from experiments.fields.model import (
    ModelFields,
    StiffnessUnitField,
    load_configured_model,
)
from experiments.fields.ocp import OCPOptions
from experiments.fields.stiffness import StiffnessLevel
from experiments.fields.weights import Weights
from experiments.kinds.movement_cmes.options import ForwardSpreadOptions
from experiments.sweep.chunk_store import config_fingerprint
from experiments.sweep.executor import ExecutorConfig
from ocp.movements import movement_keys
from ocp.movements.entries import (
    MovementEntryField,
    build_movements,
)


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
        return config_fingerprint(
            self, exclude, "experiments.kinds.movement_cmes.run", _file_hashes(self)
        )


def _file_hashes(config: Config) -> dict[str, str]:
    """SHA-256 of every joint-angle file among the movements (their contents, not their
    names, determine the cases); empty for library movements only, so their fingerprint
    is unchanged."""
    files = sorted({e.file for e in config.movements if not isinstance(e, str)})
    if not files:
        return {}
    return {"movement_files": {f: hashlib.sha256(Path(f).read_bytes()).hexdigest() for f in files}}
