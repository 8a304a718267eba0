"""Log biped rollouts (``traj.npz``) to Rerun: the robot in 2D and 3D, and its time series.

A rollout is a dict of named arrays (see :func:`load_traj`): ``t`` (T,) s, ``x``/``xd`` (T, 14)
maximal coordinates and their velocities (:data:`biped_mj.physics.params.X_NAMES`), ``torque``
(T, 6) Tr1..Tr6, ``ground_force`` (T, 4) Fg1..Fg4, optionally ``cpg_u``/``cpg_v`` (T, 12) Matsuoka
neuron states, and ``meta`` (JSON: controller, body, ramp, terrain, ...).

Everything is logged *batched*: one :func:`rerun.send_columns` call per entity on the
``sim_time`` timeline (a duration timeline, seconds), no per-frame Python loop. Several
rollouts go into one recording side by side (:func:`save_rrd` with a list), each under its own
root ``/<run>`` named for its controller (``/cpg``, ``/nn_pid``; :func:`run_labels`), on the
same timeline.

Entities of a run ``/<run>`` (the drawing is in metres in the walking plane):

* ``scene``: a per-frame translation that keeps the surface point under the hip at x = 0 (the
  follow view looks at ``/<run>``, the whole-walk overview at ``/<run>/scene``);
  ``scene/world``: a static ``scale = (1, -1, 1)``, because Rerun's 2D view is y-down: the
  logged data keep the physical y-up coordinates (heights positive) and the viewer shows them
  y-up.
* ``scene/world/robot/legs``: 2 line strips per frame, hip -> knee -> foot, right leg red,
  left leg blue; ``scene/world/robot/feet``: the 2 feet, orange in contact (Fg2 / Fg4 > 0),
  grey in the air.
* ``scene/world/terrain`` (static): the surface of ``Terrain(roughness, seed)`` over the walked
  range; ``scene/world/hip_path``: one segment per :data:`HIP_PATH_PERIOD`, each at its end
  time, shown up to the time cursor by the blueprint (a visible time range).
* ``model``: a per-frame translation following the hip as ``scene`` does (the 3D view looks
  at ``/<run>`` from a fixed eye); ``model/world``: the MuJoCo model's geoms posed over time
  and the floor (:mod:`biped_mj.viz.rerun_model`).
* ``plots/...``: one entity per signal, named for what it is
  (:mod:`biped_mj.physics.signals`): ``angles/thighs/theta1``, ``angles/shanks/theta3``,
  ``torques/{hips,knees,ankles}/Tr1..Tr6``, ``ground/{horizontal,vertical}/Fg1..Fg4``,
  ``ground/contact/{right,left}``, ``cpg/{hips,knees,ankles}/y1..y12`` (neuron outputs
  max(0, u), flexor/extensor pairs, only with ``cpg_u``), ``hip/height/x2`` (slope frame, m)
  and ``hip/speed/x1_dot`` (m/s).

Frames: the model lives in the slope frame (a ramp is tilted gravity). With
``world_frame=True`` the drawing is rotated to the world view: a ramp of ``ramp_deg`` > 0
(uphill) turns every point counter-clockwise by ``ramp_deg``.

The blueprint (:func:`blueprint`) opens paused at the start, with the 2D follow view, the
overview and the 3D model beside tabs of plots (one panel per joint or force, right and left
leg in each); it fits 1600 x 1000 pixels.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from biped_mj.errors import BipedError
from biped_mj.files import atomic_path
from biped_mj.physics.geometry import feet_from_x, knees_from_x
from biped_mj.physics.params import (
    ANGLE_IDX,
    GROUND_NAMES,
    TORQUE_NAMES,
    BodyParams,
)
from biped_mj.physics.signals import (
    ANGLE_LABELS,
    CPG_JOINTS,
    CPG_LABELS,
    GROUND_LABELS,
    SIDES,
    TORQUE_LABELS,
)
from biped_mj.physics.terrain import DEFAULT_SEED, Terrain, height, terrain_table
from biped_mj.viz.rerun_model import log_model

__all__ = [
    "APP_ID",
    "FOLLOW_WINDOW_M",
    "HIP_PATH_PERIOD",
    "TIMELINE",
    "Run",
    "blueprint",
    "load_traj",
    "log_rollout",
    "run_labels",
    "save_rrd",
    "spawn",
    "traj_geometry",
    "validate_traj",
]

APP_ID = "biped-mj"
TIMELINE = "sim_time"
#: width (m) of the 2D follow view's window around the hip
FOLLOW_WINDOW_M = 3.0
#: time (s) between the hip path's segments
HIP_PATH_PERIOD = 0.01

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
    hip = x[:, 0:2]
    knees = knees_from_x(x, body)  # (T, 2, 2)
    feet, _ = feet_from_x(x, xd, body)  # (T, 2, 2)
    legs = np.stack([np.broadcast_to(hip[:, None], knees.shape), knees, feet], 2)
    # (T, 2, 3, 2) = [right, left] x [hip, knee, foot] x [x, y]
    contact = traj["ground_force"][:, [1, 3]] > 0.0

    # The terrain over the walked range (slope frame), as the contact reads it (Decision D7):
    # straight lines between the 0.1 m samples ("linear"), or cell by cell ("step")
    xs = np.concatenate([hip[:, 0], feet[..., 0].ravel()])
    xs = xs[np.isfinite(xs)]
    lo, hi = (float(xs.min()) - 0.5, float(xs.max()) + 0.5) if xs.size else (-1.0, 1.0)
    terr = Terrain(meta["roughness"], meta["terrain_seed"])
    table = terrain_table([terr])
    edges = terr.cell_edges()
    if (meta.get("options") or {}).get("terrain", "linear") == "step":
        inner = edges[(edges > lo) & (edges < hi)]
        bounds = np.concatenate([[lo], inner, [hi]])
        mids = 0.5 * (bounds[:-1] + bounds[1:])
        hgt = height(table, mids[None, :], "step")[0]
        terrain = np.stack(
            [np.repeat(bounds, 2)[1:-1], np.repeat(hgt, 2)], -1
        )  # (2 * cells, 2): (a, h), (b, h) per cell; risers join consecutive cells
    else:
        centres = 0.5 * (edges[:-1] + edges[1:])
        px = np.concatenate([[lo], centres[(centres > lo) & (centres < hi)], [hi]])
        terrain = np.stack([px, height(table, px[None, :], "linear")[0]], -1)

    if world_frame and meta["ramp_deg"] != 0.0:
        r = _rotation(meta["ramp_deg"]).T
        legs, feet, hip, terrain = legs @ r, feet @ r, hip @ r, terrain @ r
    return {"legs": legs, "feet": feet, "contact": contact, "hip": hip, "terrain": terrain}


# --------------------------------------------------------------------------------------
# Runs: several rollouts in one recording


def _entity_name(label: str) -> str:
    """An entity-path part for a display label (``"nn+pid"`` -> ``"nn_pid"``)."""
    name = re.sub(r"[^A-Za-z0-9_-]+", "_", label).strip("_")
    return name or "rollout"


def run_labels(trajs: Sequence[dict[str, Any]], stems: Sequence[str] | None = None) -> list[str]:
    """Display labels of rollouts: the controller of each (``meta["controller"]``), with the
    file stem added where two rollouts share a controller (``"cpg (a)"``, ``"cpg (b)"``)."""
    ctrl = [str(validate_traj(t)["meta"].get("controller") or "rollout") for t in trajs]
    stems = list(stems) if stems is not None else [str(i + 1) for i in range(len(trajs))]
    out = []
    for c, s in zip(ctrl, stems, strict=True):
        out.append(f"{c} ({s})" if ctrl.count(c) > 1 else c)
    if len({_entity_name(x) for x in out}) < len(out):  # still equal: number them
        out = [f"{x} #{i + 1}" for i, x in enumerate(out)]
    return out


@dataclass(frozen=True)
class Run:
    """One rollout's place in a recording: its display ``label`` and entity root ``/<name>``."""

    label: str
    has_cpg: bool = True

    @property
    def name(self) -> str:
        return _entity_name(self.label)

    @property
    def root(self) -> str:
        return f"/{self.name}"


