"""Shadow-CPG rollouts, the masked loss and aggregation rounds (DAgger / noise injection).

Real MuJoCo physics and real torch, tiny sizes: two or three configurations, 0.3-1 s
simulated, networks of a few epochs. An untrained network falls: what is checked is that the
shadow CPG sees what a driving CPG would, that mixing and recording do what they say, that the
loss ignores padding, and that rounds add, record and resume.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from biped_mj.cli import main
from biped_mj.control.cpg import CPG, CPGParams
from biped_mj.control.pipelines import LoadedNet, TorqueNN
from biped_mj.experiments.aggregation import (
    CollectSpec,
    ShadowCPG,
    collect,
    kept_samples,
    read_round_data,
)
from biped_mj.experiments.datasets import Recorder
from biped_mj.experiments.simulate import simulate
from biped_mj.learning.dataset_files import SplitData, write_dataset
from biped_mj.learning.decimate import decimate, design
from biped_mj.learning.names import TORQUE_INPUT_UNITS, TORQUE_INPUTS, TORQUES
from biped_mj.learning.nets import architecture, build
from biped_mj.learning.scaling import MinMaxScaling
from biped_mj.learning.training import TrainConfig, objective, sequence_loss, train
from biped_mj.physics.config import RunConfig, make_engine
from biped_mj.physics.params import BodyParams, Options

CONFIGS = [RunConfig(u0=4.5, ramp_deg=0.0), RunConfig(u0=6.0, ramp_deg=2.0),
           RunConfig(u0=5.0, ramp_deg=-1.0)]  # fmt: skip
SECONDS = 0.3
T = 30


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _cpg_run(configs, seconds):
    """The CPG driving the robot: the physics-rate record (n, steps, 36) and the result."""
    cpg = CPG(CPGParams(), n=len(configs), u0=np.array([c.u0 for c in configs]))
    cpg.physics_rate = True
    steps = int(round(seconds / 1e-4))
    rec = Recorder(len(configs), steps, cpg.feedback)
    eng = make_engine("mujoco", configs, nthread=1)
    res = simulate(eng, cpg, seconds, observer=rec, record_every=10)
    return rec.buf, res


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    """A torque data set of 0.3 s patterns: 2 train, 1 val (the CPG, decimated as torque.h5)."""
    buf, _ = _cpg_run(CONFIGS, SECONDS)
    dec = decimate(buf, design(), axis=1)
    u0 = np.array([c.u0 for c in CONFIGS])
    x = np.concatenate([dec[:, :, :30], np.broadcast_to(u0[:, None, None], (3, T, 1)),
                        np.ones((3, T, 1))], axis=2)  # fmt: skip
    y = dec[:, :, 30:]
    splits = {}
    for name, rows in (("train", [0, 1]), ("val", [2])):
        cols = {"u0": u0[rows], "ramp_deg": np.array([CONFIGS[i].ramp_deg for i in rows])}
        splits[name] = SplitData(x[rows], y[rows], cols)
    s_in = MinMaxScaling.fit(splits["train"].inputs, TORQUE_INPUTS)
    s_out = MinMaxScaling.fit(splits["train"].outputs, TORQUES)
    meta = {"cpg_params": CPGParams().to_dict(), "body": BodyParams().__dict__,
            "options": Options().__dict__, "seconds": SECONDS}  # fmt: skip
    path = tmp_path_factory.mktemp("agg") / "torque.h5"
    return write_dataset(path, "torque", splits, TORQUE_INPUTS, TORQUES, TORQUE_INPUT_UNITS,
                         ["N m"] * 6, s_in, s_out, meta=meta, command="test")  # fmt: skip


@pytest.fixture(scope="module")
def network(dataset) -> LoadedNet:
    """An untrained torque network with the data set's scaling (it falls, soon)."""
    from biped_mj.learning.dataset_files import read_dataset

    ds = read_dataset(dataset)
    torch.manual_seed(0)
    net = build(architecture("c1", 32, 6))
    md = {"scenario": "torque", "input_names": list(TORQUE_INPUTS),
          "output_names": list(TORQUES), "scaling_in": ds.scaling_in.to_dict(),
          "scaling_out": ds.scaling_out.to_dict()}  # fmt: skip
    return LoadedNet.from_net(net, md)


# ----------------------------------------------------------------------------- shadow CPG


