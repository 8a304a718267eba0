"""Training CLI, closed-loop network pipelines, evaluation and checkpoint selection.

Everything is tiny and real: the data sets come from 0.3 s CPG rollouts of four
configurations in MuJoCo, sampled at 100 Hz (30 steps per pattern) with the channel
definitions of ``torque.h5`` / ``position.h5`` (and a synthetic but plausible ``pid.h5``);
networks train for a few epochs and are judged closed loop for 0.1-0.2 s. An untrained
network is expected to fail the success test: what is checked is the machinery.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from biped_mj.cli import main
from biped_mj.control.cpg import CPG, CPGParams
from biped_mj.experiments.datasets import (
    ANGLES,
    PID_INPUTS,
    POSITION_INPUTS,
    TORQUE_INPUT_UNITS,
    TORQUE_INPUTS,
    TORQUES,
)
from biped_mj.experiments.grid import SweepSettings, read_results, run_grid
from biped_mj.experiments.simulate import simulate
from biped_mj.learning.dataset_files import SplitData, write_dataset
from biped_mj.learning.scaling import MinMaxScaling
from biped_mj.physics.config import PhysicsMode, RunConfig, make_engine
from biped_mj.physics.params import BodyParams, Options

CONFIGS = [RunConfig(u0=4.5, ramp_deg=0.0), RunConfig(u0=6.0, ramp_deg=2.0),
           RunConfig(u0=5.0, ramp_deg=-1.0), RunConfig(u0=7.0, ramp_deg=1.0)]  # fmt: skip
SPLIT_ROWS = {"train": [0, 1], "val": [2], "test": [3]}
T = 30  # 0.3 s at 100 Hz


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _record() -> np.ndarray:
    """(4, T, 36): Feed (12), theta (4), xd (14), torque (6) at t = 0, 0.01, ... (CPG, MuJoCo)."""
    cpg = CPG(CPGParams(), n=len(CONFIGS), u0=np.array([c.u0 for c in CONFIGS]))
    cpg.physics_rate = True
    buf = np.full((len(CONFIGS), T, 36), np.nan)

    def observer(step, obs, torque, engine):
        if step % 100 == 0 and step // 100 < T:
            k = step // 100
            rows = np.empty((len(engine.ids), 36))
            rows[:, :12] = cpg.feedback(obs.theta, obs.omega[:, 2:], obs.fg_vertical)
            rows[:, 12:16] = obs.theta
            rows[:, 16:30] = obs.xd
            rows[:, 30:36] = torque
            buf[engine.ids, k] = rows

    eng = make_engine("mujoco", CONFIGS, nthread=1)
    simulate(eng, cpg, T * 0.01, observer=observer, stop_failed=False)
    assert np.isfinite(buf).all()
    return buf


def _write(path: Path, scenario, x, y, in_names, out_names, in_units, out_units) -> Path:
    splits = {}
    for s, rows in SPLIT_ROWS.items():
        cols = {"u0": np.array([CONFIGS[i].u0 for i in rows]),
                "ramp_deg": np.array([CONFIGS[i].ramp_deg for i in rows])}  # fmt: skip
        splits[s] = SplitData(x[rows], y[rows], cols)
    s_in = MinMaxScaling.fit(splits["train"].inputs, in_names)
    s_out = MinMaxScaling.fit(splits["train"].outputs, out_names)
    meta = {"cpg_params": CPGParams().to_dict(), "body": BodyParams().__dict__,
            "options": Options().__dict__, "seconds": T * 0.01}  # fmt: skip
    return write_dataset(path, scenario, splits, in_names, out_names, in_units, out_units,
                         s_in, s_out, meta=meta, command="test")  # fmt: skip


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("data")
    rec = _record()
    n = len(CONFIGS)
    u0 = np.array([c.u0 for c in CONFIGS])[:, None]
    ramp = np.array([c.ramp_deg for c in CONFIGS])[:, None]
    xt = np.concatenate([rec[:, :, :30], np.broadcast_to(u0, (n, T))[..., None],
                         np.ones((n, T, 1))], axis=2)  # fmt: skip
    torque = _write(root / "torque.h5", "torque", xt, rec[:, :, 30:], TORQUE_INPUTS, TORQUES,
                    TORQUE_INPUT_UNITS, ["N m"] * 6)  # fmt: skip
    xp = np.stack([np.broadcast_to(u0, (n, T)), np.broadcast_to(ramp, (n, T)),
                   np.ones((n, T))], axis=2)  # fmt: skip
    position = _write(root / "position.h5", "position", xp, rec[:, :, 12:16], POSITION_INPUTS,
                      ANGLES, ["1", "deg", "1"], ["rad"] * 4)  # fmt: skip
    ref = rec[:, :, 12:16]
    actual = ref + 0.02 * np.sin(np.arange(T) / 3.0)[None, :, None]
    pid = _write(root / "pid.h5", "pid", np.concatenate([ref, actual], axis=2), rec[:, :, 30:],
                 PID_INPUTS, TORQUES, ["rad"] * 8, ["N m"] * 6)  # fmt: skip
    cfg_csv = root / "two.csv"
    cfg_csv.write_text("u0,ramp_deg\n4.5,0\n6,1.5\n")
    return {"torque": torque, "position": position, "pid": pid, "configs": cfg_csv,
            "root": root}  # fmt: skip


def _train(scenario: str, data_path: Path, out: Path, epochs=3, save_every=1, extra=()) -> int:
    return main(["train", "--scenario", scenario, "--data", str(data_path), "--arch", "c1",
                 "--epochs", str(epochs), "--save-every", str(save_every), "--batch-size", "2",
                 "--l2", "0.005", "--seed", "1", "--device", "cpu", "--quiet",
                 "--out", str(out), *extra])  # fmt: skip


@pytest.fixture(scope="module")
def runs(data, tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("runs")
    out = {}
    for scenario, save_every in (("torque", 2), ("position", 3), ("pid", 3)):
        out[scenario] = root / scenario
        assert _train(scenario, data[scenario], out[scenario], save_every=save_every) == 0
    return out


# ----------------------------------------------------------------------------- train


def _subcommand(parser, name: str):
    import argparse

    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[name]


def _choices(parser, dest: str) -> tuple[str, ...]:
    return tuple(next(a for a in parser._actions if a.dest == dest).choices)


def test_cli_choices_build_networks_and_pipelines(tmp_path) -> None:
    """Every ``train --arch`` choice of the real parser builds a network of the right shape,
    every builder is offered, and every ``eval --pipeline`` / ``rollout --controller`` network
    pipeline is one the library dispatches on (it asks for its checkpoint, not the name)."""
    from biped_mj.cli import make_parser
    from biped_mj.control.pipelines import make_factory
    from biped_mj.errors import BipedError
    from biped_mj.experiments.rollout import RolloutSpec
    from biped_mj.learning.nets import ARCHITECTURES, architecture, build

    parser = make_parser()
    archs = _choices(_subcommand(parser, "train"), "arch")
    assert set(archs) == set(ARCHITECTURES) and len(archs) >= 7
    x = torch.zeros(2, 5, 32)
    for name in archs:
        args = parser.parse_args(["train", "--scenario", "torque", "--arch", name])
        assert args.arch == name
        cfg = architecture(name, 32, 6)
        assert (cfg.n_in, cfg.n_out) == (32, 6)
        with torch.no_grad():
            y, _ = build(cfg)(x)
        assert y.shape == (2, 5, 6) and torch.isfinite(y).all(), name
    with pytest.raises(SystemExit) as e:
        parser.parse_args(["train", "--scenario", "torque", "--arch", "c9"])
    assert e.value.code == 2
    with pytest.raises(ValueError, match="unknown architecture"):
        architecture("c9", 32, 6)

    pipelines = _choices(_subcommand(parser, "eval"), "pipeline")
    # the network pipelines, and the RL policies of train-rl (biped_mj.gym.ppo)
    assert set(pipelines) == {"torque", "nn+pid", "nn+nn", "policy"}
    pipelines = tuple(p for p in pipelines if p != "policy")
    for p in pipelines:  # a known pipeline goes on to load its (missing) checkpoint
        with pytest.raises(FileNotFoundError):
            make_factory(p, tmp_path / "missing.pt")
    with pytest.raises(BipedError, match="pipeline must be one of"):
        make_factory("nn+xx", tmp_path / "missing.pt")
    controllers = _choices(_subcommand(parser, "rollout"), "controller")
    assert set(pipelines) <= set(controllers)
    for p in pipelines:  # a rollout with a pipeline controller needs the network
        with pytest.raises(BipedError, match="needs a checkpoint"):
            RolloutSpec(controller=p)


def test_train_writes_checkpoints_with_metadata(runs, data) -> None:
    from biped_mj.control.network import NetworkController
    from biped_mj.learning.training import list_checkpoints, load_checkpoint

    ck = list_checkpoints(runs["torque"])
    assert [e for e, _ in ck] == [2, 3]  # save every 2 + the last epoch
    c = load_checkpoint(ck[-1][1])
    md = c["metadata"]
    assert c["epoch"] == 3 and c["train_config"]["scenario"] == "torque"
    assert md["input_names"] == TORQUE_INPUTS and md["output_names"] == TORQUES
    assert md["scaling_in"]["names"] == TORQUE_INPUTS and len(md["scaling_out"]["min"]) == 6
    assert md["dataset"]["path"] == str(data["torque"].resolve())
    assert md["dataset"]["attrs"]["cpg_params"]["a1"] == CPGParams().a1
    assert md["dataset"]["splits"] == {"train": 2, "val": 1, "test": 1}
    assert c["history"][-1]["val_loss"] is not None
    ctrl = NetworkController(ck[-1][1])  # reloads into a controller
    assert ctrl.input_names == TORQUE_INPUTS and ctrl.n_in == 32 and ctrl.n_out == 6
    with open(runs["torque"] / "log.csv") as f:
        assert len(list(csv.DictReader(f))) == 3


def test_train_resumes_and_checks_data(data, tmp_path, capsys) -> None:
    from biped_mj.learning.training import list_checkpoints

    out = tmp_path / "r"
    assert _train("position", data["position"], out, epochs=2) == 0
    assert _train("position", data["position"], out, epochs=3) == 0
    assert "resuming" in capsys.readouterr().out
    assert [e for e, _ in list_checkpoints(out)] == [1, 2, 3]
    # another data set into the same run directory: refused
    assert _train("pid", data["pid"], out, epochs=4) == 2
    assert "another data set" in capsys.readouterr().err
    # changed hyper-parameter: refused by training.train
    assert _train("position", data["position"], out, epochs=4, extra=["--lr", "0.01"]) == 2
    assert "cannot resume" in capsys.readouterr().err


def test_train_errors(data, tmp_path, capsys) -> None:
    out = tmp_path / "x"
    assert _train("torque", tmp_path / "missing.h5", out) == 2
    assert "no such data set" in capsys.readouterr().err
    assert _train("position", data["torque"], out) == 2
    assert "'torque' data set, not 'position'" in capsys.readouterr().err
    for bad in (["--l2", "-1"], ["--batch-size", "0"], ["--lr", "nan"], ["--dropout", "1"],
                ["--epochs", "2.5"]):  # fmt: skip
        with pytest.raises(SystemExit) as e:
            _train("torque", data["torque"], out, extra=bad)
        assert e.value.code == 2
    assert not out.exists()


# ----------------------------------------------------------------------------- pipelines


def _obs(configs):
    eng = make_engine("mujoco", configs, nthread=1)
    cpg = CPG(CPGParams(), n=len(configs), u0=np.array([c.u0 for c in configs]))
    cpg.physics_rate = True
    simulate(eng, cpg, 0.05)  # some motion and ground contact
    return eng.observe()


def test_torque_nn_inputs_state_and_select(runs) -> None:
    from biped_mj.control.pipelines import TorqueNN

    cfgs = CONFIGS[:3]
    obs = _obs(cfgs)
    ctrl = TorqueNN(runs["torque"], cfgs)
    x = ctrl.inputs(obs)
    feed = CPG().feedback(obs.theta, obs.omega[:, 2:], obs.fg_vertical)
    want = np.concatenate([feed, obs.theta, obs.xd, np.array([[c.u0] for c in cfgs]),
                           np.ones((3, 1))], axis=1)  # fmt: skip
    np.testing.assert_array_equal(x, want)
    u1 = ctrl(obs)
    u2 = ctrl(obs)  # same observation, the LSTM state has moved on
    assert u1.shape == (3, 6) and np.isfinite(u1).all()
    assert not np.allclose(u1, u2)
    # a fresh controller reproduces the first step; the state is per controller
    np.testing.assert_array_equal(TorqueNN(runs["torque"], cfgs)(obs), u1)
    # select drops rows, keeps the others' state
    ref = TorqueNN(runs["torque"], cfgs)
    ref(obs), ref(obs)
    want3 = ref(obs)
    ctrl.select(np.array([True, False, True]))
    sub = _subset_obs(obs, [0, 2])
    np.testing.assert_allclose(ctrl(sub), want3[[0, 2]], rtol=1e-6, atol=1e-9)
    assert ctrl.u0.tolist() == [cfgs[0].u0, cfgs[2].u0]


def test_torque_nn_batch_independent_with_failures(runs) -> None:
    """Sims that fail (and are dropped with their LSTM state) leave the others unchanged."""
    from biped_mj.control.pipelines import make_factory

    cfgs = [RunConfig(u0=4.5), RunConfig(u0=6.0, ramp_deg=3.0), RunConfig(u0=3.0, ramp_deg=-2)]
    f = make_factory("torque", runs["torque"] / "ckpt_epoch000003.pt")
    together = run_grid(cfgs, f, SweepSettings(seconds=1.0, chunk=3, nthread=1), PhysicsMode(),
                        progress=False).rows  # fmt: skip
    alone = run_grid(cfgs, f, SweepSettings(seconds=1.0, chunk=1, nthread=1), PhysicsMode(),
                     progress=False).rows  # fmt: skip
    # (the untrained network of the fixture makes these sims jump at 0.74-0.98 s, so they are
    # dropped mid-run; select() itself is checked exactly in test_torque_nn_inputs_...)
    for a, b in zip(together, alone, strict=True):
        assert a["reason"] == b["reason"]
        assert a["t_fail"] == pytest.approx(b["t_fail"], abs=2e-3, nan_ok=True)
        for k in ("mean_speed", "min_height", "max_jump"):  # float32 rows: batch-size ulps
            assert a[k] == pytest.approx(b[k], rel=1e-5)


def _subset_obs(obs, rows):
    from biped_mj.physics.observation import Observation

    return Observation(obs.t, obs.q[rows], obs.qd[rows], obs.feet[rows], obs.feet_vel[rows],
                       obs.ground_force[rows], obs.contact[rows], obs.body)  # fmt: skip


def test_pipeline_checks_channels(runs) -> None:
    from biped_mj.control.pipelines import TorqueNN, make_factory

    with pytest.raises(ValueError, match="torque pipeline"):
        TorqueNN(runs["position"], CONFIGS[:1])
    with pytest.raises(ValueError, match="replacement"):
        make_factory("nn+nn", runs["position"])
    with pytest.raises(ValueError, match="position network") as e:
        make_factory("nn+pid", runs["torque"])
    # where the checkpoint belongs, not its 32 input names
    assert "is the torque pipeline's network (the --checkpoint of torque), trained on the " \
        "'torque' data set, not the position network of nn+pid" in str(e.value)
    assert "Feed1" not in str(e.value) and len(str(e.value)) < 300
    with pytest.raises(ValueError, match="not the PID replacement of nn\\+nn"):
        make_factory("nn+nn", runs["position"], runs["torque"])


def test_position_reference_matches_sequence_forward(runs) -> None:
    from biped_mj.control.pipelines import LoadedNet, PositionReference
    from biped_mj.learning.scaling import MinMaxScaling

    net = LoadedNet.load(runs["position"])
    cfgs = CONFIGS[:2]
    ref = PositionReference(net, cfgs)
    s_in = MinMaxScaling.from_dict(net.metadata["scaling_in"])
    s_out = MinMaxScaling.from_dict(net.metadata["scaling_out"])
    x = np.array([[c.u0, c.ramp_deg, 1.0] for c in cfgs])[:, None].repeat(5, axis=1)
    with torch.no_grad():
        y, _ = net.net(torch.as_tensor(s_in.transform(x), dtype=torch.float32))
    seq = s_out.inverse(y.double().numpy())  # (2, 5, 4)
    v, d = ref.at(0.0, "linear")
    np.testing.assert_allclose(v, seq[:, 0], atol=1e-12)
    np.testing.assert_allclose(d, (seq[:, 1] - seq[:, 0]) / 0.01, atol=1e-9)
    v, _ = ref.at(0.0125, "linear")
    np.testing.assert_allclose(v, seq[:, 1] + 0.25 * (seq[:, 2] - seq[:, 1]), atol=1e-12)
    v, d = ref.at(0.03, "hold")
    np.testing.assert_allclose(v, seq[:, 3], atol=1e-12)
    np.testing.assert_allclose(d, (seq[:, 3] - seq[:, 2]) / 0.01, atol=1e-9)


@pytest.mark.parametrize("mode", ["hold", "linear"])
def test_nn_pid_equals_pid_tracker_on_the_network_sequence(runs, mode) -> None:
    """The nn+pid controller is the data sets' PIDTracker fed with the network's outputs."""
    import dataclasses

    from biped_mj.control.pipelines import LoadedNet, PositionNNPID
    from biped_mj.experiments.pid_data import DEFAULT_PID, PIDTracker

    net = LoadedNet.load(runs["position"])
    cfgs = CONFIGS[:2]
    s_in = MinMaxScaling.from_dict(net.metadata["scaling_in"])
    s_out = MinMaxScaling.from_dict(net.metadata["scaling_out"])
    x = np.array([[c.u0, c.ramp_deg, 1.0] for c in cfgs])[:, None].repeat(12, axis=1)
    with torch.no_grad():
        y, _ = net.net(torch.as_tensor(s_in.transform(x), dtype=torch.float32))
    seq = s_out.inverse(y.double().numpy())
    settings = {**DEFAULT_PID, "reference": mode}
    a = PositionNNPID(net, cfgs, settings)
    b = PIDTracker(seq, BodyParams(), settings)
    obs = _obs(cfgs)
    for step in range(0, 101):
        o = dataclasses.replace(obs, t=step * 0.001)
        np.testing.assert_allclose(a(o), b(o), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("pipeline", ["nn+pid", "nn+nn"])
def test_position_pipelines_closed_loop(runs, pipeline) -> None:
    from biped_mj.control.pipelines import PositionNNNN, PositionNNPID, make_factory

    rep = runs["pid"] if pipeline == "nn+nn" else None
    factory = make_factory(pipeline, runs["position"], rep, pid={"rate_hz": 500.0})
    ctrl = factory(CONFIGS[:2])
    assert isinstance(ctrl, PositionNNNN if rep else PositionNNPID)
    assert ctrl.control_dt == (0.01 if rep else 0.002)
    from biped_mj.experiments.success import REASONS

    seconds = 0.1
    res = run_grid(CONFIGS[:2], factory, SweepSettings(seconds=seconds, chunk=1, nthread=1),
                   PhysicsMode(), progress=False)  # fmt: skip
    assert [(r["u0"], r["ramp_deg"]) for r in res.rows] == [(c.u0, c.ramp_deg) for c in CONFIGS[:2]]
    for r in res.rows:  # a verdict of the success test, consistent with itself
        assert r["reason"] in REASONS
        assert r["success"] == int(r["reason"] == "ok")
        if r["success"]:
            assert np.isnan(r["t_fail"]) and r["mean_speed"] >= 0.6
        else:
            assert 0.0 < r["t_fail"] <= seconds + 1e-9
        assert np.isfinite(r["min_height"]) and 0.0 < r["min_height"] < 1.5
    assert res.sim_steps > 0
    # the closed loop really drove the robot: the controller gives finite, non-zero torques
    u = factory(CONFIGS[:2])(_obs(CONFIGS[:2]))
    assert u.shape == (2, 6) and np.isfinite(u).all() and np.abs(u).max() > 0
    desc = json.loads(json.dumps(factory.description))
    assert desc["controller"] == pipeline and desc["checkpoint"]["scenario"] == "position"
    if rep is None:
        assert desc["pid"]["rate_hz"] == 500.0 and "replacement" not in desc
    else:
        assert desc["replacement"]["scenario"] == "pid" and "pid" not in desc


# ----------------------------------------------------------------------------- eval


def test_eval_torque_on_two_configs(runs, data, tmp_path, capsys) -> None:
    out, png = tmp_path / "res.csv", tmp_path / "map.png"
    rc = main(["eval", "--pipeline", "torque", "--checkpoint", str(runs["torque"]),
               "--configs", str(data["configs"]), "--seconds", "0.2", "--threads", "1",
               "--out", str(out), "--map", str(png), "--mse"])  # fmt: skip
    assert rc == 0
    rows = read_results(out)
    assert [r["u0"] for r in rows] == [4.5, 6.0] and png.stat().st_size > 0
    text = capsys.readouterr().out
    assert "walk" in text and " s" in text and "approximation MSE" in text
    mse = json.loads((tmp_path / "res.mse.json").read_text())
    (first,) = mse["networks"]
    assert set(first["splits"]) == {"train", "val", "test"} and "command" in mse["provenance"]
    assert f"train {first['splits']['train']['mean']:.6g}" in text
    with open(out) as f:
        assert any(line.startswith("# job: ") for line in f)


@pytest.mark.parametrize("pipeline", ["nn+pid", "nn+nn"])
def test_eval_position_pipelines_cli(runs, data, tmp_path, pipeline) -> None:
    extra = ["--replacement", str(runs["pid"])] if pipeline == "nn+nn" else \
        ["--pid-rate", "200", "--pid-reference", "hold"]  # fmt: skip
    out = tmp_path / "r.csv"
    rc = main(["eval", "--pipeline", pipeline, "--checkpoint", str(runs["position"]), *extra,
               "--configs", str(data["configs"]), "--seconds", "0.1", "--threads", "1",
               "--out", str(out)])  # fmt: skip
    assert rc == 0 and len(read_results(out)) == 2


def test_eval_errors(runs, data, tmp_path, capsys) -> None:
    base = ["eval", "--configs", str(data["configs"]), "--seconds", "0.1", "--out",
            str(tmp_path / "r.csv")]  # fmt: skip
    assert main(base + ["--pipeline", "nn+nn", "--checkpoint", str(runs["position"])]) == 2
    assert "--replacement" in capsys.readouterr().err
    assert main(base + ["--pipeline", "torque", "--checkpoint", str(runs["position"])]) == 2
    assert "torque pipeline" in capsys.readouterr().err
    assert main(base + ["--pipeline", "torque", "--checkpoint", str(tmp_path / "no.pt")]) == 2
    assert main(base + ["--pipeline", "torque", "--checkpoint", str(runs["torque"]),
                        "--pid-rate", "100"]) == 2  # fmt: skip
    assert not (tmp_path / "r.csv").exists()


def test_approximation_mse_matches_training_loss(runs, data) -> None:
    from biped_mj.experiments.evaluation import approximation_mse
    from biped_mj.learning.dataset_files import read_dataset
    from biped_mj.learning.training import evaluate, load_model

    ckpt = runs["torque"] / "ckpt_epoch000003.pt"
    mse = approximation_mse(ckpt)
    assert set(mse) == {"train", "val", "test"}
    net, _ = load_model(ckpt)
    ds = read_dataset(data["torque"])
    for split in ("train", "val"):
        x, y, _ = ds.split(split)
        loss = evaluate(net, torch.as_tensor(x), torch.as_tensor(y), 0.01)
        assert mse[split] * 0.5 * 0.01 * T * 6 == pytest.approx(loss, rel=1e-5)
    # the same error by time step: its mean is the MSE, sample 0's share its weight in eq. 15
    from biped_mj.experiments.evaluation import approximation_error_by_step, startup_share

    by_step = approximation_error_by_step(ckpt, splits=["train"])["train"]
    assert by_step.shape == (T,)
    share = startup_share(by_step)
    assert share["mean"] == pytest.approx(mse["train"], rel=1e-12)
    assert share["first"][0] == by_step[0] and len(share["first"]) == 5
    assert 0 < share["sample0_share"] == pytest.approx(by_step[0] / by_step.sum())


def test_mse_per_pattern_record(runs, tmp_path, capsys) -> None:
    """Fig. 10: `biped-mj mse` writes each pattern's MSE, whose mean over the patterns is the
    split's MSE, with the boundary flags the claim is judged on, and the maps."""
    import json

    from biped_mj.experiments.evaluation import approximation_mse, boundary_patterns

    ckpt = runs["torque"] / "ckpt_epoch000003.pt"
    out, png = tmp_path / "f10.json", tmp_path / "f10.png"
    assert main(["mse", str(ckpt), "--splits", "train,val", "--out", str(out),
                 "--plot", str(png)]) == 0  # fmt: skip
    rec = json.loads(out.read_text())
    mse = approximation_mse(ckpt)
    assert set(rec["splits"]) == {"train", "val"} and rec["figure"] == "Fig. 10"
    for split, e in rec["splits"].items():
        assert len(e["mse"]) == e["patterns"] == len(e["u0"]) == len(e["boundary"]) > 0
        assert e["mean"] == pytest.approx(mse[split], rel=1e-9)
    assert rec["checkpoint"]["epoch"] == 3 and len(rec["checkpoint"]["sha256"]) == 64
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # a 3 x 3 block: the 8 outer points are boundary, the centre is not
    u, r = np.meshgrid([4.0, 5.0, 6.0], [-1.0, 0.0, 1.0])
    edge = boundary_patterns(u.ravel(), r.ravel())
    assert edge.sum() == 8 and not edge[4]
    capsys.readouterr()
    assert main(["mse", str(ckpt), "--splits", "dev", "--out", str(tmp_path / "x.json")]) == 2
    assert "--splits" in capsys.readouterr().err and not (tmp_path / "x.json").exists()


