"""One Gymnasium environment of Taga's biped: the dm_control suite's Physics and task, stepped
10 ms at a time (``biped_mj/TagaBiped-{walk,ramp,rough}-v0``; docs/gym.md).

The episode runs on :class:`biped_mj.suite.taga_biped.Physics`: its compiled step
(:func:`biped_mj.physics.fused_step.run_data`: gates, anchors, the CPG in the residual mode,
the torque limit, the ankle gate, MuJoCo's step) and its fall check, the paper's success test
every 1 ms (``judge``, as the sweeps run it). One environment step holds the action over 10 ms
of physics (100 steps exact, 20 fast), as the paper's networks act. A configuration (u0, ramp,
terrain, mass scale, torque limit) is a model of its own (the suite's models carry their
configuration): a reset to a new one builds it (about 50 ms; the last ``cache_size`` are
kept).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
from dm_control.rl.control import PhysicsError
from gymnasium import spaces

from biped_mj.errors import BipedError
from biped_mj.gym import core
from biped_mj.physics.config import RunConfig
from biped_mj.suite.taga_biped import BipedConfig, Physics, Walk, make_physics

#: dm_control's camera of the suite model that tracks the hip with the slope in world view
CAMERA = "slope"


class TagaBipedEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """Taga's planar biped (6 torques, point feet) walking for 10 s, Gymnasium's API.

    Args:
        task: ``walk`` (level), ``ramp`` (5 deg uphill by default) or ``rough`` (0.01 m
            roughness by default): the configuration's defaults, the suite's.
        cpg: ``none`` (the action is the torque) or ``residual`` (Taga's CPG runs inside the
            physics at every physics step and the action is added to its torque at every
            step, before the torque limit and the ankle gate: a zero action is the CPG's own
            walk, bit for bit).
        action_scale: ``unit`` (Box(-1, 1), clipped to it and times ``torque_scale``) or
            ``raw`` (N m, Box(-inf, inf)).
        torque_scale: N m of action 1.0 per joint Tr1..Tr6 (also the normaliser of the torque
            cost); default :data:`biped_mj.gym.core.TORQUE_SCALE` = (800, 800, 120, 120, 600,
            600), the CPG's peak torques on the training grid rounded up.
        physics: ``exact`` (RK4 at 1e-4 s, the paper's model) or ``fast`` (implicitfast at
            5e-4 s), or a :class:`biped_mj.physics.config.PhysicsMode`.
        options: the default reset options (a reset without options, as an autoreset, uses
            them; :func:`biped_mj.gym.core.parse_options`), e.g. ``{"grid": "train"}``.
        forward_reward_weight, healthy_reward, ctrl_cost_weight: the reward's weights,
            ``r = forward_reward_weight * dx1 / 0.01 s + healthy_reward * (no fall) -
            ctrl_cost_weight * mean((Tr / torque_scale)^2)`` (:func:`biped_mj.gym.core.rewards`).
        time_limit: the episode length (s; the paper's 10 s): it is truncated there.
        cpg_params: the CPG's parameters (a CPGParams, a dict of overrides or a preset name).
        render_mode: None or ``rgb_array`` (an (height, width, 3) uint8 frame of the suite's
            ``slope`` camera: the world view, tracking the hip).
        width, height: the frame's size (pixels).
        cache_size: how many configurations' models to keep.

    Observation: a float64 vector, :attr:`observation_names` / :attr:`observation_units`
    (:func:`biped_mj.gym.core.observation_layout`). Episode end: ``terminated`` when the
    success test's fall criteria trip (``info["reason"]``, ``info["t_fail"]``; ``diverged`` for
    a MuJoCo warning), ``truncated`` at ``time_limit``. ``info`` (every step): ``time`` (s),
    ``mean_speed`` (m/s), ``success`` and ``reason`` (the success test's verdict if the episode
    ended now: ``ok``, ``slow`` or the fall), the reward terms and ``config``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": int(round(1 / core.STEP_SECONDS))}

    def __init__(self, task: str = "walk", *, cpg: str = "none", action_scale: str = "unit",
                 torque_scale: Any = core.TORQUE_SCALE, physics: Any = "exact",
                 options: Mapping[str, Any] | None = None, forward_reward_weight: float = 1.0,
                 healthy_reward: float = 0.1, ctrl_cost_weight: float = 0.1,
                 time_limit: float = core.TIME_LIMIT, cpg_params: Any = None,
                 render_mode: str | None = None, width: int = 480, height: int = 360,
                 cache_size: int = 8) -> None:  # fmt: skip
        self.settings = core.EnvSettings(
            task=task, cpg=cpg, action_scale=action_scale, torque_scale=torque_scale,
            physics=physics, cpg_params=cpg_params, options=options,
            forward_reward_weight=forward_reward_weight, healthy_reward=healthy_reward,
            ctrl_cost_weight=ctrl_cost_weight, time_limit=time_limit,
        )  # fmt: skip
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise BipedError(f"render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")  # fmt: skip
        for name, v in (("width", width), ("height", height), ("cache_size", cache_size)):
            if not (isinstance(v, int) and not isinstance(v, bool) and v >= 1):
                raise BipedError(f"{name} must be a positive integer, got {v!r}")
        self.render_mode = render_mode
        self.width, self.height, self.cache_size = width, height, cache_size
        self._defaults = core.task_defaults(task)
        self._default_draw = core.parse_options(options, self._defaults)
        layout = core.observation_layout(self.settings.cpg)
        #: name, unit and meaning of every observation component
        self.observation_names = tuple(n for n, _, _ in layout)
        self.observation_units = tuple(u for _, u, _ in layout)
        self.observation_doc = tuple(d for _, _, d in layout)
        self.observation_space = spaces.Box(-np.inf, np.inf, (len(layout),), np.float64)
        low, high = core.action_space_bounds(self.settings)
        self.action_space = spaces.Box(low, high, (6,), np.float64)
        self.action_names = core.TORQUE_NAMES
        self._cache: OrderedDict[BipedConfig, Physics] = OrderedDict()
        self.physics: Physics | None = None
        self.run_config: RunConfig | None = None
        self._steps = 0
        self._x1 = self._x1_start = 0.0
        self._diverged = False

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode at the paper's initial state (at rest, CPG state 0).

        ``options``: a configuration (any RunConfig field, a value or a range, or a paper
        grid; :func:`biped_mj.gym.core.parse_options`), else the env's default options; drawn
        with the env's generator (seeded by ``seed``). Returns (observation, info) with
        ``info["config"]``.
        """
        super().reset(seed=seed)
        draw = self._default_draw if options is None else core.parse_options(options,
                                                                              self._defaults)
        run = draw.draw(self.np_random)
        config = BipedConfig(run=run, cpg=self.settings.residual,
                             cpg_params=self.settings.cpg_params,
                             physics=self.settings.physics,
                             criteria=self.settings.criteria)  # fmt: skip
        physics = self._physics_for(config)
        Walk(config).initialize_episode(physics)
        self.physics, self.run_config = physics, run
        self._table = core.terrain_rows([run])
        self._steps = 0
        self._diverged = False
        obs = self._observation()
        self._x1 = self._x1_start = float(physics.data.qpos[0])
        return obs, {"config": core.config_info(run)}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Hold the action over 10 ms of physics; returns (obs, reward, terminated, truncated,
        info)."""
        if self.physics is None:
            raise BipedError("call reset() before step()")
        physics, s = self.physics, self.settings
        torque = core.torques(action, s)
        physics.set_control(torque)
        try:
            physics.step(s.physics_steps)
        except PhysicsError:
            self._diverged = True
        self._steps += 1
        obs = self._observation()
        x1, t = float(physics.data.qpos[0]), float(physics.data.time)
        reason = "diverged" if self._diverged else (physics.fall_reason() or "ok")
        fell = reason != "ok"
        r = core.rewards(np.array([x1 - self._x1]), np.array([fell]), torque[None], s)
        self._x1 = x1
        success, verdict, speed = core.verdicts(np.array([reason]), np.array([x1]),
                                                np.array([self._x1_start]), np.array([t]),
                                                s.criteria)  # fmt: skip
        info: dict[str, Any] = {
            "time": t, "mean_speed": float(speed[0]), "success": bool(success[0]),
            "reason": str(verdict[0]),
            "reward_forward": float(r["reward_forward"][0]),
            "reward_healthy": float(r["reward_healthy"][0]),
            "reward_ctrl": float(r["reward_ctrl"][0]),
        }  # fmt: skip
        if fell:
            info["t_fail"] = t if self._diverged else physics.fall_time()
        info["config"] = core.config_info(self.run_config)
        truncated = self._steps >= s.max_steps
        return obs, float(r["reward"][0]), fell, truncated, info

    def render(self) -> np.ndarray | None:
        """The current frame, (height, width, 3) uint8, with ``render_mode="rgb_array"``."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() without a render_mode: pass render_mode='rgb_array'")
            return None
        if self.physics is None:
            raise BipedError("call reset() before render()")
        return np.asarray(self.physics.render(height=self.height, width=self.width,
                                              camera_id=CAMERA), dtype=np.uint8)  # fmt: skip

    def close(self) -> None:
        for p in self._cache.values():
            p.free()
        self._cache.clear()
        self.physics = None
        super().close()

    # ------------------------------------------------------------------ helpers
    @property
    def time(self) -> float:
        """Time since the episode's start (s)."""
        return 0.0 if self.physics is None else float(self.physics.data.time)

    def _physics_for(self, config: BipedConfig) -> Physics:
        physics = self._cache.pop(config, None)
        if physics is None:
            physics = make_physics(config)
            while len(self._cache) >= self.cache_size:
                self._cache.popitem(last=False)[1].free()
        self._cache[config] = physics  # most recent last
        return physics

    def _observation(self) -> np.ndarray:
        physics, run = self.physics, self.run_config
        o = physics.observation()
        cpg_u = cpg_v = None
        if self.settings.residual:
            u, v = physics.cpg_state()
            cpg_u, cpg_v = u[None], v[None]
        ground = core.hip_ground(self._table, o.q[:, 0], physics.config.options.terrain)
        return core.observations(o.q, o.qd, o.feet, o.feet_vel, o.contact, o.ground_force,
                                 ground, np.array([run.u0]), np.array([run.ramp_deg]), cpg_u,
                                 cpg_v)[0]  # fmt: skip
