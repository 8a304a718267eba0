"""The biped's step logic as MuJoCo's control callback, for MuJoCo's own viewer (one simulation).

``python -m mujoco.viewer`` and :func:`mujoco.viewer.launch` run the physics loop themselves
(``mj_step`` per step), so the per-step work that :func:`biped_mj.experiments.simulate.simulate`
does around each step (controller, gates, anchors, ground) must happen inside ``mj_step``:
:class:`NativeControl` installs ``mjcb_control`` and, at the start of every physics step, runs
:meth:`biped_mj.suite.taga_biped.Physics.prepare_step` (the engine's compiled step rules without
MuJoCo's step, :func:`biped_mj.physics.fused_step.run_data` with ``prepare_only``: fall check,
touchdown anchors, hip-damping, knee-stop and ground gates at the step's predicted midpoint,
with the CPG its step, the torque limit and the ankle gate; the same code as ``Physics.step``
and :class:`~biped_mj.physics.mujoco_engine.MujocoEngine`). A discrete controller (the trained
pipelines of :mod:`biped_mj.control.pipelines`, or any ``control_dt`` controller) is called
every ``control_dt`` on the step-start :class:`~biped_mj.physics.observation.Observation`
(:meth:`Physics.observation`, the engine's own), and its torques held
(:meth:`Physics.set_control`).

Which calls are step starts. MuJoCo calls ``mjcb_control`` in every ``mj_forward``, and RK4
calls it again at each of its three later stages (times t + dt/2, t + dt/2, t + dt). The gates
of a step are decided once, from the step-start state, and held over the stages (as the
engines do), so a call is a step start when its time is on the step grid and the previous call
was not a half-step stage; a repeated call at an already prepared time (the viewer's
``mj_forward`` while paused) changes nothing. ``mj_forward`` computes positions and velocities
before it calls the callback, so after writing the anchors (mocap bodies) the callback redoes
those two stages (``mj_fwdPosition``, ``mj_fwdVelocity``) for the step's first RK4 stage.

Why the batches keep their step loop: ``mjcb_control`` is process-global (one callback for
every MjModel of the process) and ``mujoco.batch.Batch`` refuses Python callbacks, so
:class:`~biped_mj.physics.mujoco_engine.MujocoEngine` and the sweeps drive controllers from
:func:`~biped_mj.experiments.simulate.simulate`; this module is for the single-simulation case
of an interactive viewer.

:func:`launch` opens MuJoCo's viewer on the camera that follows the robot (``side``, or
``slope`` on a ramp), through a model loader (:func:`viewer_loader`: the viewer honours the
model's default camera only for a model it loads under a name), after
:func:`~biped_mj.suite.display.require_display`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import mujoco

from biped_mj.errors import BipedError
from biped_mj.physics.observation import Observation
from biped_mj.suite.display import require_display
from biped_mj.suite.taga_biped import BipedConfig, Physics, Walk, make_physics

__all__ = [
    "KEYS", "MODEL_NAME", "NativeControl", "camera_id", "launch", "observation",
    "ready_physics", "tracking_camera", "viewer_loader",
]  # fmt: skip

#: the keys of MuJoCo's viewer that a first-time user needs
KEYS = (
    "MuJoCo viewer: Space pause/run; Backspace reset, then 'Load key' home (Simulation panel) "
    "for the paper's initial state; [ ] cycle cameras (it opens on the one following the "
    "robot; Esc: free camera, Ctrl+A back to the robot); Tab / Shift+Tab hide the panels; "
    "F1 help"
)

#: the name under which MuJoCo's viewer loads the model (see :func:`viewer_loader`)
MODEL_NAME = "taga_biped"


def tracking_camera(config: BipedConfig) -> str:
    """The camera that follows the robot: ``slope`` (world view) on a ramp, else ``side``."""
    return "slope" if config.run.ramp_deg else "side"


def observation(physics: Physics) -> Observation:
    """The step-start observation of ``physics`` (one row), as ``MujocoEngine.observe`` makes
    it (:meth:`Physics.observation`)."""
    return physics.observation()


class NativeControl:
    """``mjcb_control`` for one :class:`~biped_mj.suite.taga_biped.Physics` (see the module
    docstring). Use as a context manager, or :meth:`install` / :meth:`uninstall`.

    Args:
        physics: the suite Physics whose model and data MuJoCo steps (its configuration's
            ``cpg`` runs inside the step, else ``controller`` drives).
        controller: a discrete controller (``control_dt``, ``__call__(obs) -> (1, 6)`` N m),
            e.g. a trained pipeline; None with a CPG configuration (or for zero torque).
    """

    def __init__(self, physics: Physics, controller: Any = None) -> None:
        config = physics.config
        if controller is not None and config.cpg:
            raise BipedError("this physics runs the CPG itself: give no controller, or build "
                             "it with cpg=False")  # fmt: skip
        if controller is not None and getattr(controller, "physics_rate", False):
            raise BipedError("a physics-rate controller runs inside the physics: configure the "
                             "physics with its CPG parameters instead")  # fmt: skip
        self.physics = physics
        self.model, self.data = physics.model.ptr, physics.data.ptr
        self.controller = controller
        self.dt = float(self.model.opt.timestep)
        self.every = (1 if controller is None else
                      max(1, int(round(controller.control_dt / self.dt))))  # fmt: skip
        self._last_call: float | None = None
        self._prepared: float | None = None
        self._previous = None
        self.steps = 0  #: physics steps prepared so far

    # ------------------------------------------------------------------ the callback
    def _on_grid(self, t: float) -> bool:
        r = t / self.dt
        return abs(r - round(r)) < 0.25

    def is_step_start(self, t: float) -> bool:
        """Whether a call at time ``t`` (s) starts a physics step (updates the call history)."""
        last, self._last_call = self._last_call, t
        if not self._on_grid(t):
            return False  # an RK4 mid-step stage
        if last is not None and not self._on_grid(last) and abs(t - last - 0.5 * self.dt) < (
            0.25 * self.dt
        ):
            return False  # RK4's last stage, at t + dt, right after a mid-step stage
        return True

    def __call__(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        if m is not self.model or d is not self.data:
            return  # the callback is process-global: leave other models alone
        t = float(d.time)
        if not self.is_step_start(t) or t == self._prepared:
            return
        self._prepared = t
        if self.controller is not None:
            k = int(round(t / self.dt))
            if k % self.every == 0:  # held (and clipped to the limit) from here
                self.physics.set_control(self.controller(self.physics.observation()))
        self.physics.prepare_step()
        # this mj_forward computed the positions before calling us: redo them with the
        # anchors (mocap) just written, or the step's first RK4 stage would see the old ones
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fwdVelocity(m, d)
        self.steps += 1

    # ------------------------------------------------------------------ installation
    def install(self) -> NativeControl:
        """Make this the process's ``mjcb_control`` (the previous one is restored later)."""
        self._previous = mujoco.get_mjcb_control()
        mujoco.set_mjcb_control(self)
        return self

    def uninstall(self) -> None:
        mujoco.set_mjcb_control(self._previous)
        self._previous = None

    def __enter__(self) -> NativeControl:
        return self.install()

    def __exit__(self, *exc: object) -> None:
        self.uninstall()


