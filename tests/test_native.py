"""MuJoCo's own physics loop with the biped's control callback (biped_mj.suite.native) against
the engine: the CPG and a trained pipeline walk the same path as simulate(MujocoEngine).

The callback runs the engine's compiled step rules (``Physics.prepare_step``) and MuJoCo's loop
takes the step, RK4 calling the callback at every stage. With the CPG and with held torques
the trajectories are the engine's to the last bit over 1 s; with a trained network q is held to
1e-9, qd to 1e-7 (measured: the same bits here too, but a network's float32 arithmetic is only
promised to repeat for the same batch shape, docs/architecture.md).
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from biped_mj import suite
from biped_mj.control.cpg import CPG, CPGParams
from biped_mj.control.pipelines import make_factory
from biped_mj.errors import BipedError
from biped_mj.experiments.simulate import ConstantController, simulate
from biped_mj.physics.config import RunConfig
from biped_mj.physics.mujoco_engine import MujocoEngine
from biped_mj.physics.params import DT
from biped_mj.suite import native

SECONDS = 1.0
STEPS = int(round(SECONDS / DT))
SAMPLE = 100  # physics steps between compared samples (10 ms)
TORQUE_NET = Path(__file__).resolve().parents[1] / "checkpoints" / "torque.pt"


def native_run(config, controller=None):
    """mj_step by hand (as MuJoCo's viewer does) with the callback installed: q, qd samples."""
    physics = native.ready_physics(config)
    m, d = physics.model.ptr, physics.data.ptr
    qs, qds = [], []
    with native.NativeControl(physics, controller) as cb:
        for k in range(1, STEPS + 1):
            mujoco.mj_step(m, d)
            if k % SAMPLE == 0:
                q, qd = physics.generalized()
                qs.append(q)
                qds.append(qd)
    assert mujoco.get_mjcb_control() is None  # uninstalled
    assert cb.steps == STEPS  # one preparation per physics step, none per RK4 stage
    return np.array(qs), np.array(qds), physics


def engine_run(run: RunConfig, controller):
    engine = MujocoEngine(1, nthread=1, ramp_deg=run.ramp_deg, torque_limit=run.torque_limit)
    res = simulate(engine, controller, SECONDS, record_every=SAMPLE, stop_failed=False)
    arr = res.recording.arrays()
    return arr["q"][1:, 0], arr["qd"][1:, 0], res.success


def test_cpg_callback_walks_like_the_engine():
    env = suite.load("taga_biped", "walk",
                     task_kwargs={"cpg": True, "u0": 4.5, "torque_limit": math.inf})  # fmt: skip
    q, qd, physics = native_run(env.task.config)
    cpg = CPG(CPGParams(u0=4.5), n=1)
    cpg.physics_rate = True
    q_eng, qd_eng, success = engine_run(RunConfig(u0=4.5), cpg)
    assert q.shape == q_eng.shape == (STEPS // SAMPLE, 6)
    assert q[-1, 0] > 0.5  # it walked, more than half a metre in 1 s
    np.testing.assert_array_equal(q, q_eng)
    np.testing.assert_array_equal(qd, qd_eng)
    assert physics.fall_reason() is None and bool(success.success[0])


def test_discrete_controller_on_a_ramp():
    """A held-torque controller at 100 Hz, on a 3 degree ramp: the control-period path."""
    env = suite.load("taga_biped", "ramp", task_kwargs={"ramp_deg": 3.0, "torque_limit": 40.0})
    torques = np.array([30.0, -30.0, 10.0, -10.0, 50.0, 0.0])  # Tr5 clipped to 40 N m
    q, qd, _ = native_run(env.task.config, ConstantController(torques))
    q_eng, qd_eng, _ = engine_run(RunConfig(ramp_deg=3.0, torque_limit=40.0),
                                  ConstantController(torques))  # fmt: skip
    np.testing.assert_array_equal(q, q_eng)
    np.testing.assert_array_equal(qd, qd_eng)


@pytest.mark.skipif(not TORQUE_NET.is_file(), reason="no trained torque network")
def test_trained_pipeline_callback_walks_like_the_engine():
    run = RunConfig(u0=4.5)
    make = make_factory("torque", TORQUE_NET)
    env = suite.load("taga_biped", "walk", task_kwargs={"u0": 4.5, "torque_limit": math.inf})
    q, qd, _ = native_run(env.task.config, make([run]))
    q_eng, qd_eng, _ = engine_run(run, make([run]))
    assert q[-1, 0] > 0.3
    np.testing.assert_allclose(q, q_eng, rtol=0, atol=1e-9)
    np.testing.assert_allclose(qd, qd_eng, rtol=0, atol=1e-7)


def test_step_starts_and_repeated_forward():
    """RK4 calls the callback 4 times per step; a paused viewer's mj_forward changes nothing."""
    env = suite.load("taga_biped", "walk", task_kwargs={"cpg": True, "u0": 4.5})
    physics = native.ready_physics(env.task.config)
    m, d = physics.model.ptr, physics.data.ptr
    cb = native.NativeControl(physics)
    calls = []
    with cb:
        original = cb.is_step_start
        cb.is_step_start = lambda t: calls.append(t) or original(t)  # type: ignore[method-assign]
        for _ in range(3):
            mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)  # paused: the first forward prepares the next step
        u = physics.cpg_state()[0].copy()
        for _ in range(4):  # ... and the viewer's further forwards on that state change nothing
            mujoco.mj_forward(m, d)
        np.testing.assert_array_equal(physics.cpg_state()[0], u)
        mujoco.mj_step(m, d)  # running again: that step is not prepared twice
    assert len(calls) == 3 * 4 + 5 + 4 and cb.steps == 4
    np.testing.assert_allclose(calls[:4], [0.0, DT / 2, DT / 2, DT], atol=1e-15)


def test_refuses_a_controller_beside_the_cpg():
    env = suite.load("taga_biped", "walk", task_kwargs={"cpg": True})
    physics = native.ready_physics(env.task.config)
    with pytest.raises(ValueError, match="runs the CPG itself"):
        native.NativeControl(physics, ConstantController(np.zeros(6)))


@pytest.mark.parametrize("task, kwargs, camera", [
    ("walk", {"cpg": True, "u0": 4.5}, "side"),
    ("ramp", {"ramp_deg": 3.0}, "slope"),
])  # fmt: skip
def test_viewer_opens_on_the_tracking_camera(monkeypatch, capsys, task, kwargs, camera):
    """MuJoCo's viewer aims its camera at the model's default camera (vis.global.cameraid) when
    it loads a model under a file name, never for ``launch(model, data)`` (no name: it opened on
    the free camera, aimed at the floor). native.launch gives it a loader; MuJoCo's own model
    loading (mujoco.viewer._reload) is run here on it, against a stand-in for the window, to
    check what the viewer receives: the physics' model, named, its default camera the tracking
    one, with the control callback installed."""
    import mujoco.viewer

    from biped_mj.suite import display

    loaded: dict = {}

    class Simulate:  # the calls mujoco.viewer._reload makes on its simulate object
        load_error = ""

        def load_message(self, message):
            pass

        def load_message_clear(self):
            pass

        def load(self, m, d, path):
            loaded.update(m=m, d=d, path=path, callback=mujoco.get_mjcb_control())

    def launch(model=None, data=None, *, loader=None, **kw):  # mujoco.viewer.launch's start
        if loader is None:  # launch(model, data): its internal loader, with no file name
            loader = lambda: (model, data)  # noqa: E731
        mujoco.viewer._reload(Simulate(), loader)

    monkeypatch.setattr(mujoco.viewer, "launch", launch)
    monkeypatch.setattr(display, "display_problem", lambda: None)  # as with a display
    env = suite.load("taga_biped", task, task_kwargs=kwargs)
    native.launch(env.task.config)
    m = loaded["m"]
    assert loaded["path"] == native.MODEL_NAME  # a name: simulate aligns the view on load
    assert m.vis.global_.cameraid == m.camera(camera).id  # ... to the tracking camera
    callback = loaded["callback"]
    assert isinstance(callback, native.NativeControl) and callback.model is m
    assert loaded["d"] is callback.data
    assert mujoco.get_mjcb_control() is None  # uninstalled when the viewer closes
    assert "opens on the one following the robot" in capsys.readouterr().out
    # another camera by name, and a name the model does not have
    other = "slope" if camera == "side" else "side"
    native.launch(env.task.config, camera=other)
    assert loaded["m"].vis.global_.cameraid == loaded["m"].camera(other).id
    with pytest.raises(BipedError, match="no camera 'nope' .*side"):
        native.launch(env.task.config, camera="nope")
