"""The MuJoCo model itself in a Rerun recording: every geom as a Rerun primitive, posed over time.

For each recorded frame the rollout's generalized coordinates are written into the model's
qpos (:func:`biped_mj.physics.geometry.q_to_qpos`) and ``mj_kinematics`` gives every geom's
world pose (``geom_xpos``, ``geom_xmat``). Each geom of a moving body becomes one entity
``<root>/geoms/<name>`` with a static primitive (sphere -> :class:`rerun.Ellipsoids3D`,
capsule -> :class:`rerun.Capsules3D`, box -> :class:`rerun.Boxes3D`) and a per-frame
:class:`rerun.Transform3D` (one ``send_columns`` call per geom). The floor (plane or terrain
heightfield) is drawn as a mesh of the piecewise-constant surface yg(x) that the contact sees
(:mod:`biped_mj.physics.terrain`; the model's heightfield shows the same cells).

Frames: MuJoCo's x-z plane is the paper's slope frame (z = the paper's y), metres. ``<root>``
carries a static rotation by the ramp angle about the y axis (world view: a sloped floor,
vertical gravity) unless ``world_frame`` is False.
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np
import rerun as rr

from biped_mj.physics.geometry import q_to_qpos, x_to_q
from biped_mj.physics.model import build_model
from biped_mj.physics.params import BodyParams

__all__ = ["geom_poses", "log_model", "mat_to_quat"]

#: half width (m) of the drawn floor strip across the walking plane
FLOOR_HALF_WIDTH = 0.4
_FLOOR_RGBA = (0.42, 0.31, 0.16, 1.0)


def _model(meta: dict[str, Any]) -> mujoco.MjModel:
    body = BodyParams(**meta["body"])
    return build_model(body, None, None, scene=False)


def geom_poses(
    model: mujoco.MjModel, q: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World poses of the geoms of moving bodies at each state.

    Args:
        model: the biped's MjModel.
        q: (T, 6) generalized coordinates [x1, x2, theta1..theta4] (m, rad); NaN rows (a
            failed simulation) give NaN poses.

    Returns:
        (geom ids (G,), positions (T, G, 3) m, quaternions (T, G, 4) xyzw), slope frame.
    """
    ids = np.flatnonzero(model.geom_bodyid > 0)
    data = mujoco.MjData(model)
    n = q.shape[0]
    pos = np.full((n, len(ids), 3), np.nan)
    mat = np.full((n, len(ids), 9), np.nan)
    qpos = q_to_qpos(q)
    for k in range(n):
        if not np.all(np.isfinite(qpos[k])):
            continue
        data.qpos[:] = qpos[k]
        mujoco.mj_kinematics(model, data)
        pos[k] = data.geom_xpos[ids]
        mat[k] = data.geom_xmat[ids]
    return ids, pos, mat_to_quat(mat.reshape(n, len(ids), 3, 3))


