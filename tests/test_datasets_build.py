"""End to end: a tiny grid builds the three data sets (real CPG rollouts, real decimation)."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from biped_mj.cli import main
from biped_mj.experiments.datasets import (
    ANGLES,
    PID_INPUTS,
    POSITION_INPUTS,
    TORQUE_INPUTS,
    TORQUES,
)
from biped_mj.learning.dataset_files import read_dataset


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    d = tmp_path_factory.mktemp("ds")
    csv = d / "configs.csv"
    csv.write_text("u0,ramp_deg\n4.5,0\n4.0,-2.8\n")
    out = d / "data"
    args = ["datasets", "build", "--out", str(out), "--seconds", "1.0",
            "--pid-gains", "4239.3,534.0,227.0", "--grid-results", str(d / "grids")]  # fmt: skip
    for split in ("train", "val", "test"):
        args += [f"--configs-{split}", str(csv)]
    assert main(args) == 0
    return out, d, args


def test_shapes_and_channel_order(built):
    out, _, _ = built
    for name, ins, outs in (("torque", TORQUE_INPUTS, TORQUES),
                            ("position", POSITION_INPUTS, ANGLES),
                            ("pid", PID_INPUTS, TORQUES)):  # fmt: skip
        ds = read_dataset(out / f"{name}.h5")
        assert ds.scenario == name
        assert list(ds.input_names) == list(ins) and list(ds.output_names) == list(outs)
        x, y, cols = ds.split("train")
        assert x.shape == (2, 100, len(ins)) and y.shape == (2, 100, len(outs))
        # scaled with the training split's min/max: every varying channel lies in [-0.5, 0.5];
        # the constant bias input passes through unscaled (1)
        varying = [i for i, n in enumerate(ins) if n != "bias"]
        assert x[..., varying].min() >= -0.5 - 1e-5 and x[..., varying].max() <= 0.5 + 1e-5
        if "bias" in ins:
            np.testing.assert_array_equal(x[..., ins.index("bias")], 1.0)
        assert set(cols) >= {"u0", "ramp_deg"}


def test_torque_inputs_are_physical_after_unscaling(built):
    out, _, _ = built
    ds = read_dataset(out / "torque.h5")
    x, y, cols = ds.physical("train")
    bias = TORQUE_INPUTS.index("bias")
    u0 = TORQUE_INPUTS.index("u0")
    np.testing.assert_allclose(x[:, :, bias], 1.0)
    np.testing.assert_allclose(x[:, :, u0], np.broadcast_to(cols["u0"][:, None], x.shape[:2]),
                               rtol=1e-6)
    th1 = TORQUE_INPUTS.index("theta1")
    assert np.all((x[:, :, th1] > 0.5) & (x[:, :, th1] < 2.7))  # limb angles near pi/2
    # sample 0 is t = 0: the paper's initial thigh angle 0.45 pi (zero-phase filter, no lag)
    np.testing.assert_allclose(x[:, 0, th1], 0.45 * np.pi, atol=2e-3)


def test_self_describing_and_rebuild_replaces(built, capsys):
    out, d, args = built
    with h5py.File(out / "torque.h5") as f:
        assert f.attrs["format"] == "biped-mj-dataset"
        assert json.loads(f.attrs["cpg_params"])["p_af"] == 100.0
        assert "filter" in f.attrs and "command" in f.attrs
    before = (out / "torque.h5").stat().st_mtime_ns
    # the rule of every command: a successful run replaces its outputs (atomically); the
    # finished chunks in <out>/.build make the rebuild cheap
    assert main(args) == 0
    assert (out / "torque.h5").stat().st_mtime_ns != before
    assert (d / "grids" / "cpg_mujoco_train.csv").exists()


def test_bad_arguments(tmp_path):
    assert main(["datasets", "build", "--out", str(tmp_path), "--seconds", "0",
                 "--configs-train", "nope.csv"]) == 2  # fmt: skip
    assert main(["datasets", "build", "--out", str(tmp_path), "--pid-gains", "1,2"]) == 2
    assert not (tmp_path / "torque.h5").exists()


def test_train_split_alone_shares_the_full_build(built, tmp_path):
    """--splits train writes data sets of the training split only, equal to the full build's
    training split, and reuses the full build's finished chunks (no simulation)."""
    import shutil

    out, d, args = built
    early = tmp_path / "data"
    shutil.copytree(out / ".build", early / ".build")
    args = [a if a != str(out) else str(early) for a in args]
    args = [a for a in args if not a.startswith("--grid-results") and a != str(d / "grids")]
    assert main([*args, "--no-pid", "--splits", "train"]) == 0
    full, part = read_dataset(out / "torque.h5"), read_dataset(early / "torque.h5")
    assert tuple(part.splits) == ("train",)
    x_full, y_full, _ = full.split("train")
    x_part, y_part, _ = part.split("train")
    np.testing.assert_array_equal(x_full, x_part)
    np.testing.assert_array_equal(y_full, y_part)
    for bad in ("val", "train,train", "train,dev"):
        assert main([*args, "--splits", bad]) == 2
