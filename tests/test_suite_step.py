"""The suite's step (biped_mj.suite.taga_biped.Physics.step) against the engines.

The suite's Physics runs the MuJoCo engine's own compiled step rules for its one simulation
(:func:`biped_mj.physics.fused_step.run_data`: anchors, gates, the CPG, the torque limit, the
ankle gate and the fall criteria, on the dm_control MjData). Held here:

* against the reference (:class:`biped_mj.physics.reference.ReferenceEngine`, the paper's
  equations in maximal coordinates): the suite's trajectory every 1 ms, CPG-driven on a ramp
  and open loop (with a mass scale), within the engine-agreement bounds of
  ``tests/test_agreement.py`` (the MuJoCo engine's own distance from the reference);
* against ``simulate(MujocoEngine, controller)`` (the path of the grids and the CLI), with the
  same rules but its own loop, Batch and model: the CPG and constant torques, with a torque
  limit that clips, a mass scale != 1, rough ground and a ramp, in both physics modes, sampled
  every control step (10 ms). The two are the same bits, except with a mass scale, whose
  compiled constants differ by rounding between the suite's model and the engine's Batch
  (:func:`~biped_mj.suite.taga_biped.make_physics`): measured q <= 1.2e-15, qd <= 7.8e-15,
  CPG u <= 6.7e-15 there;
* the fall check: the same reason at the same time as ``simulate``'s SuccessMonitor, in both
  physics modes (the check runs every 1 ms: 10 exact or 2 fast steps);
* the readers (ground forces, contact, anchors, velocities) against the engine stepped by hand.

Units: SI (m, s, N m, rad).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from biped_mj import suite
from biped_mj.control.cpg import CPG, CPGParams
from biped_mj.experiments import agreement
from biped_mj.experiments.simulate import ConstantController, ZeroController, simulate
from biped_mj.physics.config import PhysicsMode, RunConfig, make_engine
from biped_mj.physics.mujoco_engine import MujocoEngine
from biped_mj.physics.terrain import Terrain

FALLS = ("low_hip", "foot_above_hip", "jump", "nonfinite", "unstable")
#: open-loop torques Tr1..Tr6 (N m), biped_mj.experiments.agreement's
TORQUES = np.array(agreement.TORQUES, dtype=float)
SECONDS = 0.4
#: agreement with simulate(MujocoEngine) where a mass scale makes the models differ by
#: rounding: q (m, rad), qd (m/s, rad/s), CPG u (measured <= 1.2e-15, 7.8e-15, 6.7e-15)
ATOL_Q, ATOL_QD, ATOL_U = 1e-13, 1e-12, 1e-12


def env_for(run: RunConfig, cpg: bool, seconds: float, physics: str = "exact"):
    """The suite env of a RunConfig (the task that takes its settings)."""
    task = "rough" if run.roughness > 0 else ("ramp" if run.ramp_deg else "walk")
    kw = {"cpg": cpg, "u0": run.u0, "mass_scale": run.mass_scale,
          "torque_limit": run.torque_limit, "time_limit": seconds, "physics": physics}  # fmt: skip
    if task != "walk":
        kw["ramp_deg"] = run.ramp_deg
    if task == "rough":
        kw.update(roughness=run.roughness, terrain_seed=run.terrain_seed)
    return suite.load("taga_biped", task, task_kwargs=kw)


def run_pair(run: RunConfig, cpg: bool, physics: str = "exact", seconds: float = SECONDS):
    """The same scenario in a suite env and in simulate(MujocoEngine): both histories.

    Returns (env samples, engine recording arrays, engine SuccessResult, physics), the env
    sampled after each control step (q, qd, CPG u, torques) until its episode ends.
    """
    env = env_for(run, cpg, seconds, physics)
    action = np.zeros(6) if cpg else TORQUES
    ts = env.reset()
    samples = {"q": [], "qd": [], "u": [], "torque": []}
    while not ts.last():
        ts = env.step(action)
        q, qd = env.physics.generalized()
        samples["q"].append(q)
        samples["qd"].append(qd)
        samples["u"].append(env.physics.cpg_state()[0])
        samples["torque"].append(env.physics.torques())
    mode = PhysicsMode.named(physics)
    engine = make_engine("mujoco", [run], nthread=1, dt=mode.dt, integrator=mode.integrator)
    if cpg:
        ctrl = CPG(CPGParams(u0=run.u0), n=1)
        ctrl.physics_rate = True
    else:
        ctrl = ConstantController(TORQUES)
    res = simulate(engine, ctrl, seconds, record_every=int(round(0.01 / mode.dt)))
    arr = res.recording.arrays()
    return {k: np.array(v) for k, v in samples.items()}, arr, res.success, env.physics


def assert_parity(samples, arr, success, physics, cpg: bool) -> int:
    """The env's samples equal the engine's recording (rows 1.. = after each 10 ms): the same
    bits at mass scale 1, else to rounding; and its fall check gave the same verdict at the
    same time. Returns the number of samples compared."""
    bits = physics.config.run.mass_scale == 1.0
    tol = {"q": 0.0 if bits else ATOL_Q, "qd": 0.0 if bits else ATOL_QD,
           "u": 0.0 if bits else ATOL_U}  # fmt: skip
    n = len(samples["q"])
    q_eng = arr["q"][1 : n + 1, 0]
    qd_eng = arr["qd"][1 : n + 1, 0]
    alive = np.all(np.isfinite(q_eng), axis=1)  # the engine's recording is NaN after a fall
    k = int(alive.sum()) if alive.all() else int(np.argmin(alive))
    assert k > 0
    np.testing.assert_allclose(samples["q"][:k], q_eng[:k], rtol=0, atol=tol["q"])
    np.testing.assert_allclose(samples["qd"][:k], qd_eng[:k], rtol=0, atol=tol["qd"])
    if cpg:
        np.testing.assert_allclose(samples["u"][:k], arr["cpg_u"][1 : k + 1, 0], rtol=0,
                                   atol=tol["u"])  # fmt: skip
    reason = str(success.reason[0])
    if reason in FALLS:
        assert physics.fall_reason() == reason
        assert physics.fall_time() == pytest.approx(float(success.t_fail[0]), abs=1e-9)
    else:
        assert physics.fall_reason() is None
    return k


# ----------------------------------------------------------------------------- the reference


def suite_trajectory(run: RunConfig, cpg: bool, seconds: float) -> np.ndarray:
    """q (T, 6) of the suite's Physics every 1 ms from the episode start (10 exact steps)."""
    env = env_for(run, cpg, seconds)
    env.reset()
    physics = env.physics
    physics.set_control(np.zeros(6) if cpg else TORQUES)
    qs = [physics.generalized()[0]]
    for _ in range(int(round(seconds / 1e-3))):
        physics.step(10)
        qs.append(physics.generalized()[0])
    assert physics.fall_reason() is None
    return np.array(qs)


