"""Taga's planar biped as a dm_control suite domain (``taga_biped``): walk, ramp, rough.

Layout and conventions follow ``dm_control.suite.walker``: module constants, ``SUITE``,
``get_model_and_assets()``, task factories registered with ``@SUITE.add()`` that return a
``control.Environment``, a ``Physics(mujoco.Physics)`` subclass with named readers and a
``base.Task`` subclass (:class:`Walk`).

Physics rate and control rate
-----------------------------
The physics runs in one of the engines' physics modes (``physics``: ``exact``, the paper's RK4
at 1e-4 s, the default; ``fast``, implicitfast at 5e-4 s; :mod:`biped_mj.physics.config`); an
action is held over one control step of ``_CONTROL_TIMESTEP`` = 0.01 s (100 Hz, the paper's
controller rate), i.e. 100 physics steps in the exact mode. The ground (spring-damper with a
touchdown anchor), the hip damping and the knee stopper are gated actuators whose gates and
anchors must be refreshed before EVERY physics step (see
:mod:`biped_mj.physics.mujoco_engine`). ``dm_control.mujoco.Physics.step(n)`` calls ``mj_step``
n times with no hook, so :meth:`Physics.step` is overridden: it runs the MuJoCo engine's own
compiled step rules for one simulation, all n steps in one call
(:func:`biped_mj.physics.fused_step.run_data`: anchors, gates and held factors at the step's
predicted midpoint, the CPG, the torque limit and the ankle gate, then ``mj_step``; and the
success test's fall criteria every 1 ms, as :func:`biped_mj.experiments.simulate.simulate`
checks them), directly on this Physics' MjData, with no Python between the steps: the same
code as the engine's batches, so the same bits (to rounding with a mass scale, whose compiled
constants this model and the engine's Batch derive apart; ``tests/test_suite_step.py``). The readers
(feet, contact, ground forces, anchors, terrain height) are the same rules' observation
(:meth:`Physics.observation`, :func:`biped_mj.physics.step_kernel.observe`).
With ``legacy_step`` (dm_control's default) one ``mj_step1`` after the loop keeps the derived
fields current, as dm_control does for RK4. Warnings raise ``PhysicsError`` as in dm_control.

All episode state lives in MjData, so ``Physics.copy()``, pickling and ``get_state()`` /
``set_state()`` (whose state here is qpos, qvel, act, the anchors ``mocap_pos`` and
``userdata``) carry it. ``userdata`` = [CPG u (12), CPG v (12), held action (6), fall code, fall
time] (:data:`NUSERDATA`); ``mj_resetData`` zeros it, which is the paper's initial CPG state.

The configuration travels with the model
----------------------------------------
Every model built here (:func:`make_physics`, :func:`get_model_and_assets`) carries its
:class:`BipedConfig` as JSON in an MJCF custom text element (:data:`CONFIG_TEXT`), and the
masses are scaled in the model itself. A Physics built by any dm_control route
(``Physics.from_xml_string(*get_model_and_assets(config))``, ``from_model``, copies, pickles)
reads the configuration back from there and checks it against the model (gravity = ramp,
heightfield = terrain, masses, lengths, gains, integrator and step): a model without it, or one
that contradicts it, raises :class:`~biped_mj.errors.BipedError` (a ``ValueError``) instead of
running with a default configuration.

Actions and the CPG
-------------------
The action is the six joint torques Tr1..Tr6 (N m, the paper's order and sign), held over the
control step and clipped to +-``torque_limit`` (the configuration's, one number or six; default
inf, no limit: the paper's model has none, and the engines' default is the same). The action
spec's bounds are +-``torque_limit``; an infinite limit is written there as +-``mjMAXVAL``
(1e10), the finite stand-in dm_control's specs use, so an agent that needs a bounded action
space passes a finite ``torque_limit`` (e.g. 500 N m; Taga's CPG needs 600-920 N m at u0 8-12).

The CPG is a physics-rate controller: its neurons (tau = 25 ms) and its feedback (contact, shank
rates) need the state at every physics step. Design choice: a task option ``cpg=True`` makes
the Physics run biped_mj's CPG inside the physics loop, at every physics step, exactly as
:meth:`MujocoEngine.step_cpg` does (feedback at the predicted midpoint, RK4 on the neurons,
midpoint torque hold; the same compiled step); the action is then ADDED to the CPG's torques
(a residual; zero action = the paper's CPG; the sum is clipped to +-``torque_limit``). The CPG
state is in ``userdata``. :func:`cpg_policy` returns the matching zero-residual policy for such
an env. For a plain env (``cpg=False``) :func:`cpg_policy` runs the CPG at the control rate: it
integrates the neurons over each 0.01 s with the feedback of the step-start state held and
returns their mean torque -- an approximation (documented in the function) that does not
reproduce the paper's CPG gait.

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
from biped_mj.experiments.simulate import check_every_steps
from biped_mj.experiments.success import DEFAULT_CRITERIA, REASONS, SuccessCriteria
from biped_mj.physics import config as _config
from biped_mj.physics import fused_step, step_kernel
from biped_mj.physics.config import RunConfig, config_torque_limits
from biped_mj.physics.geometry import q_to_qpos, q_to_x, qpos_to_q
from biped_mj.physics.kernels.cpg import cpg_scratch
from biped_mj.physics.model import ACT, build_spec, heightfield_data, scale_masses
from biped_mj.physics.mujoco_engine import MIDPOINT
from biped_mj.physics.observation import Observation
from biped_mj.physics.params import TORQUE_NAMES, BodyParams, Options, initial_q
from biped_mj.physics.reference import gravity_components
from biped_mj.physics.terrain import DEFAULT_SEED, terrain_table

_DEFAULT_TIME_LIMIT = 10.0  # s: the paper's runs
_CONTROL_TIMESTEP = 0.01  # s: 100 Hz, the paper's controller rate
_DEFAULT_RAMP_DEG = 5.0  # degrees, positive uphill (the paper's grid spans -7..7)
_DEFAULT_ROUGHNESS = 0.01  # m, one of the paper's multipliers
_WALK_SPEED = 0.6  # m/s: the paper's minimum mean speed; the move reward is 1 above it

#: Name of the MJCF custom text element that carries the model's BipedConfig (JSON).
CONFIG_TEXT = "biped_mj_config"
_CONFIG_FORMAT = 2  # 2: the per-simulation fields in a RunConfig, the physics mode
#: Relative tolerance of the model-vs-config check: MuJoCo's XML keeps 6 significant digits.
_MODEL_RTOL = 1e-5

# userdata layout: the episode state that MjData carries besides qpos, qvel and the anchors
U, V, ACTION = slice(0, 12), slice(12, 24), slice(24, 30)  #: CPG u, v; held action (N m)
FALL = slice(30, 32)  #: [fall code (an index into REASONS, 0 = none yet), fall time (s)]
NUSERDATA = 32

_INF = math.inf
_HIP_RGBA = (0.25, 0.25, 0.25, 1.0)  # the model's hip material
_HIP_HIGHLIGHT = (0.1, 0.75, 0.2, 1.0)  # hip colour at reward 1 (visualize_reward)
_INTEGRATORS = {"RK4": mj.mjtIntegrator.mjINT_RK4, "Euler": mj.mjtIntegrator.mjINT_EULER,
                "implicitfast": mj.mjtIntegrator.mjINT_IMPLICITFAST}  # fmt: skip

SUITE = containers.TaggedTasks()


# ---------------------------------------------------------------------------------- config


@dataclass(frozen=True)
class BipedConfig:
    """What the Physics needs beyond the MjModel.

    ``run``: the per-simulation settings of the engines' configurations, defined and
    validated there (:class:`~biped_mj.physics.config.RunConfig`: u0, ramp_deg, roughness,
    terrain_seed, mass_scale, torque_limit; ``ramp_deg`` only labels the gravity already in the
    model). ``cpg``: the CPG runs inside the physics (the action is then a residual), else the
    action is the torque. ``cpg_params``: its parameters (also those of the ``feedback``
    observation and of :func:`cpg_policy`); their u0 is ``run.u0`` (set so here, one u0).
    ``physics``: the physics mode (integrator and step). Bad values raise
    :class:`~biped_mj.errors.BipedError`.
    """

    run: RunConfig = field(default_factory=RunConfig)
    cpg: bool = False
    cpg_params: _cpg.CPGParams = field(default_factory=_cpg.CPGParams)
    physics: _config.PhysicsMode = field(default_factory=_config.PhysicsMode)
    body: BodyParams = field(default_factory=BodyParams)
    options: Options = field(default_factory=Options)
    criteria: SuccessCriteria = DEFAULT_CRITERIA

    def __post_init__(self) -> None:
        for name, kind in (("run", RunConfig), ("cpg_params", _cpg.CPGParams),
                           ("physics", _config.PhysicsMode), ("body", BodyParams),
                           ("options", Options), ("criteria", SuccessCriteria)):  # fmt: skip
            if not isinstance(getattr(self, name), kind):
                raise BipedError(f"{name} must be a {kind.__name__}, got {getattr(self, name)!r}")
        if not isinstance(self.cpg, (bool, np.bool_)):
            raise BipedError(f"cpg must be True or False, got {self.cpg!r}")
        object.__setattr__(self, "cpg", bool(self.cpg))
        if self.cpg_params.u0 != self.run.u0:
            object.__setattr__(self, "cpg_params",
                               dataclasses.replace(self.cpg_params, u0=self.run.u0))  # fmt: skip


def _number(name: str, value, lo: float, hi: float, allow_inf: bool = False) -> float:
    """A task option that is not a RunConfig field (time_limit, init_noise), checked."""
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    v = float(value) if ok else math.nan
    if not (ok and (math.isfinite(v) or (allow_inf and v == _INF)) and lo <= v <= hi):
        raise BipedError(f"{name} must be a number in [{lo}, {hi}], got {value!r}")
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
    raise BipedError(
        f"cpg_params must be None, a CPGParams, a dict or a preset name, got {cpg_params!r}"
    )


def _physics_mode(physics) -> _config.PhysicsMode:
    if isinstance(physics, _config.PhysicsMode):
        return physics
    if isinstance(physics, str):
        return _config.PhysicsMode.named(physics)
    raise BipedError(f"physics must be a mode name {tuple(_config.PHYSICS_MODES)} or a "
                     f"biped_mj.physics.config.PhysicsMode, got {physics!r}")  # fmt: skip


def _make_config(ramp_deg=0.0, roughness=0.0, terrain_seed=DEFAULT_SEED, u0=None,
                 mass_scale=1.0, torque_limit=_INF, cpg=False, cpg_params=None,
                 physics="exact") -> BipedConfig:  # fmt: skip
    """The config of a task's options (validated by RunConfig and BipedConfig)."""
    params = _cpg_params(cpg_params)
    run = RunConfig(u0=params.u0 if u0 is None else u0, ramp_deg=ramp_deg, roughness=roughness,
                    terrain_seed=terrain_seed, mass_scale=mass_scale,
                    torque_limit=torque_limit)  # fmt: skip
    return BipedConfig(run=run, cpg=cpg, cpg_params=params, physics=_physics_mode(physics))


