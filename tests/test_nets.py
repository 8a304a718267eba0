"""Networks: architectures, weight counts, step path, dropout, closed-loop controller."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from biped_mj.control.network import NetworkController, apply_scaling, invert_scaling
from biped_mj.learning.nets import (
    ARCHITECTURE_NAMES,
    NetConfig,
    architecture,
    build,
    count_parameters,
    count_weights,
)

# Weight counts documented in biped_mj.learning.nets for 32 inputs and 6 outputs.
WEIGHTS_32_6 = {
    "c1": 17106,
    "c2": 37506,
    "c3": 30016,
    "c4": 52606,
    "c5": 111306,
    "ffn3": 17187,
    "ffn5": 16986,
}


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.mark.parametrize("name", ARCHITECTURE_NAMES)
def test_architectures_build_run_and_count(name: str) -> None:
    cfg = architecture(name, 32, 6)
    net = build(cfg)
    assert count_parameters(net) == count_weights(cfg) == WEIGHTS_32_6[name]
    out, state = net(torch.randn(2, 5, 32))
    assert out.shape == (2, 5, 6)
    assert len(state) == sum(t == "lstm" for t, _ in cfg.layers)
    assert NetConfig.from_dict(cfg.to_dict()) == cfg


def test_ffn_sized_like_c1() -> None:
    for n_in, n_out in [(32, 6), (10, 4)]:
        c1 = count_weights(architecture("c1", n_in, n_out))
        for name in ("ffn3", "ffn5"):
            cfg = architecture(name, n_in, n_out)
            assert len(cfg.layers) == int(name[-1])
            assert abs(count_weights(cfg) - c1) / c1 < 0.02


def test_bad_configs_raise() -> None:
    with pytest.raises(ValueError, match="c9"):
        architecture("c9", 3, 2)
    with pytest.raises(ValueError, match="gru"):
        NetConfig("lstm", 3, 2, [("gru", 4)])
    with pytest.raises(ValueError, match="-1"):
        NetConfig("lstm", 3, 2, [("lstm", -1)])
    with pytest.raises(ValueError, match="1.5"):
        NetConfig("lstm", 3, 2, [("lstm", 4)], dropout=1.5)
    with pytest.raises(ValueError, match="lstm"):
        NetConfig("ffn", 3, 2, [("lstm", 4)])


@pytest.mark.parametrize("batch", [1, 4])
@pytest.mark.parametrize("name", ARCHITECTURE_NAMES)
def test_step_equals_sequence(name: str, batch: int) -> None:
    torch.manual_seed(0)
    net = build(architecture(name, 5, 3)).eval()
    x = torch.randn(batch, 30, 5)
    with torch.no_grad():
        full, full_state = net(x)
        state = None
        steps = []
        for t in range(x.shape[1]):
            y, state = net.step(x[:, t], state)
            steps.append(y)
    assert torch.equal(torch.stack(steps, 1), full)
    for (h1, c1), (h2, c2) in zip(state, full_state, strict=True):
        assert torch.equal(h1, h2) and torch.equal(c1, c2)


def test_dropout_only_in_train_mode() -> None:
    torch.manual_seed(0)
    cfg = architecture("c1", 4, 2, dropout=0.2)
    net = build(cfg)
    plain = build(architecture("c1", 4, 2))
    plain.load_state_dict(net.state_dict())
    x = torch.randn(3, 20, 4)
    net.train()
    a, _ = net(x)
    b, _ = net(x)
    assert not torch.equal(a, b)
    net.eval()
    plain.eval()
    assert torch.equal(net(x)[0], net(x)[0])
    assert torch.equal(net(x)[0], plain(x)[0])


def _metadata(n_in: int, n_out: int) -> dict:
    lo_in = -np.arange(1, n_in + 1, dtype=float)
    hi_in = np.arange(1, n_in + 1, dtype=float) * 2
    hi_in[0] = lo_in[0]  # a zero-range channel passes through
    return {
        "scaling_in": {
            "min": lo_in.tolist(),
            "max": hi_in.tolist(),
            "names": [f"in{i}" for i in range(n_in)],
        },
        "scaling_out": {
            "min": [-10.0] * n_out,
            "max": [30.0] * n_out,
            "names": [f"out{i}" for i in range(n_out)],
        },
    }


def test_scaling_roundtrip() -> None:
    meta = _metadata(3, 2)
    s = meta["scaling_in"]
    x = np.array([[5.0, -2.0, 6.0], [0.0, 4.0, -3.0]])
    z = apply_scaling(x, s)
    np.testing.assert_allclose(z[:, 0], x[:, 0])  # zero range: unchanged
    np.testing.assert_allclose(z[0, 1:], [-0.5, 0.5])
    np.testing.assert_allclose(z[1, 1:], [0.5, -0.5])
    np.testing.assert_allclose(invert_scaling(z, s), x)


def test_controller_steps_equal_sequence_and_select() -> None:
    torch.manual_seed(1)
    n_in, n_out, T, n = 4, 2, 25, 3
    net = build(architecture("c2", n_in, n_out))
    meta = _metadata(n_in, n_out)
    ctrl = NetworkController(net, meta)
    rng = np.random.default_rng(0)
    phys = rng.normal(size=(n, T, n_in)) * 3
    ctrl.reset(n)
    outs = np.stack([ctrl(phys[:, t]) for t in range(T)], 1)
    scaled = torch.as_tensor(apply_scaling(phys, meta["scaling_in"]), dtype=torch.float32)
    with torch.no_grad():
        ref = net.eval()(scaled)[0].double().numpy()
    np.testing.assert_array_equal(outs, invert_scaling(ref, meta["scaling_out"]))

    # Drop simulation 1 half-way: the others continue exactly as before.
    ctrl.reset(n)
    first = [ctrl(phys[:, t]) for t in range(10)]
    ctrl.select([0, 2])
    rest = [ctrl(phys[[0, 2], t]) for t in range(10, T)]
    np.testing.assert_array_equal(np.stack(first, 1), outs[:, :10])
    np.testing.assert_array_equal(np.stack(rest, 1), outs[[0, 2], 10:])

    # Stepping a subset with ids leaves the others' state untouched.
    ctrl.reset(n)
    for t in range(10):
        ctrl(phys[:, t])
    for t in range(10, T):
        y = ctrl(phys[[2], t], ids=[2])
        np.testing.assert_array_equal(y, outs[[2], t])
    np.testing.assert_array_equal(ctrl(phys[[0, 1], 10], ids=[0, 1]), outs[[0, 1], 10])
    with pytest.raises(ValueError, match="rows"):
        ctrl(phys[:2, 0])


def test_controller_steps_on_its_own_threads_and_restores_the_process_count() -> None:
    """A step runs on the controller's intra-op threads (default one), leaves the process's
    count as it was, and gives the same bits on one thread as on two (what lets the step loop
    run the networks single-threaded without changing a result)."""
    from biped_mj.control.network import INFERENCE_THREADS

    torch.manual_seed(3)
    n_in, n_out, T, n = 32, 6, 12, 700  # the torque network's shape, a full batch
    net = build(architecture("c1", n_in, n_out))
    meta = _metadata(n_in, n_out)
    phys = np.random.default_rng(4).normal(size=(T, n, n_in)) * 3
    seen: list[int] = []
    step = net.step

    def spy(*a, **k):
        seen.append(torch.get_num_threads())
        return step(*a, **k)

    before = torch.get_num_threads()
    outs = {}
    try:
        for threads in (1, 2):
            torch.set_num_threads(2)
            ctrl = NetworkController(net, meta, threads=threads)
            ctrl.reset(n)
            net.step = spy
            outs[threads] = np.stack([ctrl(phys[t]) for t in range(T)])
            net.step = step
            assert torch.get_num_threads() == 2
            assert seen == [threads] * T
            seen.clear()
    finally:
        net.step = step
        torch.set_num_threads(before)
    np.testing.assert_array_equal(outs[1], outs[2])
    assert INFERENCE_THREADS == 1 and NetworkController(net, meta).threads == 1
    with pytest.raises(ValueError, match="threads"):
        NetworkController(net, meta, threads=0)



def test_learned_initial_state_trains_runs_and_is_not_penalised(tmp_path) -> None:
    """A learned (h0, c0) is what forward(state=None), step() and the controller start from;
    training moves it, the checkpoint keeps it, and the L2 term leaves it out."""
    import dataclasses

    from biped_mj.learning.nets import weight_parameters
    from biped_mj.learning.training import TrainConfig, load_model, train

    torch.manual_seed(2)
    cfg = dataclasses.replace(architecture("c2", 4, 2), initial="learned")
    assert NetConfig.from_dict(cfg.to_dict()) == cfg
    assert NetConfig.from_dict(architecture("c2", 4, 2).to_dict()).initial == "zero"
    net = build(cfg)
    learned = [*net.initial_h, *net.initial_c]
    assert len(learned) == 4
    assert not any(p is w for p in learned for w in weight_parameters(net))
    with torch.no_grad():
        for p in learned:
            p.normal_()
    x = torch.randn(3, 12, 4)
    net.eval()
    with torch.no_grad():  # inference, as the controller runs it
        full, _ = net(x)
        zero, _ = net(x, build(architecture("c2", 4, 2)).initial_state(3))
        assert not torch.allclose(full[:, 0], zero[:, 0])  # the learned state changes the start
        state, steps = net.initial_state(3), []
        for t in range(12):
            y, state = net.step(x[:, t], state)
            steps.append(y)
    assert torch.equal(torch.stack(steps, 1), full)
    ctrl = NetworkController(net, _metadata(4, 2))
    ctrl.reset(3)
    assert torch.equal(ctrl.state[0][0], net.initial_h[0].detach().expand(1, 3, -1))

    # two epochs move h0 and c0 (they get gradients); the checkpoint reloads them
    y = torch.randn(3, 12, 2)
    train(TrainConfig(scenario="torque", epochs=2, batch_size=3, device="cpu"), cfg,
          {"train": (x.numpy(), y.numpy())}, {}, tmp_path, progress=False)  # fmt: skip
    model, _ = load_model(tmp_path / "ckpt_epoch000002.pt")
    assert model.config.initial == "learned"
    torch.manual_seed(0)
    start = build(cfg)  # train() seeds 0 before building: its starting point
    moved = [not torch.equal(a.detach(), b.detach())
             for a, b in zip(model.initial_h, start.initial_h, strict=True)]  # fmt: skip
    assert all(moved)
    with pytest.raises(ValueError, match="initial state"):
        NetConfig("lstm", 3, 2, [("lstm", 4)], initial="burnt")
    with pytest.raises(ValueError, match="LSTM"):
        NetConfig("ffn", 3, 2, [("tanh", 4)], initial="learned")


def test_controllers_stepped_together_continue_as_stepped_alone() -> None:
    """step_together gives every controller of two rows or more the bits of its own calls, and
    a lone row to float32 rounding; each controller's state advances as under its own calls."""
    from biped_mj.control.network import step_together

    torch.manual_seed(5)
    n_in, n_out, T = 6, 3, 15
    net = build(architecture("c1", n_in, n_out))
    meta = _metadata(n_in, n_out)
    sizes = [3, 1, 4]
    rng = np.random.default_rng(6)
    phys = [rng.normal(size=(T, k, n_in)) * 3 for k in sizes]
    alone = [NetworkController(net, meta) for _ in sizes]
    together = [NetworkController(net, meta) for _ in sizes]
    for c, k in zip(alone + together, sizes + sizes, strict=True):
        c.reset(k)
    for t in range(T):
        want = [c(x[t]) for c, x in zip(alone, phys, strict=True)]
        got = step_together(together, [x[t] for x in phys])
        for k, w, g in zip(sizes, want, got, strict=True):
            if k > 1:
                np.testing.assert_array_equal(g, w)
            else:
                np.testing.assert_allclose(g, w, rtol=0, atol=1e-4)
    # the states go on: a controller stepped together continues alone as the other does
    np.testing.assert_array_equal(together[0](phys[0][0]), alone[0](phys[0][0]))
    other = build(architecture("c1", n_in, n_out))
    with pytest.raises(ValueError, match="share one network"):
        step_together([together[0], NetworkController(other, meta)], [phys[0][0], phys[0][0]])
    with pytest.raises(ValueError, match="input rows"):
        step_together(together[:2], [phys[0][0], phys[0][0]])
