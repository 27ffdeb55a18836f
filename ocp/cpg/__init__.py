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
from ocp.cpg.reference import (
    expm_decimal,
    reference_first_cycle,
)

__all__ = [
    "BatchPeriodicCycle",
    "BatchStepCycle",
    "CPGParams",
    "CPGState",
    "Event",
    "EventEquation",
    "LimbCycle",
    "LimbPhases",
    "PeriodicCycle",
    "Simulation",
    "StepCycle",
    "UncoupledCPGParams",
    "default_initial_state",
    "event_equation",
    "event_time_brent",
    "event_time_maclaurin",
    "event_time_newton",
    "event_times_batch",
    "expm2",
    "expm_decimal",
    "goslow_cycle",
    "goslow_speed",
    "halbertsma_stance",
    "halbertsma_swing",
    "heading_change",
    "is_singular",
    "linear_r_squared",
    "maclaurin_coefficients",
    "params_matrix",
    "periodic_cycle",
    "periodic_cycle_batch",
    "propagate2",
    "r_squared",
    "reference_first_cycle",
    "simulate",
    "speed_ratio",
    "step_cycle",
    "step_cycle_batch",
    "system_matrices",
    "system_matrices_batch",
    "turn_radius",
]
