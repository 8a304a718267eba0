"""Taga's planar biped as a dm_control suite domain (``taga_biped``): walk, ramp, rough.

Layout and conventions follow ``dm_control.suite.walker``: module constants, ``SUITE``,
``get_model_and_assets()``, task factories registered with ``@SUITE.add()`` that return a
``control.Environment``, a ``Physics(mujoco.Physics)`` subclass with named readers and a
``base.Task`` subclass (:class:`Walk`).

Physics rate and control rate
-----------------------------
The physics runs at the paper's 10 kHz (``_PHYSICS_TIMESTEP`` = 1e-4 s, RK4); an action is held
over one control step of ``_CONTROL_TIMESTEP`` = 0.01 s (100 Hz, the paper's controller rate),
i.e. 100 physics steps. The ground (spring-damper with a touchdown anchor), the hip damping and
the knee stopper are gated actuators whose gates and anchors must be refreshed before EVERY
physics step (see :mod:`biped_mj.physics.mujoco_engine`). ``dm_control.mujoco.Physics.step(n)`` calls
``mj_step`` n times with no hook, so :meth:`Physics.step` is overridden: it loops over single
``mj_step`` calls and, before each, does exactly what :meth:`MujocoEngine.step` does for one
simulation (anchors of the feet above the terrain move to the feet; hip-damping factor, knee-stop
gate, ground gates and the sinking-damper gate decided at the step's predicted midpoint; the
anchors written to the mocap bodies). The update is scalar Python on one MjData (no NumPy on
tiny arrays): ~7 us per physics step next to MuJoCo's ~10 us for the RK4 step itself, i.e.
~60 % of bare ``mj_step`` throughput (plain env ~360-400 control steps/s on a loaded 2-core
machine where 100 bare mj_steps run ~640 times/s; with ``cpg=True`` ~150-165 steps/s). With
``legacy_step`` (dm_control's default) one ``mj_step1`` after the loop keeps the derived fields
current, as dm_control does for RK4. Warnings raise ``PhysicsError`` as in dm_control. The fall
criteria are checked inside the loop every ``_CHECK_EVERY`` = 10 physics steps (1 ms, as
:func:`biped_mj.experiments.simulate.simulate`).

All episode state lives in MjData, so ``Physics.copy()``, pickling and ``get_state()`` /
``set_state()`` (whose state here is qpos, qvel, act, the anchors ``mocap_pos`` and
``userdata``) carry it. ``userdata`` = [CPG u (12), CPG v (12), held action (6), fall code, fall
time]; ``mj_resetData`` zeros it, which is the paper's initial CPG state.

Actions and the CPG
-------------------
The action is the six joint torques Tr1..Tr6 (N m, the paper's order and sign), bounded by
+-``torque_limit`` (default 500 N m; the action is clipped to it) and held over the control step.

The CPG is a physics-rate controller: its neurons (tau = 25 ms) and its feedback (contact, shank
rates) need the state at every 1e-4 s step. Design choice: a task option ``cpg=True`` makes the
Physics run biped_mj's CPG inside the physics loop, at every physics step, exactly as
:meth:`MujocoEngine.step_cpg` does (feedback at the predicted midpoint, RK4 on the neurons,
midpoint torque hold); the action is then ADDED to the CPG's torques (a residual; zero action =
the paper's CPG; the sum is clipped to +-``torque_limit``). The CPG state is in ``userdata``.
:func:`cpg_policy` returns the matching zero-residual policy for such an env. For a plain env
(``cpg=False``) :func:`cpg_policy` runs the CPG at the control rate: it integrates the neurons
over each 0.01 s with the feedback of the step-start state held and returns their mean torque --
an approximation (documented in the function) that does not reproduce the paper's CPG gait.

Viewer (needs a display)::

    .venv/bin/python -m biped_mj.suite walk --cpg --u0 4
    # or, in Python:
    from dm_control import viewer
    from biped_mj import suite
    env = suite.load("taga_biped", "walk", task_kwargs={"cpg": True, "u0": 4.0})
    viewer.launch(env, policy=suite.cpg_policy(env))

Frames: the robot (slope) frame of :mod:`biped_mj.physics.params`; MuJoCo's x-z plane, z = the paper's
y. Ramps tilt gravity, ``opt.gravity = (-g sin r, 0, -g cos r)``; the camera ``slope`` is turned
by the ramp angle so that it shows the world view (a sloped floor, vertical gravity).
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass, field

import mujoco as mj
import numpy as np
from dm_control import mujoco
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers, rewards
from dm_env import specs

from biped_mj.control import cpg as _cpg
from biped_mj.experiments.success import DEFAULT_CRITERIA, REASONS, SuccessCriteria
from biped_mj.physics import ground as _ground
from biped_mj.physics.model import ACT, build_spec
from biped_mj.physics.params import DT, TORQUE_NAMES, BodyParams, Options, initial_q, q_to_x
from biped_mj.physics.reference import gravity_components
from biped_mj.physics.terrain import CELL, DEFAULT_SEED, N_CELLS, X_START, Terrain, terrain_table

_DEFAULT_TIME_LIMIT = 10.0  # s: the paper's runs
_CONTROL_TIMESTEP = 0.01  # s: 100 Hz, the paper's controller rate
_PHYSICS_TIMESTEP = DT  # s: 1e-4, the paper's 10 kHz
#: N m per joint: the action bounds, and the clip of the total torque. Taga's CPG exceeds it at
#: u0 >= ~7 (600-920 N m at u0 8-12): pass torque_limit=inf to reproduce the engines' CPG there.
_DEFAULT_TORQUE_LIMIT = 500.0
_DEFAULT_RAMP_DEG = 5.0  # degrees, positive uphill (the paper's grid spans -7..7)
_MAX_RAMP_DEG = 30.0
_DEFAULT_ROUGHNESS = 0.01  # m, one of the paper's multipliers
_MAX_ROUGHNESS = 0.5  # m (biped_mj.physics.terrain's bound)
_WALK_SPEED = 0.6  # m/s: the paper's minimum mean speed; the move reward is 1 above it
_CHECK_EVERY = 10  # physics steps between fall checks (1 ms, as biped_mj.experiments.simulate)

# userdata layout
_U, _V, _ACTION = slice(0, 12), slice(12, 24), slice(24, 30)
_FALL_CODE, _FALL_TIME = 30, 31
_NUSERDATA = 32

_HALF_PI = 0.5 * math.pi
_INF = float("inf")
_HIP_RGBA = (0.25, 0.25, 0.25, 1.0)  # the model's hip material
_HIP_HIGHLIGHT = (0.1, 0.75, 0.2, 1.0)  # hip colour at reward 1 (visualize_reward)

SUITE = containers.TaggedTasks()


# ---------------------------------------------------------------------------------- config


@dataclass(frozen=True)
class BipedConfig:
    """What the Physics needs beyond the MjModel (all validated by :func:`_make_config`).

    ``cpg`` None: the action is the torque. Else the CPG parameters run inside the physics and
    ``u0`` is their speed excitation. ``ramp_deg`` only labels the gravity already in the model.
    """

    body: BodyParams = field(default_factory=BodyParams)
    options: Options = field(default_factory=Options)
    terrain: Terrain = field(default_factory=Terrain)
    ramp_deg: float = 0.0
    mass_scale: float = 1.0
    torque_limit: float = _DEFAULT_TORQUE_LIMIT
    cpg: _cpg.CPGParams | None = None
    u0: float = _cpg.CPGParams().u0
    criteria: SuccessCriteria = DEFAULT_CRITERIA
    feedback_params: _cpg.CPGParams = field(default_factory=_cpg.CPGParams)


def _finite(name: str, value, lo: float | None = None, hi: float | None = None,
            positive: bool = False, allow_inf: bool = False) -> float:  # fmt: skip
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if isinstance(value, bool) or math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if positive and not v > 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise ValueError(f"{name} must be in [{lo}, {hi}], got {value!r}")
    return v


def _cpg_params(cpg_params) -> _cpg.CPGParams:
    if cpg_params is None:
        return _cpg.CPGParams()
    if isinstance(cpg_params, _cpg.CPGParams):
        return cpg_params
    if isinstance(cpg_params, str):
        return _cpg.preset(cpg_params)
    if isinstance(cpg_params, dict):
        return _cpg.CPGParams().with_overrides(cpg_params)
    raise ValueError(
        f"cpg_params must be None, a CPGParams, a dict or a preset name, got {cpg_params!r}"
    )


def _make_config(ramp_deg=0.0, roughness=0.0, terrain_seed=DEFAULT_SEED, u0=None,
                 mass_scale=1.0, torque_limit=_DEFAULT_TORQUE_LIMIT, cpg=False,
                 cpg_params=None) -> BipedConfig:  # fmt: skip
    ramp = _finite("ramp_deg", ramp_deg, -_MAX_RAMP_DEG, _MAX_RAMP_DEG)
    rough = _finite("roughness", roughness, 0.0, _MAX_ROUGHNESS)
    if (
        isinstance(terrain_seed, bool)
        or not isinstance(terrain_seed, (int, np.integer))
        or (terrain_seed < 0)
    ):
        raise ValueError(f"terrain_seed must be a non-negative integer, got {terrain_seed!r}")
    scale = _finite("mass_scale", mass_scale, positive=True)
    limit = _finite("torque_limit", torque_limit, positive=True, allow_inf=True)
    if not isinstance(cpg, (bool, np.bool_)):
        raise ValueError(f"cpg must be True or False, got {cpg!r}")
    params = _cpg_params(cpg_params)
    u0v = params.u0 if u0 is None else _finite("u0", u0)
    params = _cpg.CPGParams.from_dict({**params.to_dict(), "u0": u0v})
    return BipedConfig(
        terrain=Terrain(rough, int(terrain_seed)), ramp_deg=ramp, mass_scale=scale,
        torque_limit=limit, cpg=params if cpg else None, u0=u0v, feedback_params=params,
    )  # fmt: skip


# ---------------------------------------------------------------------------------- model


def _spec(config: BipedConfig) -> mj.MjSpec:
    """The scene's MjSpec for a config: parameters, terrain heightfield, gravity, cameras."""
    spec = build_spec(config.body, config.options, config.terrain, "RK4", _PHYSICS_TIMESTEP)
    gx, gz = gravity_components(config.ramp_deg, config.body.g)
    spec.option.gravity = [float(gx), 0.0, float(gz)]
    spec.nuserdata = _NUSERDATA
    for i, tex in enumerate(spec.textures):  # the scene's skybox texture has no name
        if not tex.name:
            tex.name = f"texture{i}"
    # world view of the slope: image x = world horizontal, image up = -gravity (robot frame)
    r = math.radians(config.ramp_deg)
    c, s = math.cos(r), math.sin(r)
    cam = spec.body("hip").add_camera(name="slope", pos=[0.0, -4.0, 0.0])
    cam.mode = mj.mjtCamLight.mjCAMLIGHT_TRACKCOM
    cam.alt.type = mj.mjtOrientation.mjORIENTATION_XYAXES
    cam.alt.xyaxes = [c, 0.0, -s, s, 0.0, c]
    return spec


