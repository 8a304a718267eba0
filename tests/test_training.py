"""Training: eq. 15 loss, L2 term, determinism, resume, checkpoints, config validation."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
import torch

import biped_mj
from biped_mj.control.network import NetworkController, apply_scaling
from biped_mj.errors import BipedError
from biped_mj.learning.nets import architecture, build, weight_parameters
from biped_mj.learning.training import (
    TrainConfig,
    check_resume_data,
    dataset_metadata,
    l2_penalty,
    list_checkpoints,
    load_checkpoint,
    load_model,
    objective,
    save_checkpoint,
    sequence_loss,
    train,
)

N_IN, N_OUT = 3, 2


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _data(p: int = 8, t: int = 50, seed: int = 0) -> dict:
    """Tiny learnable data set: outputs are smoothed functions of the inputs."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-0.5, 0.5, size=(p, t, N_IN)).astype(np.float32)
    y = np.stack(
        [np.cumsum(x[..., 0], axis=1) / t, 0.5 * np.tanh(x[..., 1] + x[..., 2])], axis=-1
    ).astype(np.float32)
    return {"train": (x[:-2], y[:-2]), "val": (x[-2:], y[-2:])}


METADATA = {
    "input_names": ["a", "b", "c"],
    "output_names": ["u1", "u2"],
    "scaling_in": {"min": [-1.0, 0.0, 2.0], "max": [1.0, 10.0, 2.0], "names": ["a", "b", "c"]},
    "scaling_out": {"min": [-50.0, -5.0], "max": [50.0, 5.0], "names": ["u1", "u2"]},
    "dataset": {"path": "data/flat.h5", "attrs": {"dt": np.float64(0.01), "n": np.int64(8)}},
}


def _config(**kw) -> TrainConfig:
    base = {
        "scenario": "test",
        "l2": 0.005,
        "batch_size": 4,
        "epochs": 4,
        "save_every": 1,
        "seed": 3,
        "device": "cpu",
    }
    base.update(kw)
    return TrainConfig(**base)


def _losses(out_dir: Path) -> list[float]:
    with open(out_dir / "log.csv") as f:
        return [float(r["loss"]) for r in csv.DictReader(f)]


def test_loss_matches_hand_computation() -> None:
    torch.manual_seed(0)
    net = build(architecture("c1", N_IN, N_OUT))
    x = torch.randn(3, 7, N_IN)
    d = torch.randn(3, 7, N_OUT)
    dt, l2, n = 0.01, 0.05, 11
    o = net(x)[0].detach().double().numpy()
    dd = d.double().numpy()
    per_pattern = [
        dt / 2 * sum(np.sum((o[p, t] - dd[p, t]) ** 2) for t in range(7)) for p in range(3)
    ]
    data = float(np.mean(per_pattern))
    w = np.concatenate([p.detach().double().numpy().ravel() for p in weight_parameters(net)])
    reg = l2 * float(w @ w) / (2 * n)
    # Biases are not penalised; the three weight matrices are (LSTM ih, hh; regression).
    assert len(weight_parameters(net)) == 3
    with torch.no_grad():
        assert float(sequence_loss(net(x)[0], d, dt)) == pytest.approx(data, rel=1e-5)
        assert float(l2_penalty(net, l2, n)) == pytest.approx(reg, rel=1e-5)
        assert float(l2_penalty(net, 0.0, n)) == 0.0
        total, data_t = objective(net, x, d, dt, l2, n)
    assert float(total) == pytest.approx(data + reg, rel=1e-5)
    assert float(data_t) == pytest.approx(data, rel=1e-5)


def test_gradient_steps_reduce_loss(tmp_path: Path) -> None:
    train(
        _config(epochs=15, batch_size=6, save_every=100, l2=0.0, lr=1e-2),
        architecture("c1", N_IN, N_OUT),
        _data(),
        METADATA,
        tmp_path,
        progress=False,
    )
    losses = _losses(tmp_path)
    assert len(losses) == 15
    assert losses[-1] < 0.5 * losses[0]
    # Only the last epoch is checkpointed when save_every exceeds the run.
    assert [e for e, _ in list_checkpoints(tmp_path)] == [15]


