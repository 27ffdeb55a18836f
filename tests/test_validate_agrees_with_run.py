"""What ``validate`` accepts, ``run`` does not reject before solving (README's promise,
issue 26 item 12), checked on every input case of the bad-input catalogue that fails
before a solve: the rows of ``BAD`` (test_cli.py), ``NAME_CASES`` (test_cli_conventions.py),
``CASES`` and ``REPEATED`` (test_bad_input_catalogue.py) and the runtime cases below, which
``validate`` used to call valid while ``run`` rejected them after loading the model.

For each case ``validate`` and ``run`` give the same verdict: exit 2 and the same one line
(``run`` runs the same checks first, ``experiment_files.load_config``), and ``run``
leaves nothing in ``--out``. The catalogue's other rows are not input a check could see
before solving (a failed solve, a full disk, a killed sweep, Ctrl-C) or are not ``run``'s
(``report``, ``cache``, ``compare``).
"""

from __future__ import annotations

import json
import math
import typing
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from pydantic import BaseModel
from test_bad_input_catalogue import BASE, CASES, REPEATED
from test_cli import BAD
from test_cli_conventions import GRASP, NAME_CASES

from experiments.cli import main
from experiments.core import kinds as registry


def _elbow_files(folder: Path) -> None:
    """On myoelbow (one DOF, r_elbow_flex, 0 to 130 deg): ``elbow.mot`` 0 -> 90 deg -> 0
    in 2 s, ``still.mot`` at 30 deg throughout, ``beyond.mot`` at 200 deg throughout (every
    value outside the range: clipped, it is still)."""
    from ocp.model import load_model
    from ocp.movements import minimum_jerk
    from ocp.movements.joint_angles import write_joint_angles

    model = load_model("myoelbow")
    time = np.arange(0, 21) / 10
    angle = math.radians(90) * minimum_jerk(np.where(time <= 1, time, 2 - time))[0]
    write_joint_angles(folder / "elbow.mot", model, time, angle[:, None], ["r_elbow_flex"])
    still = np.full((time.size, 1), math.radians(30))
    write_joint_angles(folder / "still.mot", model, time, still, ["r_elbow_flex"])
    text = (folder / "still.mot").read_text().splitlines()
    header = text.index("endheader") + 2  # the column names follow endheader
    rows = [f"{line.split()[0]}\t200.0" for line in text[header:]]
    (folder / "beyond.mot").write_text("\n".join([*text[:header], *rows]) + "\n")


def _hand_file(folder: Path) -> None:
    """On myohand_r: ``hand.mot`` moves flexion_r and mcp2_flexion_r by 30 deg."""
    from ocp.model import load_model
    from ocp.movements import minimum_jerk
    from ocp.movements.joint_angles import write_joint_angles

    model = load_model("myohand_r")
    time = np.arange(0, 21) / 10
    angle = math.radians(30) * minimum_jerk(np.where(time <= 1, time, 2 - time))[0]
    both = np.stack([angle, angle], axis=1)
    write_joint_angles(folder / "hand.mot", model, time, both, ["flexion_r", "mcp2_flexion_r"])


ELBOW = (
    "name: el\nkind: movement_cmes\nmodel: myoelbow\nmovements: [elbow.mot]\n"
    "methods: [sequential]\nstiffness: [1]\ndiagnostics: false\n"
)
HAND = (
    "name: ha\nkind: movement_cmes\nmovements: [hand.mot]\nmethods: [sequential]\n"
    "stiffness: [1]\ndiagnostics: false\n"
)

#: (base, --set override, text of the one line): issue 26 item 12, each accepted by
#: validate and rejected by run after loading the model, before solving
RUNTIME = {
    "a file in which no column moves": (
        ELBOW,
        "movements=[still.mot]",
        "field 'movements': still.mot: no column moves",
    ),
    "clip on an all-out-of-range file": (
        ELBOW,
        "movements=[{file: beyond.mot, out_of_range: clip}]",
        "field 'movements': beyond.mot: no column moves",
    ),
    "moving_threshold_pct_rom 100": (
        ELBOW,
        "movements=[{file: elbow.mot, moving_threshold_pct_rom: 100}]",
        "no column moves by more than 100% of its range of motion",
    ),
    "the one DOF of myoelbow held": (
        ELBOW,
        "held_dofs=[r_elbow_flex]",
        "field 'held_dofs': the joint-angle file moves only held or coupled DOFs",
    ),
    "a held DOF the file moves": (
        HAND + "controlled_dofs: [flexion_r]\n",
        "held_dofs=[mcp2_flexion_r]",
        "field 'held_dofs': DOF 'mcp2_flexion_r' is held but movement 'hand' moves it",
    ),
}

