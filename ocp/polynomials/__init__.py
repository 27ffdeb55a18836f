"""Muscle-kinematics polynomials (seed chapter 2): sampling, AICc term selection, whole-model
sets, structure analysis, C code.

A muscle's length L(q) over the DOFs it spans is fitted as a polynomial whose terms are
chosen by forward selection on AICc (eq. 2-6); its moment arms are the exact derivatives
dL/dq of that polynomial. A set holds one polynomial per muscle and evaluates like
``ocp.kinematics.ExactKinematics``.

``sampling``: postures and exact lengths / moment arms to fit on
    ``SamplingConfig``, ``MuscleDataset``, ``KinematicsSampler``, ``Branches``,
    ``grid_postures``, ``random_postures``, ``choose_design``, ``detect_outliers``,
    ``path_jumps``, ``smooth_branches``, ``spanned_dofs``

``terms``: monomials, their derivatives and design matrices
    ``monomials``, ``term_name``, ``design_matrix``, ``derivative_matrix``,
    ``derivative_structure``, ``integral_structure``, ``power_signature``,
    ``power_signatures``

``selection``: AICc (eq. 2-6) and forward term selection
    ``aicc``, ``aicc_vector``, ``ForwardSelector``

``fit``: one muscle's polynomial and its errors
    ``MusclePolynomial``, ``fit_muscle``, ``normalise_postures``, ``normalised_errors``

``sets``: one polynomial per muscle of a model
    ``PolynomialSet``

``structure``: structure analysis of the fitted polynomials (seed Tables 2-2, 2-3)
    ``StructureAnalysis``, ``PairTest``, ``analyse_structures``, ``pair_test``,
    ``similarity_index``, ``kinematic_invariant``, ``fractional_complexity``

``cache``: fitted sets cached per model and code fingerprint
    ``cached_polynomial_set``, ``fit_dataset``, ``polynomial_cache_dir``

``codegen``: Horner-form C code of a set, compiled for about 1 us per posture
    ``CompiledPolynomialSet``, ``c_source``, ``compile_set``, ``fast_evaluator``,
    ``horner``
"""

from ocp.polynomials.cache import (
    cached_polynomial_set,
    fit_dataset,
    polynomial_cache_dir,
)
from ocp.polynomials.codegen import (
    CompiledPolynomialSet,
    c_source,
    compile_set,
    fast_evaluator,
    horner,
)
from ocp.polynomials.fit import (
    MusclePolynomial,
    fit_muscle,
    normalise_postures,
    normalised_errors,
)
from ocp.polynomials.sampling import (
    Branches,
    KinematicsSampler,
    MuscleDataset,
    SamplingConfig,
    choose_design,
    detect_outliers,
    grid_postures,
    path_jumps,
    random_postures,
    smooth_branches,
    spanned_dofs,
)
from ocp.polynomials.selection import (
    ForwardSelector,
    aicc,
    aicc_vector,
)
from ocp.polynomials.sets import (
    PolynomialSet,
)
from ocp.polynomials.structure import (
    PairTest,
    StructureAnalysis,
    analyse_structures,
    fractional_complexity,
    kinematic_invariant,
    pair_test,
    similarity_index,
)
from ocp.polynomials.terms import (
    derivative_matrix,
    derivative_structure,
    design_matrix,
    integral_structure,
    monomials,
    power_signature,
    power_signatures,
    term_name,
)

__all__ = [
    "Branches",
    "CompiledPolynomialSet",
    "ForwardSelector",
    "KinematicsSampler",
    "MuscleDataset",
    "MusclePolynomial",
    "PairTest",
    "PolynomialSet",
    "SamplingConfig",
    "StructureAnalysis",
    "aicc",
    "aicc_vector",
    "analyse_structures",
    "c_source",
    "cached_polynomial_set",
    "choose_design",
    "compile_set",
    "derivative_matrix",
    "derivative_structure",
    "design_matrix",
    "detect_outliers",
    "fast_evaluator",
    "fit_dataset",
    "fit_muscle",
    "fractional_complexity",
    "grid_postures",
    "horner",
    "integral_structure",
    "kinematic_invariant",
    "monomials",
    "normalise_postures",
    "normalised_errors",
    "pair_test",
    "path_jumps",
    "polynomial_cache_dir",
    "power_signature",
    "power_signatures",
    "random_postures",
    "similarity_index",
    "smooth_branches",
    "spanned_dofs",
    "term_name",
]
