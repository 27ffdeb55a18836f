"""The options blocks of ``movement_cmes`` of its own: ``forward_spread`` (perturbed forward
checks, ``solvers.forward_spread``) and ``render`` (filmstrips in the report). The ``ocp``
block is shared: ``experiments.fields``."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

__all__ = ["ForwardSpreadOptions", "RenderOptions"]


class ForwardSpreadOptions(BaseModel):
    """``forward_spread``: perturbed forward checks per case (``solvers.forward_spread``),
    which show how much of a tracking difference 1% of excitation noise alone makes."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    noise: float = Field(0.01, ge=0.0, le=1.0, description="relative std of the perturbation")
    repeats: int = Field(0, ge=0, le=100, description="perturbed checks per case (0: none)")


class RenderOptions(BaseModel):
    """``render``: filmstrips (and animations) of the solved movements in the report.

    ``render: true`` turns it on with these defaults; a mapping of options turns it on too,
    unless it says ``enabled: false``. Rendering needs an OpenGL backend (``MUJOCO_GL``: egl on a
    headless Linux machine, docs/rendering.md).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    enabled: bool = Field(False, description="draw the filmstrips (off by default)")
    frames: int = Field(8, ge=2, le=16, description="key frames per filmstrip, first to last")
    size: int = Field(360, ge=64, le=640, description="pixels of each square frame")
    colour_by: Literal["excitation", "activation"] = Field(
        "excitation",
        description="muscle colour: the CME, or the activation of the forward simulation",
    )
    video: bool = Field(False, description="also an animated WebP of every frame sampled")
    fps: float | None = Field(
        25.0, gt=0, le=200, description="animation frame rate; null: the movement's own rate"
    )

    @model_validator(mode="before")
    @classmethod
    def _switch(cls, data: Any) -> Any:
        if isinstance(data, bool):
            return {"enabled": data}
        if isinstance(data, dict) and data and "enabled" not in data:
            return {**data, "enabled": True}
        return data