def get_model_and_assets(config: BipedConfig | None = None):
    """Returns a tuple containing the model XML string and a dict of assets.

    The XML is ``models/scene.xml`` with the config's parameters written in
    (``build_spec(...).to_xml()``); its textures are builtin, so the assets dict is empty.
    Note: MuJoCo writes numbers with 6 significant digits (and the config's ``mass_scale`` is
    applied to the compiled model, not written here), so the tasks build their Physics from the
    compiled spec (:func:`make_physics`), which keeps full precision.
    """
    return _spec(config or BipedConfig()).to_xml(), {}


def make_physics(config: BipedConfig | None = None) -> Physics:
    """A configured :class:`Physics` compiled from the spec (exact parameters).

    The mass scale multiplies the compiled masses and inertias, as :class:`MujocoEngine` does.
    """
    config = config or BipedConfig()
    model = _spec(config).compile()
    if config.mass_scale != 1.0:
        model.body_mass[:] *= config.mass_scale
        model.body_inertia[:] *= config.mass_scale
    physics = Physics.from_model(mujoco.wrapper.MjModel(model))
    physics.configure(config)
    return physics


# ---------------------------------------------------------------------------------- fast CPG


class _FastCPG:
    """biped_mj.control.cpg.CPG.step for one simulation, fused for speed (~3x fewer NumPy calls).

    Same equations, same RK4 over one physics step with the feedback held, same midpoint
    torque hold and ankle gate; it differs from ``CPG.step`` only by floating-point rounding
    (the 24 neuron states are advanced as one affine system ``z' = A [u, v, y, 1]``). The
    state z = [u (12), v (12)] is passed in and returned; tests compare it with ``CPG.step``.
    """

    def __init__(self, params: _cpg.CPGParams, options: Options) -> None:
        p = self.p = params
        self.symmetric = options.feedback == "symmetric"
        self.step_gate = options.ankle_gate == "step"
        tau, tau_a = p.time_constants()
        self.inv_tau = 1.0 / tau
        a = np.zeros((24, 37))
        a[:12, :12] = -np.diag(self.inv_tau)
        a[:12, 12:24] = -p.beta * np.diag(self.inv_tau)
        a[:12, 24:36] = self.inv_tau[:, None] * p.weights()
        a[12:, 12:24] = -np.diag(1.0 / tau_a)
        a[12:, 24:36] = np.diag(1.0 / tau_a)
        self.a = a
        self.buf = np.ones(37)
        self.k = np.empty((4, 24))
        self.rk_w = np.array([1.0, 2.0, 2.0, 1.0])
        self.u0 = p.u0

    def feedback(self, th1, th2, th3, th4, w3, w4, hr, hl) -> list[float]:
        """Feed1..Feed12 exactly as biped_mj.control.cpg.feedback, for one state (scalars)."""
        p = self.p
        d1, d2, d3, d4 = th1 - _HALF_PI, th2 - _HALF_PI, th3 - _HALF_PI, th4 - _HALF_PI
        hip_r = p.a1 * d1 - p.a2 * d2 + p.a3 * d3 * hr
        hip_l = p.a1 * d2 - p.a2 * d1 + p.a3 * d4 * hl
        f0 = hip_r + p.a4 * hl
        f2 = hip_l + p.a4 * hr
        if self.symmetric:
            f1, f3 = -f0, -f2
        else:
            f1, f3 = -hip_r + p.a4 * hl, -hip_l + p.a4 * hr
        f4 = -p.a5 * d4 * hl
        f6 = -p.a5 * d3 * hr
        f8 = (-p.a6 * d3 - p.a8 * w3) * hr - p.a7 * d4 * hl
        f10 = (-p.a6 * d4 - p.a8 * w4) * hl - p.a7 * d3 * hr
        return [f0, f1, f2, f3, f4, -f4, f6, -f6, f8, -f8, f10, -f10]

    def step(self, z, theta, w3, w4, fgr, fgl, dt):
        """Advance z = [u, v] (24,) by dt; returns (z_new, [Tr1..Tr6])."""
        hr, hl = float(fgr > 0.0), float(fgl > 0.0)
        feed = self.feedback(*theta, w3, w4, hr, hl)
        a, buf, k = self.a, self.buf, self.k
        a[:12, 36] = (np.array(feed) + self.u0) * self.inv_tau
        h = 0.5 * dt
        mx, mm = np.maximum, np.matmul
        buf[:24] = z
        mx(z[:12], 0.0, out=buf[24:36])
        mm(a, buf, out=k[0])
        for j, c in ((1, h), (2, h), (3, dt)):
            np.multiply(k[j - 1], c, out=buf[:24])
            buf[:24] += z
            mx(buf[:12], 0.0, out=buf[24:36])
            mm(a, buf, out=k[j])
        zn = z + (dt / 6.0) * (self.rk_w @ k)
        y = np.maximum(0.5 * (z[:12] + zn[:12]), 0.0).tolist()
        p = self.p
        if self.step_gate:
            gr, gl = hr, hl
        else:
            gr, gl = max(fgr, 0.0), max(fgl, 0.0)
        tr = [
            p.p_he * y[1] - p.p_hf * y[0],
            p.p_he * y[3] - p.p_hf * y[2],
            p.p_ke * y[5] - p.p_kf * y[4],
            p.p_ke * y[7] - p.p_kf * y[6],
            (p.p_ae * y[9] - p.p_af * y[8]) * gr,
            (p.p_ae * y[11] - p.p_af * y[10]) * gl,
        ]
        return zn, tr


