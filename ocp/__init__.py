"""Physics and optimal-control building blocks of inverse motor control, on any muscle model.

The bottom layer (it imports nothing above it): model loading (any myo-sim model, an MJCF
path or an OpenSim ``.osim`` file; MyoHand is the default), exact muscle kinematics, the
muscle table, Hill-type muscle physics and excitation-contraction coupling (ECC), desired
movements, inverse and forward dynamics, derived measures. The equations are in
docs/spec.md with the dissertation's equation numbers. Subpackages by wing:
``ocp.polynomials`` (muscle-kinematics polynomials), ``ocp.cpg`` (the Brown-type CPG),
``ocp.emg`` (EMG processing, synthetic subject), ``ocp.native`` (cache root, C
toolchain, fingerprints).

``model``: MuJoCo models with their DOF and muscle names and DOF roles
    ``ModelError``, ``MusculoskeletalModel``, ``JointCoupling``, ``dof_table``,
    ``derive_dof_table``,
    ``load_model``, ``myo_sim_model_names``

``kinematics``: muscle lengths and moment arms dL/dq from MuJoCo
    ``KinematicsProvider``, ``ExactKinematics``

``kinematics_source``: choose the kinematics: exact or polynomial
    ``kinematics_provider``

``parameters``: the muscle table (Fmax, lengths, passive force) and K* (Table 3-2)
    ``MuscleParameters``, ``derive_muscle_table``, ``k_star``, ``k_star_table``,
    ``k_star_rule_sums``, ``calibrate_k_star_rule``, ``uniform_k_star``, ``load_muscle_parameters``,
    ``muscle_table_path``

``muscle``: Hill model (FL, FV, Fpass, eq. 3-2 to 3-5) and ECC (eq. 3-1, inverse eq.
    3-8)
    ``normalized_length``, ``force_length``, ``force_velocity``, ``force_passive``,
    ``muscle_force``, ``generalized_force``, ``activation_rate``,
    ``excitation_from_activation``, ``clip_excitation``, ``integrate_activation``,
    ``integrate_frame``, ``excitation_for_step``

``movements`` (a package): desired movements
    ``movements.library``: the movement library (seed Table 3-1) as desired trajectories
    ``Trajectory``, ``build_movement``, ``library_movements``, ``library_rate_hz``,
    ``movement_keys``, ``movement_names``, ``minimum_jerk``;
    ``movements.joint_angles``: recorded joint angles (OpenSim .mot/.sto, CSV) as desired
    trajectories, derivatives from a smoothing spline with a cut-off in Hz
    ``JointAngleError``, ``JointAngleFile``, ``JointAngleWarning``, ``JointAngles``,
    ``movement_from_file``, ``read_joint_angles``, ``smooth_derivatives``,
    ``smoothing_lambda``, ``write_joint_angles``;
    ``movements.entries``: ``movements:`` entries (library names and joint-angle files)
    ``build_movements``, ``file_controlled_dofs``, ``movement_entry_keys``,
    ``parse_movement_entry``;
    ``movements.storage_files``: OpenSim Storage files (``read_storage``, ``write_storage``)

``dynamics``: inverse dynamics and the muscle-driven forward simulation
    ``inverse_dynamics``, ``mass_matrix``, ``hold_uncontrolled``, ``lock_held``,
    ``SimulationResult``,
    ``MuscleDrivenSimulator``, ``RealTimeSimulator``

``measures``: coactivation (eq. 3-11) and deviation in % of ROM
    ``coactivation``, ``deviation_pct_rom``

``input_files``: the user's input files, read with one-line errors naming field and file
    ``InputFileError``, ``read_text_file``, ``read_csv_file``, ``float_columns``

``path_discontinuities``: jumps, moment-arm steps and wrap switching of one muscle's path,
    found by line scans through its DOFs (any model, through a ``PathProbe``)
    ``ScanSettings``, ``PathProbe``, ``PathStates``, ``Discontinuity``, ``scan_plan``,
    ``find_discontinuities``, ``discontinuity_table``;
``path_check``: a model's discontinuities as tables (``PathCheck``); ``tendon_paths``:
    a MuJoCo model's wrapping tendons checked (``check_tendon_paths``; OpenSim models:
    ``ocp.opensim.check_paths``, ``ocp.opensim.repair_paths``)
"""

