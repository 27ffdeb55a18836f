"""OpenSim interop (the ``opensim`` extra): ``.osim`` models as a kinematics source for the
polynomials, and fitted polynomials exported back as OpenSim paths (docs/opensim.md).

OpenSim itself runs only in a worker process (``worker.py``, started by ``client``):
OpenSim 4.6 bundles its own libcasadi, which cannot share a process with ``casadi``.

``client``: the worker process
    ``OpenSimError``, ``OpenSimWorker``, ``opensim_available``, ``opensim_python``

``model``: an ``.osim`` file's DOFs (independent coordinates) and muscles
    ``AAH_MODEL``, ``OpenSimModel``, ``load_osim``, ``is_osim``, ``resolve_osim``

``kinematics``: lengths and moment arms dL/dq (central differences) in the worker
    ``OpenSimKinematics``, ``moment_arm_discrepancy``

``export``: fitted polynomials as ``FunctionBasedPath``s, and OpenSim's own evaluation
    ``ExportResult``, ``coordinate_polynomial``, ``export_paths``, ``opensim_kinematics``,
    ``opensim_path_fitter`` (OpenSim's ``PolynomialPathFitter`` on one muscle)

``export_policy``: which muscles an export writes (tolerance, self-check) and its table
    ``ExportTolerance``, ``FitAccuracy``, ``ExportDecision``, ``decide``, ``export_table``

``paths``: muscle-path discontinuities (jumps, moment-arm steps, wrap switching)
    ``OpenSimPathProbe``, ``check_paths``

``path_repair``: a repaired copy of the model, by a bounded search over the wrap objects
    ``PathRepair``, ``RepairTolerances``, ``WrapEdit``, ``repair_paths``
"""

from ocp.opensim.client import OpenSimError, OpenSimWorker, opensim_available, opensim_python
from ocp.opensim.export import (
    ExportResult,
    coordinate_polynomial,
    export_paths,
    opensim_kinematics,
    opensim_path_fitter,
)
from ocp.opensim.export_policy import (
    ExportDecision,
    ExportTolerance,
    FitAccuracy,
    decide,
    export_table,
)
from ocp.opensim.kinematics import OpenSimKinematics, moment_arm_discrepancy
from ocp.opensim.model import AAH_MODEL, OpenSimModel, is_osim, load_osim, resolve_osim
from ocp.opensim.path_repair import PathRepair, RepairTolerances, WrapEdit, repair_paths
from ocp.opensim.paths import OpenSimPathProbe, check_paths

__all__ = [
    "AAH_MODEL",
    "ExportDecision",
    "ExportResult",
    "ExportTolerance",
    "FitAccuracy",
    "OpenSimError",
    "OpenSimKinematics",
    "OpenSimModel",
    "OpenSimPathProbe",
    "OpenSimWorker",
    "PathRepair",
    "RepairTolerances",
    "WrapEdit",
    "check_paths",
    "coordinate_polynomial",
    "decide",
    "export_paths",
    "export_table",
    "is_osim",
    "load_osim",
    "moment_arm_discrepancy",
    "opensim_available",
    "opensim_kinematics",
    "opensim_path_fitter",
    "opensim_python",
    "repair_paths",
    "resolve_osim",
]