#: (id, experiment text, --set items, what the run's line contains, or None)
ALL = [
    *[(f"BAD {k}", text, [], expected) for k, (text, expected) in BAD.items()],
    *[(f"NAME {k}", GRASP, ["--set", o], expected) for k, (o, expected) in NAME_CASES.items()],
    *[(f"CASES {o}", BASE[kind], ["--set", o], expected) for kind, o, expected in CASES],
    *[(f"REPEATED {o}", BASE[kind], ["--set", o], f"field '{f}'") for kind, o, f in REPEATED],
    *[(k, text, ["--set", o], expected) for k, (text, o, expected) in RUNTIME.items()],
]


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("files")
    _elbow_files(folder)
    _hand_file(folder)
    return folder


@pytest.mark.parametrize(
    ("text", "extra", "expected"), [c[1:] for c in ALL], ids=[c[0] for c in ALL]
)
def test_validate_and_run_give_the_same_verdict(
    files, tmp_path, monkeypatch, capsys, text, extra, expected
):
    monkeypatch.chdir(files)
    path = tmp_path / "exp.yaml"
    path.write_text(text)
    validated = main(["validate", str(path), *extra])
    validate_err = capsys.readouterr().err.strip()
    out = tmp_path / "out"
    ran = main(["run", str(path), "--out", str(out), "--quiet", *extra])
    run_err = capsys.readouterr().err.strip()
    assert (validated, ran) == (2, 2), f"validate: {validate_err!r}; run: {run_err!r}"
    assert run_err == validate_err and len(run_err.splitlines()) == 1, (validate_err, run_err)
    assert expected in run_err
    assert not out.exists() or not any(out.iterdir())


# ------------------------------ every name and file field of every kind (issue 23 item 7)

#: str fields that name nothing that must exist: any value the schema takes is fine
NOT_NAMES = {"name", "description", "chunk_dir"}


def _name_fields(model: type[BaseModel], prefix: str = "") -> Iterator[tuple[str, object]]:
    """(dotted field, an unknown value of its type) of every field of ``model`` that names
    something that must exist (a model, DOF, muscle, movement, keyframe, parameter, option
    or file): str and list-of-str fields, and the keys of mappings; not a Literal (the
    schema checks those), not a level (``str | float``: ``any`` or a number)."""
    for name, field in model.model_fields.items():
        annotation = field.annotation
        options = [a for a in (annotation, *typing.get_args(annotation)) if a is not type(None)]
        nested = [a for a in options if isinstance(a, type) and issubclass(a, BaseModel)]
        if nested:
            yield from _name_fields(nested[0], f"{prefix}{name}.")
            continue
        if name in NOT_NAMES:
            continue
        text = str(annotation)
        if ("float" in text and "dict" not in text) or "Literal" in text:
            continue  # levels and numbers; the schema's own choices
        if text.startswith(("dict", "typing.Optional[dict", "dict[str, list[float]] | None")):
            inner = typing.get_args([a for a in options if typing.get_origin(a) is dict][0])[1]
            value = ["nope"] if "str" in str(inner) else [0.0] if "list" in str(inner) else 1
            yield f"{prefix}{name}", {"nope": value}
        elif "list" in text and "str" in text:
            yield f"{prefix}{name}", ["nope"]
        elif "str" in text and "Literal" not in text:
            yield f"{prefix}{name}", "nope"


UNKNOWN = [
    (kind, field, value)
    for kind in registry.kind_names()
    for field, value in _name_fields(registry.kind_module(kind).Config)
]


def test_every_kind_has_a_base_and_its_name_fields_are_found():
    """The cases below cover every kind of the registry, and a kind with a model field
    has it among them (a kind added without a base, or a walk that finds nothing, fails)."""
    assert set(registry.kind_names()) <= set(BASE), set(registry.kind_names()) - set(BASE)
    for kind in registry.kind_names():
        if "model" in registry.kind_module(kind).Config.model_fields:
            assert (kind, "model", "nope") in UNKNOWN, kind


@pytest.mark.parametrize(
    ("kind", "field", "value"), UNKNOWN, ids=[f"{k}.{f}" for k, f, _ in UNKNOWN]
)
def test_validate_rejects_an_unknown_name_in_every_field_of_every_kind(
    tmp_path, capsys, kind, field, value
):
    """``validate ocp_solvers.yaml --set model=nope`` said valid: ocp_solvers and
    opensim_fitter had no ``check()``. Every kind of ``experiments.core.kinds.KINDS`` now
    rejects an unknown name or a missing file in each field that names one, by the field."""
    if kind == "opensim_fitter":
        from ocp.opensim.client import opensim_available

        if not opensim_available():
            pytest.skip("needs OpenSim (the opensim extra) to read the .osim model")
    override = f"{field}={json.dumps(value)}"
    (tmp_path / "exp.yaml").write_text(BASE[kind])
    code = main(["validate", str(tmp_path / "exp.yaml"), "--set", override])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and err.startswith(f"error: --set {override}: "), err
    leaf = field.rsplit(".", 1)[-1]
    assert f"field '{field}" in err or f"{leaf}: " in err, err
