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
    assert_timing_declared(folder)
    before = (folder / "report.md").read_text()
    figures = sorted(p.name for p in folder.glob("*.png"))
    for png in folder.glob("*.png"):
        png.unlink()  # the rebuild must draw every figure again
    assert main(["report", str(folder)]) == 0
    assert _body((folder / "report.md").read_text()) == _body(before)
    assert sorted(p.name for p in folder.glob("*.png")) == figures
    assert (folder / "report.html").read_text().count("data:image/png;base64,") == len(figures)
    assert "report_rebuilt_utc" in json.loads((folder / "manifest.json").read_text())


def assert_timing_declared(folder: Path) -> None:
    """Every wall-time column of the folder's tables is declared as timing where the table
    was written (the manifest's ``timing``), so ``compare --ignore-timing`` leaves out
    exactly those. The old name patterns (``compare.TIMING``) serve here only to find the
    candidates: a column named like a wall time that no table declared fails."""
    import fnmatch

    import pandas as pd

    from experiments.reporting.compare import TIMING, declared_timing

    manifest = json.loads((folder / "manifest.json").read_text())
    assert "timing" in manifest
    declared = declared_timing(folder)
    for table in manifest["tables"]:
        columns = pd.read_parquet(folder / f"{table}.parquet").columns
        if any(fnmatch.fnmatchcase(table, p) for p in declared):
            continue
        for column in columns:
            named_like_timing = any(
                fnmatch.fnmatchcase(table if "." not in p else f"{table}.{column}", p)
                for p in TIMING
            )
            covered = any(fnmatch.fnmatchcase(f"{table}.{column}", p) for p in declared)
            assert covered or not named_like_timing, f"{table}.{column} is not declared timing"
