"""Rerun logging of a rollout: entity paths, row counts, geometry, file validity, bad input."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr

from biped_mj.physics.geometry import feet_from_x, q_to_x
from biped_mj.physics.params import BodyParams, initial_q
from biped_mj.physics.terrain import Terrain
from biped_mj.viz import rerun_log as rl

T = 200
RAMP = 4.0


def make_traj(n: int = T, ramp_deg: float = RAMP, cpg: bool = True, roughness: float = 0.01):
    """A small swinging-leg trajectory: hip moving forward, legs swinging in antiphase."""
    body = BodyParams()
    t = np.linspace(0.0, 2.0, n)
    w = 2.0 * math.pi
    q = np.tile(initial_q(), (n, 1))
    q[:, 0] = 0.5 * t
    q[:, 2] += 0.3 * np.sin(w * t)
    q[:, 3] -= 0.3 * np.sin(w * t)
    q[:, 4] += 0.2 * np.sin(w * t)
    q[:, 5] -= 0.2 * np.sin(w * t)
    qd = np.gradient(q, t, axis=0)
    x, xd = q_to_x(q, qd, body)
    fg = np.zeros((n, 4))
    fg[:, 1] = np.maximum(0.0, 600.0 * np.sin(w * t))
    fg[:, 3] = np.maximum(0.0, -600.0 * np.sin(w * t))
    rng = np.random.default_rng(1)
    meta = {
        "engine": "test",
        "body": {"l1": body.l1, "l2": body.l2, "unknown_field": 3.0},
        "ramp_deg": ramp_deg,
        "roughness": roughness,
        "terrain_seed": 0,
        "u0": 5.0,
        "dt": 1e-4,
        "every": 10,
    }
    traj = {
        "t": t,
        "x": x,
        "xd": xd,
        "torque": rng.standard_normal((n, 6)),
        "ground_force": fg,
        "meta": np.array(json.dumps(meta)),
    }
    if cpg:
        traj["cpg_u"] = rng.standard_normal((n, 12))
        traj["cpg_v"] = rng.standard_normal((n, 12))
    return traj


def read_rrd(path: Path) -> tuple[Counter, set[str], dict[str, list]]:
    """Temporal rows per entity, static entities, and the chunks per entity."""
    rows: Counter = Counter()
    static: set[str] = set()
    chunks: dict[str, list] = {}
    for c in rr.chunk.RrdReader(path).stream():
        if c.is_static:
            static.add(c.entity_path)
        else:
            assert c.timeline_names == [rl.TIMELINE]
            rows[c.entity_path] += c.num_rows
        chunks.setdefault(c.entity_path, []).append(c)
    return rows, static, chunks


def column(chunks: list, name: str, static: bool = False) -> list:
    out = []
    for c in chunks:
        if c.is_static != static:
            continue
        rb = c.to_record_batch()
        if name in rb.schema.names:
            col = rb.column(name)
            if pa.types.is_duration(col.type):
                col = col.cast(pa.int64())  # ns
            out.extend(col.to_pylist())
    return out


EXPECTED_SERIES = (
    [f"/plots/angles/theta{i}" for i in range(1, 5)]
    + [f"/plots/torques/Tr{i}" for i in range(1, 7)]
    + [f"/plots/ground/Fg{i}" for i in range(1, 5)]
    + ["/plots/contact/right", "/plots/contact/left"]
    + [f"/plots/cpg/y{i}" for i in range(1, 13)]
    + ["/plots/hip/height", "/plots/hip/speed"]
)


def rerun_cli() -> str:
    return str(Path(sys.executable).with_name("rerun"))


def test_save_rrd_roundtrip(tmp_path):
    traj = make_traj()
    path = rl.save_rrd(traj, tmp_path / "out" / "roll.rrd")
    assert path.exists() and path.stat().st_size > 0
    assert [p.name for p in path.parent.iterdir()] == ["roll.rrd"]  # no temp file left

    reader = rr.chunk.RrdReader(path)
    assert len(reader.recordings()) == 1 and reader.recordings()[0].application_id == rl.APP_ID
    assert len(reader.blueprints()) == 1

    rows, static, chunks = read_rrd(path)
    for e in ["/robot/legs", "/robot/feet", *EXPECTED_SERIES]:
        assert rows[e] == T, e
    assert set(rows) == {"/robot/legs", "/robot/feet", *EXPECTED_SERIES}
    assert {"/world/terrain", "/world/hip_path", "/robot", "/world"} <= static

    # Time column: seconds as a duration.
    times = column(chunks["/plots/hip/speed"], rl.TIMELINE)
    np.testing.assert_allclose(np.array(times) * 1e-9, traj["t"], atol=1e-8)
    np.testing.assert_allclose(
        np.concatenate(column(chunks["/plots/hip/speed"], "Scalars:scalars")), traj["xd"][:, 0]
    )
    y = np.array(column(chunks["/plots/cpg/y3"], "Scalars:scalars"))[:, 0]
    np.testing.assert_allclose(y, np.maximum(traj["cpg_u"][:, 2], 0.0))
    contact = np.array(column(chunks["/plots/contact/left"], "Scalars:scalars"))[:, 0]
    np.testing.assert_array_equal(contact, (traj["ground_force"][:, 3] > 0).astype(float))

    # Robot: 2 strips x 3 points per row, 2 feet per row, in the world frame (rotated by ramp).
    strips = column(chunks["/robot/legs"], "LineStrips2D:strips")
    assert len(strips) == T and all(len(s) == 2 and all(len(p) == 3 for p in s) for s in strips)
    a = math.radians(RAMP)
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    hip_world = traj["x"][:, 0:2] @ rot.T
    legs = np.array(strips)  # (T, 2, 3, 2)
    np.testing.assert_allclose(legs[:, 0, 0], hip_world, atol=1e-5)
    np.testing.assert_allclose(legs[:, 1, 0], hip_world, atol=1e-5)
    feet, _ = feet_from_x(traj["x"], traj["xd"], BodyParams())
    np.testing.assert_allclose(legs[:, :, 2], feet @ rot.T, atol=1e-5)
    pos = np.array(column(chunks["/robot/feet"], "Points2D:positions"))
    assert pos.shape == (T, 2, 2)
    np.testing.assert_allclose(pos, feet @ rot.T, atol=1e-5)
    colors = np.array(column(chunks["/robot/feet"], "Points2D:colors"))
    np.testing.assert_array_equal(colors == rl.CONTACT, traj["ground_force"][:, [1, 3]] > 0)

    # Terrain: a step profile covering the walked x range.
    terr = np.array(column(chunks["/world/terrain"], "LineStrips2D:strips", static=True)[0][0])
    slope = terr @ rot  # back to the slope frame
    assert slope[0, 0] < feet[..., 0].min() and slope[-1, 0] > feet[..., 0].max()
    assert np.all(np.diff(slope[:, 0]) >= -1e-5)
    heights = Terrain(0.01, 0).heights()
    assert np.isin(np.round(slope[:, 1], 5), np.round(np.r_[heights, 0.0], 5)).all()

    # The file is a valid recording for the CLI.
    res = subprocess.run(
        [rerun_cli(), "rrd", "verify", str(path)], capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0, res.stdout + res.stderr


def test_slope_frame_and_no_cpg(tmp_path):
    traj = make_traj(n=50, cpg=False, roughness=0.0)
    path = rl.save_rrd(traj, tmp_path / "slope.rrd", world_frame=False)
    rows, _, chunks = read_rrd(path)
    assert not any(e.startswith("/plots/cpg") for e in rows)
    assert rows["/robot/legs"] == 50 and rows["/plots/angles/theta4"] == 50
    legs = np.array(column(chunks["/robot/legs"], "LineStrips2D:strips"))
    np.testing.assert_allclose(legs[:, 0, 0], traj["x"][:, 0:2], atol=1e-5)
    terr = np.array(column(chunks["/world/terrain"], "LineStrips2D:strips", static=True)[0][0])
    np.testing.assert_allclose(terr[:, 1], 0.0)


def test_load_traj_and_defaults(tmp_path):
    traj = make_traj(n=20)
    f = tmp_path / "traj.npz"
    np.savez(f, **traj)
    got = rl.load_traj(f)
    assert got["x"].shape == (20, 14) and got["cpg_v"].shape == (20, 12)
    assert got["meta"]["ramp_deg"] == RAMP and "unknown_field" not in got["meta"]["body"]
    # No meta at all: defaults (flat, level ground, default body).
    bare = {k: v for k, v in traj.items() if k not in ("meta", "cpg_u", "cpg_v")}
    meta = rl.validate_traj(bare)["meta"]
    assert meta["ramp_deg"] == 0.0 and meta["roughness"] == 0.0 and meta["body"] == {}


@pytest.mark.parametrize("key", ["t", "x", "xd", "torque", "ground_force"])
def test_missing_key(tmp_path, key):
    traj = make_traj(n=10)
    del traj[key]
    with pytest.raises(ValueError, match=key):
        rl.validate_traj(traj)
    with pytest.raises(ValueError, match=key):
        rl.save_rrd(traj, tmp_path / "bad.rrd")
    assert not list(tmp_path.iterdir())  # nothing written
    f = tmp_path / "bad.npz"
    np.savez(f, **traj)
    with pytest.raises(ValueError, match=key):
        rl.load_traj(f)


@pytest.mark.parametrize(
    ("key", "shape"), [("x", (10, 13)), ("torque", (9, 6)), ("cpg_u", (10, 6)), ("t", (10, 1))]
)
def test_bad_shape(key, shape):
    traj = make_traj(n=10)
    traj[key] = np.zeros(shape)
    with pytest.raises(ValueError, match=rf"{key}.*shape"):
        rl.validate_traj(traj)


def test_bad_meta():
    traj = make_traj(n=10)
    traj["meta"] = np.array("{not json")
    with pytest.raises(ValueError, match="meta"):
        rl.validate_traj(traj)


def test_blueprint():
    bp = rl.blueprint()
    assert bp is not None
    rl.blueprint(visual_bounds=(-1.0, 3.0, -1.5, 0.2))


def test_logging_speed():
    """A 10 s rollout recorded every 10 steps (T = 10001) logs in well under a second."""
    traj = rl.validate_traj(make_traj(n=10001))
    rec = rr.RecordingStream(rl.APP_ID, recording_id="speed-test")
    rec.memory_recording()
    t0 = time.perf_counter()
    rl.log_rollout(traj, recording=rec)
    rec.flush()
    elapsed = time.perf_counter() - t0
    assert elapsed < 1.0, f"logging T=10001 took {elapsed:.3f} s"
