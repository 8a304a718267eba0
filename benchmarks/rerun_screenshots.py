"""Check that a real Rerun web viewer shows a recording as intended: screenshots at two times.

Serves a ``.rrd`` with ``rerun --serve-web`` (the venv's), opens the web viewer in Chromium
(software WebGPU/WebGL: ``--use-angle=swiftshader --enable-unsafe-swiftshader``) on an Xvfb
display of the given size, and takes a screenshot of the whole screen (ImageMagick ``import``)
once the viewer has drawn: at the start (the recording opens paused there), then at each later
requested time (a click on the time panel's strip with xdotool: the web viewer cannot be told
a time from outside, so later times are approximate, to a few hundredths of the recording's
length; the time panel in the screenshot shows the real one). Fails (exit status 1) if the 2D
follow view (top left of the :func:`biped_mj.viz.rerun_log.blueprint` layout) shows no leg,
i.e. no pixel of the right (red) or the left (blue) leg colour, or if the plots (right half)
show no series.

Needs (Debian): ``apt-get install -y chromium xvfb imagemagick xdotool``. Slow: the software
renderer takes 20-60 s to draw a 10 s walk on two cores.

    biped-mj rollout --u0 4.5 --seconds 10 -o out/walk.npz
    biped-mj rerun out/walk.npz -o out/walk.rrd
    python benchmarks/rerun_screenshots.py out/walk.rrd --times 0 4 --out docs/figures/rerun
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from PIL import Image

TOOLS = ("chromium", "Xvfb", "import", "xdotool")
#: the legs' colours in the 2D view (biped_mj.viz.rerun_log.RIGHT, LEFT), RGB
LEG_RGB = ((214, 39, 40), (31, 119, 180))
#: the collapsed time panel's strip, as fractions of the screen width (Rerun 0.41's layout)
STRIP = (0.184, 0.870)


def missing_tools() -> list[str]:
    """The programs this check needs that are not on PATH."""
    return [t for t in TOOLS if shutil.which(t) is None]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _free_display() -> int:
    for n in range(60, 200):
        if not Path(f"/tmp/.X{n}-lock").exists() and not Path(f"/tmp/.X11-unix/X{n}").exists():
            return n
    raise RuntimeError("no free X display number")


@contextlib.contextmanager
def _process(cmd: list[str], env: dict[str, str] | None = None,
             log: Path | None = None) -> Iterator[subprocess.Popen]:  # fmt: skip
    """Run ``cmd`` in its own process group for the block; end that group afterwards."""
    out = open(log, "wb") if log else subprocess.DEVNULL  # noqa: SIM115
    p = subprocess.Popen(cmd, env=env, stdout=out, stderr=subprocess.STDOUT,
                         start_new_session=True)  # fmt: skip
    try:
        yield p
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p.pid, signal.SIGTERM)
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
        if log:
            out.close()


def colour_pixels(img: np.ndarray, rgb: tuple[int, int, int], tol: int = 30) -> int:
    """How many pixels of ``img`` (H, W, 3) are within ``tol`` of ``rgb`` in every channel."""
    return int(np.all(np.abs(img.astype(int) - np.array(rgb)) <= tol, axis=-1).sum())


def regions(img: np.ndarray) -> dict[str, np.ndarray]:
    """The parts of a screenshot of the default layout: the 2D follow view (left half, top
    third below the top bar) and the plots (right half)."""
    h, w = img.shape[:2]
    return {"follow": img[int(0.05 * h) : int(0.35 * h), : w // 2],
            "plots": img[int(0.08 * h) : int(0.85 * h), w // 2 :]}  # fmt: skip


def verdict(img: np.ndarray) -> dict[str, int]:
    """Leg-coloured pixels in the follow view and series-coloured pixels in the plots."""
    r = regions(img)
    sides = zip(("right", "left"), LEG_RGB, strict=True)
    return {f"{name}_{side}": colour_pixels(part, rgb)
            for side, rgb in sides for name, part in r.items()}  # fmt: skip


def drawn(v: dict[str, int], minimum: int = 150) -> bool:
    return all(v[k] >= minimum for k in ("follow_right", "follow_left", "plots_right",
                                          "plots_left"))  # fmt: skip


def _grab(path: Path, env: dict[str, str]) -> dict[str, int]:
    subprocess.run(["import", "-window", "root", str(path)], env=env, check=True, timeout=60)
    return verdict(np.asarray(Image.open(path).convert("RGB")))


def _wait_drawn(path: Path, env: dict[str, str], timeout: float,
                settle: float) -> dict[str, int]:  # fmt: skip
    """Screenshots every 5 s until the layout is drawn (or ``timeout`` s), then one more."""
    t0 = time.monotonic()
    while True:
        time.sleep(5.0)
        v = _grab(path, env)
        if drawn(v) or time.monotonic() - t0 > timeout:
            break
    time.sleep(settle)  # let the last chunks arrive
    return _grab(path, env)


def _seek(env: dict[str, str], t: float, end: float, size: tuple[int, int]) -> None:
    """Move the time cursor to about ``t`` (s) by clicking the collapsed time panel's strip
    (bottom, spanning the recording's [0, ``end``]) with xdotool: Rerun's web viewer has no
    URL or API to set it from outside (the ``#when=`` fragment is for server datasets,
    ViewerClient talks to native viewers only)."""
    w, h = size
    x0, x1 = STRIP[0] * w, STRIP[1] * w
    x = int(round(x0 + (x1 - x0) * min(max(t / end, 0.0), 1.0)))
    subprocess.run(["xdotool", "mousemove", str(x), str(h - 15), "click", "1"], env=env,
                   check=True, timeout=30)  # fmt: skip


def _end_time(rrd: Path, timeline: str) -> float:
    """The last time (s) on ``timeline`` in the recording."""
    import pyarrow as pa
    import rerun as rr

    end = 0
    for c in rr.chunk.RrdReader(rrd).stream():
        if not c.is_static and timeline in c.timeline_names:
            col = c.to_record_batch().column(timeline).cast(pa.int64())  # ns
            end = max(end, max(col.to_pylist()))
    return end * 1e-9


def screenshots(rrd: Path, times: list[float], out: Path, size: tuple[int, int] = (1600, 1000),
                timeout: float = 180.0, settle: float = 5.0,
                timeline: str = "sim_time") -> list[tuple[Path, dict[str, int]]]:  # fmt: skip
    """Serve ``rrd``, open it at each time and save ``<out>_t<time>.png``; return the paths and
    their :func:`verdict`. Raises RuntimeError if the viewer draws nothing within ``timeout``."""
    rerun = str(Path(sys.executable).with_name("rerun"))
    web, grpc, disp = _free_port(), _free_port(), _free_display()
    w, h = size
    out.parent.mkdir(parents=True, exist_ok=True)
    results = []
    with tempfile.TemporaryDirectory(prefix="rerun-shots-") as tmp:
        env = {**os.environ, "DISPLAY": f":{disp}"}
        serve = [rerun, "--serve-web", str(rrd), "--web-viewer-port", str(web), "--port",
                 str(grpc)]  # fmt: skip
        xvfb = ["Xvfb", f":{disp}", "-screen", "0", f"{w}x{h}x24", "-nolisten", "tcp"]
        with _process(serve, log=Path(tmp) / "rerun.log"), _process(xvfb):
            time.sleep(3.0)
            url = (f"http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2Flocalhost%3A{grpc}"
                   "%2Fproxy")  # fmt: skip
            chrome = ["chromium", "--no-sandbox", "--use-angle=swiftshader",
                      "--enable-unsafe-swiftshader", "--no-first-run",
                      "--no-default-browser-check", f"--user-data-dir={tmp}/profile",
                      "--window-position=0,0", f"--window-size={w},{h}", "--kiosk",
                      url]  # fmt: skip
            with _process(chrome, env=env, log=Path(tmp) / "chromium.log"):
                end = _end_time(rrd, timeline)
                for i, t in enumerate(times):  # the recording opens paused at its start
                    path = out.with_name(f"{out.name}_t{t:g}.png")
                    if i == 0:  # the first drawing: the viewer has loaded
                        v = _wait_drawn(path, env, timeout, settle)
                    if t:
                        _seek(env, t, end, size)
                        v = _wait_drawn(path, env, 30.0, settle)
                    results.append((path, v))
    return results


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("rrd", type=Path)
    ap.add_argument("--times", type=float, nargs="+", default=[0.0, 4.0], help="seconds")
    ap.add_argument("--out", type=Path, default=Path("rerun_screenshot"),
                    help="path prefix of the PNGs (<out>_t<time>.png)")
    ap.add_argument("--size", default="1600x1000", help="screen size WxH (pixels)")
    ap.add_argument("--timeout", type=float, default=180.0, help="s to wait for a drawing")
    args = ap.parse_args(argv)
    if not args.rrd.is_file():
        print(f"no recording at {args.rrd}", file=sys.stderr)
        return 2
    if missing := missing_tools():
        print(f"missing: {', '.join(missing)} (apt-get install -y chromium xvfb imagemagick "
              "xdotool)", file=sys.stderr)  # fmt: skip
        return 2
    w, h = (int(v) for v in args.size.lower().split("x"))
    results = screenshots(args.rrd, args.times, args.out, (w, h), args.timeout)
    ok = True
    for path, v in results:
        good = drawn(v)
        ok &= good
        print(f"{path}: {'ok' if good else 'EMPTY'} (leg pixels in the follow view: right "
              f"{v['follow_right']}, left {v['follow_left']}; series pixels in the plots: "
              f"right {v['plots_right']}, left {v['plots_left']})")  # fmt: skip
    if len(results) >= 2:
        a, b = (regions(np.asarray(Image.open(p).convert("RGB")))["follow"] for p, _ in results[:2])
        moved = float(np.mean(np.abs(a.astype(int) - b.astype(int)) > 30))
        print(f"follow view differs between the first two times in {100 * moved:.1f}% of pixels")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
