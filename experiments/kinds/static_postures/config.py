"""The ``static_postures`` YAML: the posture grid, kinematics, stiffness levels, sweep
and checks of the static CME sweep (the kind itself: ``experiments.kinds.static_postures.run``)."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator

from experiments.core.config import MAX_STIFFNESS, ConfigError, ExperimentConfig, checking
from experiments.fields.model import (
    ModelFields,
    StiffnessUnitField,
    check_model_fields,
    model_fingerprint,
)
from experiments.fields.weights import Weights
from experiments.sweep.chunk_store import HOW_AND_WHERE, config_fingerprint
from experiments.sweep.executor import ExecutorConfig
from ocp.input_files import InputFileError, read_text_file
from problems.static_dataset import (
    STIFFNESS_LEVELS,
    PostureGrid,
    level_label,
    parse_stiffness_level,
)

__all__ = ["MAX_GRID", "SUPINATION_DOF", "Config", "read_polynomial_file"]

SUPINATION_DOF = "pro_sup_r"
#: the largest posture grid: 9 levels (``n_levels`` <= 9) on each of MyoHand's 8 cDOFs
MAX_GRID = 9**8


class Config(ModelFields, ExperimentConfig):
    kind: Literal["static_postures"]
    kinematics: Literal["polynomial", "exact"] = "polynomial"
    polynomial_mode: Literal["exact", "constrained", "unconstrained"] = "exact"
    polynomial_file: str | None = Field(
        None, description="PolynomialSet JSON (e.g. polynomials_exact.json); default: cached fit"
    )
    stiffness_derivative: Literal["exact", "central_difference"] = "exact"
    n_levels: int = Field(5, ge=1, le=9, description="levels per cDOF, 1..9")
    level_fraction: float = Field(
        0.9, ge=0.0, le=1.0, description="levels span this of the ROM, 0..1"
    )
    levels: dict[str, list[float]] | None = Field(None, description="explicit levels per cDOF")
    stiffness_levels: list[str | float] = Field(
        default_factory=lambda: list(STIFFNESS_LEVELS),
        description="'any' or multiples of K*, 0 to 10",
    )
    stiffness_unit: StiffnessUnitField = "k_star"
    gravity: bool = Field(True, description="False: unloaded postures (gravity off)")
    full: bool = Field(False, description="all n_levels^8 postures (overrides n_postures)")
    n_postures: int = Field(
        20_000,
        ge=1,
        le=MAX_GRID,
        description="seeded random subset when not full; 1 to the grid's size (at most 9^8)",
    )
    chunk_size: int = Field(2_500, ge=1, le=100_000, description="postures per chunk, 1..1e5")
    executor: ExecutorConfig = ExecutorConfig()
    solver: Literal["auto", "native", "daqp", "bvls"] = "auto"
    weights: Weights = Weights()
    on_failed_solve: Literal["error", "count"] = Field(
        "count",
        description="count: a failed QP keeps its row (success false) and is counted in "
        "static_summary, and the run fails (exit 3) only when every QP failed; error: the "
        "first failed QP fails the run (exit 3)",
    )
    resume: bool = True
    chunk_dir: str | None = Field(None, description="chunk folder (default: user cache)")
    keep_chunks: bool = Field(
        False, description="keep the finished chunks once the result folder is written"
    )
    reference_postures: int = Field(
        60, ge=0, le=10_000, description="postures checked against CVXPY, 0 (skip) to 10^4"
    )
    derivative_postures: int = Field(
        2_000, ge=0, le=100_000, description="exact vs central differences, 0 (skip) to 10^5"
    )
    figure_sample: int = Field(
        20_000, ge=100, le=1_000_000, description="points per scatter plot, 100..10^6"
    )

    @field_validator("stiffness_levels")
    @classmethod
    def _levels_ok(cls, value: list[str | float]) -> list[str | float]:
        if not value:
            raise ValueError("at least one stiffness level is needed")
        multiples = [parse_stiffness_level(v) for v in value]
        high = [m for m in multiples if m is not None and m > MAX_STIFFNESS]
        if high:
            raise ValueError(
                f"{high[0]:g} x K* is too stiff; allowed: 'any' or 0 to {MAX_STIFFNESS:g} x K*"
            )
        labels = [level_label(m) for m in multiples]
        if len(set(labels)) != len(labels):
            raise ValueError("stiffness levels must be distinct")
        return value

    @model_validator(mode="after")
    def _derivative_ok(self) -> Config:
        if self.kinematics == "exact" and self.stiffness_derivative == "exact":
            raise ValueError(
                "stiffness_derivative: 'exact' needs kinematics 'polynomial' (MuJoCo gives no "
                "second derivative); use 'central_difference'"
            )
        return self

    def check(self) -> None:
        """The model, the explicit ``levels`` (cDOF names, count, inside the ranges) and the
        ``polynomial_file`` (readable, a PolynomialSet of this model's DOFs and muscles):
        what ``run`` would reject, before it sweeps.

        Raises
        ------
        FieldError
            The first field that fails.
        """
        model = check_model_fields(self)
        with checking("levels"):
            PostureGrid.from_model(model, self.n_levels, self.level_fraction, self.levels)
        if self.polynomial_file:  # read by fingerprint() whatever the kinematics
            with checking("polynomial_file"):
                pset = read_polynomial_file(self.polynomial_file)
                if self.kinematics != "polynomial":
                    return
                if list(pset.dof_names) != list(model.dof_names):
                    raise ConfigError(
                        f"{self.polynomial_file}: a set for other DOFs than model {self.model!r}"
                    )
                absent = sorted(set(model.muscle_names) - set(pset.muscle_names))
                if absent:
                    raise ConfigError(
                        f"{self.polynomial_file}: no polynomial of muscle {absent[0]!r}"
                    )

    def multiples(self) -> list[float | None]:
        return [parse_stiffness_level(v) for v in self.stiffness_levels]

    def fingerprint(self) -> str:
        """Hash of everything that determines the chunk contents: the config (less the
        fields that only say how or where to run), the polynomial file, and the source of
        the kind's module (``experiments.kinds.static_postures.run``) and of every toolkit module it
        imports."""
        extra: dict = model_fingerprint(self)  # the model's content, not its name
        if self.polynomial_file:
            read_text_file(self.polynomial_file, "polynomial_file")  # one line when unreadable
            content = Path(self.polynomial_file).read_bytes()
            extra["polynomial_file"] = hashlib.sha256(content).hexdigest()
        exclude = HOW_AND_WHERE | {
            "on_failed_solve",
            "reference_postures",
            "derivative_postures",
            "figure_sample",
        }
        # the kind's module: its source and every toolkit module it imports (this one too)
        return config_fingerprint(self, exclude, "experiments.kinds.static_postures.run", extra)


def read_polynomial_file(path: str):
    """The ``PolynomialSet`` of a ``polynomial_file``; a file that is missing, not UTF-8,
    not JSON or not a set is one ``InputFileError`` naming the field and the file."""
    from ocp.polynomials.sets import PolynomialSet

    text = read_text_file(path, "polynomial_file")
    try:
        return PolynomialSet.from_json(text)
    except ValueError as exc:
        raise InputFileError(
            f"polynomial_file: {path}: {str(exc).removeprefix('json: ')}"
        ) from None
