"""The configuration of the ``polynomials`` kind: YAML in, validated by pydantic."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from experiments.core.config import ExperimentConfig, checking
from experiments.fields.model import ModelFields, check_model_fields
from ocp.polynomials.fit import MODES
from ocp.polynomials.sampling import SamplingConfig

Mode = Literal["unconstrained", "constrained", "exact"]


class Sampling(BaseModel):
    """Posture sampling (see ``ocp.polynomials.sampling.SamplingConfig``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    grid_points: int = Field(9, ge=2, le=50, description="grid points per DOF, 2..50")
    min_grid_points: int = Field(5, ge=2, le=50, description="coarsest auto grid, 2..50")
    max_grid_size: int = Field(
        5000, ge=1, le=1_000_000, description="largest auto grid (postures), 1..10^6"
    )
    design: Literal["auto", "grid", "sobol", "lhs"] = "auto"
    random_design: Literal["sobol", "lhs"] = "sobol"
    n_samples: int = Field(2048, ge=2, le=1_000_000, description="random fitting postures")
    n_test_samples: int = Field(1024, ge=1, le=1_000_000, description="random test postures")
    hold_dofs: list[str] = Field(default_factory=list)
    outlier_z: float = Field(8.0, gt=0, le=100, description="robust z of an outlier, (0, 100]")
    outlier_abs: float = Field(0.01, ge=0, le=1, description="and its normalised size, [0, 1]")


FULL_SAMPLING = {"max_grid_size": 60_000, "n_samples": 8192, "n_test_samples": 4096}


class Config(ModelFields, ExperimentConfig):
    """A ``polynomials`` experiment: model, muscles, modes, powers, sampling, benchmark."""

    kind: Literal["polynomials"]
    model: str = Field(
        "myohand_r",
        description="myo_sim model name, MJCF path, or OpenSim .osim path (docs/opensim.md)",
    )
    muscles: list[str] | None = Field(
        None, min_length=1, description="subset of muscles (default all)"
    )
    modes: list[Mode] = Field(default_factory=lambda: list(MODES), min_length=1)
    max_power_length: int = Field(5, ge=1, le=8, description="largest length power, 1..8")
    max_power_moment_arm: int = Field(4, ge=1, le=8, description="moment-arm power, 1..8")
    sampling: Sampling = Sampling()
    full: bool = Field(False, description="seed-scale sampling (overrides sampling sizes)")
    cache: bool = Field(True, description="cache datasets under the user cache directory")
    spline_max_dofs: int = Field(3, ge=0, le=6, description="cubic spline up to this many DOFs")
    benchmark_modes: list[Mode] = Field(default_factory=lambda: ["constrained", "exact"])
    benchmark_postures: int = Field(1000, ge=1, le=100_000, description="postures, 1..100000")
    benchmark_repeats: int = Field(7, ge=1, le=1000, description="repeats per timing, 1..1000")
    structure: bool = True
    repair_paths: bool = Field(
        False,
        description="an .osim model's muscle-path discontinuities repaired before sampling "
        "(docs/opensim.md); the raw paths of the repaired muscles are fitted too",
    )

    def check(self) -> None:
        """The model, the ``muscles`` and the ``sampling.hold_dofs`` names in it: what
        ``run`` would reject, before it samples. An OpenSim ``.osim`` model is read by the
        OpenSim worker process (a few seconds; without the opensim extra that is the
        model field's error): a missing, empty or broken file, a model without muscles,
        an unknown muscle or DOF fail here, as in ``run``.

        Raises
        ------
        FieldError
            The first field that fails.
        """
        from ocp.model import ModelError
        from ocp.opensim.model import is_osim, load_osim

        if self.repair_paths and not is_osim(self.model):
            with checking("repair_paths"):
                raise ModelError(
                    f"true for model {self.model!r}; allowed: true only for an OpenSim "
                    ".osim model (repair edits its wrap objects)"
                )
        if is_osim(self.model):
            with checking("model"):
                osim = load_osim(self.model)
            for field, names, known, kind in (
                ("muscles", self.muscles or [], osim.muscle_names, "muscle"),
                ("sampling.hold_dofs", self.sampling.hold_dofs, osim.dof_names, "dof"),
            ):
                with checking(field):
                    unknown = [n for n in names if n not in known]
                    if unknown:
                        raise ModelError(
                            f"unknown {kind} {unknown[0]!r}; allowed: {', '.join(known)}"
                        )
            return
        model = check_model_fields(self)
        if self.muscles is not None:
            with checking("muscles"):
                model.muscle_index(self.muscles)
        with checking("sampling.hold_dofs"):
            model.dof_index(self.sampling.hold_dofs)


def sampling_config(config: Config) -> SamplingConfig:
    """The library's sampling of a config (seed-scale sizes with ``full``)."""
    s = config.sampling.model_dump()
    s["hold_dofs"] = tuple(s["hold_dofs"])
    if config.full:
        s.update(FULL_SAMPLING)
    return SamplingConfig(**s, seed=config.seed)
