"""The MJCF model of the biped (biped_mj.physics.model, models/*.xml) against the docs/model.md.

MuJoCo's walking plane is its x-z plane (paper y = MuJoCo z); qpos = [x1, x2, theta1,
theta3 - theta1, theta2, theta4 - theta2] (biped_mj.physics.geometry.q_to_qpos). Every check here is
on a compiled model and ``mj_forward``: no time stepping, so the file runs in well under 1 s.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from biped_mj.physics.geometry import feet_from_x, q_to_qpos, q_to_x, qpos_to_q
from biped_mj.physics.model import ACT, NU, build_model
from biped_mj.physics.params import (
    DT,
    INITIAL_ANGLES,
    INITIAL_HIP,
    TORQUE_NAMES,
    BodyParams,
    Options,
    initial_q,
)
from biped_mj.physics.terrain import CELL, N_CELLS, X_START, Terrain

JOINTS = ("hip_x", "hip_y", "r_hip", "r_knee", "l_hip", "l_knee")


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return build_model()


def _dof(m: mujoco.MjModel, joint: str) -> int:
    return int(m.jnt_dofadr[m.joint(joint).id])


def random_q(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """n random (q, qd) in the paper's coordinates (absolute angles)."""
    q = np.column_stack([
        rng.uniform(-1.0, 1.0, n), rng.uniform(0.5, 1.5, n),
        rng.uniform(0.8, 2.4, (n, 4)),
    ])  # fmt: skip
    qd = rng.normal(0.0, 2.0, (n, 6))
    return q, qd


# ----------------------------------------------------------------------------- structure


def test_compiles_with_expected_sizes(model):
    assert model.nq == 6 and model.nv == 6
    assert model.nu == NU == 16
    names = [model.actuator(i).name for i in range(model.nu)]
    assert names[:6] == list(TORQUE_NAMES) == ["Tr1", "Tr2", "Tr3", "Tr4", "Tr5", "Tr6"]
    assert [model.joint(i).name for i in range(model.njnt)] == list(JOINTS)
    # the ACT layout the engine writes ctrl through
    assert names[ACT["hip_damping"]] == ["r_hip_damping", "l_hip_damping"]
    assert names[ACT["knee_stop"]] == ["r_knee_stop", "l_knee_stop"]
    assert [names[i] for i in ACT["ground_x"]] == ["r_ground_x", "l_ground_x"]
    assert [names[i] for i in ACT["ground_y"]] == ["r_ground_y", "l_ground_y"]
    assert [names[i] for i in ACT["ground_damper"]] == ["r_ground_damper", "l_ground_damper"]
    assert model.nmocap == 2


def test_options(model):
    assert model.opt.timestep == DT == 1e-4
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    np.testing.assert_array_equal(model.opt.gravity, [0.0, 0.0, -9.8])
    for i in range(model.ngeom):  # contact is off, and no geom could collide anyway
        assert model.geom_contype[i] == 0 and model.geom_conaffinity[i] == 0


def test_integrator_and_dt_arguments():
    m = build_model(integrator="Euler", dt=5e-5, scene=False)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER and m.opt.timestep == 5e-5
    with pytest.raises(ValueError):
        build_model(integrator="RK45")
    with pytest.raises(ValueError):
        build_model(dt=0.0)
    with pytest.raises(ValueError):
        build_model(options=Options(ground_moment=False))