# --------------------------------------------------------------------------------------
# Plot panels: (tab, [(panel, entity subpath, [(leaf, Signal or name, colour index)])])

_RIGHT_RGB, _LEFT_RGB = [214, 39, 40], [31, 119, 180]
_RIGHT_LIGHT, _LEFT_LIGHT = [255, 152, 150], [158, 202, 225]


#: a series: (entity leaf, name, RGB); a panel: (title, entity subpath, series); a tab: (name,
#: panels)
Series = tuple[str, str, list[int]]
Panel = tuple[str, str, list[Series]]


def _panels(has_cpg: bool) -> list[tuple[str, list[Panel]]]:
    """The plot tabs and their panels (one per joint or force, right and left leg in each)."""
    a, tq, g = ANGLE_LABELS, TORQUE_LABELS, GROUND_LABELS
    tabs = [
        ("angles", [
            ("thighs", "angles/thighs",
             [("theta1", a[0].title, _RIGHT_RGB), ("theta2", a[1].title, _LEFT_RGB)]),
            ("shanks", "angles/shanks",
             [("theta3", a[2].title, _RIGHT_RGB), ("theta4", a[3].title, _LEFT_RGB)]),
        ]),
        ("torques", [
            (joint, f"torques/{joint}",
             [(tq[2 * i].symbol, tq[2 * i].title, _RIGHT_RGB),
              (tq[2 * i + 1].symbol, tq[2 * i + 1].title, _LEFT_RGB)])
            for i, joint in enumerate(("hips", "knees", "ankles"))
        ]),
        ("ground", [
            ("horizontal forces", "ground/horizontal",
             [("Fg1", g[0].title, _RIGHT_RGB), ("Fg3", g[2].title, _LEFT_RGB)]),
            ("vertical forces", "ground/vertical",
             [("Fg2", g[1].title, _RIGHT_RGB), ("Fg4", g[3].title, _LEFT_RGB)]),
            ("contact", "ground/contact",
             [("right", "right foot on the ground (0/1)", _RIGHT_RGB),
              ("left", "left foot on the ground (0/1)", _LEFT_RGB)]),
        ]),
    ]  # fmt: skip
    if has_cpg:
        cpg = []
        for joint, pairs in CPG_JOINTS.items():
            series = []
            for side, flexor, extensor in pairs:
                right = side == "right"
                dark, light = (_RIGHT_RGB, _RIGHT_LIGHT) if right else (_LEFT_RGB, _LEFT_LIGHT)
                series.append((f"y{flexor}", CPG_LABELS[flexor - 1].title, dark))
                series.append((f"y{extensor}", CPG_LABELS[extensor - 1].title, light))
            cpg.append((f"CPG {joint}", f"cpg/{joint}", series))
        tabs.append(("CPG", cpg))
    tabs.append(("hip", [
        ("hip height", "hip/height",
         [("x2", "hip height x2 (m, slope frame)", [44, 160, 44])]),
        ("hip speed", "hip/speed",
         [("x1_dot", "hip speed x1' (m/s, along the slope)", [148, 103, 189])]),
    ]))  # fmt: skip
    return tabs