# ---------------------------------------------------------------------------------- physics


class Physics(mujoco.Physics):
    """Physics of the biped: named readers and the per-physics-step ground/passive update."""

    # ---------------------------------------------------------------- configuration
    def _reload_from_data(self, data):
        super()._reload_from_data(data)
        if getattr(self, "_config", None) is None:
            self.configure(BipedConfig())

    def configure(self, config: BipedConfig) -> None:
        """Attach a config (body lengths, terrain, CPG, limits) to this physics."""
        if self.model.nuserdata < _NUSERDATA:
            raise ValueError(
                f"the model has nuserdata={self.model.nuserdata}; build it with "
                f"get_model_and_assets()/make_physics() ({_NUSERDATA} needed)"
            )
        self._config = config
        self._flat = config.terrain.flat
        self._hrow = terrain_table([config.terrain])[0].tolist()
        self._cpg = None
        if config.cpg is not None:
            self._cpg = _FastCPG(config.cpg, config.options)
        b = config.body
        self._geom = (b.l1, b.l2, b.kg, b.bg, b.kk, b.bk)
        self._limit = config.torque_limit
        self._anchor_y = (
            float(self.model.body_pos[self.model.body("r_anchor").id, 1]),
            float(self.model.body_pos[self.model.body("l_anchor").id, 1]),
        )

    @property
    def config(self) -> BipedConfig:
        return self._config

    def _physics_state_items(self):
        """dm_control's state (qpos, qvel, act) plus the anchors and the userdata."""
        d = self.data
        return [d.qpos, d.qvel, d.act, d.mocap_pos.reshape(-1), d.userdata]

    def copy(self, share_model=False):
        new = super().copy(share_model=share_model)
        new.configure(self._config)
        return new

    def __getstate__(self):
        return (self.data, self._config)

    def __setstate__(self, state):
        data, config = state
        self._config = None
        super().__setstate__(data)
        self.configure(config)

    # ---------------------------------------------------------------- terrain
    def terrain_height(self, x: float) -> float:
        """yg(x) (m): biped_mj.physics.terrain.height for one position, in scalar arithmetic."""
        if self._flat:
            return 0.0
        v = (x - X_START) / CELL
        if not math.isfinite(v):
            return self._hrow[0]
        i = math.floor(v) + 1
        return self._hrow[0 if i < 0 else (N_CELLS + 1 if i > N_CELLS + 1 else i)]

    # ---------------------------------------------------------------- readers
    def generalized(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, qd), each (6,): [x1, x2, theta1..theta4] with absolute angles, and rates."""
        out = []
        for a in (self.data.qpos, self.data.qvel):
            out.append(np.array([a[0], a[1], a[2], a[4], a[2] + a[3], a[4] + a[5]]))
        return out[0], out[1]

    def hip_position(self) -> np.ndarray:
        """Hip (x1, x2) (m), slope frame."""
        return np.array(self.data.qpos[:2])

    def limb_angles(self) -> np.ndarray:
        """theta1..theta4 = x5, x8, x11, x14 (rad, absolute, clockwise from +x)."""
        return self.generalized()[0][2:]

    def limb_rates(self) -> np.ndarray:
        """theta1'..theta4' (rad/s)."""
        return self.generalized()[1][2:]

    def velocities14(self) -> np.ndarray:
        """The 14 maximal velocities x1'..x14' (m/s, rad/s), biped_mj.physics.params.q_to_x."""
        q, qd = self.generalized()
        return q_to_x(q, qd, self._config.body)[1]

    def feet(self) -> tuple[np.ndarray, np.ndarray]:
        """Foot positions and velocities, each (2, 2) = [right, left] x [x, y]."""
        q, qd = self.generalized()
        l1, l2 = self._config.body.l1, self._config.body.l2
        c, s, w = np.cos(q[2:]), np.sin(q[2:]), qd[2:]
        p = np.empty((2, 2))
        v = np.empty((2, 2))
        p[:, 0] = q[0] + l1 * c[:2] + l2 * c[2:]
        p[:, 1] = q[1] - l1 * s[:2] - l2 * s[2:]
        v[:, 0] = qd[0] - l1 * s[:2] * w[:2] - l2 * s[2:] * w[2:]
        v[:, 1] = qd[1] - l1 * c[:2] * w[:2] - l2 * c[2:] * w[2:]
        return p, v

    def foot_positions(self) -> np.ndarray:
        """(2, 2) = [right, left] x [x, y] (m)."""
        return self.feet()[0]

    def anchors(self) -> np.ndarray:
        """(2, 2) touchdown anchors [right, left] x [x, y] (m), as the engines hold them now.

        A foot above the terrain carries its anchor along (the next physics step moves the
        mocap anchor to it), so its anchor reads as the foot position.
        """
        p = self.foot_positions()
        a = np.array(self.data.mocap_pos[:, [0, 2]])
        _ground.refresh_anchors(a, p, self._below(p))
        return a

    def _below(self, p: np.ndarray) -> np.ndarray:
        return np.array([p[i, 1] < self.terrain_height(p[i, 0]) for i in range(2)])

    def contact(self) -> np.ndarray:
        """(2,) 1.0 where the foot is below the terrain (the ground spring acts), else 0.0."""
        return self._below(self.foot_positions()).astype(float)

    def ground_forces(self) -> np.ndarray:
        """Fg1..Fg4 (N): right foot x, y; left foot x, y, at the current state."""
        p, v = self.feet()
        b = self._config.body
        f = _ground.forces(p[None], v[None], self.anchors()[None], self._below(p)[None], b.kg,
                           b.bg)  # fmt: skip
        return f.reshape(4)

    def hip_height(self) -> float:
        """Hip height above the terrain under the hip, x2 - yg(x1) (m)."""
        return float(self.data.qpos[1] - self.terrain_height(float(self.data.qpos[0])))

    def hip_speed(self) -> float:
        """Forward hip velocity x1' (m/s, along the slope)."""
        return float(self.data.qvel[0])

    def feedback(self) -> np.ndarray:
        """Feed1..Feed12 of the CPG (biped_mj.control.cpg.feedback) at the current state."""
        q, qd = self.generalized()
        stance = (self.ground_forces()[1::2] > 0.0).astype(float)
        c = self._config
        return _cpg.feedback(q[None, 2:], qd[None, 4:], stance[None], c.feedback_params,
                             c.options)[0]  # fmt: skip

    def cpg_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The internal CPG's (u, v), each (12,) (zeros unless cpg=True)."""
        return np.array(self.data.userdata[_U]), np.array(self.data.userdata[_V])

    def action(self) -> np.ndarray:
        """The held action (6,) (N m): the torque, or the residual added to the CPG."""
        return np.array(self.data.userdata[_ACTION])

    def torques(self) -> np.ndarray:
        """Tr1..Tr6 (N m) applied in the last physics step."""
        return np.array(self.data.ctrl[ACT["torque"]])

    def fall_reason(self) -> str | None:
        """The first fall criterion that tripped this episode (a biped_mj.experiments.success reason)."""
        code = int(self.data.userdata[_FALL_CODE])
        return REASONS[code] if code else None

    def fall_time(self) -> float:
        """Time (s) of the fall (NaN if none)."""
        return float(self.data.userdata[_FALL_TIME]) if self.fall_reason() else math.nan

    # ---------------------------------------------------------------- control
    def set_control(self, control):
        """Hold the action Tr1..Tr6 (N m), clipped to +-torque_limit, for the next steps."""
        a = np.asarray(control, dtype=float).reshape(-1)
        if a.shape != (6,):
            raise ValueError(f"the action must have 6 torques Tr1..Tr6, got shape {a.shape}")
        lim = self._limit
        if lim != _INF:
            a = np.clip(a, -lim, lim)
        self.data.userdata[_ACTION] = a
        if self._cpg is None:
            self.data.ctrl[:6] = a

    # ---------------------------------------------------------------- stepping
    def step(self, nstep: int = 1) -> None:
        """Advance by ``nstep`` physics steps, refreshing gates and anchors before each.

        Each step reproduces :meth:`MujocoEngine.step` (and ``step_cpg`` with ``cpg=True``)
        for one simulation; the fall criteria are checked every ``_CHECK_EVERY`` steps.
        """
        with self.check_invalid_state():
            self._run(int(nstep))
            if self.legacy_step:
                mj.mj_step1(self.model.ptr, self.data.ptr)

    def _run(self, nstep: int) -> None:
        m, d = self.model.ptr, self.data.ptr
        qpos, qvel, ctrl, mocap, ud = d.qpos, d.qvel, d.ctrl, d.mocap_pos, d.userdata
        l1, l2, kg, bg, kk, bk = self._geom
        printed = self._config.options.knee == "printed"
        yg = self.terrain_height
        flat = self._flat
        dt = m.opt.timestep
        h = 0.5 * dt
        cos, sin = math.cos, math.sin
        cpg = self._cpg
        lim = self._limit
        clip = lim != _INF
        if cpg is not None:
            z = np.array(ud[:24])
            residual = ud[_ACTION].tolist()
            cstep = cpg.step
        k0 = int(round(d.time / dt))
        check = not ud[_FALL_CODE]
        gates = [0.0] * 10
        for i in range(nstep + 1):
            x1, x2, t1, k1, t2, k2 = qpos.tolist()
            v1, v2, w1, kw1, w2, kw2 = qvel.tolist()
            t3, t4, w3, w4 = t1 + k1, t2 + k2, w1 + kw1, w2 + kw2
            c1, s1, c2, s2 = cos(t1), sin(t1), cos(t2), sin(t2)
            c3, s3, c4, s4 = cos(t3), sin(t3), cos(t4), sin(t4)
            prx = x1 + l1 * c1 + l2 * c3
            pry = x2 - l1 * s1 - l2 * s3
            plx = x1 + l1 * c2 + l2 * c4
            ply = x2 - l1 * s2 - l2 * s4
            vrx = v1 - l1 * s1 * w1 - l2 * s3 * w3
            vry = v2 - l1 * c1 * w1 - l2 * c3 * w3
            vlx = v1 - l1 * s2 * w2 - l2 * s4 * w4
            vly = v2 - l1 * c2 * w2 - l2 * c4 * w4
            if flat:
                below_r, below_l = pry < 0.0, ply < 0.0
            else:
                below_r, below_l = pry < yg(prx), ply < yg(plx)
            if check and (k0 + i) % _CHECK_EVERY == 0:
                code = self._fall_check(x1, x2, prx, pry, plx, ply, below_r or below_l,
                                        max(abs(v1), abs(v2), abs(w1), abs(w2), abs(w3),
                                            abs(w4)))  # fmt: skip
                if code:
                    ud[_FALL_CODE] = code
                    ud[_FALL_TIME] = d.time
                    check = False
            if i == nstep:
                break
            # anchors: feet above the terrain at the step start carry their anchor along
            if not below_r:
                mocap[0, 0], mocap[0, 2] = prx, pry
            if not below_l:
                mocap[1, 0], mocap[1, 2] = plx, ply
            # switches and held factors at the step's predicted midpoint
            th1, th2 = t1 + h * w1, t2 + h * w2
            th3, th4 = t3 + h * w3, t4 + h * w4
            mrx, mry, mlx, mly = prx + h * vrx, pry + h * vry, plx + h * vlx, ply + h * vly
            if flat:
                gr, gl = mry < 0.0, mly < 0.0
            else:
                gr, gl = mry < yg(mrx), mly < yg(mlx)
            gates[0] = abs(th1 - _HALF_PI)
            gates[1] = abs(th2 - _HALF_PI)
            if printed:  # kk h(-q) - bk f(-q) q', held
                gates[2] = kk * (th1 > th3) - bk * max(th1 - th3, 0.0) * (w3 - w1)
                gates[3] = kk * (th2 > th4) - bk * max(th2 - th4, 0.0) * (w4 - w2)
            else:
                gates[2] = float(th1 > th3)
                gates[3] = float(th2 > th4)
            gates[4] = gates[5] = float(gr)
            gates[6] = float(gr and vry < 0.0)
            gates[7] = gates[8] = float(gl)
            gates[9] = float(gl and vly < 0.0)
            ctrl[6:16] = gates
            if cpg is not None:  # MujocoEngine.step_cpg: feedback at the predicted midpoint
                fgr = (-kg * (mry - mocap[0, 2]) + bg * max(0.0, -vry)) * gr
                fgl = (-kg * (mly - mocap[1, 2]) + bg * max(0.0, -vly)) * gl
                z, tr = cstep(z, (th1, th2, th3, th4), w3, w4, fgr, fgl, dt)
                for j in range(6):
                    t = tr[j] + residual[j]
                    tr[j] = (lim if t > lim else (-lim if t < -lim else t)) if clip else t
                ctrl[:6] = tr
            mj.mj_step(m, d)
        if cpg is not None:
            ud[:24] = z

    def _fall_check(self, x1, x2, prx, pry, plx, ply, any_contact, vmax) -> int:
        """biped_mj.experiments.success's per-check criteria for one state (0 = passed), in CHECK_ORDER."""
        c = self._config.criteria
        hg = self.terrain_height(x1)
        gr, gl = self.terrain_height(prx), self.terrain_height(plx)
        big = max(abs(x1), abs(x2), abs(prx), abs(pry), abs(plx), abs(ply), vmax)
        if not math.isfinite(big + hg + gr + gl):
            return REASONS.index("nonfinite")
        if big > c.max_abs_state:
            return REASONS.index("unstable")
        if x2 - hg < c.min_hip_height:
            return REASONS.index("low_hip")
        if pry > x2 or ply > x2:
            return REASONS.index("foot_above_hip")
        if not any_contact and min(pry - gr, ply - gl) > c.max_jump:
            return REASONS.index("jump")
        return 0


