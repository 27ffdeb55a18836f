"""The configuration of the ``emg_control`` kind: YAML in, validated by pydantic."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import (
    Field,
    PositiveInt,
    ValidationInfo,
    field_validator,
    model_validator,
)

from experiments.core.config import ConfigError, ExperimentConfig, checking
from experiments.fields.model import (
    ModelFields,
    check_model_fields,
)
from experiments.fields.weights import Weights
from experiments.kinds.emg_control.options import SelectionOptions, SweepOptions, TimingOptions
from ocp.emg.processing import (
    MAPPING_FILE,
    ProcessingConfig,
    read_channel_map,
)
from ocp.emg.synthetic import SubjectConfig
from ocp.movements import movement_keys
from ocp.movements.entries import MovementEntryField, movement_entry_keys
from solvers.emg_regression import RegressionSettings


class Config(ModelFields, ExperimentConfig):
    """The ``emg_control`` YAML: CMEs, subject or recordings, processing, decoder, checks."""

    kind: Literal["emg_control"]
    movements: list[MovementEntryField] = Field(
        default_factory=lambda: ["all"],
        min_length=1,
        description="'name' or 'name/variant' from the movement library, or 'all' (17), or a "
        "joint-angle file (docs/joint_angle_files.md); every movement uses the model's cDOFs",
    )
    stiffness: float = Field(
        1.0, ge=0.0, le=10.0, description="CMEs at this multiple of K*, 0 to 10"
    )
    weights: Weights = Weights()
    solver: Literal["clarabel", "osqp"] = "clarabel"
    uncontrolled_dofs: Literal["prescribed", "held", "free"] = "prescribed"
    on_failed_solve: Literal["error", "count"] = "error"
    recordings: str | None = Field(
        None,
        description="folder of real CSV recordings (mapping.csv, name__variant__repNN.csv, "
        "time 0 at the movement start); default: the synthetic subject",
    )
    subject: SubjectConfig = SubjectConfig()
    processing: ProcessingConfig = ProcessingConfig()
    test_repetitions: list[PositiveInt] = Field(
        default_factory=lambda: [9, 10],
        description="1-based repetitions held out for testing, each 1 to subject.repetitions",
    )
    regression: RegressionSettings = RegressionSettings()
    selection: SelectionOptions = SelectionOptions()
    sweep: SweepOptions = SweepOptions()
    timing: TimingOptions = TimingOptions()
    trace_movement: str = Field(
        "grasp/neutral", description="movement of the Fig. 3-10A trace, one of movements"
    )

    @field_validator("movements")
    @classmethod
    def _check_movements(cls, value: list) -> list:
        movement_entry_keys(value, None)
        return value

    @field_validator("trace_movement")
    @classmethod
    def _check_trace(cls, value: str, info: ValidationInfo) -> str:
        """A movement key of a joint-angle file among ``movements``, or a library name."""
        if value not in movement_entry_keys(info.data.get("movements", []), None):
            movement_keys([value], None)
        return value

    @model_validator(mode="after")
    def _check(self) -> Config:
        n = self.subject.repetitions
        bad = [r for r in self.test_repetitions if r > n]
        if bad:
            raise ValueError(f"test_repetitions: {bad} exceed subject.repetitions = {n}")
        if len(set(self.test_repetitions)) >= n:
            raise ValueError("test_repetitions: at least one repetition must be left to train")
        keys = movement_entry_keys(self.movements)
        if self.trace_key() not in keys:
            raise ValueError(f"trace_movement: {self.trace_movement!r} is not in movements")
        unknown = sorted(set(self.selection.drop_movements or []) - set(keys))
        if unknown:
            raise ValueError(f"selection.drop_movements: {unknown} are not in movements {keys}")
        return self

    def check(self) -> None:
        """The model, and the ``recordings`` folder (a folder with a readable
        ``mapping.csv``): what ``run`` would reject, before it solves.

        Raises
        ------
        FieldError
            The first field that fails.
        """
        check_model_fields(self)
        if self.recordings is not None:
            with checking("recordings"):
                folder = Path(self.recordings)
                if not folder.is_dir():
                    raise ConfigError(f"{folder} is not a folder")
                if not (folder / MAPPING_FILE).is_file():
                    raise ConfigError(f"{folder} has no {MAPPING_FILE} (columns channel, muscle)")
                read_channel_map(folder / MAPPING_FILE)

    def trace_key(self) -> str:
        """``trace_movement`` as a movement key: a joint-angle file's key as it is, a
        library name as ``name/variant``."""
        if self.trace_movement in movement_entry_keys(self.movements):
            return self.trace_movement
        return movement_keys([self.trace_movement], "trace_movement")[0]


def emg_source(config: Config) -> str:
    """What the EMG is, for every title and table: ``SYNTHETIC`` unless the config (an
    ``emg_control`` Config) gives ``recordings``, then ``recorded``."""
    return "SYNTHETIC" if config.recordings is None else "recorded"
