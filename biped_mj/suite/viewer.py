"""dm_control's interactive viewer on a taga_biped task, as a first-time user needs it.

:func:`launch` opens the viewer *running* (dm_control's starts paused) on the tracking camera
(``side``, or ``slope`` on a ramp: both follow the hip; dm_control's starts on the free camera,
from which the robot walks out of sight within 2 s) and prints the keys that matter.
:func:`controller_policy` drives the env with any discrete controller of biped_mj (the trained
pipelines of :mod:`biped_mj.control.pipelines`, constant torques): every control step it builds
the step-start :class:`~biped_mj.physics.observation.Observation` (as the engines do,
:func:`biped_mj.suite.native.observation`) and returns the controller's torques; a new episode
gets a fresh controller (recurrent state zero).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from biped_mj.suite import native
from biped_mj.suite.display import require_display
from biped_mj.suite.native import observation

__all__ = ["KEYS", "controller_policy", "launch", "tracking_camera"]

#: the keys of dm_control's viewer that a first-time user needs
KEYS = (
    "dm_control viewer: Space pause/run; [ ] cycle cameras (it opens on the tracking camera; "
    "Esc: free camera, then Ctrl+A zooms to the scene); Backspace restart the episode; "
    "Right arrow one step while paused; - / = slower / faster; F1 help, F2 status"
)


def tracking_camera(env: Any) -> str:
    """The camera that follows the robot: ``slope`` (world view) on a ramp, else ``side``
    (:func:`biped_mj.suite.native.tracking_camera`, the same for both viewers)."""
    return native.tracking_camera(env.task.config)


def controller_policy(env: Any, make: Callable[[], Any]) -> Callable[[Any], np.ndarray]:
    """A policy ``time_step -> Tr1..Tr6`` (N m) from a controller factory ``make()`` (a
    discrete controller over batched Observations, one row here). The env's control step
    must be the controller's ``control_dt``."""
    state: dict[str, Any] = {"ctrl": None}

    def policy(time_step) -> np.ndarray:
        if time_step.first() or state["ctrl"] is None:
            state["ctrl"] = make()
        tr = np.asarray(state["ctrl"](observation(env.physics)), dtype=float)
        return tr.reshape(6)

    return policy


def launch(env: Any, policy: Callable[[Any], np.ndarray] | None, camera: str | None = None,
           title: str = "biped-mj", width: int = 1280, height: int = 720) -> None:  # fmt: skip
    """Open dm_control's viewer on ``env`` (blocking; needs a display,
    :func:`~biped_mj.suite.display.require_display`), running, on ``camera`` (default
    :func:`tracking_camera`), after printing :data:`KEYS`."""
    require_display()
    cam = camera or tracking_camera(env)
    cam_id = native.camera_id(env.physics.model.ptr, cam)
    from dm_control.viewer import application  # imports GLFW's window code: after the checks

    class _TrackingApplication(application.Application):
        """dm_control's Application, switched to the tracking camera at every (re)load."""

        def _perform_deferred_reload(self, params):
            super()._perform_deferred_reload(params)
            select = getattr(self._viewer, "_camera_select", None)
            if select is not None:  # dm_control's CameraSelector: [ ] cycle from here
                select._camera_idx = cam_id
                select._commit_selection()

    app = _TrackingApplication(title=title, width=width, height=height)
    app._pause_subject.toggle()  # dm_control starts paused: start running
    print(KEYS, flush=True)
    app.launch(env, policy=policy)
