"""Which fitted muscles an OpenSim export may write as ``FunctionBasedPath``s, and why
(issue 24, item 5).

A muscle is exported when its fit meets the tolerance on its *test* postures (the
postures it was not fitted on):

    RMSE(L_poly - L) / (L_max - L_min) <= ``length_rmse_pct`` (default 0.5 %),          (E-1)
    max_i RMSE(M_poly,i - M_i) / max |M_i| <= ``moment_arm_worst_dof_pct`` (default 5 %), (E-2)

and, once written, when OpenSim's own length of the exported path stays within
``check_mm`` (default 1 mm) of the original model's GeometryPath at the default pose and at
random postures of the fitted DOFs (``ocp.opensim.export.export_paths`` checks it in the
worker):

    max_postures |L_exported(q) - L_original(q)| <= ``check_mm``.                        (E-3)

Every other muscle keeps its GeometryPath. ``force`` exports every muscle whatever the
errors, and the table still says which would have been kept.

The test errors come from an ``accuracy`` mapping (e.g. a ``fit_summary`` table's
``rmse_length_test_pct`` and ``rmse_moment_arm_worst_dof_test_pct``) or from the
polynomial's ``info`` (``rmse_length_test``, ``rmse_moment_arm_worst_dof_test``, recorded by
``ocp.polynomials.cache.fit_dataset``); a muscle with neither is kept.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ocp.polynomials.fit import MusclePolynomial

__all__ = [
    "ExportDecision",
    "ExportTolerance",
    "FitAccuracy",
    "decide",
    "export_table",
    "fit_accuracy",
    "self_check",
]

#: the columns of the export table, in order
COLUMNS = (
    "muscle",
    "status",
    "forced",
    "reason",
    "dofs",
    "unfitted_dofs",
    "rmse_length_test_pct",
    "rmse_moment_arm_worst_dof_test_pct",
    "length_tolerance_pct",
    "moment_arm_tolerance_pct",
    "check_tolerance_mm",
    "check_default_pose_mm",
    "check_worst_mm",
    "check_median_mm",
    "check_postures",
)


@dataclass(frozen=True)
class ExportTolerance:
    """The stated tolerance of an export (eqs. E-1 to E-3).

    Attributes
    ----------
    length_rmse_pct
        Test RMSE of the length, % of the fitted length range (E-1).
    moment_arm_worst_dof_pct
        Test RMSE of the moment arm about the worst DOF, % of its max |M| (E-2).
    check_mm
        Largest |exported - original| length in OpenSim over the self-check postures, mm
        (E-3); None: the self-check is measured and tabled but keeps no muscle.
    """

    length_rmse_pct: float = 0.5
    moment_arm_worst_dof_pct: float = 5.0
    check_mm: float | None = 1.0

    def __post_init__(self) -> None:
        for name in ("length_rmse_pct", "moment_arm_worst_dof_pct", "check_mm"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f"tolerance.{name}: must be a positive number, got {value!r}")


@dataclass(frozen=True)
class FitAccuracy:
    """A fit's test errors in %, as ``ocp.polynomials.evaluation.accuracy_row`` gives them."""

    rmse_length_test_pct: float
    rmse_moment_arm_worst_dof_test_pct: float


@dataclass
class ExportDecision:
    """One muscle of an export: its errors, whether it is written and why.

    Attributes
    ----------
    muscle
        The path actuator.
    dofs
        The coordinates its polynomial spans.
    accuracy
        Its test errors, None when unknown.
    tolerance
        The export's tolerance.
    force
        The export was forced.
    fit_failures
        What about the fit breaks the tolerance (E-1, E-2); empty when it meets it.
    check
        Self-check differences in mm (``self_check``), once measured.
    unfitted_dofs
        DOFs the muscle's path depends on in the model (its structural DOFs) that its
        polynomial does not take: held when it was fitted, ignored by the exported path.
    """

    muscle: str
    dofs: list[str]
    accuracy: FitAccuracy | None
    tolerance: ExportTolerance
    force: bool
    fit_failures: list[str]
    check: dict[str, float] = field(default_factory=dict)
    unfitted_dofs: list[str] = field(default_factory=list)

    @property
    def check_failed(self) -> bool:
        """The self-check measured more than ``check_mm`` (E-3)."""
        bound = self.tolerance.check_mm
        return bool(self.check) and bound is not None and self.check["check_worst_mm"] > bound

    @property
    def forced(self) -> bool:
        """Exported only because of ``force``."""
        return self.force and (bool(self.fit_failures) or self.check_failed)

    @property
    def exported(self) -> bool:
        """Written as a FunctionBasedPath."""
        return self.force or not (self.fit_failures or self.check_failed)

    @property
    def reason(self) -> str:
        """One sentence: the figures against the tolerance."""
        tol = self.tolerance
        parts = list(self.fit_failures)
        if not parts:
            acc = self.accuracy
            parts.append(
                f"test length RMSE {acc.rmse_length_test_pct:.3g}% <= {tol.length_rmse_pct:g}%, "
                f"worst moment-arm DOF {acc.rmse_moment_arm_worst_dof_test_pct:.3g}% <= "
                f"{tol.moment_arm_worst_dof_pct:g}%"
            )
        if self.check:
            worst = self.check["check_worst_mm"]
            if self.check_failed:
                text = f"self-check worst length difference {worst:.3g} mm > {tol.check_mm:g} mm"
                parts.insert(0 if not self.fit_failures else len(parts), text)
            else:
                parts.append(f"self-check worst {worst:.3g} mm")
        return ("forced: " if self.forced else "") + "; ".join(parts)


