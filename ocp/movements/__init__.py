"""Desired movements: the movement library and recorded joint angles, any model.

- ``library``: the seed's Table 3-1 movements as minimum-jerk trajectories
  (``data/movements.yaml``, eq. 3-13), on any model whose DOFs the spec names;
- ``joint_angles``: recorded joint angles (OpenSim ``.mot``/``.sto``, CSV) as desired
  trajectories (docs/joint_angle_files.md);
- ``entries``: the ``movements:`` entries of a config (library names and joint-angle
  files) and the movements they build;
- ``storage_files``: OpenSim Storage files read and written.

Every public name of the four modules is exported here.
"""

from ocp.movements.entries import (
    MovementEntry,
    MovementEntryField,
    build_movements,
    file_controlled_dofs,
    movement_entry_keys,
    parse_movement_entry,
)
from ocp.movements.joint_angles import (
    DEFAULT_CUTOFF_HZ,
    JOINT_ANGLE_SUFFIXES,
    MIN_FRAMES,
    JointAngleError,
    JointAngleFile,
    JointAngles,
    JointAngleWarning,
    is_joint_angle_path,
    movement_from_file,
    read_joint_angles,
    smooth_derivatives,
    smoothing_lambda,
    write_joint_angles,
)
from ocp.movements.library import (
    MOVEMENTS_FILE,
    ROM_MARGIN,
    Trajectory,
    build_movement,
    library_movements,
    library_rate_hz,
    minimum_jerk,
    movement_keys,
    movement_names,
)
from ocp.movements.storage_files import (
    StorageTable,
    read_storage,
    write_storage,
)

__all__ = [
    "DEFAULT_CUTOFF_HZ",
    "JOINT_ANGLE_SUFFIXES",
    "JointAngleError",
    "JointAngleFile",
    "JointAngleWarning",
    "JointAngles",
    "MIN_FRAMES",
    "MOVEMENTS_FILE",
    "MovementEntry",
    "MovementEntryField",
    "ROM_MARGIN",
    "StorageTable",
    "Trajectory",
    "build_movement",
    "build_movements",
    "file_controlled_dofs",
    "is_joint_angle_path",
    "library_movements",
    "library_rate_hz",
    "minimum_jerk",
    "movement_entry_keys",
    "movement_from_file",
    "movement_keys",
    "movement_names",
    "parse_movement_entry",
    "read_joint_angles",
    "read_storage",
    "smooth_derivatives",
    "smoothing_lambda",
    "write_joint_angles",
    "write_storage",
]
