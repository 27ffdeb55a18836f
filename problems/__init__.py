"""Declarative inverse problems: what to solve, without solving it.

The middle layer (it imports only ``ocp``): static CMEs as a DPP-parametrized CVXPY
problem, movement CMEs declared once for either method, the trajectory optimisation and
the reachable-activation NLP of the dynamic CMEs, the generic NLP and OCP declarations,
the EMG decoder and the CPG fit. Solve them with ``solvers``. The static CME problem is
the bounded least squares min ||W (M a - b)||^2, 0 <= a <= 1, over torque rows (A a =
T1), metabolic rows (diag(Fmax) a = 0) and stiffness rows (eq. 3-9, 3-10), each block
normalised and weighted.

``static_cme``: the static CME cost declared once (eq. 3-7, 3-10), its rows and the
    CVXPY problem built from it
    ``CMEWeights``, ``StaticCMECost``, ``StaticRows``, ``StaticCMEProblem``,
    ``torque_rows``, ``static_rows``, ``central_difference_rows``, ``max_static_torque``

``static_stiffness``: exact stiffness rows (eq. 3-10) for many postures at once
    ``PolynomialDerivatives``, ``polynomial_derivatives``, ``exact_rows``,
    ``casadi_stiffness_function``, ``compare_stiffness_rows``

``static_dataset``: the static posture grid and its inverse dynamics
    ``PostureGrid``, ``parse_stiffness_level``, ``level_label``,
    ``static_inverse_dynamics``, ``chunk_bounds``

``movement_cme``: a movement's CMEs, declared once for the sequential method and the OCP
    ``MovementCMEProblem``, ``stiffness_label``

``dynamic_cme``: the dynamic CMEs as an OCP (smoothed ECC) or as the reachable-
    activation NLP
    ``dynamic_cme_ocp``, ``DriftModel``, ``ReachableCMEProblem``,
    ``reachable_cme_problem``

``reachable_stage``: one stage of the reachable-activation NLP (parameters, reachable
    interval, stage cost with the prior and drift terms, drift recursion, bounds, guess),
    declared once for every route that solves it, and the excitations it eliminated
    ``ReachableStage``, ``StageParameters``, ``StageVariable``, ``StageLayout``,
    ``torque_error``, ``drift_velocity``, ``drift_position``, ``recover_excitation``

``nlp``: a nonlinear program: x, f, g, bounds, x0, parameters
    ``NonlinearProgram``

``ocp``: an optimal-control problem: states, controls, dynamics, costs, bounds
    ``OptimalControlProblem``

``emg_decoder``: PCA of EMG and CMEs and the regression between them (eq. 3-12)
    ``PCABasis``, ``fit_pca``, ``EMGDecoder``, ``EMGDecoderProblem``

``cpg_fit``: the CPG fit as a CasADi NLP (its cost Jc of eq. 4-4 is ``ocp.cpg.cost``)
    ``CPGFitNLP``, ``Validation``, ``cpg_fit_nlp``, ``validate``
"""

from problems.cpg_fit import (
    CPGFitNLP,
    Validation,
    cpg_fit_nlp,
    validate,
)
from problems.dynamic_cme import (
    DriftModel,
    ReachableCMEProblem,
    dynamic_cme_ocp,
    reachable_cme_problem,
)
from problems.emg_decoder import (
    EMGDecoder,
    EMGDecoderProblem,
    PCABasis,
    fit_pca,
)
from problems.movement_cme import (
    MovementCMEProblem,
    stiffness_label,
)
from problems.nlp import (
    NonlinearProgram,
)
from problems.ocp import (
    OptimalControlProblem,
)
from problems.reachable_stage import (
    ReachableStage,
    StageLayout,
    StageParameters,
    StageVariable,
    drift_position,
    drift_velocity,
    recover_excitation,
    torque_error,
)
from problems.static_cme import (
    CMEWeights,
    StaticCMECost,
    StaticCMEProblem,
    StaticRows,
    central_difference_rows,
    max_static_torque,
    static_rows,
    torque_rows,
)
from problems.static_dataset import (
    PostureGrid,
    chunk_bounds,
    level_label,
    parse_stiffness_level,
    static_inverse_dynamics,
)
from problems.static_stiffness import (
    PolynomialDerivatives,
    casadi_stiffness_function,
    compare_stiffness_rows,
    exact_rows,
    polynomial_derivatives,
)

__all__ = [
    "CMEWeights",
    "CPGFitNLP",
    "DriftModel",
    "EMGDecoder",
    "EMGDecoderProblem",
    "MovementCMEProblem",
    "NonlinearProgram",
    "OptimalControlProblem",
    "PCABasis",
    "PolynomialDerivatives",
    "PostureGrid",
    "ReachableCMEProblem",
    "ReachableStage",
    "StageLayout",
    "StageParameters",
    "StageVariable",
    "StaticCMECost",
    "StaticCMEProblem",
    "StaticRows",
    "Validation",
    "casadi_stiffness_function",
    "central_difference_rows",
    "chunk_bounds",
    "compare_stiffness_rows",
    "cpg_fit_nlp",
    "drift_position",
    "drift_velocity",
    "dynamic_cme_ocp",
    "exact_rows",
    "fit_pca",
    "level_label",
    "max_static_torque",
    "parse_stiffness_level",
    "polynomial_derivatives",
    "reachable_cme_problem",
    "recover_excitation",
    "static_inverse_dynamics",
    "static_rows",
    "stiffness_label",
    "torque_error",
    "torque_rows",
    "validate",
]
