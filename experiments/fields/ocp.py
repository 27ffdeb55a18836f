"""The ``ocp`` options block, shared by the kinds that solve the trajectory optimisation of
dynamic CMEs (``movement_cmes``, ``ocp_solvers``): the fields and defaults of the
library's ``solvers.movement.OCPOptions``, validated."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from solvers.movement import OCPOptions as OCPSettings

__all__ = ["OCPOptions"]

_OCP = OCPSettings()  # the defaults, defined once in the library


class OCPOptions(BaseModel):
    """The trajectory optimisation of dynamic CMEs as configured: the fields and defaults
    of ``solvers.movement.OCPOptions`` (``options()``), validated (docs/dynamic_cmes.md).

    ``formulation: reachable`` (excitations eliminated, exact ECC; solved by the
    structure-exploiting interior point ``ipm`` unless ``solver`` says otherwise) uses
    ``drift_weight``, ``drift_at_any`` and ``prior_weight``; ``shooting`` uses solver,
    method, integrator, substeps, smoothing and excitation_weight.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    formulation: Literal["reachable", "shooting"] = _OCP.formulation
    drift_weight: float = Field(
        _OCP.drift_weight,
        ge=0.0,
        le=1e6,
        description="weight of the linearised drift cost, per unit of ROM (reachable), 0..1e6",
    )
    drift_at_any: bool = Field(
        _OCP.drift_at_any,
        description="use the drift cost at stiffness 'any' too (reachable; unbounded there)",
    )
    prior_weight: float = Field(
        _OCP.prior_weight,
        ge=0.0,
        le=1e6,
        description="w of w^2 ||a - a_sequential||^2 per frame: the optimum nearest the seed's "
        "per-frame solution where the cost is flat (reachable), 0..1e6",
    )
    solver: Literal["auto", "ipopt", "fatrop", "sqp_hpipm", "ipm"] = Field(
        "auto",
        description="auto (ipm for reachable, ipopt for shooting), ipopt (the reference), "
        "fatrop (shooting only), sqp_hpipm (reachable "
        "only: Gauss-Newton SQP on HPIPM, slower on MyoHand) or ipm (reachable only: the "
        "structure-exploiting interior point; max_iter is its limit), docs/dynamic_cmes.md",
    )
    method: Literal["multiple_shooting", "trapezoidal"] = _OCP.method
    integrator: Literal["model", "rk4"] = _OCP.integrator
    substeps: int = Field(
        _OCP.substeps, ge=1, le=100, description="integration steps per frame (shooting), 1..100"
    )
    smoothing: float = Field(
        _OCP.smoothing,
        gt=0.0,
        le=1e6,
        description="b of the activation branch blend, 1/activation units, (0, 1e6]",
    )
    excitation_weight: float = Field(
        _OCP.excitation_weight, ge=0.0, le=1e6, description="excitation cost weight, 0..1e6"
    )
    max_iter: int = Field(
        _OCP.max_iter,
        ge=1,
        le=100_000,
        description="IPOPT iterations per attempt (converged OCPs took 20-250), 1..1e5",
    )
    tol: float = Field(_OCP.tol, ge=1e-14, le=1.0, description="IPOPT tolerance, 1e-14..1")
    fallback_tol: float | None = Field(
        _OCP.fallback_tol,
        ge=1e-14,
        le=1.0,
        description="a stalled reachable solve is re-solved at this tolerance and reported "
        "with it (ocp_stats.tolerance), 1e-14..1; null: no second attempt",
    )
    stall_window: int = Field(
        _OCP.stall_window,
        ge=0,
        le=100_000,
        description="stop a reachable solve as 'Stalled' once its objective has settled (1e-6 "
        "relative) over this many feasible iterations; 0: off (solvers/stall_watch.py)",
    )
    sqp_max_iter: int = Field(
        _OCP.sqp_max_iter,
        ge=1,
        le=100_000,
        description="SQP iterations of solver sqp_hpipm (converged solves took 3-25), 1..1e5",
    )

    @model_validator(mode="before")
    @classmethod
    def _fatrop_shoots(cls, data: Any) -> Any:
        """fatrop solves the shooting formulation only: choosing it implies that
        formulation unless another one is written (which is then an error)."""
        if isinstance(data, dict) and data.get("solver") == "fatrop":
            if data.get("formulation", "shooting") != "shooting":
                raise ValueError("ocp.solver 'fatrop' needs ocp.formulation: shooting")
            data = {**data, "formulation": "shooting"}
        if isinstance(data, dict) and data.get("solver") in ("sqp_hpipm", "ipm"):
            if data.get("formulation", "reachable") != "reachable":
                raise ValueError(f"ocp.solver {data['solver']!r} needs ocp.formulation: reachable")
        return data

    def options(self) -> OCPSettings:
        """These options as the library's ``solvers.movement.OCPOptions``."""
        return OCPSettings(**self.model_dump())
