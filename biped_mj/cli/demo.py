"""``biped-mj demo`` (what ``make demo`` runs): the CPG walks on the default task.

Runs Taga's CPG on the level (u0 = 4.5) for 10 s in MuJoCo, prints the walking metrics (the
success test's verdict and metrics, distance, steps and cadence), and writes ``walk.mp4``
(side view tracking the hip) and ``walk.rrd`` (Rerun recording) into ``--out``.
"""

from __future__ import annotations

import argparse
import time

from biped_mj.cli.common import (
    add_config_args,
    add_model_args,
    add_out_arg,
    add_physics_args,
    add_seconds_arg,
    add_video_size_args,
    build_model_params,
    physics_from_args,
    positive_float,
    rerun_command,
    run_config,
    video_size_from_args,
)
from biped_mj.cli.registry import register
from biped_mj.experiments.demo import walking_metrics
from biped_mj.experiments.rollout import RolloutSpec, record_video
from biped_mj.files import check_writable, check_writable_dir
from biped_mj.viz.rerun_log import save_rrd


def _args(p: argparse.ArgumentParser) -> None:
    add_config_args(p)
    add_seconds_arg(p, help="simulated time (s)")
    add_out_arg(p, "output directory", default="out")
    p.add_argument("--fps", type=positive_float, default=30.0)
    add_video_size_args(p)
    add_physics_args(p)
    add_model_args(p)


@register("demo", _args)
def cmd_demo(args) -> int:
    """The main job: the CPG walking on the default task, with metrics, MP4 and Rerun log."""
    out = check_writable_dir(args.out, "--out")  # before any simulation
    for name in ("walk.mp4", "walk.rrd"):
        check_writable(out / name, "--out")
    width, height = video_size_from_args(args)
    body, opts, cpg = build_model_params(args.set, args.option, args.cpg_preset)
    cfg = run_config(args)
    spec = RolloutSpec(engine="mujoco", controller="cpg", config=cfg, seconds=args.seconds,
                       physics=physics_from_args(args),
                       body=body, options=opts, cpg=cpg.with_overrides({"u0": cfg.u0}))  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    print(f"simulating {args.seconds:g} s of the CPG-driven biped (u0 = {cfg.u0:g}, ramp "
          f"{cfg.ramp_deg:g} deg, roughness {cfg.roughness:g} m) at 10 kHz...", flush=True)
    info = record_video(spec, out / "walk.mp4", fps=args.fps, width=width, height=height)
    traj = info["traj"]
    s = info["success"]
    m = walking_metrics(traj)
    verdict = "WALKS" if s["success"] else f"FAILS ({s['reason']} at t = {s['t_fail']:.2f} s)"
    print(f"verdict: {verdict}")
    print(f"  mean forward speed   {s['mean_speed']:.3f} m/s   (criterion >= 0.6)")
    print(f"  min hip height       {s['min_height']:.3f} m     (criterion >= 0.6)")
    print(f"  highest jump         {s['max_jump']:.3f} m     (criterion <= 0.2)")
    print(f"  distance             {m['distance_m']:.2f} m")
    print(f"  touchdowns R / L     {m['touchdowns_right']} / {m['touchdowns_left']}, cadence "
          f"{m['cadence_steps_per_s']:.2f} steps/s, step length {m['mean_step_length_m']:.3f} m")
    print(f"  simulated in {info['simulate_seconds']:.1f} s, rendered {info['frames']} frames in "
          f"{info['render_seconds']:.1f} s")
    t0 = time.time()
    save_rrd(traj, out / "walk.rrd")
    print(f"wrote {out / 'walk.mp4'}  (play it: any video player, e.g. `mpv {out / 'walk.mp4'}`)")
    print(f"wrote {out / 'walk.rrd'}  (open it: `{rerun_command(out / 'walk.rrd')}`; "
          f"logged in {time.time() - t0:.2f} s)")
    return 0
