"""A cached whole-model polynomial set (docs/spec.md, section 1), built on first use.

``cached_polynomial_set(model, mode)`` fits every muscle with ``ocp.polynomials.fit_muscle``
on the default sampling of the ``polynomials`` experiment (``experiments/polynomials.yaml``)
and stores the resulting ``PolynomialSet`` as JSON under
``$XDG_CACHE_HOME/inverse-motor-control/polynomial_sets`` (or ``~/.cache``). The key
(``ocp.native.cache.cache_key``) hashes the model's ``cache_key`` (its content and the
mujoco and myo-sim versions, ``ocp.model.model_content_key``, not its name), mode, powers,
sampling and the source of the fitting modules, so a change of any of them refits. Files
are written atomically; a corrupt file is refitted.
"""

from __future__ import annotations

import dataclasses
import logging
import os
from pathlib import Path

from ocp.kinematics import ExactKinematics
from ocp.model import MusculoskeletalModel
from ocp.native.cache import cache_key, cache_root
from ocp.polynomials.fit import MODES, MusclePolynomial, fit_muscle, normalised_errors
from ocp.polynomials.sampling import (
    KinematicsSampler,
    MuscleDataset,
    SamplingConfig,
)
from ocp.polynomials.sets import PolynomialSet

_LOG = logging.getLogger(__name__)

#: the test-posture errors ``fit_dataset`` records in ``info`` (as ``<key>_test``)
TEST_ERRORS = ("rmse_length", "rmse_moment_arm", "rmse_moment_arm_worst_dof", "max_abs_length")

# The default sampling of experiments/polynomials.yaml (50,587 fitting postures on MyoHand).
DEFAULT_SAMPLING = SamplingConfig(
    grid_points=9, min_grid_points=5, max_grid_size=5000, n_samples=2048, n_test_samples=1024
)


def polynomial_cache_dir() -> Path:
    """The ``polynomial_sets`` folder of the cache root (``ocp.native.cache``)."""
    return cache_root("polynomial_sets")


def _key(model: MusculoskeletalModel, mode: str, sampling: SamplingConfig, powers: tuple) -> str:
    inputs = [model.cache_key, mode, dataclasses.asdict(sampling), list(powers)]
    return cache_key(inputs, code=(__name__,))


def fit_dataset(
    dataset: MuscleDataset, mode: str, max_power_length: int = 5, max_power_moment_arm: int = 4
) -> MusclePolynomial:
    """``fit_muscle`` on one sampled muscle dataset (its fitting postures).

    The errors on the dataset's test postures go into the polynomial's ``info``
    (``TEST_ERRORS``, fractions as ``normalised_errors`` gives them, plus ``n_test``), so
    that a saved set carries them: ``ocp.opensim.export_paths`` exports a muscle only when
    they are within its tolerance.
    """
    poly = fit_muscle(
        dataset.q_fit,
        dataset.length_fit,
        dataset.moment_arms_fit,
        dataset.q_min,
        dataset.q_max,
        mode=mode,
        max_power_length=max_power_length,
        max_power_moment_arm=max_power_moment_arm,
        name=dataset.muscle,
        dof_names=dataset.dof_names,
    )
    if len(dataset.q_test):
        test = normalised_errors(
            poly, dataset.q_test, dataset.length_test, dataset.moment_arms_test
        )
        poly.info.update({f"{key}_test": test[key] for key in TEST_ERRORS})
        poly.info["n_test"] = len(dataset.q_test)
    return poly


def cached_polynomial_set(
    model: MusculoskeletalModel,
    mode: str = "exact",
    sampling: SamplingConfig = DEFAULT_SAMPLING,
    max_power_length: int = 5,
    max_power_moment_arm: int = 4,
    cache_dir: Path | None = None,
) -> PolynomialSet:
    """The model's polynomial set in ``mode`` ("exact" keeps M = dL/dq term by term)."""
    if mode not in MODES:
        raise ValueError(f"mode: unknown polynomial mode {mode!r}; allowed: {', '.join(MODES)}")
    folder = Path(cache_dir) if cache_dir is not None else polynomial_cache_dir()
    powers = (max_power_length, max_power_moment_arm)
    path = folder / f"{Path(model.name).stem}_{mode}_{_key(model, mode, sampling, powers)}.json"
    if path.is_file():
        try:
            pset = PolynomialSet.from_json(path.read_text())
            _LOG.debug("cache: reused %s", path)
            return pset
        except (ValueError, KeyError, TypeError):
            _LOG.warning("cache: %s is corrupt; refitting it", path)
            path.unlink(missing_ok=True)  # corrupt: refit below
    _LOG.info("fitting the %s polynomial set of %s once (cached in %s)", mode, model.name, folder)
    exact = ExactKinematics(model)
    sampler = KinematicsSampler(model, exact.evaluate, sampling, cache_dir=cache_root("datasets"))
    fits = [
        fit_dataset(ds, mode, max_power_length, max_power_moment_arm) for ds in sampler.datasets()
    ]
    pset = PolynomialSet.from_muscles(
        fits, model.dof_names, model.dof_range[:, 0], model.dof_range[:, 1]
    )
    folder.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(pset.to_json())
    os.replace(tmp, path)
    return pset
