"""Rerun logging of a rollout: entity paths, row counts, geometry, file validity, bad input."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr

from biped_mj.physics import signals as sig
from biped_mj.physics.geometry import feet_from_x, q_to_x
from biped_mj.physics.params import BodyParams, initial_q
from biped_mj.physics.terrain import Terrain, height, terrain_table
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
        "controller": "cpg",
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


R = "/cpg"  # the run's entity root: its controller
W = f"{R}/scene/world"
EXPECTED_SERIES = (
    [f"{R}/plots/angles/thighs/theta{i}" for i in (1, 2)]
    + [f"{R}/plots/angles/shanks/theta{i}" for i in (3, 4)]
    + [f"{R}/plots/torques/{j}/Tr{2 * k + i}" for k, j in enumerate(("hips", "knees", "ankles"))
       for i in (1, 2)]
    + [f"{R}/plots/ground/horizontal/Fg{i}" for i in (1, 3)]
    + [f"{R}/plots/ground/vertical/Fg{i}" for i in (2, 4)]
    + [f"{R}/plots/ground/contact/right", f"{R}/plots/ground/contact/left"]
    + [f"{R}/plots/cpg/{j}/y{4 * k + i}" for k, j in enumerate(("hips", "knees", "ankles"))
       for i in (1, 2, 3, 4)]
    + [f"{R}/plots/hip/height/x2", f"{R}/plots/hip/speed/x1_dot"]
)  # fmt: skip
GEOMS = [f"{R}/model/world/geoms/{g}" for g in ("hip", "r_thigh", "r_shank", "l_thigh", "l_shank")]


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
    for e in [f"{W}/robot/legs", f"{W}/robot/feet", f"{R}/scene", f"{R}/model",
              *EXPECTED_SERIES, *GEOMS]:  # fmt: skip
        assert rows[e] == T, e
    assert 0 < rows[f"{W}/hip_path"] < T
    assert set(rows) == {f"{W}/robot/legs", f"{W}/robot/feet", f"{R}/scene", f"{W}/hip_path",
                         f"{R}/model", *EXPECTED_SERIES, *GEOMS}  # fmt: skip
    assert {f"{W}/terrain", W, f"{R}/model/world", f"{R}/model/world/floor", *GEOMS} <= static
    assert len(EXPECTED_SERIES) == len(set(EXPECTED_SERIES)) == 4 + 6 + 4 + 2 + 12 + 2

    # Time column: seconds as a duration.
    times = column(chunks[f"{R}/plots/hip/speed/x1_dot"], rl.TIMELINE)
    np.testing.assert_allclose(np.array(times) * 1e-9, traj["t"], atol=1e-8)
    np.testing.assert_allclose(
        np.concatenate(column(chunks[f"{R}/plots/hip/speed/x1_dot"], "Scalars:scalars")),
        traj["xd"][:, 0],
    )
    y = np.array(column(chunks[f"{R}/plots/cpg/hips/y3"], "Scalars:scalars"))[:, 0]
    np.testing.assert_allclose(y, np.maximum(traj["cpg_u"][:, 2], 0.0))
    contact = np.array(column(chunks[f"{R}/plots/ground/contact/left"], "Scalars:scalars"))[:, 0]
    np.testing.assert_array_equal(contact, (traj["ground_force"][:, 3] > 0).astype(float))

    # Robot: 2 strips x 3 points per row, 2 feet per row, in the world frame (rotated by ramp).
    strips = column(chunks[f"{W}/robot/legs"], "LineStrips2D:strips")
    assert len(strips) == T and all(len(s) == 2 and all(len(p) == 3 for p in s) for s in strips)
    a = math.radians(RAMP)
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    hip_world = traj["x"][:, 0:2] @ rot.T
    legs = np.array(strips)  # (T, 2, 3, 2)
    np.testing.assert_allclose(legs[:, 0, 0], hip_world, atol=1e-5)
    np.testing.assert_allclose(legs[:, 1, 0], hip_world, atol=1e-5)
    feet, _ = feet_from_x(traj["x"], traj["xd"], BodyParams())
    np.testing.assert_allclose(legs[:, :, 2], feet @ rot.T, atol=1e-5)
    pos = np.array(column(chunks[f"{W}/robot/feet"], "Points2D:positions"))
    assert pos.shape == (T, 2, 2)
    np.testing.assert_allclose(pos, feet @ rot.T, atol=1e-5)
    colors = np.array(column(chunks[f"{W}/robot/feet"], "Points2D:colors"))
    np.testing.assert_array_equal(colors == rl.CONTACT, traj["ground_force"][:, [1, 3]] > 0)

    # Terrain: the surface the contact reads (the linear reading, D7) over the walked x range,
    # through every 0.1 m sample in it
    terr = np.array(column(chunks[f"{W}/terrain"], "LineStrips2D:strips", static=True)[0][0])
    slope = terr @ rot  # back to the slope frame
    assert slope[0, 0] < feet[..., 0].min() and slope[-1, 0] > feet[..., 0].max()
    assert np.all(np.diff(slope[:, 0]) > 0)
    table = terrain_table([Terrain(0.01, 0)])
    want = height(table, slope[None, :, 0].astype(float), "linear")[0]
    np.testing.assert_allclose(slope[:, 1], want, atol=1e-5)
    inner = np.diff(slope[1:-1, 0])
    np.testing.assert_allclose(inner, 0.1, atol=1e-5)

    # The file is a valid recording for the CLI.
    res = subprocess.run(
        [rerun_cli(), "rrd", "verify", str(path)], capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0, res.stdout + res.stderr


def test_slope_frame_and_no_cpg(tmp_path):
    traj = make_traj(n=50, cpg=False, roughness=0.0)
    path = rl.save_rrd(traj, tmp_path / "slope.rrd", world_frame=False)
    rows, _, chunks = read_rrd(path)
    assert not any(e.startswith(f"{R}/plots/cpg") for e in rows)
    assert rows[f"{W}/robot/legs"] == 50 and rows[f"{R}/plots/angles/shanks/theta4"] == 50
    legs = np.array(column(chunks[f"{W}/robot/legs"], "LineStrips2D:strips"))
    np.testing.assert_allclose(legs[:, 0, 0], traj["x"][:, 0:2], atol=1e-5)
    terr = np.array(column(chunks[f"{W}/terrain"], "LineStrips2D:strips", static=True)[0][0])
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
    assert rl.blueprint() is not None
    assert rl.blueprint([rl.Run("cpg"), rl.Run("nn+pid", has_cpg=False)]) is not None


def test_signal_names():
    """Every series is named for what it is, with the paper's symbol and the unit."""
    assert sig.ANGLE_LABELS[0].title == "right thigh θ1 (rad)"
    assert sig.TORQUE_LABELS[2].title == "right knee torque Tr3 (N m)"
    assert sig.GROUND_LABELS[0].title == "right foot horizontal force Fg1 (N)"
    assert [s.symbol for s in sig.CPG_LABELS] == [f"y{i}" for i in range(1, 13)]
    assert sig.CPG_LABELS[0].label == "right hip flexor"
    assert sig.CPG_LABELS[11].label == "left ankle extensor"


