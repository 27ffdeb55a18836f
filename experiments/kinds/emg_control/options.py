"""The option blocks of ``emg_control``: the seed's selection of movements and
repetitions (``selection``), the subject-parameter sweep (``sweep``) and the loop timing
(``timing``)."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, field_validator

from ocp.emg.synthetic import SubjectConfig
from ocp.movements import movement_keys

__all__ = ["SelectionOptions", "SweepOptions", "TimingOptions"]


class SelectionOptions(BaseModel):
    """The seed's selection: drop the worst movements, then the worst repetitions of each."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    enabled: bool = True
    drop_worst_movements: int = Field(5, ge=0, le=100, description="0 to 100")
    drop_worst_repetitions: int = Field(2, ge=0, le=100, description="per movement, 0 to 100")
    drop_movements: list[str] | None = Field(
        None, description="explicit 'name/variant' keys instead of the worst by deviation"
    )


class SweepOptions(BaseModel):
    """Deviation against subject parameters (subject regenerated, decoder refitted)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    enabled: bool = True
    movements: list[str] = Field(
        default_factory=lambda: [
            "grasp/neutral",
            "thumb_opposition/neutral",
            "wrist_fe/neutral",
            "fist_fe/neutral",
        ],
        min_length=1,
        description="library movements (the subject sweep runs on library movements only)",
    )
    levels: dict[str, list[float]] = Field(
        default_factory=lambda: {
            "motor_noise": [0.0, 0.5, 1.0],
            "crosstalk": [0.0, 0.25, 0.5],
            "delay_s": [0.0, 0.05, 0.1],
        },
        description="subject parameter -> values, each within that parameter's bounds; one "
        "curve each, the others as configured",
    )

    @field_validator("levels")
    @classmethod
    def _check_levels(cls, levels: dict[str, list[float]]) -> dict[str, list[float]]:
        allowed = [n for n, f in SubjectConfig.model_fields.items() if f.annotation is float]
        unknown = [n for n in levels if n not in allowed]
        if unknown:
            raise ValueError(f"unknown subject parameters {unknown}; allowed: {', '.join(allowed)}")
        if not levels or not all(levels.values()):
            raise ValueError("give at least one parameter with at least one value")
        for name, values in levels.items():
            field = SubjectConfig.model_fields[name]
            bounded = TypeAdapter(Annotated[(float, *field.metadata)])
            for value in values:
                try:
                    bounded.validate_python(value)
                except ValidationError as exc:
                    raise ValueError(
                        f"{name}: {value}: {exc.errors()[0]['msg']} ({field.description})"
                    ) from None
        return levels

    @field_validator("movements")
    @classmethod
    def _check_movements(cls, movements: list[str]) -> list[str]:
        movement_keys(movements, None)
        return movements

    def points(self) -> list[tuple[str, float]]:
        """(subject parameter, value) of every sweep point, curve by curve."""
        return [(name, v) for name, values in self.levels.items() for v in values]


class TimingOptions(BaseModel):
    """How long the loop timing runs."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    decoder_frames: int = Field(
        5000, ge=1, le=1_000_000, description="frames decoded per repeat, 1 to 1e6"
    )
    repeats: int = Field(5, ge=1, le=100, description="timed repeats per component, 1 to 100")
