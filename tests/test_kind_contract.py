"""The contract of an experiment kind (docs/design.md, "Adding an experiment kind").

A kind is a folder found by listing: a new one is picked up by ``list``, ``schema``,
``validate``, ``run`` and ``report`` with no edit to any shared file, and every bundled
kind has the same module names and imports no other kind.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pandas as pd
import pytest

from experiments.core.kinds import KINDS_PATH_ENV, kind_folders, kind_module, kind_names
from ocp.native.fingerprint import imported_modules

ROOT = Path(__file__).resolve().parents[1]
KINDS = ROOT / "experiments" / "kinds"

#: a throwaway kind, written as a user would write one: its own package, nothing else
THROWAWAY = {
    "__init__.py": '"""A throwaway kind of the contract test."""\n',
    "config.py": """
        from typing import Literal

        from pydantic import Field

        from experiments.core.config import ExperimentConfig


        class Config(ExperimentConfig):
            kind: Literal["squares"]
            n: int = Field(4, ge=1, le=1000, description="how many squares")
        """,
    "targets.py": """
        from experiments.reporting.targets import Target

        TARGETS = (Target("mean_square", "mean of the squares", 10.0, "<", "", "Fig. 0-1"),)
        """,
    "report.py": """
        from experiments.kinds.squares.targets import TARGETS
        from experiments.reporting.targets import Measurement, report_targets


        def report(config, tables, ctx):
            mean = float(tables["squares"].y.mean())
            report_targets(ctx, TARGETS, [Measurement("mean_square", mean)])
            ctx.report(f"## Squares\\n\\nmean = {mean:.2f}")
        """,
    "run.py": """
        import pandas as pd

        from experiments.kinds.squares.config import Config
        from experiments.kinds.squares.report import report

        from experiments.reporting.glossary import Term

        __all__ = ["GLOSSARY", "Config", "report", "run"]

        #: the kind's own terms: the shared glossary is not edited
        GLOSSARY = (Term("square", r"\\bsquares?\\b", "a number times itself."),)


        def run(config, ctx):
            table = pd.DataFrame({"x": range(config.n)}).assign(y=lambda d: d.x**2)
            ctx.write_table("squares", table)
            report(config, {"squares": table}, ctx)
        """,
}


def _cli(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), KINDS_PATH_ENV: str(tmp_path / "plugins")}
    return subprocess.run(
        [sys.executable, "-m", "experiments.cli", *args],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_a_new_kind_folder_is_picked_up_by_every_command(tmp_path):
    folder = tmp_path / "plugins" / "squares"
    folder.mkdir(parents=True)
    for name, text in THROWAWAY.items():
        (folder / name).write_text(textwrap.dedent(text).lstrip())
    (tmp_path / "squares.yaml").write_text("name: sq\nkind: squares\nn: 5\n")

    listed = _cli(tmp_path, "list")
    assert listed.returncode == 0 and "squares" in listed.stdout.splitlines()[-1]
    schema = _cli(tmp_path, "schema", "squares")
    assert schema.returncode == 0 and "n: int in [1, 1000] = 4" in schema.stdout
    assert _cli(tmp_path, "validate", "squares.yaml").returncode == 0
    bad = _cli(tmp_path, "validate", "squares.yaml", "--set", "n=0")
    assert bad.returncode == 2 and "field 'n'" in bad.stderr
    run = _cli(tmp_path, "run", "squares.yaml", "--out", "out", "--quiet")
    assert run.returncode == 0, run.stderr
    result = tmp_path / "out" / "sq"
    assert pd.read_parquet(result / "squares.parquet").y.tolist() == [0, 1, 4, 9, 16]
    targets = pd.read_parquet(result / "seed_targets.parquet")
    assert targets.status.tolist() == ["met"] and targets.measured.tolist() == [6.0]
    assert _cli(tmp_path, "report", str(result)).returncode == 0
    report = (result / "report.md").read_text()
    assert "mean = 6.00" in report and "- `square`: a number times itself." in report
    # nothing of the toolkit's tree was written: the kind lives in its own folder
    assert not (KINDS / "squares").exists()


def test_a_bundled_kind_shadows_a_plugin_of_the_same_name(tmp_path, monkeypatch):
    (tmp_path / "grasp_like" / "movement_cmes").mkdir(parents=True)
    (tmp_path / "grasp_like" / "movement_cmes" / "run.py").write_text("raise SystemExit\n")
    monkeypatch.setenv(KINDS_PATH_ENV, str(tmp_path / "grasp_like"))
    assert kind_folders()["movement_cmes"] == KINDS / "movement_cmes"


@pytest.mark.parametrize("kind", kind_names())
def test_every_bundled_kind_has_the_same_module_names(kind):
    folder = KINDS / kind
    for name in ("__init__.py", "config.py", "run.py", "report.py", "targets.py"):
        assert (folder / name).is_file(), f"{kind}/{name}"
    module = kind_module(kind)
    assert {"Config", "run", "report"} <= set(vars(module)), kind
    assert module.Config.model_fields["kind"].annotation.__args__ == (kind,)


@pytest.mark.parametrize("kind", kind_names())
def test_no_kind_imports_another_kind(kind):
    for path in (KINDS / kind).glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith(
                "experiments.kinds."
            ):
                assert node.module.split(".")[2] == kind, f"{path}: imports {node.module}"


@pytest.mark.parametrize("kind", ["movement_cmes", "static_postures"])
def test_a_sweep_fingerprint_hashes_every_module_of_its_kind(kind):
    """A moved ``Config`` must not shrink the hashed set: the chunks of a sweep depend on
    every module of its kind, its config included, and on the library it calls."""
    hashed = set(imported_modules(f"experiments.kinds.{kind}.run"))
    own = {f"experiments.kinds.{kind}.{p.stem}" for p in (KINDS / kind).glob("[!_]*.py")}
    own.discard(f"experiments.kinds.{kind}.export")  # a CLI command on finished results
    assert own <= hashed, sorted(own - hashed)
    assert {"experiments.fields.model", "problems.static_cme", "ocp.muscle"} <= hashed


def test_a_kind_folder_without_init_is_found_and_loaded(tmp_path, monkeypatch):
    """A plugin folder needs no ``__init__.py``: ``run.py`` marks it, its modules load."""
    from experiments.core.kinds import kind_config

    folder = tmp_path / "cubes"
    folder.mkdir()
    (folder / "run.py").write_text("")
    (folder / "config.py").write_text(
        "from typing import Literal\n\nfrom experiments.core.config import ExperimentConfig\n\n\n"
        'class Config(ExperimentConfig):\n    kind: Literal["cubes"]\n'
    )
    monkeypatch.setenv(KINDS_PATH_ENV, str(tmp_path))
    try:
        assert "cubes" in kind_names()
        assert kind_config("cubes")(name="c", kind="cubes").kind == "cubes"
    finally:
        for name in [m for m in sys.modules if m.startswith("experiments.kinds.cubes")]:
            del sys.modules[name]
