"""Render a rollout to an MP4: the MuJoCo scene, a side camera tracking the hip, the slope shown.

API:

* :func:`render_traj` (traj dict -> MP4) draws a recorded trajectory (``rollout.run`` /
  ``traj.npz``): for each video frame at time k / fps the nearest recorded sample is posed
  (qpos from the absolute angles, ``mj_forward``: kinematics only, nothing is simulated) and
  rendered with :class:`mujoco.Renderer`.
* :func:`frame_plan`: which sample each frame shows, where a failing run's video ends and
  from when its picture is held (below, "A failing run").
* :func:`biped_mj.experiments.rollout.record_video` (RolloutSpec -> MP4) runs the rollout with
  a recording step that covers the frame rate, then renders it; returns the simulate and render
  timings. The ``video`` sub-command (``biped_mj.cli.viz``) does either: ``video traj.npz``
  renders a saved rollout.
* :func:`setup_mediapy`: mediapy with the ffmpeg of imageio-ffmpeg (below).

Frames and the slope. The model lives in the slope frame: x along the walking surface, z its
normal, a ramp is tilted gravity and the ground stays z = 0 (the rough terrain is a heightfield
on it). The video shows the world as it is: the camera frame is the level side view (looking
along +y, elevation ``elevation``) rotated about the y axis by the ramp angle, i.e. every
camera axis v becomes ``R_y(ramp) v`` in model coordinates. The image is then the world view:
the ground rises to the right (the walking direction) for a positive (uphill) ramp and falls
for a negative one, gravity points straight down the image, and the robot stays exactly where
it is relative to the ground (only the camera moves). It is the same rotation as
``biped_mj.viz.rerun_log``'s ``world_frame`` (counter-clockwise by ``ramp_deg``). The camera
is a world camera added to the model (``video``) whose pose is written into ``model.cam_pos``
/ ``cam_quat`` every frame; its look-at point is (hip x, 0, ``look_height``) in the slope frame,
so it tracks the hip along the slope without bobbing with it.

A failing run. When the trajectory's ``meta`` records a failure of the success test (as
``rollout.run`` writes it), every frame from the failure on carries its reason and time (a
banner; every frame carries the time, top right), and the video ends ``after_failure``
(1 s) after it instead of filming the rest of the recording. The picture is held on the
last frame with the robot in view once its hip drops below ``FLOOR_HIP`` (the robot lies on
the floor: its only ground contacts are the feet, so it would then sink through the floor) or
rises out of the top of the view, or its state stops being finite: an empty floor is never
filmed.

Rendering cost. Software GL (Mesa llvmpipe) renders every pixel on the CPU, so shadows and
reflections (scene flags ``mjRND_SHADOW``, ``mjRND_REFLECTION``) are off unless asked for, and
the default size is a modest 640x360.

OpenGL backend. MuJoCo fixes its GL backend when ``mujoco`` is first imported, from
``MUJOCO_GL``. Importing this module first (or ``biped_mj.cli``) on Linux sets ``MUJOCO_GL=egl``
when it is unset (headless: Mesa's EGL on a CPU, the NVIDIA driver's on a GPU); a value the user
set is kept, and nothing can be changed once ``mujoco`` was imported. If the renderer cannot be
created in this process (no EGL, or a glfw backend without a display), the frames are rendered
in a child Python process with the other headless backend (``osmesa`` after ``egl``, and ``egl``
after anything else); if that fails too a RuntimeError says what to install and set.

Output: H.264 MP4 (yuv420p, so even width and height) written by ``mediapy.write_video`` with
the ffmpeg binary of ``imageio-ffmpeg``, frames streamed to ffmpeg (no whole video in memory),
atomically: a temporary ``.mp4`` beside the target, renamed over it when complete.

mediapy and its ffmpeg. mediapy looks for a program ``ffmpeg`` on PATH, which a machine may
not have; the package depends on ``imageio-ffmpeg``, which ships one. :func:`setup_mediapy`
points mediapy at it, and is what this module uses (and what a user's own script calls before
``mediapy.read_video``: the one line is ``from biped_mj.viz.video import setup_mediapy;
mediapy = setup_mediapy()``). It also bridges one incompatibility: mediapy 1.2.7 reads videos
with ffmpeg's ``-vsync`` option, which ffmpeg 9 (imageio-ffmpeg 0.8) no longer has, so
:func:`setup_mediapy` has mediapy pass its replacement ``-fps_mode`` (ffmpeg >= 5.1) instead.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from biped_mj.errors import BipedError
from biped_mj.files import atomic_path, check_writable
from biped_mj.physics.params import DT, BodyParams, Options
from biped_mj.physics.terrain import DEFAULT_SEED, Terrain

if TYPE_CHECKING:
    import mujoco

# mujoco is imported lazily (inside the functions), so that this module is cheap to import for
# the CLI's argument parser and so that MUJOCO_GL below still takes effect
if sys.platform.startswith("linux") and "mujoco" not in sys.modules:
    os.environ.setdefault("MUJOCO_GL", "egl")  # must precede the first `import mujoco`

__all__ = ["frame_every", "render_traj", "setup_mediapy"]

CAMERA = "video"
#: camera defaults: distance to the look-at point (m), elevation (deg, < 0 looks down),
#: look-at height above the ground (m) and vertical field of view (deg)
DISTANCE, ELEVATION, LOOK_HEIGHT, FOVY = 2.3, -8.0, 0.65, 45.0
MAX_SIZE = 4096
#: a failing run's video goes on this long after the failure (s), then ends
AFTER_FAILURE = 1.0
#: hip height (m, above the slope) under which the robot lies on the floor: the picture is
#: held from there on (the model's only ground contacts are the feet; the rest would sink)
FLOOR_HIP = 0.15
#: the success test's reasons, as the banner of a failing run's video says them
REASON_TEXT = {
    "slow": "too slow",
    "low_hip": "hip too low",
    "jump": "jumped too high",
    "foot_above_hip": "a foot above the hip",
    "nonfinite": "state not finite",
    "unstable": "unstable state",
    "diverged": "the simulation diverged",
}
#: headless backends tried in a child process when this process cannot render
FALLBACK_BACKENDS = ("egl", "osmesa")
_CHILD_ENV = "BIPED_MJ_VIDEO_CHILD"
_INSTALL_HINT = (
    "Install a headless OpenGL: Mesa's EGL (Debian/Ubuntu: apt install libegl1 "
    "libgl1-mesa-dri; NVIDIA machines: the driver's libEGL) for MUJOCO_GL=egl, or OSMesa "
    "(apt install libosmesa6) and set MUJOCO_GL=osmesa; MUJOCO_GL must be set before Python "
    "first imports mujoco (e.g. MUJOCO_GL=osmesa biped-mj video ...)."
)


# ------------------------------------------------------------------------- helpers


def gl_backend() -> str:
    """The GL backend mujoco picked at import: 'egl', 'osmesa', 'glfw', ... ('' if none)."""
    from mujoco.rendering.classic import gl_context

    cls = getattr(gl_context, "GLContext", None)
    mod = getattr(cls, "__module__", "") or ""
    if mod.startswith("mujoco."):
        return mod.split(".")[1]
    return os.environ.get("MUJOCO_GL", "")


def _meta(traj: dict) -> dict[str, Any]:
    m = traj.get("meta")
    if m is None:
        return {}
    if isinstance(m, dict):
        return m
    return json.loads(str(np.asarray(m)))


def check_out(out_path: str | Path) -> Path:
    """The video output path, checked: ``.mp4`` and writable (before any work)."""
    out = Path(out_path)
    if out.suffix.lower() != ".mp4":
        raise BipedError(f"video output must end in .mp4, got {str(out_path)!r}")
    return check_writable(out, "video output")


def check_size(width: int, height: int) -> None:
    for name, v in (("width", width), ("height", height)):
        if int(v) != v or not 16 <= v <= MAX_SIZE or v % 2:
            raise BipedError(f"{name} must be an even number of pixels in [16, {MAX_SIZE}], "
                             f"got {v!r} (H.264 yuv420p needs even sizes)")  # fmt: skip


def frame_indices(t: np.ndarray, fps: float, seconds: float | None = None) -> np.ndarray:
    """Index of the recorded sample nearest each video frame time k / fps.

    The video covers ``[t0, t0 + seconds)`` (default: the recording's span plus one sample
    spacing, i.e. the simulated time), so ``floor(seconds * fps)`` frames, at least one.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise BipedError("traj['t'] must be a non-empty 1-D array")
    if seconds is None:
        step = float(np.median(np.diff(t))) if t.size > 1 else 0.0
        seconds = float(t[-1] - t[0]) + step
    n = max(1, int(math.floor(seconds * fps + 1e-6)))
    ft = t[0] + np.arange(n) / fps
    j = np.clip(np.searchsorted(t, ft), 1, max(t.size - 1, 1))
    if t.size == 1:
        return np.zeros(n, dtype=np.intp)
    left_closer = (ft - t[j - 1]) <= (t[j] - ft)
    return np.where(left_closer, j - 1, j).astype(np.intp)


