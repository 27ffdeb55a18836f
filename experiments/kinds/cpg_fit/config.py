"""The configuration of the ``cpg_fit`` kind: YAML in, validated by pydantic."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from experiments.core.config import ExperimentConfig


class ScipyBudget(BaseModel):
    """Budget of the seed's route (the seed: 40 seeds x 200 basin-hopping iterations)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    n_seeds: int = Field(1, ge=1, le=100, description="random seeds, 1..100, each runs 4 methods")
    n_brute: int = Field(256, ge=1, le=100_000, description="brute-force points, 1..100000")
    niter: int = Field(3, ge=0, le=1000, description="basin-hopping iterations, 0..1000")
    local_maxiter: int = Field(30, ge=1, le=10_000, description="local iterations, 1..10000")


class Config(ExperimentConfig):
    """A ``cpg_fit`` experiment: the NLP multi-start, the SciPy budget, the phase sweep."""

    kind: Literal["cpg_fit"]
    nlp_starts: int = Field(
        20, ge=1, le=1000, description="IPOPT starts, 1..1000: Table 1 + uniform in the box"
    )
    nlp_max_multiplier: float | None = Field(
        0.9,
        gt=0,
        le=10.0,
        description="bound on the Poincare multiplier of every orbit, in (0, 10] (below 1: "
        "every orbit attracts; None: no bound)",
    )
    nlp_max_iter: int = Field(
        500, ge=1, le=100_000, description="IPOPT iteration limit per start, 1..100000"
    )
    scipy: ScipyBudget = Field(default_factory=ScipyBudget)
    phase_inputs: int = Field(
        57, ge=3, le=1000, description="inputs u in 0.1..1.5 of the dense sweep, 3..1000"
    )
    outtakes: bool = Field(True, description="also fit without M (Fig. 4-9A)")
