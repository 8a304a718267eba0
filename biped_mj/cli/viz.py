"""``biped-mj video`` and ``biped-mj rerun`` (registered into :mod:`biped_mj.cli`)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from biped_mj.cli import COMMANDS, UsageError


def _video_args(p: argparse.ArgumentParser) -> None:
    from biped_mj.viz.video import add_video_args

    add_video_args(p)


def cmd_video(args) -> int:
    """Render a rollout to an MP4 (side view tracking the hip, slope and terrain shown)."""
    from biped_mj.viz.video import video_main

    return video_main(args)


def _rerun_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("traj", help="a traj.npz written by `biped-mj rollout`")
    p.add_argument("-o", "--out", default=None, help="write a .rrd file")
    p.add_argument("--spawn", action="store_true", help="open a live Rerun viewer")
    p.add_argument("--slope-frame", action="store_true",
                   help="draw in the robot's slope frame instead of the world")  # fmt: skip


def cmd_rerun(args) -> int:
    """Log a saved rollout to Rerun: a .rrd file and/or a live viewer."""
    from biped_mj.viz.rerun_log import load_traj, save_rrd, spawn

    if not args.out and not args.spawn:
        raise UsageError("give -o FILE.rrd and/or --spawn")
    if args.out and Path(args.out).suffix != ".rrd":
        raise UsageError(f"-o must end in .rrd, got {args.out!r}")
    traj = load_traj(args.traj)
    if args.out:
        t0 = time.time()
        save_rrd(traj, args.out, world_frame=not args.slope_frame)
        print(f"wrote {args.out} ({len(traj['t'])} frames, {time.time() - t0:.2f} s); "
              f"open it with: rerun {args.out}")  # fmt: skip
    if args.spawn:
        spawn(traj, world_frame=not args.slope_frame)
    return 0


COMMANDS["video"] = (_video_args, cmd_video)
COMMANDS["rerun"] = (_rerun_args, cmd_rerun)