# ---------------------------------------------------------------------------------- tasks


def _environment(config: BipedConfig, time_limit, random, init_noise, environment_kwargs):
    time_limit = _finite("time_limit", time_limit, positive=True, allow_inf=True)
    physics = make_physics(config)
    task = Walk(config, init_noise=init_noise, random=random)
    environment_kwargs = environment_kwargs or {}
    return control.Environment(
        physics, task, time_limit=time_limit, control_timestep=_CONTROL_TIMESTEP,
        **environment_kwargs)  # fmt: skip


@SUITE.add("benchmarking")
def walk(u0=None, mass_scale=1.0, torque_limit=_DEFAULT_TORQUE_LIMIT, cpg=False,
         cpg_params=None, init_noise=0.0, time_limit=_DEFAULT_TIME_LIMIT, random=None,
         environment_kwargs=None):  # fmt: skip
    """Returns the Walk task: level ground.

    Args:
      u0: CPG speed excitation (also an observation); None = cpg_params' u0 (the
        CPGParams default).
      mass_scale: factor on every mass and inertia (paper sec. 4.4).
      torque_limit: per-joint |torque| bound (N m) of the action (and of CPG + action).
      cpg: run biped_mj's CPG inside the physics at 10 kHz; the action is added to it.
      cpg_params: CPGParams, a dict of overrides or a preset name (default Taga's values).
      init_noise: std (rad, <= 0.2) of a perturbation of the initial limb angles (0 = the
        paper's deterministic initial state).
      time_limit: episode length (s).
      random: seed or RandomState for the perturbation.
      environment_kwargs: passed to control.Environment.
    """
    config = _make_config(0.0, 0.0, DEFAULT_SEED, u0, mass_scale, torque_limit, cpg, cpg_params)
    return _environment(config, time_limit, random, init_noise, environment_kwargs)


