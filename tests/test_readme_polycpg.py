"""The README's "From Python" snippets of the polynomials and the CPG run as written."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def snippet(heading: str) -> str:
    """The first ```python block after the Markdown heading ``heading`` (any level)."""
    text = README.read_text()
    start = re.search(rf"^#+ {re.escape(heading)}\s*$", text, flags=re.MULTILINE)
    assert start, f"README: no heading {heading!r}"
    block = re.search(r"```python\n(.*?)```", text[start.end() :], flags=re.DOTALL)
    assert block, f"README: no python block after {heading!r}"
    return block.group(1)


# Polynomials: 6 lines and the print whose number tests/test_readme_snippets.py checks
@pytest.mark.parametrize(("heading", "max_lines"), [("Polynomials", 7), ("CPG", 6)])
def test_snippet_is_short(heading: str, max_lines: int) -> None:
    code = [line for line in snippet(heading).splitlines() if line.strip()]
    assert len(code) <= max_lines


def test_polynomials_snippet_fits_and_matches_exact_kinematics(tmp_path, monkeypatch) -> None:
    import numpy as np

    from ocp.kinematics import ExactKinematics

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    scope: dict = {}
    exec(compile(snippet("Polynomials"), "README:Polynomials", "exec"), scope)
    pset, hand = scope["pset"], scope["hand"]
    assert pset.muscle_names == ["FCR_r", "EDC3_r", "OP_r"]
    lengths, moment_arms = scope["lengths"], scope["moment_arms"]
    assert lengths.shape == (3,) and moment_arms.shape == (3, hand.n_dofs)
    exact_lengths, _ = ExactKinematics(hand).at(hand.neutral_posture)
    index = [hand.muscle_names.index(m) for m in pset.muscle_names]
    # a coarse fit, yet within a millimetre of MuJoCo's lengths at the neutral posture
    np.testing.assert_allclose(lengths, np.asarray(exact_lengths)[index], atol=1e-3)


def test_cpg_snippet_finds_a_validated_fit(capsys) -> None:
    scope: dict = {}
    exec(compile(snippet("CPG"), "README:CPG", "exec"), scope)
    runs, fitted = scope["route"].runs, scope["fitted"]
    assert len(runs) == 2 and runs.valid.any()
    best = runs[runs.valid & runs.stable].validated_jc.min()
    assert scope["cost_jc"](fitted).total == pytest.approx(best, rel=1e-6)
    assert "validated_jc" in capsys.readouterr().out
