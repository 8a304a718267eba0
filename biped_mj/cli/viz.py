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
    verdict_text,
    video_size_from_args,
)
from biped_mj.cli.registry import register
from biped_mj.errors import UsageError
from biped_mj.experiments.rollout import RolloutSpec, record_video
from biped_mj.files import check_writable

#: the options of ``video`` that are not those of the rollout it simulates
_VIDEO_ONLY = {"help", "traj", "out", "fps", "size", "width", "height"}


def _video_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("traj", nargs="?", default=None,
                   help="a trajectory saved by `biped-mj rollout` (.npz) to render instead "
                        "of simulating one (then no rollout option applies)")  # fmt: skip
    add_controller_args(p)
    add_config_args(p)
    add_seconds_arg(p, default=3.0, help="simulated (= video) time (s)")
    p.add_argument("--fps", type=positive_float, default=30.0)
    add_video_size_args(p)
    add_out_arg(p, "output .mp4", default="biped.mp4")
    add_physics_args(p)
    add_model_args(p)


def _rollout_options_given(args) -> list[str]:
    """The rollout options given a value other than their default (as flags)."""
    p = argparse.ArgumentParser()
    _video_args(p)
    return [a.option_strings[-1 if a.option_strings[-1].startswith("--") else 0]
            for a in p._actions if a.dest not in _VIDEO_ONLY and a.option_strings
            and getattr(args, a.dest, a.default) != a.default]  # fmt: skip


def _video_line(info: dict, record: dict | None) -> str:
    """The verdict and, for a failing run, where the video ends and what it holds."""
    head = "walks" if record is None else verdict_text(record)
    f = info.get("failure")
    if f is not None and f["reason"] != "slow":
        head += f"; the video ends at {info['video_seconds']:.2f} s"
        if info.get("held_from") is not None:
            head += f", the robot down from {info['held_from']:.2f} s (the picture held)"
    return head


def cmd_video(args) -> int:
    """Simulate a rollout and render it to an MP4 (side view tracking the hip, slope shown),
    or render a saved one (``video traj.npz``); a failing run is marked and ends soon after."""
    if Path(args.out).suffix.lower() != ".mp4":
        raise UsageError(f"--out must end in .mp4, got {args.out!r}")
    check_writable(args.out, "--out")  # before any simulation
    width, height = video_size_from_args(args)
    if args.traj is not None:
        return _video_of_saved(args, width, height)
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
    print(f"{_video_line(info, info['success'])}; "
          f"simulated {spec.seconds:g} s in {info['simulate_seconds']:.1f} s, rendered "
          f"{info['frames']} frames {info['width']}x{info['height']} in "
          f"{info['render_seconds']:.1f} s ({info['ms_per_frame']:.0f} ms/frame, "
          f"{info['backend']}), total {info['seconds']:.1f} s; wrote {info['path']}")  # fmt: skip
    return 0


def _video_of_saved(args, width: int, height: int) -> int:
    """``video traj.npz``: render the saved rollout as it was simulated."""
    from biped_mj.physics.geometry import Q_IN_X
    from biped_mj.viz.rerun_log import load_traj
    from biped_mj.viz.video import render_traj

    given = _rollout_options_given(args)
    if given:
        raise UsageError(f"{', '.join(given)}: rollout options, but {args.traj} is a saved "
                         "rollout (rendered as it was simulated); drop them, or simulate "
                         "anew without the file")  # fmt: skip
    if Path(args.traj).suffix != ".npz":
        raise UsageError(f"{args.traj}: a saved rollout is a .npz (biped-mj rollout -o)")
    traj = load_traj(args.traj)  # checked: a trajectory, or one line naming the file
    traj["q"] = traj["x"][:, list(Q_IN_X)]  # q = [x1, x2, theta1..theta4] of the maximal x
    info = render_traj(traj, args.out, fps=args.fps, width=width, height=height)
    meta = traj.get("meta") or {}
    record = meta.get("success") if isinstance(meta.get("success"), dict) else None
    what = (f"{meta.get('controller', '?')} (u0 {meta.get('u0', '?')}, ramp "
            f"{meta.get('ramp_deg', '?')} deg)")  # fmt: skip
    print(f"{args.traj}: {what} {_video_line(info, record)}; rendered {info['frames']} frames "
          f"{info['width']}x{info['height']} in {info['render_seconds']:.1f} s "
          f"({info['ms_per_frame']:.0f} ms/frame, {info['backend']}); wrote "
          f"{info['path']}")  # fmt: skip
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
