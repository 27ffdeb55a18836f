"""What an experiment kind writes through, and reads back: ``RunContext`` and ``SavedTables``.

A kind's ``run(config, ctx)`` writes its tables, figures and report sections through a
:class:`RunContext`; its ``report(config, tables, ctx)`` reads the tables back from a
:class:`SavedTables` when ``experiments report DIR`` redraws a folder. The orchestration
(the atomic folder, the manifest, the report files) is ``experiments.core.runner``.
"""

from __future__ import annotations

import contextlib
import logging
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import pandas as pd

from experiments.core.config import ConfigError, ExperimentConfig
from experiments.core.logs import FILE_ONLY
from experiments.core.progress import Progress, track
from experiments.core.result_folder import _check_file_name, _write_atomic, read_result_table

__all__ = ["RunContext", "SavedTables"]

T = TypeVar("T")
_LOG = logging.getLogger("experiments.core.runner")


@dataclass
class RunContext:
    """What an experiment kind writes through: tables, figures, report text and stages."""

    folder: Path
    config: ExperimentConfig
    rng: np.random.Generator
    quiet: bool = False
    stages: dict[str, float] = field(default_factory=dict)
    tables: list[str] = field(default_factory=list)
    figures: list[str] = field(default_factory=list)
    animations: list[str] = field(default_factory=list)
    report_parts: list[str] = field(default_factory=list)
    top_parts: list[str] = field(default_factory=list)
    summary_parts: list[str] = field(default_factory=list)
    summary_markdown: list[str] = field(default_factory=list)
    records: dict[str, Any] = field(default_factory=dict)
    timing: dict[str, list[str]] = field(default_factory=dict)
    on_success: list[Callable[[], Any]] = field(default_factory=list)

    def after_success(self, action: Callable[[], Any]) -> None:
        """Call ``action()`` once the result folder is in place (a failed or interrupted run
        never calls it): e.g. removing the finished chunks of its sweep."""
        self.on_success.append(action)

    @contextlib.contextmanager
    def stage(self, name: str) -> Iterator[None]:
        """Time a stage; its wall seconds go to the manifest."""
        self.log(f"[{self.config.name}] {name} ...")
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.stages[name] = self.stages.get(name, 0.0) + time.perf_counter() - t0

    def log(self, message: str) -> None:
        """An INFO record of this module's logger: a line in ``log.txt`` of the folder and,
        under the CLI, on the console unless ``--quiet`` (``experiments.core.logs``)."""
        _LOG.info(message)

    def _log_file(self, message: str) -> None:
        """A line for ``log.txt`` only (progress lines: the console shows the bar)."""
        _LOG.info(message, extra=FILE_ONLY)

    @contextlib.contextmanager
    def progress_bar(self, label: str, total: int | None) -> Iterator[Progress]:
        """A progress bar with ETA for ``total`` units; call ``.advance()`` per finished unit."""
        bar = self._bar(label, total)
        try:
            yield bar
        finally:
            bar.close()

    def progress(self, items: Iterable[T], label: str, total: int | None = None) -> Iterator[T]:
        """Iterate ``items`` under a progress bar (``total`` defaults to ``len(items)``)."""
        if total is None and hasattr(items, "__len__"):
            total = len(items)  # type: ignore[arg-type]
        return track(items, self._bar(label, total))

    def _bar(self, label: str, total: int | None) -> Progress:
        return Progress(label, total, self._log_file, console=None if self.quiet else sys.stderr)

    def write_table(
        self,
        name: str,
        table: pd.DataFrame,
        csv: bool = True,
        timing: bool | Sequence[str] = False,
    ) -> None:
        """Write a tidy table as ``<name>.parquet`` and ``<name>.csv``, each atomically.

        Parameters
        ----------
        name
            The table's file name, without suffix.
        table
            The rows.
        csv
            False for tables of millions of rows: Parquet only.
        timing
            What of the table differs between two runs of the same config, declared here
            where it is written: ``True`` for a table that is all wall time (or machine
            state, such as a load average), or the names of its wall-time columns. The
            manifest keeps it (``timing``), and ``experiments compare --ignore-timing``
            leaves out exactly these tables and columns.

        Raises
        ------
        ValueError
            ``timing`` names a column the table does not have (a bug of the kind).
        """
        _check_file_name(name, "table")
        if timing is True:
            self.timing[name] = ["*"]
        elif timing:
            absent = [c for c in timing if c not in table.columns]
            if absent:
                raise ValueError(f"timing of table {name!r}: no columns {absent}")
            self.timing[name] = list(timing)
        table = table.reset_index(drop=True)
        _write_atomic(self.folder / f"{name}.parquet", lambda p: table.to_parquet(p, index=False))
        if csv:
            _write_atomic(self.folder / f"{name}.csv", lambda p: table.to_csv(p, index=False))
        if name not in self.tables:  # a name written again replaces its files, listed once
            self.tables.append(name)

    def add_figure(self, name: str, figure: Any) -> None:
        """Save a matplotlib figure as ``<name>.png`` and close it."""
        import matplotlib.pyplot as plt

        _check_file_name(name, "figure")
        _write_atomic(
            self.folder / f"{name}.png", lambda p: figure.savefig(p, dpi=110, format="png")
        )
        plt.close(figure)
        self.figures.append(name)

    def add_animation(self, name: str, write: Callable[[Path], None]) -> None:
        """Save an animation as ``<name>.webp``: ``write(path)`` writes the file, into a
        temporary name that is then moved into place. ``report.html`` embeds it where the
        report links it (``![title](<name>.webp)``)."""
        _check_file_name(name, "animation")
        _write_atomic(self.folder / f"{name}.webp", write)
        self.animations.append(f"{name}.webp")

    def report(self, markdown: str, top: bool = False) -> None:
        """Append a markdown section to ``report.md`` (``top``: to the block at the top,
        under the title, before the summary: the targets block)."""
        (self.top_parts if top else self.report_parts).append(markdown.strip())

    def summary(self, text: str, markdown: str | None = None) -> None:
        """Text printed on the console at the end of the run, kept in the report's
        summary; ``markdown`` (e.g. with real tables) replaces it there when given."""
        self.summary_parts.append(text.rstrip())
        self.summary_markdown.append((text if markdown is None else markdown).rstrip())

    def record(self, key: str, value: Any) -> None:
        """A JSON-serialisable fact about the run kept in ``manifest.json`` (e.g. a sweep's
        executor, chunk counts and scheduling overhead)."""
        self.records[key] = value


@dataclass
class SavedTables:
    """The tables of a result folder by name, read from Parquet on first use."""

    folder: Path
    names: list[str]
    _cache: dict[str, pd.DataFrame] = field(default_factory=dict, repr=False)

    def __getitem__(self, name: str) -> pd.DataFrame:
        if name not in self.names:
            raise ConfigError(f"{self.folder}: no table {name!r}; saved: {', '.join(self.names)}")
        if name not in self._cache:
            self._cache[name] = read_result_table(self.folder / f"{name}.parquet")
        return self._cache[name]

    def __contains__(self, name: object) -> bool:
        return name in self.names

    def get(self, name: str) -> pd.DataFrame | None:
        return self[name] if name in self.names else None
