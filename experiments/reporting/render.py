"""Rendered frames of a movement, headless: MuJoCo's offscreen renderer draws the desired
posture (translucent green) over the simulated one (solid), with each muscle's tendon
coloured by its excitation or activation.

The OpenGL backend (``MUJOCO_GL``) is opened by ``experiments.reporting.gl``; the camera,
chosen from the model, is ``experiments.reporting.camera.frame_camera``. Both are
re-exported here.

Public names
------------
``RenderError``, ``gl_backend``, ``open_gl_context``, ``check_gl``, ``offscreen``,
``MovementFrames``, ``frame_camera``,
``render_frames``, ``filmstrip``, ``write_animation``, ``COLOUR_MAP``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from experiments.reporting.camera import frame_camera
from experiments.reporting.gl import RenderError, check_gl, gl_backend, offscreen, open_gl_context
from ocp.model import MusculoskeletalModel

__all__ = [
    "COLOUR_MAP",
    "MovementFrames",
    "RenderError",
    "check_gl",
    "filmstrip",
    "frame_camera",
    "gl_backend",
    "key_frames",
    "offscreen",
    "open_gl_context",
    "render_frames",
    "write_animation",
]

#: the colour map of the muscles, from blue (0) to red (1) as in OpenSim's GUI
COLOUR_MAP = "coolwarm"
#: the desired posture's colour (RGBA): translucent green, apart from bone and muscle
DESIRED_RGBA = (0.25, 0.85, 0.35, 0.3)
#: the headlight of a model without lights of its own (ambient, diffuse), so it is lit
HEADLIGHT = (0.4, 0.7)
#: tendons are drawn this much thinner than the model's width, so the bones show
TENDON_WIDTH = 0.5
#: colour of a muscle without a value (excluded from the problem)
NO_VALUE_RGBA = (0.55, 0.55, 0.55, 1.0)


@dataclass(frozen=True)
class MovementFrames:
    """What is drawn of one solved movement, in the model's DOF and muscle order.

    Attributes
    ----------
    time : (n_t,) s.
    q_desired, q_simulated : (n_t, n_dofs) joint angles (rad or m).
    muscle_values : (n_t, n_muscles) excitation or activation in [0, 1]; NaN for a muscle
        without a value (drawn grey).
    quantity : ``"excitation"`` or ``"activation"``, the colour bar's label.
    title : the filmstrip's title (movement, method, stiffness level).
    """

    time: np.ndarray
    q_desired: np.ndarray
    q_simulated: np.ndarray
    muscle_values: np.ndarray
    quantity: str
    title: str


def _muscle_tendons(mj_model: Any) -> np.ndarray:
    """Per actuator, the tendon it pulls (-1 for an actuator on a joint or a site)."""
    import mujoco

    on_tendon = np.asarray(mj_model.actuator_trntype) == int(mujoco.mjtTrn.mjTRN_TENDON)
    return np.where(on_tendon, np.asarray(mj_model.actuator_trnid)[:, 0], -1)


def render_frames(
    model: MusculoskeletalModel,
    frames: MovementFrames,
    indices: Sequence[int],
    size: tuple[int, int] = (360, 360),
    camera: Any | None = None,
) -> list[np.ndarray]:
    """Draw the frames ``indices`` of ``frames``: the simulated posture solid, its tendons
    coloured by ``frames.muscle_values`` on ``COLOUR_MAP``, and the desired posture
    translucent green over it; the floor, the sky box, shadows and reflections are left out.

    Parameters
    ----------
    model : the model the movement was solved on.
    frames : the movement.
    indices : the time indices to draw.
    size : (width, height) in pixels of each image.
    camera : a ``mujoco.MjvCamera``; default ``frame_camera`` over every frame.

    Returns
    -------
    list of (height, width, 3) uint8 images.

    Raises
    ------
    RenderError
        No OpenGL backend, or ``size`` larger than the model's offscreen buffer.
    """
    import matplotlib
    import mujoco

    m = model.mj_model
    if camera is None:
        postures = np.vstack([frames.q_desired, frames.q_simulated])
        camera = frame_camera(model, postures, model.controlled_index)
    width, height = size
    colours = matplotlib.colormaps[COLOUR_MAP]
    tendons = _muscle_tendons(m)
    tendon_rgba, tendon_width = np.array(m.tendon_rgba), np.array(m.tendon_width)
    headlight = np.array(m.vis.headlight.ambient), np.array(m.vis.headlight.diffuse)
    m.tendon_width[:] *= TENDON_WIDTH  # all restored afterwards: the model is the caller's
    if m.nlight == 0:
        m.vis.headlight.ambient[:], m.vis.headlight.diffuse[:] = HEADLIGHT
    simulated, desired = mujoco.MjData(m), mujoco.MjData(m)
    options, perturbation = mujoco.MjvOption(), mujoco.MjvPerturb()
    scene = mujoco.MjvScene(m, maxgeom=10_000)
    images = []
    try:
        with offscreen(m, width, height) as draw:
            for k in indices:
                simulated.qpos[:], desired.qpos[:] = frames.q_simulated[k], frames.q_desired[k]
                mujoco.mj_fwdPosition(m, simulated)  # the tendons' paths as well
                mujoco.mj_fwdPosition(m, desired)
                values = frames.muscle_values[k]
                rgba = np.where(
                    np.isnan(values)[:, None], NO_VALUE_RGBA, colours(np.nan_to_num(values))
                )
                on = tendons >= 0
                m.tendon_rgba[tendons[on]] = rgba[on]
                mujoco.mjv_updateScene(
                    m, simulated, options, None, camera, mujoco.mjtCatBit.mjCAT_ALL, scene
                )
                for flag in ("mjRND_SHADOW", "mjRND_REFLECTION", "mjRND_SKYBOX"):
                    scene.flags[getattr(mujoco.mjtRndFlag, flag)] = 0
                _hide_world_geoms(m, scene, 0)
                first = scene.ngeom
                mujoco.mjv_addGeoms(
                    m, desired, options, perturbation, mujoco.mjtCatBit.mjCAT_DYNAMIC, scene
                )
                for g in range(first, scene.ngeom):
                    geom = scene.geoms[g]
                    tendon = geom.objtype == int(mujoco.mjtObj.mjOBJ_TENDON)
                    geom.rgba[:] = (0, 0, 0, 0) if tendon else DESIRED_RGBA
                images.append(draw(scene))
    finally:
        m.tendon_rgba[:], m.tendon_width[:] = tendon_rgba, tendon_width
        m.vis.headlight.ambient[:], m.vis.headlight.diffuse[:] = headlight
    return images


def _hide_world_geoms(mj_model: Any, scene: Any, first: int) -> None:
    """Make the geoms of the world body (the floor) invisible in ``scene``."""
    import mujoco

    for g in range(first, scene.ngeom):
        geom = scene.geoms[g]
        if geom.objtype == int(mujoco.mjtObj.mjOBJ_GEOM) and mj_model.geom_bodyid[geom.objid] == 0:
            geom.rgba[3] = 0.0


def key_frames(n_time: int, count: int) -> list[int]:
    """``count`` time indices spread evenly from the first frame to the last."""
    return sorted({int(round(i)) for i in np.linspace(0, n_time - 1, min(count, n_time))})


def filmstrip(images: Sequence[np.ndarray], frames: MovementFrames, indices: Sequence[int]) -> Any:
    """The images as one matplotlib figure: up to four per row, each with its time, the
    colour bar of the muscles, and a title saying what is drawn.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from experiments.reporting.tools import pyplot

    plt = pyplot()
    import matplotlib

    columns = min(4, len(images))
    rows = -(-len(images) // columns)
    height, width = images[0].shape[:2]
    tile = 2.6
    figure, axes = plt.subplots(
        rows,
        columns,
        figsize=(tile * columns * width / height + 0.9, tile * rows + 0.7),
        squeeze=False,
        layout="constrained",
    )
    for ax in axes.flat:
        ax.axis("off")
    for ax, image, k in zip(axes.flat, images, indices, strict=False):
        ax.imshow(image)
        ax.set_title(f"t = {frames.time[k]:.2f} s", fontsize=9)
    mappable = matplotlib.cm.ScalarMappable(
        norm=matplotlib.colors.Normalize(0, 1), cmap=matplotlib.colormaps[COLOUR_MAP]
    )
    figure.colorbar(mappable, ax=axes, shrink=0.8, label=f"muscle {frames.quantity}")
    figure.suptitle(f"{frames.title}: simulated solid, desired translucent green", fontsize=10)
    return figure


def write_animation(images: Sequence[np.ndarray], path: Path, fps: float) -> None:
    """The images as an animated WebP at ``path`` (Pillow, lossy quality 80, looping) at
    ``fps`` frames per second. ``RunContext.add_animation`` calls it on a temporary name
    and moves the file into place."""
    from PIL import Image

    pictures = [Image.fromarray(image) for image in images]
    pictures[0].save(
        path,
        format="WEBP",
        save_all=True,
        append_images=pictures[1:],
        duration=int(round(1000 / fps)),
        loop=0,
        quality=80,
    )
