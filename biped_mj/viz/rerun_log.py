"""Log a biped rollout (``traj.npz``) to Rerun: the walking robot in 2D and its time series.

A rollout is a dict of named arrays (see :func:`load_traj`): ``t`` (T,) s, ``x``/``xd`` (T, 14)
maximal coordinates and their velocities (:data:`biped_mj.physics.params.X_NAMES`), ``torque``
(T, 6) Tr1..Tr6, ``ground_force`` (T, 4) Fg1..Fg4, optionally ``cpg_u``/``cpg_v`` (T, 12) Matsuoka
neuron states, and ``meta`` (JSON: body, ramp, terrain, ...).

Everything is logged *batched*: one :func:`rerun.send_columns` call per entity on the
``sim_time`` timeline (a duration timeline, seconds), no per-frame Python loop.

Entities (the robot drawing is in metres in the walking plane):

* ``robot/legs``: 2 line strips per frame, hip -> knee -> foot, right leg red, left leg blue.
* ``robot/feet``: the 2 feet per frame (right, left), orange while in contact (Fg2 / Fg4 > 0),
  grey in the air.
* ``world/terrain`` (static): the piecewise-constant surface of ``Terrain(roughness, seed)``
  over the walked x range.
* ``world/hip_path`` (static): the whole hip trajectory.
* ``plots/angles/theta1..theta4`` (rad), ``plots/torques/Tr1..Tr6`` (N m),
  ``plots/ground/Fg1..Fg4`` (N), ``plots/contact/right|left`` (0/1),
  ``plots/cpg/y1..y12`` (neuron outputs max(0, u), only if ``cpg_u`` is present),
  ``plots/hip/height`` (x2, slope frame, m), ``plots/hip/speed`` (x1 velocity, m/s).

Frames: the model lives in the slope frame (a ramp is tilted gravity). With
``world_frame=True`` the drawing is rotated to the world view: a ramp of ``ramp_deg`` > 0
(uphill) turns every point counter-clockwise by ``ramp_deg``. Rerun's 2D view is y-down, so
``robot`` and ``world`` carry a static transform ``scale = (1, -1, 1)``: the logged data keep
the physical y-up coordinates and the viewer shows them y-up.
"""

from __future__ import annotations

import json
import math
import os
import uuid
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from biped_mj.errors import BipedError
from biped_mj.files import atomic_path
from biped_mj.physics.geometry import feet_from_x
from biped_mj.physics.params import (
    ANGLE_IDX,
    GROUND_NAMES,
    TORQUE_NAMES,
    BodyParams,
)
from biped_mj.physics.terrain import DEFAULT_SEED, Terrain, height, terrain_table

__all__ = [
    "APP_ID",
    "TIMELINE",
    "blueprint",
    "load_traj",
    "log_rollout",
    "save_rrd",
    "spawn",
    "traj_geometry",
    "validate_traj",
]

APP_ID = "biped-mj"
TIMELINE = "sim_time"

#: name -> number of columns (None: 1-D) of the required arrays.
REQUIRED = {"t": None, "x": 14, "xd": 14, "torque": 6, "ground_force": 4}
#: optional arrays and their number of columns.
OPTIONAL = {"cpg_u": 12, "cpg_v": 12}

META_DEFAULTS: dict[str, Any] = {
    "engine": "unknown",
    "ramp_deg": 0.0,
    "roughness": 0.0,
    "terrain_seed": DEFAULT_SEED,
    "u0": None,
    "dt": None,
    "every": None,
}

# Colours, packed 0xRRGGBBAA.
RIGHT = 0xD62728FF
LEFT = 0x1F77B4FF
CONTACT = 0xFF7F0EFF
AIR = 0xA0A0A0FF
TERRAIN = 0x6B4F2AFF
HIP_PATH = 0x2CA02CFF
_LEG_COLORS = np.array([RIGHT, LEFT], dtype=np.uint32)
_ANGLE_COLORS = [[214, 39, 40], [31, 119, 180], [255, 152, 150], [174, 199, 232]]
_TAB10 = [
    [31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189],
    [140, 86, 75], [227, 119, 194], [127, 127, 127], [188, 189, 34], [23, 190, 207],
    [57, 59, 121], [140, 162, 82],
]  # fmt: skip


# --------------------------------------------------------------------------------------
# Loading and validation