def test_shadow_with_beta_1_is_the_cpg_driving():
    """beta = 1: the applied torques, the recorded targets and every recorded state equal a run
    in which the CPG drives the robot itself (bit for bit)."""
    buf, res = _cpg_run(CONFIGS[:2], SECONDS)
    cpg = CPG(CPGParams(), n=2, u0=np.array([c.u0 for c in CONFIGS[:2]]))
    eng = make_engine("mujoco", CONFIGS[:2], nthread=1)
    shadow = ShadowCPG(eng, cpg, None, beta=1.0, noise=0.0)
    rec = Recorder(2, int(round(SECONDS / 1e-4)), cpg.feedback)
    applied = []

    def observer(step, obs, torque, engine):
        rec(step, obs, shadow.last_target, engine)
        applied.append(np.array(torque))

    res2 = simulate(eng, shadow, SECONDS, observer=observer, record_every=10)
    np.testing.assert_array_equal(rec.buf, buf)
    # (the recorder keeps float32)
    np.testing.assert_array_equal(np.stack(applied).astype(np.float32),
                                  rec.buf[:, :, 30:].transpose(1, 0, 2))
    np.testing.assert_array_equal(res2.recording.arrays()["q"], res.recording.arrays()["q"])


def test_shadow_with_beta_0_is_the_network_rollout_and_the_cpg_sees_the_midpoints(network):
    """beta = 0: the robot moves exactly as under the plain TorqueNN rollout (same verdicts,
    same recorded states, falls included); the shadow CPG's torques are those of a CPG stepped
    on the engine's midpoint feedback, the inputs ``step_cpg`` would give it."""
    seconds = 0.5
    eng = make_engine("mujoco", CONFIGS, nthread=1)
    plain = simulate(eng, TorqueNN(network, CONFIGS), seconds, record_every=10)

    cpg = CPG(CPGParams(), n=3, u0=np.array([c.u0 for c in CONFIGS]))
    eng2 = make_engine("mujoco", CONFIGS, nthread=1)
    shadow = ShadowCPG(eng2, cpg, TorqueNN(network, CONFIGS), beta=0.0, noise=0.0)
    twin = CPG(CPGParams(), n=3, u0=np.array([c.u0 for c in CONFIGS]))
    mismatch = []

    def observer(step, obs, torque, engine):
        # drop the twin's rows the runner dropped since the last step
        if len(engine.ids) != twin.n:
            twin.select(np.isin(observer.ids, engine.ids))
        observer.ids = engine.ids.copy()
        ref = twin.step(engine._theta_mid, engine._omega_shank, engine._fg_mid, engine.dt)
        mismatch.append(float(np.abs(ref - shadow.last_target).max()))

    observer.ids = np.arange(3)
    res = simulate(eng2, shadow, seconds, observer=observer, record_every=10)
    a, b = plain.recording.arrays(), res.recording.arrays()
    for key in ("q", "qd", "torque"):
        np.testing.assert_array_equal(a[key], b[key])
    np.testing.assert_array_equal(plain.success.reason, res.success.reason)
    np.testing.assert_array_equal(plain.success.t_fail, res.success.t_fail)
    assert max(mismatch) == 0.0
    assert np.abs(a["torque"][np.isfinite(a["torque"])]).max() > 0  # the network did act


