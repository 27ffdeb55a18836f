"""The camera of a rendered movement, chosen from the model (not written for the hand):
``frame_camera`` looks at what the controlled DOFs move, along the hinge axis that moves it
most."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from experiments.reporting.gl import RenderError
from ocp.model import MusculoskeletalModel

__all__ = ["frame_camera"]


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
