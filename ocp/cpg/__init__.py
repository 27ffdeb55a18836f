"""The bilateral Brown-type CPG (seed chapter 4): closed-form solution, batch evaluation,
phenomenology, references.

Each half-centre is a linear system x' = A x + b u between switching events (eq. 4-1 to
4-3), solved in closed form by the matrix exponential; a step cycle is the sequence of
events of the four limbs.

``oscillator``: parameters, closed-form propagation, event times, step and periodic
    cycles
    ``CPGParams``, ``UncoupledCPGParams``, ``CPGState``, ``Event``, ``EventEquation``,
    ``Simulation``, ``LimbCycle``, ``StepCycle``, ``PeriodicCycle``,
    ``system_matrices``, ``default_initial_state``, ``expm2``, ``is_singular``,
    ``propagate2``, ``event_equation``, ``event_time_brent``, ``event_time_newton``,
    ``event_time_maclaurin``, ``maclaurin_coefficients``, ``simulate``, ``step_cycle``,
    ``periodic_cycle``

``batch``: the same over many parameter sets at once (vectorised)
    ``params_matrix``, ``system_matrices_batch``, ``event_times_batch``, ``LimbPhases``,
    ``BatchStepCycle``, ``step_cycle_batch``, ``BatchPeriodicCycle``,
    ``periodic_cycle_batch``

``phenomenology``: Halbertsma's and Goslow's relations and the gait measures
    ``halbertsma_swing``, ``halbertsma_stance``, ``goslow_speed``, ``goslow_cycle``,
    ``r_squared``, ``linear_r_squared``, ``speed_ratio``, ``turn_radius``,
    ``heading_change``

``reference``: high-precision references for the closed form
    ``expm_decimal``, ``reference_first_cycle``

``cost``: the fitting cost Jc of eq. 4-4 from the event simulator
    ``CostWeights``, ``CostParts``, ``Gait``, ``cost_jc``,
    ``cost_from_gait``, ``cost_arrays``, ``simulate_gait``, ``params_from_fit_vector``,
    ``fit_bounds``

``gait``: gait sweeps against Halbertsma and Goslow, the speed relation V(u)
    ``GaitStatistics``, ``gait_sweep``, ``gait_statistics``, ``first_cycle_phases``,
    ``input_for_cycle``, ``stance_speed``, ``table1_tables``

``precision``: precision against CPU time of the event-time solvers (Fig. 4-3)
    ``PrecisionStudy``, ``precision_study``, ``speedups``, ``solver_variants``, ``timed``

``sensitivity``: throughput, sensitivity of Jc, asymmetry and steering (Fig. 4-6, 4-7)
    ``throughput_study``, ``sensitivity_study``, ``jc_histogram``,
    ``asymmetry_factors``, ``asymmetry_study``, ``asymmetry_summary``
"""

from ocp.cpg.batch import (
    BatchPeriodicCycle,
    BatchStepCycle,
    LimbPhases,
    event_times_batch,
    params_matrix,
    periodic_cycle_batch,
    step_cycle_batch,
    system_matrices_batch,
)
from ocp.cpg.cost import (
    CostParts,
    CostWeights,
    Gait,
    cost_arrays,
    cost_from_gait,
    cost_jc,
    fit_bounds,
    params_from_fit_vector,
    simulate_gait,
)
from ocp.cpg.gait import (
    GaitStatistics,
    first_cycle_phases,
    gait_statistics,
    gait_sweep,
    input_for_cycle,
    stance_speed,
    table1_tables,
)
from ocp.cpg.oscillator import (
    CPGParams,
    CPGState,
    Event,
    EventEquation,
    LimbCycle,
    PeriodicCycle,
    Simulation,
    StepCycle,
    UncoupledCPGParams,
    default_initial_state,
    event_equation,
    event_time_brent,
    event_time_maclaurin,
    event_time_newton,
    expm2,
    is_singular,
    maclaurin_coefficients,
    periodic_cycle,
    propagate2,
    simulate,
    step_cycle,
    system_matrices,
)
from ocp.cpg.phenomenology import (
    goslow_cycle,
    goslow_speed,
    halbertsma_stance,
    halbertsma_swing,
    heading_change,
    linear_r_squared,
    r_squared,
    speed_ratio,
    turn_radius,
)
from ocp.cpg.precision import PrecisionStudy, precision_study, solver_variants, speedups, timed
from ocp.cpg.reference import (
    expm_decimal,
    reference_first_cycle,
)
from ocp.cpg.sensitivity import (
    asymmetry_factors,
    asymmetry_study,
    asymmetry_summary,
    jc_histogram,
    sensitivity_study,
    throughput_study,
)

__all__ = [
    "BatchPeriodicCycle",
    "BatchStepCycle",
    "CPGParams",
    "CPGState",
    "CostParts",
    "CostWeights",
    "Event",
    "EventEquation",
    "Gait",
    "GaitStatistics",
    "LimbCycle",
    "LimbPhases",
    "PeriodicCycle",
    "PrecisionStudy",
    "Simulation",
    "StepCycle",
    "UncoupledCPGParams",
    "asymmetry_factors",
    "asymmetry_study",
    "asymmetry_summary",
    "cost_arrays",
    "cost_from_gait",
    "cost_jc",
    "default_initial_state",
    "event_equation",
    "event_time_brent",
    "event_time_maclaurin",
    "event_time_newton",
    "event_times_batch",
    "expm2",
    "expm_decimal",
    "first_cycle_phases",
    "fit_bounds",
    "gait_statistics",
    "gait_sweep",
    "goslow_cycle",
    "goslow_speed",
    "halbertsma_stance",
    "halbertsma_swing",
    "heading_change",
    "input_for_cycle",
    "is_singular",
    "jc_histogram",
    "linear_r_squared",
    "maclaurin_coefficients",
    "params_from_fit_vector",
    "params_matrix",
    "periodic_cycle",
    "periodic_cycle_batch",
    "precision_study",
    "propagate2",
    "r_squared",
    "reference_first_cycle",
    "sensitivity_study",
    "simulate",
    "simulate_gait",
    "solver_variants",
    "speed_ratio",
    "speedups",
    "stance_speed",
    "step_cycle",
    "step_cycle_batch",
    "system_matrices",
    "system_matrices_batch",
    "table1_tables",
    "throughput_study",
    "timed",
    "turn_radius",
]
