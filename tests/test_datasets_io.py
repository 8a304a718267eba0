"""The HDF5 data set format: round trip, overwrite refusal, atomic writes, clear errors."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

import biped_mj
from biped_mj.learning import dataset_files as dio
from biped_mj.learning.decimate import design
from biped_mj.learning.scaling import MinMaxScaling

IN_NAMES = ("theta1", "theta2", "omega1", "bias")
IN_UNITS = ("rad", "rad", "rad/s", "1")
OUT_NAMES = ("tr1", "tr2")
OUT_UNITS = ("N m", "N m")
T = 40


def _split(rng: np.random.Generator, p: int) -> dio.SplitData:
    x = rng.standard_normal((p, T, 4)) * [0.3, 0.2, 2.0, 0.0] + [1.6, 1.4, 0.0, 1.0]
    y = 50.0 * rng.standard_normal((p, T, 2))
    pats = {
        "u0": np.linspace(5.0, 6.0, p),
        "ramp_deg": np.linspace(-2.0, 2.0, p),
        "mean_speed": rng.uniform(0.8, 1.2, p),
        "fell": np.arange(p) % 2 == 0,
    }
    return dio.SplitData(x, y, pats)


def _splits(seed: int = 0) -> dict[str, dio.SplitData]:
    rng = np.random.default_rng(seed)
    return {"train": _split(rng, 6), "val": _split(rng, 2), "test": _split(rng, 3)}


def _write(path, splits=None, **kw):
    splits = splits or _splits()
    s_in = MinMaxScaling.fit(splits["train"].inputs, IN_NAMES)
    s_out = MinMaxScaling.fit(splits["train"].outputs, OUT_NAMES)
    meta = {
        "cpg_params": {"tau": 0.05, "w": np.array([1.0, 2.0])},
        "grid": {"u0": [5.0, 6.0], "ramp_deg": (-2, 2)},
        "filter": design().to_attrs(),
        "seed": 7,
    }
    args = dict(
        scenario="torque",
        splits=splits,
        input_names=IN_NAMES,
        output_names=OUT_NAMES,
        input_units=IN_UNITS,
        output_units=OUT_UNITS,
        scaling_in=s_in,
        scaling_out=s_out,
        meta=meta,
        command="biped-mj make-dataset --scenario torque",
    )
    args.update(kw)
    return dio.write_dataset(path, **args), splits, s_in, s_out


def test_round_trip(tmp_path):
    path = tmp_path / "torque.h5"
    _, splits, s_in, s_out = _write(path)
    ds = dio.read_dataset(path)
    assert ds.scenario == "torque"
    assert ds.input_names == IN_NAMES and ds.output_names == OUT_NAMES
    assert ds.input_units == IN_UNITS and ds.output_units == OUT_UNITS
    assert ds.splits == ("train", "val", "test")
    assert ds.scaling_in.equals(s_in) and ds.scaling_out.equals(s_out)
    assert ds.meta["cpg_params"] == {"tau": 0.05, "w": [1.0, 2.0]}
    assert ds.meta["grid"] == {"u0": [5.0, 6.0], "ramp_deg": [-2, 2]}
    assert ds.meta["seed"] == 7
    assert ds.meta["filter"]["stage_numtaps"] == [s.numtaps for s in design().stages]
    assert ds.provenance["package_version"] == biped_mj.__version__
    assert ds.provenance["command"].startswith("biped-mj make-dataset")
    assert ds.provenance["git_commit"]
    for name, sd in splits.items():
        x, y, pats = ds.split(name)
        assert x.dtype == np.float32 and y.dtype == np.float32
        assert x.shape == sd.inputs.shape and y.shape == sd.outputs.shape
        np.testing.assert_allclose(x, s_in.transform(sd.inputs), atol=1e-6)
        np.testing.assert_allclose(y, s_out.transform(sd.outputs), atol=1e-6)
        assert list(pats) == ["u0", "ramp_deg", "mean_speed", "fell"]
        np.testing.assert_array_equal(pats["u0"], sd.patterns["u0"])
        np.testing.assert_array_equal(pats["fell"], sd.patterns["fell"])
        assert pats["fell"].dtype == bool
        xp, yp, _ = ds.physical(name)
        np.testing.assert_allclose(yp, sd.outputs, rtol=1e-5, atol=1e-4)
    x, y, _ = ds.split("train")
    np.testing.assert_allclose(x[..., :3].min(axis=(0, 1)), -0.5, atol=1e-6)
    np.testing.assert_allclose(y.max(axis=(0, 1)), 0.5, atol=1e-6)
    np.testing.assert_array_equal(x[..., 3], 1.0)  # constant bias passed through
    with h5py.File(path, "r") as f:
        assert f.attrs["format"] == "biped-mj-dataset"
        assert f.attrs["format_version"] == 1
        assert "created" in f.attrs and "git_commit" in f.attrs
    text = dio.info(path)
    for word in ("torque", "train: 6 patterns", "theta1", "N m", "filter", "zero phase"):
        assert word in text


def test_refuses_to_overwrite(tmp_path):
    path = tmp_path / "d.h5"
    _write(path)
    before = path.read_bytes()
    with pytest.raises(FileExistsError, match="overwrite=True"):
        _write(path)
    assert path.read_bytes() == before
    _write(path, splits=_splits(seed=3), overwrite=True)
    assert path.read_bytes() != before


def test_atomic_when_writing_fails(tmp_path, monkeypatch):
    path = tmp_path / "d.h5"
    calls = []
    real = dio._write_split

    def failing(f, name, *a, **k):
        calls.append(name)
        if name == "val":
            raise RuntimeError("disk full (simulated)")
        return real(f, name, *a, **k)

    monkeypatch.setattr(dio, "_write_split", failing)
    with pytest.raises(RuntimeError, match="simulated"):
        _write(path)
    assert calls == ["train", "val"]  # it failed midway
    assert not path.exists()
    assert list(tmp_path.iterdir()) == []
    # An existing file survives a failed overwrite untouched.
    monkeypatch.setattr(dio, "_write_split", real)
    _write(path)
    before = path.read_bytes()
    monkeypatch.setattr(dio, "_write_split", failing)
    with pytest.raises(RuntimeError):
        _write(path, overwrite=True)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["d.h5"]


def test_not_a_dataset(tmp_path):
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f.create_dataset("x", data=np.zeros(3))
    with pytest.raises(ValueError, match=r"other\.h5.*'format'"):
        dio.read_dataset(other)
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"not hdf5 at all")
    with pytest.raises(ValueError, match="not an HDF5 file"):
        dio.read_dataset(junk)
    partial = tmp_path / "partial.h5"
    with h5py.File(partial, "w") as f:
        f.attrs["format"] = "biped-mj-dataset"
        f.attrs["format_version"] = 1
    with pytest.raises(ValueError, match="channels/inputs"):
        dio.read_dataset(partial)


def test_write_validation(tmp_path):
    path = tmp_path / "d.h5"
    with pytest.raises(ValueError, match="scenario"):
        _write(path, scenario="walk")
    with pytest.raises(ValueError, match="input_units"):
        _write(path, input_units=("rad",))
    bad = _splits()
    del bad["train"].patterns["ramp_deg"]
    with pytest.raises(ValueError, match="ramp_deg"):
        _write(path, splits=bad)
    splits = _splits()
    s_all = MinMaxScaling.fit(
        [splits["train"].inputs, splits["test"].inputs * 2.0], IN_NAMES
    )  # leaks test data
    with pytest.raises(ValueError, match="not fitted on the train split"):
        _write(path, splits=splits, scaling_in=s_all)
    with pytest.raises(ValueError, match="collide"):
        _write(path, meta={"scenario": 1})
    assert not path.exists()
    assert list(tmp_path.iterdir()) == []


def test_git_commit_is_a_string():
    c = dio.git_commit()
    assert isinstance(c, str) and c
    assert c == "unknown" or len(c.removesuffix("-dirty")) == 40


def test_clip_outputs_clips_targets_and_keeps_the_scaling(tmp_path):
    src = _write(tmp_path / "d.h5")[0]
    dst = dio.clip_outputs(src, tmp_path / "c.h5", {"tr1": 20.0}, command="clip")
    a, c = dio.read_dataset(src), dio.read_dataset(dst)
    assert c.scaling_out.equals(a.scaling_out) and c.scaling_in.equals(a.scaling_in)
    for split in ("train", "val", "test"):
        xa, ya, pa = a.physical(split)
        xc, yc, pc = c.physical(split)
        np.testing.assert_allclose(xc, xa, atol=1e-5)
        np.testing.assert_allclose(yc[..., 0], np.clip(ya[..., 0], -20.0, 20.0), atol=1e-4)
        np.testing.assert_allclose(yc[..., 1], ya[..., 1], atol=1e-4)  # tr2 not limited
        assert np.abs(ya[..., 0]).max() > 20.0 and np.abs(yc[..., 0]).max() <= 20.0 + 1e-4
        np.testing.assert_array_equal(pc["u0"], pa["u0"])
    assert c.meta["clipped_outputs"]["tr1"] == 20.0
    # clipping again to the same limits keeps the file (a resumed training run stays valid);
    # other limits rewrite it
    stamp = c.provenance["created"], dst.stat().st_mtime_ns
    dio.clip_outputs(src, dst, {"tr1": 20.0}, command="clip")
    d = dio.read_dataset(dst)
    assert (d.provenance["created"], dst.stat().st_mtime_ns) == stamp
    dio.clip_outputs(src, dst, {"tr1": 10.0}, command="clip")
    d = dio.read_dataset(dst)
    assert d.meta["clipped_outputs"]["tr1"] == 10.0 and dst.stat().st_mtime_ns != stamp[1]
    with pytest.raises(ValueError, match="no output channel"):
        dio.clip_outputs(src, tmp_path / "e.h5", {"Tr9": 1.0})


def test_a_recorded_data_set_is_found_where_this_checkout_keeps_it(tmp_path, monkeypatch):
    """A checkpoint made on another machine records its data set by that machine's path:
    the file is looked for by its trailing parts here, and a missing one says how to build
    it."""
    from biped_mj.errors import BipedError
    from biped_mj.learning.dataset_files import locate_dataset

    repo, work = tmp_path / "repo", tmp_path / "work"
    # the repository root is the test's own, not this checkout's (which may keep a data/)
    monkeypatch.setattr("biped_mj.files.repository_root", lambda: repo)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "torque.h5").write_bytes(b"")
    found = locate_dataset("/the/trainers/checkout/data/torque.h5")
    assert found.resolve() == (tmp_path / "data" / "torque.h5").resolve()
    (repo / "data").mkdir(parents=True)
    (repo / "data" / "pid.h5").write_bytes(b"")
    work.mkdir()
    monkeypatch.chdir(work)  # the repository root is searched too, not only the working folder
    assert locate_dataset("/elsewhere/data/pid.h5") == repo / "data" / "pid.h5"
    monkeypatch.chdir(tmp_path)
    assert locate_dataset("data/torque.h5") == Path("data/torque.h5")
    meta = {"attrs": {"command": "biped-mj datasets build --out data --splits train",
                      "wall_seconds": 1110}}  # fmt: skip
    with pytest.raises(BipedError) as e:
        locate_dataset("/the/trainers/checkout/data/position.h5", meta)
    msg = str(e.value)
    assert msg.startswith("data/position.h5: no such data set file")
    assert "`biped-mj datasets build --out data --splits train` (it took 18 min" in msg
    assert "--data" in msg
