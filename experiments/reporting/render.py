"""Rendered frames of a movement, headless: MuJoCo's offscreen renderer draws the desired
posture (translucent green) over the simulated one (solid), with each muscle's tendon
coloured by its excitation or activation.

The OpenGL backend is the one the environment variable ``MUJOCO_GL`` names: ``egl`` (a GPU,
or Mesa's software EGL), ``osmesa`` or ``glfw`` (a display); unset, ``egl`` on a Linux
machine without a display (``gl_backend``). A backend that cannot start is a
``RenderError`` of one line naming the variable and the fix (exit 2 on the command line).

The camera is chosen from the model, not hard-coded for a hand (``frame_camera``): it looks
at the bodies the controlled DOFs move, along the direction in which they move least (so
the movement lies in the picture), from the side away from the model's root body.

Public names
------------
``RenderError``, ``gl_backend``, ``open_gl_context``, ``check_gl``, ``offscreen``,
``MovementFrames``, ``frame_camera``,
``render_frames``, ``filmstrip``, ``write_animation``, ``COLOUR_MAP``.
"""

from __future__ import annotations

import contextlib
import gc
import importlib
import os
import sys
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ocp.errors import InputError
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


class RenderError(InputError):
    """No OpenGL backend could be started, or the frames cannot be drawn as asked."""


_FIX = (
    "set MUJOCO_GL=egl (with an EGL library: apt-get install libegl1) or MUJOCO_GL=osmesa "
    "(apt-get install libosmesa6), or turn render off"
)


#: the modules of MuJoCo's OpenGL backends, by their ``MUJOCO_GL`` names
BACKENDS = {"egl": "mujoco.egl", "osmesa": "mujoco.osmesa", "glfw": "mujoco.glfw"}


def gl_backend() -> str:
    """The OpenGL backend to render with: ``MUJOCO_GL`` when set; otherwise ``egl`` on a
    Linux machine without a display, else ``glfw``.

    The backend is opened here by its own module (``BACKENDS``), not through the one
    ``import mujoco`` chose from the environment as it was then, so a library user who
    imported ``mujoco`` before setting ``MUJOCO_GL`` still gets the backend they set.
    """
    chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
    if chosen:
        return chosen
    headless = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return "egl" if sys.platform.startswith("linux") and headless else "glfw"


def open_gl_context(width: int, height: int) -> Any:
    """An offscreen OpenGL context of ``gl_backend``, made current (free it with
    ``.free()``).

    Raises
    ------
    RenderError
        The backend is not one of ``BACKENDS`` or cannot start: one line naming
        ``MUJOCO_GL`` and the fix.
    """
    backend = gl_backend()
    if backend not in BACKENDS:
        raise RenderError(
            f"render: MUJOCO_GL={backend!r} is not an offscreen backend; allowed: "
            f"{', '.join(BACKENDS)}"
        )
    failure = ""
    with _unraisable_ignored():  # a context that failed half-way complains as it is freed
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error")  # GLFW warns, then fails later, without display
                context = importlib.import_module(BACKENDS[backend]).GLContext(width, height)
                context.make_current()
        except Exception as exc:  # noqa: BLE001 - any failure to start GL has the same fix
            failure = " ".join(str(exc).split())[:160] or type(exc).__name__
        gc.collect()
    if failure:
        raise RenderError(
            f"render: no OpenGL backend for MuJoCo (MUJOCO_GL={backend}: {failure}); {_FIX}"
        )
    return context


@contextlib.contextmanager
def _unraisable_ignored() -> Iterator[None]:
    """Within the block, exceptions raised in ``__del__`` are not printed (the process's
    ``sys.unraisablehook`` is restored after it)."""
    previous, sys.unraisablehook = sys.unraisablehook, lambda unraisable: None
    try:
        yield
    finally:
        sys.unraisablehook = previous


def check_gl() -> str:
    """Start and free one small offscreen context; returns the backend's name.

    Raises
    ------
    RenderError
        As ``open_gl_context``.
    """
    open_gl_context(16, 16).free()
    return gl_backend()


@contextlib.contextmanager
def offscreen(mj_model: Any, width: int, height: int) -> Iterator[Callable[[Any], np.ndarray]]:
    """Within the block, a function that draws a ``mujoco.MjvScene`` of ``mj_model`` into a
    (height, width, 3) uint8 image, on an offscreen buffer of ``gl_backend``."""
    import mujoco

    offscreen_buffer = mj_model.vis.global_
    if width > offscreen_buffer.offwidth or height > offscreen_buffer.offheight:
        raise RenderError(
            f"render.size: {width}x{height} is larger than the model's offscreen buffer "
            f"({offscreen_buffer.offwidth}x{offscreen_buffer.offheight}); allowed: up to that"
        )
    context = open_gl_context(width, height)
    rendering = None
    try:
        rendering = mujoco.MjrContext(mj_model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, rendering)
        rect = mujoco.MjrRect(0, 0, width, height)

        def draw(scene: Any) -> np.ndarray:
            image = np.empty((height, width, 3), dtype=np.uint8)
            mujoco.mjr_render(rect, scene, rendering)
            mujoco.mjr_readPixels(image, None, rect, rendering)
            return np.flipud(image).copy()  # OpenGL's rows run bottom to top

        yield draw
    finally:
        if rendering is not None:
            rendering.free()
        context.free()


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