def _series_values(traj: dict[str, Any], contact: np.ndarray) -> dict[str, np.ndarray]:
    x, xd = traj["x"], traj["xd"]
    out: dict[str, np.ndarray] = {}
    for i, j in enumerate(ANGLE_IDX):
        out[f"angles/{('thighs', 'shanks')[i // 2]}/theta{i + 1}"] = x[:, j]
    for i, name in enumerate(TORQUE_NAMES):
        out[f"torques/{('hips', 'knees', 'ankles')[i // 2]}/{name}"] = traj["torque"][:, i]
    for i, name in enumerate(GROUND_NAMES):
        out[f"ground/{('horizontal', 'vertical')[i % 2]}/{name}"] = traj["ground_force"][:, i]
    for i, side in enumerate(SIDES):
        out[f"ground/contact/{side}"] = contact[:, i].astype(np.float64)
    if "cpg_u" in traj:
        y = np.maximum(traj["cpg_u"], 0.0)
        for joint, pairs in CPG_JOINTS.items():
            for _, flexor, extensor in pairs:
                for k in (flexor, extensor):
                    out[f"cpg/{joint}/y{k}"] = y[:, k - 1]
    out["hip/height/x2"] = x[:, 1]
    out["hip/speed/x1_dot"] = xd[:, 0]
    return out


