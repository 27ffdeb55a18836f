"""The layout's promises: no import cycle (function-level imports included), layers import
only downwards, and fingerprints follow the code a module actually imports."""

from __future__ import annotations

from pathlib import Path

import pytest

from ocp.native.fingerprint import (
    ROOT,
    TOOLKIT_PACKAGES,
    _source_path,
    code_fingerprint,
    direct_imports,
    imported_modules,
)

LAYERS = {"ocp": 0, "problems": 1, "solvers": 2, "experiments": 3}


def _all_modules() -> list[str]:
    names = []
    for package in TOOLKIT_PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


def _graph() -> dict[str, set[str]]:
    modules = set(_all_modules())
    graph = {}
    for name in modules:
        edges = direct_imports(name, _source_path(name))
        graph[name] = {m for m in edges if m in modules and m != name}
    return graph


def test_there_is_no_import_cycle_even_through_function_level_imports():
    graph, state, cycles = _graph(), {}, []

    def visit(node: str, stack: list[str]) -> None:
        state[node] = "open"
        for nxt in sorted(graph[node]):
            if state.get(nxt) == "open":
                cycles.append(stack[stack.index(nxt) :] + [nxt] if nxt in stack else [node, nxt])
            elif nxt not in state:
                visit(nxt, [*stack, nxt])
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert not cycles, f"import cycles: {cycles}"


def test_layers_import_only_downwards():
    wrong = [
        (a, b)
        for a, edges in _graph().items()
        for b in edges
        if LAYERS[b.split(".")[0]] > LAYERS[a.split(".")[0]]
    ]
    assert not wrong, f"upward imports: {wrong}"


def test_fingerprint_follows_imports_not_a_hand_list(tmp_path, monkeypatch):
    modules = imported_modules("ocp.polynomials.cache")
    assert {"ocp.polynomials.fit", "ocp.polynomials.sets", "ocp.kinematics"} <= set(modules)
    assert "ocp.dynamics" not in modules  # not imported by the cache
    # the parent package's __init__ counts by its text; the names it re-exports (among
    # them ocp.dynamics) are not followed, only the imports of the modules themselves
    assert {"ocp", "ocp.polynomials"} <= set(modules)
    assert "ocp.dynamics" in imported_modules("ocp")  # a package imported by name is followed
    before = code_fingerprint("ocp.polynomials.cache")
    # a change in an imported file changes the fingerprint
    real = Path.read_bytes
    target = _source_path("ocp.polynomials.selection")

    def edited(self: Path) -> bytes:
        return real(self) + (b"# edit\n" if self == target else b"")

    monkeypatch.setattr(Path, "read_bytes", edited)
    assert code_fingerprint("ocp.polynomials.cache") != before


@pytest.mark.parametrize("package", TOOLKIT_PACKAGES)
def test_every_module_has_a_docstring(package):
    import ast

    missing = [
        str(p.relative_to(ROOT))
        for p in (ROOT / package).rglob("*.py")
        if ast.get_docstring(ast.parse(p.read_text())) is None and p.stat().st_size > 0
    ]
    assert not missing, f"modules without a docstring: {missing}"