@pytest.mark.parametrize(
    "run, cpg, hip_bound, angle_bound",
    [  # tests/test_agreement.py's bounds (2-3x the MuJoCo engine's measured distance)
        (RunConfig(u0=4.5, ramp_deg=-2.8), True, 3e-5, 1.5e-4),
        (RunConfig(mass_scale=1.2), False, 1e-5, 2e-5),
    ],
    ids=["cpg on a -2.8 deg ramp", "open loop, mass scale 1.2"],
)
def test_suite_agrees_with_the_reference_engine(run, cpg, hip_bound, angle_bound):
    """0.3 s: the suite's step against the paper's equations (maximal coordinates, RK4 with
    every switch at every stage), as the MuJoCo engine does (measured: hip 1.1e-5 m, angles
    6.3e-5 rad with the CPG; 5.5e-6 m, 1.4e-5 rad open loop); the right foot lands at 27 ms."""
    seconds = 0.3
    ref = agreement.trajectory("reference", [run], seconds, cpg=cpg)[:, 0]
    q = suite_trajectory(run, cpg, seconds)
    assert q.shape == ref.shape == (301, 6) and np.all(np.isfinite(ref))
    d = np.abs(q - ref)
    assert d[:, :2].max() < hip_bound
    assert d[:, 2:].max() < angle_bound
    assert np.abs(q[-1] - q[0]).max() > 0.05  # it moved


# ----------------------------------------------------------------------------- the MuJoCo engine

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


