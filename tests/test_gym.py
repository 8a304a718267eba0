"""The Gymnasium environments (biped_mj.gym): registration, Gymnasium's checker, determinism,
episode ends, reset options, the batched vector env against single envs, rendering.

Real MuJoCo throughout. Units: SI (m, s, N m, rad). One env step = 10 ms (100 exact or 20 fast
physics steps); an exact step with the CPG costs ~5 ms here, so most episodes are fast-mode
and short.
"""

from __future__ import annotations

import math
import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env, data_equivalence
from gymnasium.vector import AutoresetMode

import biped_mj.gym
from biped_mj.control.cpg import CPG
from biped_mj.errors import BipedError
from biped_mj.experiments.grid import grid_points
from biped_mj.experiments.simulate import ZeroController, simulate
from biped_mj.gym import core
from biped_mj.gym.env import TagaBipedEnv
from biped_mj.gym.vector import TagaBipedVectorEnv
from biped_mj.physics.config import PhysicsMode, RunConfig, make_engine

WALK = biped_mj.gym.IDS["walk"]
FALLS = ("low_hip", "foot_above_hip", "jump", "nonfinite", "unstable", "diverged")


def episode(env, actions, seed=None, options=None):
    """(reset obs, [(obs, reward, terminated, truncated, info), ...]) until the episode ends
    or the actions run out."""
    obs, info = env.reset(seed=seed, options=options)
    out = []
    for a in actions:
        res = env.step(a)
        out.append(res)
        if res[2] or res[3]:
            break
    return (obs, info), out


def engine_q(run: RunConfig, controller, seconds: float, mode: str = "exact"):
    """simulate(MujocoEngine) of one configuration: q (T, 6) every 10 ms from t = 0, and the
    SuccessResult."""
    ph = PhysicsMode.named(mode)
    eng = make_engine("mujoco", [run], nthread=1, dt=ph.dt, integrator=ph.integrator)
    res = simulate(eng, controller, seconds, record_every=int(round(0.01 / ph.dt)))
    return res.recording.arrays()["q"][:, 0], res.success


# ---------------------------------------------------------------------------- registration


def test_ids_make_and_make_vec():
    assert set(biped_mj.gym.IDS.values()) == {
        "biped_mj/TagaBiped-walk-v0", "biped_mj/TagaBiped-ramp-v0", "biped_mj/TagaBiped-rough-v0",
    }  # fmt: skip
    env = gymnasium.make("biped_mj/TagaBiped-ramp-v0")
    assert isinstance(env.unwrapped, TagaBipedEnv)
    assert env.spec.max_episode_steps == core.MAX_EPISODE_STEPS == 1000
    assert isinstance(env, gymnasium.wrappers.TimeLimit)
    _, info = env.reset(seed=0)
    assert info["config"]["ramp_deg"] == 5.0  # the suite's ramp task default
    env = gymnasium.make("biped_mj.gym:biped_mj/TagaBiped-rough-v0", physics="fast")
    _, info = env.reset()
    assert info["config"]["roughness"] == 0.01
    assert env.unwrapped.settings.physics == PhysicsMode.named("fast")
    vec = gymnasium.make_vec(WALK, num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(vec.unwrapped, TagaBipedVectorEnv) and vec.num_envs == 3
    assert vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert vec.unwrapped.max_steps == 1000  # make_vec passes the registered max_episode_steps
    assert vec.observation_space.shape == (3, 27) and vec.action_space.shape == (3, 6)
    assert isinstance(gymnasium.make_vec(WALK, num_envs=2).unwrapped, TagaBipedVectorEnv)
    sync = gymnasium.make_vec(WALK, num_envs=2, vectorization_mode="sync")
    assert isinstance(sync, gymnasium.vector.SyncVectorEnv)


def test_module_prefix_registers_without_the_import():
    code = ("import sys, gymnasium; assert 'biped_mj.gym' not in sys.modules; "
            "env = gymnasium.make('biped_mj.gym:biped_mj/TagaBiped-walk-v0', physics='fast'); "
            "obs, _ = env.reset(seed=1); "
            "print(type(env.unwrapped).__name__, obs.shape)")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300)  # fmt: skip
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["TagaBipedEnv", "(27,)"]


