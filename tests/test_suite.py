"""The dm_control-style suite (biped_mj.suite), in the manner of dm_control's suite_test.py.

Units: SI (m, s, N m, rad). One control step = 0.01 s = 100 physics steps of 1e-4 s; a plain
control step costs ~2-3 ms, one with the internal CPG ~5 ms, so episodes here are short.
"""

from __future__ import annotations

import dataclasses
import math
import os
import pickle
import subprocess
import sys

import mujoco
import numpy as np
import pytest
from dm_control.mujoco.wrapper.mjbindings import constants
from dm_control.rl import control

from biped_mj import suite
from biped_mj.control.cpg import CPGParams
from biped_mj.errors import BipedError
from biped_mj.physics.config import PhysicsMode, RunConfig
from biped_mj.physics.params import INITIAL_ANGLES, INITIAL_HIP, Options
from biped_mj.physics.terrain import Terrain
from biped_mj.suite import taga_biped

TASKS = [dict(domain=d, task=t) for d, t in suite.ALL_TASKS]
OBS_SHAPES = {
    "limb_angles": (4,), "velocities": (14,), "feedback": (12,), "contact": (2,),
    "hip_height": (1,), "hip_speed": (1,), "u0": (1,), "ramp_deg": (1,),
}  # fmt: skip
FALLS = ("low_hip", "foot_above_hip", "jump", "nonfinite", "unstable")


def uniform_random_policy(action_spec, random=None):
    lo = np.where(np.abs(action_spec.minimum) >= constants.mjMAXVAL, -1.0, action_spec.minimum)
    hi = np.where(np.abs(action_spec.maximum) >= constants.mjMAXVAL, 1.0, action_spec.maximum)
    rs = np.random.RandomState(random)
    return lambda time_step: rs.uniform(lo, hi)


def step_environment(env, policy, num_episodes=2, max_steps_per_episode=5):
    for _ in range(num_episodes):
        time_step = env.reset()
        yield time_step
        n = 0
        while not time_step.last():
            time_step = env.step(policy(time_step))
            n += 1
            yield time_step
            if n >= max_steps_per_episode:
                break


def make_trajectory(domain, task, seed, **kwargs):
    env = suite.load(domain, task, task_kwargs={"random": seed, "init_noise": 0.02})
    policy = uniform_random_policy(env.action_spec(), random=seed)
    return step_environment(env, policy, **kwargs)


# ----------------------------------------------------------------------------- registry


def test_registry_and_timing_of_a_loaded_task():
    assert len(suite.ALL_TASKS) == sum(len(t) for t in suite.TASKS_BY_DOMAIN.values())
    assert suite.TASKS_BY_DOMAIN == {"taga_biped": ("walk", "ramp", "rough")}
    assert ("taga_biped", "walk") in suite.BENCHMARKING
    env = suite.load("taga_biped", "walk")
    # what a user gets: the exact mode's physics, the paper's 100 Hz control and 10 s episodes
    from biped_mj.physics.params import CONTROL_DT, DT

    assert env.physics.model.opt.timestep == DT
    assert env.physics.model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert env.control_timestep() == pytest.approx(CONTROL_DT)
    assert env._step_limit == pytest.approx(10.0 / CONTROL_DT)
    # the fast mode on request: the same 100 Hz control, 20 physics steps a control step
    env = suite.load("taga_biped", "walk", task_kwargs={"physics": "fast"})
    assert env.physics.model.opt.timestep == 5e-4
    assert env.physics.model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert env.control_timestep() == pytest.approx(CONTROL_DT) and env._n_sub_steps == 20
    assert env.task.config.physics == PhysicsMode.named("fast")


def test_unknown_domain_and_task():
    assert issubclass(BipedError, ValueError)  # what dm_control's callers catch
    with pytest.raises(BipedError, match="'cheetah'"):
        suite.load("cheetah", "run")
    with pytest.raises(BipedError, match="'run'"):
        suite.load("taga_biped", "run")