def ready_physics(config: BipedConfig) -> Physics:
    """A Physics of ``config`` at the paper's initial state (the task's episode start)."""
    physics = make_physics(config)
    Walk(config).initialize_episode(physics)
    return physics


def camera_id(model: mujoco.MjModel, name: str) -> int:
    """The id of the camera ``name`` of ``model``; :class:`BipedError` if it has none."""
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
    if cam < 0:
        names = [model.camera(i).name for i in range(model.ncam)]
        raise BipedError(f"the model has no camera {name!r} (cameras: {', '.join(names)})")
    return cam


def viewer_loader(physics: Physics, camera: str) -> Callable[[], tuple]:
    """The model loader for :func:`mujoco.viewer.launch` that opens it on ``camera``.

    MuJoCo's viewer (simulate) aims its camera at the model's default camera
    (``vis.global.cameraid``: a fixed camera when it names one, else the free camera) only when
    it loads a model under a new file name (simulate.cc, "align and scale view unless reloading
    the same file"), and ``launch(model, data)`` loads it under none: the viewer then opened on
    its default free camera, aimed at the floor, and the robot appeared only after ``]``. This
    loader sets the model's default camera to ``camera`` and returns ``physics``' own model and
    data (those the control callback acts on) under :data:`MODEL_NAME`, so the viewer opens on
    it. A reload (the viewer's "Reload") returns them again under the same name and keeps the
    user's camera.
    """
    m, d = physics.model.ptr, physics.data.ptr
    m.vis.global_.cameraid = camera_id(m, camera)  # MuJoCo's default camera for viewers

    def load() -> tuple[mujoco.MjModel, mujoco.MjData, str]:
        return m, d, MODEL_NAME

    return load


def launch(config: BipedConfig, controller: Any = None, camera: str | None = None) -> None:
    """Open MuJoCo's viewer (:func:`mujoco.viewer.launch`, blocking; needs a display,
    :func:`~biped_mj.suite.display.require_display`) on the biped of ``config``, walking with
    its CPG or ``controller``, on ``camera`` (default :func:`tracking_camera`)."""
    require_display()
    import mujoco.viewer

    physics = ready_physics(config)
    load = viewer_loader(physics, camera or tracking_camera(config))
    print(KEYS, flush=True)
    with NativeControl(physics, controller):
        mujoco.viewer.launch(loader=load)