def fit_accuracy(
    poly: MusclePolynomial, accuracy: Mapping[str, FitAccuracy] | None = None
) -> FitAccuracy | None:
    """The test errors of ``poly``: from ``accuracy`` by its name, else from its ``info``."""
    if accuracy is not None and poly.name in accuracy:
        return accuracy[poly.name]
    info = poly.info
    try:
        return FitAccuracy(
            100.0 * float(info["rmse_length_test"]),
            100.0 * float(info["rmse_moment_arm_worst_dof_test"]),
        )
    except (KeyError, TypeError, ValueError):
        return None


def _fit_failures(acc: FitAccuracy | None, tol: ExportTolerance) -> list[str]:
    """What about the fit breaks the tolerance (E-1, E-2); empty when it meets it."""
    if acc is None:
        return ["no test errors recorded (fit it with test postures, or pass accuracy)"]
    out = []
    length, moment = acc.rmse_length_test_pct, acc.rmse_moment_arm_worst_dof_test_pct
    if not length <= tol.length_rmse_pct:  # NaN fails too
        out.append(f"test length RMSE {length:.3g}% > {tol.length_rmse_pct:g}% of the length range")
    if not moment <= tol.moment_arm_worst_dof_pct:
        out.append(
            f"worst moment-arm DOF test RMSE {moment:.3g}% > {tol.moment_arm_worst_dof_pct:g}%"
        )
    return out


def decide(
    polynomials: Sequence[MusclePolynomial],
    tolerance: ExportTolerance,
    accuracy: Mapping[str, FitAccuracy] | None = None,
    force: bool = False,
    structural_dofs: Mapping[str, Sequence[str]] | None = None,
) -> list[ExportDecision]:
    """Export or keep each muscle by its fit (E-1, E-2); ``force`` exports all.

    Parameters
    ----------
    polynomials
        The fitted muscles.
    tolerance
        The stated tolerance.
    accuracy
        Test errors by muscle name (default: each polynomial's ``info``).
    force
        Export every muscle; the reason still names what fails.
    structural_dofs
        Per muscle, the model's DOFs its path depends on (``OpenSimModel.structural_dofs``):
        those its polynomial lacks are recorded (``unfitted_dofs``), not judged.

    Returns
    -------
    list of ExportDecision
        One per polynomial, in order.
    """
    out = []
    for poly in polynomials:
        acc = fit_accuracy(poly, accuracy)
        out.append(
            ExportDecision(
                poly.name,
                list(poly.dof_names),
                acc,
                tolerance,
                force,
                _fit_failures(acc, tolerance),
                unfitted_dofs=[
                    d for d in (structural_dofs or {}).get(poly.name, []) if d not in poly.dof_names
                ],
            )
        )
    return out


def self_check(
    decisions: Sequence[ExportDecision], original: np.ndarray, exported: np.ndarray
) -> list[str]:
    """Record the self-check (E-3) of the exported muscles; return those that fail it.

    Parameters
    ----------
    decisions
        The exported muscles' decisions, in the order of the columns below.
    original, exported
        (1 + N, n) lengths (m) in OpenSim: row 0 at the default pose, then the N random
        postures; the original model's and the exported model's.

    Returns
    -------
    list of str
        The muscles above ``check_mm`` and not forced: no longer exported, to be written
        with their GeometryPath.
    """
    diff_mm = 1e3 * np.abs(np.asarray(exported, dtype=float) - np.asarray(original, dtype=float))
    for k, dec in enumerate(decisions):
        column = diff_mm[:, k]
        dec.check = {
            "check_default_pose_mm": float(column[0]),
            "check_worst_mm": float(column.max()),
            "check_median_mm": float(np.median(column)),
            "check_postures": int(len(column)),
        }
    return [dec.muscle for dec in decisions if not dec.exported]


def export_table(decisions: Sequence[ExportDecision], tolerance: ExportTolerance) -> pd.DataFrame:
    """One row per muscle (``COLUMNS``): exported or kept, why, its errors and self-check."""
    rows = []
    for dec in decisions:
        acc = dec.accuracy
        rows.append(
            {
                "muscle": dec.muscle,
                "status": "exported" if dec.exported else "kept",
                "forced": dec.forced,
                "reason": dec.reason,
                "dofs": " ".join(dec.dofs),
                "unfitted_dofs": " ".join(dec.unfitted_dofs),
                "rmse_length_test_pct": acc.rmse_length_test_pct if acc else math.nan,
                "rmse_moment_arm_worst_dof_test_pct": (
                    acc.rmse_moment_arm_worst_dof_test_pct if acc else math.nan
                ),
                "length_tolerance_pct": tolerance.length_rmse_pct,
                "moment_arm_tolerance_pct": tolerance.moment_arm_worst_dof_pct,
                "check_tolerance_mm": (
                    math.nan if tolerance.check_mm is None else tolerance.check_mm
                ),
                "check_default_pose_mm": dec.check.get("check_default_pose_mm", math.nan),
                "check_worst_mm": dec.check.get("check_worst_mm", math.nan),
                "check_median_mm": dec.check.get("check_median_mm", math.nan),
                "check_postures": dec.check.get("check_postures", 0),
            }
        )
    return pd.DataFrame(rows, columns=list(COLUMNS))