def series_names(chunks: dict[str, list], prefix: str) -> dict[str, str]:
    out = {}
    for e, cs in chunks.items():
        if e.startswith(prefix):
            names = column(cs, "SeriesLines:names", static=True)
            if names:
                out[e] = names[0][0]
    return out


def test_series_names_and_hip_path(tmp_path):
    traj = make_traj(n=120)
    _, _, chunks = read_rrd(rl.save_rrd(traj, tmp_path / "names.rrd"))
    names = series_names(chunks, f"{R}/plots/")
    assert names[f"{R}/plots/angles/thighs/theta1"] == "right thigh θ1 (rad)"
    assert names[f"{R}/plots/torques/knees/Tr4"] == "left knee torque Tr4 (N m)"
    assert names[f"{R}/plots/ground/vertical/Fg2"] == "right foot vertical force Fg2 (N)"
    assert names[f"{R}/plots/cpg/ankles/y10"] == "right ankle extensor y10"
    # the hip path: segment k ends at the hip of its own time (drawn up to the cursor)
    t_path = np.array(column(chunks[f"{W}/hip_path"], rl.TIMELINE)) * 1e-9
    segs = np.array(column(chunks[f"{W}/hip_path"], "LineStrips2D:strips"))[:, 0]
    hip = rl.traj_geometry(traj)["hip"]
    idx = np.searchsorted(traj["t"], t_path - 1e-9)
    np.testing.assert_allclose(segs[:, 1], hip[idx], atol=1e-5)
    np.testing.assert_allclose(segs[1:, 0], segs[:-1, 1], atol=1e-6)  # a connected path
    # the follow frame: the scene is shifted so the hip stays at x = 0
    # (the surface point under the hip, (x1, 0) in the slope frame, turned by the ramp)
    shift = np.array(column(chunks[f"{R}/scene"], "Transform3D:translation")).reshape(-1, 3)
    a = math.radians(RAMP)
    np.testing.assert_allclose(shift[:, 0], -traj["x"][:, 0] * math.cos(a), atol=1e-6)
    np.testing.assert_allclose(shift[:, 1], traj["x"][:, 0] * math.sin(a), atol=1e-6)
    assert np.all(np.abs(hip[:, 0] + shift[:, 0]) < 0.2)  # the hip is near the window centre


