"""The compiled per-step work against the NumPy forms of its rules, and the plant's ankle gate.

The kernel (``biped_mj.physics.step_kernel``) and the compiled CPG step are loop forms of rules
whose homes are NumPy functions (geometry, terrain, ground, ``CPG.derivative``); these tests
re-derive every output from those homes, on random states, rough terrain, ramps, out-of-order
rows and non-finite input.
"""

from __future__ import annotations

import numpy as np
import pytest

from biped_mj.control.cpg import CPG
from biped_mj.experiments.simulate import ConstantController, simulate
from biped_mj.physics import ground, step_kernel
from biped_mj.physics.geometry import feet_from_q, qpos_to_q
from biped_mj.physics.model import ACT
from biped_mj.physics.mujoco_engine import MIDPOINT, MujocoEngine
from biped_mj.physics.params import HALF_PI, Options, initial_q
from biped_mj.physics.reference import ReferenceEngine
from biped_mj.physics.terrain import CELL, N_CELLS, X_START, Terrain, height, terrain_table


def _engine(n: int, rough: bool, seed: int = 0) -> MujocoEngine:
    terrains = [Terrain(0.02 * (i % 3), i % 2) for i in range(n)] if rough else None
    eng = MujocoEngine(n, terrains=terrains, ramp_deg=np.linspace(-3, 3, n))
    rng = np.random.default_rng(seed)
    q = initial_q() + rng.normal(0, 0.05, (n, 6))
    q[:, 1] -= rng.uniform(0.0, 0.06, n)  # some feet below the surface
    qd = rng.normal(0, 0.5, (n, 6))
    eng.reset(q, qd)
    eng.anchor += rng.normal(0, 0.01, eng.anchor.shape)
    return eng


def _numpy_observation(eng: MujocoEngine, ids: np.ndarray):
    q, qd = qpos_to_q(eng.qpos[ids]), qpos_to_q(eng.qvel[ids])
    p, v = feet_from_q(q, qd, eng.body)
    table = None if eng.table is None else eng.table[ids]
    anchor = eng.anchor[ids].copy()
    at = anchor if eng.options.terrain_contact == "anchor" else None
    is_below = ground.below(p, table, eng.options.terrain, at)
    ground.refresh_anchors(anchor, p, is_below)
    fg = ground.forces(p, v, anchor, is_below, eng.body.kg, eng.body.bg)
    return q, qd, p, v, is_below, fg.reshape(-1, 4), anchor, table


TERRAIN_OPTIONS = [("linear", "anchor"), ("step", "foot"), ("step", "anchor"), ("linear", "foot")]