def test_mixing_and_noise(network):
    """0 < beta < 1 applies the mix, noise perturbs what is applied (not the targets), is
    seeded per configuration (the same with another chunking) and differs with the seed."""
    spec = dict(seconds=SECONDS, margin=0.0, min_seconds=0.3)
    kw = dict(cpg_params=CPGParams(), body=BodyParams(), options=Options(), samples=T)
    a = collect(network, CONFIGS, CollectSpec(beta=1.0, noise=20.0, seed=1, chunk=3, **spec),
                progress=False, **kw)  # fmt: skip
    b = collect(network, CONFIGS, CollectSpec(beta=1.0, noise=20.0, seed=1, chunk=2, **spec),
                progress=False, **kw)  # fmt: skip
    c = collect(network, CONFIGS, CollectSpec(beta=1.0, noise=20.0, seed=2, chunk=3, **spec),
                progress=False, **kw)  # fmt: skip
    clean = collect(None, CONFIGS, CollectSpec(beta=1.0, noise=0.0, **spec), progress=False, **kw)
    np.testing.assert_array_equal(a["inputs"], b["inputs"])
    np.testing.assert_array_equal(a["targets"], b["targets"])
    assert not np.array_equal(a["inputs"], c["inputs"])
    assert not np.array_equal(a["inputs"], clean["inputs"])

    # the mix: the torque applied at a step is beta * CPG + (1 - beta) * network (held)
    cpg = CPG(CPGParams(), n=1, u0=np.array([4.5]))
    eng = make_engine("mujoco", CONFIGS[:1], nthread=1)
    shadow = ShadowCPG(eng, cpg, TorqueNN(network, CONFIGS[:1]), beta=0.25, noise=0.0)
    got = []
    simulate(eng, shadow, 0.05, observer=lambda s, o, tq, e: got.append(
        (np.array(tq), shadow.last_target.copy(), shadow.held_net.copy())))  # fmt: skip
    for tq, target, net in got:
        np.testing.assert_allclose(tq, 0.25 * target + 0.75 * net, rtol=0, atol=1e-12)


def test_kept_samples():
    spec = CollectSpec(seconds=10.0, margin=0.2, min_seconds=0.3)
    assert kept_samples(True, "ok", float("nan"), spec) == 1000
    assert kept_samples(False, "slow", 10.0, spec) == 1000
    assert kept_samples(False, "low_hip", 2.005, spec) == 181  # t = 0 .. 1.80 s
    assert kept_samples(False, "low_hip", 0.29, spec) == 0
    assert kept_samples(False, "jump", 0.45, spec) == 0  # 0.25 s left: below min_seconds


def test_fallen_rollouts_are_kept_up_to_the_margin(network):
    """An untrained network falls: its rollouts are kept up to ``margin`` before the fall,
    padded with zeros, masked, and the kept samples are those of the decimated record."""
    spec = CollectSpec(beta=0.0, seconds=1.0, margin=0.1, min_seconds=0.3)
    got = collect(network, CONFIGS, spec, CPGParams(), BodyParams(), Options(), samples=150,
                  progress=False)  # fmt: skip
    for j, i in enumerate(got["kept"]):
        row = got["table"][i]
        n_valid = row["n_valid"]
        assert got["mask"][j].sum() == n_valid == kept_samples(
            row["success"], row["reason"], row["t_fail"], spec)
        assert not got["mask"][j, n_valid:].any() and got["mask"][j, :n_valid].all()
        assert not got["inputs"][j, n_valid:].any() and not got["targets"][j, n_valid:].any()
        assert (got["inputs"][j, :n_valid, 31] == 1).all()
    fell = [r for r in got["table"] if not r["success"]]
    assert fell, "the untrained network was expected to fall"
    assert len(got["kept"]) == sum(r["n_valid"] > 0 for r in got["table"])


# ----------------------------------------------------------------------------- masked loss


def test_masked_loss():
    torch.manual_seed(0)
    o, d = torch.randn(3, 20, 6), torch.randn(3, 20, 6)
    ones = torch.ones(3, 20)
    assert torch.equal(sequence_loss(o, d, 0.01, ones), sequence_loss(o, d, 0.01))
    mask = ones.clone()
    mask[1, 12:] = 0
    mask[2, 5:] = 0
    base = sequence_loss(o, d, 0.01, mask)
    o2, d2 = o.clone(), d.clone()
    o2[1, 12:] += 100.0
    d2[2, 5:] -= 50.0
    assert torch.equal(sequence_loss(o2, d2, 0.01, mask), base)
    # eq. 15 summed over the valid samples, mean over the patterns
    by_hand = sum(0.5 * 0.01 * (o[p, :n] - d[p, :n]).pow(2).sum() for p, n in
                  ((0, 20), (1, 12), (2, 5))) / 3  # fmt: skip
    torch.testing.assert_close(base, by_hand)
    assert sequence_loss(o, d, 0.01, mask) < sequence_loss(o, d, 0.01)
    net = build(architecture("c1", 6, 6))
    total, data = objective(net, o, d, 0.01, 0.0, 3, mask)
    assert torch.equal(total, data)


