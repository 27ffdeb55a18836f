"""Reports as a user sees them (issue 25, item 3): ``report.html`` of a tiny static_postures
run here, and of a tiny movement run with its filmstrip and animation in test_render.py
(beside the other users of its result folder, which is built once per test process),
opened in headless Chromium (Playwright drives it). From the page itself: every image has loaded
(``naturalWidth > 0``), and the page logged no error. A full-page screenshot is kept
under the result folder (``browser_check.png``).

Chromium is the Debian package ``chromium`` (``.ci/run`` installs it with apt-get where it
is missing). Where it or Playwright is absent, the tests are skipped with the reason,
which ``-rs`` (pyproject.toml) prints in the summary.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from experiments.core.runner import run_experiment

CHROMIUM = next(
    (p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None
)


def _open_in_chromium(report: Path) -> tuple[list[dict], list[str]]:
    """Load ``report`` in headless Chromium; returns its images (alt, complete, natural
    width) and the console errors and page errors, and saves the screenshot beside it."""
    if CHROMIUM is None:
        pytest.skip("Chromium is not installed (apt-get install chromium; .ci/run does it)")
    sync_api = pytest.importorskip(
        "playwright.sync_api", reason="Playwright is not installed (the test extra)"
    )
    errors: list[str] = []
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            page.goto(report.as_uri(), wait_until="load")
            images = page.evaluate(
                "Array.from(document.images).map(i => "
                "({alt: i.alt, complete: i.complete, width: i.naturalWidth}))"
            )
            page.screenshot(path=str(report.parent / "browser_check.png"), full_page=True)
        finally:
            browser.close()
    return images, errors


def check_in_chromium(report: Path, at_least: int) -> list[dict]:
    """Open ``report`` in Chromium; assert it shows at least ``at_least`` images, all
    loaded, and logged no error; returns the images."""
    images, errors = _open_in_chromium(report)
    assert len(images) >= at_least, images
    broken = [i["alt"] for i in images if not (i["complete"] and i["width"] > 0)]
    assert not broken, f"images that did not load: {broken}"
    assert not errors, errors
    assert (report.parent / "browser_check.png").stat().st_size > 10_000
    return images


def test_a_static_postures_report_loads_in_chromium(tmp_path, polynomial_file, monkeypatch):
    if CHROMIUM is None:  # before the run: nothing to open it with
        pytest.skip("Chromium is not installed (apt-get install chromium; .ci/run does it)")
    import solvers.static_reference

    monkeypatch.setattr(solvers.static_reference, "CERTIFY_MAX", 0)
    path = tmp_path / "tiny.yaml"
    path.write_text(
        "name: tiny\nkind: static_postures\nn_postures: 40\nchunk_size: 40\n"
        "reference_postures: 0\nderivative_postures: 10\nfigure_sample: 100\n"
        f"executor: {{workers: 1}}\npolynomial_file: {polynomial_file}\n"
        f"chunk_dir: {tmp_path / 'chunks'}\n"
    )
    folder = run_experiment(str(path), tmp_path / "out", quiet=True)
    check_in_chromium(folder / "report.html", at_least=5)