def _camera_pose(lookat: np.ndarray, ramp_deg: float, distance: float, elevation: float):
    """Position and quaternion (model = slope frame) of the level side view rotated by the ramp."""
    import mujoco

    e, r = math.radians(elevation), math.radians(ramp_deg)
    fwd = np.array([0.0, math.cos(e), math.sin(e)])  # looking along +y, e < 0 looks down
    right = np.array([1.0, 0.0, 0.0])
    back = -fwd
    up = np.cross(back, right)
    c, s = math.cos(r), math.sin(r)
    rot = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # world -> slope frame
    axes = rot @ np.column_stack([right, up, back])  # camera x, y, z axes (columns)
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, axes.ravel())
    return lookat - distance * (rot @ fwd), quat


def _poses(q: np.ndarray) -> np.ndarray:
    """MuJoCo qpos per sample; a non-finite sample (diverged run) repeats the last good one."""
    from biped_mj.physics.geometry import q_to_qpos

    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != 6:
        raise BipedError(f"traj['q'] must have shape (T, 6), got {q.shape}")
    ok = np.all(np.isfinite(q), axis=1)
    if not ok.any():
        raise BipedError("traj['q'] has no finite sample to draw")
    good = np.maximum.accumulate(np.where(ok, np.arange(len(q)), -1))
    good[good < 0] = int(np.argmax(ok))
    return q_to_qpos(q[good])


