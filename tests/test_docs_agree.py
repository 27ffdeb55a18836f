"""README says what CI does and what the cache holds (issue 23, item 11): its install
command installs the extras .ci/run installs, and its cache list names every cache kind."""

from __future__ import annotations

import re
from pathlib import Path

from ocp.native.cache import CACHE_KINDS

ROOT = Path(__file__).resolve().parent.parent


def extras(text: str) -> list[set[str]]:
    """The extras of every ``pip install -e '.[a,b]'`` in ``text``."""
    return [
        {e.strip() for e in m.split(",")}
        for m in re.findall(r"pip install[^\n]*?-e\s+'?\.\[([\w,\s-]+)\]'?", text)
    ]


def test_the_readme_installs_what_ci_installs():
    ci = extras((ROOT / ".ci" / "run").read_text())
    readme = extras((ROOT / "README.md").read_text())
    assert ci and readme, (ci, readme)
    assert all(r == ci[0] for r in readme), f"README installs {readme}, CI installs {ci[0]}"


def test_the_readme_cache_list_names_every_kind():
    text = (ROOT / "README.md").read_text()
    block = text[text.index("**The cache.**") :]
    block = block[: block.index("\n\n")]
    missing = [kind for kind in CACHE_KINDS if f"`{kind}`" not in block]
    assert not missing, f"README's cache list leaves out {missing}"
