"""biped_mj.files: atomic writes, plain JSON, read_json's errors, provenance."""

from __future__ import annotations

import datetime
import json
import math
import os
import re
from pathlib import Path

import numpy as np
import pytest
import torch

import biped_mj
from biped_mj.errors import BipedError
from biped_mj.files import (
    atomic_path,
    atomic_write,
    atomic_write_bytes,
    atomic_write_text,
    check_writable,
    command_line,
    differences,
    plain,
    provenance,
    read_json,
    repository_root,
)


def _names(d: Path) -> list[str]:
    return sorted(p.name for p in d.iterdir())


# ----------------------------------------------------------------------------- atomic writes


def test_atomic_path_replaces_the_target_only_at_the_end(tmp_path) -> None:
    target = tmp_path / "sub" / "result.json"
    target.parent.mkdir()
    target.write_text("old")
    with atomic_path(target) as tmp:
        # a temporary, hidden file in the same directory (so the rename is atomic)
        assert tmp.parent == target.parent and tmp.name.startswith(".result.json.")
        assert tmp.suffix == ".json" and tmp != target
        tmp.write_text("new")
        assert target.read_text() == "old"  # a reader still sees the whole old file
        ino = tmp.stat().st_ino
    assert target.read_text() == "new"
    assert target.stat().st_ino == ino  # renamed over the target, not copied into it
    assert _names(target.parent) == ["result.json"]
    umask = os.umask(0)
    os.umask(umask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~umask  # not mkstemp's 0600


def test_atomic_path_creates_missing_directories(tmp_path) -> None:
    target = tmp_path / "a" / "b" / "c.txt"
    atomic_write_text(target, "x")
    assert target.read_text() == "x" and _names(target.parent) == ["c.txt"]


@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt])
def test_atomic_path_leaves_no_temp_file_on_an_exception(tmp_path, exc) -> None:
    target = tmp_path / "out.npz"
    target.write_bytes(b"old")
    seen = []
    with pytest.raises(exc):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half a fi")
            seen.append(tmp)
            raise exc()
    assert not seen[0].exists()
    assert target.read_bytes() == b"old" and _names(tmp_path) == ["out.npz"]
    # and with no previous file: nothing at all is left
    fresh = tmp_path / "fresh.txt"

    def writer(p: Path) -> None:
        p.write_text("partial")
        raise ValueError("boom")

    with pytest.raises(ValueError, match="boom"):
        atomic_write(fresh, writer)
    assert _names(tmp_path) == ["out.npz"]


def test_atomic_write_helpers(tmp_path) -> None:
    atomic_write_bytes(tmp_path / "b.bin", b"\x00\x01")
    atomic_write(tmp_path / "w.txt", lambda p: p.write_text("via writer"))
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\x01"
    assert (tmp_path / "w.txt").read_text() == "via writer"
    assert _names(tmp_path) == ["b.bin", "w.txt"]


def test_check_writable(tmp_path) -> None:
    assert check_writable(tmp_path / "new" / "deeper" / "x.csv") == tmp_path / "new/deeper/x.csv"
    assert not (tmp_path / "new").exists()  # checks, creates nothing
    with pytest.raises(BipedError, match="is a directory"):
        check_writable(tmp_path, "--out")
    (tmp_path / "file").write_text("")
    with pytest.raises(BipedError, match="not a directory"):
        check_writable(tmp_path / "file" / "x.csv")


# ----------------------------------------------------------------------------- plain JSON


class _WithDict:
    def to_dict(self):
        return {"a": np.float32(0.5), "t": (1, 2)}


def test_plain_converts_to_strict_json() -> None:
    obj = {
        "arr": np.arange(3, dtype=np.int64),
        "mat": np.array([[1.5, np.nan]], dtype=np.float32),
        "f32": np.float32(0.25),
        "i64": np.int64(7),
        "b": np.bool_(True),
        "tup": (1, (2, 3)),
        "set": {4},
        "path": Path("runs") / "a.pt",
        "nan": float("nan"),
        "inf": -math.inf,
        "bytes": b"abc",
        "tensor": torch.tensor([1.0, 2.0]),
        "obj": _WithDict(),
        5: "int key",
    }
    out = plain(obj)
    assert out == {
        "arr": [0, 1, 2], "mat": [[1.5, None]], "f32": 0.25, "i64": 7, "b": True,
        "tup": [1, [2, 3]], "set": [4], "path": str(Path("runs") / "a.pt"), "nan": None,
        "inf": None, "bytes": "abc", "tensor": [1.0, 2.0], "obj": {"a": 0.5, "t": [1, 2]},
        "5": "int key",
    }  # fmt: skip
    assert type(out["f32"]) is float and type(out["i64"]) is int and type(out["b"]) is bool
    json.dumps(out, allow_nan=False)  # strict JSON
    kept = plain({"x": np.array([np.nan, np.inf])}, nonfinite="keep")["x"]
    assert math.isnan(kept[0]) and kept[1] == math.inf


