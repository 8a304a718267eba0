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
physics step (see :mod:`biped_mj.physics.mujoco_engine`). ``dm_control.mujoco.Physics.step(n)``
calls ``mj_step`` n times with no hook, so :meth:`Physics.step` is overridden: it runs the suite's
kernel (:class:`biped_mj.suite.kernel.Kernel`), which loops over single ``mj_step`` calls and,
before each, does exactly what :meth:`MujocoEngine.step` does for one simulation (anchors of the
feet above the terrain move to the feet; hip-damping factor, knee-stop gate, ground gates and the
sinking-damper gate decided at the step's predicted midpoint; the anchors written to the mocap
bodies), in scalar Python on one MjData (no NumPy on tiny arrays; see the kernel's docstring for
why it exists and what holds it to the engine). With ``legacy_step`` (dm_control's default) one
``mj_step1`` after the loop keeps the derived fields current, as dm_control does for RK4.
Warnings raise ``PhysicsError`` as in dm_control. The fall criteria are checked inside the loop
every ``kernel.CHECK_EVERY`` = 10 physics steps (1 ms, as
:func:`biped_mj.experiments.simulate.simulate`).

All episode state lives in MjData, so ``Physics.copy()``, pickling and ``get_state()`` /
``set_state()`` (whose state here is qpos, qvel, act, the anchors ``mocap_pos`` and
``userdata``) carry it. ``userdata`` = [CPG u (12), CPG v (12), held action (6), fall code, fall
time]; ``mj_resetData`` zeros it, which is the paper's initial CPG state.

The configuration travels with the model
----------------------------------------
Every model built here (:func:`make_physics`, :func:`get_model_and_assets`) carries its
:class:`BipedConfig` as JSON in an MJCF custom text element (:data:`CONFIG_TEXT`), and the
masses are scaled in the model itself. A Physics built by any dm_control route
(``Physics.from_xml_string(*get_model_and_assets(config))``, ``from_model``, copies, pickles)
reads the configuration back from there and checks it against the model (gravity = ramp,
heightfield = terrain, masses, lengths, gains): a model without it, or one that contradicts it,
raises ``ValueError`` instead of running with a default configuration.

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

Frames: the robot (slope) frame of :mod:`biped_mj.physics.params`; MuJoCo's x-z plane, z = the
paper's y. Ramps tilt gravity, ``opt.gravity = (-g sin r, 0, -g cos r)``; the camera ``slope`` is
turned by the ramp angle so that it shows the world view (a sloped floor, vertical gravity).
"""

from __future__ import annotations

import collections
import dataclasses
import json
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
from biped_mj.errors import BipedError
from biped_mj.experiments.success import DEFAULT_CRITERIA, REASONS, SuccessCriteria
from biped_mj.physics import ground as _ground
from biped_mj.physics.config import MAX_RAMP_DEG
from biped_mj.physics.geometry import feet_from_q, q_to_qpos, q_to_x, qpos_to_q
from biped_mj.physics.model import ACT, build_spec, heightfield_data, scale_masses
from biped_mj.physics.params import DT, TORQUE_NAMES, BodyParams, Options, initial_q
from biped_mj.physics.reference import gravity_components
from biped_mj.physics.terrain import DEFAULT_SEED, MAX_ROUGHNESS, Terrain
from biped_mj.suite import kernel as _kernel

_DEFAULT_TIME_LIMIT = 10.0  # s: the paper's runs
_CONTROL_TIMESTEP = 0.01  # s: 100 Hz, the paper's controller rate
_PHYSICS_TIMESTEP = DT  # s: 1e-4, the paper's 10 kHz
#: N m per joint: the action bounds, and the clip of the total torque. Taga's CPG exceeds it at
#: u0 >= ~7 (600-920 N m at u0 8-12): pass torque_limit=inf to reproduce the engines' CPG there.
_DEFAULT_TORQUE_LIMIT = 500.0
_DEFAULT_RAMP_DEG = 5.0  # degrees, positive uphill (the paper's grid spans -7..7)
_MAX_RAMP_DEG = MAX_RAMP_DEG  # degrees (biped_mj.physics.config's bound)
_DEFAULT_ROUGHNESS = 0.01  # m, one of the paper's multipliers
_MAX_ROUGHNESS = MAX_ROUGHNESS  # m (biped_mj.physics.terrain's bound)
_WALK_SPEED = 0.6  # m/s: the paper's minimum mean speed; the move reward is 1 above it

#: Name of the MJCF custom text element that carries the model's BipedConfig (JSON).
CONFIG_TEXT = "biped_mj_config"
_CONFIG_FORMAT = 1
#: Relative tolerance of the model-vs-config check: MuJoCo's XML keeps 6 significant digits.
_MODEL_RTOL = 1e-5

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


def config_to_json(config: BipedConfig) -> str:
    """The config as JSON (exact: floats are written by ``repr``); see :func:`config_from_json`."""
    return json.dumps({"format": _CONFIG_FORMAT, "config": dataclasses.asdict(config)},
                      sort_keys=True)  # fmt: skip


def config_from_json(text: str) -> BipedConfig:
    """The :class:`BipedConfig` written by :func:`config_to_json` (ValueError if it is not one)."""
    try:
        doc = json.loads(text)
        if doc.get("format") != _CONFIG_FORMAT:
            raise BipedError(f"format {doc.get('format')!r}, expected {_CONFIG_FORMAT}")
        d = dict(doc["config"])
        cpg = d.pop("cpg")
        config = BipedConfig(
            body=BodyParams(**d.pop("body")), options=Options(**d.pop("options")),
            terrain=Terrain(**d.pop("terrain")), criteria=SuccessCriteria(**d.pop("criteria")),
            cpg=None if cpg is None else _cpg.CPGParams.from_dict(cpg),
            feedback_params=_cpg.CPGParams.from_dict(d.pop("feedback_params")),
            ramp_deg=float(d.pop("ramp_deg")), mass_scale=float(d.pop("mass_scale")),
            torque_limit=float(d.pop("torque_limit")), u0=float(d.pop("u0")),
        )  # fmt: skip
        if d:
            raise BipedError(f"unknown field(s) {sorted(d)}")
    except (TypeError, KeyError, AttributeError, ValueError) as e:
        raise BipedError(f"not a taga_biped configuration ({CONFIG_TEXT}): {e}") from None
    return config


# ---------------------------------------------------------------------------------- model


def _spec(config: BipedConfig, scale: bool = True) -> mj.MjSpec:
    """The scene's MjSpec for a config: parameters, terrain heightfield, gravity, cameras, the
    config itself (custom text :data:`CONFIG_TEXT`) and, with ``scale``, the scaled masses."""
    spec = build_spec(config.body, config.options, config.terrain, "RK4", _PHYSICS_TIMESTEP)
    if scale:
        scale_masses(spec, config.mass_scale)
    gx, gz = gravity_components(config.ramp_deg, config.body.g)
    spec.option.gravity = [float(gx), 0.0, float(gz)]
    spec.nuserdata = _kernel.NUSERDATA
    spec.add_text(name=CONFIG_TEXT, data=config_to_json(config))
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

    The XML is ``models/scene.xml`` with the config's parameters and scaled masses written in
    and the config itself as the custom text :data:`CONFIG_TEXT` (``_spec(config).to_xml()``);
    its textures are builtin, so the assets dict is empty. ``Physics.from_xml_string(xml,
    assets)`` recovers the config from it. Note: MuJoCo writes numbers with 6 significant
    digits (e.g. the thigh inertia 0.145833 for 0.1458333...), so that route's dynamics agree
    with :func:`make_physics` (compiled from the spec, full precision) to about 1e-6 only; the
    tasks use :func:`make_physics`.
    """
    return _spec(config or BipedConfig()).to_xml(), {}


def make_physics(config: BipedConfig | None = None) -> Physics:
    """A configured :class:`Physics` compiled from the spec (exact parameters).

    The mass scale multiplies the compiled masses and inertias, as :class:`MujocoEngine` does
    (scaling the spec instead, as :func:`get_model_and_assets` must, gives the same masses but
    other compile-time constants, e.g. ``body_subtreemass``, and so dynamics that differ at the
    rounding level, ~1e-15).
    """
    config = config or BipedConfig()
    model = _spec(config, scale=False).compile()
    if config.mass_scale != 1.0:
        model.body_mass[:] *= config.mass_scale
        model.body_inertia[:] *= config.mass_scale
    physics = Physics.from_model(mujoco.wrapper.MjModel(model))
    physics.configure(config)
    return physics


def model_config(model) -> BipedConfig:
    """The :class:`BipedConfig` a model carries (custom text :data:`CONFIG_TEXT`).

    Args:
        model: a ``mujoco.MjModel`` or dm_control's wrapper of one.

    Raises:
        ValueError: the model carries none (it was not built by :func:`get_model_and_assets`
            or :func:`make_physics`) or it cannot be read.
    """
    m = getattr(model, "ptr", model)
    i = mj.mj_name2id(m, mj.mjtObj.mjOBJ_TEXT, CONFIG_TEXT)
    if i < 0:
        raise BipedError(
            f"this model carries no taga_biped configuration (no custom text {CONFIG_TEXT!r}): "
            "build it with get_model_and_assets(config) or make_physics(config); a Physics "
            "would otherwise run a default configuration that its model does not show"
        )
    a, n = int(m.text_adr[i]), int(m.text_size[i])
    return config_from_json(bytes(m.text_data[a : a + n]).rstrip(b"\x00").decode())


def check_model(model, config: BipedConfig) -> None:
    """Raise ValueError unless ``model`` is the scene of ``config``.

    Checked (to :data:`_MODEL_RTOL`, the XML's precision): userdata size, gravity (ramp),
    heightfield (terrain), masses and inertias (mass scale), lengths and passive/ground gains.
    """
    m = getattr(model, "ptr", model)
    if m.nuserdata < _kernel.NUSERDATA:
        raise BipedError(
            f"the model has nuserdata={m.nuserdata}; build it with "
            f"get_model_and_assets()/make_physics() ({_kernel.NUSERDATA} needed)"
        )
    b = config.body
    sb = b.scaled(config.mass_scale)
    gx, gz = gravity_components(config.ramp_deg, b.g)
    knee = [0.0, -b.kk, -b.bk] if config.options.knee == "spring" else [1.0, 0.0, 0.0]
    want = {
        "gravity (ramp_deg)": (m.opt.gravity, [gx, 0.0, gz]),
        "hip mass": (m.body("hip").mass, [sb.M]),
    }
    for side in ("r", "l"):
        th, sh = m.body(f"{side}_thigh"), m.body(f"{side}_shank")
        want.update({
            f"{side} thigh mass, inertia": ([th.mass[0], th.inertia[1]], [sb.m1, sb.I1]),
            f"{side} shank mass, inertia": ([sh.mass[0], sh.inertia[1]], [sb.m2, sb.I2]),
            f"{side} lengths l1, l2": ([sh.pos[0], m.site(f"{side}_foot").pos[0]], [b.l1, b.l2]),
            f"{side} ground gains": (m.actuator(f"{side}_ground_x").gainprm[1:3], [-b.kg, -b.bg]),
            f"{side} hip damping": (m.actuator(f"{side}_hip_damping").gainprm[2], -b.b1),
            f"{side} knee stop": (m.actuator(f"{side}_knee_stop").gainprm[:3], knee),
        })  # fmt: skip
    for what, (got, expected) in want.items():
        if not np.allclose(got, expected, rtol=_MODEL_RTOL, atol=1e-12):
            raise BipedError(
                f"the model does not match its taga_biped configuration: {what} is "
                f"{np.asarray(got).tolist()}, the configuration gives "
                f"{np.asarray(expected).tolist()}"
            )
    if config.terrain.flat:
        if m.nhfield:
            raise BipedError("the model has a terrain heightfield but its configuration is flat")
    else:
        if m.nhfield != 1:
            raise BipedError(
                f"the configuration has rough terrain {config.terrain} but the model has "
                f"{m.nhfield} heightfields"
            )
        data, _, span = heightfield_data(config.terrain)
        same = (m.hfield_data.size == data.size
                and np.isclose(m.hfield_size[0, 2], span, rtol=_MODEL_RTOL)
                and np.allclose(m.hfield_data, data.ravel(), rtol=0, atol=_MODEL_RTOL))  # fmt: skip
        if not same:
            raise BipedError(
                f"the model's heightfield is not the terrain of its configuration {config.terrain}"
            )


# ---------------------------------------------------------------------------------- physics


class Physics(mujoco.Physics):
    """Physics of the biped: named readers and the per-physics-step ground/passive update."""

    # ---------------------------------------------------------------- configuration
    def _reload_from_data(self, data):
        """Every dm_control route (constructors, copy, unpickling, reload_from_*) ends here: the
        configuration is read back from the model (ValueError if it carries none)."""
        super()._reload_from_data(data)
        self.configure(model_config(self.model))

    def configure(self, config: BipedConfig) -> None:
        """Attach a config (body lengths, terrain, CPG, limits) to this physics.

        Raises ValueError if the model is not the scene of ``config`` (:func:`check_model`).
        """
        check_model(self.model, config)
        self._config = config
        self._kernel = _kernel.Kernel(config.body, config.options, config.terrain,
                                      config.torque_limit, config.cpg, config.criteria)  # fmt: skip
        self._limit = config.torque_limit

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
        super().__setstate__(data)
        self.configure(config)

    # ---------------------------------------------------------------- terrain
    def terrain_height(self, x: float) -> float:
        """yg(x) (m): biped_mj.physics.terrain.height for one position, in scalar arithmetic."""
        return self._kernel.terrain_height(x)

    # ---------------------------------------------------------------- readers
    def generalized(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, qd), each (6,): [x1, x2, theta1..theta4] with absolute angles, and rates."""
        return qpos_to_q(self.data.qpos), qpos_to_q(self.data.qvel)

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
        """The 14 maximal velocities x1'..x14' (m/s, rad/s), biped_mj.physics.geometry.q_to_x."""
        q, qd = self.generalized()
        return q_to_x(q, qd, self._config.body)[1]

    def feet(self) -> tuple[np.ndarray, np.ndarray]:
        """Foot positions and velocities, each (2, 2) = [right, left] x [x, y]."""
        q, qd = self.generalized()
        return feet_from_q(q, qd, self._config.body)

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
        return np.array(self.data.userdata[_kernel.U]), np.array(self.data.userdata[_kernel.V])

    def action(self) -> np.ndarray:
        """The held action (6,) (N m): the torque, or the residual added to the CPG."""
        return np.array(self.data.userdata[_kernel.ACTION])

    def torques(self) -> np.ndarray:
        """Tr1..Tr6 (N m) applied in the last physics step."""
        return np.array(self.data.ctrl[ACT["torque"]])

    def fall_reason(self) -> str | None:
        """The first fall criterion that tripped this episode (a reason of
        biped_mj.experiments.success), or None."""
        code = int(self.data.userdata[_kernel.FALL_CODE])
        return REASONS[code] if code else None

    def fall_time(self) -> float:
        """Time (s) of the fall (NaN if none)."""
        return float(self.data.userdata[_kernel.FALL_TIME]) if self.fall_reason() else math.nan

    # ---------------------------------------------------------------- control
    def set_control(self, control):
        """Hold the action Tr1..Tr6 (N m), clipped to +-torque_limit, for the next steps."""
        a = np.asarray(control, dtype=float).reshape(-1)
        if a.shape != (6,):
            raise ValueError(f"the action must have 6 torques Tr1..Tr6, got shape {a.shape}")
        lim = self._limit
        if lim != _INF:
            a = np.clip(a, -lim, lim)
        self.data.userdata[_kernel.ACTION] = a
        if self._config.cpg is None:
            self.data.ctrl[:6] = a

    # ---------------------------------------------------------------- stepping
    def step(self, nstep: int = 1) -> None:
        """Advance by ``nstep`` physics steps, refreshing gates and anchors before each.

        Each step reproduces :meth:`MujocoEngine.step` (and ``step_cpg`` with ``cpg=True``)
        for one simulation; the fall criteria are checked every ``kernel.CHECK_EVERY`` steps
        (:meth:`biped_mj.suite.kernel.Kernel.run`).
        """
        with self.check_invalid_state():
            self._kernel.run(self.model.ptr, self.data.ptr, int(nstep))
            if self.legacy_step:
                mj.mj_step1(self.model.ptr, self.data.ptr)


# ---------------------------------------------------------------------------------- tasks


def _environment(config: BipedConfig, time_limit, random, init_noise, environment_kwargs):
    time_limit = _finite("time_limit", time_limit, positive=True, allow_inf=True)
    physics = make_physics(config)
    task = Walk(config, init_noise=init_noise, random=random)
    # environment_kwargs may set another control_timestep (a controller's own period)
    environment_kwargs = {"control_timestep": _CONTROL_TIMESTEP, **(environment_kwargs or {})}
    return control.Environment(physics, task, time_limit=time_limit, **environment_kwargs)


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
    fixed numbers of ``terrain_seed`` (biped_mj.physics.terrain; a heightfield shows them),
    optionally on a ramp. Other arguments as :func:`walk`."""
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
        if physics.config != self._config:
            raise BipedError(
                "the Physics and the task have different taga_biped configurations: build the "
                "physics from the task's config (make_physics(config) or "
                "get_model_and_assets(config))"
            )
        # the state from biped_mj.physics.params (the keyframe's theta2 is 1 ulp off 0.57 pi)
        physics.data.qpos[:] = q_to_qpos(initial_q())
        if self._init_noise > 0:
            d = physics.data
            dq = np.zeros(6)
            dq[2:] = self.random.normal(0.0, self._init_noise, size=4)  # theta1..theta4
            d.qpos[:] += q_to_qpos(dq)  # the map is linear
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
        obs["u0"] = np.array([physics.config.u0])
        obs["ramp_deg"] = np.array([physics.config.ramp_deg])  # the model's gravity (checked)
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
    fast = _kernel.FastCPG(params, config.options)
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