# ---------------------------------------------------------------------------- checker, spaces


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"action_scale": "raw"}, {"cpg": "residual", "render_mode": "rgb_array"}],
    ids=["unit", "raw", "residual+render"],
)
def test_check_env_passes(kwargs):
    env = gymnasium.make(biped_mj.gym.IDS["rough"], physics="fast", width=64, height=48,
                         **kwargs).unwrapped  # fmt: skip
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    # the only warnings: the observation's unbounded Box (and raw torques' unbounded one)
    for w in caught:
        assert "infinity" in str(w.message) or "normalized" in str(w.message), w.message
    n = 51 if kwargs.get("cpg") == "residual" else 27
    assert env.observation_space.shape == (n,) and env.observation_space.dtype == np.float64
    assert len(env.observation_names) == len(set(env.observation_names)) == n
    assert len(env.observation_units) == n
    high = 1.0 if kwargs.get("action_scale", "unit") == "unit" else np.inf
    assert np.all(env.action_space.high == high) and np.all(env.action_space.low == -high)


def test_observation_layout_reads_the_state():
    """Each named component is what its name says, from the suite Physics' own readers."""
    env = TagaBipedEnv("ramp", physics="fast", cpg="residual")
    env.reset(options={"ramp_deg": -3.0, "u0": 6.0})
    for _ in range(30):
        obs, *_ = env.step(np.zeros(6))
    p = env.physics
    named = dict(zip(env.observation_names, obs, strict=True))
    q, qd = p.generalized()
    feet = p.foot_positions()
    assert named["hip_height"] == pytest.approx(p.hip_height(), abs=1e-12)
    assert [named[f"theta{i}"] for i in range(1, 5)] == pytest.approx(q[2:].tolist())
    assert [named[f"omega{i}"] for i in range(1, 5)] == pytest.approx(qd[2:].tolist())
    assert named["hip_vx"] == pytest.approx(p.hip_speed())
    assert named["l_foot_dx"] == pytest.approx(feet[1, 0] - q[0])
    assert named["r_foot_dy"] == pytest.approx(feet[0, 1] - q[1])
    assert [named["r_contact"], named["l_contact"]] == p.contact().tolist()
    assert [named[f"Fg{i}"] for i in range(1, 5)] == pytest.approx(p.ground_forces().tolist())
    assert (named["u0"], named["ramp_deg"]) == (6.0, -3.0)
    assert [named[f"cpg_u{i}"] for i in range(1, 13)] == p.cpg_state()[0].tolist()
    units = dict(zip(env.observation_names, env.observation_units, strict=True))
    assert (units["hip_height"], units["omega2"], units["Fg4"], units["ramp_deg"]) == (
        "m", "rad/s", "N", "deg")  # fmt: skip


# ---------------------------------------------------------------------------- the CPG


def test_residual_zero_action_is_the_cpg_walk_bit_for_bit():
    """cpg='residual' with a zero action reproduces simulate(MujocoEngine, CPG), every 10 ms,
    in the single env (the suite's compiled step) and in the vector env (the batched loop
    with a zero residual), on two configurations at once."""
    runs = [RunConfig(u0=4.5), RunConfig(u0=6.0, ramp_deg=-2.0)]
    seconds, k = 0.6, 60
    vec = TagaBipedVectorEnv(2, cpg="residual", physics="exact")
    vec.reset(options={"config": runs})
    vec_q = [[], []]
    for _ in range(k):
        vec.step(np.zeros((2, 6)))
        for i in range(2):
            vec_q[i].append(vec._engine.qpos[i].copy())
    for i, run in enumerate(runs):
        cpg = CPG(n=1, u0=run.u0)
        cpg.physics_rate = True
        q_eng, res = engine_q(run, cpg, seconds)
        assert res.reason[0] == "ok" or res.reason[0] == "slow"
        env = TagaBipedEnv("walk", cpg="residual")
        env.reset(options={"config": run})
        for j in range(k):
            env.step(np.zeros(6))
            q, _ = env.physics.generalized()
            np.testing.assert_array_equal(q, q_eng[j + 1])
        from biped_mj.physics.geometry import qpos_to_q

        np.testing.assert_array_equal(qpos_to_q(np.array(vec_q[i])), q_eng[1 : k + 1])