def test_deterministic_and_resume_equals_uninterrupted(tmp_path: Path) -> None:
    cfg = _config()
    net_cfg = architecture("c3", N_IN, N_OUT, dropout=0.1)
    data = _data()
    final_a = train(cfg, net_cfg, data, METADATA, tmp_path / "a", progress=False)
    final_b = train(cfg, net_cfg, data, METADATA, tmp_path / "b", progress=False)
    assert _losses(tmp_path / "a") == _losses(tmp_path / "b")

    # "Interrupt" run b after epoch 2: drop the later checkpoints, then resume.
    for epoch, path in list_checkpoints(tmp_path / "b"):
        if epoch > 2:
            path.unlink()
    assert train(cfg, net_cfg, data, METADATA, tmp_path / "b", progress=False) == final_b
    a, b = load_checkpoint(final_a), load_checkpoint(final_b)
    assert a["epoch"] == b["epoch"] == 4
    for k, v in a["model_state"].items():
        assert torch.equal(v, b["model_state"][k]), k
    assert _losses(tmp_path / "a") == _losses(tmp_path / "b")

    # A run with more epochs extends a finished one, exactly like a longer run.
    train(_config(epochs=5), net_cfg, data, METADATA, tmp_path / "a", progress=False)
    long = train(_config(epochs=5), net_cfg, data, METADATA, tmp_path / "c", progress=False)
    assert _losses(tmp_path / "a") == _losses(tmp_path / "c")
    a5 = load_checkpoint(tmp_path / "a" / "ckpt_epoch000005.pt")["model_state"]
    for k, v in load_checkpoint(long)["model_state"].items():
        assert torch.equal(v, a5[k]), k

    # Resuming with a different hyper-parameter is refused.
    with pytest.raises(ValueError, match="l2"):
        train(_config(l2=0.5, epochs=6), net_cfg, data, METADATA, tmp_path / "a", progress=False)


def test_checkpoint_contents_and_controller(tmp_path: Path) -> None:
    cfg = _config(epochs=2, save_every=2, l2=0.0)
    net_cfg = architecture("c1", N_IN, N_OUT)
    path = train(cfg, net_cfg, _data(), METADATA, tmp_path, progress=False)
    assert path == tmp_path / "ckpt_epoch000002.pt"
    assert not list(tmp_path.glob("*.tmp"))
    ckpt = load_checkpoint(path)
    assert ckpt["format"] == "biped-mj-checkpoint"
    assert ckpt["package_version"] == biped_mj.__version__
    assert ckpt["net_config"] == net_cfg.to_dict()
    assert TrainConfig.from_dict(ckpt["train_config"]) == cfg
    assert ckpt["metadata"]["dataset"]["attrs"] == {"dt": 0.01, "n": 8}
    assert ckpt["metadata"]["scaling_in"] == METADATA["scaling_in"]
    assert ckpt["epoch"] == 2 and np.isfinite(ckpt["loss"])
    assert {"model_state", "optimizer_state", "rng", "history"} <= set(ckpt)
    with open(tmp_path / "log.csv") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["epoch"]) for r in rows] == [1, 2]
    assert float(rows[-1]["loss"]) == pytest.approx(ckpt["loss"])
    assert float(rows[-1]["epochs_per_s"]) > 0 and float(rows[-1]["val_loss"]) >= 0

    # The checkpoint reloads into a controller identical to one built from the network.
    net, _ = load_model(path)
    a = NetworkController(path)
    b = NetworkController(net, METADATA)
    phys = np.random.default_rng(1).normal(size=(2, 6, N_IN))
    a.reset(2)
    b.reset(2)
    for t in range(6):
        np.testing.assert_array_equal(a(phys[:, t]), b(phys[:, t]))
    # Zero-range input channel 2 passes through; outputs come back in physical units.
    scaled = torch.as_tensor(apply_scaling(phys, METADATA["scaling_in"]), dtype=torch.float32)
    with torch.no_grad():
        raw = net(scaled)[0][:, -1].double().numpy()
    c = NetworkController.from_checkpoint(path)
    c.reset(2)
    for t in range(6):
        y = c(phys[:, t])
    np.testing.assert_allclose(y, (raw + 0.5) * np.array([100.0, 10.0]) + [-50.0, -5.0])

    # A checkpoint round-trips through save_checkpoint as well.
    again = save_checkpoint(tmp_path / "copy.pt", net, net_cfg, cfg, METADATA, epoch=2)
    assert load_checkpoint(again)["metadata"] == ckpt["metadata"]


