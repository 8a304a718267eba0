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
    capsys.readouterr()
    assert main(args) == 0
    assert (out / "torque.h5").stat().st_mtime_ns != before
    assert (d / "grids" / "cpg_mujoco_train.csv").exists()
    # every file written is named: the data sets, the grid results and maps, the kept chunks
    text = capsys.readouterr().out
    for f in sorted(p for p in d.rglob("*") if p.is_file() and p.name != "configs.csv"):
        assert str(f) in text or str(out / ".build") in text, f


def test_bad_arguments(tmp_path):
    with pytest.raises(SystemExit) as exc:  # refused while parsing, by --seconds' validator
        main(["datasets", "build", "--out", str(tmp_path), "--seconds", "0",
              "--configs-train", "nope.csv"])  # fmt: skip
    assert exc.value.code == 2
    assert main(["datasets", "build", "--out", str(tmp_path), "--configs-train",
                 "nope.csv"]) == 2  # fmt: skip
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


#: per-joint PID limits (Tr1..Tr6, N m) under which the fixture's PID still walks its two
#: patterns for 1 s, with Tr1..Tr3 saturating (unclipped peaks about 450, 290, 300, 92 N m)
PID_LIMITS = [400.0, 270.0, 280.0, 90.0, 50.0, 50.0]


def _pid_only_args(built, tmp_path, *extra):
    """The fixture's build, writing only a PID data set into tmp_path from its chunks."""
    import shutil

    out, d, args = built
    early = tmp_path / "data"
    shutil.copytree(out / ".build", early / ".build")
    args = [a if a != str(out) else str(early) for a in args]
    args = [a for a in args if not a.startswith("--grid-results") and a != str(d / "grids")]
    return early, [*args, "--only", "pid", *extra]


def test_pid_data_set_under_a_torque_limit(built, tmp_path):
    """--only pid --out-pid FILE --pid-torque-limit (six values): only that file is written
    (the CPG patterns from the finished chunks), its targets never exceed the limit, and its
    attributes record it; the PID inputs are those of the full build's unlimited PID run
    until the limit first binds."""
    early, args = _pid_only_args(built, tmp_path, "--out-pid", str(tmp_path / "pid_limit.h5"),
                                 "--pid-torque-limit", ",".join(map(str, PID_LIMITS)))  # fmt: skip
    assert main(args) == 0
    assert sorted(p.name for p in early.iterdir()) == [".build"]  # no torque/position rebuilt
    ds = read_dataset(tmp_path / "pid_limit.h5")
    assert ds.scenario == "pid"
    for split in ds.splits:
        _, y, _ = ds.physical(split)
        assert len(y) and np.all(np.abs(y) <= np.array(PID_LIMITS) * (1 + 1e-5)), split
    _, y, _ = ds.physical("train")
    assert np.isclose(np.abs(y[..., 0]).max(), PID_LIMITS[0], rtol=1e-5)  # the limit binds
    with h5py.File(tmp_path / "pid_limit.h5") as f:
        pid = json.loads(f.attrs["pid"])
        assert pid["torque_limit"] == PID_LIMITS
        assert (pid["kp"], pid["ki"], pid["kd"]) == (4239.3, 534.0, 227.0)
        assert json.loads(f.attrs["pid_torque_limit"]) == PID_LIMITS
        assert "clipped" in json.loads(f.attrs["pid_targets"])
    # the unlimited build's targets go beyond it: the clip is what keeps these within
    _, y_free, _ = read_dataset(built[0] / "pid.h5").physical("train")
    assert np.abs(y_free[..., 0]).max() > PID_LIMITS[0]


def test_pid_data_set_from_a_pid_json_and_a_limits_file(built, tmp_path):
    """--pid-json (a tune-pid report: gains, rate, reference) and --limits FILE (the six
    limits of `biped-mj torque-limits`) into <out>/pid.h5; a --pid-* option overrides the
    JSON."""
    report = tmp_path / "tuned.json"
    report.write_text(json.dumps({"tuned": {"kp": 4239.3, "ki": 534.0, "kd": 227.0, "walks": 2},
                                  "chosen": {"rate_hz": 100.0, "reference": "hold"},
                                  "torque_limit": 10.0}))  # fmt: skip
    limits = tmp_path / "limits.json"
    limits.write_text(json.dumps({"limits": PID_LIMITS}))
    early, args = _pid_only_args(built, tmp_path, "--pid-json", str(report), "--limits",
                                 str(limits))  # fmt: skip
    assert main(args) == 0
    assert sorted(p.name for p in early.iterdir()) == [".build", "pid.h5"]
    with h5py.File(early / "pid.h5") as f:
        pid = json.loads(f.attrs["pid"])
        assert pid["torque_limit"] == PID_LIMITS  # --limits over the report's 10 N m
        assert pid["kp"] == 4239.3 and pid["rate_hz"] == 100.0
        assert json.loads(f.attrs["pid_source"]) == {"settings": str(report),
                                                     "torque_limit": str(limits)}  # fmt: skip
    _, y, _ = read_dataset(early / "pid.h5").physical("train")
    assert np.all(np.abs(y) <= np.array(PID_LIMITS) * (1 + 1e-5))


@pytest.mark.parametrize(("extra", "fragments"), [
    (["--only", "pid", "--no-pid"], ("--no-pid", "--only pid")),
    (["--only", "pid,foo"], ("--only", "pid,foo")),
    (["--no-pid", "--pid-torque-limit", "50"], ("--pid-torque-limit", "not built")),
    (["--only", "torque", "--out-pid", "p.h5"], ("--out-pid", "not built")),
    (["--out-pid", "p.csv"], ("--out-pid", ".h5")),
    (["--pid-torque-limit", "1,2"], ("--pid-torque-limit", "six")),
    (["--pid-torque-limit", "0"], ("--pid-torque-limit", "> 0")),
    (["--pid-torque-limit", "50", "--limits", "limits.json"], ("not both",)),
    (["--limits", "bad.json"], ("--limits", "bad.json", "six")),
    (["--pid-json", "bad.json"], ("--pid-json", "bad.json")),
])  # fmt: skip
def test_bad_pid_limit_arguments(tmp_path, monkeypatch, capsys, extra, fragments):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "limits.json").write_text(json.dumps({"limits": PID_LIMITS}))
    (tmp_path / "bad.json").write_text(json.dumps({"limits": [1, 2], "kp": -1}))
    (tmp_path / "cfg.csv").write_text("u0,ramp_deg\n4.5,0\n")
    before = sorted(p.name for p in tmp_path.iterdir())
    argv = ["datasets", "build", "--out", "dd", "--seconds", "0.01", *extra]
    for split in ("train", "val", "test"):
        argv += [f"--configs-{split}", "cfg.csv"]
    try:
        rc = main(argv)
    except SystemExit as e:  # argparse's refusal of a bad --pid-torque-limit
        rc = e.code
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    for f in fragments:
        assert f in err, (f, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing simulated or written
