"""The stiffness level of a CME case: ``"any"`` (no stiffness rows) or a multiple of K*
(eq. 3-10); shared by the kinds that solve CMEs."""

from __future__ import annotations

from typing import Annotated

from pydantic import (
    BeforeValidator,
)

from experiments.core.config import MAX_STIFFNESS


def _stiffness_level(value: object) -> str | float:
    if value == "any":
        return "any"
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if not number or not 0 <= value <= MAX_STIFFNESS:
        raise ValueError(
            f"{value!r} is not allowed; use 'any' or a multiple of K* from 0 to {MAX_STIFFNESS:g}"
        )
    return float(value)


StiffnessLevel = Annotated[str | float, BeforeValidator(_stiffness_level)]