@pytest.mark.parametrize(
    "task, kwargs, value",
    [
        ("ramp", {"ramp_deg": 31.0}, "31.0"),
        ("ramp", {"ramp_deg": -30.5}, "-30.5"),
        ("ramp", {"ramp_deg": math.nan}, "nan"),
        ("rough", {"roughness": -0.01}, "-0.01"),
        ("rough", {"roughness": math.nan}, "nan"),
        ("rough", {"terrain_seed": -1}, "-1"),
        ("walk", {"u0": math.nan}, "nan"),
        ("walk", {"u0": "fast"}, "fast"),
        ("walk", {"mass_scale": 0.0}, "0.0"),
        ("walk", {"torque_limit": -5.0}, "-5.0"),
        ("walk", {"time_limit": math.nan}, "nan"),
        ("walk", {"init_noise": -0.1}, "-0.1"),
        ("walk", {"cpg": "yes"}, "yes"),
        ("walk", {"ramp_deg": 5.0}, "ramp_deg"),  # the level task takes no ramp
        ("walk", {"speed": 1.0}, "speed"),
        ("walk", {"cpg_params": {"p_zz": 1.0}}, "p_zz"),
        ("walk", {"torque_limit": (10.0, 20.0)}, "six"),
        ("walk", {"physics": "slow"}, "slow"),
        ("walk", {"physics": 5e-4}, "0.0005"),
        ("walk", {"u0": True}, "True"),
    ],
)
def test_bad_task_kwargs_raise_value_error(task, kwargs, value):
    """Bad values raise BipedError (a ValueError, as dm_control's suite raises); the
    per-simulation ones are checked by RunConfig, as everywhere in biped_mj."""
    with pytest.raises(BipedError, match=value.replace(".", r"\.").replace("-", r"\-")):
        suite.load("taga_biped", task, task_kwargs=kwargs)


def test_config_composes_the_run_config():
    """BipedConfig's per-simulation fields are a RunConfig (its validation, its defaults: no
    torque limit); the CPG runs at the run's u0."""
    config = taga_biped._make_config(u0=4.0, cpg=True, cpg_params={"p_he": 80.0})
    assert config.run == RunConfig(u0=4.0)
    assert config.cpg_params.u0 == config.run.u0 == 4.0 and config.cpg_params.p_he == 80.0
    assert taga_biped.BipedConfig().run == RunConfig() and math.isinf(RunConfig().torque_limit)
    assert not hasattr(taga_biped.BipedConfig(), "u0")  # one home for each setting
    # a replaced run keeps one u0
    other = dataclasses.replace(config, run=RunConfig(u0=6.0))
    assert other.cpg_params.u0 == 6.0 and other.cpg_params.p_he == 80.0
    with pytest.raises(BipedError, match="cpg must be True or False"):
        taga_biped.BipedConfig(cpg=1)
    with pytest.raises(BipedError, match="run must be a RunConfig"):
        taga_biped.BipedConfig(run={"u0": 4.0})


# ----------------------------------------------------------------------------- model


@pytest.mark.parametrize("case", TASKS)
def test_components_have_names_and_two_cameras(case):
    env = suite.load(case["domain"], case["task"])
    model = env.physics.model
    for kind, size in [("body", "nbody"), ("joint", "njnt"), ("geom", "ngeom"),
                       ("site", "nsite"), ("camera", "ncam"), ("light", "nlight"),
                       ("hfield", "nhfield"), ("texture", "ntex"), ("material", "nmat"),
                       ("tendon", "ntendon"), ("actuator", "nu")]:  # fmt: skip
        for i in range(getattr(model, size)):
            assert model.id2name(i, kind) != "", f"unnamed {kind} {i}"
    assert model.ncam >= 2
    assert model.opt.timestep == 1e-4
    assert env.control_timestep() == pytest.approx(0.01)


