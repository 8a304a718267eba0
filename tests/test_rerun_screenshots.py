"""benchmarks/rerun_screenshots.py: its emptiness check, and (slow, where Chromium, Xvfb,
ImageMagick and xdotool are installed) a real web viewer showing a recording."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from biped_mj.cli import main

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "rerun_screenshots.py"


def load_script():
    spec = importlib.util.spec_from_file_location("rerun_screenshots", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_empty_view_is_refused():
    shots = load_script()
    h, w = 1000, 1600
    img = np.full((h, w, 3), 20, dtype=np.uint8)  # the viewer's dark background
    assert not shots.drawn(shots.verdict(img))
    right, left = shots.LEG_RGB
    img[150:300, 300:310] = right  # a leg of each colour in the follow view ...
    img[150:300, 400:410] = left
    assert not shots.drawn(shots.verdict(img))  # ... but no plotted series
    img[200:600, 900:902] = right
    img[200:600, 1000:1002] = left
    assert shots.drawn(shots.verdict(img))
    img[150:300, 400:410] = 20  # one leg missing from the follow view
    assert not shots.drawn(shots.verdict(img))


@pytest.mark.slow
@pytest.mark.skipif(bool(load_script().missing_tools()), reason="needs chromium, Xvfb, "
                    "ImageMagick and xdotool")  # fmt: skip
def test_web_viewer_shows_the_walk(tmp_path):
    traj, rrd = tmp_path / "walk.npz", tmp_path / "walk.rrd"
    assert main(["rollout", "--u0", "4.5", "--seconds", "1", "-o", str(traj)]) == 0
    assert main(["rerun", str(traj), "-o", str(rrd)]) == 0
    shots = load_script()
    assert shots.main([str(rrd), "--times", "0", "0.6", "--out", str(tmp_path / "shot")]) == 0
    assert (tmp_path / "shot_t0.png").is_file() and (tmp_path / "shot_t0.6.png").is_file()
