"""A batched Gymnasium vector environment of Taga's biped: one ``mujoco.batch`` for all
environments, stepped by the engine's compiled loop (docs/gym.md).

:class:`TagaBipedVectorEnv` is what ``gymnasium.make_vec(id, num_envs=N,
vectorization_mode="vector_entry_point")`` returns: one
:class:`~biped_mj.physics.mujoco_engine.MujocoEngine` of N simulations, each with its own
configuration (ramp = gravity, terrain, mass scale, torque limit: the per-simulation fields of
the Batch, refilled by :meth:`MujocoEngine.restart` as the sweeps refill their slots), and one
:class:`~biped_mj.experiments.success.SuccessMonitor` judged inside the compiled loop
(:meth:`MujocoEngine.run_checked`, every 1 ms, as the sweeps judge). An environment step is
one compiled call over 10 ms of physics for all environments (more only where a simulation
falls or diverges inside it: the loop returns at that check, and the step goes on to its end).
In the residual mode the CPG runs in the loop at every physics step and the actions are its
``residual``. It is not a ``SyncVectorEnv`` of :class:`~biped_mj.gym.env.TagaBipedEnv`, but
its episodes are theirs: the same configurations and actions give the same observations,
rewards, ends and infos (``tests/test_gym.py``; with a mass scale to rounding, as the suite's
model and the Batch derive their compile-time constants apart).

Autoreset: Gymnasium 1.x's default, ``AutoresetMode.NEXT_STEP``. The step after an
environment's episode ended (terminated or truncated) resets that environment (a new
configuration from the default options, drawn with its own generator) instead of stepping it,
and returns its first observation with reward 0, ``terminated`` and ``truncated`` False and
the reset's info (``config``); its action is ignored. Environment i's generator is seeded
``seed + i`` by ``reset(seed=seed)``, as ``SyncVectorEnv`` seeds its environments.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from biped_mj.control.cpg import CPG
from biped_mj.errors import BipedError
from biped_mj.experiments.simulate import check_every_steps
from biped_mj.experiments.success import SuccessMonitor
from biped_mj.gym import core
from biped_mj.gym.env import CAMERA
from biped_mj.physics import step_kernel
from biped_mj.physics.config import RunConfig, config_torque_limits
from biped_mj.physics.fused_step import DIVERGED, RUNNING, Checks
from biped_mj.physics.mujoco_engine import MujocoEngine
from biped_mj.physics.params import initial_q
from biped_mj.suite.taga_biped import BipedConfig, Physics, make_physics

#: "never": where the sweeps' checks would end a slot at its run's end (the env truncates)
_NEVER = 1 << 62


class TagaBipedVectorEnv(VectorEnv):
    """``num_envs`` biped environments in one batch; the other arguments are
    :class:`~biped_mj.gym.env.TagaBipedEnv`'s, plus:

    Args:
        num_envs: the number of environments.
        max_episode_steps: truncate episodes after this many steps (``make_vec`` passes the
            registered 1000); the earlier of it and ``time_limit`` applies.
        autoreset_mode: ``AutoresetMode.NEXT_STEP`` (Gymnasium's default) or
            ``AutoresetMode.SAME_STEP`` (or their values ``"NextStep"``, ``"SameStep"``): an
            environment whose episode ends is reset in the same step, which returns the new
            episode's first observation and puts the last one in ``info["final_obs"]`` and
            the last info in ``info["final_info"]`` (masks ``_final_obs``, ``_final_info``),
            the semantics Stable-Baselines3's ``VecEnv`` needs (:mod:`biped_mj.gym.sb3`).
        nthread: the engine's worker threads (1; 0 = all cores; the same bits for any).

    The engine is made for any configuration: per-simulation masses and a terrain table for
    every simulation (a level one is a table of zeros: the same bits as the level rule), which
    costs 1-2 % of its step rate (measured: 0.361 against 0.367 M sim-steps/s, fast, 64).

    ``observation_names``, ``observation_units``, ``observation_doc``: those of the single
    environment.
    """

    metadata = {"render_modes": ["rgb_array"],
                "render_fps": int(round(1 / core.STEP_SECONDS)),
                "autoreset_mode": AutoresetMode.NEXT_STEP}  # fmt: skip

    def __init__(self, num_envs: int = 1, task: str = "walk", *, cpg: str = "none",
                 action_scale: str = "unit", torque_scale: Any = core.TORQUE_SCALE,
                 physics: Any = "exact", options: Mapping[str, Any] | None = None,
                 forward_reward_weight: float = 1.0, healthy_reward: float = 0.1,
                 ctrl_cost_weight: float = 0.1, time_limit: float = core.TIME_LIMIT,
                 max_episode_steps: int | None = None, cpg_params: Any = None,
                 render_mode: str | None = None, width: int = 480, height: int = 360,
                 nthread: int = 1,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
                 ) -> None:
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            mode = None
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise BipedError(f"autoreset_mode must be NextStep or SameStep, got "
                             f"{autoreset_mode!r}")  # fmt: skip
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        if not (isinstance(num_envs, int) and not isinstance(num_envs, bool) and num_envs >= 1):
            raise BipedError(f"num_envs must be a positive integer, got {num_envs!r}")
        self.settings = s = core.EnvSettings(
            task=task, cpg=cpg, action_scale=action_scale, torque_scale=torque_scale,
            physics=physics, cpg_params=cpg_params, options=options,
            forward_reward_weight=forward_reward_weight, healthy_reward=healthy_reward,
            ctrl_cost_weight=ctrl_cost_weight, time_limit=time_limit,
        )  # fmt: skip
        if max_episode_steps is not None and not (
                isinstance(max_episode_steps, int) and max_episode_steps >= 1):  # fmt: skip
            raise BipedError(f"max_episode_steps must be a positive integer or None, got "
                             f"{max_episode_steps!r}")  # fmt: skip
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise BipedError(f"render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")  # fmt: skip
        if not (isinstance(nthread, int) and nthread >= 0):
            raise BipedError(f"nthread must be an integer >= 0, got {nthread!r}")
        self.num_envs = n = num_envs
        self.render_mode, self.width, self.height = render_mode, width, height
        self.nthread = nthread
        self.max_steps = s.max_steps if max_episode_steps is None else min(s.max_steps,
                                                                           max_episode_steps)
        self._defaults = core.task_defaults(task)
        self._default_draw = core.parse_options(options, self._defaults)
        layout = core.observation_layout(s.cpg)
        self.observation_names = tuple(name for name, _, _ in layout)
        self.observation_units = tuple(unit for _, unit, _ in layout)
        self.observation_doc = tuple(doc for _, _, doc in layout)
        self.single_observation_space = spaces.Box(-np.inf, np.inf, (len(layout),), np.float64)
        low, high = core.action_space_bounds(s)
        self.single_action_space = spaces.Box(low, high, (6,), np.float64)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self.action_names = core.TORQUE_NAMES
        self._check_every = check_every_steps(s.physics.dt)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._seeds: list[int | None] = [None] * n
        self._engine: MujocoEngine | None = None
        self._runs: list[RunConfig] = [self._defaults] * n
        self._render_cache: OrderedDict[BipedConfig, Physics] = OrderedDict()
        self._started = False

    # ------------------------------------------------------------------ generators
    @property
    def np_random(self) -> tuple[np.random.Generator, ...]:
        """Each environment's generator (made with a random seed where none was given)."""
        return tuple(self._rng(i) for i in range(self.num_envs))

    @property
    def np_random_seed(self) -> tuple[int | None, ...]:
        return tuple(self._seeds)

    def _rng(self, i: int) -> np.random.Generator:
        if self._rngs[i] is None:
            self._rngs[i], self._seeds[i] = seeding.np_random()
        return self._rngs[i]

    # ------------------------------------------------------------------ engine
    def _build(self, runs: list[RunConfig]) -> None:
        mode = self.settings.physics
        self._engine = MujocoEngine(
            self.num_envs, ramp_deg=np.array([r.ramp_deg for r in runs]),
            terrains=[r.terrain for r in runs], mass_scale=np.array([r.mass_scale for r in runs]),
            torque_limit=config_torque_limits(runs), dt=mode.dt, integrator=mode.integrator,
            nthread=self.nthread, per_sim_masses=True, rough=True,
        )  # fmt: skip

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every environment: ``seed`` None (keep each generator), an int (environment
        i gets ``seed + i``) or one per environment; ``options`` as the single environment's
        (each environment draws its own configuration from them; ``config`` may also be a
        list of one RunConfig per environment), else the default options."""
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise BipedError(f"seed: one per environment ({n}), got {len(seeds)}")
        for i, sd in enumerate(seeds):
            if sd is not None:
                self._rngs[i], self._seeds[i] = seeding.np_random(sd)
        runs = [d.draw(self._rng(i)) for i, d in enumerate(self._draws(options))]
        if self._engine is None:
            self._build(runs)
        eng = self._engine
        eng.reset()
        eng.select(np.zeros(n, dtype=bool))
        self._cpg = CPG(self.settings.cpg_params, n=0) if self.settings.residual else None
        self._monitor = SuccessMonitor(n, self.settings.criteria,
                                       x1_start=float(initial_q()[0]))  # fmt: skip
        self._steps = np.zeros(n, dtype=np.int64)
        self._x1_start = np.zeros(n)
        self._x1 = np.zeros(n)
        self._autoreset = np.zeros(n, dtype=bool)
        self._runs = [self._defaults] * n
        first = core.config_info(self._defaults)
        self._columns = {key: np.zeros((n, *np.shape(v)), dtype=np.asarray(v).dtype)
                         for key, v in first.items()}  # fmt: skip
        self._start(np.arange(n), runs)
        self._started = True
        obs = self._observe()
        self._x1_start[:] = self._x1[:] = self._q[:, 0]
        return obs, {"config": self._config_info(), "_config": np.ones(n, dtype=bool)}

    def _draws(self, options: Mapping[str, Any] | None) -> list[core.ConfigDraw]:
        """Each environment's parsed reset options: the defaults, the same options for all,
        or, with ``config`` a sequence of one RunConfig per environment, each its own."""
        n = self.num_envs
        if options is None:
            return [self._default_draw] * n
        configs = options.get("config") if isinstance(options, Mapping) else None
        if isinstance(configs, Sequence):
            if len(configs) != n:
                raise BipedError(f"reset option config: one RunConfig per environment ({n}), "
                                 f"got {len(configs)}")  # fmt: skip
            return [core.parse_options({**options, "config": c}, self._defaults)
                    for c in configs]  # fmt: skip
        return [core.parse_options(options, self._defaults)] * n

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                          dict[str, Any]]:  # fmt: skip
        """One 10 ms step of every environment (the ones whose episode ended in the last step
        are reset instead, NEXT_STEP autoreset)."""
        if not self._started:
            raise BipedError("call reset() before step()")
        n, s, eng = self.num_envs, self.settings, self._engine
        torque = core.torques(actions, s, n)
        resetting = self._autoreset
        if resetting.any():  # out of the batch until they restart, after the physics
            keep = ~resetting[eng.ids]
            eng.select(keep)
            if self._cpg is not None:
                self._cpg.select(keep)
        self._physics_step(torque)
        stepped = ~resetting
        self._steps[stepped] += 1
        reasons, t_fail = self._monitor.failures()
        if resetting.any():
            idx = np.flatnonzero(resetting)
            draws = [self._default_draw.draw(self._rng(int(i))) for i in idx]
            self._start(idx, draws)
        obs = self._observe()
        x1 = self._q[:, 0]
        fell = (reasons != "ok") & stepped
        r = core.rewards(x1 - self._x1, fell, torque, s)
        reward = np.where(stepped, r["reward"], 0.0)
        terminated = fell
        truncated = (self._steps >= self.max_steps) & stepped
        t = eng.clock.copy()
        info = self._step_info(stepped, reasons, t_fail, t, x1, r)
        self._x1 = x1.copy()
        self._x1_start[resetting] = x1[resetting]
        self._autoreset = terminated | truncated
        if self.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP and self._autoreset.any():
            obs, info = self._reset_now(obs, info)
        return obs, reward, terminated, truncated, info

    # ------------------------------------------------------------------ read-only state
    def body_state(self) -> dict[str, np.ndarray]:
        """Every environment's body at the last observation (env order; copies): ``q`` and
        ``qd`` (num_envs, 6), the paper's coordinates (x1, y1) of the hip (m, world frame, x
        forward, y up) and theta1..theta4 (rad, from the vertical) and their rates (m/s,
        rad/s), and ``ground_force`` (num_envs, 4), the ground's force on the feet Fg1..Fg4
        (N; right x, y, left x, y). The observation carries them scaled and mixed with the
        feet; a rollout's trajectory and the success test's bookkeeping want them as they
        are."""
        if not self._started:
            raise BipedError("call reset() before body_state()")
        return {"q": self._q.copy(), "qd": self._qd.copy(), "ground_force": self._fg.copy()}

    def episode_extremes(self) -> dict[str, np.ndarray]:
        """The success test's running extremes of every environment's current episode
        (num_envs,): ``min_height``, the smallest hip height above the terrain under the hip
        (m), and ``max_jump``, the largest lower-foot clearance in flight (m)
        (:class:`biped_mj.experiments.success.SuccessMonitor`). Read them in the step that
        ends an episode, before its autoreset starts the next one (NEXT_STEP mode)."""
        if not self._started:
            raise BipedError("call reset() before episode_extremes()")
        m = self._monitor
        return {"min_height": np.array(m.min_height, dtype=float),
                "max_jump": np.array(m.max_jump, dtype=float)}  # fmt: skip

    def _reset_now(self, obs: np.ndarray, info: dict[str, Any]) -> tuple[np.ndarray,
                                                                          dict[str, Any]]:
        """SAME_STEP autoreset: the environments whose episode just ended start their next
        one now (what NEXT_STEP does at the next step); their last observation and info go
        to ``final_obs`` and ``final_info``."""
        n, eng, done = self.num_envs, self._engine, self._autoreset
        final_info = {**info, "config": self._config_info()}
        keep = ~done[eng.ids]
        eng.select(keep)
        if self._cpg is not None:
            self._cpg.select(keep)
        idx = np.flatnonzero(done)
        self._start(idx, [self._default_draw.draw(self._rng(int(i))) for i in idx])
        new = self._observe()
        x1 = self._q[:, 0]
        self._x1[done] = self._x1_start[done] = x1[done]
        self._autoreset = np.zeros(n, dtype=bool)
        out = {**info, "config": self._config_info(), "_config": np.ones(n, dtype=bool),
               "final_obs": np.where(done[:, None], obs, 0.0), "_final_obs": done.copy(),
               "final_info": final_info, "_final_info": done.copy()}  # fmt: skip
        return np.where(done[:, None], new, obs), out

    def render(self) -> tuple[np.ndarray, ...] | None:
        """Each environment's frame, (height, width, 3) uint8 (the single environment's
        camera), with ``render_mode="rgb_array"``: the suite's model of its configuration,
        posed from the engine's state."""
        if self.render_mode is None:
            return None
        if not self._started:
            raise BipedError("call reset() before render()")
        eng = self._engine
        frames = []
        for i in range(self.num_envs):
            config = BipedConfig(run=self._runs[i], cpg=self.settings.residual,
                                 cpg_params=self.settings.cpg_params,
                                 physics=self.settings.physics)  # fmt: skip
            physics = self._render_cache.pop(config, None) or make_physics(config)
            while len(self._render_cache) >= 8:
                self._render_cache.popitem(last=False)[1].free()
            self._render_cache[config] = physics
            d = physics.data
            d.qpos[:], d.qvel[:] = eng.qpos[i], eng.qvel[i]
            d.mocap_pos[:] = eng.mocap[i]
            physics.forward()
            frames.append(np.asarray(physics.render(height=self.height, width=self.width,
                                                    camera_id=CAMERA), dtype=np.uint8))
        return tuple(frames)

    def close_extras(self, **kwargs: Any) -> None:
        for p in self._render_cache.values():
            p.free()
        self._render_cache.clear()
        self._engine = None
        self._started = False

    # ------------------------------------------------------------------ internals
    def _start(self, idx: np.ndarray, runs: list[RunConfig]) -> None:
        """Start new episodes of environments ``idx`` (inactive in the engine) with ``runs``:
        the paper's initial state, each configuration's gravity, masses, torque limit and
        terrain (:meth:`MujocoEngine.restart`), a fresh CPG row and monitor entry, the
        success check at their start (as a sweep's refill)."""
        eng = self._engine
        eng.restart(idx, np.array([r.ramp_deg for r in runs]),
                    np.array([r.mass_scale for r in runs]), config_torque_limits(runs),
                    [r.terrain for r in runs])  # fmt: skip
        for i, r in zip(idx, runs, strict=True):
            self._runs[int(i)] = r
            for key, value in core.config_info(r).items():
                self._columns[key][i] = value
        if self._cpg is not None:
            self._cpg.extend(CPG(self.settings.cpg_params, n=len(idx),
                                 u0=np.array([r.u0 for r in runs])))  # fmt: skip
        self._monitor.restart(idx, float(initial_q()[0]))
        self._steps[idx] = 0
        rows = np.arange(eng.active - len(idx), eng.active)
        eng.check(self._checks(0), rows)
        eng.status[rows] = RUNNING
        self._table = None if all(r.terrain.flat for r in self._runs) else eng.table

    def _checks(self, step: int) -> Checks:
        n = self.num_envs
        return Checks(step, self._check_every, _NEVER, _NEVER, np.zeros(n, dtype=np.int64),
                      np.arange(n, dtype=np.intp), self._monitor.kernel_state())  # fmt: skip

    def _physics_step(self, torque: np.ndarray) -> None:
        """10 ms of physics for the active rows, the torques (env order, N m) held: clipped
        to each configuration's torque limit first (as the suite's ``set_control``), then
        the CPG's residual or the torque; the success test every 1 ms in the loop. A row that
        falls goes on to the step's end (its monitor entry is no longer judged); one that
        diverges leaves the batch and is marked ``diverged``."""
        eng, nsub = self._engine, self.settings.physics_steps
        eng.t = 0.0  # the engine's clock: only its global step count, here within 10 ms
        step = 0
        while step < nsub and eng.active:
            ids = eng.ids
            tq = torque[ids]
            lim = eng.torque_limit[ids]
            if np.isfinite(lim).any():
                tq = np.clip(tq, -lim, lim)
            if self._cpg is not None:
                step = eng.run_checked(self._checks(step), nsub, cpg=self._cpg, residual=tq)
            else:
                step = eng.run_checked(self._checks(step), nsub, torque=tq)
            bad = eng.status == DIVERGED
            if bad.any():
                gids = eng.ids[bad]
                self._monitor.fail(gids, "diverged", eng.clock[gids])
                eng.select(~bad)
                if self._cpg is not None:
                    self._cpg.select(~bad)

    def _observe(self) -> np.ndarray:
        """Every environment's observation (env order), from the batch's state: the engine's
        step-start rule (:func:`biped_mj.physics.step_kernel.observe`) on all rows, with the
        anchors refreshed on a copy, as the suite's Physics reads them."""
        eng, n = self._engine, self.num_envs
        q, qd = np.empty((n, 6)), np.empty((n, 6))
        p, v = np.empty((n, 2, 2)), np.empty((n, 2, 2))
        contact, fg = np.empty((n, 2), dtype=bool), np.empty((n, 4))
        b, o = eng.body, eng.options
        flat = eng.table is None
        table = np.zeros((1, 1)) if flat else eng.table
        # the anchors as the last step's start left them (the mocap positions), as the suite's
        # Physics holds them; the engine's own array is also refreshed by the in-loop checks,
        # which can differ from that at a rough cell's edge (the contact reads the terrain
        # under the anchor). An episode's start has its anchors at the feet.
        anchor = np.array(eng.mocap[:, :, [0, 2]])
        fresh = self._steps == 0
        anchor[fresh] = eng.anchor[fresh]
        step_kernel.observe(eng.qpos, eng.qvel, np.arange(n), anchor, table, flat,
                            o.terrain == "linear", o.terrain_contact == "anchor", b.l1, b.l2,
                            b.kg, b.bg, q, qd, p, v, contact, fg)  # fmt: skip
        self._q, self._qd, self._fg = q, qd, fg
        ground = core.hip_ground(self._table, q[:, 0], o.terrain)
        cpg_u = cpg_v = None
        if self._cpg is not None:
            cpg_u, cpg_v = np.zeros((n, 12)), np.zeros((n, 12))
            cpg_u[eng.ids], cpg_v[eng.ids] = self._cpg.u, self._cpg.v
        c = self._columns
        return core.observations(q, qd, p, v, contact, fg, ground, c["u0"], c["ramp_deg"],
                                 cpg_u, cpg_v)  # fmt: skip

    def _config_info(self) -> dict[str, Any]:
        """Every environment's configuration (fresh arrays), as ``SyncVectorEnv`` batches
        the single environment's ``info["config"]``."""
        n = self.num_envs
        out: dict[str, Any] = {}
        for key, column in self._columns.items():
            out[key], out[f"_{key}"] = column.copy(), np.ones(n, dtype=bool)
        return out

    def _step_info(self, stepped: np.ndarray, reasons: np.ndarray, t_fail: np.ndarray,
                   t: np.ndarray, x1: np.ndarray, r: dict[str, np.ndarray]) -> dict[str, Any]:
        """The step's info, batched as ``SyncVectorEnv`` batches the single environment's:
        per key an array over the environments and its mask ``_key`` (the environments that
        stepped; the reset ones carry only ``config``)."""
        n, crit = self.num_envs, self.settings.criteria
        info: dict[str, Any] = {}
        if stepped.any():
            success, reason, speed = core.verdicts(reasons, x1, self._x1_start, t, crit)
            reason[~stepped] = None
            columns = {"time": np.where(stepped, t, 0.0),
                       "mean_speed": np.where(stepped, speed, 0.0),
                       "success": success & stepped, "reason": reason}  # fmt: skip
            for key in ("reward_forward", "reward_healthy", "reward_ctrl"):
                columns[key] = np.where(stepped, r[key], 0.0)
            for key, arr in columns.items():
                info[key], info[f"_{key}"] = arr, stepped.copy()
            failed = stepped & (reasons != "ok")
            if failed.any():
                info["t_fail"] = np.where(failed, t_fail, 0.0)
                info["_t_fail"] = failed
        info["config"], info["_config"] = self._config_info(), np.ones(n, dtype=bool)
        return info