def test_ramp_tilts_gravity_and_slope_camera():
    env = suite.load("taga_biped", "ramp", task_kwargs={"ramp_deg": 7.0})
    r = math.radians(7.0)
    g = env.physics.model.opt.gravity
    np.testing.assert_allclose(g, [-9.8 * math.sin(r), 0.0, -9.8 * math.cos(r)], atol=1e-12)
    # the slope camera's image "up" is the world vertical: opposite to gravity
    cam = env.physics.model.cam_mat0[env.physics.model.camera("slope").id].reshape(3, 3)
    np.testing.assert_allclose(cam[:, 1], -g / np.linalg.norm(g), atol=1e-9)
    assert env.reset().observation["ramp_deg"][0] == 7.0


def test_rough_has_heightfield_and_terrain_height():
    env = suite.load("taga_biped", "rough", task_kwargs={"roughness": 0.02, "terrain_seed": 3})
    assert env.physics.model.nhfield == 1
    terrain = Terrain(0.02, 3)
    from biped_mj.physics.terrain import height, terrain_table

    xs = np.array([-7.0, -5.0, -0.24, 0.0, 0.17, 3.33, 54.99, 60.0])
    expected = height(terrain_table([terrain]), xs[None])[0]
    got = [env.physics.terrain_height(x) for x in xs]
    np.testing.assert_array_equal(got, expected)
    ts = env.reset()
    assert ts.observation["hip_height"][0] == pytest.approx(1.09 - expected[3])


def test_get_model_and_assets():
    xml, assets = taga_biped.get_model_and_assets()
    assert xml.startswith("<mujoco") and 'name="slope"' in xml and assets == {}
    physics = taga_biped.Physics.from_xml_string(xml, assets)  # the dm_control route
    physics.reset(keyframe_id=0)
    assert physics.limb_angles() == pytest.approx(INITIAL_ANGLES, abs=1e-5)  # 6 digits in XML
    assert physics.config == taga_biped.BipedConfig()


#: a configuration unlike the default in everything the model shows
XML_CONFIG = taga_biped._make_config(ramp_deg=5.0, roughness=0.02, terrain_seed=3, u0=4.0,
                                     mass_scale=1.2, torque_limit=math.inf, cpg=True)  # fmt: skip


def test_xml_route_carries_the_configuration():
    """Physics.from_xml_string(*get_model_and_assets(config)) is the config's physics: the
    contact sees the heightfield's terrain, the ramp observation reads the gravity's ramp, the
    masses are scaled, and it walks as make_physics(config) does (to the XML's 6 digits)."""
    xml, assets = taga_biped.get_model_and_assets(XML_CONFIG)
    physics = taga_biped.Physics.from_xml_string(xml, assets)
    assert physics.config == XML_CONFIG
    assert taga_biped.model_config(physics.model) == XML_CONFIG
    exact = taga_biped.make_physics(XML_CONFIG)
    assert exact.config == XML_CONFIG
    for x in (-0.24, 0.17, 0.37, 3.33):
        assert physics.terrain_height(x) == exact.terrain_height(x) != 0.0
    np.testing.assert_allclose(physics.model.body_mass, exact.model.body_mass, rtol=1e-6)
    np.testing.assert_allclose(physics.model.opt.gravity, exact.model.opt.gravity, rtol=1e-6)
    envs = [control.Environment(p, suite.Walk(XML_CONFIG), time_limit=0.5,
                                control_timestep=0.01) for p in (physics, exact)]  # fmt: skip
    steps = [env.reset() for env in envs]
    assert steps[0].observation["ramp_deg"][0] == 5.0
    for _ in range(50):
        steps = [env.step(np.zeros(6)) for env in envs]
    for name in steps[1].observation:
        np.testing.assert_allclose(steps[0].observation[name], steps[1].observation[name],
                                   rtol=0, atol=1e-6, err_msg=name)  # measured <= 1.5e-7
    assert physics.fall_reason() is None and np.abs(physics.cpg_state()[0]).max() > 0.1
    # the other dm_control routes carry it too
    assert physics.copy().config == XML_CONFIG
    assert pickle.loads(pickle.dumps(physics)).config == XML_CONFIG
    assert taga_biped.Physics.from_model(physics.model).config == XML_CONFIG


