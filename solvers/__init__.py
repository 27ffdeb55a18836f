"""Backends: how to solve the declared problems, each returning one ``SolveResult``.

The solver layer (it imports ``ocp`` and ``problems``): CVXPY QPs (Clarabel, OSQP) and
the fast batch / native path for static CMEs, IPOPT and fatrop for NLPs and transcribed
OCPs, the seed's sequential method and the trajectory optimisation for movements, with
the forward check in MuJoCo, and the EMG regression and the SciPy route of the CPG fit.
A whole movement: ``solve_movement(problem, method="sequential" | "ocp")`` then
``forward_check(problem, solution)``.

``result``: the one result type and the error of a failed solve
    ``SolveResult``, ``SolveError``, ``NoSolution``, ``finite_failure``

``qp``: a declared static CME problem by CVXPY, refined to the declared cost's optimum
    ``solve_qp``, ``check_qp_solver``, ``check_qp_options``, ``default_options``

``batch_qp``: many static CME problems at once (the fast path)
    ``BatchSolution``, ``reference_options``, ``check_batch_solver``,
    ``level_problems``, ``problem_sources``, ``refine_box_lsq``,
    ``solve_box_lsq_batch``, ``solve_static_levels``

``static_reference``: every static-CME solver on the same problems vs the reference
    ``reference_check``, ``solver_comparison``, ``meets_criteria``

``box_lsq_native``: the compiled active-set box least squares
    ``NativeResult``, ``load_native``, ``solve_levels``, ``solve_native``

``kkt_certificate``: a high-precision KKT certificate of a box least squares optimum
    ``Certificate``, ``available``, ``certify``

``nlp``: a NonlinearProgram by IPOPT or fatrop
    ``solve_nlp``

``multistart``: several starts of one NLP
    ``multistart_nlp``, ``best``

``transcription``: an OptimalControlProblem transcribed into a NonlinearProgram
    ``Transcription``, ``transcribe``, ``split_solution``

``stall_watch``: stop an IPOPT solve whose objective has settled
    ``StallWatch``

``reachable``: the reachable-activation NLP of the dynamic CMEs by IPOPT (its stage,
    cost and dynamics declared once in ``problems.reachable_stage``)
    ``transcribe_reachable``, ``solve_reachable``

``reachable_sqp``: the same declaration by a Gauss-Newton SQP on HPIPM (OCP form)
    ``solve_reachable_sqp``, ``transcribe_reachable_ocp``, ``objective_scale``

``ocp_comparison``: the OCP of one movement by several solvers side by side
    ``compare_ocp_solvers``

``sequential``: the seed's sequential method (per-frame QP, inverse ECC eq. 3-8)
    ``solve_sequential``, ``sequential_backend``

``dynamic``: the dynamic CMEs by trajectory optimisation
    ``solve_dynamic``

``movement_solution``: a movement's CMEs by muscle name, whichever method made them
    ``MovementSolution``, ``measure``

``movement``: one movement: solve by either method, check forward
    ``SequentialOptions``, ``OCPOptions``, ``solve_movement``, ``check_solves``,
    ``ForwardCheck``, ``forward_check``

``forward_spread``: how sensitive the open-loop forward check is to the excitations
    ``forward_spread``

``emg_regression``: the EMG decoder's regression (seed eq. 3-12)
    ``RegressionSettings``, ``solve_regression``, ``fit_decoder``, ``regression_variants``

``emg_sweep``: the decoder against subject parameters, and where its deviation comes from
    ``DecodingSetup``, ``subject_point``, ``subject_sweep``, ``decoder_floor``

``cpg_scipy``: the seed's SciPy route of the CPG fit
    ``ScipyRouteOptions``, ``brute_force``, ``basin_hopping``, ``scipy_route``

``cpg_fit``: both routes of the CPG fit, every optimum validated by simulation
    ``FitRoute``, ``fit_by_nlp``, ``fit_by_scipy``, ``nlp_starts``, ``best_rows``,
    ``best_params``, ``best_gait``
"""