def test_select_over_checkpoints(runs, data, tmp_path, capsys) -> None:
    from biped_mj.experiments.evaluation import read_selection_table
    from biped_mj.learning.training import load_checkpoint

    run = runs["torque"]
    table = tmp_path / "sel.csv"
    args = ["eval", "--pipeline", "torque", "--checkpoint", str(run), "--select",
            "--grids", str(data["configs"]), "--final", str(data["configs"]), "--seconds", "0.2",
            "--threads", "1", "--out", str(table)]  # fmt: skip
    assert main(args) == 0
    rows = read_selection_table(table)
    assert [r["epoch"] for r in rows] == [2, 3]
    assert sum(r["selected"] for r in rows) == 1
    assert all(r["two_n"] == 2 and 0 <= r["two_walks"] <= 2 for r in rows)
    assert table.with_suffix(".png").stat().st_size > 0
    sel = json.loads((run / "selected.json").read_text())
    best = next(r for r in rows if r["selected"])
    assert sel["epoch"] == best["epoch"] and set(sel["mse"]) == {"train", "val", "test"}
    assert sel["scores"]["two"]["n"] == 2
    assert load_checkpoint(run / "selected.pt")["epoch"] == sel["epoch"]
    assert (run / "eval" / "two_epoch000002.csv").exists()
    text = capsys.readouterr().out
    assert "epoch      2 two" in text and "selected epoch" in text
    # a second selection reuses the per-checkpoint results
    assert main(args) == 0
    assert "reused" in capsys.readouterr().out
    # a run directory now means its selected.pt
    from biped_mj.control.pipelines import resolve_checkpoint

    assert resolve_checkpoint(run) == run / "selected.pt"
    (run / "selected.pt").unlink()
    assert resolve_checkpoint(run).name == "ckpt_epoch000003.pt"


