"""Rendered movements (issue 25): the camera framed from the model, muscles coloured by
their value, the desired posture drawn over the simulated one, and ``experiments render``
on a result folder made without rendering, with its one-line exit 2 where OpenGL is
missing.

The drawing tests need an OpenGL backend (EGL here and on CI); where none starts they are
skipped with the one-line reason of ``check_gl``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from elbow_movement import ELBOW_RUN, write_elbow_mot
from hypothesis import given
from hypothesis import strategies as st
from test_browser import check_in_chromium

from experiments.cli import main
from experiments.kinds.movement_cmes.options import RenderOptions
from experiments.reporting.render import (
    MovementFrames,
    RenderError,
    check_gl,
    frame_camera,
    key_frames,
    render_frames,
)
from ocp.model import load_model

ROOT = Path(__file__).resolve().parent.parent

ARM = """<mujoco model="render_probe">
  <compiler angle="radian"/>
  <worldbody>
    <body name="upper">
      <geom type="capsule" size="0.03" fromto="0 0 0 0.3 0 0" mass="1"/>
      <site name="origin" pos="0.05 0.05 0"/>
      <body name="lower" pos="0.3 0 0">
        <joint name="elbow" type="hinge" axis="0 0 1" range="-1.2 1.2"/>
        <geom type="capsule" size="0.03" fromto="0 0 0 0.3 0 0" mass="1"/>
        <site name="insertion" pos="0.1 0.04 0"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <spatial name="t_flex" width="0.015"><site site="origin"/><site site="insertion"/></spatial>
  </tendon>
  <actuator>
    <muscle name="flexor" tendon="t_flex" force="100" lengthrange="0.05 0.5"/>
  </actuator>
