"""MuJoCo's OpenGL backend for offscreen drawing, chosen by ``MUJOCO_GL`` and opened
headless: ``egl`` (a GPU, or Mesa's software EGL), ``osmesa`` or ``glfw`` (a display);
unset, ``egl`` on a Linux machine without a display (``gl_backend``). A backend that cannot
start is a ``RenderError`` of one line naming the variable and the fix (exit 2 on the
command line).
"""

from __future__ import annotations

import contextlib
import gc
import importlib
import os
import sys
import warnings
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from ocp.errors import InputError

__all__ = [
    "BACKENDS",
    "RenderError",
    "check_frame_size",
    "check_gl",
    "gl_backend",
    "offscreen",
    "open_gl_context",
]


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


def check_frame_size(mj_model: Any, width: int, height: int) -> None:
    """Raise a one-line ``RenderError`` (``render.size``) when a frame is larger than the
    model's offscreen buffer (``<visual><global offwidth offheight>``)."""
    buffer = mj_model.vis.global_
    if width > buffer.offwidth or height > buffer.offheight:
        raise RenderError(
            f"render.size: {width}x{height} is larger than the model's offscreen buffer "
            f"({buffer.offwidth}x{buffer.offheight}); allowed: up to that"
        )


@contextlib.contextmanager
def offscreen(mj_model: Any, width: int, height: int) -> Iterator[Callable[[Any], np.ndarray]]:
    """Within the block, a function that draws a ``mujoco.MjvScene`` of ``mj_model`` into a
    (height, width, 3) uint8 image, on an offscreen buffer of ``gl_backend``."""
    import mujoco

    check_frame_size(mj_model, width, height)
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
