"""``biped-mj rollout``: simulate one configuration and save the trajectory (.npz)."""

from __future__ import annotations

import argparse
from pathlib import Path

from biped_mj.cli.common import (
    add_config_args,
    add_controller_args,
    add_engine_arg,
    add_model_args,
    add_out_arg,
    add_physics_args,
    add_seconds_arg,
    build_model_params,
    controller_fields,
    physics_from_args,
    pipeline_line,
    progress_bar,
    run_config,
    verdict_text,
)
from biped_mj.cli.registry import register
from biped_mj.errors import UsageError
from biped_mj.files import check_writable


def _rollout_args(p: argparse.ArgumentParser) -> None:
    add_engine_arg(p)
    add_controller_args(p)
    add_config_args(p)
    add_seconds_arg(p, default=3.0, help="simulated time (s)")
    p.add_argument("--every", type=int, default=10, help="record every N physics steps")
    add_out_arg(p, f"trajectory .npz (default {DEFAULT_OUT}, unless --plot alone is asked "
                "for)")
    p.add_argument("--plot", default=None,
                   help="draw the gait (hip, feet, angles) to a PNG (with -o, the trajectory "
                        "too)")  # fmt: skip
    add_physics_args(p)
    add_model_args(p)


DEFAULT_OUT = "traj.npz"


def _policy_rollout(args, out: Path | None) -> int:
    """``--controller policy``: one episode of a PPO policy (biped_mj.gym.ppo) in the
    vector env, saved as a trajectory."""
    from biped_mj.gym.ppo import load_policy, policy_rollout

    if args.engine != "mujoco":
        raise UsageError("--controller policy runs on the mujoco engine")
    if not args.checkpoint:
        raise UsageError("--controller policy needs --checkpoint (a train-rl run or policy file)")
    try:
        policy = load_policy(args.checkpoint)
    except FileNotFoundError as e:
        raise UsageError(str(e)) from None
    print(f"policy: {policy.path} ({policy.settings.variant}, {policy.env_steps:,} env-steps)",
          flush=True)
    bar = progress_bar(int(round(args.seconds / 0.01)), "policy rollout")
    traj = policy_rollout(policy, run_config(args), physics_from_args(args), args.seconds,
                          progress=lambda k: bar.update(1))
    bar.close()
    import json

    _report("policy", json.loads(str(traj["meta"]))["success"], traj, out, args.plot)
    return 0


def _report(engine: str, r: dict, traj: dict, out: Path | None, plot: str | None) -> None:
    """Write the trajectory and the gait plot asked for; print the verdict and the files."""
    from biped_mj.experiments.rollout import save_npz

    wrote = []
    if out is not None:
        save_npz(out, traj)
        wrote.append(f"{out} ({len(traj['t'])} frames)")
    if plot:
        from biped_mj.viz.plots import gait_plot

        gait_plot(traj, plot)
        wrote.append(str(plot))
    print(f"{engine}: {verdict_text(r)}; mean speed {r['mean_speed']:.3f} m/s, min hip height "
          f"{r['min_height']:.3f} m; wrote {' and '.join(wrote)}")  # fmt: skip


@register("rollout", _rollout_args)
def cmd_rollout(args) -> int:
    """Simulate one configuration with either engine and save the trajectory (.npz)."""
    from biped_mj.experiments.rollout import RolloutSpec, run

    # the trajectory is written when asked for, or by default when nothing else is
    out = Path(args.out) if args.out else (None if args.plot else Path(DEFAULT_OUT))
    if out is not None and out.suffix != ".npz":
        raise UsageError(f"--out must end in .npz, got {args.out!r}")
    if args.plot and Path(args.plot).suffix != ".png":
        raise UsageError(f"--plot must end in .png, got {args.plot!r}")
    if out is not None:
        check_writable(out, "--out")  # before any simulation
    if args.plot:
        check_writable(args.plot, "--plot")
    if args.controller == "policy":
        return _policy_rollout(args, out)
    body, opts, cpg = build_model_params(args.set, args.option, args.cpg_preset)
    cfg = run_config(args)
    spec = RolloutSpec(engine=args.engine, config=cfg, seconds=args.seconds, every=args.every,
                       body=body, options=opts, cpg=cpg.with_overrides({"u0": cfg.u0}),
                       physics=physics_from_args(args), **controller_fields(args))  # fmt: skip
    line = pipeline_line(spec)  # loads the networks (and checks them) before simulating
    if line:
        print(line, flush=True)
    bar = progress_bar(int(round(spec.seconds / spec.dt)), f"{args.engine} rollout")
    traj, res = run(spec, progress=bar.update)
    bar.close()
    _report(args.engine, res.success.to_records()[0], traj, out, args.plot)
    return 0