def config_to_json(config: BipedConfig) -> str:
    """The config as JSON (exact: floats are written by ``repr``); see :func:`config_from_json`."""
    return json.dumps({"format": _CONFIG_FORMAT, "config": dataclasses.asdict(config)},
                      sort_keys=True)  # fmt: skip


def config_from_json(text: str) -> BipedConfig:
    """The :class:`BipedConfig` written by :func:`config_to_json` (BipedError if it is not one)."""
    try:
        doc = json.loads(text)
        if doc.get("format") != _CONFIG_FORMAT:
            raise BipedError(f"format {doc.get('format')!r}, expected {_CONFIG_FORMAT}")
        d = dict(doc["config"])
        config = BipedConfig(
            run=RunConfig(**d.pop("run")), cpg=d.pop("cpg"),
            cpg_params=_cpg.CPGParams.from_dict(d.pop("cpg_params")),
            physics=_config.PhysicsMode(**d.pop("physics")), body=BodyParams(**d.pop("body")),
            options=Options(**d.pop("options")), criteria=SuccessCriteria(**d.pop("criteria")),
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
    mode = config.physics
    spec = build_spec(config.body, config.options, config.run.terrain, mode.integrator, mode.dt)
    if scale:
        scale_masses(spec, config.run.mass_scale)
    gx, gz = gravity_components(config.run.ramp_deg, config.body.g)
    spec.option.gravity = [float(gx), 0.0, float(gz)]
    spec.nuserdata = NUSERDATA
    spec.add_text(name=CONFIG_TEXT, data=config_to_json(config))
    for i, tex in enumerate(spec.textures):  # the scene's skybox texture has no name
        if not tex.name:
            tex.name = f"texture{i}"
    # world view of the slope: image x = world horizontal, image up = -gravity (robot frame)
    r = math.radians(config.run.ramp_deg)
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
    if config.run.mass_scale != 1.0:
        model.body_mass[:] *= config.run.mass_scale
        model.body_inertia[:] *= config.run.mass_scale
    physics = Physics.from_model(mujoco.wrapper.MjModel(model))
    physics.configure(config)
    return physics


def model_config(model) -> BipedConfig:
    """The :class:`BipedConfig` a model carries (custom text :data:`CONFIG_TEXT`).

    Args:
        model: a ``mujoco.MjModel`` or dm_control's wrapper of one.

    Raises:
        BipedError: the model carries none (it was not built by :func:`get_model_and_assets`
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
    """Raise BipedError unless ``model`` is the scene of ``config``.

    Checked (to :data:`_MODEL_RTOL`, the XML's precision): userdata size, integrator and
    physics step (physics mode), gravity (ramp), heightfield (terrain), masses and inertias
    (mass scale), lengths and passive/ground gains.
    """
    m = getattr(model, "ptr", model)
    if m.nuserdata < NUSERDATA:
        raise BipedError(
            f"the model has nuserdata={m.nuserdata}; build it with "
            f"get_model_and_assets()/make_physics() ({NUSERDATA} needed)"
        )
    mode = config.physics
    if m.opt.integrator != _INTEGRATORS[mode.integrator] or not math.isclose(
            m.opt.timestep, mode.dt, rel_tol=_MODEL_RTOL):  # fmt: skip
        raise BipedError(
            f"the model does not match its taga_biped configuration: integrator "
            f"{mj.mjtIntegrator(m.opt.integrator).name}, step {m.opt.timestep} s; the "
            f"configuration gives {mode.integrator}, {mode.dt} s"
        )
    b = config.body
    sb = b.scaled(config.run.mass_scale)
    gx, gz = gravity_components(config.run.ramp_deg, b.g)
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
    if config.run.terrain.flat:
        if m.nhfield:
            raise BipedError("the model has a terrain heightfield but its configuration is flat")
    else:
        if m.nhfield != 1:
            raise BipedError(
                f"the configuration has rough terrain {config.run.terrain} but the model has "
                f"{m.nhfield} heightfields"
            )
        data, _, span = heightfield_data(config.run.terrain)
        same = (m.hfield_data.size == data.size
                and np.isclose(m.hfield_size[0, 2], span, rtol=_MODEL_RTOL)
                and np.allclose(m.hfield_data, data.ravel(), rtol=0, atol=_MODEL_RTOL))  # fmt: skip
        if not same:
            raise BipedError(
                "the model's heightfield is not the terrain of its configuration "
                f"{config.run.terrain}"
            )


# ---------------------------------------------------------------------------------- physics


class Physics(mujoco.Physics):
    """Physics of the biped: named readers and the per-physics-step ground/passive update."""

    # ---------------------------------------------------------------- configuration
    def _reload_from_data(self, data):
        """Every dm_control route (constructors, copy, unpickling, reload_from_*) ends here: the
        configuration is read back from the model (BipedError if it carries none)."""
        super()._reload_from_data(data)
        self.configure(model_config(self.model))

    def configure(self, config: BipedConfig) -> None:
        """Attach a config (body lengths, terrain, CPG, limits) to this physics.

        Raises BipedError if the model is not the scene of ``config`` (:func:`check_model`).
        What the compiled step (:func:`biped_mj.physics.fused_step.run_data`) reads is made
        here once: the mjData's arrays as the one-row views it steps, the terrain table, the
        torque limits, the CPG's constants and scratch.
        """
        check_model(self.model, config)
        m, d = self.model.ptr, self.data.ptr
        fused_step.check_model(m, mj.mj_stateSize(m, fused_step.SPEC))
        self._config = config
        self._limit = config_torque_limits([config.run])  # (1, 6) N m
        self._clip = bool(np.isfinite(self._limit).any())
        flat = config.run.terrain.flat
        self._table = np.zeros((1, 1)) if flat else terrain_table([config.run.terrain])
        b, o = config.body, config.options
        self._geo = (flat, o.terrain == "linear", o.terrain_contact == "anchor", float(b.l1),
                     float(b.l2), float(b.kg), float(b.bg), float(b.kk), float(b.bk),
                     o.knee == "printed")  # fmt: skip
        self._plant = (self._clip, o.ankle_flight == "removed")
        if config.cpg:
            self._prm = _cpg.CPG(config.cpg_params, n=1, options=o).kernel_params()
        else:
            self._prm = fused_step.NO_CPG[3]
        self._u0 = np.array([config.run.u0])
        self._scratch = cpg_scratch()
        self._crit = config.criteria.kernel_params()
        self._ptrs = fused_step.data_pointers(m, d)
        ud = d.userdata
        self._rows = (d.qpos.reshape(1, -1), d.qvel.reshape(1, -1), d.ctrl.reshape(1, -1),
                      d.mocap_pos.reshape(1, -1, 3))  # fmt: skip
        self._ud = (ud[ACTION].reshape(1, 6), config.cpg, ud[U].reshape(1, 12),
                    ud[V].reshape(1, 12))  # fmt: skip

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
        """yg(x) (m) of this physics' terrain: the step rules' own reading
        (:func:`biped_mj.physics.step_kernel.height_at`)."""
        g = self._geo
        return float(step_kernel.height_at(self._table, 0, g[0], g[1], float(x)))

    def observation(self) -> Observation:
        """The step-start observation (one row), as ``MujocoEngine.observe`` makes it (the same
        compiled rule, :func:`biped_mj.physics.step_kernel.observe`): q, qd (absolute
        angles), feet, contact and ground forces Fg1..Fg4 with the anchors of the feet above
        the terrain refreshed (on a copy: the next step refreshes the model's)."""
        return self._observe()[0]

    def _observe(self) -> tuple[Observation, np.ndarray]:
        """:meth:`observation` and the refreshed anchors (2, 2) (m)."""
        q, qd = np.empty((1, 6)), np.empty((1, 6))
        p, v = np.empty((1, 2, 2)), np.empty((1, 2, 2))
        contact, fg = np.empty((1, 2), dtype=bool), np.empty((1, 4))
        anchor = np.array(self.data.mocap_pos[None, :2][..., [0, 2]])
        g, b = self._geo, self._config.body
        step_kernel.observe(self._rows[0], self._rows[1], _ROW0, anchor, self._table, g[0],
                            g[1], g[2], g[3], g[4], g[5], g[6], q, qd, p, v, contact,
                            fg)  # fmt: skip
        return Observation(float(self.data.time), q, qd, p, v, fg, contact, b), anchor[0]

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
        """Foot positions and velocities, each (2, 2) = [right, left] x [x, y] (m, m/s)."""
        obs = self.observation()
        return obs.feet[0], obs.feet_vel[0]

    def foot_positions(self) -> np.ndarray:
        """(2, 2) = [right, left] x [x, y] (m)."""
        return self.feet()[0]

    def anchors(self) -> np.ndarray:
        """(2, 2) touchdown anchors [right, left] x [x, y] (m), as the engines hold them now.

        A foot above the terrain carries its anchor along (the next physics step moves the
        mocap anchor to it), so its anchor reads as the foot position.
        """
        return self._observe()[1]

    def contact(self) -> np.ndarray:
        """(2,) 1.0 where the foot is below the terrain (the ground spring acts), else 0.0."""
        return self.observation().contact[0].astype(float)

    def ground_forces(self) -> np.ndarray:
        """Fg1..Fg4 (N): right foot x, y; left foot x, y, at the current state."""
        return self.observation().ground_force[0]

    def hip_height(self) -> float:
        """Hip height above the terrain under the hip, x2 - yg(x1) (m)."""
        return float(self.data.qpos[1] - self.terrain_height(float(self.data.qpos[0])))

    def hip_speed(self) -> float:
        """Forward hip velocity x1' (m/s, along the slope)."""
        return float(self.data.qvel[0])

    def feedback(self) -> np.ndarray:
        """Feed1..Feed12 of the CPG (biped_mj.control.cpg.feedback) at the current state."""
        obs = self.observation()
        stance = (obs.fg_vertical > 0.0).astype(float)
        c = self._config
        return _cpg.feedback(obs.theta, obs.qd[:, 4:], stance, c.cpg_params, c.options)[0]

    def cpg_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The internal CPG's (u, v), each (12,) (zeros unless cpg=True)."""
        return np.array(self.data.userdata[U]), np.array(self.data.userdata[V])

    def action(self) -> np.ndarray:
        """The held action (6,) (N m): the torque, or the residual added to the CPG."""
        return np.array(self.data.userdata[ACTION])

    def torques(self) -> np.ndarray:
        """Tr1..Tr6 (N m) applied in the last physics step."""
        return np.array(self.data.ctrl[ACT["torque"]])

    def fall_reason(self) -> str | None:
        """The first fall criterion that tripped this episode (a reason of
        biped_mj.experiments.success), or None."""
        code = int(self.data.userdata[FALL.start])
        return REASONS[code] if code else None

    def fall_time(self) -> float:
        """Time (s) of the fall (NaN if none)."""
        return float(self.data.userdata[FALL.start + 1]) if self.fall_reason() else math.nan

    # ---------------------------------------------------------------- control
    def set_control(self, control):
        """Hold the action Tr1..Tr6 (N m), clipped to +-torque_limit, for the next steps."""
        a = np.asarray(control, dtype=float).reshape(-1)
        if a.shape != (6,):
            raise BipedError(f"the action must have 6 torques Tr1..Tr6, got shape {a.shape}")
        if self._clip:
            a = np.clip(a, -self._limit[0], self._limit[0])
        self.data.userdata[ACTION] = a
        if not self._config.cpg:
            self.data.ctrl[ACT["torque"]] = a

    # ---------------------------------------------------------------- stepping
    def step(self, nstep: int = 1) -> None:
        """Advance by ``nstep`` physics steps, refreshing gates and anchors before each.

        Each step is :meth:`MujocoEngine.step` (``step_cpg`` with ``cpg=True``: the CPG's
        torques plus the held action) for one simulation, the fall criteria checked every 1 ms;
        all ``nstep`` steps are one compiled call on this MjData
        (:func:`biped_mj.physics.fused_step.run_data`), with MuJoCo's stage timers off as in
        the engine's loop (they only feed ``mjData.timer``).
        """
        with self.check_invalid_state():
            with fused_step.stage_timers_off():
                self._run(int(nstep), False)
            if self.legacy_step:
                mj.mj_step1(self.model.ptr, self.data.ptr)

    def prepare_step(self) -> None:
        """Everything of one physics step but MuJoCo's own (the fall check, anchors, gates,
        held factors and torques into ctrl and mocap; the CPG's state advanced): for a physics
        loop that calls ``mj_step`` itself (:mod:`biped_mj.suite.native`)."""
        self._run(1, True)

    def _run(self, nstep: int, prepare_only: bool) -> None:
        dt = float(self.model.ptr.opt.timestep)  # the model's own (a user may change it)
        action, use_cpg, u, v = self._ud
        fused_step.run_data(nstep, prepare_only, check_every_steps(dt), dt, self._ptrs,
                            fused_step.MJ_STEP, (*self._geo, MIDPOINT * dt), self._plant,
                            *self._rows, self._table, self._limit, action, use_cpg, u, v,
                            self._u0, self._prm, self._scratch, self._crit,
                            self.data.ptr.userdata[FALL])  # fmt: skip


_ROW0 = np.zeros(1, dtype=np.intp)  # the one row of a Physics' arrays


# ---------------------------------------------------------------------------------- tasks


def _environment(config: BipedConfig, time_limit, random, init_noise, environment_kwargs):
    time_limit = _number("time_limit", time_limit, 1e-9, _INF, allow_inf=True)
    physics = make_physics(config)
    task = Walk(config, init_noise=init_noise, random=random)
    # environment_kwargs may set another control_timestep (a controller's own period)
    environment_kwargs = {"control_timestep": _CONTROL_TIMESTEP, **(environment_kwargs or {})}
    return control.Environment(physics, task, time_limit=time_limit, **environment_kwargs)


@SUITE.add("benchmarking")
def walk(u0=None, mass_scale=1.0, torque_limit=_INF, cpg=False, cpg_params=None,
         physics="exact", init_noise=0.0, time_limit=_DEFAULT_TIME_LIMIT, random=None,
         environment_kwargs=None):  # fmt: skip
    """Returns the Walk task: level ground.

    Args:
      u0: CPG speed excitation (also an observation); None = cpg_params' u0 (the
        CPGParams default).
      mass_scale: factor on every mass and inertia (paper sec. 4.4).
      torque_limit: |torque| bound (N m) of the action (and of CPG + action): one number, or
        six (Tr1..Tr6); inf (the default, the paper's model) = none.
      cpg: run biped_mj's CPG inside the physics at every physics step; the action is added
        to it.
      cpg_params: CPGParams, a dict of overrides or a preset name (default Taga's values).
      physics: the physics mode, ``"exact"`` (RK4 at 1e-4 s, the paper's model) or ``"fast"``
        (implicitfast at 5e-4 s), or a :class:`biped_mj.physics.config.PhysicsMode`.
      init_noise: std (rad, <= 0.2) of a perturbation of the initial limb angles (0 = the
        paper's deterministic initial state).
      time_limit: episode length (s).
      random: seed or RandomState for the perturbation.
      environment_kwargs: passed to control.Environment.

    The per-simulation settings (u0, ramp_deg, roughness, terrain_seed, mass_scale,
    torque_limit) are those of :class:`biped_mj.physics.config.RunConfig`, checked there.
    """
    config = _make_config(0.0, 0.0, DEFAULT_SEED, u0, mass_scale, torque_limit, cpg, cpg_params,
                          physics)  # fmt: skip
    return _environment(config, time_limit, random, init_noise, environment_kwargs)


@SUITE.add()
def ramp(ramp_deg=_DEFAULT_RAMP_DEG, u0=None, mass_scale=1.0, torque_limit=_INF, cpg=False,
         cpg_params=None, physics="exact", init_noise=0.0, time_limit=_DEFAULT_TIME_LIMIT,
         random=None, environment_kwargs=None):  # fmt: skip
    """Returns the Ramp task: a slope of ``ramp_deg`` degrees (positive uphill, |r| <= 30),
    made by tilting gravity in the robot frame. Other arguments as :func:`walk`."""
    config = _make_config(ramp_deg, 0.0, DEFAULT_SEED, u0, mass_scale, torque_limit, cpg,
                          cpg_params, physics)  # fmt: skip
    return _environment(config, time_limit, random, init_noise, environment_kwargs)


@SUITE.add()
def rough(roughness=_DEFAULT_ROUGHNESS, terrain_seed=DEFAULT_SEED, ramp_deg=0.0, u0=None,
          mass_scale=1.0, torque_limit=_INF, cpg=False, cpg_params=None, physics="exact",
          init_noise=0.0, time_limit=_DEFAULT_TIME_LIMIT, random=None,
          environment_kwargs=None):  # fmt: skip
    """Returns the Rough task: cells 0.1 m wide of height ``roughness`` x N(0, 1) from the
    fixed numbers of ``terrain_seed`` (biped_mj.physics.terrain; a heightfield shows them),
    optionally on a ramp. Other arguments as :func:`walk`."""
    config = _make_config(ramp_deg, roughness, terrain_seed, u0, mass_scale, torque_limit, cpg,
                          cpg_params, physics)  # fmt: skip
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
        self._init_noise = _number("init_noise", init_noise, 0.0, 0.2)
        super().__init__(random=random)

    @property
    def config(self) -> BipedConfig:
        return self._config

    @property
    def cpg(self) -> bool:
        """True when the physics runs the CPG (the action is a residual)."""
        return self._config.cpg

    def action_spec(self, physics):
        """Tr1..Tr6 (N m) within +-torque_limit; an infinite limit is +-mjMAXVAL here (the
        finite stand-in of dm_control's specs; the physics clips nothing then)."""
        lim = config_torque_limits([self._config.run])[0]
        lim = np.where(np.isinf(lim), mujoco.wrapper.mjbindings.constants.mjMAXVAL, lim)
        return specs.BoundedArray(
            shape=(6,), dtype=float, minimum=-lim, maximum=lim, name="\t".join(TORQUE_NAMES),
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
        obs["u0"] = np.array([physics.config.run.u0])
        obs["ramp_deg"] = np.array([physics.config.run.ramp_deg])  # the model's gravity (checked)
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

    * ``cpg=True`` env (the paper's CPG): the physics already runs the CPG at every physics
      step, exactly as :meth:`MujocoEngine.step_cpg` does; the policy returns a zero residual.
      ``params`` must be None or the env's own CPG parameters.
    * plain env: an approximation at the control rate. At each control step the CPG
      (:class:`biped_mj.control.cpg.CPG`, state kept by the policy, reset on the first time
      step) is integrated over the 0.01 s in RK4 steps of the physics step (100 of 1e-4 s in
      the exact mode) with the feedback of the step-start state held (limb angles, shank rates,
      h(Fg2), h(Fg4)), and the mean of its torques is returned, to be held by the env. The
      loop through the ground contact closes only at 100 Hz, so this is a different controller
      from the paper's CPG and its trajectory differs (in a check on the level at u0 = 4 it
      walked 5 s, on another path than the physics-rate CPG).
    """
    task = env.task
    if getattr(task, "cpg", False):
        if params is not None and params != task.config.cpg_params:
            raise BipedError("this env runs its own CPG: build it with cpg_params instead")
        zero = np.zeros(env.action_spec().shape)
        return lambda time_step: zero.copy()
    config = task.config
    params = params or config.cpg_params
    cpg = _cpg.CPG(params, n=1, options=config.options)
    dt = env.physics.timestep()
    n_sub = int(round(env.control_timestep() / dt))

    def policy(time_step):
        if time_step.first():
            cpg.reset()
        obs = env.physics.observation()
        theta, omega, fg = obs.theta, obs.qd[:, 4:], obs.fg_vertical
        total = np.zeros(6)
        for _ in range(n_sub):
            total += cpg.step(theta, omega, fg, dt)[0]
        return total / n_sub

    return policy