@pytest.mark.parametrize("rough", [False, True])
@pytest.mark.parametrize(("reading", "contact"), TERRAIN_OPTIONS)
def test_observe_matches_the_numpy_rules(rough, reading, contact):
    eng = _engine(12, rough)
    eng.options = Options(terrain=reading, terrain_contact=contact)
    eng.select(np.array([7, 2, 11, 0, 5]))  # rows out of order, some simulations inactive
    ids = eng.ids.copy()
    want = _numpy_observation(eng, ids)
    obs = eng.observe()
    for got, exp in zip((obs.q, obs.qd, obs.feet, obs.feet_vel), want[:4], strict=True):
        np.testing.assert_allclose(got, exp, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(obs.contact, want[4])
    assert 0 < obs.contact.sum() < obs.contact.size  # both branches exercised
    np.testing.assert_allclose(obs.ground_force, want[5], rtol=0, atol=1e-9)
    np.testing.assert_allclose(eng.anchor[ids], want[6], rtol=0, atol=1e-14)


@pytest.mark.parametrize("knee", ["spring", "printed"])
@pytest.mark.parametrize(("reading", "contact"), TERRAIN_OPTIONS)
def test_prepare_writes_the_gates_of_the_numpy_rules(knee, reading, contact):
    eng = _engine(10, rough=True, seed=3)
    eng.options = Options(knee=knee, terrain=reading, terrain_contact=contact)
    eng.select(np.array([9, 4, 1, 6]))
    ids = eng.ids.copy()
    q, qd, p, v, is_below, fg, anchor, table = _numpy_observation(eng, ids)
    eng._prepare()
    h = MIDPOINT * eng.dt
    th = q[:, 2:] + h * qd[:, 2:]
    pm = p + h * v
    gate = pm[..., 1] < height(table, anchor[..., 0] if contact == "anchor" else pm[..., 0],
                               reading)  # fmt: skip
    ctrl = eng.ctrl[ids]
    np.testing.assert_allclose(ctrl[:, ACT["hip_damping"]], np.abs(th[:, :2] - HALF_PI),
                               atol=1e-15)  # fmt: skip
    hyper = th[:, :2] > th[:, 2:]
    if knee == "spring":
        np.testing.assert_array_equal(ctrl[:, ACT["knee_stop"]], hyper)
    else:
        b = eng.body
        want = b.kk * hyper - b.bk * np.maximum(th[:, :2] - th[:, 2:], 0) * (qd[:, 4:] - qd[:, 2:4])
        np.testing.assert_allclose(ctrl[:, ACT["knee_stop"]], want, rtol=1e-12, atol=1e-9)
    np.testing.assert_array_equal(ctrl[:, list(ACT["ground_x"])], gate)
    np.testing.assert_array_equal(ctrl[:, list(ACT["ground_y"])], gate)
    np.testing.assert_array_equal(ctrl[:, list(ACT["ground_damper"])], gate & (v[..., 1] < 0))
    mocap = eng.mocap[ids]
    np.testing.assert_allclose(mocap[:, :, 0], anchor[:, :, 0], atol=1e-15)
    np.testing.assert_allclose(mocap[:, :, 2], anchor[:, :, 1], atol=1e-15)
    fgy = ground.forces(pm, v, anchor, gate, eng.body.kg, eng.body.bg)[..., 1]
    np.testing.assert_allclose(eng._fg_mid, fgy, rtol=0, atol=1e-9)
    np.testing.assert_allclose(eng._theta_mid, th, atol=1e-15)


def test_terrain_height_of_the_kernel_equals_terrain_height():
    table = terrain_table([Terrain(), Terrain(0.03, 4)])
    xs = np.concatenate([np.linspace(-7, 70, 4001), [np.nan, np.inf, -np.inf, -5.0, 54.9999],
                         X_START + CELL * np.arange(-1, N_CELLS + 2),  # every cell edge
                         [1e300, -1e300]])  # fmt: skip
    for row in range(2):
        for reading in ("step", "linear"):
            want = height(table[row : row + 1], xs[None], reading)[0]
            got = np.array([step_kernel.height_at(table, row, False, reading == "linear", x)
                            for x in xs])  # fmt: skip
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-17)
    assert np.any(want != 0.0)


def _numpy_cpg_step(c: CPG, theta, omega, fgy, dt):
    """CPG.step from its pure pieces (feedback, derivative, torques): RK4, feedback held."""
    feed = c.feedback(theta, omega, fgy)
    u, v = c.u, c.v

    def f(u, v):
        return c.derivative(u, v, feed, c.u0)

    k1 = f(u, v)
    k2 = f(u + 0.5 * dt * k1[0], v + 0.5 * dt * k1[1])
    k3 = f(u + 0.5 * dt * k2[0], v + 0.5 * dt * k2[1])
    k4 = f(u + dt * k3[0], v + dt * k3[1])
    un = u + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
    vn = v + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    uh = 0.5 * (u + un) if c.hold == "midpoint" else u
    return un, vn, c.torques(uh, fgy)