def test_resume_data_check(tmp_path: Path) -> None:
    """check_resume_data: the epoch a run resumes at, or a BipedError naming what differs
    when its checkpoints were trained on another data set (or the same file built again)."""
    net_cfg = architecture("c1", N_IN, N_OUT)
    meta = {**METADATA, "scenario": "test",
            "dataset": {**METADATA["dataset"], "attrs": {"created": "2026-12-01T00:00:00"}}}
    assert check_resume_data(tmp_path / "empty", meta) is None
    net = build(net_cfg)
    save_checkpoint(tmp_path / "ckpt_epoch000003.pt", net, net_cfg, None, meta, epoch=3)
    assert check_resume_data(tmp_path, meta) == 3
    assert check_resume_data(tmp_path, {**meta, "arch": "ffn3"}) == 3  # not a data set key
    other = {**meta, "scaling_out": {**meta["scaling_out"], "max": [60.0, 5.0]}}
    with pytest.raises(BipedError, match=r"another data set \(differs in scaling_out\)"):
        check_resume_data(tmp_path, other)
    rebuilt = {**meta, "dataset": {**meta["dataset"], "attrs": {"created": "2026-12-02T00:00:00"}}}
    with pytest.raises(BipedError, match="dataset created"):
        check_resume_data(tmp_path, rebuilt)


def test_dataset_metadata_of_a_data_set(tmp_path: Path) -> None:
    from biped_mj.learning.dataset_files import SplitData, read_dataset, write_dataset
    from biped_mj.learning.scaling import MinMaxScaling

    x, y = _data()["train"]
    cols = {"u0": np.linspace(4.0, 6.0, len(x)), "ramp_deg": np.zeros(len(x))}
    s_in = MinMaxScaling.fit(x, ["a", "b", "c"])
    s_out = MinMaxScaling.fit(y, ["u1", "u2"])
    path = write_dataset(tmp_path / "d.h5", "torque", {"train": SplitData(x, y, cols)},
                         ["a", "b", "c"], ["u1", "u2"], ["rad"] * 3, ["N m"] * 2, s_in, s_out,
                         meta={"seconds": 0.5})  # fmt: skip
    ds = read_dataset(path)
    meta = dataset_metadata(ds, "c1")
    assert meta["arch"] == "c1" and meta["command"] == meta["provenance"]["command"]
    assert meta["input_names"] == ["a", "b", "c"] and meta["output_names"] == ["u1", "u2"]
    assert meta["scaling_in"] == s_in.to_dict() and meta["scenario"] == "torque"
    assert meta["dataset"]["splits"] == {"train": len(x)}
    assert meta["dataset"]["path"] == str(path.resolve())
    assert meta["dataset"]["attrs"]["seconds"] == 0.5


