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

``whole_model``: a model's muscles sampled, fitted and assembled in one call
    ``fit_model``, ``sample_muscles``, ``fit_muscles``, ``polynomial_set``

``evaluation``: accuracy against exact kinematics, spline baseline, the seed's targets
    ``accuracy_row``, ``main_branch_accuracy``, ``spline_baseline_row``

``benchmark``: evaluation time of MuJoCo, exact kinematics and polynomial evaluators
    ``benchmark_evaluators``, ``timing_row``, ``time_single``, ``time_batch``,
    ``time_inside_c``

``structure`` also: ``functional_group``, ``structure_tables`` (the tables of Figs. 2-5
to 2-7)
"""

from ocp.polynomials.benchmark import (
    benchmark_evaluators,
    time_batch,
    time_inside_c,
    time_single,
    timing_row,
)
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
from ocp.polynomials.evaluation import (
    accuracy_row,
    main_branch_accuracy,
    spline_baseline_row,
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
    functional_group,
    kinematic_invariant,
    pair_test,
    similarity_index,
    structure_tables,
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
from ocp.polynomials.whole_model import fit_model, fit_muscles, polynomial_set, sample_muscles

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
    "accuracy_row",
    "aicc",
    "aicc_vector",
    "analyse_structures",
    "benchmark_evaluators",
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
    "fit_model",
    "fit_muscle",
    "fit_muscles",
    "fractional_complexity",
    "functional_group",
    "grid_postures",
    "horner",
    "integral_structure",
    "kinematic_invariant",
    "main_branch_accuracy",
    "monomials",
    "normalise_postures",
    "normalised_errors",
    "pair_test",
    "path_jumps",
    "polynomial_cache_dir",
    "polynomial_set",
    "power_signature",
    "power_signatures",
    "random_postures",
    "sample_muscles",
    "similarity_index",
    "smooth_branches",
    "spanned_dofs",
    "spline_baseline_row",
    "structure_tables",
    "term_name",
    "time_batch",
    "time_inside_c",
    "time_single",
    "timing_row",
]