@SUITE.add()
def ramp(ramp_deg=_DEFAULT_RAMP_DEG, u0=None, mass_scale=1.0,
         torque_limit=_DEFAULT_TORQUE_LIMIT, cpg=False, cpg_params=None, init_noise=0.0,
         time_limit=_DEFAULT_TIME_LIMIT, random=None, environment_kwargs=None):  # fmt: skip
    """Returns the Ramp task: a slope of ``ramp_deg`` degrees (positive uphill, |r| <= 30),
    made by tilting gravity in the robot frame. Other arguments as :func:`walk`."""
    config = _make_config(ramp_deg, 0.0, DEFAULT_SEED, u0, mass_scale, torque_limit, cpg,
                          cpg_params)  # fmt: skip
    return _environment(config, time_limit, random, init_noise, environment_kwargs)


@SUITE.add()
def rough(roughness=_DEFAULT_ROUGHNESS, terrain_seed=DEFAULT_SEED, ramp_deg=0.0, u0=None,
          mass_scale=1.0, torque_limit=_DEFAULT_TORQUE_LIMIT, cpg=False, cpg_params=None,
          init_noise=0.0, time_limit=_DEFAULT_TIME_LIMIT, random=None,
          environment_kwargs=None):  # fmt: skip
    """Returns the Rough task: cells 0.1 m wide of height ``roughness`` x N(0, 1) from the
    fixed numbers of ``terrain_seed`` (biped_mj.physics.terrain; a heightfield shows them), optionally
    on a ramp. Other arguments as :func:`walk`."""
    config = _make_config(ramp_deg, roughness, terrain_seed, u0, mass_scale, torque_limit, cpg,
                          cpg_params)  # fmt: skip
    return _environment(config, time_limit, random, init_noise, environment_kwargs)