# ---------------------------------------------------------------------------- episodes


def test_same_seed_and_options_give_the_same_episode():
    env = TagaBipedEnv("rough", physics="fast", cpg="residual")
    opts = {"u0": (3.0, 8.0), "ramp_deg": (-5.0, 5.0), "terrain_seed": (0, 50)}
    rng = np.random.default_rng(3)
    actions = rng.uniform(-0.1, 0.1, (40, 6))
    a = episode(env, actions, seed=11, options=opts)
    b = episode(env, actions, seed=11, options=opts)
    c = episode(env, actions, seed=12, options=opts)
    assert data_equivalence(a, b, exact=True)
    assert not data_equivalence(a[0][1]["config"], c[0][1]["config"], exact=True)
    # a second env, made anew, gives the same episode
    assert data_equivalence(a, episode(TagaBipedEnv("rough", physics="fast", cpg="residual"),
                                       actions, seed=11, options=opts), exact=True)  # fmt: skip


def test_a_fall_terminates_with_the_success_tests_reason_and_time():
    """No torque: the biped sinks; the env terminates at the step of the success test's fall
    (checked every 1 ms), with the reason and time that simulate(MujocoEngine) gives."""
    env = gymnasium.make(WALK)
    (_, _), steps = episode(env, [np.zeros(6)] * 400, seed=0)
    obs, reward, terminated, truncated, info = steps[-1]
    _, res = engine_q(RunConfig(), ZeroController(), 4.0)
    assert terminated and not truncated and not any(s[2] for s in steps[:-1])
    assert info["reason"] == res.reason[0] and info["reason"] in FALLS
    assert info["t_fail"] == pytest.approx(float(res.t_fail[0]), abs=1e-9)
    assert info["success"] is False and info["reward_healthy"] == 0.0
    assert len(steps) == math.ceil(info["t_fail"] / 0.01 - 1e-9)  # the step it fell in
    assert "t_fail" not in steps[-2][4] and steps[-2][4]["reason"] == "slow"
    assert obs in env.observation_space


def test_the_paper_run_truncates_at_10_s_with_the_verdict():
    """The registered default (exact, 1000 steps): the CPG's walk at u0 4.5 is truncated (not
    terminated) at 10 s, and its verdict is the sweeps' (simulate)."""
    env = gymnasium.make(WALK, cpg="residual")
    (_, _), steps = episode(env, [np.zeros(6)] * 1005)
    assert len(steps) == 1000 == env.spec.max_episode_steps
    assert env.unwrapped.settings.time_limit == 10.0
    _, _, terminated, truncated, info = steps[-1]
    assert truncated and not terminated and not any(s[2] or s[3] for s in steps[:-1])
    assert info["time"] == pytest.approx(10.0, abs=1e-9)
    assert info["success"] is True and info["reason"] == "ok"
    assert info["mean_speed"] > 0.6


