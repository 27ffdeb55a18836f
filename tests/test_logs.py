"""Run logging (experiments/core/logs.py): log.txt by a per-run handler, the console handler of the
CLI honouring --quiet and --debug, progress lines in log.txt only, nothing left behind."""

from __future__ import annotations

import logging
import re

import pytest

from experiments.core.logs import FILE_ONLY, PACKAGES, configure_console, log_file


@pytest.fixture
def clean_loggers():
    """Give the package loggers back as they were (the CLI's handler included)."""
    saved = {n: (logging.getLogger(n).level, list(logging.getLogger(n).handlers)) for n in PACKAGES}
    yield
    for name, (level, handlers) in saved.items():
        logger = logging.getLogger(name)
        logger.setLevel(level)
        logger.handlers[:] = handlers


def test_log_file_gets_every_package_and_nothing_after_the_block(tmp_path, clean_loggers):
    path = tmp_path / "log.txt"
    levels = [logging.getLogger(n).level for n in PACKAGES]
    with log_file(path):
        assert not path.exists()  # opened at the first record only
        logging.getLogger("experiments.core.runner").info("stage one")
        logging.getLogger("ocp.model").info("from the model layer")
        logging.getLogger("experiments.core.runner").info("bar 2/4", extra=FILE_ONLY)
        logging.getLogger("experiments.core.runner").debug("not at INFO")
        logging.getLogger("elsewhere").warning("not a toolkit logger")
    logging.getLogger("experiments.core.runner").info("after the run")
    lines = path.read_text().splitlines()
    assert [line[9:] for line in lines] == ["stage one", "from the model layer", "bar 2/4"]
    assert all(re.fullmatch(r"\d\d:\d\d:\d\d", line[:8]) for line in lines)
    assert [logging.getLogger(n).level for n in PACKAGES] == levels
    assert not any(
        isinstance(h, logging.FileHandler) for n in PACKAGES for h in logging.getLogger(n).handlers
    )


@pytest.mark.parametrize(
    ("quiet", "debug", "shown"),
    [
        (False, False, ["info", "warning"]),
        (True, False, ["warning"]),
        (False, True, ["debug", "info", "warning"]),
        (True, True, ["debug", "info", "warning"]),
    ],
)
def test_console_honours_quiet_and_debug(tmp_path, capsys, clean_loggers, quiet, debug, shown):
    configure_console(quiet=quiet, debug=debug)
    configure_console(quiet=quiet, debug=debug)  # again (main() per test): one handler
    logger = logging.getLogger("experiments.some_kind")
    with log_file(tmp_path / "log.txt"):
        logger.debug("debug")
        logger.info("info")
        logger.info("progress", extra=FILE_ONLY)
        logger.warning("warning")
    assert capsys.readouterr().err.splitlines() == shown
    in_file = [line[9:] for line in (tmp_path / "log.txt").read_text().splitlines()]
    assert in_file == ["info", "progress", "warning"]  # the file does not depend on the flags


def test_the_cache_logs_a_fit_once_then_a_reuse(model, tmp_path, caplog):
    from ocp.polynomials.cache import cached_polynomial_set
    from ocp.polynomials.sampling import SamplingConfig

    small = SamplingConfig(  # the sampling of conftest's small_polynomial_set: its datasets
        grid_points=4, min_grid_points=3, max_grid_size=200, n_samples=150, n_test_samples=30
    )
    with caplog.at_level(logging.DEBUG, logger="ocp"):
        first = cached_polynomial_set(model, "exact", small, 3, 2, cache_dir=tmp_path)
        again = cached_polynomial_set(model, "exact", small, 3, 2, cache_dir=tmp_path)
    messages = [
        (r.levelno, r.name, r.getMessage())
        for r in caplog.records
        if r.name.startswith("ocp.polynomials.cache")
    ]
    assert [m[0] for m in messages] == [logging.INFO, logging.DEBUG]
    assert messages[0][2].startswith("fitting the exact polynomial set of myohand_r once")
    assert messages[1][2] == f"cache: reused {next(tmp_path.glob('*.json'))}"
    assert again.to_json() == first.to_json()