from solvers.batch_qp import (
    BatchSolution,
    check_batch_solver,
    level_problems,
    problem_sources,
    reference_options,
    refine_box_lsq,
    solve_box_lsq_batch,
    solve_static_levels,
)
from solvers.box_lsq_native import (
    NativeResult,
    load_native,
    solve_levels,
    solve_native,
)
from solvers.cpg_fit import (
    FitRoute,
    best_gait,
    best_params,
    best_rows,
    fit_by_nlp,
    fit_by_scipy,
    nlp_starts,
)
from solvers.cpg_scipy import (
    ScipyRouteOptions,
    basin_hopping,
    brute_force,
    scipy_route,
)
from solvers.dynamic import (
    solve_dynamic,
)
from solvers.emg_regression import (
    RegressionSettings,
    fit_decoder,
    regression_variants,
    solve_regression,
)
from solvers.emg_sweep import (
    DecodingSetup,
    decoder_floor,
    subject_point,
    subject_sweep,
)
from solvers.forward_spread import (
    forward_spread,
)
from solvers.kkt_certificate import (
    Certificate,
    available,
    certify,
)
from solvers.movement import (
    ForwardCheck,
    OCPOptions,
    SequentialOptions,
    check_solves,
    forward_check,
    solve_movement,
)
from solvers.movement_solution import (
    MovementSolution,
    measure,
)
from solvers.multistart import (
    best,
    multistart_nlp,
)
from solvers.nlp import (
    solve_nlp,
)
from solvers.ocp_comparison import compare_ocp_solvers
from solvers.qp import (
    check_qp_options,
    check_qp_solver,
    default_options,
    solve_qp,
)
from solvers.reachable import (
    solve_reachable,
    transcribe_reachable,
)
from solvers.reachable_sqp import (
    objective_scale,
    solve_reachable_sqp,
    transcribe_reachable_ocp,
)
from solvers.result import (
    NoSolution,
    SolveError,
    SolveResult,
    finite_failure,
)
from solvers.sequential import (
    sequential_backend,
    solve_sequential,
)
from solvers.stall_watch import (
    StallWatch,
)
from solvers.static_reference import (
    meets_criteria,
    reference_check,
    solver_comparison,
)
from solvers.transcription import (
    Transcription,
    split_solution,
    transcribe,
)

__all__ = [
    "compare_ocp_solvers",
    "objective_scale",
    "solve_reachable_sqp",
    "transcribe_reachable_ocp",
    "BatchSolution",
    "Certificate",
    "DecodingSetup",
    "FitRoute",
    "ForwardCheck",
    "MovementSolution",
    "NativeResult",
    "OCPOptions",
    "RegressionSettings",
    "ScipyRouteOptions",
    "SequentialOptions",
    "NoSolution",
    "SolveError",
    "SolveResult",
    "StallWatch",
    "Transcription",
    "available",
    "basin_hopping",
    "best",
    "best_gait",
    "best_params",
    "best_rows",
    "brute_force",
    "certify",
    "check_batch_solver",
    "check_qp_options",
    "check_qp_solver",
    "check_solves",
    "decoder_floor",
    "default_options",
    "fit_by_nlp",
    "fit_by_scipy",
    "finite_failure",
    "fit_decoder",
    "forward_check",
    "forward_spread",
    "level_problems",
    "load_native",
    "measure",
    "meets_criteria",
    "multistart_nlp",
    "nlp_starts",
    "problem_sources",
    "reference_check",
    "reference_options",
    "refine_box_lsq",
    "regression_variants",
    "scipy_route",
    "solve_box_lsq_batch",
    "solve_dynamic",
    "solve_levels",
    "solve_movement",
    "solve_native",
    "solve_nlp",
    "solve_qp",
    "solve_reachable",
    "solve_regression",
    "solve_sequential",
    "sequential_backend",
    "solve_static_levels",
    "solver_comparison",
    "split_solution",
    "subject_point",
    "subject_sweep",
    "transcribe",
    "transcribe_reachable",
]
