"""The configuration of the ``cpg_analysis`` kind: YAML in, validated by pydantic."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from experiments.core.config import ExperimentConfig

Analysis = Literal["phenomenology", "precision", "throughput", "sensitivity", "asymmetry"]


class Config(ExperimentConfig):
    """A ``cpg_analysis`` experiment: which analyses, and the size of each."""

    kind: Literal["cpg_analysis"]
    analyses: list[Analysis] = Field(
        default_factory=lambda: [
            "phenomenology",
            "precision",
            "throughput",
            "sensitivity",
            "asymmetry",
        ]
    )
    velocity_inputs: int = Field(10, ge=3, le=1000, description="inputs u in 0.1..1.5, 3..1000")
    precision_sets: int = Field(30, ge=1, le=1000, description="sets per precision family, 1..1000")
    precision_cycle: float = Field(
        1.25,
        ge=0.57,
        le=1.91,
        description="step period (s) of the precision study, in Halbertsma's walking range "
        "0.57..1.91 s: the seed's 1.25 s sets u",
    )
    reference_digits: int = Field(40, ge=20, le=100, description="digits of the reference, 20..100")
    throughput_sets: int = Field(
        100_000, ge=1, le=1_000_000, description="sets of the batch, 1..10^6 (about 1 kB each)"
    )
    sensitivity_sets: int = Field(
        100_000, ge=1, le=200_000, description="samples per perturbation level, 1..200000"
    )
    sensitivity_periodic_sets: int = Field(
        5_000,
        ge=0,
        le=100_000,
        description="samples per level for the periodic-orbit Jc, 0..100000 (0: skip)",
    )
    asym_grid: int = Field(7, ge=1, le=51, description="grid points per side, 1..51, odd keeps 1.0")
    asym_span: float = Field(
        0.33, gt=0, le=0.5, description="relative variation of each side, in (0, 0.5]"
    )
    hip_width: float = Field(
        0.5, gt=0, le=5.0, description="L of eq. 4-5/4-6 in m, in (0, 5] (see docs)"
    )