def test_select_tracks_sets_without_selecting_on_them(runs, data, tmp_path) -> None:
    """--track sets are evaluated at every checkpoint (Fig. 9) but the choice uses --grids only."""
    import shutil

    from biped_mj.experiments.evaluation import read_selection_table

    run = runs["torque"]
    other = tmp_path / "other.csv"
    shutil.copy(data["configs"], other)
    table = tmp_path / "sel_track.csv"
    args = ["eval", "--pipeline", "torque", "--checkpoint", str(run), "--select",
            "--grids", str(data["configs"]), "--track", str(other), "--final", "none",
            "--seconds", "0.2", "--threads", "1", "--no-mse", "--out", str(table),
            "--eval-dir", str(tmp_path / "ev")]  # fmt: skip
    assert main(args) == 0
    rows = read_selection_table(table)
    assert all(r["other_n"] == 2 and r["two_n"] == 2 for r in rows)
    assert (tmp_path / "ev" / "other_epoch000002.csv").exists()
    best = max(rows, key=lambda r: (r["two_walks"], -r["epoch"]))
    assert next(r for r in rows if r["selected"])["epoch"] == best["epoch"]
    sel = json.loads((run / "selected.json").read_text())
    assert sel["selection_sets"] == ["two"] and sel["tracked_sets"] == ["other"]
    assert set(sel["scores"]) == {"two", "other"}
    header = [ln for ln in table.read_text().splitlines() if ln.startswith("# tracked_sets")]
    assert header == ['# tracked_sets: ["other"]']


