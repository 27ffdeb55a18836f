"""The README's "From Python" / "Static CMEs" snippets run as written, and say what they
claim: both backends agree, and the batch path gives named activations per posture."""

import re
from pathlib import Path

import numpy as np
import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def _static_blocks() -> list[str]:
    text = README.read_text()
    section = text.split("\n## From Python\n", 1)[1].split("\n## ", 1)[0]
    static = section.split("\n### Static CMEs\n", 1)[1].split("\n### ", 1)[0]
    return re.findall(r"```python\n(.*?)```", static, flags=re.S)


def test_the_readme_has_the_two_static_snippets():
    blocks = _static_blocks()
    assert len(blocks) == 2
    code = [line for line in blocks[0].splitlines() if line.strip()]
    assert len(code) <= 8  # the bound for one problem


@pytest.mark.slow
def test_the_static_snippets_run(capsys):
    first, second = _static_blocks()
    namespace: dict = {}
    exec(compile(first, "README static CME", "exec"), namespace)
    out = capsys.readouterr().out
    assert "clarabel" in out and "osqp" in out
    from solvers.qp import solve_qp

    problem = namespace["problem"]  # the declared problem at the README posture
    a, b = (solve_qp(problem, s).named(problem.muscle_names) for s in ("clarabel", "osqp"))
    np.testing.assert_allclose(a.to_numpy(), b.to_numpy(), rtol=0, atol=1e-10)  # README: ~1e-10
    namespace = {}  # each block runs on its own, as tests/test_readme_snippets.py runs them
    exec(compile(second, "README batch", "exec"), namespace)
    activations = namespace["activations"]
    assert activations.shape == (200, len(problem.muscle_names))
    assert list(activations.columns) == list(problem.muscle_names)
    assert namespace["solution"].success.all()