def check_body(m: mujoco.MjModel, b: BodyParams) -> None:
    """Masses, inertias (about the hinge axis y) and lengths of ``m`` equal those of ``b``."""
    assert m.body("hip").mass[0] == pytest.approx(b.M, rel=1e-12)
    assert m.opt.gravity[2] == pytest.approx(-b.g, rel=1e-12)
    for side in ("r", "l"):
        th, sh = m.body(f"{side}_thigh"), m.body(f"{side}_shank")
        assert th.mass[0] == pytest.approx(b.m1, rel=1e-12)
        assert sh.mass[0] == pytest.approx(b.m2, rel=1e-12)
        assert th.inertia[1] == pytest.approx(b.I1, rel=1e-12)  # about the hinge axis
        assert sh.inertia[1] == pytest.approx(b.I2, rel=1e-12)
        np.testing.assert_allclose(th.iquat, [1, 0, 0, 0])
        np.testing.assert_allclose(sh.iquat, [1, 0, 0, 0])
        np.testing.assert_allclose(th.ipos, [b.l1 / 2, 0, 0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(sh.ipos, [b.l2 / 2, 0, 0], rtol=0, atol=1e-12)
        assert sh.pos[0] == pytest.approx(b.l1, abs=1e-12)  # knee at the thigh's far end
        np.testing.assert_allclose(m.site(f"{side}_foot").pos, [b.l2, 0, 0], atol=1e-12)
        assert m.geom(f"{side}_thigh").size[1] == pytest.approx(b.l1 / 2, abs=1e-12)
        assert m.geom(f"{side}_shank").size[1] == pytest.approx(b.l2 / 2, abs=1e-12)
        # passive and ground gains
        assert m.dof_damping[_dof(m, f"{side}_knee")] == pytest.approx(b.b2)
        assert m.dof_damping[_dof(m, f"{side}_hip")] == 0.0
        np.testing.assert_allclose(m.actuator(f"{side}_hip_damping").gainprm[:3], [0, 0, -b.b1])
        np.testing.assert_allclose(m.actuator(f"{side}_knee_stop").gainprm[:3],
                                   [0, -b.kk, -b.bk])  # fmt: skip
        np.testing.assert_allclose(m.actuator(f"{side}_ground_x").gainprm[:3], [0, -b.kg, -b.bg])
        np.testing.assert_allclose(m.actuator(f"{side}_ground_y").gainprm[:3], [0, -b.kg, 0])
        np.testing.assert_allclose(m.actuator(f"{side}_ground_damper").gainprm[:3],
                                   [0, 0, -b.bg])  # fmt: skip
    for hinge in ("r_hip", "r_knee", "l_hip", "l_knee"):
        np.testing.assert_array_equal(m.joint(hinge).axis, [0, 1, 0])
        assert m.dof_armature[_dof(m, hinge)] == 0.0
    # total mass (the hip body's 1e-4 rotational inertia never acts: it only translates)
    assert sum(m.body_mass) == pytest.approx(b.total_mass, rel=1e-12)


def test_parameters_match_defaults(model):
    check_body(model, BodyParams())


def test_parameters_match_overrides():
    b = BodyParams(l2=0.55, M=50.0, m1=6.5, l1=0.45, kk=5000.0, bg=700.0, b1=12.0, g=9.81)
    check_body(build_model(b), b)
    check_body(build_model(b, scene=False), b)


def test_knee_printed_writes_plain_gain():
    m = build_model(options=Options(knee="printed"))
    for side in ("r", "l"):
        np.testing.assert_allclose(m.actuator(f"{side}_knee_stop").gainprm[:3], [1, 0, 0])


def test_home_keyframe_is_papers_initial_state(model):
    key = model.key("home")
    q0 = np.array([[*INITIAL_HIP, *INITIAL_ANGLES]])
    np.testing.assert_allclose(key.qpos, q_to_qpos(q0)[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(qpos_to_q(key.qpos[None])[0], initial_q(), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(key.qvel, np.zeros(6))
    assert initial_q()[1] == 1.09
    np.testing.assert_allclose(initial_q()[2:], [0.45 * math.pi, 0.57 * math.pi] * 2)


# ----------------------------------------------------------------------------- kinematics


def test_foot_sites_match_reference_kinematics(model):
    rng = np.random.default_rng(1)
    d = mujoco.MjData(model)
    body = BodyParams()
    q, qd = random_q(rng, 6)
    q[0] = initial_q()
    for qi, qdi in zip(q, qd, strict=True):
        d.qpos[:] = q_to_qpos(qi[None])[0]
        d.qvel[:] = q_to_qpos(qdi[None])[0]
        mujoco.mj_forward(model, d)
        x, xd = q_to_x(qi, qdi, body)
        feet, feet_v = feet_from_x(x, xd, body)
        for f, side in enumerate(("r", "l")):
            site = model.site(f"{side}_foot").id
            np.testing.assert_allclose(d.site_xpos[site][[0, 2]], feet[f], rtol=0, atol=1e-12)
            vel = np.zeros(6)  # [rot, lin] in the world frame
            mujoco.mj_objectVelocity(model, d, mujoco.mjtObj.mjOBJ_SITE, site, vel, 0)
            np.testing.assert_allclose(vel[[3, 5]], feet_v[f], rtol=0, atol=1e-12)
        # segment centres of mass = the maximal coordinates x3..x14 (positions)
        for bname, (cx, cy, a) in (("r_thigh", (2, 3, 4)), ("l_thigh", (5, 6, 7)),
                                   ("r_shank", (8, 9, 10)), ("l_shank", (11, 12, 13))):  # fmt: skip
            bid = model.body(bname).id
            np.testing.assert_allclose(d.xipos[bid][[0, 2]], x[[cx, cy]], rtol=0, atol=1e-12)
            # the body's x axis points along the segment at the paper's clockwise angle
            xaxis = d.xmat[bid].reshape(3, 3)[:, 0]
            np.testing.assert_allclose(xaxis, [math.cos(x[a]), 0, -math.sin(x[a])], atol=1e-12)
        np.testing.assert_allclose(d.xpos[model.body("hip").id][[0, 2]], qi[:2], atol=1e-12)


def test_initial_feet_are_just_above_ground(model):
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, model.key("home").id)
    mujoco.mj_forward(model, d)
    z = [d.site_xpos[model.site(s).id][2] for s in ("r_foot", "l_foot")]
    assert 0.0 < z[0] < 0.01 and 0.0 < z[1] < 0.02


# ----------------------------------------------------------------------------- actuators


def _qfrc_of_ctrl(m: mujoco.MjModel, i: int, qpos: np.ndarray) -> np.ndarray:
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    d.ctrl[:] = 0.0
    d.ctrl[i] = 1.0
    mujoco.mj_forward(m, d)
    return d.qfrc_actuator.copy()


# generalized forces per unit Tr, on MuJoCo's dofs [hip_x, hip_y, r_hip, r_knee, l_hip, l_knee]
# and on the paper's absolute angles [theta1, theta2, theta3, theta4]: the paper's equations put
# Tr1 + Tr3 on theta1 (x5), -Tr3 - Tr5 on theta3 (x11), and the same on the left leg.
TORQUE_QFRC = {
    "Tr1": ([0, 0, 1, 0, 0, 0], [1, 0, 0, 0]),
    "Tr2": ([0, 0, 0, 0, 1, 0], [0, 1, 0, 0]),
    "Tr3": ([0, 0, 0, -1, 0, 0], [1, 0, -1, 0]),
    "Tr4": ([0, 0, 0, 0, 0, -1], [0, 1, 0, -1]),
    "Tr5": ([0, 0, -1, -1, 0, 0], [0, 0, -1, 0]),
    "Tr6": ([0, 0, 0, 0, -1, -1], [0, 0, 0, -1]),
}


@pytest.mark.parametrize("name", TORQUE_NAMES)
def test_torque_actuator_signs(model, name):
    want_mj, want_abs = TORQUE_QFRC[name]
    rng = np.random.default_rng(2)
    for qi in (initial_q(), random_q(rng, 1)[0][0]):
        got = _qfrc_of_ctrl(model, model.actuator(name).id, q_to_qpos(qi[None])[0])
        np.testing.assert_allclose(got, want_mj, rtol=0, atol=1e-12)
        # to absolute angles: qpos_mj = A q_abs, so Q_abs = A^T Q_mj
        q_hip_r, q_knee_r, q_hip_l, q_knee_l = got[2:]
        absolute = [q_hip_r - q_knee_r, q_hip_l - q_knee_l, q_knee_r, q_knee_l]
        np.testing.assert_allclose(absolute, want_abs, rtol=0, atol=1e-12)


def test_passive_actuators_match_page(model):
    """Hip damping, knee stop (spring) and knee damping give the model document's torques on
    theta."""
    b = BodyParams()
    rng = np.random.default_rng(3)
    q, qd = random_q(rng, 1)
    q, qd = q[0], qd[0]
    q[4] = q[2] - 0.05  # right knee hyperextended by 0.05 rad: x5 - x11 = 0.05
    d = mujoco.MjData(model)
    d.qpos[:], d.qvel[:] = q_to_qpos(q[None])[0], q_to_qpos(qd[None])[0]
    d.ctrl[ACT["hip_damping"]] = np.abs(q[2:4] - math.pi / 2)
    d.ctrl[ACT["knee_stop"]] = [1.0, 0.0]  # right stop engaged, left not
    mujoco.mj_forward(model, d)
    qf = d.qfrc_actuator + d.qfrc_passive
    t1 = qf[2] - qf[3]  # on theta1 (absolute), see test_torque_actuator_signs
    t3 = qf[3]
    s, ds = q[2] - q[4], qd[2] - qd[4]
    stop = b.kk * s + (b.b2 + b.bk) * ds
    hip = b.b1 * abs(q[2] - math.pi / 2) * qd[2]
    assert t1 == pytest.approx(-hip - stop, rel=1e-10)
    assert t3 == pytest.approx(stop, rel=1e-10)
    # left: only knee damping b2 and hip damping
    s_l = qd[3] - qd[5]
    assert qf[4] - qf[5] == pytest.approx(
        -b.b1 * abs(q[3] - math.pi / 2) * qd[3] - b.b2 * s_l, rel=1e-10
    )
    assert qf[5] == pytest.approx(b.b2 * s_l, rel=1e-10)


def test_ground_actuators_length_velocity_force(model):
    b = BodyParams()
    rng = np.random.default_rng(4)
    d = mujoco.MjData(model)
    q, qd = random_q(rng, 3)
    for qi, qdi in zip(q, qd, strict=True):
        d.qpos[:], d.qvel[:] = q_to_qpos(qi[None])[0], q_to_qpos(qdi[None])[0]
        anchor = rng.uniform(-1, 1, (2, 2))
        d.mocap_pos[:, 0] = anchor[:, 0]
        d.mocap_pos[:, 2] = anchor[:, 1]
        d.ctrl[:] = 0.0
        d.ctrl[list(ACT["ground_x"]) + list(ACT["ground_y"]) + list(ACT["ground_damper"])] = 1.0
        mujoco.mj_forward(model, d)
        x, xd = q_to_x(qi, qdi, b)
        feet, feet_v = feet_from_x(x, xd, b)
        for f in range(2):
            ax, ay, ad = ACT["ground_x"][f], ACT["ground_y"][f], ACT["ground_damper"][f]
            np.testing.assert_allclose(d.actuator_length[[ax, ay, ad]],
                                       [*(feet[f] - anchor[f]), feet[f, 1] - anchor[f, 1]],
                                       rtol=0, atol=1e-12)  # fmt: skip
            np.testing.assert_allclose(d.actuator_velocity[[ax, ay, ad]],
                                       [*feet_v[f], feet_v[f, 1]], rtol=0, atol=1e-12)  # fmt: skip
            fx, fy = d.actuator_force[ax], d.actuator_force[ay] + d.actuator_force[ad]
            want = -b.kg * (feet[f] - anchor[f]) - b.bg * feet_v[f]
            np.testing.assert_allclose([fx, fy], want, rtol=1e-10, atol=1e-9)


# ----------------------------------------------------------------------------- terrain


def test_flat_scene_has_no_heightfield(model):
    assert model.nhfield == 0
    assert model.geom("floor").type[0] == mujoco.mjtGeom.mjGEOM_PLANE
    assert build_model(terrain=Terrain(0.0)).nhfield == 0


def test_rough_terrain_heightfield_matches_cells():
    terrain = Terrain(0.02)
    m = build_model(terrain=terrain)
    assert m.nhfield == 1
    names = [m.geom(i).name for i in range(m.ngeom)]
    assert "terrain" in names and "floor" not in names
    g = m.geom("terrain")
    assert g.type[0] == mujoco.mjtGeom.mjGEOM_HFIELD
    assert g.contype[0] == 0 and g.conaffinity[0] == 0
    h = terrain.heights()
    centres = X_START + CELL * (np.arange(N_CELLS) + 0.5)
    # MuJoCo's own reading of the heightfield: a ray straight down at every cell centre
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    top, down = 1.0, np.array([0.0, 0.0, -1.0])

    def surface(xq: float) -> float:
        dist = mujoco.mj_rayHfield(m, d, g.id, np.array([xq, 0.0, top]), down)
        assert dist > 0.0
        return top - dist

    np.testing.assert_allclose([surface(xc) for xc in centres], h, rtol=0, atol=1e-6)  # float32
    # and the cells keep their edges: a quarter cell in from each edge is still the cell height
    for frac in (0.25, 0.75):
        cells = np.arange(0, N_CELLS, 37)
        got = [surface(X_START + CELL * (c + frac)) for c in cells]
        np.testing.assert_allclose(got, h[cells], rtol=0, atol=1e-6)
