"""The suite's scalar kernel (biped_mj.suite.kernel) against the code it copies for speed.

The kernel is MujocoEngine.step / step_cpg, CPG.step and the success test's fall check for one
simulation, in float arithmetic (about 3x faster than ``MujocoEngine(1)`` + ``CPG`` driven by
``simulate``: measured 41 vs 136 us per physics step with the CPG, 16 vs 91 us open loop, on a
loaded 2-core machine). Here it is held to them:

* trajectory parity: a suite env against ``simulate(MujocoEngine, controller)`` (the path of
  the grids and the CLI) on the CPG and on constant torques, with a torque limit that clips, a
  mass scale != 1, rough ground and a ramp; sampled every control step (10 ms), to the
  tolerances of rounding (math vs numpy cos; the CPG's fused affine RK4);
* the fall check: the same reason at the same time as ``simulate``'s SuccessMonitor;
* the pieces: FastCPG against CPG.step, ``Kernel.fall_check`` against ``SuccessMonitor``;
* the constants: the ones the kernel takes from their homes.

Units: SI (m, s, N m, rad). The file runs in about 15 s on one core.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from biped_mj import suite
from biped_mj.control.cpg import CPG, CPGParams
from biped_mj.experiments import simulate as simulate_module
from biped_mj.experiments.simulate import ConstantController, ZeroController, simulate
from biped_mj.experiments.success import DEFAULT_CRITERIA, REASONS, SuccessMonitor
from biped_mj.physics import mujoco_engine
from biped_mj.physics.config import RunConfig, make_engine
from biped_mj.physics.model import ACT, NU
from biped_mj.physics.mujoco_engine import MujocoEngine
from biped_mj.physics.params import DT, BodyParams, Options
from biped_mj.physics.terrain import Terrain
from biped_mj.suite import kernel, taga_biped

FALLS = ("low_hip", "foot_above_hip", "jump", "nonfinite", "unstable")
#: open-loop torques Tr1..Tr6 (N m), biped_mj.experiments.agreement's
TORQUES = np.array([10.0, -10.0, 5.0, -5.0, 0.0, 0.0])
SECONDS = 0.4


def run_pair(run: RunConfig, cpg: bool, seconds: float = SECONDS, torques=TORQUES):
    """The same scenario in a suite env and in simulate(MujocoEngine): both histories.

    Returns (env samples, engine recording arrays, engine SuccessResult, physics), the env
    sampled after each control step (q, qd, CPG u, torques) until its episode ends.
    """
    task = "rough" if run.roughness > 0 else ("ramp" if run.ramp_deg else "walk")
    kw = {"cpg": cpg, "u0": run.u0, "mass_scale": run.mass_scale,
          "torque_limit": run.torque_limit, "time_limit": seconds}  # fmt: skip
    if task != "walk":
        kw["ramp_deg"] = run.ramp_deg
    if task == "rough":
        kw.update(roughness=run.roughness, terrain_seed=run.terrain_seed)
    env = suite.load("taga_biped", task, task_kwargs=kw)
    action = np.zeros(6) if cpg else np.asarray(torques, dtype=float)
    ts = env.reset()
    samples = {"q": [], "qd": [], "u": [], "torque": []}
    while not ts.last():
        ts = env.step(action)
        q, qd = env.physics.generalized()
        samples["q"].append(q)
        samples["qd"].append(qd)
        samples["u"].append(env.physics.cpg_state()[0])
        samples["torque"].append(env.physics.torques())
    engine = make_engine("mujoco", [run], nthread=1)
    if cpg:
        ctrl = CPG(CPGParams(u0=run.u0), n=1)
        ctrl.physics_rate = True
    else:
        ctrl = ConstantController(torques)
    res = simulate(engine, ctrl, seconds, record_every=100)
    arr = res.recording.arrays()
    return {k: np.array(v) for k, v in samples.items()}, arr, res.success, env.physics


def assert_parity(samples, arr, success, physics, cpg: bool) -> int:
    """The env's samples equal the engine's recording (rows 1.. = after each 10 ms); returns
    the number of samples compared."""
    n = len(samples["q"])
    q_eng = arr["q"][1 : n + 1, 0]
    qd_eng = arr["qd"][1 : n + 1, 0]
    alive = np.all(np.isfinite(q_eng), axis=1)  # the engine's recording is NaN after a fall
    k = int(alive.sum()) if alive.all() else int(np.argmin(alive))
    assert k > 0
    np.testing.assert_allclose(samples["q"][:k], q_eng[:k], rtol=0, atol=1e-10)
    np.testing.assert_allclose(samples["qd"][:k], qd_eng[:k], rtol=0, atol=1e-8)
    if cpg:
        np.testing.assert_allclose(samples["u"][:k], arr["cpg_u"][1 : k + 1, 0], rtol=0,
                                   atol=1e-9)  # fmt: skip
    # the fall check: same verdict, same time
    reason = str(success.reason[0])
    if reason in FALLS:
        assert physics.fall_reason() == reason
        assert physics.fall_time() == pytest.approx(float(success.t_fail[0]), abs=1e-9)
    else:
        assert physics.fall_reason() is None
    return k


# ----------------------------------------------------------------------------- trajectories

CPG_CASES = {
    "level": RunConfig(u0=4.0),
    "torque limit 40 N m": RunConfig(u0=4.0, torque_limit=40.0),
    "mass scale 1.2": RunConfig(u0=4.0, mass_scale=1.2),
    "rough 0.02 m on a 2 deg ramp": RunConfig(
        u0=4.5, ramp_deg=2.0, roughness=0.02, terrain_seed=3
    ),  # fmt: skip
    "everything": RunConfig(
        u0=5.0, ramp_deg=-3.0, roughness=0.01, mass_scale=0.9, torque_limit=60.0
    ),  # fmt: skip
}


@pytest.mark.parametrize("run", CPG_CASES.values(), ids=CPG_CASES.keys())
def test_cpg_env_reproduces_simulate_on_the_mujoco_engine(run):
    samples, arr, success, physics = run_pair(run, cpg=True)
    k = assert_parity(samples, arr, success, physics, cpg=True)
    assert k == int(SECONDS / 0.01)  # the CPG walks through all of it
    if math.isfinite(run.torque_limit):  # the limit really clips
        assert np.abs(samples["torque"]).max() == run.torque_limit


OPEN_LOOP_CASES = {
    "constant torques": RunConfig(),
    "constant torques clipped to 8 N m": RunConfig(torque_limit=8.0),
    "clipped, mass scale 0.8, rough 0.01 m": RunConfig(
        torque_limit=8.0, mass_scale=0.8, roughness=0.01
    ),  # fmt: skip
}


@pytest.mark.parametrize("run", OPEN_LOOP_CASES.values(), ids=OPEN_LOOP_CASES.keys())
def test_torque_env_reproduces_simulate_on_the_mujoco_engine(run):
    samples, arr, success, physics = run_pair(run, cpg=False)
    assert_parity(samples, arr, success, physics, cpg=False)
    want = TORQUES if math.isinf(run.torque_limit) else np.clip(TORQUES, -8.0, 8.0)
    np.testing.assert_array_equal(samples["torque"][0], want)  # the env clips its action
    # (simulate records the commanded torque; the engine clips inside its step, and the
    # trajectories above agree only if both clip alike)


@pytest.mark.parametrize("run", [RunConfig(), RunConfig(roughness=0.03, terrain_seed=1)],
                         ids=["level", "rough"])  # fmt: skip
def test_fall_matches_simulate(run):
    """Zero torque: the biped collapses; the kernel's 1 ms check trips with simulate's."""
    task = "rough" if run.roughness else "walk"
    kw = {"roughness": run.roughness, "terrain_seed": run.terrain_seed} if run.roughness else {}
    env = suite.load("taga_biped", task, task_kwargs={**kw, "time_limit": 3.0})
    ts = env.reset()
    while not ts.last():
        ts = env.step(np.zeros(6))
    engine = make_engine("mujoco", [run], nthread=1)
    res = simulate(engine, ZeroController(), 3.0).success
    assert res.reason[0] in FALLS
    assert env.physics.fall_reason() == res.reason[0]
    assert env.physics.fall_time() == pytest.approx(float(res.t_fail[0]), abs=1e-9)
    assert ts.discount == 0.0


# the existing check on the readers (ground forces, contact, anchors, velocities), the engine
# stepped by hand
@pytest.mark.parametrize(
    "task, kwargs, engine_kwargs",
    [
        ("walk", {}, {}),
        ("ramp", {"ramp_deg": -5.0}, {"ramp_deg": -5.0}),
        ("rough", {"roughness": 0.01}, {"terrains": Terrain(0.01)}),
    ],
)
def test_env_reproduces_the_mujoco_engine(task, kwargs, engine_kwargs):
    """cpg=True: the per-physics-step gates, anchors and CPG are MujocoEngine.step_cpg's."""
    env = suite.load("taga_biped", task, task_kwargs={"cpg": True, "u0": 4.0, **kwargs})
    policy = suite.cpg_policy(env)
    ts = env.reset()
    engine = MujocoEngine(1, nthread=1, **engine_kwargs)
    cpg = CPG(CPGParams(u0=4.0), n=1)
    physics = env.physics
    for _ in range(40):  # 0.4 s
        ts = env.step(policy(ts))
        for _ in range(100):
            engine.step_cpg(cpg)
        obs = engine.observe()
        q, qd = physics.generalized()
        np.testing.assert_allclose(q, obs.q[0], rtol=0, atol=1e-10)
        np.testing.assert_allclose(qd, obs.qd[0], rtol=0, atol=1e-8)
        np.testing.assert_allclose(physics.cpg_state()[0], cpg.u[0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(physics.ground_forces(), obs.ground_force[0], atol=1e-5)
        np.testing.assert_array_equal(physics.contact() > 0, obs.contact[0])
        np.testing.assert_allclose(ts.observation["velocities"], obs.xd[0], atol=1e-8)
        np.testing.assert_allclose(physics.anchors(), engine.anchor[0], atol=1e-10)
        if ts.last():
            break


# ----------------------------------------------------------------------------- pieces


@pytest.mark.parametrize(
    "options",
    [Options(), Options(feedback="cpp", ankle_gate="force")],
)
def test_fast_cpg_matches_cpg_step(options):
    rng = np.random.default_rng(1)
    params = CPGParams(u0=5.0)
    ref = CPG(params, n=1, options=options)
    fast = kernel.FastCPG(params, options)
    z = np.zeros(24)
    for _ in range(200):
        theta = 0.5 * np.pi + 0.3 * rng.standard_normal(4)
        w = rng.standard_normal(2)
        fg = rng.choice([0.0, 300.0, -5.0], size=2)
        feed = fast.feedback(*theta, *w, float(fg[0] > 0), float(fg[1] > 0))
        np.testing.assert_allclose(feed, ref.feedback(theta[None], w[None], fg[None])[0],
                                   rtol=0, atol=1e-14)  # fmt: skip
        tr_ref = ref.step(theta[None], w[None], fg[None], 1e-4)[0]
        z, tr = fast.step(z, tuple(theta), w[0], w[1], fg[0], fg[1], 1e-4)
        np.testing.assert_allclose(z[:12], ref.u[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(z[12:], ref.v[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(tr, tr_ref, rtol=0, atol=1e-9)


def test_fall_check_matches_success_monitor_state_by_state():
    """Random states near every threshold (and past several at once): the same verdict."""
    rng = np.random.default_rng(2)
    terrain = Terrain(0.05, 4)
    k = kernel.Kernel(BodyParams(), Options(), terrain, math.inf, None, DEFAULT_CRITERIA)
    seen = set()
    for i in range(2000):
        hip = np.array([rng.uniform(-2, 5), rng.uniform(0.3, 1.3)])
        feet = np.column_stack([hip[0] + rng.uniform(-0.6, 0.6, 2), rng.uniform(-0.1, 1.4, 2)])
        contact = rng.random(2) < 0.3
        vmax = float(rng.choice([1.0, 1e4, np.inf]) if i % 50 == 0 else rng.uniform(0, 5))
        if i % 97 == 0:
            hip[1] = np.nan
        code = k.fall_check(hip[0], hip[1], *feet[0], *feet[1], bool(contact.any()), vmax)
        mon = SuccessMonitor(1)
        hg = np.array([k.terrain_height(hip[0])])
        fg = np.array([[k.terrain_height(feet[0, 0]), k.terrain_height(feet[1, 0])]])
        failed = mon.update(0.0, hip[None], feet[None], hg, fg, contact[None],
                            velocity_max=np.array([vmax]))  # fmt: skip
        want = str(mon.result(1.0).reason[0]) if failed[0] else "ok"
        assert REASONS[code] == want, (i, hip, feet, contact, vmax)
        seen.add(want)
    assert seen == {"ok", *FALLS}


# ----------------------------------------------------------------------------- constants


def test_kernel_constants_come_from_their_homes():
    assert kernel.CHECK_EVERY == 10  # 1 ms at the exact mode's 1e-4 s
    assert kernel.CHECK_EVERY == simulate_module.check_every_steps(DT)
    assert simulate_module.check_every_steps(5e-4) == 2  # the same 1 ms in the fast mode
    assert kernel.GATES == slice(ACT["torque"].stop, NU) and kernel.TORQUE == ACT["torque"]
    assert mujoco_engine.MIDPOINT == 0.5
    assert taga_biped._PHYSICS_TIMESTEP == mujoco_engine.DT
    env = suite.load("taga_biped", "walk")
    assert env.physics.model.nuserdata == kernel.NUSERDATA
    assert kernel.FALL_TIME < kernel.NUSERDATA and kernel.ACTION.stop <= kernel.FALL_CODE
