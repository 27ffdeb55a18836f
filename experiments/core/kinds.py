"""Experiment kinds, found by listing: ``kind`` in a YAML file -> ``experiments/kinds/<kind>/``.

A kind is a package folder with the same module names in each (docs/design.md, "Adding an
experiment kind"): ``config.py`` (``Config``, an ``ExperimentConfig``), ``run.py``
(exposes ``Config``, ``run(config, ctx)`` and ``report(config, tables, ctx)``),
``report.py`` and ``targets.py`` (``TARGETS``, the seed figures it reproduces). There is no
registry to edit: :func:`kind_folders` lists ``experiments/kinds/`` and every folder of
the environment variable ``IMC_KINDS_PATH`` (``os.pathsep``-separated), so a kind kept
outside the toolkit's tree is found the same way.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
import types
from pathlib import Path
from types import ModuleType

__all__ = [
    "KINDS_PATH_ENV",
    "kind_config",
    "kind_folders",
    "kind_module",
    "kind_names",
    "kind_targets",
]

#: extra folders of kind packages, searched after ``experiments/kinds/``
KINDS_PATH_ENV = "IMC_KINDS_PATH"
_PACKAGE = "experiments.kinds"
_BUNDLED = Path(__file__).resolve().parent.parent / "kinds"


def kind_folders() -> dict[str, Path]:
    """Every kind by name -> its folder: each subfolder holding a ``run.py``, of
    ``experiments/kinds/`` first and then of each folder in ``IMC_KINDS_PATH`` (a name
    found twice keeps its first folder). Reads no module."""
    roots = [_BUNDLED] + [Path(p) for p in os.environ.get(KINDS_PATH_ENV, "").split(os.pathsep)]
    found: dict[str, Path] = {}
    for root in roots:
        if not str(root) or not root.is_dir():
            continue
        for folder in sorted(root.iterdir()):
            if (folder / "run.py").is_file() and folder.name.isidentifier():
                found.setdefault(folder.name, folder)
    return found


def kind_names() -> list[str]:
    """The names of every kind, sorted."""
    return sorted(kind_folders())


def _package(kind: str) -> str:
    """Import the package of ``kind`` (registering a folder of ``IMC_KINDS_PATH`` under
    ``experiments.kinds``) and return its module name."""
    from experiments.core.config import ConfigError

    folders = kind_folders()
    if kind not in folders:
        raise ConfigError(
            f"field 'kind': unknown experiment kind {kind!r}; allowed: {', '.join(sorted(folders))}"
        )
    name = f"{_PACKAGE}.{kind}"
    folder = folders[kind]
    loaded = sys.modules.get(name)
    if loaded is not None and Path(loaded.__path__[0]).resolve() == folder.resolve():
        return name
    if folder.parent.resolve() == _BUNDLED:
        importlib.import_module(name)
        return name
    for sub in [m for m in sys.modules if m.startswith(name + ".")]:
        del sys.modules[sub]  # a kind of the same name from another folder
    init = folder / "__init__.py"
    if init.is_file():
        spec = importlib.util.spec_from_file_location(
            name, init, submodule_search_locations=[str(folder)]
        )
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    else:  # a folder without __init__.py: a namespace package of its modules
        module = types.ModuleType(name)
        module.__path__ = [str(folder)]
        sys.modules[name] = module
    return name


def kind_module(kind: str) -> ModuleType:
    """The ``run`` module of a kind (``Config``, ``run``, ``report``); unknown kinds give a
    one-line error naming the allowed ones."""
    return importlib.import_module(f"{_package(kind)}.run")


def kind_config(kind: str) -> type:
    """The ``Config`` class of a kind, from its ``config`` module alone (``schema``)."""
    return importlib.import_module(f"{_package(kind)}.config").Config


def kind_targets(kind: str) -> tuple:
    """The seed targets a kind declares (``kinds/<kind>/targets.py``, ``TARGETS``)."""
    return importlib.import_module(f"{_package(kind)}.targets").TARGETS