def test_xml_route_refuses_a_model_without_or_against_its_configuration():
    from biped_mj.physics.model import build_spec

    bare = build_spec().to_xml()  # the scene with no configuration in it
    with pytest.raises(ValueError, match="no taga_biped configuration"):
        taga_biped.Physics.from_xml_string(bare)
    # a configuration that contradicts the model: flat-level XML, rough-ramp configuration
    xml, _ = taga_biped.get_model_and_assets()
    text = taga_biped.config_to_json(taga_biped.BipedConfig())
    assert xml.count(text) == 1
    for wrong, match in [
        (taga_biped.BipedConfig(run=RunConfig(ramp_deg=5.0)), "gravity"),
        (taga_biped.BipedConfig(run=RunConfig(mass_scale=1.2)), "mass"),
        (taga_biped.BipedConfig(run=RunConfig(roughness=0.02)), "rough terrain"),
        (taga_biped.BipedConfig(physics=PhysicsMode.named("fast")), "integrator"),
    ]:
        with pytest.raises(BipedError, match=match):
            taga_biped.Physics.from_xml_string(xml.replace(text, taga_biped.config_to_json(wrong)))
    with pytest.raises(ValueError, match="not a taga_biped configuration"):
        taga_biped.Physics.from_xml_string(xml.replace(text, '{"format": 1, "config": {}}'))
    # configure() checks as well, and a task refuses a physics of another configuration
    physics = taga_biped.make_physics()
    with pytest.raises(ValueError, match="gravity"):
        physics.configure(dataclasses.replace(physics.config,
                                              run=RunConfig(ramp_deg=3.0)))  # fmt: skip
    env = control.Environment(physics, suite.Walk(XML_CONFIG))
    with pytest.raises(ValueError, match="different taga_biped configurations"):
        env.reset()


def test_config_json_round_trip():
    for config in (taga_biped.BipedConfig(), XML_CONFIG,
                   dataclasses.replace(XML_CONFIG, options=Options(knee="printed")),
                   taga_biped._make_config(torque_limit=(50.0, 50.0, 30.0, 30.0, 20.0, 20.0),
                                           physics="fast")):  # fmt: skip
        text = taga_biped.config_to_json(config)
        assert taga_biped.config_from_json(text) == config


# ----------------------------------------------------------------------------- specs


@pytest.mark.parametrize("case", TASKS)
def test_task_conforms_to_spec(case):
    env = suite.load(case["domain"], case["task"])
    obs_spec = env.observation_spec()
    assert list(obs_spec) == list(OBS_SHAPES)
    spec = env.action_spec()
    assert spec.shape == (6,)  # no torque limit by default: the spec's finite stand-in
    np.testing.assert_array_equal(spec.minimum, -constants.mjMAXVAL)
    np.testing.assert_array_equal(spec.maximum, constants.mjMAXVAL)
    for ts in step_environment(env, uniform_random_policy(spec, 0), 1, 3):
        obs = dict(ts.observation)
        for name, s in obs_spec.items():
            arr = obs.pop(name)
            assert arr.shape == s.shape == OBS_SHAPES[name], name
            assert arr.dtype == s.dtype == np.float64, name
            assert np.all(np.isfinite(arr)), name
        assert not obs
        if ts.first():
            assert ts.reward is None and ts.discount is None
        else:
            assert isinstance(ts.reward, float) and 0.0 <= ts.reward <= 1.0
            assert isinstance(ts.discount, float) and 0.0 <= ts.discount <= 1.0


