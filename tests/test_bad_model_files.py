"""Bad model files, MJCF and OpenSim ``.osim`` (issue 26 items 11, 13 and 14): each is bad
input, one line naming the file and the reason in full, exit 2, from ``validate`` as from
``run``; nothing is written. Before, a broken MJCF said "XML parse error 6:" and nothing
more, a motor actuator gave "Parameter value must be real.", an MJCF with nested includes
failed by a relative path, ``validate`` said "valid" for any ``.osim`` file, and ``run``
called a broken ``.osim`` an internal error cut at "Xml.cpp:106:"."""

from __future__ import annotations

import os

import pytest

from experiments.cli import main
from ocp.opensim import AAH_MODEL
from ocp.opensim.client import opensim_available

needs_opensim = pytest.mark.skipif(
    not opensim_available(), reason="opensim is not installed (pip install '.[opensim]')"
)

MOVEMENT = "name: mv\nkind: movement_cmes\nmovements: [grasp]\nstiffness: [1]\n"
POLYNOMIALS = "name: po\nkind: polynomials\n"

#: a 1-DOF MJCF body with two tendon muscles, split over nested includes below
_BODY = """<mujoco>
  <worldbody>
    <body name="upper">
      <geom type="capsule" size="0.02" fromto="0 0 0 0 0 -0.3" mass="1"/>
      <site name="s0" pos="0.03 0 -0.05"/>
      <site name="s2" pos="-0.03 0 -0.05"/>
      <body name="lower" pos="0 0 -0.3">
        <joint name="elbow" type="hinge" axis="0 1 0" range="-1 1" limited="true"/>
        <geom type="capsule" size="0.02" fromto="0 0 0 0 0 -0.3" mass="1"/>
        <site name="s1" pos="0.03 0 -0.05"/>
        <site name="s3" pos="-0.03 0 -0.05"/>
      </body>
    </body>
  </worldbody>
  <include file="tendons.xml"/>
</mujoco>
"""
_TENDONS = """<mujoco>
  <tendon>
    <spatial name="t0"><site site="s0"/><site site="s1"/></spatial>
    <spatial name="t1"><site site="s2"/><site site="s3"/></spatial>
  </tendon>
  <actuator>
    <muscle name="m0" tendon="t0"/>
    <muscle name="m1" tendon="t1"/>
  </actuator>
</mujoco>
"""


def _validate(tmp_path, capsys, base: str, *overrides: str) -> tuple[int, str]:
    (tmp_path / "exp.yaml").write_text(base)
    argv = ["validate", str(tmp_path / "exp.yaml")]
    for override in overrides:
        argv += ["--set", override]
    code = main(argv)
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) <= 1, lines
    return code, lines[0] if lines else ""


def _run(tmp_path, capsys, base: str, *overrides: str) -> tuple[int, str]:
    (tmp_path / "exp.yaml").write_text(base)
    argv = ["run", str(tmp_path / "exp.yaml"), "--out", str(tmp_path / "out"), "--quiet"]
    for override in overrides:
        argv += ["--set", override]
    code = main(argv)
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    assert not (tmp_path / "out").exists()
    return code, lines[0]


def test_an_mjcf_with_nested_includes_loads_by_a_relative_path(tmp_path, monkeypatch):
    """MuJoCo 3 doubled a nested include's folder onto a relative main path
    ('inc/parts/inc/parts/tendons.xml'); the model is compiled by its absolute path."""
    from ocp.model import load_model

    parts = tmp_path / "inc" / "parts"
    parts.mkdir(parents=True)
    (tmp_path / "inc" / "model.xml").write_text(
        '<mujoco model="nested">\n  <include file="parts/body.xml"/>\n</mujoco>\n'
    )
    (parts / "body.xml").write_text(_BODY)
    (parts / "tendons.xml").write_text(_TENDONS)
    monkeypatch.chdir(tmp_path)
    by_absolute = load_model(str(tmp_path / "inc" / "model.xml"))
    by_relative = load_model("inc/model.xml")
    assert by_relative.muscle_names == by_absolute.muscle_names == ["m0", "m1"]
    assert by_relative.name == "inc/model.xml"  # the name stays the path as given


BROKEN_MJCF = {
    # the reason whole: the first line alone was "XML parse error 14:"
    "malformed XML": (
        "<mujoco>\n<worldbody><body></worldbody>",
        "MJCF file 'm.xml': XML parse error 14: Error=XML_ERROR_MISMATCHED_ELEMENT",
    ),
    "empty": ("", "MJCF file 'm.xml': ParseXML: empty file"),
    # was: "Parameter value must be real." after three RuntimeWarnings
    "a motor, not a muscle": (
        '<mujoco><worldbody><body><joint name="j" range="0 1" limited="true"/>'
        '<geom size="0.1"/></body></worldbody><actuator><motor name="drive" joint="j"/>'
        "</actuator></mujoco>",
        "'m.xml': actuator 'drive' is not a muscle; allowed: a model whose actuators are all "
        "muscles",
    ),
    "no actuator": (
        '<mujoco><worldbody><body><joint name="j" range="0 1" limited="true"/>'
        '<geom size="0.1"/></body></worldbody></mujoco>',
        "'m.xml' has no actuators; allowed: a model whose actuators are muscles",
    ),
}


@pytest.mark.parametrize("case", sorted(BROKEN_MJCF))
def test_a_broken_mjcf_is_one_line_with_the_whole_reason(tmp_path, capsys, monkeypatch, case):
    text, expected = BROKEN_MJCF[case]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "m.xml").write_text(text)
    code, line = _validate(tmp_path, capsys, MOVEMENT, "model=m.xml")
    assert code == 2 and line.startswith("error: --set model=m.xml: field 'model': "), line
    assert expected in line, line