def _shade(rgb: list[int], index: int) -> list[int]:
    """The colour of series ``rgb`` for the ``index``-th run of a recording (darker each)."""
    f = 0.6**index
    return [int(round(c * f)) for c in rgb]


# --------------------------------------------------------------------------------------
# Logging


def _follow_origin(traj: dict[str, Any], world_frame: bool) -> np.ndarray:
    """(T, 2) the point the follow view centres on: the surface point under the hip (the
    slope-frame point (x1, 0), in the drawing's frame), m."""
    base = np.stack([traj["x"][:, 0], np.zeros_like(traj["x"][:, 0])], -1)
    if world_frame and traj["meta"]["ramp_deg"] != 0.0:
        base = base @ _rotation(traj["meta"]["ramp_deg"]).T
    # a failed simulation (NaN) keeps the last finite centre
    good = np.all(np.isfinite(base), axis=1)
    if not good.any():
        return np.zeros_like(base)
    idx = np.maximum.accumulate(np.where(good, np.arange(len(base)), 0))
    out = base[idx]
    out[: int(np.argmax(good))] = base[int(np.argmax(good))]
    return out


def log_rollout(
    traj: dict[str, Any],
    recording: rr.RecordingStream | None = None,
    world_frame: bool = True,
    label: str | None = None,
    index: int = 0,
    model3d: bool = True,
    name_prefix: str = "",
) -> Run:
    """Log one rollout (batched, one ``send_columns`` per entity) on the ``sim_time`` timeline.

    Args:
        traj: rollout dict (as from :func:`load_traj`, or raw arrays, validated here).
        recording: the stream to log to; ``None`` uses the current global/thread recording.
        world_frame: rotate the drawing by the ramp angle into the world view (default);
            ``False`` draws the slope frame (the model's own coordinates).
        label: the rollout's display label (default: its controller); its entity root is
            ``/<label with + and spaces as _>``.
        index: the rollout's position in a recording of several (shades its plot colours).
        name_prefix: put before every series name (``"cpg: "`` when several are compared).
        model3d: also log the MuJoCo model's geoms (:mod:`biped_mj.viz.rerun_model`).

    Returns:
        The :class:`Run` (label, entity root) for :func:`blueprint`.
    """
    traj = validate_traj(traj)
    rec = recording
    if label is None:
        label = run_labels([traj])[0]
    run = Run(label, has_cpg="cpg_u" in traj)
    r = run.root
    n = traj["t"].shape[0]
    geo = traj_geometry(traj, world_frame=world_frame)
    times = rr.TimeColumn(TIMELINE, duration=traj["t"])

    # The drawing: <r>/scene moves so that the surface under the hip stays at x = 0 (the
    # follow view); <r>/scene/world turns the physical y-up data into Rerun's y-down 2D view.
    centre = _follow_origin(traj, world_frame)
    shift = np.zeros((n, 3))
    shift[:, 0], shift[:, 1] = -centre[:, 0], centre[:, 1]
    rr.send_columns(f"{r}/scene", indexes=[times],
                    columns=rr.Transform3D.columns(translation=shift), recording=rec)  # fmt: skip
    w = f"{r}/scene/world"
    rr.log(w, rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True, recording=rec)
    rr.log(
        f"{w}/terrain",
        rr.LineStrips2D(
            [geo["terrain"].astype(np.float32)], colors=TERRAIN, radii=0.006, draw_order=10.0
        ),
        static=True,
        recording=rec,
    )
    # hip path: one segment per ~10 ms, each at its end time; the blueprint shows those up to
    # the time cursor (a visible time range on this entity)
    hip = geo["hip"]
    t = traj["t"]
    frame_dt = float(np.median(np.diff(t))) if n > 1 else 1.0
    stride = max(1, int(round(HIP_PATH_PERIOD / frame_dt))) if frame_dt > 0 else 1
    ends = np.arange(stride, n, stride) if n > stride else np.array([n - 1])
    starts = np.maximum(ends - stride, 0)
    segs = np.stack([hip[starts], hip[ends]], 1).astype(np.float32)
    segs = np.nan_to_num(segs, nan=0.0)
    rr.send_columns(
        f"{w}/hip_path",
        indexes=[rr.TimeColumn(TIMELINE, duration=t[ends])],
        columns=rr.LineStrips2D.columns(strips=segs),
        recording=rec,
    )
    rr.log(f"{w}/hip_path", rr.LineStrips2D.from_fields(colors=HIP_PATH, radii=0.004,
                                                        draw_order=15.0),
           static=True, recording=rec)  # fmt: skip

    # Robot, per frame: 2 strips of 3 points, 2 feet.
    two = np.full(n, 2, dtype=np.int32)
    legs = np.ascontiguousarray(geo["legs"].reshape(2 * n, 3, 2), dtype=np.float32)
    rr.send_columns(
        f"{w}/robot/legs",
        indexes=[times],
        columns=rr.LineStrips2D.columns(
            strips=legs,
            colors=np.tile(_LEG_COLORS, n),
            radii=np.full(2 * n, 0.02, dtype=np.float32),
        ).partition(two),
        recording=rec,
    )
    rr.log(f"{w}/robot/legs", rr.LineStrips2D.from_fields(draw_order=30.0), static=True,
           recording=rec)  # fmt: skip
    contact = geo["contact"].reshape(-1)
    rr.send_columns(
        f"{w}/robot/feet",
        indexes=[times],
        columns=rr.Points2D.columns(
            positions=np.ascontiguousarray(geo["feet"].reshape(2 * n, 2), dtype=np.float32),
            colors=np.where(contact, np.uint32(CONTACT), np.uint32(AIR)).astype(np.uint32),
            radii=np.where(contact, 0.035, 0.025).astype(np.float32),
        ).partition(two),
        recording=rec,
    )
    rr.log(f"{w}/robot/feet", rr.Points2D.from_fields(draw_order=40.0), static=True,
           recording=rec)  # fmt: skip

    # The MuJoCo model in 3D (terrain profile back in the slope frame).
    if model3d:
        profile = geo["terrain"]
        if world_frame and traj["meta"]["ramp_deg"] != 0.0:
            profile = profile @ _rotation(traj["meta"]["ramp_deg"])
        # <r>/model follows the hip as <r>/scene does (x, z = the drawing's x, y)
        follow = np.zeros((n, 3))
        follow[:, 0], follow[:, 2] = -centre[:, 0], -centre[:, 1]
        rr.send_columns(f"{r}/model", indexes=[times], recording=rec,
                        columns=rr.Transform3D.columns(translation=follow))  # fmt: skip
        log_model(f"{r}/model/world", traj, profile, times, recording=rec,
                  world_frame=world_frame)  # fmt: skip

    # Time series, one entity per signal, named for what it is.
    values = _series_values(traj, geo["contact"])
    prefix = name_prefix
    for _, panels in _panels(run.has_cpg):
        for _, sub, series in panels:
            for leaf, title, rgb in series:
                path = f"{r}/plots/{sub}/{leaf}"
                rr.log(path, rr.SeriesLines(names=prefix + title, colors=_shade(rgb, index)),
                       static=True, recording=rec)  # fmt: skip
                rr.send_columns(path, indexes=[times],
                                columns=rr.Scalars.columns(scalars=values[f"{sub}/{leaf}"]),
                                recording=rec)  # fmt: skip
    return run


