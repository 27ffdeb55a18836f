"""Muscle-path discontinuities of MuJoCo models (ocp/tendon_paths.py): a tiny MJCF whose
tendon wraps a cylinder with a side site on the wrong side jumps where MuJoCo sends it
the long way round, which is found; with the side site on the path's own side nothing
is; a cylinder without a side site switches sides where the path crosses its axis (a
moment-arm step, L continuous). No OpenSim needed."""

from __future__ import annotations

import math

import pytest

from ocp.model import ModelError, load_model
from ocp.tendon_paths import check_tendon_paths


def tiny(path, side: str | None, low: float = -0.4):
    """One hinge q1 in [low, 1.2] about z; a cylinder of radius 2 cm on its axis; m1's
    tendon from (-0.1, 0.05) on the world to (0.1, 0) on the body over the cylinder,
    with the side site at ``side`` (or none)."""
    site = f'<site name="side" pos="{side}"/>' if side else ""
    attribute = ' sidesite="side"' if side else ""
    path.write_text(
        f"""<mujoco model="tiny_wrap">
  <compiler angle="radian"/>
  <worldbody>
    <geom name="cyl" type="cylinder" size="0.02 0.05"/>
    {site}
    <site name="o" pos="-0.1 0.05 0"/>
    <body name="b1">
      <joint name="q1" type="hinge" axis="0 0 1" range="{low} 1.2" limited="true"/>
      <geom type="sphere" size="0.01" pos="0.1 0 0" mass="1"/>
      <site name="i" pos="0.1 0 0"/>
    </body>
  </worldbody>
  <tendon>
    <spatial name="t1"><site site="o"/><geom geom="cyl"{attribute}/><site site="i"/></spatial>
  </tendon>
  <actuator><muscle name="m1" tendon="t1" force="100" lengthrange="0.1 0.4"/></actuator>
</mujoco>"""
    )
    return load_model(str(path))


def test_a_side_site_on_the_wrong_side_makes_a_jump_that_is_found(tmp_path):
    check = check_tendon_paths(tiny(tmp_path / "wrong.xml", "0.03 0 0"))
    table = check.table()
    assert len(table) == 1
    row = table.iloc[0]
    assert (row.muscle, row.kind, row.dof, row.wrap_object) == ("m1", "length_jump", "q1", "cyl")
    assert row.q == pytest.approx(math.pi / 6, abs=1e-4)  # where OpenSim's +x jumps too
    assert abs(row.jump_mm) > 10


def test_nothing_is_found_with_the_side_site_on_the_paths_side(tmp_path):
    check = check_tendon_paths(tiny(tmp_path / "right.xml", "0 0.03 0"))
    assert check.table().empty and check.dofs == {"m1": ["q1"]}
    active = check.scans["m1"].active[0][:, 0]
    assert active[0] and not active[-1]  # the wrap's onset lies inside the scan


def test_a_side_switch_without_side_site_is_a_moment_arm_step(tmp_path):
    """The straight line crosses the cylinder's axis at tan q1 = -1/2: the path switches
    sides there, L continuous, dL/dq from +r to -r of the cylinder (2 cm)."""
    check = check_tendon_paths(tiny(tmp_path / "none.xml", None, low=-1.0))
    table = check.table()
    assert len(table) == 1
    row = table.iloc[0]
    assert row.kind == "moment_arm_step" and row.wrap_change == "jump"
    assert row.q == pytest.approx(math.atan(-0.5), abs=1e-6)
    assert abs(row.jump_mm) < 1e-3
    assert abs(row.moment_arm_step_mm) == pytest.approx(40.0, rel=0.05)


def test_unknown_names_are_model_errors(tmp_path):
    model = tiny(tmp_path / "right.xml", "0 0.03 0")
    with pytest.raises(ModelError, match="muscles"):
        check_tendon_paths(model, ["nope"])
    with pytest.raises(ModelError, match="hold_dofs"):
        check_tendon_paths(model, hold_dofs=["nope"])


def test_paths_check_scans_an_mjcf_and_repair_refuses_it(tmp_path, capsys):
    import pandas as pd

    from experiments.cli import main

    path = tmp_path / "wrong.xml"
    tiny(path, "0.03 0 0")
    assert main(["--quiet", "paths", "check", str(path), "--out", str(tmp_path / "t")]) == 0
    assert "m1: 1 discontinuity (1 length jump" in capsys.readouterr().out
    assert len(pd.read_parquet(tmp_path / "t" / "discontinuities.parquet")) == 1
    assert main(["--quiet", "paths", "repair", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: model:") and "allowed: an .osim file" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t", "wrong.xml"]
