"""Every ```python block under the README's "## From Python" heading runs, each in a fresh
namespace (all subsections: a snippet added to the README is tested without editing this
file). A block whose subsection is in ``SLOW`` (it takes more than 20 s) carries the slow
marker."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
SECTION = "## From Python"
SLOW: set[str] = set()  # subsection titles whose snippets take more than 20 s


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


BLOCKS = python_blocks(README.read_text())


def test_the_readme_has_the_movement_snippet_within_ten_lines():
    movements = [code for title, code in BLOCKS if title == "Movements"]
    assert len(movements) == 1
    lines = [line for line in movements[0].splitlines() if line.strip()]
    assert len(lines) <= 10, f"{len(lines)} lines"
    assert "Config" not in movements[0]  # no experiment config


@pytest.mark.parametrize(
    "title, code",
    [
        pytest.param(
            title, code, marks=[pytest.mark.slow] if title in SLOW else [], id=f"{i}-{title}"
        )
        for i, (title, code) in enumerate(BLOCKS)
    ],
)
def test_readme_snippet_runs(title, code):
    exec(compile(code, f"README.md ({title})", "exec"), {"__name__": "__readme__"})