def test_reward_terms_and_weights():
    env = TagaBipedEnv("walk", physics="fast", forward_reward_weight=2.0, healthy_reward=0.5,
                       ctrl_cost_weight=3.0)  # fmt: skip
    env.reset(seed=0)
    a = np.array([0.5, -0.5, 2.0, 0.0, 0.1, -1.0])  # 2.0 is clipped to the Box's 1.0
    x0 = float(env.physics.data.qpos[0])
    _, reward, terminated, _, info = env.step(a)
    dx = float(env.physics.data.qpos[0]) - x0
    clipped = np.clip(a, -1, 1)
    assert info["reward_forward"] == pytest.approx(2.0 * dx / 0.01, rel=1e-12)
    assert info["reward_healthy"] == (0.0 if terminated else 0.5)
    assert info["reward_ctrl"] == pytest.approx(-3.0 * np.mean(clipped**2), rel=1e-12)
    assert reward == pytest.approx(info["reward_forward"] + info["reward_healthy"]
                                   + info["reward_ctrl"], rel=1e-12)  # fmt: skip
    raw = TagaBipedEnv("walk", physics="fast", action_scale="raw", ctrl_cost_weight=1.0)
    raw.reset()
    _, _, _, _, info = raw.step(np.array([80.0, 0, 12.0, 0, 0, 0]))  # 0.1 of each scale
    assert info["reward_ctrl"] == pytest.approx(-np.mean([0.01, 0, 0.01, 0, 0, 0]))


# ---------------------------------------------------------------------------- reset options


def test_reset_options_values_ranges_grid_and_defaults():
    env = TagaBipedEnv("walk", physics="fast", options={"u0": 7.0})
    _, info = env.reset()
    assert info["config"]["u0"] == 7.0  # the constructor's default options
    _, info = env.reset(options={"ramp_deg": 2.0, "mass_scale": 1.1, "torque_limit": 90.0})
    cfg = info["config"]
    assert (cfg["u0"], cfg["ramp_deg"], cfg["mass_scale"]) == (4.5, 2.0, 1.1)
    assert cfg["torque_limit"].tolist() == [90.0] * 6 and env.run_config.ramp_deg == 2.0
    _, info = env.reset(options={"torque_limit": [50, 60, 10, 10, 40, 40]})
    assert info["config"]["torque_limit"].tolist() == [50, 60, 10, 10, 40, 40]
    points = {tuple(p) for p in grid_points("train").tolist()}
    drawn = set()
    env.reset(seed=5)
    for _ in range(6):
        _, info = env.reset(options={"grid": "train", "roughness": (0.0, 0.02),
                                     "terrain_seed": (3, 4)})  # fmt: skip
        c = info["config"]
        assert (c["u0"], c["ramp_deg"]) in points
        assert 0.0 <= c["roughness"] <= 0.02 and c["terrain_seed"] in (3, 4)
        drawn.add((c["u0"], c["ramp_deg"]))
    assert len(drawn) > 1
    base = RunConfig(u0=5.5, ramp_deg=-1.0, roughness=0.005, terrain_seed=2)
    _, info = env.reset(options={"config": base, "mass_scale": 0.9})
    assert env.run_config == RunConfig(5.5, -1.0, 0.005, 2, 0.9)
    _, info = env.reset(options={})  # no options: the task's defaults
    assert env.run_config == RunConfig()


@pytest.mark.parametrize(
    "options, match",
    [
        ({"speed": 3.0}, "unknown reset option.*'speed'"),
        ({"ramp_deg": 45.0}, "ramp_deg.*45"),
        ({"u0": (8.0, 3.0)}, "u0.*low <= high.*8.0"),
        ({"u0": (3.0, math.inf)}, "u0.*finite"),
        ({"mass_scale": (0.5, -1.0)}, "mass_scale"),
        ({"grid": "train", "u0": 4.0}, "grid.*u0"),
        ({"grid": "nope"}, "unknown grid 'nope'"),
        ({"terrain_seed": 1.5}, "terrain_seed.*1.5"),
        ({"torque_limit": -5.0}, "torque_limit.*-5"),
        ({"config": {"u0": 3}}, "config must be a RunConfig"),
        ("u0=3", "reset options must be a dict"),
    ],
)
def test_bad_reset_options_name_the_bad_value(options, match):
    env = TagaBipedEnv("walk", physics="fast")
    with pytest.raises(BipedError, match=match):
        env.reset(options=options)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"task": "run"}, "task.*'run'"),
        ({"cpg": "full"}, "cpg.*'full'"),
        ({"action_scale": "newton"}, "action_scale.*'newton'"),
        ({"physics": "slow"}, "physics mode.*'slow'"),
        ({"torque_scale": [1, 2, 3]}, "torque_scale"),
        ({"torque_scale": 0.0}, "torque_scale"),
        ({"time_limit": 0.015}, "time_limit.*0.015"),
        ({"healthy_reward": -1.0}, "healthy_reward.*-1"),
        ({"options": {"u0": "fast"}}, "u0.*'fast'"),
        ({"render_mode": "human"}, "render_mode.*'human'"),
    ],
)
def test_bad_settings_name_the_bad_value(kwargs, match):
    with pytest.raises(BipedError, match=match):
        TagaBipedEnv(**kwargs)
    with pytest.raises(BipedError, match=match):
        TagaBipedVectorEnv(2, **kwargs)


