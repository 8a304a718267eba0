"""What the single and the batched environment share: the task defaults, the action scaling,
the observation layout, the reward, the reset options and the episode's info.

Both environments (:class:`biped_mj.gym.env.TagaBipedEnv` on the dm_control suite's Physics,
:class:`biped_mj.gym.vector.TagaBipedVectorEnv` on the batched engine) compute these from the
same arrays with the same functions here, so that the same configuration and actions give the
same episode in both (``tests/test_gym.py``). Units are SI, positions and velocities in the
robot (slope) frame of :mod:`biped_mj.physics.params` (x along the walking surface, y normal
to it), angles absolute (rad, clockwise from +x). The page ``docs/gym.md`` documents all of it
for users.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from biped_mj.control import cpg as _cpg
from biped_mj.errors import BipedError
from biped_mj.experiments.grid import grid_points
from biped_mj.experiments.success import DEFAULT_CRITERIA, SuccessCriteria
from biped_mj.physics import config as _config
from biped_mj.physics.config import RunConfig
from biped_mj.physics.params import CONTROL_DT, TORQUE_NAMES
from biped_mj.physics.terrain import height, terrain_table
from biped_mj.suite import taga_biped

#: The tasks: the suite's (``biped_mj.suite.taga_biped``); their defaults are its factories'.
TASKS = ("walk", "ramp", "rough")
#: One environment step (s): the paper's networks act every 10 ms, their torques held between.
STEP_SECONDS = CONTROL_DT
#: The paper's run (s): an episode is truncated there.
TIME_LIMIT = 10.0
#: Environment steps of the paper's run (the registered ``max_episode_steps``).
MAX_EPISODE_STEPS = int(round(TIME_LIMIT / STEP_SECONDS))
#: How the action is read: ``unit`` = Box(-1, 1) times :data:`TORQUE_SCALE`; ``raw`` = N m.
ACTION_SCALES = ("unit", "raw")
#: ``none``: the action is the torque; ``residual``: it is added to the CPG's own torque.
CPG_MODES = ("none", "residual")
#: Per-joint torque (N m) of action 1.0 in the ``unit`` scaling, Tr1..Tr6 (hips, knees, ankles,
#: right before left): the peak torques of Taga's CPG on the paper's training grid (1240
#: configurations, 10 s, exact mode: 659, 784, 112, 115, 592, 578 N m, Table 10's limit
#: readings, ``docs/results/robustness/10/readings.json``), rounded up per joint pair.
TORQUE_SCALE = (800.0, 800.0, 120.0, 120.0, 600.0, 600.0)
#: Stand-in for a non-finite observation component (only after a ``nonfinite`` failure).
OBS_LIMIT = 1e10


# ---------------------------------------------------------------------------- observation
_BASE = (
    ("hip_height", "m", "hip height above the terrain under the hip, x2 - yg(x1)"),
    ("hip_vx", "m/s", "hip velocity along the surface, x1'"),
    ("hip_vy", "m/s", "hip velocity normal to the surface, x2'"),
    ("theta1", "rad", "right thigh angle (absolute, clockwise from +x)"),
    ("theta2", "rad", "left thigh angle"),
    ("theta3", "rad", "right shank angle"),
    ("theta4", "rad", "left shank angle"),
    ("omega1", "rad/s", "right thigh angular velocity"),
    ("omega2", "rad/s", "left thigh angular velocity"),
    ("omega3", "rad/s", "right shank angular velocity"),
    ("omega4", "rad/s", "left shank angular velocity"),
    ("r_foot_dx", "m", "right foot x relative to the hip"),
    ("r_foot_dy", "m", "right foot y relative to the hip"),
    ("l_foot_dx", "m", "left foot x relative to the hip"),
    ("l_foot_dy", "m", "left foot y relative to the hip"),
    ("r_foot_vx", "m/s", "right foot velocity x"),
    ("r_foot_vy", "m/s", "right foot velocity y"),
    ("l_foot_vx", "m/s", "left foot velocity x"),
    ("l_foot_vy", "m/s", "left foot velocity y"),
    ("r_contact", "1", "right foot below the terrain (the ground spring acts): 1, else 0"),
    ("l_contact", "1", "left foot in contact: 1, else 0"),
    ("Fg1", "N", "right foot ground force along the surface"),
    ("Fg2", "N", "right foot ground force normal to the surface"),
    ("Fg3", "N", "left foot ground force along the surface"),
    ("Fg4", "N", "left foot ground force normal to the surface"),
    ("u0", "1", "the CPG's speed excitation of the configuration (a speed command)"),
    ("ramp_deg", "deg", "the configuration's ramp angle, positive uphill"),
)
_CPG = tuple((f"cpg_u{i}", "1", f"CPG neuron {i}'s inner state u{i}") for i in range(1, 13)) + \
    tuple((f"cpg_v{i}", "1", f"CPG neuron {i}'s fatigue v{i}") for i in range(1, 13))  # fmt: skip


def observation_layout(cpg: str) -> tuple[tuple[str, str, str], ...]:
    """(name, unit, meaning) of every observation component, in order: 27, and in the
    ``residual`` mode 24 more (the CPG's neuron states u1..u12, v1..v12)."""
    return _BASE + (_CPG if cpg == "residual" else ())


def observations(q: np.ndarray, qd: np.ndarray, feet: np.ndarray, feet_vel: np.ndarray,
                 contact: np.ndarray, ground_force: np.ndarray, hip_ground: np.ndarray,
                 u0: np.ndarray, ramp_deg: np.ndarray, cpg_u: np.ndarray | None = None,
                 cpg_v: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """The observations (k, D) float64 of k simulations, in :func:`observation_layout`'s order.

    ``q``, ``qd`` (k, 6) generalized coordinates and rates (absolute angles), ``feet``,
    ``feet_vel`` (k, 2, 2) [right, left] x [x, y], ``contact`` (k, 2), ``ground_force`` (k, 4)
    Fg1..Fg4, ``hip_ground`` (k,) the terrain height under the hip (m), ``u0``, ``ramp_deg``
    (k,); ``cpg_u``, ``cpg_v`` (k, 12) in the residual mode. A non-finite component (after a
    ``nonfinite`` failure only) is written as 0 (NaN) or +-:data:`OBS_LIMIT`.
    """
    k = q.shape[0]
    parts = [
        (q[:, 1] - hip_ground)[:, None], qd[:, :2], q[:, 2:6], qd[:, 2:6],
        (feet - q[:, None, :2]).reshape(k, 4), feet_vel.reshape(k, 4),
        contact.astype(np.float64), ground_force, np.asarray(u0, float).reshape(k, 1),
        np.asarray(ramp_deg, float).reshape(k, 1),
    ]  # fmt: skip
    if cpg_u is not None:
        parts += [cpg_u, cpg_v]
    out = np.concatenate(parts, axis=1)
    return np.nan_to_num(out, nan=0.0, posinf=OBS_LIMIT, neginf=-OBS_LIMIT)


def hip_ground(table: np.ndarray | None, x1: np.ndarray, reading: str) -> np.ndarray:
    """Terrain height (m) under the hips ``x1`` (k,): :func:`biped_mj.physics.terrain.height`
    over the terrain rows ``table`` (k, ...) (None: flat ground, 0)."""
    if table is None:
        return np.zeros_like(x1)
    return height(table, x1, reading)


def terrain_rows(runs: Sequence[RunConfig]) -> np.ndarray | None:
    """The terrain table of configurations (None when all are flat)."""
    if all(r.terrain.flat for r in runs):
        return None
    return terrain_table([r.terrain for r in runs])


# ---------------------------------------------------------------------------- settings
def _weight(name: str, value: Any) -> float:
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if not (ok and math.isfinite(float(value)) and float(value) >= 0.0):
        raise BipedError(f"{name} must be a finite number >= 0, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class EnvSettings:
    """The settings an environment is made with (validated here, one home for both envs).

    ``task``: walk, ramp or rough (the configuration's defaults: the suite's factories').
    ``cpg``: ``none`` (the action is the torque) or ``residual`` (added to Taga's CPG, which
    runs inside the physics at every physics step). ``action_scale``: ``unit`` (Box(-1, 1),
    times ``torque_scale`` N m per joint) or ``raw`` (N m, unbounded). ``physics``: the physics
    mode. ``options``: the default reset options (used by every reset without options,
    autoresets included; :func:`parse_options`). The reward weights: see :func:`rewards`.
    ``time_limit``: the episode length (s), a multiple of 10 ms.
    """

    task: str = "walk"
    cpg: str = "none"
    action_scale: str = "unit"
    torque_scale: tuple[float, ...] = TORQUE_SCALE
    physics: _config.PhysicsMode = dataclasses.field(default_factory=_config.PhysicsMode)
    cpg_params: _cpg.CPGParams = dataclasses.field(default_factory=_cpg.CPGParams)
    options: Mapping[str, Any] | None = None
    forward_reward_weight: float = 1.0
    healthy_reward: float = 0.1
    ctrl_cost_weight: float = 0.1
    time_limit: float = TIME_LIMIT
    criteria: SuccessCriteria = DEFAULT_CRITERIA

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            raise BipedError(f"task must be one of {TASKS}, got {self.task!r}")
        if self.cpg not in CPG_MODES:
            raise BipedError(f"cpg must be one of {CPG_MODES}, got {self.cpg!r}")
        if self.action_scale not in ACTION_SCALES:
            raise BipedError(f"action_scale must be one of {ACTION_SCALES}, got "
                             f"{self.action_scale!r}")  # fmt: skip
        try:
            scale = np.broadcast_to(np.asarray(self.torque_scale, dtype=float), (6,))
        except (TypeError, ValueError):
            scale = np.full(6, np.nan)
        if not (np.isfinite(scale).all() and (scale > 0).all()):
            raise BipedError(f"torque_scale must be one positive number or six (Tr1..Tr6, "
                             f"N m), got {self.torque_scale!r}")  # fmt: skip
        object.__setattr__(self, "torque_scale", tuple(float(s) for s in scale))
        if isinstance(self.physics, str):
            object.__setattr__(self, "physics", _config.PhysicsMode.named(self.physics))
        elif not isinstance(self.physics, _config.PhysicsMode):
            raise BipedError(f"physics must be a mode name {tuple(_config.PHYSICS_MODES)} or "
                             f"a biped_mj.physics.config.PhysicsMode, got {self.physics!r}")
        steps = STEP_SECONDS / self.physics.dt
        if abs(steps - round(steps)) > 1e-9:
            raise BipedError(f"the physics step {self.physics.dt} s must divide the 10 ms "
                             "environment step")  # fmt: skip
        object.__setattr__(self, "cpg_params", _cpg_params(self.cpg_params))
        for name in ("forward_reward_weight", "healthy_reward", "ctrl_cost_weight"):
            object.__setattr__(self, name, _weight(name, getattr(self, name)))
        t = self.time_limit
        ok = isinstance(t, numbers.Real) and not isinstance(t, bool) and math.isfinite(t)
        if not (ok and t > 0 and abs(t / STEP_SECONDS - round(t / STEP_SECONDS)) < 1e-6):
            raise BipedError(f"time_limit must be a positive multiple of {STEP_SECONDS} s, "
                             f"got {t!r}")  # fmt: skip
        if not isinstance(self.criteria, SuccessCriteria):
            raise BipedError(f"criteria must be a SuccessCriteria, got {self.criteria!r}")
        parse_options(self.options, task_defaults(self.task))  # validated now

    @property
    def physics_steps(self) -> int:
        """Physics steps per environment step (100 exact, 20 fast)."""
        return int(round(STEP_SECONDS / self.physics.dt))

    @property
    def max_steps(self) -> int:
        """Environment steps of an episode (``time_limit`` / 10 ms)."""
        return int(round(self.time_limit / STEP_SECONDS))

    @property
    def residual(self) -> bool:
        return self.cpg == "residual"


def _cpg_params(value: Any) -> _cpg.CPGParams:
    if value is None:
        return _cpg.CPGParams()
    if isinstance(value, _cpg.CPGParams):
        return value
    if isinstance(value, str):
        return _cpg.preset(value)
    if isinstance(value, Mapping):
        return _cpg.CPGParams().with_overrides(dict(value))
    raise BipedError(f"cpg_params must be None, a CPGParams, a dict or a preset name, got "
                     f"{value!r}")  # fmt: skip


def task_defaults(task: str) -> RunConfig:
    """The configuration of a task without options: the suite factory's defaults (walk:
    level; ramp: 5 deg uphill; rough: 0.01 m roughness, the default terrain seed), u0 the
    CPG's default (4.5)."""
    if task not in TASKS:
        raise BipedError(f"task must be one of {TASKS}, got {task!r}")
    sig = inspect.signature(taga_biped.SUITE[task])
    kw = {f.name: sig.parameters[f.name].default for f in dataclasses.fields(RunConfig)
          if f.name in sig.parameters and sig.parameters[f.name].default is not None}  # fmt: skip
    return RunConfig(**kw)


def action_space_bounds(settings: EnvSettings) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) (6,) of the action: +-1, or +-inf for raw torques (N m)."""
    b = 1.0 if settings.action_scale == "unit" else np.inf
    return np.full(6, -b), np.full(6, b)


def torques(action: Any, settings: EnvSettings, k: int | None = None) -> np.ndarray:
    """The action(s) as Tr1..Tr6 (N m): (6,) or, with ``k``, (k, 6). The ``unit`` action is
    clipped to [-1, 1] and scaled by ``torque_scale``; a ``raw`` one is the torque. A
    non-finite value or a wrong shape raises BipedError."""
    shape = (6,) if k is None else (k, 6)
    a = np.asarray(action, dtype=np.float64)
    if a.shape != shape:
        raise BipedError(f"the action must have shape {shape} (Tr1..Tr6), got {a.shape}")
    if not np.isfinite(a).all():
        raise BipedError(f"the action must be finite, got {a.tolist()}")
    if settings.action_scale == "raw":
        return a.copy()
    return np.clip(a, -1.0, 1.0) * np.asarray(settings.torque_scale)


def rewards(dx: np.ndarray, fell: np.ndarray, torque: np.ndarray,
            settings: EnvSettings) -> dict[str, np.ndarray]:  # fmt: skip
    """The reward terms of environment steps: ``reward_forward`` = forward_reward_weight x
    dx / 10 ms (the hip's progress along the surface, m/s), ``reward_healthy`` =
    healthy_reward unless the step ended in a fall, ``reward_ctrl`` = -ctrl_cost_weight x
    mean over the six joints of (torque / torque_scale)^2 (the action in N m, so in the unit
    scaling the squared action), and their sum ``reward``."""
    forward = settings.forward_reward_weight * np.asarray(dx, float) / STEP_SECONDS
    healthy = np.where(fell, 0.0, settings.healthy_reward)
    ctrl = -settings.ctrl_cost_weight * np.mean(
        (np.asarray(torque, float) / np.asarray(settings.torque_scale)) ** 2, axis=-1)
    return {"reward": forward + healthy + ctrl, "reward_forward": forward,
            "reward_healthy": healthy, "reward_ctrl": ctrl}  # fmt: skip


def verdicts(reason: np.ndarray, x1: np.ndarray, x1_start: np.ndarray, t: np.ndarray,
             criteria: SuccessCriteria) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """(success, reason, mean speed (m/s)), each (k,), of runs if they ended at times ``t``
    (s) with hip x ``x1`` (m): the fall criteria's reason so far (``ok`` if none), else
    ``slow`` where the mean speed (x1 - x1_start) / t is below ``criteria.min_mean_speed``,
    as :meth:`biped_mj.experiments.success.SuccessMonitor.result` decides it at the end."""
    t = np.asarray(t, dtype=float)
    speed = np.divide(np.asarray(x1, float) - x1_start, t, out=np.zeros(t.shape), where=t > 0)
    reason = np.asarray(reason, dtype=object).copy()
    ok = reason == "ok"
    reason[ok & ~(speed >= criteria.min_mean_speed)] = "slow"
    return reason == "ok", reason, speed


def config_info(run: RunConfig) -> dict[str, Any]:
    """A configuration as an info entry (fresh objects): its fields, ``torque_limit`` (6,)."""
    return {"u0": float(run.u0), "ramp_deg": float(run.ramp_deg),
            "roughness": float(run.roughness), "terrain_seed": int(run.terrain_seed),
            "mass_scale": float(run.mass_scale),
            "torque_limit": np.broadcast_to(np.asarray(run.torque_limit, float),
                                            (6,)).copy()}  # fmt: skip


# ---------------------------------------------------------------------------- reset options
_FIELDS = tuple(f.name for f in dataclasses.fields(RunConfig))
_RANGE_FIELDS = ("u0", "ramp_deg", "roughness", "mass_scale", "terrain_seed", "torque_limit")
OPTION_KEYS = ("config", "grid", *_FIELDS)


def _is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


@dataclass(frozen=True)
class ConfigDraw:
    """Parsed reset options: a base configuration, fixed fields, ranges and an optional grid;
    :meth:`draw` makes one configuration with a random generator."""

    base: RunConfig
    fixed: tuple[tuple[str, Any], ...]
    ranges: tuple[tuple[str, float, float], ...]
    grid: np.ndarray | None = None

    def draw(self, rng: np.random.Generator) -> RunConfig:
        """One configuration: a grid point (u0, ramp_deg) uniformly, then each range
        uniformly (``terrain_seed``: an integer, both ends included), in RunConfig's field
        order; the same generator state gives the same configuration."""
        kw = dict(self.fixed)
        if self.grid is not None:
            u0, ramp = self.grid[int(rng.integers(len(self.grid)))]
            kw["u0"], kw["ramp_deg"] = float(u0), float(ramp)
        for name, lo, hi in self.ranges:
            if name == "terrain_seed":
                kw[name] = int(rng.integers(int(lo), int(hi), endpoint=True))
            else:
                kw[name] = float(rng.uniform(lo, hi))
        return dataclasses.replace(self.base, **kw)

    @property
    def random(self) -> bool:
        """Whether a draw uses the generator."""
        return self.grid is not None or bool(self.ranges)


def parse_options(options: Mapping[str, Any] | None, base: RunConfig) -> ConfigDraw:
    """Reset options as a :class:`ConfigDraw` over ``base`` (the task's defaults).

    Keys: ``config`` (a RunConfig: the base instead of the task's defaults); any RunConfig
    field (``u0``, ``ramp_deg``, ``roughness``, ``terrain_seed``, ``mass_scale``,
    ``torque_limit``), a value or a range ``(low, high)`` drawn uniformly (``terrain_seed``: an
    integer in it; ``torque_limit``: one value, or six fixed, Tr1..Tr6); ``grid``: the name of
    a paper grid (``train``, ``val``, ``test``, ``sub2_val``...) whose (u0, ramp_deg) points
    are drawn uniformly (not with ``u0`` or ``ramp_deg``). A bad key or value raises
    :class:`~biped_mj.errors.BipedError` naming it.
    """
    if options is None:
        return ConfigDraw(base, (), ())
    if not isinstance(options, Mapping):
        raise BipedError(f"reset options must be a dict, got {options!r}")
    unknown = [k for k in options if k not in OPTION_KEYS]
    if unknown:
        raise BipedError(f"unknown reset option(s) {unknown} (known: {', '.join(OPTION_KEYS)})")
    if "config" in options:
        base = options["config"]
        if not isinstance(base, RunConfig):
            raise BipedError(f"reset option config must be a RunConfig, got {base!r}")
    grid = None
    if "grid" in options:
        name = options["grid"]
        both = [k for k in ("u0", "ramp_deg") if k in options]
        if both:
            raise BipedError(f"reset option grid draws u0 and ramp_deg: do not give {both} too")
        if not isinstance(name, str):
            raise BipedError(f"reset option grid must be a grid name, got {name!r}")
        grid = grid_points(name)  # BipedError for an unknown name
    fixed, ranges = [], []
    for name in _FIELDS:
        if name not in options:
            continue
        v = options[name]
        is_range = (isinstance(v, Sequence) and not isinstance(v, str) and len(v) == 2
                    and name in _RANGE_FIELDS)  # fmt: skip
        if is_range:
            lo, hi = v
            if not (_is_number(lo) and _is_number(hi) and math.isfinite(lo)
                    and math.isfinite(hi) and lo <= hi):  # fmt: skip
                raise BipedError(f"reset option {name}: a range must be two finite numbers "
                                 f"(low, high) with low <= high, got {v!r}")  # fmt: skip
            if name == "terrain_seed" and not (float(lo).is_integer() and float(hi).is_integer()):
                raise BipedError(f"reset option terrain_seed: a range of integers, got {v!r}")
            for end in (lo, hi):
                _checked(base, name, int(end) if name == "terrain_seed" else float(end))
            ranges.append((name, float(lo), float(hi)))
        else:
            if isinstance(v, np.ndarray):
                v = tuple(v.tolist()) if v.ndim else v.item()
            elif isinstance(v, list):
                v = tuple(v)
            fixed.append((name, _checked(base, name, v)))
    return ConfigDraw(base, tuple(fixed), tuple(ranges), grid)


def _checked(base: RunConfig, name: str, value: Any) -> Any:
    """``value`` for field ``name`` as RunConfig checks it (BipedError naming the option)."""
    if name == "terrain_seed" and not (isinstance(value, numbers.Integral)
                                       and not isinstance(value, bool)):  # fmt: skip
        raise BipedError(f"reset option terrain_seed must be an integer, got {value!r}")
    try:
        return getattr(dataclasses.replace(base, **{name: value}), name)
    except BipedError as e:
        raise BipedError(f"reset option {name}: {e}") from None
    except (TypeError, ValueError) as e:
        raise BipedError(f"reset option {name}: bad value {value!r} ({e})") from None


__all__ = [
    "ACTION_SCALES", "CPG_MODES", "MAX_EPISODE_STEPS", "OBS_LIMIT", "OPTION_KEYS",
    "STEP_SECONDS", "TASKS", "TIME_LIMIT", "TORQUE_NAMES", "TORQUE_SCALE", "ConfigDraw",
    "EnvSettings", "action_space_bounds", "config_info", "hip_ground", "observation_layout",
    "observations", "parse_options", "rewards", "task_defaults", "terrain_rows", "torques",
    "verdicts",
]  # fmt: skip
