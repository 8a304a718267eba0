"""Kinematics of the biped in one place: the coordinate maps and the feet.

Three descriptions of one configuration (angles clockwise from +x, see
:mod:`biped_mj.physics.params`; units m, rad and m/s, rad/s):

* the paper's generalized coordinates ``q = [x1, x2, theta1, theta2, theta3, theta4]`` (hip
  position and the four *absolute* limb angles: thighs theta1, theta2, shanks theta3, theta4);
* the maximal coordinates ``x = x1..x14`` (hip, then the centre and angle of each segment:
  right thigh x3..x5, left thigh x6..x8, right shank x9..x11, left shank x12..x14), the
  state of :class:`biped_mj.physics.reference.ReferenceEngine`;
* MuJoCo's ``qpos = [x1, x2, theta1, theta3 - theta1, theta2, theta4 - theta2]`` (slides, thigh
  hinges, *relative* knee hinges; ``models/taga_biped.xml``), the state of
  :class:`biped_mj.physics.mujoco_engine.MujocoEngine` and of the suite's Physics.

Every map here is linear in the rates, so the position maps serve for the velocities too
(``qvel = q_to_qpos(qd)``, ``qd = qpos_to_q(qvel)``). Arrays have any leading shape ``(...)``.

The feet are the far ends of the shanks. :func:`feet_from_q` reads them from q (MuJoCo's state),
:func:`feet_from_x` from the maximal coordinates (the reference's state, where the shank centres
are integrated, not derived from q); the two agree to rounding on a consistent state. These
are the vectorised (NumPy) forms; the MuJoCo engine's compiled step reads q and the feet of one
simulation with the same formulas in :func:`biped_mj.physics.step_kernel._state` (held to these by
``tests/test_step_kernel.py``).
"""

from __future__ import annotations

import numpy as np

from biped_mj.physics.params import BodyParams

#: Indices of q = [x1, x2, theta1..theta4] in the maximal coordinates x1..x14.
Q_IN_X = (0, 1, 4, 7, 10, 13)

#: ``q = qpos @ QPOS_TO_Q`` (and ``qd = qvel @ QPOS_TO_Q``).
QPOS_TO_Q = np.zeros((6, 6))
for _i, _j in ((0, 0), (1, 1), (2, 2), (4, 3), (2, 4), (3, 4), (4, 5), (5, 5)):
    QPOS_TO_Q[_i, _j] = 1.0
QPOS_TO_Q.flags.writeable = False

del _i, _j


# --------------------------------------------------------------------------------- q <-> qpos


def q_to_qpos(q: np.ndarray) -> np.ndarray:
    """MuJoCo's qpos (..., 6) = [x1, x2, theta1, theta3 - theta1, theta2, theta4 - theta2] from q.

    Also qvel from qd. Every entry is one exact copy or one rounded difference of q's entries.
    """
    q = np.asarray(q, dtype=float)
    out = np.empty_like(q)
    out[..., 0:3] = q[..., 0:3]
    out[..., 3] = q[..., 4] - q[..., 2]
    out[..., 4] = q[..., 3]
    out[..., 5] = q[..., 5] - q[..., 3]
    return out


def qpos_to_q(qpos: np.ndarray) -> np.ndarray:
    """q (..., 6) = [x1, x2, theta1..theta4] (absolute angles) from MuJoCo's qpos (or qd from qvel).

    One matrix product (:data:`QPOS_TO_Q`): the engines' hot path. Its sums are exact copies or
    one rounded addition each; a non-finite entry spreads to the whole row.
    """
    return np.asarray(qpos, dtype=float) @ QPOS_TO_Q


# --------------------------------------------------------------------------------- q <-> x


