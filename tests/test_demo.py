"""`biped-mj demo` (what `make demo` runs), shortened: metrics printed, MP4 and .rrd written."""

from __future__ import annotations

from biped_mj.cli import main
from biped_mj.viz.video import setup_mediapy

mediapy = setup_mediapy()


def test_demo_writes_video_and_recording(tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["demo", "--seconds", "0.4", "--out", str(out), "--width", "160", "--height", "120"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "verdict:" in text and "mean forward speed" in text and "walk.rrd" in text
    video = mediapy.read_video(out / "walk.mp4")
    assert video.shape == (12, 120, 160, 3)  # 0.4 s at 30 fps
    assert (out / "walk.rrd").stat().st_size > 0
