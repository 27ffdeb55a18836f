"""The options blocks of ``movement_cmes`` of its own: ``forward_spread`` (perturbed forward
checks, ``solvers.forward_spread``). The ``ocp`` block is shared: ``experiments.fields``."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["ForwardSpreadOptions"]



class ForwardSpreadOptions(BaseModel):
    """``forward_spread``: perturbed forward checks per case (``solvers.forward_spread``),
    which show how much of a tracking difference 1% of excitation noise alone makes."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    noise: float = Field(0.01, ge=0.0, le=1.0, description="relative std of the perturbation")
    repeats: int = Field(0, ge=0, le=100, description="perturbed checks per case (0: none)")