def test_torque_limit_spec_and_clipping():
    env = suite.load("taga_biped", "walk")  # the default: no limit (the paper's model)
    assert np.all(env.action_spec().maximum == constants.mjMAXVAL)
    env.reset()
    env.step(np.full(6, 2e3))
    np.testing.assert_array_equal(env.physics.action(), 2e3)
    # one limit per joint (Tr1..Tr6), as RunConfig takes it
    env = suite.load("taga_biped", "walk", task_kwargs={"torque_limit": (50, 50, 30, 30, 20, 20)})
    np.testing.assert_array_equal(env.action_spec().maximum, [50, 50, 30, 30, 20, 20])
    env.reset()
    env.step(np.full(6, -100.0))
    np.testing.assert_array_equal(env.physics.action(), [-50, -50, -30, -30, -20, -20])
    env = suite.load("taga_biped", "walk", task_kwargs={"torque_limit": 50.0})
    env.reset()
    env.step(np.array([100.0, -100.0, 10.0, -10.0, 60.0, 0.0]))
    np.testing.assert_array_equal(env.physics.action(), [50, -50, 10, -10, 50, 0])
    # what acted: the ankle torque of a foot in the air is removed by the plant (D4)
    fg = env.physics.ground_forces()
    np.testing.assert_array_equal(env.physics.torques(),
                                  [50, -50, 10, -10, 50 * (fg[1] > 0), 0])  # fmt: skip
    with pytest.raises(ValueError, match="6 torques"):
        env.step(np.zeros(5))


def test_environment_kwargs_and_fresh_observation_arrays():
    env = suite.load("taga_biped", "walk", environment_kwargs={"flat_observation": True})
    assert set(env.observation_spec()) == {control.FLAT_OBSERVATION_KEY}
    assert env.reset().observation[control.FLAT_OBSERVATION_KEY].shape == (36,)
    env = suite.load("taga_biped", "walk")
    first = env.reset()
    second = env.step(np.zeros(6))
    for name, arr in first.observation.items():
        assert not np.may_share_memory(arr, second.observation[name]), name


def test_time_limit_ends_with_discount_one():
    env = suite.load("taga_biped", "walk", task_kwargs={"time_limit": 0.05})
    ts = env.reset()
    steps = 0
    while not ts.last():
        ts = env.step(np.zeros(6))
        steps += 1
    assert steps == 5 and ts.discount == 1.0
    assert env.physics.time() == pytest.approx(0.05)


# ----------------------------------------------------------------------------- episodes


def test_initial_state_is_the_papers():
    env = suite.load("taga_biped", "walk")
    obs = env.reset().observation
    np.testing.assert_array_equal(obs["limb_angles"], INITIAL_ANGLES)
    np.testing.assert_array_equal(env.physics.hip_position(), INITIAL_HIP)
    np.testing.assert_array_equal(obs["velocities"], 0.0)
    np.testing.assert_array_equal(obs["contact"], 0.0)  # both feet start just above y = 0
    assert obs["hip_height"][0] == 1.09 and obs["u0"][0] == CPGParams().u0
    obs2 = env.reset().observation  # deterministic by default
    for k in obs:
        np.testing.assert_array_equal(obs[k], obs2[k])


def test_environment_is_deterministic():
    t1 = make_trajectory("taga_biped", "walk", seed=0)
    t2 = make_trajectory("taga_biped", "walk", seed=0)
    for a, b in zip(t1, t2, strict=True):
        assert a.step_type == b.step_type and a.reward == b.reward
        assert a.discount == b.discount
        for k in a.observation:
            np.testing.assert_array_equal(a.observation[k], b.observation[k], err_msg=k)


def test_init_noise_perturbs_with_the_seed():
    env = suite.load("taga_biped", "rough", task_kwargs={"random": 42, "init_noise": 0.05,
                                                         "roughness": 0.03})  # fmt: skip
    o1, o2 = env.reset().observation, env.reset().observation
    assert not np.array_equal(o1["limb_angles"], o2["limb_angles"])
    for _ in range(20):  # no foot starts below the terrain
        env.reset()
        p = env.physics.foot_positions()
        assert all(p[j, 1] >= env.physics.terrain_height(p[j, 0]) for j in range(2))


def test_zero_torque_falls_and_terminates_with_discount_zero():
    """Taga's biped without torques collapses: the episode ends with discount 0."""
    env = suite.load("taga_biped", "walk")
    ts = env.reset()
    n = 0
    while not ts.last():
        ts = env.step(np.zeros(6))
        n += 1
        if not ts.last():
            assert ts.discount == 1.0 and env.physics.fall_reason() is None
    assert ts.discount == 0.0 and n < 300
    assert env.physics.fall_reason() in FALLS
    assert env.physics.hip_height() < 0.6 or env.physics.fall_reason() != "low_hip"
    assert env.step(np.zeros(6)).first()  # dm_control restarts after LAST
    assert env.physics.fall_reason() is None and math.isnan(env.physics.fall_time())