def _up_to_cursor() -> rrb.VisibleTimeRanges:
    return rrb.VisibleTimeRanges(
        rrb.VisibleTimeRange(TIMELINE, start=rrb.TimeRangeBoundary.infinite(),
                             end=rrb.TimeRangeBoundary.cursor_relative(seconds=0.0))
    )  # fmt: skip


def blueprint(
    runs: Sequence[Run] | None = None,
    window_m: float = FOLLOW_WINDOW_M,
    active_tab: str = "angles",
) -> rrb.Blueprint:
    """The layout: per rollout a 2D view following the robot, a whole-walk overview and the
    3D model (side by side for several rollouts), beside tabs of time-series plots in which
    every rollout's signal of a panel is overlaid.

    Args:
        runs: the logged rollouts (:func:`log_rollout`'s return values); default one run of
            the CPG.
        window_m: width (m) of the follow view's window around the hip.
        active_tab: the plot tab shown first (angles, torques, ground, CPG, hip).
    """
    runs = list(runs) if runs else [Run("cpg")]
    hw = 0.5 * window_m
    follow, overview, model = [], [], []
    for run in runs:
        r = run.root
        path = {f"{r}/scene/world/hip_path": _up_to_cursor()}
        follow.append(rrb.Spatial2DView(
            name=f"{run.label}: following the hip", origin=r, contents=[f"+ {r}/scene/**"],
            visual_bounds=rrb.VisualBounds2D(x_range=[-hw, hw], y_range=[-1.55, 0.25]),
            overrides=path))  # fmt: skip
        overview.append(rrb.Spatial2DView(
            name=f"{run.label}: whole walk", origin=f"{r}/scene",
            contents=[f"+ {r}/scene/**"], overrides=path))  # fmt: skip
        model.append(rrb.Spatial3DView(
            name=f"{run.label}: MuJoCo model", origin=r, contents=[f"+ {r}/model/**"],
            eye_controls=rrb.EyeControls3D(
                kind=rrb.Eye3DKind.Orbital, position=[0.9, -2.6, 1.2], look_target=[0.0, 0.0, 0.55],
                eye_up=[0.0, 0.0, 1.0]),
            line_grid=rrb.LineGrid3D(visible=False)))  # fmt: skip
    scene = rrb.Vertical(rrb.Horizontal(*follow), rrb.Horizontal(*overview),
                         rrb.Horizontal(*model), row_shares=[5, 2, 5])  # fmt: skip
    tabs = []
    has_cpg = any(run.has_cpg for run in runs)
    for tab, panels in _panels(has_cpg):
        views = []
        for panel, sub, _ in panels:
            views.append(rrb.TimeSeriesView(
                name=panel, origin="/",
                contents=[f"+ {run.root}/plots/{sub}/**" for run in runs],
                plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.LeftTop, visible=True)))  # fmt: skip
        tabs.append(rrb.Vertical(*views, name=tab))
    names = [name for name, _ in _panels(has_cpg)]
    if active_tab not in names:
        raise BipedError(f"no plot tab {active_tab!r} (tabs: {', '.join(names)})")
    plots = rrb.Tabs(*tabs, active_tab=names.index(active_tab))
    return rrb.Blueprint(
        rrb.Horizontal(scene, plots, column_shares=[1, 1]),
        rrb.TimePanel(timeline=TIMELINE, play_state="paused", state="collapsed"),
        collapse_panels=True,
    )