def test_results_against_the_cpg(runs, tmp_path, capsys) -> None:
    """`biped-mj results`: a selection, the CPG on the same configurations, table and maps."""
    import shutil

    run = tmp_path / "run"
    shutil.copytree(runs["torque"], run, ignore=shutil.ignore_patterns("selected*", "eval"))
    sel_set = tmp_path / "tiny_val.csv"
    sel_set.write_text("u0,ramp_deg\n4.5,0\n6,2\n")
    cpg_dir = tmp_path / "cpg"
    assert main(["grid", "--configs", str(sel_set), "--seconds", "0.2", "--threads", "1",
                 "--out", str(cpg_dir / "cpg_mujoco_val.csv")]) == 0  # fmt: skip
    assert main(["eval", "--pipeline", "torque", "--checkpoint", str(run), "--select",
                 "--grids", str(sel_set), "--final", "none", "--seconds", "0.2", "--no-mse",
                 "--threads", "1"]) == 0  # fmt: skip
    capsys.readouterr()
    out = tmp_path / "t.md"
    assert main(["results", str(run), "--cpg", str(cpg_dir), "--out", str(out),
                 "--maps", str(tmp_path / "maps")]) == 0  # fmt: skip
    text = out.read_text()
    assert "| run | L2 |" in text and "tiny_val" in text
    line = [ln for ln in text.splitlines() if "tiny_val" in ln][0]
    assert "/2 (" in line  # both counts are out of the 2 configurations
    assert (tmp_path / "maps" / "run_tiny_val.png").stat().st_size > 0
    # CPG results simulated for another duration are refused, naming both durations
    assert main(["grid", "--configs", str(sel_set), "--seconds", "0.1", "--threads", "1",
                 "--no-resume", "--out", str(cpg_dir / "cpg_mujoco_val.csv")]) == 0  # fmt: skip
    assert main(["results", str(run), "--cpg", str(cpg_dir)]) == 2
    assert "0.1 s" in capsys.readouterr().err
    # a run without a selection is a clear error
    assert main(["results", str(tmp_path), "--cpg", str(cpg_dir)]) == 2
    assert "selected.json" in capsys.readouterr().err


