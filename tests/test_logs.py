"""Run logging (experiments/logs.py): log.txt by a per-run handler, the console handler of the
CLI honouring --quiet and --debug, progress lines in log.txt only, nothing left behind."""

from __future__ import annotations

import logging
import re

import pytest

from experiments.logs import FILE_ONLY, PACKAGES, configure_console, log_file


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
        logging.getLogger("experiments.runner").info("stage one")
        logging.getLogger("ocp.model").info("from the model layer")
        logging.getLogger("experiments.runner").info("bar 2/4", extra=FILE_ONLY)
        logging.getLogger("experiments.runner").debug("not at INFO")
        logging.getLogger("elsewhere").warning("not a toolkit logger")
    logging.getLogger("experiments.runner").info("after the run")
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