class Walk(base.Task):
    """Walk forward along the (possibly sloped, possibly rough) surface without falling.

    Reward (in [0, 1], dm_control style): ``upright * move`` with ``upright`` = 1 while the hip
    is at least 0.6 m above the terrain under it (the success test's bound; 0 below) and
    ``move = rewards.tolerance(hip_speed, bounds=(0.6, inf), margin=0.6, value_at_margin=0,
    sigmoid='linear')``: 0 at or below standstill, rising linearly to 1 at the paper's minimum
    mean speed 0.6 m/s. Termination: when the success test's fall criteria trip (hip below
    0.6 m above the terrain, a foot above the hip, a jump above 0.2 m, a non-finite or unstable
    state; checked every 1 ms inside the physics) ``get_termination`` returns 0.0 (discount 0).
    """

    def __init__(self, config: BipedConfig, init_noise: float = 0.0, random=None):
        self._config = config
        self._init_noise = _finite("init_noise", init_noise, 0.0, 0.2)
        super().__init__(random=random)

    @property
    def config(self) -> BipedConfig:
        return self._config

    @property
    def cpg(self) -> bool:
        """True when the physics runs the CPG (the action is a residual)."""
        return self._config.cpg is not None

    def action_spec(self, physics):
        lim = self._config.torque_limit
        lim = mujoco.wrapper.mjbindings.constants.mjMAXVAL if lim == _INF else lim
        return specs.BoundedArray(
            shape=(6,), dtype=float, minimum=np.full(6, -lim), maximum=np.full(6, lim),
            name="\t".join(TORQUE_NAMES),
        )  # fmt: skip

    def initialize_episode(self, physics):
        """The paper's initial state (keyframe ``home``), at rest, CPG state 0.

        Every anchor starts at its foot, as in both engines (a foot that starts below a rough
        cell is then anchored where it starts).

        With ``init_noise`` > 0 the four limb angles get N(0, init_noise) noise (rad) from
        ``self.random`` and the hip is raised, if needed, so that no foot starts below the
        terrain. The paper's episodes are deterministic (``init_noise`` = 0, the default).
        """
        physics.reset(keyframe_id=physics.model.key("home").id)
        # the state from biped_mj.physics.params (the keyframe's theta2 is 1 ulp off 0.57 pi)
        x1, x2, t1, t2, t3, t4 = initial_q().tolist()
        physics.data.qpos[:] = [x1, x2, t1, t3 - t1, t2, t4 - t2]
        if self._init_noise > 0:
            d = physics.data
            dq = self.random.normal(0.0, self._init_noise, size=4)
            d.qpos[2] += dq[0]  # theta1
            d.qpos[4] += dq[1]  # theta2
            d.qpos[3] += dq[2] - dq[0]  # theta3 - theta1 keeps theta3 + its noise
            d.qpos[5] += dq[3] - dq[1]
            p = physics.foot_positions()
            gap = min(p[j, 1] - physics.terrain_height(p[j, 0]) for j in range(2))
            if gap < 1e-3:
                d.qpos[1] += 1e-3 - gap
        physics.forward()
        p = physics.foot_positions()
        physics.data.mocap_pos[:, 0] = p[:, 0]
        physics.data.mocap_pos[:, 2] = p[:, 1]
        super().initialize_episode(physics)

    def get_observation(self, physics):
        """What the paper's controllers read, each a fresh float64 array."""
        obs = collections.OrderedDict()
        obs["limb_angles"] = physics.limb_angles()
        obs["velocities"] = physics.velocities14()
        obs["feedback"] = physics.feedback()
        obs["contact"] = physics.contact()
        obs["hip_height"] = np.array([physics.hip_height()])
        obs["hip_speed"] = np.array([physics.hip_speed()])
        obs["u0"] = np.array([self._config.u0])
        obs["ramp_deg"] = np.array([self._config.ramp_deg])
        return obs

    def get_reward(self, physics):
        upright = float(physics.hip_height() >= self._config.criteria.min_hip_height)
        move = rewards.tolerance(
            physics.hip_speed(), bounds=(_WALK_SPEED, _INF), margin=_WALK_SPEED,
            value_at_margin=0.0, sigmoid="linear",
        )  # fmt: skip
        return float(upright * move)

    def get_termination(self, physics):
        if physics.fall_reason() is not None:
            return 0.0
        return None

    def after_step(self, physics):
        """Colours the hip by the reward when ``visualize_reward`` is on."""
        if self._visualize_reward:
            reward = float(np.clip(self.get_reward(physics), 0.0, 1.0))
            blend = reward**4
            rgba = blend * np.array(_HIP_HIGHLIGHT) + (1.0 - blend) * np.array(_HIP_RGBA)
            physics.named.model.mat_rgba["hip"] = rgba