def test_select_epoch_filter(runs, data, tmp_path, capsys) -> None:
    import shutil

    from biped_mj.experiments.evaluation import read_selection_table

    run = tmp_path / "run"
    shutil.copytree(runs["torque"], run, ignore=shutil.ignore_patterns("selected*", "eval"))
    base = ["eval", "--pipeline", "torque", "--checkpoint", str(run), "--select",
            "--grids", str(data["configs"]), "--final", "none", "--seconds", "0.1", "--no-mse",
            "--threads", "1", "--out", str(tmp_path / "s.csv")]  # fmt: skip
    assert main(base + ["--epochs", "3"]) == 0
    assert [r["epoch"] for r in read_selection_table(tmp_path / "s.csv")] == [3]
    assert main(base + ["--epochs", "9"]) == 2
    assert "--epochs 9" in capsys.readouterr().err
    assert main(base + ["--epochs", "x:1"]) == 2
    assert "'x:1'" in capsys.readouterr().err


# ----------------------------------------------------------------------------- rollout / video


def _pipeline_args(runs, pipeline: str) -> list[str]:
    net = runs["torque"] if pipeline == "torque" else runs["position"]
    extra = {"torque": [], "nn+pid": ["--pid-rate", "200", "--pid-reference", "hold"],
             "nn+nn": ["--replacement", str(runs["pid"])]}[pipeline]  # fmt: skip
    return ["--controller", pipeline, "--checkpoint", str(net), *extra]