def test_an_mjcf_fifo_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    os.mkfifo(tmp_path / "pipe.xml")
    code, line = _validate(tmp_path, capsys, MOVEMENT, "model=pipe.xml")
    assert code == 2 and "field 'model': MJCF file 'pipe.xml' is not a regular file" in line


#: (file text, what the one line says after "field 'model': OpenSim file 'm.osim' ")
BROKEN_OSIM = {
    "not XML": (
        "<OpenSimDocument><Model name='x'><BodySet>",
        "cannot be loaded: std::exception in 'OpenSim::Model::Model(std::string const &)': "
        "SimTK Exception thrown at Xml.cpp:106: Error detected by Simbody method "
        "Xml::readFromFile(): Failed to load the Xml file",
    ),
    "empty": ("", "with error 'Error document empty. (line=0, col=0)'"),
    "plain text": ("hello world\n", "Xml::Element::getAs(): The given Node was not an Element"),
    # was: "zero-size array to reduction operation" mid-run
    "no muscles": (
        '<?xml version="1.0" encoding="UTF-8" ?>\n<OpenSimDocument Version="40000">\n'
        '<Model name="nomuscles">\n</Model>\n</OpenSimDocument>\n',
        "has no muscles (no PathActuator in its ForceSet); allowed: a model with at least one",
    ),
}


@needs_opensim
@pytest.mark.parametrize("case", sorted(BROKEN_OSIM))
def test_validate_reads_an_osim_model_and_names_the_reason(tmp_path, capsys, monkeypatch, case):
    text, expected = BROKEN_OSIM[case]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "m.osim").write_text(text)
    code, line = _validate(tmp_path, capsys, POLYNOMIALS, "model=m.osim")
    assert code == 2, line
    assert line.startswith("error: --set model=m.osim: field 'model': OpenSim file 'm.osim' ")
    assert expected in line, line


@needs_opensim
def test_validate_checks_the_names_of_an_osim_model(tmp_path, capsys):
    for override, expected in (
        ("model=/nope.osim", "field 'model': OpenSim file '/nope.osim' does not exist"),
        ("muscles=[NOPE]", "field 'muscles': unknown muscle 'NOPE'; allowed: RA_DELT1,"),
        ("sampling.hold_dofs=[NOPE]", "field 'sampling.hold_dofs': unknown dof 'NOPE'"),
    ):
        overrides = [f"model={AAH_MODEL}", override] if "model=" not in override else [override]
        code, line = _validate(tmp_path, capsys, POLYNOMIALS, *overrides)
        assert code == 2 and expected in line, line
    code, line = _validate(tmp_path, capsys, POLYNOMIALS, f"model={AAH_MODEL}")
    assert code == 0, line


@needs_opensim
def test_run_of_a_broken_osim_is_bad_input_not_an_internal_error(tmp_path, capsys, monkeypatch):
    """The worker's load failure comes back as bad input (exit 2) with the reason whole,
    also where validate is not in the way (the library call ``load_osim``)."""
    from ocp.model import ModelError
    from ocp.opensim import load_osim

    monkeypatch.chdir(tmp_path)
    (tmp_path / "m.osim").write_text(BROKEN_OSIM["not XML"][0])
    code, line = _run(tmp_path, capsys, POLYNOMIALS, "model=m.osim")
    assert code == 2 and "(Required condition 'loadOK' was not met.)" in line, line
    with pytest.raises(ModelError, match="Error reading Element value"):
        load_osim(tmp_path / "m.osim")


def test_an_osim_model_without_the_opensim_extra_is_bad_input(tmp_path, capsys, monkeypatch):
    """Asking for an ``.osim`` model where opensim is not installed is the user's setup to
    fix (exit 2, with the pip line), not an internal error."""
    from ocp.opensim import client

    monkeypatch.setenv("IMC_OPENSIM_PYTHON", "/bin/false")  # an interpreter without opensim
    monkeypatch.setattr(client, "_SHARED", None)
    code, line = _validate(tmp_path, capsys, POLYNOMIALS, f"model={AAH_MODEL}")
    assert code == 2, line
    assert "field 'model': opensim is not installed in /bin/false; pip install" in line


@needs_opensim
def test_an_osim_hold_dof_message_names_the_file_as_given(tmp_path):
    """Issue 26 item 14: the message named only the file's basename."""
    from ocp.model import ModelError
    from ocp.opensim import load_osim

    with pytest.raises(ModelError) as caught:
        load_osim(str(AAH_MODEL), held_dofs=["NOPE"])
    assert str(caught.value).startswith(f"hold_dofs: 'NOPE' is not a DOF of '{AAH_MODEL}'; ")


def test_an_input_file_that_is_a_fifo_is_refused(tmp_path):
    """Issue 26 item 10, beyond movement files: a FIFO as a polynomial file or an EMG
    recording would hang the read; it is refused by its field."""
    from ocp.input_files import InputFileError, read_csv_file, read_text_file

    os.mkfifo(tmp_path / "pipe")
    for read, field in ((read_text_file, "polynomial_file"), (read_csv_file, "recordings")):
        with pytest.raises(InputFileError) as caught:
            read(tmp_path / "pipe", field)
        assert str(caught.value) == (
            f"{field}: {tmp_path / 'pipe'}: not a regular file (a FIFO, folder or device)"
        )
