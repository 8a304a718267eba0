"""``biped-mj view`` and ``biped-mj rerun`` with several trajectories, through the CLI.

The viewers themselves need a display; here ``view`` refuses without one (one line, exit 2;
the same for ``python -m biped_mj.suite``: tests/test_suite.py) and the viewer launchers are
replaced by recorders to check what they would open: the task, the camera, and a policy whose
first action is the controller's own.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import rerun as rr

from biped_mj.cli import main
from biped_mj.suite import display, native, viewer

TORQUE_NET = Path(__file__).resolve().parents[1] / "checkpoints" / "torque.pt"


@pytest.mark.parametrize("native_flag", [[], ["--native"]])
def test_view_needs_a_display(monkeypatch, capsys, native_flag):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", "--u0", "4.5", *native_flag]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "need a display (DISPLAY is not set)" in err


@pytest.fixture
def opened(monkeypatch):
    monkeypatch.setenv("DISPLAY", ":99")
    monkeypatch.setattr(display, "display_problem", lambda: None)  # no X server at :99
    seen: dict = {}

    def dm(env, policy, camera=None):
        seen.update(kind="dm_control", env=env, policy=policy, camera=camera)

    def mj(config, controller=None, camera="side"):
        seen.update(kind="native", config=config, controller=controller, camera=camera)

    monkeypatch.setattr(viewer, "launch", dm)
    monkeypatch.setattr(native, "launch", mj)
    return seen


def test_view_cpg_on_a_ramp(opened):
    assert main(["view", "--u0", "4.5", "--ramp", "3"]) == 0
    env = opened["env"]
    assert env.task.cpg and env.task.config.run.ramp_deg == 3.0 and env.task.config.run.u0 == 4.5
    assert math.isinf(env.task.config.run.torque_limit)  # the CLI's default (and the suite's)
    assert viewer.tracking_camera(env) == "slope"
    assert np.all(opened["policy"](env.reset()) == 0.0)  # the CPG runs inside the physics


@pytest.mark.skipif(not TORQUE_NET.is_file(), reason="no trained torque network")
def test_view_a_trained_pipeline(opened, capsys):
    argv = ["view", "--controller", "torque", "--checkpoint", str(TORQUE_NET), "--u0", "4.5"]
    assert main(argv) == 0
    assert "torque: " in capsys.readouterr().out  # names the network it loaded
    env = opened["env"]
    assert not env.task.cpg and env.control_timestep() == pytest.approx(0.01)
    ts = env.reset()
    action = opened["policy"](ts)
    from biped_mj.control.pipelines import make_factory
    from biped_mj.physics.config import RunConfig

    want = make_factory("torque", TORQUE_NET)([RunConfig(u0=4.5)])(native.observation(env.physics))
    np.testing.assert_allclose(action, want[0], rtol=0, atol=1e-12)
    # --native: MuJoCo's viewer gets the same configuration and a fresh controller
    assert main([*argv, "--native"]) == 0
    assert opened["kind"] == "native" and opened["config"].cpg is False
    assert opened["controller"].control_dt == pytest.approx(0.01)
    assert opened["camera"] is None  # native.launch opens on the tracking camera
    assert native.tracking_camera(opened["config"]) == "side"


def test_rerun_two_trajectories(tmp_path, capsys):
    a, b = tmp_path / "cpg.npz", tmp_path / "zero.npz"
    assert main(["rollout", "--seconds", "0.05", "-o", str(a)]) == 0
    assert main(["rollout", "--seconds", "0.05", "--controller", "zero", "-o", str(b)]) == 0
    out = tmp_path / "both.rrd"
    assert main(["rerun", str(a), str(b), "-o", str(out)]) == 0
    assert "cpg, zero" in capsys.readouterr().out
    roots = {c.entity_path.split("/")[1] for c in rr.chunk.RrdReader(out).stream()}
    assert {"cpg", "zero"} <= roots
    assert main(["rerun", str(a), str(b), "--label", "x", "-o", str(out)]) == 2
