"""The ``polynomials`` kind on models its analyses do not all apply to (issue 23 item 4):
a 1-DOF MJCF with 3 muscles crashed at the structure stage, after all the fitting, with
SciPy's "Cannot calculate a linear regression if all x values are identical"; with 2
muscles, "names: need at least 3 muscles, got 2". An analysis that cannot apply is
skipped with its reason stated in the report, and every other result is kept."""

from __future__ import annotations

import pandas as pd
import pytest

from experiments.cli import main

#: one hinge (the elbow, 0 to 2.2 rad) and three muscles on straight spatial tendons
TINY_MJCF = """<mujoco model="tiny_elbow">
  <compiler angle="radian"/>
  <option timestep="0.002"/>
  <worldbody>
    <body name="upper" pos="0 0 0">
      <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.03" mass="2"/>
      <site name="s_front" pos="0.04 0 -0.05"/>
      <site name="s_back" pos="-0.04 0 -0.05"/>
      <site name="s_side" pos="0.03 0.02 -0.12"/>
      <body name="fore" pos="0 0 -0.3">
        <joint name="elbow" type="hinge" axis="0 1 0" range="0 2.2" limited="true"/>
        <geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.025" mass="1"/>
        <site name="i_front" pos="0.05 0 0.02"/>
        <site name="i_back" pos="-0.02 0 -0.03"/>
        <site name="i_side" pos="0.08 0.01 0.015"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <spatial name="t_flexor"><site site="s_front"/><site site="i_front"/></spatial>
    <spatial name="t_extensor"><site site="s_back"/><site site="i_back"/></spatial>
    <spatial name="t_side"><site site="s_side"/><site site="i_side"/></spatial>
  </tendon>
  <actuator>
    <muscle name="flexor" tendon="t_flexor" force="300" lengthrange="0.05 0.4"/>
    <muscle name="extensor" tendon="t_extensor" force="300" lengthrange="0.05 0.4"/>
    <muscle name="side" tendon="t_side" force="200" lengthrange="0.05 0.4"/>
  </actuator>
</mujoco>"""

CONFIG = (
    "name: tiny\nkind: polynomials\nmodel: @MODEL@\ncache: false\n"
    "sampling: {n_samples: 256, n_test_samples: 128}\n"
    "benchmark_postures: 50\nbenchmark_repeats: 1\n"
)


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "tiny_elbow.xml"
    path.write_text(TINY_MJCF)
    return path


def _run(tmp_path, model, *extra: str):
    (tmp_path / "p.yaml").write_text(CONFIG.replace("@MODEL@", str(model)))
    out = tmp_path / "out"
    code = main(["run", str(tmp_path / "p.yaml"), "--out", str(out), "--quiet", *extra])
    return code, out / "tiny"


def test_one_dof_three_muscles_keeps_the_structure_without_the_terms_regression(
    tmp_path, tiny_model, capsys
):
    code, folder = _run(tmp_path, tiny_model)
    assert code == 0, capsys.readouterr().err
    fits = pd.read_parquet(folder / "fit_summary.parquet")
    assert {"flexor", "extensor", "side"} <= set(fits.muscle)
    assert len(pd.read_parquet(folder / "structure_muscles.parquet")) == 3
    report = (folder / "report.md").read_text()
    assert "Length terms against DOFs: skipped, every muscle spans 1 DOF(s)" in report
    assert "PCA of the 18-dimensional invariants" in report  # the rest of the analysis
    assert not (folder / "structure_terms_vs_dofs.png").exists()
    assert main(["report", str(folder)]) == 0  # rebuilt from the tables alone


def test_two_muscles_skip_the_structure_analysis_with_the_reason(tmp_path, tiny_model, capsys):
    code, folder = _run(tmp_path, tiny_model, "--set", "muscles=[flexor, extensor]")
    assert code == 0, capsys.readouterr().err
    fits = pd.read_parquet(folder / "fit_summary.parquet")
    assert {"flexor", "extensor"} <= set(fits.muscle) and "side" not in set(fits.muscle)
    assert (folder / "benchmark.parquet").is_file()
    assert (folder / "polynomials_exact.json").is_file()
    assert not (folder / "structure_muscles.parquet").exists()
    skipped = pd.read_parquet(folder / "skipped.parquet").to_dict("records")
    reason = "it needs at least 3 muscles (distances, PCA, pair tests); got 2"
    assert skipped == [{"analysis": "structure", "reason": reason}]
    assert f"- structure: skipped, {reason}." in (folder / "report.md").read_text()
