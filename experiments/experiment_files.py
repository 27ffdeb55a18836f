"""Experiment files: the bundled YAML files, a name resolved to a file, and one file loaded
and validated against its kind (``--set`` overrides applied, ``solver_options`` probed with
the configured QP solver before anything runs).
"""

from __future__ import annotations

from pathlib import Path

from experiments.config import (
    ConfigError,
    ExperimentConfig,
    apply_overrides,
    read_yaml,
    validate,
)
from experiments.registry import kind_module

BUNDLED_DIR = Path(__file__).parent


def bundled_experiments() -> list[Path]:
    """The experiment files shipped inside the package."""
    return sorted(BUNDLED_DIR.glob("*.yaml"))


def resolve_experiment(file: str) -> Path:
    """A path, or the name of a bundled file such as ``grasp.yaml`` (or ``grasp``)."""
    path = Path(file)
    if path.is_file():
        return path
    for candidate in (BUNDLED_DIR / file, BUNDLED_DIR / f"{file}.yaml"):
        if candidate.is_file():
            return candidate
    names = ", ".join(p.name for p in bundled_experiments())
    raise ConfigError(
        f"{file}: no such file and no bundled experiment of that name; bundled: {names}"
    )


def load_config(path: Path, overrides: list[str] | None = None) -> ExperimentConfig:
    """Read an experiment file, apply ``--set`` overrides, validate against its kind.

    Raises
    ------
    ConfigError
        One line naming the file and field: malformed YAML, an unknown kind or field, a
        value out of range, or ``solver_options`` the configured QP solver does not accept.
    """
    data = apply_overrides(read_yaml(path), overrides or [])
    if "kind" not in data:
        raise ConfigError(f"{path}: missing field 'kind'")
    module = kind_module(str(data["kind"]))
    config = validate(module.Config, data, str(path))
    _check_solver_options(config, str(path))
    return config


def _check_solver_options(config: ExperimentConfig, source: str) -> None:
    """Reject ``solver_options`` the QP solver does not accept, before anything runs."""
    options = getattr(config, "solver_options", None)
    solver = getattr(config, "solver", None)
    if not options:
        return
    from solvers.qp import QP_SOLVERS, check_qp_options

    if solver not in QP_SOLVERS:
        return
    try:
        check_qp_options(solver, options)
    except ValueError as exc:
        raise ConfigError(f"{source}: field {exc}") from None