from ocp.dynamics import (
    MuscleDrivenSimulator,
    RealTimeSimulator,
    SimulationResult,
    hold_uncontrolled,
    inverse_dynamics,
    lock_held,
    mass_matrix,
)
from ocp.input_files import (
    InputFileError,
    float_columns,
    read_csv_file,
    read_text_file,
)
from ocp.kinematics import (
    ExactKinematics,
    KinematicsProvider,
)
from ocp.kinematics_source import (
    kinematics_provider,
)
from ocp.measures import (
    coactivation,
    deviation_pct_rom,
)
from ocp.model import (
    JointCoupling,
    ModelError,
    MusculoskeletalModel,
    derive_dof_table,
    dof_table,
    load_model,
    myo_sim_model_names,
)
from ocp.movements import (
    JointAngleError,
    JointAngleFile,
    JointAngles,
    JointAngleWarning,
    Trajectory,
    build_movement,
    build_movements,
    file_controlled_dofs,
    library_movements,
    library_rate_hz,
    minimum_jerk,
    movement_entry_keys,
    movement_from_file,
    movement_keys,
    movement_names,
    parse_movement_entry,
    read_joint_angles,
    smooth_derivatives,
    smoothing_lambda,
    write_joint_angles,
)
from ocp.muscle import (
    activation_rate,
    clip_excitation,
    excitation_for_step,
    excitation_from_activation,
    force_length,
    force_passive,
    force_velocity,
    generalized_force,
    integrate_activation,
    integrate_frame,
    muscle_force,
    normalized_length,
)
from ocp.parameters import (
    MuscleParameters,
    calibrate_k_star_rule,
    derive_muscle_table,
    k_star,
    k_star_rule_sums,
    k_star_table,
    load_muscle_parameters,
    muscle_table_path,
    uniform_k_star,
)
from ocp.path_check import PathCheck
from ocp.path_discontinuities import (
    Discontinuity,
    PathProbe,
    PathStates,
    ScanSettings,
    discontinuity_table,
    find_discontinuities,
    scan_plan,
)
from ocp.tendon_paths import check_tendon_paths

__all__ = [
    "Discontinuity",
    "ExactKinematics",
    "InputFileError",
    "JointCoupling",
    "JointAngleError",
    "JointAngleFile",
    "JointAngleWarning",
    "JointAngles",
    "KinematicsProvider",
    "ModelError",
    "MuscleDrivenSimulator",
    "MuscleParameters",
    "MusculoskeletalModel",
    "PathCheck",
    "PathProbe",
    "PathStates",
    "RealTimeSimulator",
    "ScanSettings",
    "SimulationResult",
    "Trajectory",
    "activation_rate",
    "build_movement",
    "build_movements",
    "check_tendon_paths",
    "clip_excitation",
    "coactivation",
    "derive_dof_table",
    "derive_muscle_table",
    "deviation_pct_rom",
    "discontinuity_table",
    "dof_table",
    "excitation_for_step",
    "excitation_from_activation",
    "float_columns",
    "file_controlled_dofs",
    "find_discontinuities",
    "force_length",
    "force_passive",
    "force_velocity",
    "generalized_force",
    "hold_uncontrolled",
    "integrate_activation",
    "integrate_frame",
    "inverse_dynamics",
    "calibrate_k_star_rule",
    "k_star",
    "k_star_rule_sums",
    "k_star_table",
    "uniform_k_star",
    "kinematics_provider",
    "library_movements",
    "library_rate_hz",
    "load_model",
    "lock_held",
    "load_muscle_parameters",
    "mass_matrix",
    "minimum_jerk",
    "movement_entry_keys",
    "movement_from_file",
    "movement_keys",
    "movement_names",
    "muscle_force",
    "muscle_table_path",
    "myo_sim_model_names",
    "normalized_length",
    "read_csv_file",
    "read_text_file",
    "parse_movement_entry",
    "read_joint_angles",
    "scan_plan",
    "smooth_derivatives",
    "smoothing_lambda",
    "write_joint_angles",
]