def mat_to_quat(r: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) xyzw of rotation matrices (..., 3, 3) (NaN stays NaN).

    The largest of the four candidates (w, x, y, z from the diagonal) is taken per matrix,
    the numerically stable choice."""
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    cand = np.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22,
                     1 - m00 - m11 + m22], -1)  # 4 w^2, 4 x^2, 4 y^2, 4 z^2
    best = np.argmax(np.nan_to_num(cand, nan=1.0), axis=-1)
    s = 2.0 * np.sqrt(np.maximum(np.take_along_axis(cand, best[..., None], -1)[..., 0], 1e-300))
    r21, r12, r02 = r[..., 2, 1], r[..., 1, 2], r[..., 0, 2]
    r20, r10, r01 = r[..., 2, 0], r[..., 1, 0], r[..., 0, 1]
    d21, d02, d10 = r21 - r12, r02 - r20, r10 - r01
    s21, s02, s10 = r21 + r12, r02 + r20, r10 + r01
    w = np.select([best == 0, best == 1, best == 2], [s / 4, d21 / s, d02 / s], d10 / s)
    x = np.select([best == 0, best == 1, best == 2], [d21 / s, s / 4, s10 / s], s02 / s)
    y = np.select([best == 0, best == 1, best == 2], [d02 / s, s10 / s, s / 4], s21 / s)
    z = np.select([best == 0, best == 1, best == 2], [d10 / s, s02 / s, s21 / s], s / 4)
    quat = np.stack([x, y, z, w], -1)
    return quat * np.where(w < 0, -1.0, 1.0)[..., None]  # one sign convention: w >= 0


def _rgba(model: mujoco.MjModel, g: int) -> list[int]:
    mat = model.geom_matid[g]
    rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
    return [int(round(255 * float(c))) for c in rgba]


def _primitive(model: mujoco.MjModel, g: int) -> Any:
    size, color = model.geom_size[g], _rgba(model, g)
    t = model.geom_type[g]
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=[color], fill_mode="solid")
    if t == mujoco.mjtGeom.mjGEOM_CAPSULE:  # MuJoCo: centred on local z; Rerun: base at 0
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]],
                             translations=[[0, 0, -size[1]]], colors=[color],
                             fill_mode="solid")  # fmt: skip
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], colors=[color], fill_mode="solid")
    return None


def _floor_mesh(profile: np.ndarray) -> rr.Mesh3D:
    """A mesh of the surface: the step profile (K, 2) (x, height) extruded across y."""
    k = profile.shape[0]
    w = FLOOR_HALF_WIDTH
    verts = np.zeros((2 * k, 3), dtype=np.float32)
    verts[:k, 0] = verts[k:, 0] = profile[:, 0]
    verts[:k, 1], verts[k:, 1] = -w, w
    verts[:k, 2] = verts[k:, 2] = profile[:, 1]
    tri = []
    for i in range(k - 1):
        tri += [[i, i + 1, k + i], [i + 1, k + i + 1, k + i]]
    color = [int(255 * c) for c in _FLOOR_RGBA]
    return rr.Mesh3D(vertex_positions=verts, triangle_indices=np.array(tri, dtype=np.uint32),
                     vertex_colors=np.tile(color, (2 * k, 1)).astype(np.uint8))  # fmt: skip


def log_model(
    root: str,
    traj: dict[str, Any],
    profile: np.ndarray,
    times: rr.TimeColumn,
    recording: rr.RecordingStream | None = None,
    world_frame: bool = True,
) -> list[str]:
    """Log the model's geoms under ``root`` (see the module docstring); returns their entities.

    Args:
        root: entity path of the model.
        traj: a validated rollout (``x``, ``xd``, ``meta``).
        profile: (K, 2) terrain step profile (x, yg) in the slope frame (m).
        times: the frames' time column.
        recording: the stream (None: the current one).
        world_frame: rotate the model by the ramp angle into the world view.
    """
    rec = recording
    meta = traj["meta"]
    model = _model(meta)
    if world_frame and meta["ramp_deg"]:
        # slope x must point up an uphill ramp: a rotation about +y by -ramp
        rot = rr.RotationAxisAngle(axis=[0.0, 1.0, 0.0], radians=-math.radians(meta["ramp_deg"]))
        rr.log(root, rr.Transform3D(rotation_axis_angle=rot), static=True, recording=rec)
    rr.log(f"{root}/floor", _floor_mesh(profile), static=True, recording=rec)
    q, _ = x_to_q(traj["x"], traj["xd"])
    ids, pos, quat = geom_poses(model, q)
    paths = [f"{root}/floor"]
    for j, g in enumerate(ids):
        prim = _primitive(model, int(g))
        if prim is None:
            continue
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, int(g)) or f"geom{g}"
        path = f"{root}/geoms/{name}"
        rr.log(path, prim, static=True, recording=rec)
        p = np.nan_to_num(pos[:, j], nan=0.0)
        qt = np.where(np.isfinite(quat[:, j]), quat[:, j], [0.0, 0.0, 0.0, 1.0])
        rr.send_columns(path, indexes=[times],
                        columns=rr.Transform3D.columns(translation=p, quaternion=qt),
                        recording=rec)  # fmt: skip
        paths.append(path)
    return paths