def _recording_name(labels: Sequence[str], trajs: Sequence[dict[str, Any]]) -> str:
    m = trajs[0]["meta"]
    where = f"u0 {m['u0']:g}" if m.get("u0") is not None else ""
    where += f", ramp {m['ramp_deg']:g} deg" if m["ramp_deg"] else ", level"
    if m["roughness"]:
        where += f", rough {m['roughness']:g} m"
    return f"{' vs '.join(labels)} ({where.strip(', ')})"


def _recording_id(name: str, trajs: Sequence[dict[str, Any]]) -> str:
    """A readable id that changes with the data: the name and a digest of the arrays."""
    h = hashlib.sha1()
    for t in trajs:
        for k in ("t", "x", "torque"):
            h.update(np.ascontiguousarray(t[k]).tobytes())
    return f"{_entity_name(name)}-{h.hexdigest()[:8]}"


def _log_all(rec: rr.RecordingStream, trajs: Sequence[dict[str, Any]], labels: Sequence[str],
             world_frame: bool) -> list[Run]:  # fmt: skip
    single = len(trajs) == 1
    return [log_rollout(t, recording=rec, world_frame=world_frame, label=lab, index=i,
                        name_prefix="" if single else f"{lab}: ")
            for i, (t, lab) in enumerate(zip(trajs, labels, strict=True))]  # fmt: skip