def test_plain_refuses_unknown_objects_unless_given_a_default() -> None:
    with pytest.raises(TypeError, match="not plain data"):
        plain({"x": object()})
    assert plain([complex(1, 2)], default=str) == ["(1+2j)"]


# ----------------------------------------------------------------------------- read_json


def test_read_json_errors_name_the_file(tmp_path) -> None:
    good = tmp_path / "good.json"
    good.write_text('{"a": [1, 2]}')
    assert read_json(good) == {"a": [1, 2]}
    bad = tmp_path / "bad.json"
    bad.write_text('{"a": [1, 2')
    with pytest.raises(BipedError, match=r"--pid-json .*bad\.json is not valid JSON"):
        read_json(bad, "--pid-json")
    with pytest.raises(BipedError, match=r"missing\.json: no such file"):
        read_json(tmp_path / "missing.json")
    with pytest.raises(BipedError, match="is a directory"):
        read_json(tmp_path)
    binary = tmp_path / "binary.json"
    binary.write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(BipedError, match=r"binary\.json is not text"):
        read_json(binary)


# ----------------------------------------------------------------------------- provenance


def test_differences_name_the_fields_not_the_documents() -> None:
    saved = {"seconds": 3.0, "n": 5, "body": {"m1": 10.0, "l1": 0.5}, "engine": "mujoco"}
    assert differences(saved, dict(saved)) == ""
    assert differences(saved, {**saved, "seconds": 2.0}) == "seconds: 3.0 (saved) vs 2.0 (now)"
    now = {**saved, "body": {"m1": 12.0, "l1": 0.5}, "engine": "reference", "chunk": 64}
    assert differences(saved, now) == ('body.m1: 10.0 (saved) vs 12.0 (now), engine: "mujoco" '
                                       '(saved) vs "reference" (now), chunk: absent (saved) vs '
                                       "64 (now)")  # fmt: skip
    many = {f"k{i}": i for i in range(10)}
    text = differences(many, {k: v + 1 for k, v in many.items()}, limit=2)
    assert text.endswith("and 8 more field(s)") and text.count("(saved)") == 2
    long = differences({"x": list(range(100))}, {"x": []}, width=20)
    assert long == "x: [0, 1, 2, 3, 4, 5... (saved) vs [] (now)"


def test_provenance_fields() -> None:
    before = datetime.datetime.now(datetime.UTC).replace(microsecond=0)
    p = provenance(physics="mujoco", seed=np.int64(3), out=Path("x.csv"))
    after = datetime.datetime.now(datetime.UTC)
    assert {"version", "git_commit", "command", "created"} <= set(p)
    assert p["version"] == biped_mj.__version__ and p["package"] == f"biped-mj {p['version']}"
    assert re.fullmatch(r"[0-9a-f]{40}(-dirty)?|unknown", p["git_commit"]), p["git_commit"]
    assert p["command"] == command_line()
    created = datetime.datetime.fromisoformat(p["created"])
    assert created.tzinfo is not None and before <= created <= after
    assert (p["physics"], p["seed"], p["out"]) == ("mujoco", 3, "x.csv")  # extras made plain
    json.dumps(p, allow_nan=False)


def test_command_line_is_shell_quoted() -> None:
    assert command_line(["/venv/bin/biped-mj", "rollout", "--out", "my traj.npz"]) == (
        "biped-mj rollout --out 'my traj.npz'"
    )
    assert command_line(["/x/biped_mj/cli/__main__.py", "grid"]) == "biped-mj grid"
    assert command_line(["pytest", "-q"]) == "pytest -q"
    assert command_line([]) == ""


def test_command_line_shows_absolute_paths_inside_the_checkout() -> None:
    """A recorded command names a path in the checkout relative to it, never the machine's
    absolute path; a path outside it stays as given."""
    root = repository_root()
    assert root is not None
    data = str(root / "data" / "torque.h5")
    assert command_line(["biped-mj", "train", "--data", data, f"--out={root}/runs/x"]) == (
        "biped-mj train --data data/torque.h5 --out=runs/x"
    )
    assert command_line(["biped-mj", "mse", "/elsewhere/x.pt", "-q"]) == (
        "biped-mj mse /elsewhere/x.pt -q"
    )