def failure_of(meta: dict) -> tuple[str, float] | None:
    """(reason, time in s) of the failure recorded in a trajectory's ``meta["success"]``
    (None for a walk, or when nothing is recorded)."""
    rec = meta.get("success")
    if not isinstance(rec, dict) or rec.get("success", True):
        return None
    try:
        t = float(rec.get("t_fail"))
    except (TypeError, ValueError):
        return None
    return (str(rec.get("reason")), t) if math.isfinite(t) else None


def frame_plan(traj: dict, fps: float, seconds: float | None = None,
               after_failure: float | None = AFTER_FAILURE, distance: float = DISTANCE,
               look_height: float = LOOK_HEIGHT) -> dict[str, Any]:  # fmt: skip
    """What each video frame shows: ``idx`` (the recorded sample posed), ``t`` (its frame
    time, s), ``failure`` (:func:`failure_of`), ``held_from`` (the first frame time whose
    picture is held on the last one with the robot in view, None if none is) and ``end``
    (s, the video's length). See the module docstring ("A failing run")."""
    t = np.asarray(traj["t"], dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise BipedError("traj['t'] must be a non-empty 1-D array")
    if seconds is None:
        step = float(np.median(np.diff(t))) if t.size > 1 else 0.0
        seconds = float(t[-1] - t[0]) + step
    failure = failure_of(_meta(traj))
    if failure is not None and after_failure is not None and failure[0] != "slow":
        seconds = max(min(seconds, failure[1] - t[0] + after_failure), 1.0 / fps)
    idx = frame_indices(t, fps, seconds)
    ft = t[0] + np.arange(idx.size) / fps
    q = np.asarray(traj["q"], dtype=float)[idx]
    top = look_height + distance * math.tan(math.radians(FOVY / 2))  # the view's top edge
    in_view = np.all(np.isfinite(q), axis=1) & (q[:, 1] >= FLOOR_HIP) & (q[:, 1] <= top)
    held_from = None
    if in_view[0] and not in_view.all():
        k = int(np.argmin(in_view))
        idx[k:] = idx[k - 1]
        held_from = float(ft[k])
    return {"idx": idx, "t": ft, "failure": failure, "held_from": held_from,
            "end": idx.size / fps}  # fmt: skip


def _font(size: int):
    """A bold sans-serif TrueType font of ``size`` pixels (matplotlib's DejaVu Sans)."""
    from matplotlib import font_manager
    from PIL import ImageFont

    path = font_manager.findfont(font_manager.FontProperties(family="DejaVu Sans",
                                                             weight="bold"))  # fmt: skip
    return ImageFont.truetype(path, size)


def _marks(frame_t: float, plan: dict, after_failure: float | None) -> list[str]:
    """The banner lines of the frame at ``frame_t``: the failure once it happened (a run that
    is too slow: in its last ``after_failure`` seconds), then whether the picture is held."""
    failure = plan["failure"]
    if failure is None:
        return []
    reason, t_fail = failure
    shown_from = t_fail - (after_failure or 0.0) if reason == "slow" else t_fail
    if frame_t < shown_from - 1e-9:
        return []
    when = "at the end" if reason == "slow" else f"at {t_fail:.2f} s"
    lines = [f"FAILS {when}: {reason} ({REASON_TEXT.get(reason, reason)})"]
    if plan["held_from"] is not None and frame_t >= plan["held_from"] - 1e-9:
        lines.append(f"picture held from {plan['held_from']:.2f} s: the robot is down")
    return lines


def _draw_marks(img: np.ndarray, frame_t: float, lines: list[str], fonts: tuple) -> np.ndarray:
    """The frame with the time (top right) and the banner lines (top left) drawn on it, on
    dark boxes, in type scaled with the frame's height."""
    from PIL import Image, ImageDraw

    big, small = fonts
    pic = Image.fromarray(img)
    draw = ImageDraw.Draw(pic, "RGBA")
    pad = max(2, big.size // 4)
    clock = f"t = {frame_t:.2f} s"
    box = draw.textbbox((0, 0), clock, font=small)
    x = pic.width - (box[2] - box[0]) - 3 * pad
    draw.rectangle((x - pad, pad, pic.width - pad, 3 * pad + box[3]), fill=(0, 0, 0, 150))
    draw.text((x, 2 * pad), clock, font=small, fill=(255, 255, 255, 255))
    y = pad
    for n, line in enumerate(lines):
        font = big if n == 0 else small
        box = draw.textbbox((0, 0), line, font=font)
        draw.rectangle((pad, y, 3 * pad + box[2], y + 2 * pad + box[3]), fill=(0, 0, 0, 170))
        draw.text((2 * pad, y + pad), line, font=font,
                  fill=(255, 90, 80, 255) if n == 0 else (255, 255, 255, 255))  # fmt: skip
        y += 2 * pad + box[3] + pad
    return np.asarray(pic)


def _new_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    import mujoco

    return mujoco.Renderer(model, height=height, width=width)


def _build(meta: dict, terrain: Terrain | None, width: int, height: int) -> mujoco.MjModel:
    from biped_mj.physics.model import build_spec

    body = BodyParams(**meta["body"]) if meta.get("body") else BodyParams()
    opts = Options(**meta["options"]) if meta.get("options") else Options()
    spec = build_spec(body, opts, terrain, scene=True)
    spec.worldbody.add_camera(name=CAMERA, fovy=FOVY, pos=[0.0, -DISTANCE, LOOK_HEIGHT])
    spec.visual.global_.offwidth = max(spec.visual.global_.offwidth, width)
    spec.visual.global_.offheight = max(spec.visual.global_.offheight, height)
    return spec.compile()


# ------------------------------------------------------------------------- rendering


def render_traj(
    traj: dict,
    out_path: str | Path,
    fps: float = 30,
    width: int = 640,
    height: int = 360,
    ramp_deg: float | None = None,
    terrain: Terrain | None = None,
    shadows: bool = False,
    reflections: bool = False,
    *,
    distance: float = DISTANCE,
    elevation: float = ELEVATION,
    look_height: float = LOOK_HEIGHT,
    after_failure: float | None = AFTER_FAILURE,
    marks: bool = True,
    progress: Callable[[int], Any] | None = None,
) -> dict[str, Any]:
    """Render a recorded trajectory to an MP4 (see the module docstring for the view).

    Args:
        traj: ``t`` (T,) s and ``q`` (T, 6) = [x1, x2, theta1..theta4] (absolute angles), and
            optionally ``meta`` (JSON string or dict: ``ramp_deg``, ``roughness``,
            ``terrain_seed``, ``body``, ``options``, ``seconds``) as written by ``rollout.run``.
        out_path: the ``.mp4`` to write (atomically; parent folders are created).
        fps: video frame rate; frame k shows the recorded sample nearest t0 + k / fps.
        width, height: pixels, even (H.264 yuv420p).
        ramp_deg: ramp angle (deg, + uphill) the view is rotated by; None: ``meta``, else 0.
        terrain: the rough ground drawn as a heightfield; None: ``meta``'s roughness and seed.
        shadows, reflections: MuJoCo scene flags (off: cheap on software GL).
        distance, elevation, look_height: camera distance (m), elevation (deg, < 0 looks
            down) and look-at height above the ground (m).
        after_failure: a failing run's video ends this long after the failure (s); None:
            the whole recording (the picture is still held once the robot is down).
        marks: draw the time and, from a failure on, its reason and time on the frames.
        progress: called with the number of frames done, after each frame.

    Returns:
        ``frames``, ``render_seconds`` (posing + drawing + reading pixels), ``seconds``
        (wall time of the whole call: model, renderer, encoding included), ``ms_per_frame``,
        ``path``, ``fps``, ``width``, ``height``, ``backend`` (the GL backend used),
        ``failure`` (``{"reason", "t_fail"}`` or None), ``held_from`` (s or None) and
        ``video_seconds`` (see :func:`frame_plan`).
    """
    import mujoco

    out = check_out(out_path)
    if not (math.isfinite(fps) and fps > 0):
        raise BipedError(f"fps must be a positive number, got {fps!r}")
    check_size(width, height)
    for name, v in (("distance", distance), ("elevation", elevation), ("look_height", look_height)):
        if not math.isfinite(v):
            raise BipedError(f"{name} must be finite, got {v!r}")
    if not (distance > 0 and -89.0 <= elevation <= 89.0):
        raise BipedError(f"need distance > 0 and elevation in [-89, 89] deg, got "
                         f"{distance!r}, {elevation!r}")  # fmt: skip
    meta = _meta(traj)
    if ramp_deg is None:
        ramp_deg = float(meta.get("ramp_deg") or 0.0)
    if terrain is None:
        terrain = Terrain(float(meta.get("roughness") or 0.0),
                          int(meta.get("terrain_seed") or DEFAULT_SEED))  # fmt: skip
    if after_failure is not None and not (math.isfinite(after_failure) and after_failure >= 0):
        raise BipedError(f"after_failure must be a number of seconds >= 0, got {after_failure!r}")
    seconds = meta.get("seconds")
    plan = frame_plan(traj, fps, float(seconds) if seconds else None, after_failure, distance,
                      look_height)  # fmt: skip
    idx = plan["idx"]
    qpos = _poses(traj["q"])
    opts = dict(fps=fps, width=width, height=height, ramp_deg=ramp_deg, shadows=shadows,
                reflections=reflections, distance=distance, elevation=elevation,
                look_height=look_height, after_failure=after_failure, marks=marks)  # fmt: skip
    fonts = (_font(max(12, round(height / 20))), _font(max(10, round(height / 26))))

    t_start = time.perf_counter()
    model = _build(meta, terrain, width, height)
    try:
        renderer = _new_renderer(model, height, width)
    except Exception as err:  # no usable GL context in this process
        if os.environ.get(_CHILD_ENV):
            raise
        return _render_in_child(traj, out, opts, terrain, err, t_start)
    backend = gl_backend()
    with renderer:
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(shadows)
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = bool(reflections)
        data = mujoco.MjData(model)
        cam = model.camera(CAMERA).id
        timing = {"render": 0.0}

        def frames() -> Iterator[np.ndarray]:
            for k, i in enumerate(idx):
                t0 = time.perf_counter()
                data.qpos[:] = qpos[i]
                data.time = float(traj["t"][i])
                lookat = np.array([qpos[i, 0], 0.0, look_height])
                model.cam_pos[cam], model.cam_quat[cam] = _camera_pose(
                    lookat, ramp_deg, distance, elevation
                )
                mujoco.mj_forward(model, data)
                renderer.update_scene(data, camera=CAMERA)
                img = renderer.render()
                if marks:
                    ft = float(plan["t"][k])
                    img = _draw_marks(img, ft, _marks(ft, plan, after_failure), fonts)
                timing["render"] += time.perf_counter() - t0
                yield img
                if progress is not None:
                    progress(k + 1)

        _write_mp4(out, frames(), fps)
    total = time.perf_counter() - t_start
    return {
        "frames": int(idx.size),
        "render_seconds": timing["render"],
        "seconds": total,
        "ms_per_frame": 1e3 * timing["render"] / idx.size,
        "path": str(out),
        "fps": fps,
        "width": width,
        "height": height,
        "backend": backend,
        "failure": None if plan["failure"] is None else dict(
            zip(("reason", "t_fail"), plan["failure"], strict=True)),
        "held_from": plan["held_from"],
        "video_seconds": plan["end"],
    }


#: ``-vsync`` values and their ``-fps_mode`` names (ffmpeg's documentation of -fps_mode)
_FPS_MODES = {"0": "passthrough", "1": "cfr", "2": "vfr", "-1": "auto"}


def setup_mediapy():
    """mediapy, pointed at the ffmpeg of ``imageio-ffmpeg`` (a dependency of this package, so
    no system ffmpeg is needed); returns the ``mediapy`` module.

    With an ffmpeg of version 7 or later (every imageio-ffmpeg >= 0.6), mediapy's ``-vsync``
    (removed in ffmpeg 9) is passed as ``-fps_mode``, its name since ffmpeg 5.1, so that
    ``mediapy.read_video`` works with the ffmpeg 9 of imageio-ffmpeg 0.8. Idempotent.
    """
    import re

    import imageio_ffmpeg
    import mediapy

    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    run = getattr(mediapy, "_run_ffmpeg", None)
    if run is None or getattr(run, "_biped_mj_fps_mode", False):
        return mediapy
    match = re.match(r"\D*(\d+)\.", imageio_ffmpeg.get_ffmpeg_version())
    if not match or int(match.group(1)) < 7:
        return mediapy

    def run_ffmpeg(ffmpeg_args, *args, **kwargs):
        argv = list(ffmpeg_args)
        for i, a in enumerate(argv[:-1]):
            if a == "-vsync":
                argv[i], argv[i + 1] = "-fps_mode", _FPS_MODES.get(argv[i + 1], argv[i + 1])
        return run(argv, *args, **kwargs)

    run_ffmpeg._biped_mj_fps_mode = True
    mediapy._run_ffmpeg = run_ffmpeg
    return mediapy


def _write_mp4(out: Path, frames: Iterator[np.ndarray], fps: float) -> None:
    mediapy = setup_mediapy()
    with atomic_path(out, suffix=".mp4") as tmp:
        mediapy.write_video(tmp, frames, fps=fps, codec="h264")
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 -> the usual permissions of a new file


# ------------------------------------------------------------------------- GL fallback


def _render_in_child(traj: dict, out: Path, opts: dict, terrain: Terrain, err: Exception,
                     t_start: float) -> dict[str, Any]:  # fmt: skip
    """Render in a child process with another headless GL backend (this one is fixed)."""
    current = gl_backend()
    tried = []
    with tempfile.TemporaryDirectory(prefix="biped_mj_video_") as tmpdir:
        npz = Path(tmpdir) / "traj.npz"
        np.savez(npz, t=np.asarray(traj["t"]), q=np.asarray(traj["q"]))
        job = {**opts, "roughness": terrain.roughness, "terrain_seed": terrain.seed,
               "meta": _meta(traj), "npz": str(npz), "out": str(out)}  # fmt: skip
        (Path(tmpdir) / "job.json").write_text(json.dumps(job))
        for backend in [b for b in FALLBACK_BACKENDS if b != current]:
            env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend,
                   _CHILD_ENV: "1"}  # fmt: skip
            proc = subprocess.run(
                [sys.executable, "-m", "biped_mj.viz.video", str(Path(tmpdir) / "job.json")],
                env=env, capture_output=True, text=True,
            )  # fmt: skip
            if proc.returncode == 0:
                info = json.loads(proc.stdout.strip().splitlines()[-1])
                info["backend"] = f"{backend} (child process; {current or 'none'} failed: {err})"
                info["seconds"] = time.perf_counter() - t_start
                print(f"video: rendering with MUJOCO_GL={current!r} failed ({err}); "
                      f"rendered in a child process with MUJOCO_GL={backend}",
                      file=sys.stderr)  # fmt: skip
                return info
            last = (proc.stderr.strip().splitlines() or ["?"])[-1]
            tried.append(f"{backend}: {last}")
    raise RuntimeError(
        f"cannot create an OpenGL context to render the video (MUJOCO_GL={current!r}: "
        f"{type(err).__name__}: {err}"
        + (f"; tried in a child process: {'; '.join(tried)}" if tried else "")
        + f"). {_INSTALL_HINT}"
    ) from err


def _child_main(job_path: str) -> int:
    job = json.loads(Path(job_path).read_text())
    with np.load(job.pop("npz")) as z:
        traj = {"t": z["t"], "q": z["q"], "meta": job.pop("meta")}
    out = job.pop("out")
    terrain = Terrain(job.pop("roughness"), job.pop("terrain_seed"))
    info = render_traj(traj, out, terrain=terrain, **job)
    print(json.dumps(info))
    return 0


# ------------------------------------------------------------------------- frames


def frame_every(fps: float, dt: float = DT) -> int:
    """Physics steps between recorded samples for a video at ``fps``.

    One sample per frame when a frame is a whole number of steps (e.g. 25 fps at 0.1 ms),
    else a quarter of a frame (30 fps at 0.1 ms: 83 steps = 8.3 ms), so the nearest sample
    is within 4.2 ms of every frame time.
    """
    steps = 1.0 / (fps * dt)
    if abs(steps - round(steps)) < 1e-6 * steps:
        return max(1, int(round(steps)))
    return max(1, int(steps // 4))


if __name__ == "__main__":  # the GL fallback's child: python -m biped_mj.viz.video JOB.json
    sys.exit(_child_main(sys.argv[1]))
