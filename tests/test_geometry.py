"""biped_mj.physics.geometry, the one home of the kinematics (the compiled per-row forms of the
kinematics, terrain and ground laws are held to these in tests/test_step_kernel.py).

No time stepping: the file runs in well under a second.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from biped_mj.physics import geometry
from biped_mj.physics.geometry import (
    QPOS_TO_Q,
    feet_from_q,
    feet_from_x,
    q_to_qpos,
    q_to_x,
    qpos_to_q,
    x_to_q,
)
from biped_mj.physics.model import build_model
from biped_mj.physics.params import ANGLE_IDX, BodyParams, initial_q


def random_state(rng: np.random.Generator, shape: tuple[int, ...]) -> tuple[np.ndarray, ...]:
    """Random (q, qd) of the given leading shape, paper coordinates (absolute angles)."""
    q = np.concatenate([rng.uniform(-1, 1, shape + (1,)), rng.uniform(0.5, 1.5, shape + (1,)),
                        rng.uniform(0.8, 2.4, shape + (4,))], axis=-1)  # fmt: skip
    return q, rng.normal(0.0, 2.0, shape + (6,))


# ----------------------------------------------------------------------------- q <-> qpos


def test_qpos_map_is_the_models_joint_layout():
    """qpos = [x1, x2, theta1, theta3 - theta1, theta2, theta4 - theta2], exactly."""
    rng = np.random.default_rng(0)
    q, _ = random_state(rng, (50,))
    qpos = q_to_qpos(q)
    want = np.column_stack([q[:, 0], q[:, 1], q[:, 2], q[:, 4] - q[:, 2], q[:, 3],
                            q[:, 5] - q[:, 3]])  # fmt: skip
    np.testing.assert_array_equal(qpos, want)
    # and MuJoCo agrees: the thigh hinges are absolute, the knees relative
    m = build_model(scene=False)
    names = [m.joint(i).name for i in range(m.njnt)]
    assert names == ["hip_x", "hip_y", "r_hip", "r_knee", "l_hip", "l_knee"]


@pytest.mark.parametrize("shape", [(), (7,), (3, 4)])
def test_qpos_maps_are_inverse_and_shape_generic(shape):
    rng = np.random.default_rng(1)
    q, qd = random_state(rng, shape)
    for v in (q, qd):
        back = qpos_to_q(q_to_qpos(v))
        assert back.shape == v.shape
        np.testing.assert_allclose(back, v, rtol=0, atol=1e-15)
        np.testing.assert_allclose(q_to_qpos(qpos_to_q(v)), v, rtol=0, atol=1e-15)
    # the matrix form is the map: q = qpos @ QPOS_TO_Q
    np.testing.assert_array_equal(qpos_to_q(q), q @ QPOS_TO_Q)
    assert not QPOS_TO_Q.flags.writeable


def test_feet_of_the_mujoco_model_match_feet_from_q():
    """The foot sites of the compiled model are where feet_from_q puts them (and their speed)."""
    m = build_model(scene=False)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    q, qd = random_state(rng, (5,))
    body = BodyParams()
    for qi, qdi in zip(q, qd, strict=True):
        d.qpos[:], d.qvel[:] = q_to_qpos(qi), q_to_qpos(qdi)
        mujoco.mj_forward(m, d)
        p, v = feet_from_q(qi, qdi, body)
        for f, side in enumerate(("r", "l")):
            site = m.site(f"{side}_foot").id
            np.testing.assert_allclose(d.site_xpos[site][[0, 2]], p[f], rtol=0, atol=1e-12)
            vel = np.zeros(6)
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, site, vel, 0)
            np.testing.assert_allclose(vel[[3, 5]], v[f], rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------- q <-> x, feet


@pytest.mark.parametrize("shape", [(), (9,), (2, 3)])
def test_feet_from_q_and_from_x_agree(shape):
    rng = np.random.default_rng(4)
    q, qd = random_state(rng, shape)
    body = BodyParams(l1=0.45, l2=0.55)
    x, xd = q_to_x(q, qd, body)
    assert x.shape == xd.shape == shape + (14,)
    pq, vq = feet_from_q(q, qd, body)
    px, vx = feet_from_x(x, xd, body)
    assert pq.shape == vq.shape == px.shape == shape + (2, 2)
    np.testing.assert_allclose(px, pq, rtol=0, atol=1e-14)
    np.testing.assert_allclose(vx, vq, rtol=0, atol=1e-13)


def test_x_to_q_picks_the_generalized_coordinates():
    rng = np.random.default_rng(5)
    q, qd = random_state(rng, (6,))
    x, xd = q_to_x(q, qd, BodyParams())
    q2, qd2 = x_to_q(x, xd)
    np.testing.assert_array_equal(q2, q)
    np.testing.assert_array_equal(qd2, qd)
    assert tuple(geometry.Q_IN_X[2:]) == ANGLE_IDX


def test_q_to_x_at_the_initial_state():
    """Segment centres half a segment down each limb; the rates of a still robot are 0."""
    body = BodyParams()
    q = initial_q()
    x, xd = q_to_x(q, np.zeros(6), body)
    t1, t3 = q[2], q[4]
    np.testing.assert_allclose(x[2:4], [body.l1 / 2 * math.cos(t1), 1.09 - body.l1 / 2 *
                                        math.sin(t1)], atol=1e-15)  # fmt: skip
    knee = np.array([body.l1 * math.cos(t1), 1.09 - body.l1 * math.sin(t1)])
    np.testing.assert_allclose(x[8:10], knee + body.l2 / 2 * np.array([math.cos(t3),
                                                                       -math.sin(t3)]),
                               atol=1e-15)  # fmt: skip
    np.testing.assert_array_equal(xd, 0.0)


def test_knees_from_x_are_mujocos_shank_origins():
    """The knee (the far end of the thigh, from x) is where MuJoCo puts the shank body."""
    body = BodyParams(l1=0.45, l2=0.62)
    m = build_model(body)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = np.array([0.3, 1.0, *rng.uniform(1.0, 2.2, 4)])
        d.qpos[:] = geometry.q_to_qpos(q)
        mujoco.mj_kinematics(m, d)
        x, _ = geometry.q_to_x(q, np.zeros(6), body)
        k = geometry.knees_from_x(x, body)
        for j, side in enumerate(("r", "l")):
            np.testing.assert_allclose(k[j], d.body(f"{side}_shank").xpos[[0, 2]], atol=1e-12)
