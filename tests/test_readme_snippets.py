"""Every ```python block under the README's "## From Python" heading runs, each in a fresh
namespace (all subsections: a snippet added to the README is tested without editing this
file), and the first number it prints equals the first number of the ```text block the
README shows under it (to 1e-3 relative), so a snippet that runs but prints a wrong
result fails. A block whose subsection is in ``SLOW`` (it takes more than 20 s) carries the
slow marker."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
SECTION = "## From Python"
SLOW: set[str] = set()  # subsection titles whose snippets take more than 20 s
#: a printed decimal number (not a digit inside a name such as FDS2_r, nor an int)
NUMBER = re.compile(r"(?<![\w.])[-+]?\d+\.\d+(?:[eE][-+]?\d+)?(?![\w.])")


def python_blocks(text: str) -> list[tuple[str, str]]:
    """(subsection title, code) of every ```python block of the "## From Python" section,
    in order; the section ends at the next level-2 heading."""
    start = text.find(f"\n{SECTION}\n")
    if start < 0:
        raise ValueError(f"README.md: no {SECTION!r} heading")
    body = text[start + 1 :]
    end = re.search(r"^## ", body[len(SECTION) :], flags=re.M)
    body = body[: len(SECTION) + end.start()] if end else body
    blocks, title = [], SECTION.lstrip("#").strip()
    for part in re.split(r"^(###+ .*)$", body, flags=re.M):
        if re.match(r"^###+ ", part):
            title = part.lstrip("#").strip()
            continue
        blocks += [
            (title, code) for code in re.findall(r"^```python\n(.*?)^```$", part, re.S | re.M)
        ]
    return blocks


def stated_outputs(text: str) -> list[str]:
    """The ```text block the README shows under each ```python block of the section (what
    the snippet prints), in the order of ``python_blocks``; "" where there is none before
    the next python block."""
    start = text.find(f"\n{SECTION}\n")
    body = text[start + 1 :]
    end = re.search(r"^## ", body[len(SECTION) :], flags=re.M)
    body = body[: len(SECTION) + end.start()] if end else body
    parts = re.split(r"^```python\n.*?^```$", body, flags=re.S | re.M)[1:]
    found = [re.search(r"^```text\n(.*?)^```$", part, re.S | re.M) for part in parts]
    return [m.group(1) if m else "" for m in found]


def first_number(text: str) -> float | None:
    """The first printed decimal number of ``text`` (``NUMBER``), or None."""
    match = NUMBER.search(text)
    return float(match.group()) if match else None


def test_the_extractor_finds_every_block_of_the_section_and_nothing_else():
    text = (
        "# t\n\n## Before\n\n```python\nraise SystemExit\n```\n\n"
        "## From Python\n\nintro\n\n```python\na = 1\n```\n\n### Static CMEs\n\n"
        "```python\nb = 2\n```\n\n```bash\nls\n```\n\n### Movements\n\n```python\nc = 3\n```\n\n"
        "## After\n\n```python\nraise SystemExit\n```\n"
    )
    assert python_blocks(text) == [
        ("From Python", "a = 1\n"),
        ("Static CMEs", "b = 2\n"),
        ("Movements", "c = 3\n"),
    ]


def test_stated_outputs_pair_each_snippet_with_the_text_block_under_it():
    text = (
        "## From Python\n\n```python\nprint(0.25)\n```\n\nIt prints:\n\n```text\n0.25\n```\n"
        "\n```python\nx = 1\n```\n\n```python\nprint('FDS2_r', 3, 1.5e-07)\n```\n"
        "\n```text\nFDS2_r 3 1.5e-07\n```\n\n## After\n\n```text\n9.0\n```\n"
    )
    assert stated_outputs(text) == ["0.25\n", "", "FDS2_r 3 1.5e-07\n"]
    assert [first_number(t) for t in stated_outputs(text)] == [0.25, None, 1.5e-07]


BLOCKS = python_blocks(README.read_text())
STATED = stated_outputs(README.read_text())


def test_the_readme_has_the_movement_snippet_within_ten_lines():
    movements = [code for title, code in BLOCKS if title == "Movements"]
    assert len(movements) == 1
    lines = [line for line in movements[0].splitlines() if line.strip()]
    assert len(lines) <= 10, f"{len(lines)} lines"
    assert "Config" not in movements[0]  # no experiment config


@pytest.mark.parametrize(
    "title, code, stated",
    [
        pytest.param(
            title,
            code,
            stated,
            marks=[pytest.mark.slow] if title in SLOW else [],
            id=f"{i}-{title}",
        )
        for i, ((title, code), stated) in enumerate(zip(BLOCKS, STATED, strict=True))
    ],
)
def test_readme_snippet_runs(title, code, stated, capsys):
    exec(compile(code, f"README.md ({title})", "exec"), {"__name__": "__readme__"})
    printed = capsys.readouterr().out
    want = first_number(stated)
    assert want is not None, f"README ({title}): no ```text block with a number under it"
    got = first_number(printed)
    assert got is not None and math.isclose(got, want, rel_tol=1e-3), (
        f"README ({title}) states {want}, the snippet printed {got}:\n{printed}"
    )
