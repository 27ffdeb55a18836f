"""Logging of a run: the standard ``logging`` module, one logger per module.

Every toolkit module that reports progress logs through ``logging.getLogger(__name__)``.
Two handlers carry the records, both on the package loggers (``PACKAGES``), so nothing
but logging's own registry holds state:

- ``log_file(path)``: while a run or a report rebuild writes its result folder, a
  ``FileHandler`` appends every INFO record to that folder's ``log.txt`` as
  ``HH:MM:SS message`` (UTC), and is removed when the block ends.
- ``configure_console(quiet, debug)``: called once by the CLI entry point
  (``experiments.cli.main``), never on import. INFO records go to stderr (WARNING and
  above only with ``--quiet``; DEBUG too with ``--debug``), written through ``tqdm.write``
  so that they do not tear a progress bar. A record logged with ``extra=FILE_ONLY`` (the
  progress lines, which the console already shows as a bar) goes to ``log.txt`` only.

Used from Python without the CLI, the records reach ``log.txt`` and whatever handlers the
caller configured (``logging.basicConfig(level=logging.INFO)`` shows them).
"""

from __future__ import annotations

import contextlib
import logging
import sys
import time
from collections.abc import Iterator
from pathlib import Path

__all__ = ["FILE_ONLY", "PACKAGES", "configure_console", "log_file"]

#: the loggers the handlers are attached to: every toolkit package
PACKAGES = ("experiments", "ocp", "problems", "solvers")

#: ``logger.info(message, extra=FILE_ONLY)`` writes to ``log.txt`` but not the console
FILE_ONLY = {"console": False}


class _UTCFormatter(logging.Formatter):
    converter = time.gmtime


class _ConsoleHandler(logging.Handler):
    """Writes to ``sys.stderr`` as it is at each record, through ``tqdm.write`` (a running
    bar is cleared and redrawn below the line), and drops records marked ``FILE_ONLY``."""

    def filter(self, record: logging.LogRecord) -> bool:
        return getattr(record, "console", True) and super().filter(record)

    def emit(self, record: logging.LogRecord) -> None:
        from tqdm import tqdm  # lazily: the CLI configures logging before it knows the command

        try:
            tqdm.write(self.format(record), file=sys.stderr)
        except Exception:  # noqa: BLE001 - logging's own contract: never raise from emit
            self.handleError(record)


def configure_console(quiet: bool = False, debug: bool = False) -> logging.Handler:
    """Attach the one console handler (replacing an earlier one) to the package loggers.

    Parameters
    ----------
    quiet
        Only warnings and errors on the console (``--quiet``).
    debug
        DEBUG records too (``--debug``); wins over ``quiet``.

    Returns
    -------
    logging.Handler
        The handler; it writes to ``sys.stderr`` as it is when a record comes (so a
        redirected or captured stderr works).
    """
    level = logging.DEBUG if debug else logging.WARNING if quiet else logging.INFO
    handler = _ConsoleHandler()
    handler.setLevel(level)
    handler.setFormatter(logging.Formatter("%(message)s"))
    for name in PACKAGES:
        logger = logging.getLogger(name)
        for old in [h for h in logger.handlers if isinstance(h, _ConsoleHandler)]:
            logger.removeHandler(old)
        logger.addHandler(handler)
        logger.setLevel(min(level, logging.INFO))  # INFO always reaches log.txt
    return handler


@contextlib.contextmanager
def log_file(path: Path) -> Iterator[logging.Handler]:
    """Within the block, append the package loggers' INFO records to ``path`` (``log.txt``).

    The file is opened at the first record (``delay``), so nothing is created or followed
    before the caller has checked the folder. The loggers' levels are lowered to INFO for
    the block where they were higher, and restored after it.
    """
    handler = logging.FileHandler(path, mode="a", encoding="utf-8", delay=True)
    handler.setLevel(logging.INFO)
    handler.setFormatter(_UTCFormatter("%(asctime)s %(message)s", datefmt="%H:%M:%S"))
    loggers = [logging.getLogger(name) for name in PACKAGES]
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.addHandler(handler)
        if logger.getEffectiveLevel() > logging.INFO:
            logger.setLevel(logging.INFO)
    try:
        yield handler
    finally:
        for logger, level in zip(loggers, levels, strict=True):
            logger.removeHandler(handler)
            logger.setLevel(level)
        handler.close()
