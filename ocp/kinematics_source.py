"""Choose where muscle kinematics come from: MuJoCo, OpenSim, or the model's polynomial set.

This sits above both ``ocp.kinematics`` (exact) and ``ocp.polynomials`` (which samples the
exact kinematics to fit), so neither imports the other through it. ``exact_source`` is
the one place that dispatches on a model file's kind: an ``.osim`` file is sampled in the
OpenSim worker (``ocp.opensim``), anything else is loaded by ``ocp.model.load_model``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

from ocp.errors import InputError
from ocp.kinematics import ExactKinematics, KinematicsProvider
from ocp.model import MusculoskeletalModel, load_model
from ocp.opensim.kinematics import OpenSimKinematics
from ocp.opensim.model import is_osim, load_osim
from ocp.polynomials.cache import cached_polynomial_set
from ocp.polynomials.codegen import fast_evaluator
from ocp.polynomials.sampling import SamplingConfig
from ocp.polynomials.sets import PolynomialSet

__all__ = ["KINEMATICS_KINDS", "exact_source", "kinematics_provider"]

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
    raise InputError(f"kinematics: {kind!r}; allowed: {', '.join(KINEMATICS_KINDS)}")


def exact_source(
    source: str, sampling: SamplingConfig, muscles: Sequence[str] | None = None
) -> tuple[Any, Any, SamplingConfig]:
    """The model, its exact kinematics and the sampling to fit polynomials on.

    Parameters
    ----------
    source : a MuJoCo model name or MJCF path (``ocp.model.load_model``), or an OpenSim
        ``.osim`` path (``ocp.opensim.load_osim``).
    sampling : the posture sampling.
    muscles : the muscles to fit (default all); an OpenSim model keeps only these.

    Returns
    -------
    (model, exact, sampling)
        For MuJoCo: ``MusculoskeletalModel``, ``ExactKinematics`` and ``sampling``
        unchanged. For OpenSim: ``OpenSimModel`` with ``sampling.hold_dofs`` held at
        neutral and left out of its DOFs, ``OpenSimKinematics`` (moment arms dL/dq by
        central differences, in the worker process) and ``sampling`` without
        ``hold_dofs`` (they are no DOFs of that model any more; the same postures).

    Raises
    ------
    ModelError : an unknown model, muscle or held DOF.
    OpenSimError : an ``.osim`` file without opensim installed.
    """
    if not is_osim(source):
        model = load_model(source)
        return model, ExactKinematics(model), sampling
    model = load_osim(source, held_dofs=sampling.hold_dofs, muscles=muscles)
    return model, OpenSimKinematics(model), replace(sampling, hold_dofs=())
