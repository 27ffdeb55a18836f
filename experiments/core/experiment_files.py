"""Experiment files: the bundled YAML files, a name resolved to a file, and one file loaded
and validated against its kind in one pass that ``validate`` and ``run`` share
(``load_config``): the schema with ``--set`` overrides applied, then the kind's semantic
``check()`` and the ``solver_options`` probe (``check_config``), all before anything is
written.
"""

from __future__ import annotations

from pathlib import Path

from experiments.core.config import (
    ConfigError,
    ExperimentConfig,
    FieldError,
    apply_overrides,
    checking,
    origin,
    read_yaml,
    validate,
)
from experiments.core.kinds import kind_module

BUNDLED_DIR = Path(__file__).resolve().parent.parent


def bundled_experiments() -> list[Path]:
    """The experiment files shipped inside the package."""
    return sorted(BUNDLED_DIR.glob("*.yaml"))


def resolve_experiment(file: str) -> Path:
    """A path, or the name of a bundled file such as ``grasp.yaml`` (or ``grasp``)."""
    path = Path(file)
    if path.is_file():
        return path
    if path.exists():  # a folder, a FIFO (reading it would wait forever), a device
        raise ConfigError(f"{file}: not a regular file; allowed: an experiment YAML file")
    for candidate in (BUNDLED_DIR / file, BUNDLED_DIR / f"{file}.yaml"):
        if candidate.is_file():
            return candidate
    names = ", ".join(p.name for p in bundled_experiments())
    raise ConfigError(
        f"{file}: no such file and no bundled experiment of that name; bundled: {names}"
    )


def load_config(
    path: Path, overrides: list[str] | None = None, check: bool = True
) -> ExperimentConfig:
    """Read an experiment file, apply ``--set`` overrides, validate against its kind and
    (``check``) run the semantic checks of ``check_config``: the one validation pass of
    ``experiments validate`` and ``experiments run``.

    Parameters
    ----------
    path
        The experiment file.
    overrides
        ``--set PATH=VALUE`` items, applied in order.
    check
        Run the semantic checks too (False: the schema only, as ``run`` does before it
        adds ``resume=true``).

    Returns
    -------
    ExperimentConfig
        The kind's validated ``Config``.

    Raises
    ------
    ConfigError
        One line naming where the value came from (the file and line, or the ``--set``
        override) and the field: malformed YAML, an unknown kind or field, a value out of
        range, a name the model or the movement library does not have, a missing or
        malformed file, or ``solver_options`` the configured QP solver does not accept.
    """
    overrides = list(overrides or [])
    data = apply_overrides(read_yaml(path), overrides)
    if "kind" not in data:
        raise ConfigError(f"{path}: missing field 'kind'")
    module = kind_module(str(data["kind"]))
    config = validate(module.Config, data, str(path), overrides)
    if check:
        check_config(config, path, overrides)
    return config


def check_config(config: ExperimentConfig, path: Path, overrides: list[str] | None = None) -> None:
    """The semantic checks of a validated config: the kind's ``config.check()`` and the
    ``solver_options`` probe; cheap (name lists, small files, a one-variable QP).

    Parameters
    ----------
    config
        The validated config.
    path
        Its experiment file (for the line of a failing field).
    overrides
        The ``--set`` items it was loaded with (a failing field they set is named by them).

    Raises
    ------
    ConfigError
        One line: where the value came from (``experiments.core.config.origin``) and the field.
    """
    try:
        config.check()
        _check_solver_options(config)
    except FieldError as exc:
        where = origin(str(path), exc.field.split("."), overrides or [])
        raise ConfigError(f"{where}: {exc}") from None


def _check_solver_options(config: ExperimentConfig) -> None:
    """Reject ``solver_options`` the QP solver does not accept, before anything runs."""
    options = getattr(config, "solver_options", None)
    solver = getattr(config, "solver", None)
    if not options:
        return
    from solvers.qp import QP_SOLVERS, check_qp_options

    if solver not in QP_SOLVERS:
        return
    with checking("solver_options"):
        check_qp_options(solver, options)
