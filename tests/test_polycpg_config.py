"""Bad numbers in the polynomials, cpg_fit and cpg_analysis configs: one-line errors that
name the field, before anything runs; and the library guards behind them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from experiments.core.config import ConfigError, validate
from experiments.kinds.cpg_analysis import run as cpg_analysis
from experiments.kinds.cpg_fit import run as cpg_fit
from experiments.kinds.polynomials import run as polynomials

CASES = [
    (cpg_analysis, {"asym_span": 5}, "asym_span"),
    (cpg_analysis, {"asym_span": 0}, "asym_span"),
    (cpg_analysis, {"hip_width": math.inf}, "hip_width"),
    (cpg_analysis, {"hip_width": math.nan}, "hip_width"),
    (cpg_analysis, {"throughput_sets": 10**13}, "throughput_sets"),
    (cpg_analysis, {"sensitivity_sets": 10**9}, "sensitivity_sets"),
    (cpg_analysis, {"sensitivity_periodic_sets": -1}, "sensitivity_periodic_sets"),
    (cpg_analysis, {"precision_cycle": 10.0}, "precision_cycle"),
    (cpg_analysis, {"velocity_inputs": 2}, "velocity_inputs"),
    (cpg_analysis, {"asym_grid": 0}, "asym_grid"),
    (cpg_fit, {"nlp_starts": 0}, "nlp_starts"),
    (cpg_fit, {"nlp_max_multiplier": 0}, "nlp_max_multiplier"),
    (cpg_fit, {"nlp_max_multiplier": math.inf}, "nlp_max_multiplier"),
    (cpg_fit, {"nlp_max_iter": 10**9}, "nlp_max_iter"),
    (cpg_fit, {"scipy": {"n_brute": 0}}, "scipy.n_brute"),
    (cpg_fit, {"scipy": {"niter": -1}}, "scipy.niter"),
    (cpg_fit, {"phase_inputs": 10**7}, "phase_inputs"),
    (polynomials, {"benchmark_postures": 0}, "benchmark_postures"),
    (polynomials, {"benchmark_repeats": 10**6}, "benchmark_repeats"),
    (polynomials, {"muscles": []}, "muscles"),
    (polynomials, {"sampling": {"n_samples": 1}}, "sampling.n_samples"),
    (polynomials, {"sampling": {"grid_points": 10**4}}, "sampling.grid_points"),
    (polynomials, {"sampling": {"outlier_z": math.inf}}, "sampling.outlier_z"),
    (polynomials, {"sampling": {"outlier_abs": -0.1}}, "sampling.outlier_abs"),
    (polynomials, {"max_power_length": 9}, "max_power_length"),
]


@pytest.mark.parametrize(("module", "fields", "field"), CASES)
def test_bad_numbers_give_one_line_naming_the_field(module, fields, field):
    kind = module.__name__.split(".")[2]  # experiments.kinds.<kind>.run
    with pytest.raises(ConfigError) as err:
        validate(module.Config, {"name": "x", "kind": kind, **fields}, "x.yaml")
    message = str(err.value)
    assert f"field '{field}'" in message and "\n" not in message


@pytest.mark.parametrize("module", [cpg_analysis, cpg_fit, polynomials])
def test_defaults_stay_valid(module):
    kind = module.__name__.split(".")[2]  # experiments.kinds.<kind>.run
    assert validate(module.Config, {"name": "x", "kind": kind}, "x.yaml").kind == kind


def test_nlp_multiplier_bound_may_be_switched_off():
    cfg = validate(cpg_fit.Config, {"name": "x", "kind": "cpg_fit", "nlp_max_multiplier": None}, "")
    assert cfg.nlp_max_multiplier is None


def test_asymmetry_library_guards():
    from ocp.cpg.oscillator import CPGParams
    from ocp.cpg.sensitivity import asymmetry_factors, asymmetry_study

    with pytest.raises(ValueError, match="span"):
        asymmetry_factors(1.5, 3)
    with pytest.raises(ValueError, match="hip_width"):
        asymmetry_study(CPGParams.from_seed_table(), np.array([1.0]), math.inf)
    factors = asymmetry_factors(0.5, 3)
    assert factors.min() > 0 and 1.0 in factors


@pytest.mark.parametrize("text", ["[1, 2]", '{"muscles": [1]}', "not json", "{}"])
def test_polynomial_set_json_that_is_not_a_set_is_a_value_error(text):
    from ocp.polynomials.sets import PolynomialSet

    with pytest.raises(ValueError, match="^json: ") as err:
        PolynomialSet.from_json(text)
    assert "\n" not in str(err.value)
