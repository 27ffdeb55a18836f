"""Polynomials of a whole model's muscles: sample exact kinematics, fit, assemble a set.

The steps of the seed's chapter 2 on a model: per spanned-DOF group, exact MuJoCo
kinematics on a grid or a random design (``KinematicsSampler``, cached on disk), a
forward-stepwise AICc fit per muscle and mode (``fit_dataset``, docs/spec.md section 1),
and one ``PolynomialSet`` evaluating every muscle at once.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Any

from ocp.kinematics import ExactKinematics
from ocp.model import MusculoskeletalModel
from ocp.native.cache import cache_root
from ocp.polynomials.cache import fit_dataset
from ocp.polynomials.fit import MODES, MusclePolynomial
from ocp.polynomials.sampling import KinematicsSampler, MuscleDataset, SamplingConfig
from ocp.polynomials.sets import PolynomialSet

__all__ = ["sample_muscles", "fit_muscles", "polynomial_set", "fit_model"]

Progress = Callable[[Iterable[Any]], Iterable[Any]]


def _check_mode(mode: str) -> None:
    if mode not in MODES:
        raise ValueError(f"mode: unknown polynomial mode {mode!r}; allowed: {', '.join(MODES)}")


def sample_muscles(
    model: MusculoskeletalModel,
    sampling: SamplingConfig,
    muscles: Sequence[str] | None = None,
    cache: bool = True,
    exact: ExactKinematics | None = None,
    progress: Progress | None = None,
) -> list[MuscleDataset]:
    """Exact kinematics of each muscle over the DOFs it spans, outliers removed.

    Parameters
    ----------
    model
        The model.
    sampling
        The posture design (grid, coarsened grid or random samples per DOF count).
    muscles
        Muscle names (default: all).
    cache
        Keep the sampled datasets under the user cache directory (``datasets``).
    exact
        The model's exact kinematics (built when omitted): ``ExactKinematics`` or any
        evaluator with the same ``evaluate``; one with ``evaluate_muscles`` (OpenSim) is
        sampled group by group for each group's muscles only.
    progress
        Optional wrapper of the list of spanned-DOF groups (one sampling each).

    Returns
    -------
    list of MuscleDataset
        One per muscle that spans a DOF, in the order of ``muscles``.

    Raises
    ------
    ValueError
        If a muscle name is unknown.
    """
    exact = exact or ExactKinematics(model)
    sampler = KinematicsSampler(
        model,
        exact.evaluate,
        sampling,
        cache_dir=cache_root("datasets") if cache else None,
        evaluate_muscles=getattr(exact, "evaluate_muscles", None),
    )
    return sampler.datasets(muscles, progress=progress)


def fit_muscles(
    datasets: Sequence[MuscleDataset],
    mode: str,
    max_power_length: int = 5,
    max_power_moment_arm: int = 4,
    progress: Progress | None = None,
) -> list[MusclePolynomial]:
    """Fit every dataset's muscle in one mode (forward stepwise AICc on its fitting set).

    Parameters
    ----------
    datasets
        Sampled muscles (:func:`sample_muscles`).
    mode
        "unconstrained" (UP), "constrained" (CP: moment-arm terms from the length
        structure) or "exact" (M = dL/dq term by term).
    max_power_length, max_power_moment_arm
        Largest total power of the length and moment-arm terms (exact mode: the
        moment-arm power is ``max_power_length - 1``).
    progress
        Optional wrapper of the dataset iterable.

    Returns
    -------
    list of MusclePolynomial
        One per dataset.

    Raises
    ------
    ValueError
        If ``mode`` is unknown.
    """
    _check_mode(mode)
    items = datasets if progress is None else progress(datasets)
    return [fit_dataset(ds, mode, max_power_length, max_power_moment_arm) for ds in items]


def polynomial_set(model: MusculoskeletalModel, fits: Sequence[MusclePolynomial]) -> PolynomialSet:
    """The fitted muscles as one set over the model's DOFs and joint ranges.

    Parameters
    ----------
    model
        The model the muscles were sampled on.
    fits
        Fitted muscles (:func:`fit_muscles`).

    Returns
    -------
    PolynomialSet
        Lengths (n_muscles,) and moment arms (n_muscles, n_dofs) at any posture.
    """
    return PolynomialSet.from_muscles(
        fits, model.dof_names, model.dof_range[:, 0], model.dof_range[:, 1]
    )


def fit_model(
    model: MusculoskeletalModel,
    muscles: Sequence[str] | None = None,
    mode: str = "constrained",
    sampling: SamplingConfig | None = None,
    max_power_length: int = 5,
    max_power_moment_arm: int = 4,
    cache: bool = True,
) -> PolynomialSet:
    """Sample, fit and assemble: the polynomial set of a model's muscles in one call.

    Parameters
    ----------
    model
        The model.
    muscles
        Muscle names (default: all).
    mode
        "unconstrained", "constrained" or "exact" (see :func:`fit_muscles`).
    sampling
        The posture design (default ``SamplingConfig()``).
    max_power_length, max_power_moment_arm
        Largest total powers of the terms.
    cache
        Keep the sampled datasets under the user cache directory.

    Returns
    -------
    PolynomialSet
        The fitted muscles (:func:`polynomial_set`).

    Raises
    ------
    ValueError
        If a muscle name or the mode is unknown.
    """
    _check_mode(mode)
    datasets = sample_muscles(model, sampling or SamplingConfig(), muscles, cache)
    fits = fit_muscles(datasets, mode, max_power_length, max_power_moment_arm)
    return polynomial_set(model, fits)