def q_to_x(q: np.ndarray, qd: np.ndarray, body: BodyParams) -> tuple[np.ndarray, np.ndarray]:
    """Maximal coordinates from the paper's generalized ones.

    Args:
        q: (..., 6) = [x1, x2, theta1, theta2, theta3, theta4] (m, rad), absolute angles.
        qd: (..., 6) their time derivatives.
        body: lengths.

    Returns:
        x, xd: (..., 14) positions/angles and velocities of the maximal coordinates.
    """
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    h1, h2 = body.l1 / 2.0, body.l2 / 2.0
    x1, x2, t1, t2, t3, t4 = np.moveaxis(q, -1, 0)
    v1, v2, w1, w2, w3, w4 = np.moveaxis(qd, -1, 0)
    c1, s1, c2, s2 = np.cos(t1), np.sin(t1), np.cos(t2), np.sin(t2)
    c3, s3, c4, s4 = np.cos(t3), np.sin(t3), np.cos(t4), np.sin(t4)
    x3, x4 = x1 + h1 * c1, x2 - h1 * s1
    x6, x7 = x1 + h1 * c2, x2 - h1 * s2
    x9, x10 = x1 + 2 * h1 * c1 + h2 * c3, x2 - 2 * h1 * s1 - h2 * s3
    x12, x13 = x1 + 2 * h1 * c2 + h2 * c4, x2 - 2 * h1 * s2 - h2 * s4
    x = np.stack([x1, x2, x3, x4, t1, x6, x7, t2, x9, x10, t3, x12, x13, t4], axis=-1)
    xd3, xd4 = v1 - h1 * s1 * w1, v2 - h1 * c1 * w1
    xd6, xd7 = v1 - h1 * s2 * w2, v2 - h1 * c2 * w2
    xd9 = v1 - 2 * h1 * s1 * w1 - h2 * s3 * w3
    xd10 = v2 - 2 * h1 * c1 * w1 - h2 * c3 * w3
    xd12 = v1 - 2 * h1 * s2 * w2 - h2 * s4 * w4
    xd13 = v2 - 2 * h1 * c2 * w2 - h2 * c4 * w4
    xd = np.stack([v1, v2, xd3, xd4, w1, xd6, xd7, w2, xd9, xd10, w3, xd12, xd13, w4], axis=-1)
    return x, xd


def x_to_q(x: np.ndarray, xd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(q, qd) (..., 6) picked from the maximal coordinates (..., 14) (hip and limb angles)."""
    idx = list(Q_IN_X)
    return np.asarray(x)[..., idx], np.asarray(xd)[..., idx]


# --------------------------------------------------------------------------------- feet


def feet_from_q(q: np.ndarray, qd: np.ndarray, body: BodyParams) -> tuple[np.ndarray, np.ndarray]:
    """Foot positions and velocities, each (..., 2, 2) = [right, left] x [x, y], from q, qd.

    ``p = hip + l1 (cos th_thigh, -sin th_thigh) + l2 (cos th_shank, -sin th_shank)``.
    """
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    l1, l2 = body.l1, body.l2
    ang = q[..., 2:6]
    w = qd[..., 2:6]
    c, s = np.cos(ang), np.sin(ang)
    p = np.empty(q.shape[:-1] + (2, 2))
    v = np.empty_like(p)
    p[..., 0] = q[..., 0:1] + l1 * c[..., :2] + l2 * c[..., 2:]
    p[..., 1] = q[..., 1:2] - l1 * s[..., :2] - l2 * s[..., 2:]
    v[..., 0] = qd[..., 0:1] - l1 * s[..., :2] * w[..., :2] - l2 * s[..., 2:] * w[..., 2:]
    v[..., 1] = qd[..., 1:2] - l1 * c[..., :2] * w[..., :2] - l2 * c[..., 2:] * w[..., 2:]
    return p, v


def feet_from_x(x: np.ndarray, xd: np.ndarray, body: BodyParams) -> tuple[np.ndarray, np.ndarray]:
    """Foot positions and velocities, each (..., 2, 2) = [right, left] x [x, y], from x, xd.

    The foot is half a shank beyond the shank centre: ``p = (x9, x10) + l2/2 (cos x11, -sin x11)``
    (right) and the same with x12..x14 (left).
    """
    x = np.asarray(x, dtype=float)
    xd = np.asarray(xd, dtype=float)
    h2 = 0.5 * body.l2
    a = x[..., [10, 13]]
    w = xd[..., [10, 13]]
    ca, sa = np.cos(a), np.sin(a)
    p = np.empty(x.shape[:-1] + (2, 2))
    v = np.empty_like(p)
    p[..., 0] = x[..., [8, 11]] + h2 * ca
    p[..., 1] = x[..., [9, 12]] - h2 * sa
    v[..., 0] = xd[..., [8, 11]] - h2 * sa * w
    v[..., 1] = xd[..., [9, 12]] - h2 * ca * w
    return p, v


def knees_from_x(x: np.ndarray, body: BodyParams) -> np.ndarray:
    """Knee positions (..., 2, 2) = [right, left] x [x, y] (m) from the maximal coordinates:
    the far end of each thigh, half a thigh beyond its centre,
    ``(x3, x4) + l1/2 (cos x5, -sin x5)`` (right) and the same with x6..x8 (left)."""
    x = np.asarray(x, dtype=float)
    h1 = 0.5 * body.l1
    a = x[..., [4, 7]]
    k = np.empty(x.shape[:-1] + (2, 2))
    k[..., 0] = x[..., [2, 5]] + h1 * np.cos(a)
    k[..., 1] = x[..., [3, 6]] - h1 * np.sin(a)
    return k
