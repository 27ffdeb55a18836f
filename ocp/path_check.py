"""The discontinuities found on a model's muscle paths, muscle by muscle, as tables.

``PathCheck`` is what ``ocp.opensim.paths.check_paths`` (OpenSim) and
``ocp.tendon_paths.check_tendon_paths`` (MuJoCo) return: per muscle the DOFs scanned,
the samples along its scan lines and the discontinuities they cross
(``ocp.path_discontinuities``), with ``table()`` (one row per discontinuity) and
``summary()`` (one row per muscle).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from ocp.path_discontinuities import Discontinuity, LineScan, ScanSettings, discontinuity_table

__all__ = ["SUMMARY_COLUMNS", "PathCheck"]

#: the columns of ``PathCheck.summary``, in order
SUMMARY_COLUMNS = (
    "muscle",
    "dofs",
    "lines",
    "discontinuities",
    "length_jumps",
    "moment_arm_steps",
    "biggest_jump_mm",
    "biggest_moment_arm_step_mm",
    "across",
    "wrap_objects",
    "path_points",
    "path_wrap_objects",
)


@dataclass
class PathCheck:
    """The discontinuities of a model's muscle paths.

    Attributes:
        model: the model as loaded (``OpenSimModel`` or ``MusculoskeletalModel``).
        settings: the scan's resolution and tolerances.
        dofs: per muscle, the DOFs scanned.
        discontinuities: per muscle, its discontinuities.
        scans: per muscle, the samples along its lines.
        wraps: what the model's side knows of each muscle's wrapping (for OpenSim the
            worker's ``path_wraps`` reply, which the repair reads).
    """

    model: Any
    settings: ScanSettings
    dofs: dict[str, list[str]]
    discontinuities: dict[str, list[Discontinuity]]
    scans: dict[str, LineScan] = field(default_factory=dict)
    wraps: dict = field(default_factory=dict)

    @property
    def muscles(self) -> list[str]:
        """The muscles checked, in order."""
        return list(self.dofs)

    @property
    def flagged(self) -> list[str]:
        """The muscles with at least one discontinuity."""
        return [m for m in self.dofs if self.discontinuities.get(m)]

    def table(self) -> pd.DataFrame:
        """One row per discontinuity (``ocp.path_discontinuities.DISCONTINUITY_COLUMNS``)."""
        return discontinuity_table({m: self.discontinuities.get(m, []) for m in self.dofs})

    def summary(self) -> pd.DataFrame:
        """One row per muscle (``SUMMARY_COLUMNS``): its DOFs, the number of scan lines,
        of discontinuities (line crossings) by kind, the biggest |jump| and the biggest
        |moment-arm step| of the ``moment_arm_step`` ones (mm), the DOFs they lie across,
        the wrap objects and conditional path points involved, and all the wrap objects
        of its path."""
        rows = []
        for m, dofs in self.dofs.items():
            found = self.discontinuities.get(m, [])
            jumps = [abs(d.jump) for d in found if d.kind == "length_jump"]
            steps = [abs(d.moment_arm_step) for d in found if d.kind == "moment_arm_step"]
            scan = self.scans.get(m)
            rows.append(
                {
                    "muscle": m,
                    "dofs": "+".join(dofs),
                    "lines": len(scan.lines) if scan is not None else 0,
                    "discontinuities": len(found),
                    "length_jumps": len(jumps),
                    "moment_arm_steps": len(found) - len(jumps),
                    "biggest_jump_mm": 1e3 * max(jumps, default=0.0),
                    "biggest_moment_arm_step_mm": 1e3 * max(steps, default=0.0),
                    "across": "+".join(sorted({d.dof for d in found})),
                    "wrap_objects": "+".join(sorted({d.wrap_object for d in found} - {""})),
                    "path_points": "+".join(sorted({d.path_point for d in found} - {""})),
                    "path_wrap_objects": "+".join(scan.wrap_names) if scan is not None else "",
                }
            )
        return pd.DataFrame(rows, columns=list(SUMMARY_COLUMNS))