def _moved_bodies(mj_model: Any, dofs: Sequence[int]) -> list[int]:
    """Bodies moved by ``dofs``: the bodies they belong to and all their descendants."""
    roots = {int(mj_model.dof_bodyid[d]) for d in dofs}
    moved = []
    for body in range(1, mj_model.nbody):
        b = body
        while b > 0 and b not in roots:
            b = int(mj_model.body_parentid[b])
        if b > 0:
            moved.append(body)
    return moved


def frame_camera(
    model: MusculoskeletalModel, postures: np.ndarray, dofs: Sequence[int], margin: float = 1.15
) -> Any:
    """A free camera that keeps the moving part of the model in view over ``postures``.

    It looks at the centre of the geoms of the bodies ``dofs`` move (the centres of the
    faces of their bounding boxes; those that move at least 25% as far as the farthest
    one, so a forearm that only rotates about its axis does not shrink the hand), at a
    distance that fits their bounding sphere, along the hinge axis that moves them most
    (``_hinge_axis``: so the movement lies in the picture, the fingers' flexion seen from
    the side), from the side away from the model's root body.

    Parameters
    ----------
    model : the model.
    postures : (n, n_dofs) postures to keep in view (desired and simulated).
    dofs : indices of the controlled DOFs.
    margin : the bounding sphere is enlarged by this factor.

    Returns
    -------
    mujoco.MjvCamera
    """
    import mujoco

    m = model.mj_model
    bodies = _moved_bodies(m, dofs)
    geoms = [g for g in range(m.ngeom) if int(m.geom_bodyid[g]) in set(bodies)]
    if not geoms:
        raise RenderError("render: the controlled DOFs move no geometry to look at")
    data = mujoco.MjData(m)
    aabb = np.asarray(m.geom_aabb)[geoms]  # each geom's box in its own frame: centre, half
    directions = np.vstack([np.eye(3), -np.eye(3)])
    faces = aabb[:, None, :3] + directions[None] * aabb[:, None, 3:]  # (geom, face, xyz)
    points = np.array([_surface(m, data, q, geoms, faces) for q in postures])
    points = points.reshape(len(postures), -1, 3)
    travel = np.ptp(points, axis=0).max(axis=1)
    keep = travel >= 0.25 * travel.max() if travel.max() > 0 else np.ones(len(travel), bool)
    cloud = points[:, keep].reshape(-1, 3)
    centre = 0.5 * (cloud.min(axis=0) + cloud.max(axis=0))
    radius = float(np.max(np.linalg.norm(cloud - centre, axis=1)))
    view = _hinge_axis(m, data, np.asarray(postures), dofs, faces, geoms)
    data.qpos[:] = postures[0]
    mujoco.mj_kinematics(m, data)
    away = centre - (data.xpos[1] if m.nbody > 1 else np.zeros(3))  # from the root body
    if np.dot(view, away) > 0:
        view = -view  # the camera sits at centre - distance * view: beyond the moving part
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = centre
    fovy = np.radians(float(m.vis.global_.fovy))
    camera.distance = margin * max(radius, 1e-3) / np.sin(fovy / 2)
    camera.azimuth = float(np.degrees(np.arctan2(view[1], view[0])))
    camera.elevation = float(np.clip(np.degrees(np.arcsin(np.clip(view[2], -1, 1))), -85, 85))
    return camera


def _surface(m: Any, data: Any, q: np.ndarray, geoms: Sequence[int], faces: np.ndarray):
    """(geom, face, xyz): the world positions of ``faces`` (points in each geom's frame) of
    ``geoms`` at posture ``q`` (``data`` is overwritten)."""
    import mujoco

    data.qpos[:] = q
    mujoco.mj_kinematics(m, data)
    frames = data.geom_xmat[geoms].reshape(-1, 3, 3)
    return data.geom_xpos[geoms][:, None] + np.einsum("gab,gfb->gfa", frames, faces)


def _hinge_axis(
    m: Any,
    data: Any,
    postures: np.ndarray,
    dofs: Sequence[int],
    faces: np.ndarray,
    geoms: Sequence[int],
) -> np.ndarray:
    """The unit direction most aligned with the hinge axes of ``dofs``, each weighted by
    how far it alone moves the geoms (its range in ``postures``, from their mean): the
    principal eigenvector of sum_i w_i^2 a_i a_i^T, so opposite axes count alike. A DOF
    that is not a hinge (a slide) counts for nothing; with none, the vertical."""
    import mujoco

    mean = postures.mean(axis=0)

    def surface(q: np.ndarray) -> np.ndarray:
        return _surface(m, data, q, geoms, faces)

    weights = np.zeros((3, 3))
    for d in dofs:
        joint = int(m.dof_jntid[d])
        if int(m.jnt_type[joint]) != int(mujoco.mjtJoint.mjJNT_HINGE):
            continue
        low, high = mean.copy(), mean.copy()
        low[d], high[d] = postures[:, d].min(), postures[:, d].max()
        travel = float(np.max(np.linalg.norm(surface(high) - surface(low), axis=-1)))
        surface(mean)
        axis = np.array(data.xaxis[joint])
        weights += travel**2 * np.outer(axis, axis)
    if not np.any(weights):
        return np.array([0.0, 0.0, -1.0])
    return np.linalg.eigh(weights)[1][:, -1]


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