def _parse_meta(meta: Any) -> dict[str, Any]:
    if meta is None:
        raw: dict[str, Any] = {}
    elif isinstance(meta, dict):
        raw = dict(meta)
    else:
        arr = np.asarray(meta)
        if arr.shape != ():
            raise BipedError(
                f"traj['meta'] must be a 0-d array holding a JSON string, got shape {arr.shape}"
            )
        s = arr[()]
        if isinstance(s, bytes):
            s = s.decode()
        try:
            raw = json.loads(str(s))
        except json.JSONDecodeError as e:
            raise BipedError(f"traj['meta'] is not valid JSON: {e}") from e
        if not isinstance(raw, dict):
            raise BipedError(f"traj['meta'] must be a JSON object, got {type(raw).__name__}")
    out = {**META_DEFAULTS, **raw}
    body = out.get("body") or {}
    if not isinstance(body, dict):
        raise BipedError(f"traj['meta']['body'] must be an object, got {type(body).__name__}")
    known = {f.name for f in fields(BodyParams)}
    out["body"] = {k: float(v) for k, v in body.items() if k in known}
    for k in ("ramp_deg", "roughness"):
        out[k] = float(out[k] if out[k] is not None else META_DEFAULTS[k])
    out["terrain_seed"] = int(
        out["terrain_seed"] if out["terrain_seed"] is not None else DEFAULT_SEED
    )
    return out


def validate_traj(traj: dict[str, Any]) -> dict[str, Any]:
    """Check keys and shapes of a rollout dict; return a normalised copy.

    Arrays become float64 numpy arrays; ``meta`` becomes a dict with the defaults filled in
    (``body`` a dict of known :class:`BodyParams` fields). Raises ValueError naming the missing
    key or the bad shape.
    """
    if not hasattr(traj, "keys"):
        raise BipedError(f"traj must be a mapping of named arrays, got {type(traj).__name__}")
    missing = [k for k in REQUIRED if k not in traj]
    if missing:
        raise BipedError(f"traj is missing required key(s) {missing} (has {sorted(traj.keys())})")
    out: dict[str, Any] = {}
    t = np.asarray(traj["t"], dtype=float)
    if t.ndim != 1 or t.shape[0] < 1:
        raise BipedError(f"traj['t'] must have shape (T,) with T >= 1, got {t.shape}")
    if not np.all(np.isfinite(t)):
        raise BipedError("traj['t'] has non-finite values")
    n = t.shape[0]
    out["t"] = t
    for k, cols in {**REQUIRED, **OPTIONAL}.items():
        if k == "t" or k not in traj:
            continue
        a = np.asarray(traj[k], dtype=float)
        if a.shape != (n, cols):
            raise BipedError(
                f"traj[{k!r}] must have shape (T, {cols}) = ({n}, {cols}), got {a.shape}"
            )
        out[k] = a
    out["meta"] = _parse_meta(traj.get("meta"))
    return out


