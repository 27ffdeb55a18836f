"""``experiments report DIR``: figures and report rebuilt from the saved tables alone."""

from __future__ import annotations

import types
from typing import Literal

import pandas as pd

from experiments.cli import main
from experiments.core.config import ExperimentConfig


def _toy_kind() -> types.ModuleType:
    """A kind whose report() reads only the saved table, as the real kinds' do."""
    module = types.ModuleType("toy_kind_for_tests")

    class Config(ExperimentConfig):
        kind: Literal["toy"]
        n: int = 4

    def report(config, tables, ctx) -> None:
        import matplotlib.pyplot as plt

        squares = tables["squares"]
        fig, ax = plt.subplots()
        ax.plot(squares.x, squares.y)
        ctx.add_figure("squares", fig)
        ctx.report(f"## Squares\n\nmean y = {squares.y.mean():.2f}")

    def run(config, ctx) -> None:
        table = pd.DataFrame({"x": range(config.n)}).assign(y=lambda d: d.x**2)
        ctx.write_table("squares", table)
        report(config, {"squares": table}, ctx)

    module.Config, module.run, module.report = Config, run, report
    return module


def test_report_is_rebuilt_from_saved_tables(tmp_path, monkeypatch, capsys, install_kind):
    toy = _toy_kind()
    install_kind("toy", toy)
    (tmp_path / "toy.yaml").write_text("name: toy\nkind: toy\nn: 4\n")
    assert main(["run", str(tmp_path / "toy.yaml"), "--out", str(tmp_path), "--quiet"]) == 0
    folder = tmp_path / "toy"
    assert "mean y = 3.50" in (folder / "report.md").read_text()

    # edit the saved table: the rebuilt report must follow it, without running the kind
    pd.DataFrame({"x": [0, 1], "y": [10.0, 20.0]}).to_parquet(folder / "squares.parquet")
    monkeypatch.setattr(toy, "run", None)
    assert main(["report", str(folder)]) == 0
    assert "mean y = 15.00" in (folder / "report.md").read_text()
    page = (folder / "report.html").read_text()
    assert "mean y = 15.00" in page and "data:image/png;base64," in page
    assert (folder / "squares.png").is_file() and "report_rebuilt_utc" in (
        folder / "manifest.json"
    ).read_text()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_a_full_disk_during_a_rebuild_names_the_result_folder(
    tmp_path, monkeypatch, capsys, install_kind
):
    """Issue 26 item 14: the message named the hidden ``.<name>.report-<pid>`` folder the
    rebuild is written in; it names the result folder, exit 2, and the folder is intact."""
    import errno

    install_kind("toy", _toy_kind())
    (tmp_path / "toy.yaml").write_text("name: toy\nkind: toy\nn: 4\n")
    assert main(["run", str(tmp_path / "toy.yaml"), "--out", str(tmp_path), "--quiet"]) == 0
    capsys.readouterr()
    folder = tmp_path / "toy"
    before = (folder / "report.md").read_text()

    def no_space(self, path, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    import matplotlib.figure

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", no_space)
    assert main(["report", str(folder), "--quiet"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines == [
        f"error: cannot write squares.png in the result folder {folder}: No space left on device"
    ]
    assert (folder / "report.md").read_text() == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
