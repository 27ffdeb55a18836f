"""Choose where muscle kinematics come from: MuJoCo, or the model's polynomial set.

This sits above both ``ocp.kinematics`` (exact) and ``ocp.polynomials`` (which samples the
exact kinematics to fit), so neither imports the other through it.
"""

from __future__ import annotations

from ocp.kinematics import ExactKinematics, KinematicsProvider
from ocp.model import MusculoskeletalModel
from ocp.polynomials.cache import cached_polynomial_set
from ocp.polynomials.codegen import fast_evaluator

__all__ = ["KINEMATICS_KINDS", "kinematics_provider"]

KINEMATICS_KINDS = ("exact", "polynomial")


def kinematics_provider(model: MusculoskeletalModel, kind: str = "exact") -> KinematicsProvider:
    """The kinematics of ``model`` by ``kind``.

    Parameters
    ----------
    model : the loaded model.
    kind : ``"exact"`` (MuJoCo's transmission, 40-60 us per posture) or ``"polynomial"``
        (the model's cached exact-mode polynomial set, fitted on first use, compiled to C:
        about 1 us per posture; the numpy evaluator when no compiler is found).

    Raises
    ------
    ValueError : ``kind`` is none of ``KINEMATICS_KINDS``.
    """
    if kind == "exact":
        return ExactKinematics(model)
    if kind == "polynomial":
        return fast_evaluator(cached_polynomial_set(model, "exact"))
    raise ValueError(f"kinematics: {kind!r}; allowed: {', '.join(KINEMATICS_KINDS)}")
