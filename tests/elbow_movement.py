"""A tiny movement written by tests: one elbow flexion on myoelbow as a ``.mot`` file."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

#: a movement_cmes config of that file, by the sequential method at 1 x K*
ELBOW_RUN = (
    "name: base\nkind: movement_cmes\nmodel: myoelbow\nmovements: [elbow.mot]\n"
    "methods: [sequential]\nstiffness: [1]\ndiagnostics: false\n"
)


def write_elbow_mot(folder: Path) -> Path:
    """``folder/elbow.mot``: r_elbow_flex 0 -> 60 deg -> 0 in 1 s, at 10 frames/s."""
    from ocp.model import load_model
    from ocp.movements import minimum_jerk
    from ocp.movements.joint_angles import write_joint_angles

    time_s = np.arange(0, 11) / 10
    angle = math.radians(60) * minimum_jerk(np.where(time_s <= 0.5, 2 * time_s, 2 - 2 * time_s))[0]
    path = folder / "elbow.mot"
    write_joint_angles(path, load_model("myoelbow"), time_s, angle[:, None], ["r_elbow_flex"])
    return path
