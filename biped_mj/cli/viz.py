"""``biped-mj video`` and ``biped-mj rerun`` (registered into :mod:`biped_mj.cli`)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from biped_mj.cli.common import (
    add_config_args,
    add_controller_args,
    add_model_args,
    add_out_arg,
    add_physics_args,
    add_seconds_arg,
    add_video_size_args,
    build_model_params,
    controller_fields,
    physics_from_args,
    pipeline_line,
    positive_float,
    rerun_command,
    run_config,
    video_size_from_args,
)
from biped_mj.cli.registry import register
from biped_mj.errors import UsageError
from biped_mj.experiments.rollout import RolloutSpec, record_video
from biped_mj.files import check_writable


def _video_args(p: argparse.ArgumentParser) -> None:
    add_controller_args(p)
    add_config_args(p)
    add_seconds_arg(p, default=3.0, help="simulated (= video) time (s)")
    p.add_argument("--fps", type=positive_float, default=30.0)
    add_video_size_args(p)
    add_out_arg(p, "output .mp4", default="biped.mp4")
    add_physics_args(p)
    add_model_args(p)


def cmd_video(args) -> int:
    """Simulate a rollout and render it to an MP4 (side view tracking the hip, slope shown)."""
    if Path(args.out).suffix.lower() != ".mp4":
        raise UsageError(f"--out must end in .mp4, got {args.out!r}")
    check_writable(args.out, "--out")  # before any simulation
    width, height = video_size_from_args(args)
    body, opts, cpg = build_model_params(args.set, args.option, args.cpg_preset)
    cfg = run_config(args)
    spec = RolloutSpec(config=cfg, seconds=args.seconds, body=body, options=opts,
                       physics=physics_from_args(args),
                       cpg=cpg.with_overrides({"u0": cfg.u0}),
                       **controller_fields(args))  # fmt: skip
    line = pipeline_line(spec)  # loads the networks (and checks them) before simulating
    if line:
        print(line, flush=True)
    info = record_video(spec, args.out, fps=args.fps, width=width, height=height)
    r = info["success"]
    print(f"{'walks' if r['success'] else 'fails (' + str(r['reason']) + ')'}; "
          f"simulated {spec.seconds:g} s in {info['simulate_seconds']:.1f} s, rendered "
          f"{info['frames']} frames {info['width']}x{info['height']} in "
          f"{info['render_seconds']:.1f} s ({info['ms_per_frame']:.0f} ms/frame, "
          f"{info['backend']}), total {info['seconds']:.1f} s; wrote {info['path']}")  # fmt: skip
    return 0


def _rerun_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("traj", nargs="+",
                   help="traj.npz file(s) written by `biped-mj rollout`; several go side "
                        "by side in one recording (e.g. the CPG and nn+pid)")  # fmt: skip
    add_out_arg(p, "write a .rrd file")
    p.add_argument("--spawn", action="store_true", help="open a live Rerun viewer")
    p.add_argument("--label", action="append", default=None,
                   help="display name of each rollout, in order (default: its controller)")
    p.add_argument("--slope-frame", action="store_true",
                   help="draw in the robot's slope frame instead of the world")  # fmt: skip
    p.add_argument("--tab", default="angles", choices=["angles", "torques", "ground", "CPG", "hip"],
                   help="the plot tab the recording opens on")


def cmd_rerun(args) -> int:
    """Log saved rollouts to Rerun (one, or several side by side): a .rrd file and/or a viewer."""
    from biped_mj.viz.rerun_log import load_traj, run_labels, save_rrd, spawn

    if not args.out and not args.spawn:
        raise UsageError("give -o FILE.rrd and/or --spawn")
    if args.out and Path(args.out).suffix != ".rrd":
        raise UsageError(f"-o must end in .rrd, got {args.out!r}")
    if args.label is not None and len(args.label) != len(args.traj):
        raise UsageError(f"{len(args.label)} --label for {len(args.traj)} trajectories")
    if args.out:
        check_writable(args.out, "-o")
    trajs = [load_traj(p) for p in args.traj]
    labels = args.label or run_labels(trajs, [Path(p).stem for p in args.traj])
    if args.out:
        t0 = time.time()
        save_rrd(trajs, args.out, world_frame=not args.slope_frame, labels=labels,
                 active_tab=args.tab)
        frames = " + ".join(str(len(t["t"])) for t in trajs)
        print(f"wrote {args.out} ({', '.join(labels)}: {frames} frames, "
              f"{time.time() - t0:.2f} s); open it with: {rerun_command(args.out)}")  # fmt: skip
    if args.spawn:
        spawn(trajs, world_frame=not args.slope_frame, labels=labels)
    return 0


register("video", _video_args)(cmd_video)
register("rerun", _rerun_args)(cmd_rerun)