def test_training_ignores_padded_samples(tmp_path):
    """Two data sets that differ only where the mask is 0 train to the same weights."""
    rng = np.random.default_rng(0)
    x = rng.uniform(-0.5, 0.5, (4, 25, 32)).astype(np.float32)
    y = rng.uniform(-0.5, 0.5, (4, 25, 6)).astype(np.float32)
    m = np.ones((4, 25), np.float32)
    m[2, 10:] = 0
    m[3, 18:] = 0
    x2, y2 = x.copy(), y.copy()
    x2[2, 10:] = 0.3
    y2[3, 18:] = -0.4
    cfg = TrainConfig(scenario="torque", batch_size=2, epochs=2, seed=4, device="cpu")
    net_config = architecture("c1", 32, 6)
    a = train(cfg, net_config, {"train": (x, y, m)}, {}, tmp_path / "a", progress=False)
    b = train(cfg, net_config, {"train": (x2, y2, m)}, {}, tmp_path / "b", progress=False)
    c = train(cfg, net_config, {"train": (x2, y2)}, {}, tmp_path / "c", progress=False)
    wa, wb, wc = (torch.load(p, weights_only=True)["model_state"] for p in (a, b, c))
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    assert not all(torch.equal(wa[k], wc[k]) for k in wa)


# ----------------------------------------------------------------------------- rounds (CLI)


def _agg(dataset: Path, out: Path, rounds: int, *extra: str) -> int:
    return main(["train", "--scenario", "torque", "--data", str(dataset), "--epochs", "2",
                 "--batch-size", "2", "--seed", "3", "--device", "cpu", "--quiet",
                 "--aggregate", str(rounds), "--beta", "1", "--noise", "5", "--fall-margin", "0",
                 "--out", str(out), *extra])  # fmt: skip


def test_aggregate_round_adds_patterns_and_resumes(dataset, tmp_path):
    out = tmp_path / "run"
    assert _agg(dataset, out, 1) == 0
    doc = json.loads((out / "aggregate.json").read_text())
    assert [r["round"] for r in doc["rounds"]] == [0, 1]
    got = read_round_data(out / "round_01" / "data.h5")
    # the CPG drives (beta 1, light noise): every one of the 2 training configurations
    # gives a whole pattern
    assert got["inputs"].shape == (2, T, 32) and got["mask"].all()
    assert doc["rounds"][1]["added"] == 2 and doc["rounds"][1]["patterns"] == 4
    attrs = got["attrs"]
    assert attrs["round"] == 1 and attrs["collect"]["beta"] == 1.0
    assert attrs["collect"]["noise"] == 5.0 and attrs["collect"]["seed"] == 3
    assert attrs["checkpoint_sha256"] == doc["rounds"][0]["sha256"]
    assert attrs["checkpoint"].endswith("round_00/selected.pt")
    assert doc["rounds"][1]["checkpoint"] == "round_01/selected.pt"
    with h5py.File(out / "round_01" / "data.h5") as f:
        assert f.attrs["format"] == "biped-mj-aggregation"
    ck = torch.load(out / "round_01" / "selected.pt", weights_only=True)
    assert ck["metadata"]["aggregation"]["round"] == 1 and ck["epoch"] == 2
    first = (out / "round_01" / "data.h5").read_bytes()

    # resume with one more round: round 1 is kept as it is, round 2 is added
    assert _agg(dataset, out, 2) == 0
    doc2 = json.loads((out / "aggregate.json").read_text())
    assert [r["round"] for r in doc2["rounds"]] == [0, 1, 2]
    assert doc2["rounds"][:2] == doc["rounds"]
    assert (out / "round_01" / "data.h5").read_bytes() == first
    assert doc2["rounds"][2]["patterns"] == 6

    # deterministic: the same two rounds at once give the same data and network
    other = tmp_path / "again"
    assert _agg(dataset, other, 2) == 0
    for r in (1, 2):
        a = read_round_data(out / f"round_{r:02d}" / "data.h5")
        b = read_round_data(other / f"round_{r:02d}" / "data.h5")
        np.testing.assert_array_equal(a["inputs"], b["inputs"])
        np.testing.assert_array_equal(a["targets"], b["targets"])
    wa = torch.load(out / "round_02" / "selected.pt", weights_only=True)["model_state"]
    wb = torch.load(other / "round_02" / "selected.pt", weights_only=True)["model_state"]
    assert all(torch.equal(wa[k], wb[k]) for k in wa)

    # other settings on the same run directory are refused
    assert _agg(dataset, out, 2, "--fall-margin", "0.1") == 2


