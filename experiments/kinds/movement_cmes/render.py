"""Rendered frames of ``movement_cmes`` results: a filmstrip per detail movement x method x
stiffness level, and an optional animation, drawn from the saved ``trajectories`` and
``cmes`` tables alone (``experiments render DIR`` renders a folder made before this
existed). The drawing is ``experiments.reporting.render``; this module picks the cases,
builds each one's ``MovementFrames`` and writes the figures, the animations and the
``renders`` table.
"""

from __future__ import annotations

import re
import time
from functools import partial
from typing import Any

import numpy as np
import pandas as pd

from experiments.core.context import RunContext
from experiments.kinds.movement_cmes.options import RenderOptions
from experiments.reporting.render import (
    COLOUR_MAP,
    MovementFrames,
    filmstrip,
    frame_camera,
    gl_backend,
    key_frames,
    render_frames,
    write_animation,
)
from experiments.reporting.tools import md_table
from ocp.model import MusculoskeletalModel

__all__ = ["case_frames", "render_cases"]

#: the ``cmes`` column drawn for each ``colour_by``: the CME, or the activation the forward
#: simulation reached (what moved the simulated posture)
COLUMN = {"excitation": "excitation", "activation": "simulated_activation"}


def _slug(*parts: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", "_".join(parts)).strip("_")


def _pivot(rows: pd.DataFrame, column: str, index: str, names: list[str]) -> np.ndarray:
    """(n_t, len(names)) of ``column`` in ``names`` order; NaN where a name has no rows."""
    table = rows.pivot_table(index="time", columns=index, values=column, aggfunc="first")
    return table.reindex(columns=names).to_numpy(dtype=float)


def case_frames(
    model: MusculoskeletalModel,
    trajectories: pd.DataFrame,
    cmes: pd.DataFrame,
    colour_by: str = "excitation",
) -> MovementFrames:
    """One case's ``MovementFrames`` from its rows of ``trajectories`` and ``cmes``.

    Raises
    ------
    ValueError
        The rows name DOFs the model does not have (a folder of another model).
    """
    unknown = sorted(set(trajectories.dof) - set(model.dof_names))
    if unknown:
        raise ValueError(f"trajectories: DOFs {unknown[:3]} are not in model {model.name!r}")
    first = trajectories.iloc[0]
    held = model.held_posture
    q_desired = _pivot(trajectories, "q_desired", "dof", model.dof_names)
    q_simulated = _pivot(trajectories, "q_simulated", "dof", model.dof_names)
    q_desired = np.where(np.isnan(q_desired), held, q_desired)
    q_simulated = np.where(np.isnan(q_simulated), held, q_simulated)
    values = _pivot(cmes, COLUMN[colour_by], "muscle", model.muscle_names)
    level = "any" if first.stiffness == "any" else f"{first.stiffness} x K*"
    return MovementFrames(
        time=np.sort(trajectories.time.unique()),
        q_desired=q_desired,
        q_simulated=q_simulated,
        muscle_values=np.clip(values, 0.0, 1.0),
        quantity=colour_by,
        title=f"{first.movement}, {first.method}, {level}",
    )


def render_cases(
    model: MusculoskeletalModel, options: RenderOptions, tables, ctx: RunContext
) -> pd.DataFrame:
    """Draw every case of the ``trajectories`` table (the detail movements) as a figure
    ``filmstrip_<movement>_<method>_<level>`` and, with ``options.video``, an animation of
    the same name; write the ``renders`` table (its seconds are timing) and a report
    section that shows the animations. Returns the ``renders`` table.

    The camera of a case looks at the DOFs that case controlled (its ``tracking`` rows).
    """
    trajectories, cmes, tracking = tables["trajectories"], tables["cmes"], tables["tracking"]
    keys = ["movement", "method", "stiffness"]
    rows, shown, cameras = [], [], {}
    for (movement, method, level), case in trajectories.groupby(keys, sort=False):
        picked = (cmes.movement == movement) & (cmes.method == method) & (cmes.stiffness == level)
        frames = case_frames(model, case, cmes[picked], options.colour_by)
        if movement not in cameras:  # one camera per movement: its filmstrips compare
            cameras[movement] = _movement_camera(model, trajectories, tracking, movement)
        camera = cameras[movement]
        name = _slug("filmstrip", movement, method, str(level))
        t0 = time.perf_counter()
        indices = key_frames(len(frames.time), options.frames)
        size = (options.size, options.size)
        images = render_frames(model, frames, indices, size, camera)
        ctx.add_figure(name, filmstrip(images, frames, indices))
        seconds = time.perf_counter() - t0
        row = {
            "movement": movement,
            "method": method,
            "stiffness": level,
            "figure": f"{name}.png",
            "frames": len(indices),
            "filmstrip_seconds": seconds,
            "animation": "",
            "animation_frames": 0,
            "animation_seconds": np.nan,
            "movement_seconds": float(frames.time[-1] - frames.time[0]),
        }
        if options.video:
            rate = 1.0 / float(np.median(np.diff(frames.time)))
            fps = min(options.fps or rate, rate)
            step = max(1, int(round(rate / fps)))
            every = list(range(0, len(frames.time), step))
            t0 = time.perf_counter()
            images = render_frames(model, frames, every, size, camera)
            ctx.add_animation(name, partial(write_animation, images, fps=rate / step))
            row.update(
                animation=f"{name}.webp",
                animation_frames=len(every),
                animation_seconds=time.perf_counter() - t0,
            )
            shown.append(f"![{frames.title}]({name}.webp)")
        rows.append(row)
    renders = pd.DataFrame(rows)
    ctx.write_table("renders", renders, timing=["filmstrip_seconds", "animation_seconds"])
    ctx.report(_section(renders, options, shown))
    return renders


def _movement_camera(
    model: MusculoskeletalModel, trajectories: pd.DataFrame, tracking: pd.DataFrame, movement: str
) -> Any:
    """``frame_camera`` over every desired and simulated posture of ``movement`` (all its
    methods and levels), looking at the DOFs its cases controlled (``tracking``)."""
    rows = trajectories[trajectories.movement == movement]
    postures = [
        _pivot(case, column, "dof", model.dof_names)
        for _, case in rows.groupby(["method", "stiffness"], sort=False)
        for column in ("q_desired", "q_simulated")
    ]
    postures = np.vstack(postures)
    postures = np.where(np.isnan(postures), model.held_posture, postures)
    controlled = tracking[(tracking.movement == movement) & tracking.controlled]
    dofs = pd.unique(controlled.dof)
    return frame_camera(
        model, postures, model.dof_index(list(dofs)) if len(dofs) else model.controlled_index
    )


def _section(renders: pd.DataFrame, options: RenderOptions, animations: list[str]) -> str:
    """The report's words on the renders: what is drawn, how, and what it cost."""
    per_strip = float(renders.filmstrip_seconds.median())
    lines = [
        "## The movements, rendered",
        "",
        f"{len(renders)} filmstrips of {options.frames} key frames each (the figures "
        "`filmstrip_*`), drawn by MuJoCo offscreen (`MUJOCO_GL="
        f"{gl_backend()}`) from the `trajectories` and `cmes` tables: the simulated posture "
        "solid, the desired one translucent green, each muscle coloured by its "
        f"{options.colour_by} on the `{COLOUR_MAP}` colour map (blue 0, red 1; grey: a "
        f"muscle without a value). Median {per_strip:.1f} s per filmstrip.",
    ]
    if animations:
        made = renders[renders.animation != ""]
        cost = float((made.animation_seconds / made.movement_seconds).median())
        lines += [
            "",
            f"Animations (animated WebP, {made.animation_frames.iloc[0]} frames each): "
            f"{cost:.1f} s of rendering per second of movement (median).",
            "",
            *animations,
        ]
    columns = ["movement", "method", "stiffness", "frames", "filmstrip_seconds"]
    lines += ["", md_table(renders[columns], floatfmt=".2f")]
    return "\n".join(lines)
