"""MP4 rendering of a rollout: frame count, size, motion, atomic write, slope view, bad input."""

from __future__ import annotations

import argparse
import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import subprocess  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from biped_mj.cli import viz as viz_cli  # noqa: E402
from biped_mj.experiments.rollout import (
    RolloutSpec,  # noqa: E402
    record_video,  # noqa: E402
)
from biped_mj.physics.config import RunConfig  # noqa: E402
from biped_mj.viz import video  # noqa: E402

W, H, FPS, SECONDS = 160, 120, 30, 0.3
mediapy = video.setup_mediapy()  # the project's video library reads the videos back
README = Path(__file__).resolve().parents[1] / "README.md"


def read_frames(path):
    """The frames of an MP4, (n, height, width, 3) uint8, with mediapy's ``metadata``."""
    return mediapy.read_video(path)


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    out = tmp_path_factory.mktemp("video") / "walk.mp4"
    spec = RolloutSpec(config=RunConfig(u0=6.0, ramp_deg=3.0, roughness=0.01), seconds=SECONDS)
    info = record_video(spec, out, fps=FPS, width=W, height=H)
    return out, info


def test_file_frames_and_size(rendered):
    out, info = rendered
    assert out.is_file() and out.stat().st_size > 0
    n = int(math.floor(SECONDS * FPS + 1e-6))  # frames at k / fps in [0, seconds)
    assert info["frames"] == n == 9
    frames = read_frames(out)
    assert frames.shape == (n, H, W, 3) and frames.dtype == np.uint8
    assert frames.metadata.num_images == n and frames.metadata.shape == (H, W)
    assert frames.metadata.fps == pytest.approx(FPS)
    assert info["path"] == str(out) and info["width"] == W and info["height"] == H
    # samples cover the frame rate: 30 fps at dt 0.1 ms records every 83 steps (8.3 ms)
    assert info["every"] == 83
    assert info["render_seconds"] > 0 and info["simulate_seconds"] > 0
    assert info["traj"]["q"].shape[1] == 6


def test_robot_visible_and_moving(rendered):
    out, _ = rendered
    frames = read_frames(out)
    first, last = frames[0].astype(int), frames[-1].astype(int)
    assert not np.array_equal(first, last)
    assert np.abs(first - last).mean() > 1.0  # the legs swing (the view tracks the hip)
    for f in (first, last):  # the orange right leg is drawn
        orange = (f[..., 0] > 140) & (f[..., 1] < 120) & (f[..., 2] < 90)
        assert orange.sum() > 20


def test_no_temp_file_left(rendered):
    out, _ = rendered
    assert sorted(p.name for p in out.parent.iterdir()) == [out.name]


def test_bad_output_and_size(rendered, tmp_path):
    _, info = rendered
    traj = info["traj"]
    with pytest.raises(ValueError, match=r"\.mp4"):
        video.render_traj(traj, tmp_path / "walk.avi")
    with pytest.raises(ValueError, match=r"\.mp4"):
        record_video(RolloutSpec(seconds=0.1), tmp_path / "walk.gif")  # before simulating
    with pytest.raises(ValueError, match="even"):
        video.render_traj(traj, tmp_path / "w.mp4", width=161, height=120)
    with pytest.raises(ValueError, match="fps"):
        video.render_traj(traj, tmp_path / "w.mp4", fps=0)
    assert list(tmp_path.iterdir()) == []


def test_frame_indices_nearest():
    t = np.arange(0, 0.3, 0.0083)  # 37 samples, like a 0.3 s rollout with every = 83
    idx = video.frame_indices(t, 30, 0.3)
    assert idx.size == 9
    ft = np.arange(9) / 30
    assert np.all(np.abs(t[idx] - ft) <= 0.0083 / 2 + 1e-12)
    assert video.frame_every(30) == 83 and video.frame_every(25) == 400


@pytest.mark.parametrize("ramp", [-10.0, 0.0, 10.0])
def test_camera_rotated_by_ramp(ramp):
    """World up (slope-frame (sin r, 0, cos r)) is the image's up; the slope rises for r > 0."""
    pos, quat = video._camera_pose(np.array([1.0, 0.0, 0.6]), ramp, 2.0, 0.0)
    mat = np.empty(9)
    import mujoco

    mujoco.mju_quat2Mat(mat, quat)
    right, up, back = mat.reshape(3, 3).T
    r = math.radians(ramp)
    np.testing.assert_allclose(up, [math.sin(r), 0.0, math.cos(r)], atol=1e-12)
    np.testing.assert_allclose(back, [0.0, -1.0, 0.0], atol=1e-12)  # looking along +y
    # the slope direction +x appears at angle r above the image's horizontal
    assert math.degrees(math.atan2(up[0], right[0])) == pytest.approx(ramp)
    np.testing.assert_allclose(pos, [1.0, -2.0, 0.6], atol=1e-12)