# ---------------------------------------------------------------------------------- CPG policy


def cpg_policy(env, params: _cpg.CPGParams | None = None):
    """A policy ``time_step -> action`` that drives ``env`` with biped_mj's CPG.

    * ``cpg=True`` env (the paper's CPG): the physics already runs the CPG at every 1e-4 s
      step, exactly as :meth:`MujocoEngine.step_cpg` does; the policy returns a zero residual.
      ``params`` must be None or the env's own CPG parameters.
    * plain env: an approximation at the control rate. At each control step the CPG (state kept
      by the policy, reset on the first time step) is integrated over the 0.01 s in 100 RK4
      steps of 1e-4 s with the feedback of the step-start state held (limb angles, shank rates,
      h(Fg2), h(Fg4)), and the mean of its torques is returned, to be held by the env. The
      loop through the ground contact closes only at 100 Hz, so this is a different controller
      from the paper's CPG and its trajectory differs (in a check on the level at u0 = 4 it
      walked 5 s, on another path than the physics-rate CPG).
    """
    task = env.task
    if getattr(task, "cpg", False):
        if params is not None and params != task.config.cpg:
            raise ValueError("this env runs its own CPG: build it with cpg_params instead")
        zero = np.zeros(env.action_spec().shape)
        return lambda time_step: zero.copy()
    config = task.config
    params = params or config.feedback_params
    fast = _FastCPG(params, config.options)
    dt = env.physics.timestep()
    n_sub = int(round(env.control_timestep() / dt))
    state = {"z": np.zeros(24)}

    def policy(time_step):
        if time_step.first():
            state["z"] = np.zeros(24)
        physics = env.physics
        theta = tuple(physics.limb_angles().tolist())
        w3, w4 = physics.limb_rates()[2:].tolist()
        fg = physics.ground_forces()
        z = state["z"]
        total = np.zeros(6)
        for _ in range(n_sub):
            z, tr = fast.step(z, theta, w3, w4, fg[1], fg[3], dt)
            total += tr
        state["z"] = z
        return total / n_sub

    return policy
