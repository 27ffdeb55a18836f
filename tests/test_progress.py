"""Progress bars (tqdm): plain lines at each tenth off a terminal, a bar redrawn in place on
one, an ETA from the mean rate, a final line, quiet mode."""

from __future__ import annotations

import io

from experiments.core.progress import Progress, format_seconds, track


def test_format_seconds():
    assert format_seconds(3.14) == "3.1 s"
    assert format_seconds(75.2) == "1 min 15 s"
    assert format_seconds(3 * 3600 + 120) == "3 h 02 min"


def test_progress_logs_every_tenth_and_the_end():
    lines: list[str] = []
    console = io.StringIO()  # not a TTY: plain lines
    items = list(track(range(20), Progress("sweep", 20, lines.append, console=console)))
    assert items == list(range(20))
    assert lines[0] == "sweep: started (20 units)"
    bars = [line for line in lines if "|" in line]
    assert len(bars) == 9  # 2/20, 4/20, ..., 18/20; the end is the closing line
    assert bars[0].startswith("sweep:  10%|##") and "2/20" in bars[0] and "ETA" in bars[0]
    assert bars[4].startswith("sweep:  50%|" + "#" * 12 + " " * 12 + "|")
    assert lines[-1].startswith("sweep: 20 units in")
    assert console.getvalue().count("\n") == 9 and "\r" not in console.getvalue()
    assert console.getvalue().splitlines() == bars  # the console gets the log's lines


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_on_a_terminal_the_bar_is_redrawn_in_place():
    lines: list[str] = []
    console = Terminal()
    list(track(range(20), Progress("fit", 20, lines.append, console=console)))
    text = console.getvalue()
    assert text.count("\r") >= 2 and "20/20" in text and "ETA" in text
    assert len([line for line in lines if "|" in line]) == 9  # the log still gets its lines
    assert lines[-1].startswith("fit: 20 units in")


def test_progress_eta_uses_the_mean_rate(monkeypatch):
    """On a fixed clock: the bound 15.5 < ETA < 16.5 on the real clock failed whenever more
    than 0.125 s passed between the bar's start and ``eta()`` (a loaded machine)."""
    now = [100.0]
    monkeypatch.setattr("experiments.core.progress.time.perf_counter", lambda: now[0])
    bar = Progress("fit", 10, lambda _: None, console=None, started=now[0])
    assert bar.eta() is None
    now[0] += 4.0  # 4 s go by
    bar.advance(2)
    assert bar.eta() == 16.0  # 2 s per unit, 8 left


def test_eta_of_the_plain_line_is_the_mean_rate(monkeypatch):
    now = [100.0]  # a fixed clock, as above
    monkeypatch.setattr("experiments.core.progress.time.perf_counter", lambda: now[0])
    bar = Progress("fit", 10, lambda _: None, console=None, started=now[0])
    now[0] += 4.0
    bar.advance(2)
    assert "2/10 [00:04, ETA 00:16]" in bar.line()  # tqdm's format: 2 s per unit, 8 left


def test_quiet_progress_writes_nothing_to_the_console(capsys):
    lines: list[str] = []
    list(track(range(5), Progress("quiet", 5, lines.append, console=None)))
    assert capsys.readouterr().err == ""
    assert lines[-1].startswith("quiet: 5 units")