def test_reward_shape():
    env = suite.load("taga_biped", "walk")
    env.reset()
    physics, task = env.physics, env.task
    assert task.get_reward(physics) == 0.0  # at rest
    for v, r in [(0.3, 0.5), (0.6, 1.0), (2.0, 1.0), (-1.0, 0.0)]:
        physics.data.qvel[0] = v
        assert task.get_reward(physics) == pytest.approx(r)
    physics.data.qpos[1] = 0.59  # hip below 0.6 m: no reward
    assert task.get_reward(physics) == 0.0


def test_visualize_reward_colours_the_hip():
    env = suite.load("taga_biped", "walk", visualize_reward=True)
    env.reset()
    rgba = env.physics.named.model.mat_rgba["hip"]
    np.testing.assert_allclose(rgba, taga_biped._HIP_RGBA)
    env.physics.data.qvel[0] = 0.6
    env.task.after_step(env.physics)
    np.testing.assert_allclose(env.physics.named.model.mat_rgba["hip"], taga_biped._HIP_HIGHLIGHT)


def test_copy_and_pickle_carry_config_and_state():
    env = suite.load("taga_biped", "rough", task_kwargs={"cpg": True, "u0": 4.0})
    env.reset()
    for _ in range(20):
        env.step(np.zeros(6))
    for make in (lambda p: p.copy(), lambda p: pickle.loads(pickle.dumps(p))):
        other = make(env.physics)
        assert other.config == env.physics.config
        np.testing.assert_array_equal(other.cpg_state()[0], env.physics.cpg_state()[0])
        other.step(100)
        env.physics.step(100)
        np.testing.assert_array_equal(other.generalized()[0], env.physics.generalized()[0])


def test_get_state_set_state_round_trip():
    env = suite.load("taga_biped", "walk", task_kwargs={"cpg": True})
    env.reset()
    env.step(np.zeros(6))
    physics = env.physics
    state = physics.get_state()
    assert state.size == 6 + 6 + 6 + taga_biped.NUSERDATA
    physics.step(300)
    after = physics.get_state()
    physics.set_state(state)
    physics.step(300)
    np.testing.assert_array_equal(physics.get_state(), after)


# ----------------------------------------------------------------------------- the CPG


def test_cpg_walks_in_the_env():
    """The paper's CPG (inside the physics) walks 3 s on the level at u0 = 4."""
    env = suite.load("taga_biped", "walk", task_kwargs={"cpg": True, "u0": 4.0})
    policy = suite.cpg_policy(env)
    ts = env.reset()
    total = 0.0
    for _ in range(300):
        ts = env.step(policy(ts))
        total += ts.reward
        assert not ts.last(), env.physics.fall_reason()
    assert env.physics.hip_position()[0] > 2.0
    assert env.physics.fall_reason() is None and total > 100.0
    assert env.physics.time() == pytest.approx(3.0)


def test_cpg_policy_on_plain_env_and_residual():
    env = suite.load("taga_biped", "walk", task_kwargs={"u0": 4.0, "time_limit": 0.5})
    policy = suite.cpg_policy(env)
    ts = env.reset()
    while not ts.last():
        action = policy(ts)
        assert action.shape == (6,) and np.all(np.isfinite(action))
        ts = env.step(action)
    assert env.physics.fall_reason() is None and env.physics.hip_position()[0] > 0.0
    cpg_env = suite.load("taga_biped", "walk", task_kwargs={"cpg": True})
    with pytest.raises(ValueError, match="own CPG"):
        suite.cpg_policy(cpg_env, params=CPGParams(u0=9.0))
    # the action is a residual on top of the CPG: a constant offset shows in the torques
    cpg_env.reset()
    cpg_env.step(np.zeros(6))
    base = cpg_env.physics.torques()
    cpg_env.reset()
    cpg_env.step(np.full(6, 7.0))
    # (the ankles: the plant removes the torque of a foot in the air, residual included)
    fg = cpg_env.physics.ground_forces()
    offset = np.array([7.0, 7.0, 7.0, 7.0, 7.0 * (fg[1] > 0), 7.0 * (fg[3] > 0)])
    assert np.all(np.abs(cpg_env.physics.torques() - base - offset) < 5.0)


