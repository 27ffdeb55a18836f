"""Shared check of the kinds' end-to-end tests: ``experiments report DIR`` rebuilds exactly
the report a run wrote, from the saved tables alone."""

from __future__ import annotations

import json
from pathlib import Path

from experiments.cli import main


def _body(report: str) -> str:
    """The report after its header (the header line carries the run's wall time)."""
    return report[report.index("\n## ") :]


def assert_report_rebuilds(folder: Path) -> None:
    """Rebuild the report of ``folder``: exit 0, same text after the header, same figures,
    every figure embedded in report.html, ``report_rebuilt_utc`` in the manifest."""
    before = (folder / "report.md").read_text()
    figures = sorted(p.name for p in folder.glob("*.png"))
    for png in folder.glob("*.png"):
        png.unlink()  # the rebuild must draw every figure again
    assert main(["report", str(folder)]) == 0
    assert _body((folder / "report.md").read_text()) == _body(before)
    assert sorted(p.name for p in folder.glob("*.png")) == figures
    assert (folder / "report.html").read_text().count("data:image/png;base64,") == len(figures)
    assert "report_rebuilt_utc" in json.loads((folder / "manifest.json").read_text())