@pytest.mark.parametrize(("pipeline", "engine"), [("torque", "mujoco"), ("torque", "reference"),
                                                  ("nn+pid", "mujoco"), ("nn+nn", "mujoco")])
def test_rollout_with_network_pipeline(runs, tmp_path, monkeypatch, capsys, pipeline,
                                       engine) -> None:  # fmt: skip
    from biped_mj.control.pipelines import LoadedNet, resolve_checkpoint
    from biped_mj.viz.rerun_log import load_traj

    monkeypatch.chdir(tmp_path)
    out = tmp_path / "traj.npz"
    seconds = 0.1 if engine == "mujoco" else 0.03
    rc = main(["rollout", "--engine", engine, *_pipeline_args(runs, pipeline), "--u0", "4.5",
               "--seconds", str(seconds), "--every", "50", "-o", str(out)])  # fmt: skip
    assert rc == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["traj.npz"]
    text = capsys.readouterr().out
    assert text.startswith(f"{pipeline}: ") and "(epoch " in text and "wrote" in text
    with np.load(out) as z:
        meta = json.loads(str(z["meta"]))
        torque, t = z["torque"], z["t"]
    assert meta["controller"] == pipeline and meta["cpg"] is None
    desc = meta["pipeline"]
    assert desc["controller"] == pipeline
    ckpt = resolve_checkpoint(runs["torque" if pipeline == "torque" else "position"])
    assert desc["checkpoint"]["path"] == str(ckpt)
    assert desc["checkpoint"]["epoch"] == LoadedNet.load(ckpt).epoch > 0
    assert desc["checkpoint"]["scenario"] == ("torque" if pipeline == "torque" else "position")
    if pipeline == "nn+nn":
        assert desc["replacement"]["path"] == str(resolve_checkpoint(runs["pid"]))
    else:
        assert "replacement" not in desc
    if pipeline == "nn+pid":
        assert desc["pid"]["rate_hz"] == 200.0 and desc["pid"]["reference"] == "hold"
    else:
        assert "pid" not in desc
    assert len(t) == round(seconds / 1e-4 / 50) + 1
    assert np.isfinite(torque[:-1]).all() and np.abs(torque[:-1]).max() > 0  # the network drove
    assert load_traj(out)["meta"]["pipeline"] == desc  # the Rerun loader reads it


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--controller", "torque"], "needs a checkpoint"),
        (["--controller", "nn+nn", "--checkpoint", "POSITION"], "replacement"),
        (["--controller", "torque", "--checkpoint", "TORQUE", "--replacement", "PID"],
         "'torque' takes no replacement"),
        (["--controller", "torque", "--checkpoint", "NOPE"], "no-such.pt"),
        (["--controller", "nn+nn", "--checkpoint", "POSITION", "--replacement", "NOPE"],
         "no-such.pt"),
        (["--controller", "torque", "--checkpoint", "POSITION"], "torque pipeline"),
        (["--controller", "torque", "--checkpoint", "TORQUE", "--pid-rate", "200"],
         "--controller nn+pid"),
        (["--controller", "nn+pid", "--checkpoint", "POSITION", "--pid-reference", "x"],
         "--pid-reference"),
        (["--checkpoint", "TORQUE"], "'cpg'"),
        (["--controller", "torque", "--checkpoint", "TORQUE", "--torques", "1,1,1,1,1,1"],
         "--torques"),
    ],
)
def test_rollout_pipeline_bad_combinations_exit_2(runs, tmp_path, monkeypatch, capsys, args,
                                                  fragment) -> None:  # fmt: skip
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    paths = {"TORQUE": str(runs["torque"]), "POSITION": str(runs["position"]),
             "PID": str(runs["pid"]), "NOPE": str(tmp_path / "no-such.pt")}  # fmt: skip
    argv = ["rollout", "--seconds", "0.05", "-o", str(work / "traj.npz"),
            *(paths.get(a, a) for a in args)]  # fmt: skip
    try:
        rc = main(argv)
    except SystemExit as e:  # argparse's own checks (choices)
        rc = e.code
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("biped-mj") and "error" in err, err
    assert fragment in err, err
    assert list(work.iterdir()) == []


