"""The block weights of the static CME cost as an experiment-config field (``weights:``),
generated field by field from ``problems.static_cme.CMEWeights`` (names, defaults and
ranges), so a weight added there is configurable in every CME kind. Kept apart from
``experiments.core.config`` so that loading a YAML file imports no solver stack.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, create_model

from experiments.core.config import WEIGHT_MAX
from problems.static_cme import CMEWeights

__all__ = ["Weights"]


class _WeightsBase(BaseModel):
    """Block weights of the static CME cost after normalization, shared by every CME
    experiment kind: generated field by field from ``problems.static_cme.CMEWeights``
    (names, defaults and ranges), so a weight added there is configurable here."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    def cme(self) -> CMEWeights:
        """The library's ``CMEWeights`` of these values."""
        return CMEWeights(**self.model_dump())


def _weight_range(metadata: Any) -> str:
    low = f"({metadata['gt']:g}" if "gt" in metadata else f"[{metadata['ge']:g}"
    return f"{low}, {WEIGHT_MAX:g}]"


Weights = create_model(
    "Weights",
    __base__=_WeightsBase,
    **{
        f.name: (
            float,
            Field(
                f.default,
                allow_inf_nan=False,
                le=WEIGHT_MAX,
                description=f"block weight, {_weight_range(f.metadata)}",
                **f.metadata,
            ),
        )
        for f in dataclasses.fields(CMEWeights)
    },
)
