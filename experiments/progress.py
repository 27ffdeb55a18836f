"""Progress bars with an ETA for the long stages of an experiment.

A bar redraws itself in place on an interactive terminal and prints a plain line at every
tenth of the work otherwise (logs, CI). Every line also goes to the folder's ``log.txt``
through the ``log`` callback, so a finished run keeps its own time line. ``--quiet`` keeps
the console silent; the log file still gets the lines.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import TextIO, TypeVar

T = TypeVar("T")

BAR_WIDTH = 24


def format_seconds(seconds: float) -> str:
    """``75.2`` -> ``'1 min 15 s'``; short times keep one decimal."""
    if seconds < 60:
        return f"{seconds:.1f} s"
    minutes, rest = divmod(int(round(seconds)), 60)
    if minutes < 60:
        return f"{minutes} min {rest:02d} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"


@dataclass
class Progress:
    """Counts finished units of one stage and shows elapsed time and ETA.

    ``log`` receives a plain line at the start, at every tenth of ``total`` and at the end;
    ``console`` (stderr by default, ``None`` when quiet) gets the redrawn bar.
    """

    label: str
    total: int | None
    log: Callable[[str], None]
    console: TextIO | None = field(default_factory=lambda: sys.stderr)
    done: int = 0
    started: float = field(default_factory=time.perf_counter)
    _next_tenth: int = 1

    def __post_init__(self) -> None:
        self.log(f"{self.label}: started ({self.total if self.total else '?'} units)")

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self.started

    def eta(self) -> float | None:
        """Seconds left at the mean rate so far (None before the first unit or without a total)."""
        if not self.total or self.done == 0:
            return None
        return self.elapsed / self.done * max(self.total - self.done, 0)

    def line(self) -> str:
        """``label [#####-----] 12/40  3.1 s, ETA 7.9 s``."""
        if self.total:
            filled = int(BAR_WIDTH * min(self.done / self.total, 1.0))
            bar = "#" * filled + "-" * (BAR_WIDTH - filled)
            eta = self.eta()
            eta_text = f", ETA {format_seconds(eta)}" if eta is not None else ""
            return (
                f"{self.label} [{bar}] {self.done}/{self.total}  "
                f"{format_seconds(self.elapsed)}{eta_text}"
            )
        return f"{self.label} {self.done} done  {format_seconds(self.elapsed)}"

    def advance(self, units: int = 1) -> None:
        """Record ``units`` more finished units and redraw."""
        self.done += units
        interactive = self.console is not None and self.console.isatty()
        if interactive:
            self.console.write("\r" + self.line())
            self.console.flush()
        if (
            self.total
            and self.done * 10 >= self._next_tenth * self.total
            and (self.done < self.total)
        ):
            while self.done * 10 >= self._next_tenth * self.total:
                self._next_tenth += 1
            self.log(self.line())
            if self.console is not None and not interactive:
                print(self.line(), file=self.console, flush=True)

    def close(self) -> None:
        """The final line: units done and total time."""
        if self.console is not None and self.console.isatty():
            self.console.write("\r" + self.line() + "\n")
            self.console.flush()
        self.log(f"{self.label}: {self.done} units in {format_seconds(self.elapsed)}")


def track(items: Iterable[T], progress: Progress) -> Iterator[T]:
    """Yield ``items`` and advance ``progress`` after each one; close it at the end."""
    try:
        for item in items:
            yield item
            progress.advance()
    finally:
        progress.close()