def test_viewer_entry_point(monkeypatch):
    from biped_mj.suite import __main__ as entry
    from biped_mj.suite import display, viewer

    monkeypatch.setattr(display, "display_problem", lambda: None)  # as with a display
    seen = {}
    def launch(env, policy, camera=None):
        seen.update(env=env, pol=policy)

    monkeypatch.setattr(viewer, "launch", launch)
    entry.main(["ramp", "--cpg", "--u0", "4", "--ramp-deg", "3"])
    assert viewer.tracking_camera(seen["env"]) == "slope"
    assert seen["env"].task.cpg and seen["env"].task.config.run.ramp_deg == 3.0
    ts = seen["env"].reset()
    assert seen["pol"](ts).shape == (6,)
    # a bad value: one line, exit status 2 (BipedError), the viewer not opened
    seen.clear()
    assert entry.main(["walk", "--roughness", "-1"]) == 2
    assert not seen


def test_viewer_refuses_an_unknown_camera(monkeypatch):
    from biped_mj.suite import display, viewer

    monkeypatch.setattr(display, "display_problem", lambda: None)  # as with a display
    env = suite.load("taga_biped", "walk")
    with pytest.raises(BipedError, match="no camera 'nope' .*side, slope"):
        viewer.launch(env, None, camera="nope")  # before any window


def _headless(**extra) -> dict:
    """This process's environment without a display and without MUJOCO_GL (the user's
    defaults: dm_control picks its backend, trying GLFW first)."""
    drop = ("DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL", "PYOPENGL_PLATFORM")
    return {**{k: v for k, v in os.environ.items() if k not in drop}, **extra}


def test_import_is_silent_without_a_display():
    """dm_control's GL probe (glfw.init() at import) used to print pyGLFW's GLFWError warning
    ("The DISPLAY environment variable is missing") on a plain import of the suite."""
    code = "from biped_mj import suite; from dm_control import _render; print(_render.BACKEND)"
    res = subprocess.run([sys.executable, "-c", code], env=_headless(), capture_output=True,
                         text=True, timeout=300)  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""
    assert res.stdout.strip() == "glfw"  # the backend dm_control picked before: unchanged


ENTRY_POINTS = {
    "suite": [sys.executable, "-m", "biped_mj.suite", "walk", "--cpg"],
    "view": [sys.executable, "-c", "import sys; from biped_mj.cli import main; "
                                   "sys.exit(main(['view', '--native']))"],
}  # fmt: skip


@pytest.mark.parametrize("entry", sorted(ENTRY_POINTS))
@pytest.mark.parametrize("display_var, why", [(None, "DISPLAY is not set"),
                                               (":12345", "GLFW cannot open it")])  # fmt: skip
def test_viewers_without_a_display_say_so_in_one_line(entry, display_var, why):
    """``python -m biped_mj.suite`` and ``biped-mj view``, with no display or one that cannot be
    opened: the same one-line error (the one check, biped_mj.suite.display), exit status 2, no
    traceback, no GLFW warning."""
    env = _headless(**({} if display_var is None else {"DISPLAY": display_var}))
    res = subprocess.run(ENTRY_POINTS[entry], env=env, capture_output=True, text=True,
                         timeout=300)  # fmt: skip
    assert res.returncode == 2, res.stderr
    lines = res.stderr.splitlines()
    assert len(lines) == 1, res.stderr
    assert f"error: the viewers need a display ({why}" in lines[0]
    assert "Xvfb" in lines[0]