def test_cli_args_and_main(tmp_path, capsys):
    p = argparse.ArgumentParser()
    viz_cli._video_args(p)
    out = tmp_path / "cli.mp4"
    args = p.parse_args(["--u0", "6", "--ramp", "2", "--roughness", "0.005", "--seconds", "0.1",
                         "--fps", "20", "--width", "64", "--height", "48", "-o", str(out),
                         "--set", "l2=0.58"])  # fmt: skip
    assert viz_cli.cmd_video(args) == 0
    assert "wrote" in capsys.readouterr().out
    assert len(read_frames(out)) == 2
    bad = p.parse_args(["-o", str(tmp_path / "x.mkv")])
    with pytest.raises(ValueError, match=r"\.mp4"):
        viz_cli.cmd_video(bad)


def test_gl_fallback_child(rendered, tmp_path, monkeypatch):
    """No GL context in this process: the frames are rendered in a child process."""
    _, info = rendered
    traj = {k: info["traj"][k] for k in ("t", "q", "meta")}

    def no_gl(*a, **k):
        raise RuntimeError("EGL unavailable (test)")

    monkeypatch.setattr(video, "_new_renderer", no_gl)
    monkeypatch.setattr(video, "gl_backend", lambda: "glfw")  # so the child tries egl
    monkeypatch.setattr(video, "FALLBACK_BACKENDS", ("egl",))
    out = tmp_path / "child.mp4"
    res = video.render_traj(traj, out, fps=10, width=64, height=48)
    assert res["backend"].startswith("egl (child process")
    assert len(read_frames(out)) == 3
    monkeypatch.setattr(video, "FALLBACK_BACKENDS", ())
    with pytest.raises(RuntimeError, match="MUJOCO_GL=osmesa"):
        video.render_traj(traj, tmp_path / "none.mp4", fps=10, width=64, height=48)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["child.mp4"]


def test_readme_line_lets_mediapy_read_our_video_in_a_fresh_process(rendered):
    """The one line the README gives a user's script: mediapy then reads the video, in a
    process that never ran biped-mj's writer (mediapy alone finds no ffmpeg on a bare
    machine, and mediapy 1.2.7's reader fails with the ffmpeg 9 of imageio-ffmpeg 0.8)."""
    out, _ = rendered
    line = next(ln.strip() for ln in README.read_text().splitlines()
                if "setup_mediapy" in ln and ln.strip().startswith("from "))  # fmt: skip
    code = (f"{line}\nv = mediapy.read_video({str(out)!r})\n"
            "print(v.shape, v.metadata.fps)")  # fmt: skip
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["(9,", str(H) + ",", str(W) + ",", "3)", "30.0"]


def test_screen_size_option(tmp_path, capsys):
    """--size 1280x720 renders the larger frames; a size that is not one is refused."""
    from biped_mj.cli import main

    out = tmp_path / "hd.mp4"
    assert main(["video", "--seconds", "0.1", "--fps", "10", "--size", "1280x720",
                 "-o", str(out)]) == 0  # fmt: skip
    assert read_frames(out).shape == (1, 720, 1280, 3)
    assert "1280x720" in capsys.readouterr().out
    for bad, why in (("1281x720", "even"), ("big", "WIDTHxHEIGHT"), ("8x8", "[16, 4096]")):
        with pytest.raises(SystemExit) as e:
            main(["video", "--size", bad, "-o", str(tmp_path / "x.mp4")])
        assert e.value.code == 2
        err = capsys.readouterr().err
        assert "--size" in err and why in err and err.count("\n") == 1
    assert main(["video", "--height", "51", "-o", str(tmp_path / "x.mp4")]) == 2
    assert "--height" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hd.mp4"]


# ----------------------------------------------------------------------------- a failing run

FAIL_CFG = RunConfig(u0=6.0, ramp_deg=3.0, roughness=0.01)  # falls: low_hip at 1.58 s


