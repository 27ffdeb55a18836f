"""A clone is self-contained: no references outside the repository, and every spec citation
("docs/spec.md, section N" or "spec section N") names a section that docs/spec.md has."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "docs" / "spec.md"
SELF = "tests/test_self_contained.py"  # its own examples of bad citations are not checked

# Built from pieces so that this file does not match itself.
FORBIDDEN = ("../" + "shared", "SPEC" + ".md")
# The old citation forms ("SPEC section 2", "SPEC eq. 3-8", "SPEC 3", "SPEC CP step 1").
OLD_CITATION = re.compile(r"\b" + "SPEC" + r"\b(?!_)")

_NUMBER = r"\d+(?:\.\d+)*"
HEADING = re.compile(rf"^#{{2,4}}\s+({_NUMBER})\.?\s", re.MULTILINE)
CITATION = re.compile(
    rf"(?:docs/spec\.md,?|\bspec)\s+sections?\s+({_NUMBER}(?:\s*(?:,|-|and)\s*{_NUMBER})*)"
)


def tracked_text_files() -> dict[str, str]:
    """Tracked files outside .ci/, as text (binary files are left out)."""
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    names = subprocess.run(
        ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True, text=True
    ).stdout.split("\0")
    out = {}
    for name in filter(None, names):
        path = ROOT / name
        if name.startswith(".ci/") or not path.is_file():
            continue
        try:
            out[name] = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
    return out


def spec_sections(text: str) -> set[str]:
    """Section numbers of the numbered headings ("## 2. ...", "### 2.5 ...")."""
    return set(HEADING.findall(text))


def cited_sections(text: str) -> list[str]:
    """Every section number a spec citation names, lists and ranges expanded to their ends."""
    out = []
    for group in CITATION.findall(text):
        out.extend(re.findall(_NUMBER, group))
    return out


def missing_sections(text: str, sections: set[str]) -> list[str]:
    return [s for s in cited_sections(text) if s not in sections]


def test_no_reference_outside_the_repository() -> None:
    offenders = [
        f"{name}:{lineno}: {line.strip()}"
        for name, text in tracked_text_files().items()
        for lineno, line in enumerate(text.splitlines(), 1)
        if any(f in line for f in FORBIDDEN)
    ]
    assert not offenders, "references a clone cannot follow:\n" + "\n".join(offenders)


def test_no_old_spec_citations() -> None:
    offenders = [
        f"{name}:{lineno}: {line.strip()}"
        for name, text in tracked_text_files().items()
        if name != SELF
        for lineno, line in enumerate(text.splitlines(), 1)
        if OLD_CITATION.search(line)
    ]
    assert not offenders, "cite docs/spec.md, section N instead:\n" + "\n".join(offenders)


def test_spec_has_the_four_top_sections() -> None:
    sections = spec_sections(SPEC.read_text(encoding="utf-8"))
    assert {"0", "1", "2", "3"} <= sections
    assert {"2.1", "2.5", "3.2"} <= sections


def test_every_spec_citation_names_an_existing_section() -> None:
    sections = spec_sections(SPEC.read_text(encoding="utf-8"))
    files = tracked_text_files()
    bad = {
        name: missing
        for name, text in files.items()
        if name != SELF and (missing := missing_sections(text, sections))
    }
    assert not bad, f"citations of sections docs/spec.md does not have: {bad}"
    n_cited = sum(len(cited_sections(text)) for text in files.values())
    assert n_cited >= 50, f"only {n_cited} spec citations found; is the pattern still right?"


def test_the_checks_catch_bad_input() -> None:
    sections = spec_sections("## 0. Model\n### 0.3 Signs\n## 2. Neuromechanics\n### 2.5 K\n")
    assert sections == {"0", "0.3", "2", "2.5"}
    text = (
        "see docs/spec.md, section 2.5, and (spec section 0.3); docs/spec.md,\n"
        "    section 7 and spec sections 2.5, 9.1"
    )
    assert cited_sections(text) == ["2.5", "0.3", "7", "2.5", "9.1"]
    assert missing_sections(text, sections) == ["7", "9.1"]
    assert OLD_CITATION.search("(SPEC 3)") and OLD_CITATION.search("SPEC section 2")
    assert not OLD_CITATION.search("myo_sim.FRAGMENT_SPEC_BUILDERS")
