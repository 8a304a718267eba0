"""The shipped networks (``checkpoints/*.pt``): their selection records, and a short closed loop.

Each pipeline drives the robot for 0.5 s on level ground at u0 = 4.5 in MuJoCo: it must not
fall (hip above 0.8 m throughout, no failure but ``slow``, which 0.5 s from rest may be) and
must move forward. Each ``.pt`` has its selection record ``NAME.json`` beside it, naming the
same epoch and the file's SHA-256; the position network's record holds the PID it was selected
with, which ``nn+pid`` uses when no PID is given.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from biped_mj.control.pid import pid_settings_from_doc
from biped_mj.control.pipelines import LoadedNet, recorded_pid, selection_record
from biped_mj.experiments.rollout import RolloutSpec, run
from biped_mj.files import read_json
from biped_mj.physics.config import RunConfig

CKPT = Path(__file__).resolve().parent.parent / "checkpoints"
RECORDED_PID = {"kp": 4524.6, "ki": 519.6, "kd": 235.9, "rate_hz": 100.0, "reference": "hold"}
#: name -> (pipeline of its selection record, scenario of the network)
SHIPPED = {"torque": ("torque", "torque"), "position": ("nn+pid", "position"),
           "pid_replacement": ("nn+nn", "pid")}  # fmt: skip


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_selection_record_names_the_loaded_checkpoint(name) -> None:
    path = CKPT / f"{name}.pt"
    net = LoadedNet.load(path)
    rec_path, rec = selection_record(path)
    assert rec_path == CKPT / f"{name}.json"
    assert rec == json.loads(rec_path.read_text())
    assert rec["epoch"] == net.epoch > 0
    assert rec["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    pipeline, scenario = SHIPPED[name]
    assert rec["pipeline"] == pipeline and net.metadata.get("scenario") == scenario
    assert rec["selected_network"] == ("replacement" if name == "pid_replacement" else "checkpoint")
    for sc in rec["scores"].values():  # walks of n configurations
        assert 0 <= sc["walks"] <= sc["n"] and sc["rate"] == pytest.approx(sc["walks"] / sc["n"])


def test_recorded_pid_is_the_position_networks() -> None:
    rec = recorded_pid(CKPT / "position.pt")
    assert rec is not None
    path, settings = rec
    assert path == CKPT / "position.json"
    assert {k: settings[k] for k in RECORDED_PID} == RECORDED_PID
    # checkpoints/pid.json (plain keys) and the selection record give the same settings
    assert pid_settings_from_doc(read_json(CKPT / "pid.json")) == settings
    assert pid_settings_from_doc(read_json(CKPT / "position.json")) == settings
    # the other networks were not selected with a PID
    assert recorded_pid(CKPT / "torque.pt") is None
    assert recorded_pid(CKPT / "pid_replacement.pt") is None


def _pid_json():
    return pid_settings_from_doc(read_json(CKPT / "pid.json"))


@pytest.mark.parametrize(
    "controller, networks, pid",
    [
        ("torque", {"checkpoint": CKPT / "torque.pt"}, None),
        ("nn+pid", {"checkpoint": CKPT / "position.pt"}, _pid_json),
        ("nn+nn", {"checkpoint": CKPT / "position.pt",
                   "replacement": CKPT / "pid_replacement.pt"}, None),  # fmt: skip
    ],
)
def test_shipped_pipeline_walks_half_a_second(controller, networks, pid) -> None:
    spec = RolloutSpec(controller=controller, config=RunConfig(u0=4.5, ramp_deg=0.0),
                       seconds=0.5, every=50, pid=pid() if pid else None, **networks)  # fmt: skip
    traj, res = run(spec)
    hip_x, hip_y = traj["x"][:, 0], traj["x"][:, 1]
    assert traj["t"][-1] == pytest.approx(0.5)
    assert np.isfinite(traj["x"]).all()
    assert hip_y.min() > 0.8, f"{controller}: the hip fell to {hip_y.min():.3f} m"
    assert hip_x[-1] - hip_x[0] > 0.01, f"{controller}: hip moved {hip_x[-1] - hip_x[0]:.3f} m"
    r = res.success.to_records()[0]
    assert r["reason"] in ("ok", "slow"), r
    applied = traj["torque"][:-1]  # (the last row has no following step: NaN)
    assert np.isfinite(applied).all() and np.abs(applied).max() > 1.0  # the network drove it
    # the trajectory names the networks it loaded, with the epochs of their records
    meta = json.loads(str(traj["meta"]))["pipeline"]
    assert meta["controller"] == controller
    for key in ("checkpoint", "replacement"):
        if key in networks:
            rec = read_json(Path(networks[key]).with_suffix(".json"))
            assert meta[key]["epoch"] == rec["epoch"] and meta[key]["path"] == str(networks[key])
    if controller == "nn+pid":
        assert {k: meta["pid"][k] for k in RECORDED_PID} == RECORDED_PID


def test_cli_nn_pid_uses_the_recorded_pid(tmp_path, capsys) -> None:
    """Without --pid-json, ``nn+pid`` on a checkpoint with a selection record uses its PID."""
    from biped_mj.cli import main

    base = ["rollout", "--controller", "nn+pid", "--checkpoint", str(CKPT / "position.pt"),
            "--seconds", "0.05"]  # fmt: skip
    out = tmp_path / "x.npz"
    assert main([*base, "-o", str(out)]) == 0
    assert "selection record" in capsys.readouterr().err
    with np.load(out) as z:
        meta = json.loads(str(z["meta"]))
    assert meta["controller"] == "nn+pid" and meta["seconds"] == 0.05
    pid = meta["pipeline"]["pid"]
    assert pid["kp"] == 4524.6 and {k: pid[k] for k in RECORDED_PID} == RECORDED_PID
    assert meta["pipeline"]["checkpoint"]["epoch"] == read_json(CKPT / "position.json")["epoch"]
    # an explicit option still wins over the record
    out2 = tmp_path / "y.npz"
    assert main([*base, "--pid-gains", "2000,400,150", "-o", str(out2)]) == 0
    with np.load(out2) as z:
        pid2 = json.loads(str(z["meta"]))["pipeline"]["pid"]
    assert (pid2["kp"], pid2["ki"], pid2["kd"]) == (2000.0, 400.0, 150.0)
    assert pid2["rate_hz"] == 100.0 and pid2["reference"] == "hold"  # the rest from the record


def test_shipped_nn_pid_is_the_pid_tracker_on_the_network_sequence() -> None:
    """With the shipped position network and its recorded PID, ``nn+pid`` is the data sets'
    PIDTracker fed with the network's whole-sequence outputs."""
    import dataclasses

    from biped_mj.control.pid import PIDTracker
    from biped_mj.control.pipelines import PositionNNPID
    from biped_mj.learning.scaling import MinMaxScaling
    from biped_mj.physics.config import make_engine
    from biped_mj.physics.params import BodyParams

    net = LoadedNet.load(CKPT / "position.pt")
    cfgs = [RunConfig(u0=4.5), RunConfig(u0=6.0, ramp_deg=2.0)]
    settings = recorded_pid(CKPT / "position.pt")[1]
    s_in = MinMaxScaling.from_dict(net.metadata["scaling_in"])
    s_out = MinMaxScaling.from_dict(net.metadata["scaling_out"])
    x = np.array([[c.u0, c.ramp_deg, 1.0] for c in cfgs])[:, None].repeat(6, axis=1)
    with torch.no_grad():
        y, _ = net.net(torch.as_tensor(s_in.transform(x), dtype=torch.float32))
    seq = s_out.inverse(y.double().numpy())
    body = BodyParams()
    a = PositionNNPID(net, cfgs, settings, body)
    b = PIDTracker(seq, body, settings)
    assert a.control_dt == b.control_dt == 0.01
    obs = make_engine("mujoco", cfgs, nthread=1).observe()
    for step in range(5):  # one call per 100 Hz control step
        o = dataclasses.replace(obs, t=step * 0.01)
        np.testing.assert_allclose(a(o), b(o), rtol=1e-9, atol=1e-9)