def _red_text(frame: np.ndarray) -> int:
    """Pixels of the banner's red type in the frame's top rows."""
    top = frame[: frame.shape[0] // 4].astype(int)
    return int(((top[..., 0] > 200) & (top[..., 1] < 140) & (top[..., 2] < 130)).sum())


@pytest.fixture(scope="module")
def failing(tmp_path_factory):
    out = tmp_path_factory.mktemp("failing") / "fall.mp4"
    spec = RolloutSpec(config=FAIL_CFG, seconds=4.0)
    info = record_video(spec, out, fps=FPS, width=W, height=H)
    return out, info


def test_failing_run_is_marked_and_ends_soon_after(failing):
    """The reason and time drawn from the failure on; the video ends 1 s after it."""
    out, info = failing
    reason, t_fail = info["success"]["reason"], info["success"]["t_fail"]
    assert reason == "low_hip" and 1.0 < t_fail < 2.5
    assert info["failure"] == {"reason": reason, "t_fail": t_fail}
    n = int(math.floor((t_fail + video.AFTER_FAILURE) * FPS + 1e-6))
    frames = read_frames(out)
    assert len(frames) == info["frames"] == n < 4.0 * FPS  # not the whole 4 s recording
    assert info["video_seconds"] == pytest.approx(n / FPS)
    first = int(math.ceil(t_fail * FPS - 1e-9))  # the first frame at or after the failure
    assert all(_red_text(f) == 0 for f in frames[:first])
    assert all(_red_text(f) > 30 for f in frames[first:])


def test_failing_run_holds_the_picture_once_the_robot_is_down(failing):
    """Never an empty floor: from the time the hip is down, the last frame with the robot in
    view is held (only the clock changes); the robot is in the video's last frame."""
    out, info = failing
    held = info["held_from"]
    assert held is not None and info["success"]["t_fail"] < held < info["video_seconds"]
    frames = read_frames(out).astype(int)
    k = int(round(held * FPS))
    below = slice(H // 4, H)  # under the banner and the clock
    assert np.abs(frames[-1][below] - frames[k][below]).mean() < 1.0  # held (codec noise)
    assert np.abs(frames[k - 1][below] - frames[k - 8][below]).mean() > 1.0  # moving before
    last = frames[-1][below]
    robot = ((last[..., 0] > 140) & (last[..., 1] < 120) & (last[..., 2] < 90)) | (
        (last[..., 2] > 180) & (last[..., 0] < 100))  # the orange and the blue leg
    assert robot.sum() > 20


def test_frame_plan_of_a_recorded_fall():
    """frame_plan on a made-up recording: the hip falls below FLOOR_HIP after the failure."""
    t = np.arange(0, 5.0, 0.01)
    q = np.zeros((t.size, 6))
    q[:, 1] = np.interp(t, [0, 1.0, 2.0, 5.0], [1.0, 1.0, 0.0, -0.5])  # down by 2 s
    traj = {"t": t, "q": q, "meta": {"seconds": 5.0, "success": {
        "success": False, "reason": "low_hip", "t_fail": 1.4}}}  # fmt: skip
    plan = video.frame_plan(traj, 10, 5.0)
    assert plan["failure"] == ("low_hip", 1.4) and plan["end"] == pytest.approx(2.4)
    assert plan["idx"].size == 24
    down = (1.0 - video.FLOOR_HIP) / 1.0 + 1.0  # the hip reaches FLOOR_HIP here (s)
    k = int(np.ceil(down * 10 - 1e-9))
    assert plan["held_from"] == pytest.approx(k / 10)
    assert np.all(plan["idx"][k:] == plan["idx"][k - 1]) and t[plan["idx"][k - 1]] < down
    assert video.frame_plan(traj, 10, 5.0, after_failure=None)["end"] == pytest.approx(5.0)
    walk = {**traj, "meta": {"seconds": 5.0, "success": {"success": True, "reason": "ok"}}}
    assert video.frame_plan(walk, 10, 5.0)["end"] == pytest.approx(5.0)  # held, not cut
    q[:, 1] = 1.0
    assert video.frame_plan({**walk, "q": q}, 10, 5.0)["held_from"] is None


def test_video_renders_a_saved_rollout(tmp_path, capsys):
    """`video traj.npz -o walk.mp4`: the saved rollout as it was simulated, marked the same;
    a rollout option beside the file is refused."""
    from biped_mj.cli import main

    npz, mp4 = tmp_path / "fall.npz", tmp_path / "fall.mp4"
    assert main(["rollout", "--u0", "6", "--ramp", "3", "--roughness", "0.01", "--seconds",
                 "2.5", "--every", "83", "-o", str(npz)]) == 0  # fmt: skip
    capsys.readouterr()
    assert main(["video", str(npz), "--size", f"{W}x{H}", "-o", str(mp4)]) == 0
    text = capsys.readouterr().out
    assert "fails (low_hip at 1.58 s); the video ends at 2.5" in text and f"wrote {mp4}" in text
    frames = read_frames(mp4)
    assert len(frames) == int(math.floor(2.5 * FPS + 1e-6))  # min(the recording, fail + 1 s)
    assert _red_text(frames[-1]) > 30 and _red_text(frames[0]) == 0
    for extra in (["--u0", "5"], ["--controller", "zero"], ["--seconds", "1"]):
        assert main(["video", str(npz), *extra, "-o", str(tmp_path / "x.mp4")]) == 2
        err = capsys.readouterr().err
        assert extra[0] in err and "saved rollout" in err and err.count("\n") == 1
    assert main(["video", str(tmp_path / "none.npz"), "-o", str(tmp_path / "x.mp4")]) == 2
    assert not (tmp_path / "x.mp4").exists()
