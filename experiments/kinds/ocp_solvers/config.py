"""The configuration of the ``ocp_solvers`` kind: YAML in, validated by pydantic."""

from __future__ import annotations

from dataclasses import replace
from typing import Literal

from pydantic import Field

from experiments.core.config import ExperimentConfig, checking
from experiments.fields.ocp import OCPOptions
from experiments.fields.stiffness import StiffnessLevel
from ocp.model import load_model
from ocp.movements import build_movement, movement_keys


class Config(ExperimentConfig):
    kind: Literal["ocp_solvers"]
    model: str = Field("myohand_r", description="myo_sim model name or MJCF path")
    movements: list[str] = Field(
        default_factory=lambda: ["grasp/neutral"],
        min_length=1,
        description="'name' or 'name/variant' from the movement library, or 'all' (17)",
    )
    stiffness: list[StiffnessLevel] = Field(
        default_factory=lambda: [0.0, 1.0],
        min_length=1,
        description="levels as multiples of K*, or 'any' for no stiffness rows",
    )
    solvers: list[Literal["ipopt", "sqp_hpipm", "ipm"]] = Field(
        default_factory=lambda: ["ipopt", "sqp_hpipm"],
        min_length=1,
        description="OCP solvers of the reachable formulation; the first is the reference "
        "of objective_rel_diff",
    )
    reference_tol: float | None = Field(
        1e-10,
        ge=1e-14,
        le=1.0,
        description="also solve by IPOPT at this tolerance (max_iter 1000, no fallback; the "
        "stall watch stops it as 'Stalled' once its objective has settled to 1e-6 over "
        "ocp.stall_window iterations): the reference optimum of objective_rel_diff "
        "(IPOPT's default 1e-8 is absolute and stops early on small objectives); null: the "
        "first solver is the reference; 1e-14..1",
    )
    ocp: OCPOptions = OCPOptions()

    def check(self) -> None:
        """The model and the movements (names in the library, every frame inside the joint
        ranges): what ``run`` would reject, before it solves.

        Raises
        ------
        FieldError
            The first field that fails.
        """
        with checking("model"):
            model = load_model(self.model)
        with checking("movements"):
            for key in movement_keys(self.movements, None):
                trajectory = build_movement(model, *key.split("/", 1))
                model.check_posture(trajectory.q, field_name=f"movement {key}")


def solver_runs(config: Config) -> tuple[dict, str]:
    """The solver runs of ``config`` by label, and the label of the reference run."""
    base = config.ocp.options()
    runs = {solver: replace(base, solver=solver) for solver in config.solvers}
    if config.reference_tol is None:
        return runs, config.solvers[0]
    label = f"ipopt_tol_{config.reference_tol:g}"
    runs[label] = replace(
        base, solver="ipopt", tol=config.reference_tol, max_iter=1000, fallback_tol=None
    )
    return runs, label