def load_traj(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read and validate a rollout ``.npz``; see :func:`validate_traj` for the result.

    A file that is not an ``.npz`` of named arrays (text, a truncated archive, pickled
    objects, a plain ``.npy``) or that lacks the arrays of a rollout is a
    :class:`~biped_mj.errors.BipedError` naming it; a missing file is FileNotFoundError.
    """
    import zipfile
    import zlib

    path = Path(path)
    if path.is_dir():
        raise BipedError(f"{path} is a directory, not a biped-mj trajectory (.npz)")
    what = "not a biped-mj trajectory (.npz written by `biped-mj rollout`)"
    try:
        z = np.load(path, allow_pickle=False)
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise BipedError(f"{path} is {what}: a single array, not named arrays")
        with z:
            raw = {k: z[k] for k in z.files}
    except (FileNotFoundError, BipedError):
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, ValueError, OSError, KeyError) as e:
        # np.load reads nothing but the file: any failure means the file is not one
        reason = " ".join(str(e).split()) or type(e).__name__
        if "pickled" in reason:
            reason = "it holds no numpy arrays (text, or pickled objects)"
        raise BipedError(f"{path} is {what}: {reason}") from None
    try:
        return validate_traj(raw)
    except BipedError as e:
        raise BipedError(f"{path} is {what}: {e}") from None


# --------------------------------------------------------------------------------------
# Geometry


def _rotation(ramp_deg: float) -> np.ndarray:
    a = math.radians(ramp_deg)
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])  # counter-clockwise by ramp_deg (x forward, y up)


def traj_geometry(traj: dict[str, Any], world_frame: bool = True) -> dict[str, np.ndarray]:
    """Points of the drawing, in metres, y up (world frame when ``world_frame``).

    Returns ``legs`` (T, 2, 3, 2) = [right, left] x [hip, knee, foot] x [x, y], ``feet``
    (T, 2, 2), ``contact`` (T, 2) bool, ``hip`` (T, 2) and ``terrain`` (K, 2) (the step profile
    of the surface over the walked x range, in the same frame).
    """
    traj = validate_traj(traj)
    meta = traj["meta"]
    body = BodyParams(**meta["body"])
    x, xd = traj["x"], traj["xd"]
    h1 = body.l1 / 2.0
    hip = x[:, 0:2]
    knees = []
    for cx, cy, a in ((2, 3, 4), (5, 6, 7)):
        knees.append(
            np.stack([x[:, cx] + h1 * np.cos(x[:, a]), x[:, cy] - h1 * np.sin(x[:, a])], -1)
        )
    feet, _ = feet_from_x(x, xd, body)  # (T, 2, 2)
    legs = np.stack(
        [np.stack([hip, knees[0], feet[:, 0]], 1), np.stack([hip, knees[1], feet[:, 1]], 1)], 1
    )  # (T, 2, 3, 2)
    contact = traj["ground_force"][:, [1, 3]] > 0.0

    # Terrain steps over the walked range (slope frame), cell by cell.
    xs = np.concatenate([hip[:, 0], feet[..., 0].ravel()])
    xs = xs[np.isfinite(xs)]
    lo, hi = (float(xs.min()) - 0.5, float(xs.max()) + 0.5) if xs.size else (-1.0, 1.0)
    terr = Terrain(meta["roughness"], meta["terrain_seed"])
    edges = terr.cell_edges()
    inner = edges[(edges > lo) & (edges < hi)]
    bounds = np.concatenate([[lo], inner, [hi]])
    mids = 0.5 * (bounds[:-1] + bounds[1:])
    hgt = height(terrain_table([terr]), mids[None, :])[0]
    terrain = np.stack(
        [np.repeat(bounds, 2)[1:-1], np.repeat(hgt, 2)], -1
    )  # (2 * cells, 2): (a, h), (b, h) per cell; risers join consecutive cells

    if world_frame and meta["ramp_deg"] != 0.0:
        r = _rotation(meta["ramp_deg"]).T
        legs, feet, hip, terrain = legs @ r, feet @ r, hip @ r, terrain @ r
    return {"legs": legs, "feet": feet, "contact": contact, "hip": hip, "terrain": terrain}


# --------------------------------------------------------------------------------------
# Logging


def _scalars(
    path: str,
    times: rr.TimeColumn,
    values: np.ndarray,
    rec: rr.RecordingStream | None,
    name: str,
    color: list[int] | int,
) -> None:
    rr.log(path, rr.SeriesLines(names=name, colors=color), static=True, recording=rec)
    rr.send_columns(
        path, indexes=[times], columns=rr.Scalars.columns(scalars=values), recording=rec
    )


def log_rollout(
    traj: dict[str, Any],
    recording: rr.RecordingStream | None = None,
    world_frame: bool = True,
) -> None:
    """Log one rollout (batched, one ``send_columns`` per entity) on the ``sim_time`` timeline.

    Args:
        traj: rollout dict (as from :func:`load_traj`, or raw arrays, validated here).
        recording: the stream to log to; ``None`` uses the current global/thread recording.
        world_frame: rotate the drawing by the ramp angle into the world view (default);
            ``False`` draws the slope frame (the model's own coordinates).
    """
    traj = validate_traj(traj)
    rec = recording
    n = traj["t"].shape[0]
    geo = traj_geometry(traj, world_frame=world_frame)
    times = rr.TimeColumn(TIMELINE, duration=traj["t"])

    # Display y up in rerun's y-down 2D view.
    for root in ("robot", "world"):
        rr.log(root, rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True, recording=rec)

    # Static scenery.
    rr.log(
        "world/terrain",
        rr.LineStrips2D(
            [geo["terrain"].astype(np.float32)], colors=TERRAIN, radii=0.006, draw_order=10.0
        ),
        static=True,
        recording=rec,
    )
    hip = geo["hip"][np.all(np.isfinite(geo["hip"]), axis=1)].astype(np.float32)
    rr.log(
        "world/hip_path",
        rr.LineStrips2D([hip], colors=HIP_PATH, radii=0.004, draw_order=15.0),
        static=True,
        recording=rec,
    )

    # Robot, per frame: 2 strips of 3 points, 2 feet.
    two = np.full(n, 2, dtype=np.int32)
    legs = np.ascontiguousarray(geo["legs"].reshape(2 * n, 3, 2), dtype=np.float32)
    rr.send_columns(
        "robot/legs",
        indexes=[times],
        columns=rr.LineStrips2D.columns(
            strips=legs,
            colors=np.tile(_LEG_COLORS, n),
            radii=np.full(2 * n, 0.02, dtype=np.float32),
        ).partition(two),
        recording=rec,
    )
    rr.log("robot/legs", rr.LineStrips2D.from_fields(draw_order=30.0), static=True, recording=rec)
    contact = geo["contact"].reshape(-1)
    rr.send_columns(
        "robot/feet",
        indexes=[times],
        columns=rr.Points2D.columns(
            positions=np.ascontiguousarray(geo["feet"].reshape(2 * n, 2), dtype=np.float32),
            colors=np.where(contact, np.uint32(CONTACT), np.uint32(AIR)).astype(np.uint32),
            radii=np.where(contact, 0.035, 0.025).astype(np.float32),
        ).partition(two),
        recording=rec,
    )
    rr.log("robot/feet", rr.Points2D.from_fields(draw_order=40.0), static=True, recording=rec)

    # Time series.
    x, xd = traj["x"], traj["xd"]
    for i, j in enumerate(ANGLE_IDX):
        _scalars(
            f"plots/angles/theta{i + 1}",
            times,
            x[:, j],
            rec,
            f"theta{i + 1} (rad)",
            _ANGLE_COLORS[i],
        )
    for i, name in enumerate(TORQUE_NAMES):
        _scalars(
            f"plots/torques/{name}", times, traj["torque"][:, i], rec, f"{name} (N m)", _TAB10[i]
        )
    for i, name in enumerate(GROUND_NAMES):
        _scalars(
            f"plots/ground/{name}", times, traj["ground_force"][:, i], rec, f"{name} (N)", _TAB10[i]
        )
    for i, side in enumerate(("right", "left")):
        _scalars(
            f"plots/contact/{side}",
            times,
            geo["contact"][:, i].astype(np.float64),
            rec,
            f"{side} foot contact",
            _ANGLE_COLORS[i],
        )
    if "cpg_u" in traj:
        y = np.maximum(traj["cpg_u"], 0.0)
        for i in range(12):
            _scalars(f"plots/cpg/y{i + 1}", times, y[:, i], rec, f"y{i + 1}", _TAB10[i])
    _scalars("plots/hip/height", times, x[:, 1], rec, "hip height x2 (m, slope frame)", _TAB10[2])
    _scalars("plots/hip/speed", times, xd[:, 0], rec, "hip speed x1' (m/s)", _TAB10[4])


def blueprint(visual_bounds: tuple[float, float, float, float] | None = None) -> rrb.Blueprint:
    """The layout: the 2D robot/world view beside tabs of time-series plots.

    Args:
        visual_bounds: optional (x_min, x_max, y_min, y_max) of the 2D view in the viewer's
            y-down coordinates (i.e. y_min = -top); auto-fit when ``None``.
    """
    vb = None
    if visual_bounds is not None:
        x0, x1, y0, y1 = visual_bounds
        vb = rrb.VisualBounds2D(x_range=[x0, x1], y_range=[y0, y1])
    scene = rrb.Spatial2DView(
        name="biped", origin="/", contents=["+ /robot/**", "+ /world/**"], visual_bounds=vb
    )
    plots = rrb.Tabs(
        rrb.TimeSeriesView(name="angles", origin="/plots/angles"),
        rrb.TimeSeriesView(name="torques", origin="/plots/torques"),
        rrb.TimeSeriesView(name="ground forces", origin="/plots/ground"),
        rrb.TimeSeriesView(name="contact", origin="/plots/contact"),
        rrb.TimeSeriesView(name="CPG", origin="/plots/cpg"),
        rrb.TimeSeriesView(name="hip", origin="/plots/hip"),
        active_tab=0,
    )
    return rrb.Blueprint(rrb.Horizontal(scene, plots, column_shares=[3, 2]), collapse_panels=False)


def save_rrd(
    traj: dict[str, Any],
    path: str | os.PathLike[str],
    *,
    world_frame: bool = True,
    recording_id: str | None = None,
    application_id: str = APP_ID,
) -> Path:
    """Log ``traj`` into a new recording and write it atomically to ``path`` (.rrd).

    The file holds the recording and :func:`blueprint` as its default blueprint. It is written
    to a temporary file in the same directory and moved into place with :func:`os.replace`.
    """
    traj = validate_traj(traj)  # fail before touching the file system
    path = Path(path)
    # A fresh id per file (rerun's default id is fixed per process).
    rid = recording_id if recording_id is not None else str(uuid.uuid4())
    with atomic_path(path, suffix=".rrd") as tmp:
        rec = rr.RecordingStream(application_id, recording_id=rid)
        rec.save(tmp, default_blueprint=blueprint())
        log_rollout(traj, recording=rec, world_frame=world_frame)
        rec.flush()
        rec.disconnect()  # closes the file sink (writes the footer)
    return path


def spawn(traj: dict[str, Any], *, world_frame: bool = True) -> rr.RecordingStream:
    """Open a live Rerun viewer (``rr.spawn``) and log ``traj`` to it."""
    traj = validate_traj(traj)
    rec = rr.RecordingStream(APP_ID, recording_id=str(uuid.uuid4()))
    rec.spawn(default_blueprint=blueprint())
    log_rollout(traj, recording=rec, world_frame=world_frame)
    rec.flush()
    return rec