</mujoco>
"""


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    path = tmp_path_factory.mktemp("render") / "arm.xml"
    path.write_text(ARM)
    return load_model(str(path))


def _gl() -> None:
    try:
        check_gl()
    except RenderError as exc:
        pytest.skip(str(exc))


def test_render_true_or_a_mapping_turns_it_on():
    assert RenderOptions.model_validate(True).enabled
    assert not RenderOptions.model_validate(False).enabled
    assert not RenderOptions().enabled
    options = RenderOptions.model_validate({"video": True})
    assert options.enabled and options.video
    assert not RenderOptions.model_validate({"enabled": False, "video": True}).enabled


@given(st.integers(1, 500), st.integers(2, 16))
def test_key_frames_run_from_the_first_frame_to_the_last(n_time, count):
    frames = key_frames(n_time, count)
    assert frames[0] == 0 and frames[-1] == n_time - 1
    assert len(frames) == len(set(frames)) <= count
    assert frames == sorted(frames)
    if n_time >= count:
        assert len(frames) == count


def test_the_camera_looks_along_the_direction_of_least_motion(arm):
    """The elbow turns about z, so the arm moves in the x-y plane: the camera looks along z
    (its elevation at the +-85 degree clip), at the moving forearm, from far enough away
    to hold it."""
    q = np.linspace(-1.0, 1.0, 21)[:, None]
    camera = frame_camera(arm, q, [0])
    assert abs(camera.elevation) == pytest.approx(85.0)
    assert 0.3 <= camera.lookat[0] <= 0.6 and abs(camera.lookat[2]) < 1e-9
    assert camera.distance > 0.3  # the forearm sweeps a circle of radius 0.3 m


def _pixels(image: np.ndarray) -> dict[str, np.ndarray]:
    """(row, column) of the red, blue and green pixels of an image."""
    r, g, b = (image[..., i].astype(int) for i in range(3))
    masks = {
        "red": (r > 150) & (r > b + 60) & (r > g + 40),
        "blue": (b > 150) & (b > r + 60),
        "green": (g > r + 30) & (g > b + 30),
    }
    return {name: np.argwhere(mask) for name, mask in masks.items()}


def _frames(q_desired: float, q_simulated: float, value: float) -> MovementFrames:
    return MovementFrames(
        time=np.array([0.0]),
        q_desired=np.array([[q_desired]]),
        q_simulated=np.array([[q_simulated]]),
        muscle_values=np.array([[value]]),
        quantity="excitation",
        title="probe",
    )


def test_muscles_are_coloured_by_their_value_and_the_desired_posture_is_drawn(arm):
    _gl()
    camera = frame_camera(arm, np.linspace(-1.0, 1.0, 21)[:, None], [0])

    def draw(q_desired: float, q_simulated: float, value: float) -> dict[str, np.ndarray]:
        frames = _frames(q_desired, q_simulated, value)
        return _pixels(render_frames(arm, frames, [0], (200, 200), camera)[0])

    active, rest = draw(0.0, 0.0, 1.0), draw(0.0, 0.0, 0.0)
    assert len(active["red"]) > 50 and len(active["blue"]) < len(active["red"]) / 10
    assert len(rest["blue"]) > 50 and len(rest["red"]) < len(rest["blue"]) / 10
    # the translucent green forearm is the desired one: it moves with the desired posture
    # and stays where it is when only the simulated posture moves

    def green(q_desired: float, q_simulated: float) -> np.ndarray:
        pixels = draw(q_desired, q_simulated, 0.0)["green"]
        assert len(pixels) > 50
        return pixels.mean(axis=0)

    still = green(0.0, 0.0)
    assert np.linalg.norm(green(0.0, -1.0) - still) < 10
    assert np.linalg.norm(green(1.0, 0.0) - still) > 30
    before = np.array(arm.mj_model.tendon_rgba)
    draw(0.0, 0.0, 1.0)
    np.testing.assert_array_equal(arm.mj_model.tendon_rgba, before)  # the caller's model


def test_a_frame_larger_than_the_offscreen_buffer_is_one_line(arm):
    with pytest.raises(RenderError, match=r"render.size: 5000x5000 .* allowed: up to"):
        render_frames(arm, _frames(0.0, 0.0, 0.0), [0], (5000, 5000))


def test_render_draws_a_folder_made_without_it_and_report_keeps_the_filmstrips(
    rendered_movement, capsys
):
    folder = rendered_movement
    listing = {p.name for p in folder.iterdir()}
    strips = sorted(n for n in listing if n.startswith("filmstrip_") and n.endswith(".png"))
    assert strips == ["filmstrip_elbow_sequential_1.png"]
    assert "filmstrip_elbow_sequential_1.webp" in listing
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["animations"] == ["filmstrip_elbow_sequential_1.webp"]
    assert manifest["timing"]["renders"] == ["filmstrip_seconds", "animation_seconds"]
    assert set(manifest["files"]) >= {*strips, "filmstrip_elbow_sequential_1.webp", "renders.csv"}
    renders = pd.read_parquet(folder / "renders.parquet")
    # elbow.mot is resampled to 100 Hz: its second at 10 frames/s is 11 frames
    assert renders.frames.tolist() == [6] and renders.animation_frames.tolist() == [11]
    report = (folder / "report.md").read_text()
    assert "## The movements, rendered" in report
    assert "(filmstrip_elbow_sequential_1.webp)" in report
    page = (folder / "report.html").read_text()
    assert page.count("data:image/webp;base64,") == 1
    assert "not embedded" not in page
    from PIL import Image

    with Image.open(folder / "filmstrip_elbow_sequential_1.webp") as animation:
        assert animation.is_animated and animation.n_frames == 11
    assert main(["report", str(folder), "--quiet"]) == 0  # the saved config renders again
    assert {p.name for p in folder.iterdir()} == listing


def test_without_opengl_render_is_one_line_exit_2_and_writes_nothing(rendered_movement):
    folder = rendered_movement
    before = {p.name: p.stat().st_mtime_ns for p in folder.iterdir()}
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl"}
    env["PYOPENGL_PLATFORM"] = "osmesa"  # so that EGL cannot load: a machine without it
    done = subprocess.run(
        [sys.executable, "-m", "experiments.cli", "render", str(folder)],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "MUJOCO_GL=egl" in lines[0] and "apt-get install" in lines[0]
    assert {p.name: p.stat().st_mtime_ns for p in folder.iterdir()} == before


def test_an_unknown_mujoco_gl_is_bad_input(monkeypatch, capsys, tmp_path):
    monkeypatch.setenv("MUJOCO_GL", "bogus")
    assert main(["render", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "MUJOCO_GL='bogus'" in err[0] and "allowed: egl" in err[0]


def test_render_of_a_kind_without_movements_names_the_option(tmp_path, capsys):
    _gl()
    folder = tmp_path / "cpg"
    folder.mkdir()
    (folder / "config.yaml").write_text("name: cpg\nkind: cpg_analysis\n")
    (folder / "manifest.json").write_text(
        json.dumps({"toolkit": "inverse-motor-control", "files": []})
    )
    assert main(["render", str(folder)]) == 2
    err = capsys.readouterr().err
    assert "render: kind 'cpg_analysis' has no 'render' option" in err


def test_render_is_not_part_of_the_cases_fingerprint():
    """Turning render on reuses the cached cases: it changes only the report."""
    from experiments.core.config import validate
    from experiments.kinds.movement_cmes.config import Config

    base = {"name": "g", "kind": "movement_cmes"}
    plain = validate(Config, base, "g.yaml").fingerprint()
    drawn = validate(Config, {**base, "render": {"video": True}}, "g.yaml").fingerprint()
    assert plain == drawn
    other = validate(Config, {**base, "stiffness": [1]}, "g.yaml").fingerprint()
    assert other != plain


def test_a_movement_report_with_its_filmstrip_loads_in_chromium(rendered_movement):
    images = check_in_chromium(rendered_movement / "report.html", at_least=5)
    alts = [i["alt"] for i in images]
    assert "filmstrip_elbow_sequential_1" in alts  # the filmstrip figure
    assert "elbow, sequential, 1 x K*" in alts  # the animation


def test_a_frame_the_model_cannot_hold_stops_the_run_before_its_cases(tmp_path, capsys):
    _gl()
    write_elbow_mot(tmp_path)
    text = ELBOW_RUN.replace("name: base", "name: g") + "render: {size: 600}\n"
    (tmp_path / "g.yaml").write_text(text.replace("elbow.mot", str(tmp_path / "elbow.mot")))
    assert main(["run", str(tmp_path / "g.yaml"), "--out", str(tmp_path), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "render.size: 600x600 is larger" in err[0]
    assert not (tmp_path / "g").exists()