@pytest.mark.parametrize("gate", ["step", "force"])
@pytest.mark.parametrize("hold", ["midpoint", "start"])
@pytest.mark.parametrize("n", [1, 63, 64, 150])  # block edges of the compiled step
def test_compiled_cpg_step_equals_the_equations(gate, hold, n):
    rng = np.random.default_rng(n)
    c = CPG(n=n, u0=rng.uniform(1, 12, n), options=Options(ankle_gate=gate), hold=hold)
    c.u, c.v = rng.normal(0, 1, (n, 12)), rng.normal(0, 1, (n, 12))
    theta = HALF_PI + rng.normal(0, 0.3, (n, 4))
    omega = rng.normal(0, 2, (n, 2))
    fgy = rng.normal(50, 200, (n, 2))
    un, vn, tr = _numpy_cpg_step(c, theta, omega, fgy, 1e-4)
    got = c.step(theta, omega, fgy, 1e-4)
    np.testing.assert_allclose(c.u, un, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(c.v, vn, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(got, tr, rtol=1e-12, atol=1e-9)


# ----------------------------------------------------------------------- the ankle gate (D4)


def _swing_ankle_run(engine_cls, ankle_flight: str, seconds: float = 0.3):
    """Constant torques with a large ankle torque: the robot starts with both feet down and
    lifts one as it falls; returns the recording's applied torques and ground forces."""
    opts = Options(ankle_flight=ankle_flight)
    eng = engine_cls(1, options=opts)
    ctrl = ConstantController([30.0, -30.0, 0.0, 0.0, 40.0, -40.0])
    return simulate(eng, ctrl, seconds, record_every=10, stop_failed=False), eng


def test_plant_removes_the_ankle_torque_of_a_foot_in_the_air():
    eng = MujocoEngine(1)
    cmd = np.array([[30.0, -30.0, 0.0, 0.0, 40.0, -40.0]])
    stance = []
    for _ in range(3000):
        eng.step(cmd)
        # the midpoint's vertical ground force (checked against the NumPy rules above)
        st = eng._fg_mid[0] > 0.0
        np.testing.assert_array_equal(eng.last_applied[0, 4:], cmd[0, 4:] * st)
        np.testing.assert_array_equal(eng.last_applied[0, :4], cmd[0, :4])
        stance.append(st)
    stance = np.array(stance)
    assert stance.any() and (~stance).any()  # both feet were in the air at some point


def test_ungated_plant_is_an_option_and_differs():
    gated, _ = _swing_ankle_run(MujocoEngine, "removed")
    free, _ = _swing_ankle_run(MujocoEngine, "applied")
    assert np.all(free.recording.arrays()["torque"][:-1, 0, 4] == 40.0)
    q_g, q_f = gated.recording.arrays()["q"], free.recording.arrays()["q"]
    assert np.nanmax(np.abs(q_g - q_f)) > 1e-3


def test_both_engines_gate_the_ankles_alike():
    mj, _ = _swing_ankle_run(MujocoEngine, "removed", 0.2)
    ref, _ = _swing_ankle_run(ReferenceEngine, "removed", 0.2)
    q_m, q_r = mj.recording.arrays()["q"], ref.recording.arrays()["q"]
    free, _ = _swing_ankle_run(ReferenceEngine, "applied", 0.2)
    q_free = free.recording.arrays()["q"]
    err = np.nanmax(np.abs(q_m - q_r))
    assert err < 1e-3 < np.nanmax(np.abs(q_free - q_r))


def test_the_gate_changes_nothing_for_the_cpg():
    runs = []
    for flight in ("removed", "applied"):
        eng = MujocoEngine(3, options=Options(ankle_flight=flight), ramp_deg=[-2.0, 0.0, 2.0])
        cpg = CPG(n=3, u0=np.array([4.0, 6.0, 8.0]))
        cpg.physics_rate = True
        runs.append(simulate(eng, cpg, 1.0, record_every=50).recording.arrays()["q"])
    np.testing.assert_array_equal(runs[0], runs[1])


def test_per_joint_torque_limits_clip_each_joint():
    lim = np.array([[10.0, 20.0, 5.0, 5.0, 1.0, 2.0]])
    eng = MujocoEngine(2, torque_limit=lim, options=Options(ankle_flight="applied"))
    res = simulate(eng, ConstantController([50.0, -50.0, 9.0, -9.0, 3.0, -3.0]), 0.02,
                   record_every=10, stop_failed=False)  # fmt: skip
    tr = res.recording.arrays()["torque"][0]
    np.testing.assert_array_equal(tr, [[10.0, -20.0, 5.0, -5.0, 1.0, -2.0]] * 2)
    ref = ReferenceEngine(2, torque_limit=lim)
    np.testing.assert_array_equal(ref._clip(np.full((2, 6), -50.0)), -np.repeat(lim, 2, 0))


def test_the_ankle_flight_option_is_checked():
    from biped_mj.errors import BipedError

    with pytest.raises(BipedError, match="ankle_flight"):
        Options(ankle_flight="sometimes")