def test_bad_actions_name_the_bad_value():
    env = TagaBipedEnv("walk", physics="fast")
    with pytest.raises(BipedError, match="reset"):
        env.step(np.zeros(6))
    env.reset()
    with pytest.raises(BipedError, match=r"shape \(6,\).*\(5,\)"):
        env.step(np.zeros(5))
    with pytest.raises(BipedError, match="finite.*nan"):
        env.step(np.array([0, 0, np.nan, 0, 0, 0]))
    vec = TagaBipedVectorEnv(2, physics="fast")
    vec.reset()
    with pytest.raises(BipedError, match=r"shape \(2, 6\)"):
        vec.step(np.zeros(6))
    with pytest.raises(BipedError, match="one RunConfig per environment"):
        vec.reset(options={"config": [RunConfig()]})


# ---------------------------------------------------------------------------- vector env

#: per-env configurations of the comparisons: level, ramps, rough, a torque limit that clips,
#: a low u0 (slow)
CONFIGS = [
    RunConfig(u0=4.5), RunConfig(u0=6.0, ramp_deg=3.0),
    RunConfig(u0=5.0, ramp_deg=-4.0, roughness=0.01, terrain_seed=3),
    RunConfig(u0=5.0, torque_limit=(150.0, 150.0, 20.0, 20.0, 100.0, 100.0)),
    RunConfig(u0=2.0, ramp_deg=1.0, roughness=0.02),
]


def compare_vector_with_sync(kwargs, configs, steps, scale, seed=0, exact=True, thrown=()):
    """The batched vector env against SyncVectorEnv of single envs (make_vec's two modes), the
    same configurations (reset option ``config``, one per env, then ``options`` ranges for the
    autoresets) and random actions (the envs ``thrown`` get action 1.0, which makes them fall
    within about 0.1 s, again and again): every step's obs, rewards, ends and infos. Returns
    the counts of terminations, truncations and autoreset steps seen."""
    n = len(configs)
    opts = {"u0": (3.0, 7.0), "ramp_deg": (-4.0, 4.0), "roughness": (0.0, 0.01)}
    vec = gymnasium.make_vec(WALK, n, vectorization_mode="vector_entry_point", options=opts,
                             **kwargs)  # fmt: skip
    sync = gymnasium.make_vec(WALK, n, vectorization_mode="sync", options=opts, **kwargs)
    ov, iv = vec.reset(seed=seed, options={"config": configs})
    os_ = np.stack([env.reset(seed=seed + i, options={"config": c})[0]
                    for i, (env, c) in enumerate(zip(sync.envs, configs, strict=True))])
    # (SyncVectorEnv's reset passes the same options to all envs: reset them one by one)
    assert np.array_equal(ov, os_)
    assert [env.unwrapped.run_config for env in sync.envs] == configs == vec.unwrapped._runs
    sync._autoreset_envs = np.zeros(n, dtype=bool)
    rng = np.random.default_rng(seed)
    counts = {"terminated": 0, "truncated": 0, "autoreset": 0}
    ended = np.zeros(n, dtype=bool)
    for k in range(steps):
        a = rng.uniform(-scale, scale, (n, 6))
        a[list(thrown)] = 1.0
        rv, rs = vec.step(a), sync.step(a)
        counts["autoreset"] += int(ended.sum())
        if exact:
            for x, y in zip(rv, rs, strict=True):
                assert data_equivalence(x, y, exact=True), (k, x, y)
        else:  # a mass scale: the models differ by rounding
            np.testing.assert_allclose(rv[0], rs[0], rtol=1e-9, atol=1e-9)
            np.testing.assert_allclose(rv[1], rs[1], rtol=1e-7, atol=1e-9)
            assert np.array_equal(rv[2], rs[2]) and np.array_equal(rv[3], rs[3])
        counts["terminated"] += int(rv[2].sum())
        counts["truncated"] += int(rv[3].sum())
        ended = rv[2] | rv[3]
    return counts


