"""What the bundled experiment files' comments offer is accepted (issue 23, item 11): a
value comment ``key: value  # or ALT (then other: VALUE)`` must validate with ALT (and the
companion setting it names) through the one validation pass of ``experiments validate``."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from experiments.core.experiment_files import bundled_experiments, load_config

#: ``key: value  # or alternative`` with an identifier as the alternative, and an optional
#: ``(then key: value`` the alternative needs
OFFER = re.compile(
    r"^(?P<indent> *)(?P<key>\w+): *(?P<value>[\w.]+) +# or (?P<alt>[a-z_][a-z0-9_]*)\b"
    r"(?: *\((?:[^();]*; )?then (?P<then_key>\w+): (?P<then_value>[\w.]+))?"
)


def offers(path: Path) -> list[tuple[int, list[str]]]:
    """(line, --set items) of every alternative a file's comments offer; nested keys get
    their dotted path from the indentation."""
    found, parents = [], []
    for number, line in enumerate(path.read_text().splitlines(), 1):
        match = re.match(r"^( *)(\w+):", line)
        if not match:
            continue
        depth = len(match.group(1)) // 2
        parents = parents[:depth] + [match.group(2)]
        offer = OFFER.match(line)
        if offer is None or offer["alt"] in {"a", "an", "the"}:  # prose ("or a list of")
            continue
        items = [".".join(parents) + f"={offer['alt']}"]
        if offer["then_key"]:
            items.append(".".join(parents[:-1] + [offer["then_key"]]) + f"={offer['then_value']}")
        found.append((number, items))
    return found


CASES = [
    pytest.param(path, line, items, id=f"{path.name}:{line}")
    for path in bundled_experiments()
    for line, items in offers(path)
]


def test_the_comment_parser_finds_nested_offers_and_companions(tmp_path):
    path = tmp_path / "x.yaml"
    path.write_text(
        "kind: k\nkinematics: polynomial   # or exact (MuJoCo; then derivative: central)\n"
        "processing:\n  nan_policy: interpolate  # or reject: left out\n"
        "movements: [all]   # or a list of keys\n"
    )
    assert offers(path) == [
        (2, ["kinematics=exact", "derivative=central"]),
        (4, ["processing.nan_policy=reject"]),
    ]


def test_the_bundled_files_offer_something():
    assert len(CASES) >= 4


@pytest.mark.parametrize("path, line, items", CASES)
def test_every_offered_alternative_validates(path, line, items):
    load_config(path, [f"{item}" for item in items])  # ConfigError names the field