def test_not_a_checkpoint(tmp_path: Path) -> None:
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint at all")
    with pytest.raises(ValueError, match="not a biped-mj checkpoint"):
        load_checkpoint(junk)
    other = tmp_path / "other.pt"
    torch.save({"state_dict": {}}, other)
    with pytest.raises(ValueError, match="not a biped-mj checkpoint"):
        load_checkpoint(other)
    with pytest.raises(ValueError, match="not a biped-mj checkpoint"):
        NetworkController(other)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("l2", -0.1),
        ("batch_size", 0),
        ("epochs", 0),
        ("save_every", -2),
        ("lr", 0.0),
        ("device", "tpu"),
        ("horizon_start", -1),
        ("horizon_epochs", -3),
    ],
)
def test_bad_train_config(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=str(value)):
        _config(**{field: value})


def test_data_shape_mismatch(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="inputs"):
        train(
            _config(),
            architecture("c1", N_IN + 1, N_OUT),
            _data(),
            METADATA,
            tmp_path,
            progress=False,
        )


def test_horizon_curriculum(tmp_path: Path) -> None:
    """The loss covers the first horizon(e) steps, growing to the whole sequence."""
    cfg = _config(horizon_start=10, horizon_epochs=4, epochs=6, l2=0.0)
    assert [cfg.horizon(e, 50) for e in range(1, 7)] == [10, 20, 30, 40, 50, 50]
    assert _config().horizon(1, 50) == 50  # off by default
    train(cfg, architecture("c1", N_IN, N_OUT), _data(), METADATA, tmp_path, progress=False)
    with open(tmp_path / "log.csv") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["horizon"]) for r in rows] == [10, 20, 30, 40, 50, 50]
    # the first epoch's loss sums 10 steps only: well below a whole-sequence epoch's
    full = tmp_path / "full"
    train(_config(epochs=1, l2=0.0), architecture("c1", N_IN, N_OUT), _data(), METADATA, full,
          progress=False)  # fmt: skip
    assert float(rows[0]["loss"]) < 0.5 * _losses(full)[0]


def test_matlab_initialisation() -> None:
    """Glorot inputs, orthogonal recurrent weights, forget-gate bias 1, zero other biases."""
    torch.manual_seed(0)
    cfg = architecture("c1", N_IN, N_OUT)
    cfg.init = "matlab"
    net = build(cfg)
    lstm = net.hidden[0]
    h = lstm.hidden_size
    w_hh = lstm.weight_hh_l0.detach()
    assert torch.allclose(w_hh.T @ w_hh, torch.eye(h), atol=1e-5)
    bound = (6.0 / (N_IN + 4 * h)) ** 0.5
    assert lstm.weight_ih_l0.abs().max() <= bound
    b = lstm.bias_ih_l0.detach()
    assert torch.all(b[h : 2 * h] == 1) and torch.all(b[:h] == 0) and torch.all(b[2 * h :] == 0)
    assert torch.all(lstm.bias_hh_l0 == 0) and torch.all(net.regression.bias == 0)
    # the choice is part of the config, so a checkpoint rebuilds the same network
    from biped_mj.learning.nets import NetConfig

    assert NetConfig.from_dict(cfg.to_dict()).init == "matlab"
    assert NetConfig.from_dict({k: v for k, v in cfg.to_dict().items() if k != "init"}).init \
        == "pytorch"  # fmt: skip
    with pytest.raises(ValueError, match="keras"):
        NetConfig("lstm", 3, 2, [("lstm", 5)], init="keras")


def test_resume_from_checkpoint_without_newer_fields(tmp_path: Path) -> None:
    """A checkpoint written before a config field existed still resumes (defaults filled in)."""
    cfg = _config(epochs=2)
    net_cfg = architecture("c1", N_IN, N_OUT)
    train(cfg, net_cfg, _data(), METADATA, tmp_path, progress=False)
    path = tmp_path / "ckpt_epoch000002.pt"
    ck = load_checkpoint(path)
    del ck["net_config"]["init"]
    for k in ("horizon_start", "horizon_epochs"):
        del ck["train_config"][k]
    torch.save(ck, path)
    train(_config(epochs=3), net_cfg, _data(), METADATA, tmp_path, progress=False)
    assert load_checkpoint(tmp_path / "ckpt_epoch000003.pt")["epoch"] == 3