def test_vector_env_equals_single_envs_fast_both_modes():
    """Five configurations, open loop and residual, falls, truncations (at 0.5 s) and their
    autoresets."""
    c = compare_vector_with_sync({"physics": "fast", "time_limit": 0.5}, CONFIGS, 120, 0.5,
                                 thrown=[1])  # fmt: skip
    assert c["terminated"] >= 8 and c["truncated"] >= 4 and c["autoreset"] >= 12
    c = compare_vector_with_sync({"physics": "fast", "cpg": "residual"}, CONFIGS, 80, 0.3,
                                 seed=4, thrown=[0])  # fmt: skip
    assert c["terminated"] >= 5 and c["autoreset"] >= 5


def test_vector_env_equals_single_envs_exact_residual():
    c = compare_vector_with_sync({"cpg": "residual", "time_limit": 0.25}, CONFIGS[1:4], 30, 0.3,
                                 seed=2, thrown=[0])  # fmt: skip
    assert c["terminated"] >= 2 and c["truncated"] >= 2 and c["autoreset"] >= 4


def test_vector_env_with_mass_scales_agrees_to_rounding():
    configs = [RunConfig(u0=5.0, mass_scale=1.2), RunConfig(u0=4.0, mass_scale=0.8)]
    compare_vector_with_sync({"physics": "fast", "cpg": "residual"}, configs, 40, 0.02,
                             exact=False)  # fmt: skip


def test_a_divergence_ends_the_episode_in_both_envs():
    """A torque MuJoCo refuses (1e14 N m, a warning): both envs terminate that step with
    reason 'diverged' and go on (the vector env's other environment is unaffected)."""
    ends = {}
    for mode in ("vector_entry_point", "sync"):
        envs = gymnasium.make_vec(WALK, 2, vectorization_mode=mode, physics="fast",
                                  action_scale="raw")  # fmt: skip
        envs.reset(seed=0)
        a = np.zeros((2, 6))
        a[1, 0] = 1e14
        out = [envs.step(a) for _ in range(3)]
        ends[mode] = [(r[2].tolist(), r[4].get("reason").tolist()) for r in out]
        assert np.isfinite(out[-1][0]).all()
    assert ends["vector_entry_point"] == ends["sync"] == [
        ([False, True], ["slow", "diverged"]), ([False, False], ["slow", None]),
        ([False, True], ["slow", "diverged"])]  # fmt: skip


