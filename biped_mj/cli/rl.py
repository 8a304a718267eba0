"""``biped-mj train-rl``: PPO (Stable-Baselines3) on the batched Gymnasium vector env.

::

    biped-mj train-rl --variant residual --steps 12000000 --envs 64 --seed 0 \\
        --out runs/rl/residual_s0            # resumes when --out holds the run

    biped-mj eval --pipeline policy --checkpoint runs/rl/residual_s0 --select --grids sub2_val
    biped-mj eval --pipeline policy --checkpoint runs/rl/residual_s0/selected.pt --grid val \\
        --physics fast --out val.csv

The library side is :mod:`biped_mj.gym.ppo`; the variants, the reward and the protocol are in
docs/rl.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from biped_mj.cli.common import add_out_arg, grid_name, nonneg_float, positive_float, positive_int
from biped_mj.cli.registry import register
from biped_mj.errors import BipedError, UsageError
from biped_mj.files import check_writable_dir


def _net_arch(text: str) -> tuple[int, ...]:
    try:
        sizes = tuple(int(t) for t in text.split(","))
    except ValueError:
        sizes = ()
    if not sizes or min(sizes) < 1:
        raise argparse.ArgumentTypeError(f"hidden layer sizes, comma-separated positive "
                                         f"integers (64,64), got {text!r}")  # fmt: skip
    return sizes


def _rl_args(p: argparse.ArgumentParser) -> None:
    try:
        from biped_mj.gym.ppo import VARIANTS, PPOSettings
    except ImportError as e:  # the rl extra is not installed: say so when the command runs
        p.set_defaults(rl_missing=str(e))
        p.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
        return

    d = PPOSettings(variant="scratch")
    p.add_argument("--variant", choices=VARIANTS, required=True,
                   help="scratch: the action is the six torques; residual: it is added to "
                        "Taga's CPG torque (docs/rl.md)")  # fmt: skip
    p.add_argument("--steps", type=positive_int, default=d.steps,
                   help=f"environment steps of 10 ms, all environments together ({d.steps:,})")
    p.add_argument("--envs", type=positive_int, default=d.num_envs,
                   help="environments in the batch")
    p.add_argument("--physics", choices=("fast", "exact"), default=d.physics,
                   help="the env's physics mode (training; fast: implicitfast at 5e-4 s)")
    p.add_argument("--grid", type=grid_name, default=d.grid,
                   help="episodes draw a (u0, ramp) point of this grid, uniformly")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--save-every", type=positive_int, default=d.save_every,
                   help="env-steps between checkpoints and learning-curve points")
    p.add_argument("--curve-grid", type=grid_name, default=d.curve_grid,
                   help="the learning curve's grid (walks of the deterministic policy)")
    g = p.add_argument_group("PPO (Stable-Baselines3's names)")
    g.add_argument("--n-steps", type=positive_int, default=d.n_steps,
                   help="steps per environment per update")
    g.add_argument("--batch-size", type=positive_int, default=d.batch_size)
    g.add_argument("--n-epochs", type=positive_int, default=d.n_epochs)
    g.add_argument("--lr", type=positive_float, default=d.learning_rate)
    g.add_argument("--gamma", type=positive_float, default=d.gamma)
    g.add_argument("--gae-lambda", type=positive_float, default=d.gae_lambda)
    g.add_argument("--clip-range", type=positive_float, default=d.clip_range)
    g.add_argument("--ent-coef", type=nonneg_float, default=d.ent_coef)
    g.add_argument("--net-arch", type=_net_arch, default=d.net_arch,
                   help="hidden layers of the policy and value MLPs (64,64)")
    g.add_argument("--log-std-init", type=float, default=None,
                   help="initial log std of the policy (default -2.5 residual, 0 scratch)")
    g.add_argument("--no-normalize", action="store_true",
                   help="no VecNormalize of observations and rewards")
    r = p.add_argument_group("reward (docs/gym.md)")
    r.add_argument("--forward-reward-weight", type=float, default=d.forward_reward_weight)
    r.add_argument("--healthy-reward", type=float, default=d.healthy_reward)
    r.add_argument("--ctrl-cost-weight", type=float, default=d.ctrl_cost_weight)
    add_out_arg(p, "run folder (default runs/rl/<variant>_s<seed>)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


@register("train-rl", _rl_args)
def cmd_train_rl(args) -> int:
    """Train (or resume) a PPO policy on the batched vector env."""
    if getattr(args, "rl_missing", None):
        raise UsageError(f"train-rl needs the rl extra (pip install 'biped-mj[rl]'): "
                         f"{args.rl_missing}")  # fmt: skip
    from biped_mj.gym.ppo import PPOSettings, train

    try:
        settings = PPOSettings(
            variant=args.variant, steps=args.steps, num_envs=args.envs, physics=args.physics,
            grid=args.grid, seed=args.seed, n_steps=args.n_steps, batch_size=args.batch_size,
            n_epochs=args.n_epochs, learning_rate=args.lr, gamma=args.gamma,
            gae_lambda=args.gae_lambda, clip_range=args.clip_range, ent_coef=args.ent_coef,
            net_arch=args.net_arch, log_std_init=args.log_std_init,
            normalize=not args.no_normalize, forward_reward_weight=args.forward_reward_weight,
            healthy_reward=args.healthy_reward, ctrl_cost_weight=args.ctrl_cost_weight,
            save_every=args.save_every, curve_grid=args.curve_grid,
        )  # fmt: skip
    except BipedError as e:
        raise UsageError(str(e)) from None
    out = Path(args.out or f"runs/rl/{args.variant}_s{args.seed}")
    check_writable_dir(out, "--out")
    rec = train(settings, out, progress=not args.quiet)
    print(f"{args.variant}: {rec['env_steps']:,} env-steps in {rec['wall_s']:.0f} s "
          f"({rec['cpu_s']:.0f} s CPU); wrote {out}/ (ckpt_step*.pt, curve.csv, run.json)")
    return 0


def _summary_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--results", default="docs/results", help="the results folder")
    add_out_arg(p, "the summary .md (its .json beside it)", default="docs/results/rl.md")
    p.add_argument("--figure", default="docs/figures/rl_curve.png",
                   help="the learning-curve PNG ('none' to skip)")


@register("rl-summary", _summary_args)
def cmd_rl_summary(args) -> int:
    """The RL baseline's summary (docs/results/rl.md, .json) and learning-curve figure."""
    import json

    from biped_mj.files import atomic_write_text, plain
    from biped_mj.reporting import rl

    results = Path(args.results)
    out = Path(args.out)
    s = rl.summary(results)
    if s is None:
        raise UsageError(f"{results / 'rl'}: no RL results (train/rl_ppo.sh, eval/rl_ppo.sh)")
    from biped_mj.learning.training import imitation_cost

    cost = imitation_cost(results)
    atomic_write_text(results / "rl" / "imitation_cost.json",
                      json.dumps(plain(cost), indent=1) + "\n")
    s["imitation_cost"] = cost
    link = None
    if args.figure != "none":
        from biped_mj.viz.maps import rl_curve

        fig = rl.curve_figure(s, results)
        rl_curve(args.figure, **fig)
        s["levels_sub4_val"] = fig["levels"]
        link = Path(args.figure).name
    lines = ["# The RL baseline beside imitation", "",
             f"Generated by `biped-mj rl-summary` from `{results}/rl/` (eval/rl_ppo.sh).", ""]
    lines += rl.markdown(s, f"../figures/{link}" if link else None)
    lines += rl.cost_lines(cost)
    atomic_write_text(out, "\n".join(lines).rstrip("\n") + "\n")
    for d in s["variants"].values():
        d.pop("curve", None)
    atomic_write_text(out.with_suffix(".json"), json.dumps(plain(s), indent=1) + "\n")
    print(f"wrote {out}, {out.with_suffix('.json')}, {results / 'rl' / 'imitation_cost.json'}"
          + (f", {args.figure}" if link else ""))
    return 0