def test_aggregation_records_shown_paths_and_resumes_an_absolute_manifest(
    dataset, tmp_path, monkeypatch
):
    """The manifest names the data set as committed files name paths (relative to the
    working folder here, ``files.shown_path``), and a run whose manifest holds the absolute
    path (as written before) still resumes."""
    monkeypatch.chdir(dataset.parent)
    out = tmp_path / "shown"
    assert _agg(dataset, out, 1) == 0
    doc = json.loads((out / "aggregate.json").read_text())
    assert doc["settings"]["data"] == dataset.name
    assert read_round_data(out / "round_01" / "data.h5")["attrs"]["data"] == dataset.name
    doc["settings"]["data"] = str(dataset.resolve())
    (out / "aggregate.json").write_text(json.dumps(doc, indent=1) + "\n")
    assert _agg(dataset, out, 2) == 0
    rounds = json.loads((out / "aggregate.json").read_text())["rounds"]
    assert [r["round"] for r in rounds] == [0, 1, 2]


@pytest.mark.parametrize("argv", [
    ["--aggregate", "0"], ["--aggregate", "-1"], ["--aggregate", "x"], ["--aggregate", "1.5"],
    ["--aggregate", "1", "--scenario", "position"],
    ["--aggregate", "1", "--beta", "1.5"], ["--aggregate", "1", "--beta-decay", "0"],
    ["--aggregate", "1", "--noise", "-1"], ["--aggregate", "1", "--beta", "1"],
    ["--beta", "0.5"], ["--noise", "3"],
    ["--aggregate", "1", "--aggregate-from", "/nonexistent/ckpt.pt"],
    ["--aggregate", "1", "--aggregate-configs", "nonsense"],
    ["--aggregate", "1", "--init-from", "/nonexistent/ckpt.pt"],
    ["--init-from", "/nonexistent/ckpt.pt"],
])  # fmt: skip
def test_bad_aggregate_arguments_exit_2(dataset, tmp_path, argv, capsys):
    args = ["train", "--scenario", "torque", "--data", str(dataset), "--epochs", "1",
            "--device", "cpu", "--quiet", "--out", str(tmp_path / "bad")]  # fmt: skip
    if "--scenario" in argv:
        i = args.index("--scenario")
        del args[i : i + 2]
    try:
        rc = main(args + argv)
    except SystemExit as e:  # argparse refuses the value itself
        rc = e.code
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error" in err[0]
    assert not (tmp_path / "bad" / "round_00").exists()


def test_warm_start(tmp_path):
    """``train(init_from=...)`` starts from the checkpoint's weights (a tiny lr keeps them);
    another network is refused."""
    from biped_mj.errors import BipedError

    rng = np.random.default_rng(1)
    x = rng.uniform(-0.5, 0.5, (4, 20, 32)).astype(np.float32)
    y = rng.uniform(-0.5, 0.5, (4, 20, 6)).astype(np.float32)
    cfg = TrainConfig(scenario="torque", batch_size=4, epochs=2, seed=0, device="cpu")
    first = train(cfg, architecture("c1", 32, 6), {"train": (x, y)}, {}, tmp_path / "a",
                  progress=False)  # fmt: skip
    tiny = TrainConfig(scenario="torque", batch_size=4, epochs=1, seed=5, lr=1e-12, device="cpu")
    warm = train(tiny, architecture("c1", 32, 6), {"train": (x, y)}, {}, tmp_path / "b",
                 progress=False, init_from=first)  # fmt: skip
    cold = train(tiny, architecture("c1", 32, 6), {"train": (x, y)}, {}, tmp_path / "c",
                 progress=False)  # fmt: skip
    w0, w1, w2 = (torch.load(p, weights_only=True)["model_state"] for p in (first, warm, cold))
    assert all(torch.allclose(w0[k], w1[k], rtol=0, atol=1e-9) for k in w0)
    assert not all(torch.allclose(w0[k], w2[k], rtol=0, atol=1e-3) for k in w0)
    with pytest.raises(BipedError, match="warm-start"):
        train(tiny, architecture("c1", 32, 6, 0.1), {"train": (x, y)}, {}, tmp_path / "d",
              progress=False, init_from=first)  # fmt: skip
