"""Experiment kinds: ``kind`` in a YAML file -> the module in ``experiments/`` that runs it.

Each module defines ``Config`` (an ``ExperimentConfig``) and ``run(config, ctx)``.
"""

from __future__ import annotations

import importlib
from types import ModuleType

KINDS: dict[str, str] = {
    "cpg_analysis": "experiments.cpg_analysis",
    "cpg_fit": "experiments.cpg_fit",
    "emg_control": "experiments.emg_control",
    "movement_cmes": "experiments.movement_cmes",
    "ocp_solvers": "experiments.ocp_solvers",
    "opensim_fitter": "experiments.opensim_fitter",
    "polynomials": "experiments.polynomials",
    "static_postures": "experiments.static_postures",
}


def kind_module(kind: str) -> ModuleType:
    """The module of an experiment kind; unknown kinds give a one-line error."""
    from experiments.config import ConfigError

    if kind not in KINDS:
        raise ConfigError(
            f"field 'kind': unknown experiment kind {kind!r}; allowed: {', '.join(KINDS)}"
        )
    return importlib.import_module(KINDS[kind])
