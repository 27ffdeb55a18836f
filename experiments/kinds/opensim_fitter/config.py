"""The configuration of the ``opensim_fitter`` kind: YAML in, validated by pydantic."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

from experiments.core.config import ExperimentConfig, checking
from ocp.opensim import load_osim

DEFAULT_MUSCLES = {
    "RA_FDP2": ["ra_mcp2_e_f", "ra_pip2_e_f", "ra_dip2_e_f"],
    "RA_EIP": ["ra_mcp2_e_f", "ra_pip2_e_f", "ra_dip2_e_f"],
    "RA_EPL": ["ra_cmc1_f_e", "ra_cmc1_ad_ab", "ra_mcp1_e_f", "ra_ip1_e_f"],
}


class OurFit(BaseModel):
    """One of our fits: mode and maximum powers."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    mode: Literal["unconstrained", "constrained", "exact"]
    max_power_length: int = Field(ge=1, le=8)
    max_power_moment_arm: int = Field(ge=1, le=8)


class Config(ExperimentConfig):
    """An ``opensim_fitter`` experiment: model, muscles and their DOFs, OpenSim orders, ours."""

    kind: Literal["opensim_fitter"]
    model: str = Field("RightArmAndHand.osim", description="an .osim path or bundled name")
    muscles: dict[str, list[str]] = Field(
        default_factory=lambda: dict(DEFAULT_MUSCLES),
        min_length=1,
        description="muscle -> the DOFs of its grid (the others are held at neutral)",
    )
    grid_points: int = Field(9, ge=2, le=20, description="training grid points per DOF, 2..20")
    opensim_orders: list[Annotated[int, Field(ge=1, le=9)]] = Field(
        default_factory=lambda: [5, 6], min_length=1, description="OpenSim orders, 1..9"
    )
    ours: list[OurFit] = Field(
        default_factory=lambda: [
            OurFit(mode="constrained", max_power_length=5, max_power_moment_arm=4),
            OurFit(mode="exact", max_power_length=6, max_power_moment_arm=5),
            OurFit(mode="exact", max_power_length=7, max_power_moment_arm=6),
        ],
        min_length=1,
    )

    def check(self) -> None:
        """The ``.osim`` file, each muscle of ``muscles`` and the DOFs of its grid: what
        ``run`` would reject, before it fits (reads the model in the OpenSim worker).

        Raises
        ------
        FieldError
            The first field that fails.
        """
        with checking("model"):
            everything = load_osim(self.model).dof_names
        for muscle, dofs in self.muscles.items():
            with checking(f"muscles.{muscle}"):
                load_osim(self.model, muscles=[muscle])
                check_grid_dofs(muscle, dofs, everything)


def check_grid_dofs(muscle: str, dofs: list[str], everything: list[str]) -> None:
    """A ``ValueError`` naming ``muscles.<muscle>`` when a DOF of its grid is not one of the
    model's (``everything``)."""
    unknown = [d for d in dofs if d not in everything]
    if unknown:
        raise ValueError(
            f"muscles.{muscle}: unknown DOF {unknown[0]!r}; allowed: {', '.join(everything)}"
        )