FAST_CASES = {
    "cpg, level": (RunConfig(u0=4.5), True),
    "cpg, rough 0.01 m, 40 N m": (RunConfig(u0=4.5, roughness=0.01, torque_limit=40.0), True),
    "constant torques, mass scale 1.2": (RunConfig(mass_scale=1.2), False),
}


@pytest.mark.parametrize("run, cpg", FAST_CASES.values(), ids=FAST_CASES.keys())
def test_fast_mode_env_reproduces_simulate_on_the_mujoco_engine(run, cpg):
    """physics="fast" (implicitfast at 5e-4 s): the engine's fast mode, 20 steps a control
    step, the fall check every 2 steps (1 ms)."""
    samples, arr, success, physics = run_pair(run, cpg=cpg, physics="fast", seconds=1.0)
    assert physics.model.opt.timestep == 5e-4
    k = assert_parity(samples, arr, success, physics, cpg=cpg)
    assert k >= 30


@pytest.mark.parametrize("physics", ["exact", "fast"])
@pytest.mark.parametrize("run", [RunConfig(), RunConfig(roughness=0.03, terrain_seed=1)],
                         ids=["level", "rough"])  # fmt: skip
def test_fall_matches_simulate(run, physics):
    """Zero torque: the biped collapses; the suite's 1 ms check trips with simulate's."""
    task = "rough" if run.roughness else "walk"
    kw = {"roughness": run.roughness, "terrain_seed": run.terrain_seed} if run.roughness else {}
    env = suite.load("taga_biped", task,
                     task_kwargs={**kw, "time_limit": 3.0, "physics": physics})  # fmt: skip
    ts = env.reset()
    while not ts.last():
        ts = env.step(np.zeros(6))
    mode = PhysicsMode.named(physics)
    engine = make_engine("mujoco", [run], nthread=1, dt=mode.dt, integrator=mode.integrator)
    res = simulate(engine, ZeroController(), 3.0).success
    assert res.reason[0] in FALLS
    assert env.physics.fall_reason() == res.reason[0]
    assert env.physics.fall_time() == pytest.approx(float(res.t_fail[0]), abs=1e-9)
    assert ts.discount == 0.0


# the readers (ground forces, contact, anchors, velocities), the engine stepped by hand
@pytest.mark.parametrize(
    "task, kwargs, engine_kwargs",
    [
        ("walk", {}, {}),
        ("ramp", {"ramp_deg": -5.0}, {"ramp_deg": -5.0}),
        ("rough", {"roughness": 0.01}, {"terrains": Terrain(0.01)}),
    ],
)
def test_env_reproduces_the_mujoco_engine(task, kwargs, engine_kwargs):
    """cpg=True: the per-physics-step gates, anchors and CPG are MujocoEngine.step_cpg's, and
    the readers are its observation's."""
    env = suite.load("taga_biped", task, task_kwargs={"cpg": True, "u0": 4.0, **kwargs})
    policy = suite.cpg_policy(env)
    ts = env.reset()
    engine = MujocoEngine(1, nthread=1, **engine_kwargs)
    cpg = CPG(CPGParams(u0=4.0), n=1)
    physics = env.physics
    contacts = 0
    for _ in range(40):  # 0.4 s
        ts = env.step(policy(ts))
        for _ in range(100):
            engine.step_cpg(cpg)
        obs = engine.observe()
        q, qd = physics.generalized()
        np.testing.assert_allclose(q, obs.q[0], rtol=0, atol=ATOL_Q)
        np.testing.assert_allclose(qd, obs.qd[0], rtol=0, atol=ATOL_QD)
        np.testing.assert_allclose(physics.cpg_state()[0], cpg.u[0], rtol=0, atol=ATOL_U)
        np.testing.assert_allclose(physics.ground_forces(), obs.ground_force[0], atol=1e-7)
        np.testing.assert_array_equal(physics.contact() > 0, obs.contact[0])
        np.testing.assert_allclose(ts.observation["velocities"], obs.xd[0], atol=ATOL_QD)
        np.testing.assert_allclose(physics.anchors(), engine.anchor[0], atol=ATOL_Q)
        np.testing.assert_allclose(physics.feet()[0], obs.feet[0], atol=ATOL_Q)
        assert physics.hip_height() == pytest.approx(q[1] - physics.terrain_height(q[0]))
        contacts += int(physics.contact().sum())
        if ts.last():
            break
    assert contacts > 0