def test_video_with_network_pipeline(runs, tmp_path, capsys) -> None:
    from biped_mj.viz.video import setup_mediapy

    out = tmp_path / "nn.mp4"
    rc = main(["video", *_pipeline_args(runs, "nn+pid"), "--u0", "4.5", "--seconds", "0.1",
               "--fps", "20", "--width", "64", "--height", "48", "-o", str(out)])  # fmt: skip
    assert rc == 0
    text = capsys.readouterr().out
    assert text.startswith("nn+pid: ") and "wrote" in text
    assert setup_mediapy().read_video(out).shape[0] == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["nn.mp4"]
    bad = tmp_path / "bad.mp4"
    assert main(["video", "--controller", "nn+pid", "-o", str(bad)]) == 2
    assert "needs a checkpoint" in capsys.readouterr().err and not bad.exists()


def test_rollout_spec_pipeline_checks(runs, tmp_path) -> None:
    from biped_mj.control import pipelines as nn_pipelines
    from biped_mj.experiments import rollout

    assert rollout.PIPELINES == nn_pipelines.PIPELINES
    with pytest.raises(ValueError, match="'torque' needs a checkpoint"):
        rollout.RolloutSpec(controller="torque")
    with pytest.raises(ValueError, match="no-such.pt"):
        rollout.RolloutSpec(controller="nn+pid", checkpoint=tmp_path / "no-such.pt")
    with pytest.raises(ValueError, match="PID settings only apply"):
        rollout.RolloutSpec(controller="torque", checkpoint=runs["torque"], pid={})
    with pytest.raises(ValueError, match="'cpg'"):
        rollout.RolloutSpec(replacement=runs["pid"])
    spec = rollout.RolloutSpec(controller="torque", checkpoint=runs["torque"], seconds=0.1)
    f = spec.pipeline_factory()
    assert spec.replace(every=5).pipeline_factory() is f  # the networks are loaded once
    assert isinstance(rollout.make_controller(spec), nn_pipelines.TorqueNN)
    assert rollout.RolloutSpec().pipeline_factory() is None
