"""Experiment files: the bundled YAML files, a name resolved to a file, and one file loaded
and validated against its kind (``--set`` overrides applied, ``solver_options`` probed with
the configured QP solver before anything runs).
"""

from __future__ import annotations

import contextlib
import os
import sys
import warnings
from collections.abc import Iterator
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
    """Reject ``solver_options`` the QP solver does not accept, before anything runs.

    ``solvers.qp.solve_qp`` hands the options to CVXPY, which raises a TypeError deep in the
    first solve for an unknown setting. The check is made here, at the runner level (the
    solver module belongs to the solver layer), by solving a one-variable QP with the same
    solver and options: the solver itself says what it accepts.
    """
    options = getattr(config, "solver_options", None)
    solver = getattr(config, "solver", None)
    if not options:
        return
    import cvxpy as cp

    from solvers.qp import QP_SOLVERS

    if solver not in QP_SOLVERS:
        return
    x = cp.Variable(1)
    probe = cp.Problem(cp.Minimize(cp.sum_squares(x - 1)), [x >= 0])
    try:
        with _silenced_output(), warnings.catch_warnings():  # OSQP prints on the C stderr
            warnings.simplefilter("ignore")  # an inaccurate probe solve is no option error
            probe.solve(solver=QP_SOLVERS[solver], warm_start=True, **dict(options))
    except Exception as exc:  # noqa: BLE001 - whatever the solver raises: the options are bad
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        reason = reason if len(reason) > 3 else type(exc).__name__
        raise ConfigError(
            f"{source}: field 'solver_options': {dict(options)} rejected by {solver} ({reason})"
        ) from None


@contextlib.contextmanager
def _silenced_output() -> Iterator[None]:
    """Send the process's stdout and stderr file descriptors to /dev/null (C libraries
    write there directly, past ``sys.stdout``)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)
