"""Fingerprints of the code a cached result depends on.

A cache entry (a fitted polynomial set, a finished sweep chunk) is valid only for the code
that made it. ``code_fingerprint`` hashes the source of the named modules and of every
toolkit module they import, found by reading the import statements of each file (at any
depth in the file, so function-level imports count too), so no hand-kept list of files can
go stale.
"""

from __future__ import annotations

import ast
import hashlib
from functools import lru_cache
from pathlib import Path

__all__ = ["TOOLKIT_PACKAGES", "code_fingerprint", "direct_imports", "imported_modules"]

TOOLKIT_PACKAGES = ("ocp", "problems", "solvers", "experiments")


ROOT = Path(__file__).resolve().parents[2]  # the folder holding the toolkit packages


def _source_path(name: str) -> Path | None:
    """The file of toolkit module ``name``, found without importing anything; None when
    ``name`` is not a module (an imported function or class)."""
    base = ROOT.joinpath(*name.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def direct_imports(name: str, path: Path) -> set[str]:
    """Toolkit modules (and imported names) that the file of module ``name`` imports."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names)
    return {m for m in found if m.split(".")[0] in TOOLKIT_PACKAGES}


@lru_cache(maxsize=64)
def imported_modules(*roots: str) -> tuple[str, ...]:
    """The toolkit modules reachable from ``roots`` by imports (sorted, roots included).

    Importing ``a.b.c`` imports the packages ``a`` and ``a.b`` too, so their
    ``__init__`` files are part of the closure. A package ``__init__`` reached that way
    only re-exports the public names of its modules: its own text counts, the modules
    it re-exports are not followed (a module that uses a name imports it from the module
    that defines it, and that import is followed). A package imported by name
    (``from solvers import movement``) is followed like any module.
    """
    seen: dict[str, Path] = {}
    followed: set[str] = set()
    todo = [(name, True) for name in roots]
    while todo:
        name, follow = todo.pop()
        if name in followed or (name in seen and not follow):
            continue
        path = _source_path(name)
        if path is None:  # an imported name that is not a module (a function, a class)
            continue
        seen[name] = path
        if not follow:
            continue
        followed.add(name)
        parents = [".".join(name.split(".")[:k]) for k in range(1, name.count(".") + 1)]
        todo.extend((parent, False) for parent in parents)
        todo.extend((module, True) for module in direct_imports(name, path))
    return tuple(sorted(seen))


def code_fingerprint(*roots: str) -> str:
    """SHA-256 (hex) of the sources of ``imported_modules(*roots)``, module names included."""
    digest = hashlib.sha256()
    for name in imported_modules(*roots):
        path = _source_path(name)
        assert path is not None
        digest.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()