def test_vector_autoreset_next_step_semantics():
    """The step after an episode ends resets that env instead of stepping it: its action is
    ignored, its reward is 0, terminated and truncated are False, its observation is the
    first of a new episode (a single env's reset observation of the configuration drawn) and
    its info carries only the new configuration."""
    vec = TagaBipedVectorEnv(3, physics="fast", cpg="residual", options={"u0": (3.0, 8.0)})
    vec.reset(seed=7)
    actions = np.zeros((3, 6))
    actions[[0, 2]] = -1.0  # envs 0 and 2 are thrown off by the largest residual; 1 walks
    for _ in range(200):
        obs, reward, term, trunc, info = vec.step(actions)
        if term.any():
            break
    assert term.any() and not trunc.any()
    ended = term.copy()
    assert set(info["reason"][ended]) <= set(FALLS) and info["_t_fail"].tolist() == ended.tolist()
    obs2, reward2, term2, trunc2, info2 = vec.step(np.full((3, 6), 0.9))
    assert np.all(reward2[ended] == 0.0) and not term2[ended].any() and not trunc2[ended].any()
    assert info2["_reason"].tolist() == (~ended).tolist()
    assert np.all(vec._steps[ended] == 0)
    for i in np.flatnonzero(ended):
        single = TagaBipedEnv("walk", physics="fast", cpg="residual")
        first, sinfo = single.reset(options={"config": vec._runs[i]})
        assert np.array_equal(obs2[i], first)
        for key, value in sinfo["config"].items():
            assert np.array_equal(info2["config"][key][i], value)
        assert 3.0 <= vec._runs[i].u0 <= 8.0  # drawn from the default options
    assert ended.tolist() == [True, False, True]
    assert not np.array_equal(obs2[1], obs[1])  # env 1 stepped


def test_vector_body_state_and_episode_extremes_read_the_run():
    """The vector env's read-only state is the single env's suite Physics' (q, qd, Fg) after
    the same steps, and the extremes at a fall are the success test's of simulate()."""
    vec = TagaBipedVectorEnv(1, physics="fast", cpg="residual")
    single = TagaBipedEnv("walk", physics="fast", cpg="residual")
    run = RunConfig(u0=6.0, ramp_deg=2.0)
    vec.reset(options={"config": [run]})
    single.reset(options={"config": run})
    for _ in range(40):
        vec.step(np.zeros((1, 6)))
        single.step(np.zeros(6))
    body = vec.body_state()
    q, qd = single.physics.generalized()
    assert np.allclose(body["q"][0], q, atol=1e-12) and np.allclose(body["qd"][0], qd, atol=1e-9)
    assert np.allclose(body["ground_force"][0], single.physics.ground_forces(), atol=1e-6)
    body["q"][0, 0] = 99.0  # a copy: the env's state is not the caller's to change
    assert vec.body_state()["q"][0, 0] != 99.0
    fall = TagaBipedVectorEnv(1, physics="exact")
    fall.reset(options={"config": [RunConfig()]})
    for _ in range(400):
        *_, term, trunc, _info = fall.step(np.zeros((1, 6)))
        if term[0] or trunc[0]:
            break
    assert term[0]
    ph = PhysicsMode.named("exact")
    eng = make_engine("mujoco", [RunConfig()], nthread=1, dt=ph.dt, integrator=ph.integrator)
    res = simulate(eng, ZeroController(), 4.0).success
    extremes = fall.episode_extremes()
    assert extremes["min_height"][0] == pytest.approx(float(res.min_height[0]), abs=1e-9)
    assert extremes["max_jump"][0] == pytest.approx(float(res.max_jump[0]), abs=1e-9)
    with pytest.raises(BipedError, match="reset"):
        TagaBipedVectorEnv(1).body_state()


# ---------------------------------------------------------------------------- rendering


def test_render_frames():
    env = TagaBipedEnv("ramp", physics="fast", render_mode="rgb_array", width=96, height=64)
    env.reset()
    for _ in range(5):
        env.step(np.zeros(6))
    frame = env.render()
    assert frame.shape == (64, 96, 3) and frame.dtype == np.uint8 and frame.std() > 5
    vec = TagaBipedVectorEnv(2, task="ramp", physics="fast", render_mode="rgb_array", width=96,
                             height=64)  # fmt: skip
    vec.reset()
    for _ in range(5):
        vec.step(np.zeros((2, 6)))
    frames = vec.render()
    assert len(frames) == 2 and all(f.shape == (64, 96, 3) for f in frames)
    assert np.array_equal(frames[0], frame)  # the same state, the same camera
    assert TagaBipedEnv("walk", physics="fast").render() is None  # no render_mode: a warning
