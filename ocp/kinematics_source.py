"""Choose where muscle kinematics come from: MuJoCo, or the model's polynomial set.

This sits above both ``ocp.kinematics`` (exact) and ``ocp.polynomials`` (which samples the
exact kinematics to fit), so neither imports the other through it.
"""

from __future__ import annotations

from ocp.kinematics import ExactKinematics, KinematicsProvider
from ocp.model import MusculoskeletalModel
from ocp.polynomials.cache import cached_polynomial_set
from ocp.polynomials.codegen import fast_evaluator
from ocp.polynomials.sets import PolynomialSet

__all__ = ["KINEMATICS_KINDS", "kinematics_provider"]

KINEMATICS_KINDS = ("exact", "polynomial")


def kinematics_provider(
    model: MusculoskeletalModel,
    kind: str = "exact",
    polynomial_set: PolynomialSet | None = None,
    compiled: bool = True,
) -> KinematicsProvider:
    """The kinematics of ``model`` by ``kind``.

    Parameters
    ----------
    model : the loaded model.
    kind : ``"exact"`` (MuJoCo's transmission, 40-60 us per posture) or ``"polynomial"``
        (the model's cached exact-mode polynomial set, fitted on first use, compiled to C:
        about 1 us per posture; the numpy evaluator when no compiler is found).
    polynomial_set : for ``"polynomial"``, this set instead of the cached exact-mode one.
    compiled : False gives the set's own numpy evaluator (``PolynomialSet.evaluate``).

    Raises
    ------
    ValueError : ``kind`` is none of ``KINEMATICS_KINDS``.
    """
    if kind == "exact":
        return ExactKinematics(model)
    if kind == "polynomial":
        pset = (
            polynomial_set if polynomial_set is not None else cached_polynomial_set(model, "exact")
        )
        return fast_evaluator(pset) if compiled else pset
    raise ValueError(f"kinematics: {kind!r}; allowed: {', '.join(KINEMATICS_KINDS)}")