def test_model_geoms_follow_the_rollout(tmp_path):
    """The 3D model's shank capsule ends at the foot of the 2D drawing (slope frame)."""
    traj = make_traj(n=60, ramp_deg=0.0)
    _, _, chunks = read_rrd(rl.save_rrd(traj, tmp_path / "model.rrd"))
    feet, _ = feet_from_x(traj["x"], traj["xd"], BodyParams())
    for side, j in (("r", 0), ("l", 1)):
        cs = chunks[f"{R}/model/world/geoms/{side}_shank"]
        p = np.array(column(cs, "Transform3D:translation")).reshape(-1, 3)
        quat = np.array(column(cs, "Transform3D:quaternion")).reshape(-1, 4)  # xyzw
        x, y, z, w = quat.T
        axis = np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], -1)
        # the capsule's two ends, half its length from its centre along its axis: the foot
        # (MuJoCo's fromto frame points from the foot back to the knee) and the knee
        foot = p - 0.5 * BodyParams().l2 * axis
        knee = p + 0.5 * BodyParams().l2 * axis
        np.testing.assert_allclose(foot[:, [0, 2]], feet[:, j], atol=1e-6)
        np.testing.assert_allclose(foot[:, 1], 0.06 if side == "r" else -0.06, atol=1e-9)
        h1 = 0.5 * BodyParams().l1
        th = traj["x"][:, 4 if side == "r" else 7]
        thigh = traj["x"][:, [2, 3] if side == "r" else [5, 6]]
        want = thigh + h1 * np.stack([np.cos(th), -np.sin(th)], -1)
        np.testing.assert_allclose(knee[:, [0, 2]], want, atol=1e-6)


def test_several_rollouts_side_by_side(tmp_path):
    a = make_traj(n=40)
    b = make_traj(n=30, cpg=False)
    meta = json.loads(str(b["meta"]))
    meta["controller"] = "nn+pid"
    b["meta"] = np.array(json.dumps(meta))
    assert rl.run_labels([a, b]) == ["cpg", "nn+pid"]
    assert rl.run_labels([a, a], ["x", "y"]) == ["cpg (x)", "cpg (y)"]
    path = rl.save_rrd([a, b], tmp_path / "both.rrd")
    rows, _, chunks = read_rrd(path)
    assert rows["/cpg/scene/world/robot/legs"] == 40
    assert rows["/nn_pid/scene/world/robot/legs"] == 30
    assert not any(e.startswith("/nn_pid/plots/cpg") for e in rows)
    names = series_names(chunks, "/nn_pid/plots/angles")
    assert names["/nn_pid/plots/angles/thighs/theta1"] == "nn+pid: right thigh θ1 (rad)"
    rec = rr.chunk.RrdReader(path).recordings()[0]
    assert rec.application_id == rl.APP_ID
    assert rec.recording_id.startswith("cpg_vs_nn_pid")
    name = column(chunks["/__properties"], "RecordingInfo:name", static=True)
    assert name == [["cpg vs nn+pid (u0 5, ramp 4 deg, rough 0.01 m)"]]  # what a viewer lists
    # the same data give the same id (a readable name and a digest), other data another
    again = rr.chunk.RrdReader(rl.save_rrd([a, b], tmp_path / "again.rrd")).recordings()[0]
    assert again.recording_id == rec.recording_id
    other = rr.chunk.RrdReader(rl.save_rrd([b, a], tmp_path / "o.rrd")).recordings()[0]
    assert other.recording_id != rec.recording_id

