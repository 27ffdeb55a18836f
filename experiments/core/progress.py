"""Progress bars with an ETA for the long stages of an experiment, drawn by ``tqdm``.

On an interactive terminal a ``tqdm`` bar redraws itself in place (elapsed time, ETA at the
mean rate so far, units per second). Anywhere else (a CI log, a pipe, a file) nothing is
redrawn: one plain line is printed at every tenth of the work, formatted by
``tqdm.format_meter``, so logs stay readable. Every such line, and a first and a last line,
also goes to the ``log`` callback (the result folder's ``log.txt``), so a finished run
keeps its own time line. ``--quiet`` (``console=None``) keeps the console silent; the log
still gets the lines.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import TextIO, TypeVar

from tqdm import tqdm

__all__ = ["BAR_WIDTH", "Progress", "format_seconds", "track"]

T = TypeVar("T")

BAR_WIDTH = 24

# ``{remaining}`` is tqdm's ETA; without a rate argument it is the mean rate n / elapsed.
_LINE = "{desc}: {percentage:3.0f}%|{bar:WIDTH}| {n_fmt}/{total_fmt} [{elapsed}, ETA {remaining}]"
_LINE_NO_TOTAL = "{desc}: {n_fmt} done [{elapsed}]"
_TTY = (
    "{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} [{elapsed}, ETA {remaining}, {rate_fmt}]"
)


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
    ``console`` (stderr by default, ``None`` when quiet) gets a ``tqdm`` bar when it is a
    terminal, else the same plain lines as ``log``.
    """

    label: str
    total: int | None
    log: Callable[[str], None]
    console: TextIO | None = field(default_factory=lambda: sys.stderr)
    done: int = 0
    started: float = field(default_factory=time.perf_counter)
    _next_tenth: int = 1
    _bar: tqdm | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self.log(f"{self.label}: started ({self.total if self.total else '?'} units)")
        if self.interactive:
            self._bar = tqdm(
                total=self.total,
                desc=self.label,
                file=self.console,
                smoothing=0,  # the ETA at the mean rate, as in the plain lines
                bar_format=_TTY if self.total else None,
                dynamic_ncols=True,
                leave=True,
            )

    @property
    def interactive(self) -> bool:
        """Whether the console is a terminal (a bar redrawn in place)."""
        return self.console is not None and self.console.isatty()

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self.started

    def eta(self) -> float | None:
        """Seconds left at the mean rate so far (None before the first unit or without a total)."""
        if not self.total or self.done == 0:
            return None
        return self.elapsed / self.done * max(self.total - self.done, 0)

    def line(self) -> str:
        """One plain line, e.g. ``sweep:  10%|##4      | 2/20 [00:04, ETA 00:36]``."""
        form = _LINE.replace("WIDTH", str(BAR_WIDTH)) if self.total else _LINE_NO_TOTAL
        return tqdm.format_meter(
            self.done, self.total, self.elapsed, prefix=self.label, ascii=True, bar_format=form
        )

    def advance(self, units: int = 1) -> None:
        """Record ``units`` more finished units and redraw."""
        self.done += units
        if self._bar is not None:
            self._bar.update(units)
        if (
            self.total
            and self.done * 10 >= self._next_tenth * self.total
            and self.done < self.total
        ):
            while self.done * 10 >= self._next_tenth * self.total:
                self._next_tenth += 1
            self.log(self.line())
            if self.console is not None and not self.interactive:
                print(self.line(), file=self.console, flush=True)

    def close(self) -> None:
        """The final line: units done and total time."""
        if self._bar is not None:
            self._bar.close()
        self.log(f"{self.label}: {self.done} units in {format_seconds(self.elapsed)}")


def track(items: Iterable[T], progress: Progress) -> Iterator[T]:
    """Yield ``items`` and advance ``progress`` after each one; close it at the end."""
    try:
        for item in items:
            yield item
            progress.advance()
    finally:
        progress.close()