def _prepare(traj: dict[str, Any] | Sequence[dict[str, Any]], labels: Sequence[str] | None):
    trajs = [traj] if hasattr(traj, "keys") else list(traj)  # type: ignore[arg-type]
    if not trajs:
        raise BipedError("no rollout to log")
    trajs = [validate_traj(t) for t in trajs]
    labels = list(labels) if labels is not None else run_labels(trajs)
    if len(labels) != len(trajs):
        raise BipedError(f"{len(labels)} labels for {len(trajs)} rollouts")
    return trajs, labels


def save_rrd(
    traj: dict[str, Any] | Sequence[dict[str, Any]],
    path: str | os.PathLike[str],
    *,
    world_frame: bool = True,
    labels: Sequence[str] | None = None,
    recording_id: str | None = None,
    application_id: str = APP_ID,
    active_tab: str = "angles",
) -> Path:
    """Log one rollout, or several side by side, into a new recording written atomically.

    The file holds the recording (named e.g. ``"cpg vs nn+pid (u0 4.5, level)"``, its id that
    name plus a digest of the data) and :func:`blueprint` as its default blueprint. It is
    written to a temporary file in the same directory and moved into place.

    Args:
        traj: a rollout dict, or a sequence of them (aligned on the same ``sim_time``).
        path: the ``.rrd`` to write.
        world_frame: draw in the world view (see :func:`log_rollout`).
        labels: display labels (default :func:`run_labels`: the controllers).
        recording_id: override the recording id.
        application_id: Rerun's application id.
        active_tab: the plot tab shown first (see :func:`blueprint`).
    """
    trajs, labels = _prepare(traj, labels)  # fail before touching the file system
    path = Path(path)
    name = _recording_name(labels, trajs)
    rid = recording_id if recording_id is not None else _recording_id(name, trajs)
    with atomic_path(path, suffix=".rrd") as tmp:
        rec = rr.RecordingStream(application_id, recording_id=rid)
        runs = [Run(lab, "cpg_u" in t) for t, lab in zip(trajs, labels, strict=True)]
        rec.save(tmp, default_blueprint=blueprint(runs, active_tab=active_tab))
        rr.send_recording_name(name, recording=rec)
        _log_all(rec, trajs, labels, world_frame)
        rec.flush()
        rec.disconnect()  # closes the file sink (writes the footer)
    return path


def spawn(traj: dict[str, Any] | Sequence[dict[str, Any]], *, world_frame: bool = True,
          labels: Sequence[str] | None = None) -> rr.RecordingStream:  # fmt: skip
    """Open a live Rerun viewer (``rr.spawn``) and log the rollout(s) to it."""
    trajs, labels = _prepare(traj, labels)
    name = _recording_name(labels, trajs)
    rec = rr.RecordingStream(APP_ID, recording_id=_recording_id(name, trajs))
    runs = [Run(lab, "cpg_u" in t) for t, lab in zip(trajs, labels, strict=True)]
    rec.spawn(default_blueprint=blueprint(runs))
    rr.send_recording_name(name, recording=rec)
    _log_all(rec, trajs, labels, world_frame)
    rec.flush()
    return rec
