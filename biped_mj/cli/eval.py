"""``biped-mj eval``: the success test of a trained pipeline, checkpoint selection, the MSE.

One evaluation::

    biped-mj eval --pipeline torque --checkpoint runs/torque_l2-0.5_m199/ckpt_epoch000500.pt \\
        --grid val [--seconds 10] [--roughness R --mass-scale S --torque-limit L] \\
        --out results.csv [--map map.png]
    biped-mj eval --pipeline nn+pid --checkpoint position --configs my.csv \\
        --out r.csv [--pid-gains KP,KI,KD --pid-rate 1000 --pid-reference linear]
    biped-mj eval --pipeline nn+nn --checkpoint runs/position/ --replacement runs/pid/ ...

Checkpoint selection (the paper's Fig. 9)::

    biped-mj eval --pipeline torque --checkpoint runs/torque_l2-0.5_m199/ --select \\
        [--grids val] [--track train,test] [--final train,val,test]

The library side is :mod:`biped_mj.experiments.evaluation`.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from biped_mj.cli.common import (
    SHIPPED_HELP,
    add_condition_args,
    add_model_args,
    add_out_arg,
    add_pid_args,
    add_sweep_args,
    build_model_params,
    failures_text,
    fixed_settings,
    grid_name,
    physics_from_args,
    pid_from_args,
    sweep_settings,
)
from biped_mj.cli.registry import register
from biped_mj.control.pipelines import PIPELINES, LoadedNet, make_factory
from biped_mj.errors import UsageError
from biped_mj.experiments.evaluation import (
    SelectionSpec,
    approximation_error_by_step,
    config_set,
    config_sets,
    job_description,
    run_evaluation,
    score,
    score_line,
    select_checkpoint,
    startup_share,
)
from biped_mj.files import atomic_write_text, check_writable, check_writable_dir, plain, provenance


def _eval_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--pipeline", choices=(*PIPELINES, "policy"), required=True,
                   help="torque: torque net; nn+pid: position net + PID; nn+nn: position net + "
                        "PID-replacement net; policy: a PPO policy of train-rl "
                        "(docs/rl.md)")  # fmt: skip
    p.add_argument("--checkpoint", required=True,
                   help="checkpoint file or run directory (torque or position network), or "
                        f"{SHIPPED_HELP}")  # fmt: skip
    p.add_argument("--replacement", default=None,
                   help="PID-replacement network (nn+nn; or a shipped name: pid_replacement)")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--grid", type=grid_name, metavar="GRID",
                     help="one of the paper's grids (train, val, test) or a sub-grid (sub2_val)")
    src.add_argument("--configs", help="CSV with columns u0, ramp_deg [, roughness, ...]")
    add_condition_args(p, every=True)
    add_out_arg(p, "results .csv/.h5 (with --select: the selection table .csv)")
    p.add_argument("--map", default=None, help="success map PNG (one evaluation)")
    p.add_argument("--mse", action="store_true",
                   help="also print the approximation MSE per split of the checkpoint")
    p.add_argument("--data", default=None,
                   help="data set for the MSE (default: the one the checkpoint was trained on)")
    add_pid_args(p)
    add_sweep_args(p, resume_help="ignore partial/earlier results")
    s = p.add_argument_group("checkpoint selection")
    s.add_argument("--select", nargs="?", const="checkpoint", choices=["checkpoint", "replacement"],
                   default=None, help="evaluate every checkpoint of the run directory given as "
                   "--checkpoint (or --replacement) and select the best")  # fmt: skip
    s.add_argument("--grids", default=None,
                   help="selection sets, comma-separated grid names or CSVs (default: --grid / "
                        "--configs, else val)")  # fmt: skip
    s.add_argument("--epochs", default=None, metavar="FIRST[:STEP]",
                   help="only checkpoints with epoch >= FIRST (and a multiple of STEP), to keep "
                        "a long run's selection affordable")
    s.add_argument("--track", default=None,
                   help="sets evaluated at EVERY checkpoint and plotted against epoch, but not "
                        "used to select (the paper's Fig. 9 curves for train and test)")
    s.add_argument("--final", default="train,val,test",
                   help="sets the selected checkpoint is evaluated on ('none' to skip)")
    s.add_argument("--plot", default=None, help="success-vs-epoch PNG (default: beside --out)")
    s.add_argument("--eval-dir", default=None, help="per-checkpoint results (default RUN/eval)")
    s.add_argument("--no-mse", action="store_true", help="skip the MSE of the selected network")
    add_model_args(p)


def _check_common(args) -> None:
    if args.pipeline == "nn+nn" and not args.replacement:
        raise UsageError("--pipeline nn+nn needs --replacement (the PID-replacement network)")
    if args.replacement and args.pipeline != "nn+nn":
        raise UsageError("--replacement only applies to --pipeline nn+nn")
    if args.select == "replacement" and args.pipeline != "nn+nn":
        raise UsageError("--select replacement only applies to --pipeline nn+nn")
    if args.map and Path(args.map).suffix != ".png":
        raise UsageError(f"--map must end in .png, got {args.map!r}")
    if args.plot and Path(args.plot).suffix != ".png":
        raise UsageError(f"--plot must end in .png, got {args.plot!r}")
    for flag in ("map", "plot"):  # the outputs, before any work
        if getattr(args, flag):
            check_writable(getattr(args, flag), f"--{flag}")
    if args.eval_dir:
        check_writable_dir(args.eval_dir, "--eval-dir")
    from biped_mj.learning.shipped import resolve_shipped

    for name in ("checkpoint", "replacement"):  # a file, a run directory or a shipped name
        v = getattr(args, name)
        if v:
            setattr(args, name, str(resolve_shipped(v, flag=f"--{name}")))


def _note_options(net, opts) -> None:
    ds_opts = net.dataset_value("options")
    if isinstance(ds_opts, dict):
        diff = {k: (ds_opts[k], v) for k, v in opts.__dict__.items() if k in ds_opts
                and ds_opts[k] != v}  # fmt: skip
        if diff:
            print(f"note: the simulated model's options differ from the data set's: {diff}")


def _epoch_filter(text: str) -> tuple[int, int]:
    """``"FIRST[:STEP]"`` -> (first, step)."""
    try:
        parts = [int(v) for v in text.split(":")]
    except ValueError:
        parts = []
    if len(parts) not in (1, 2) or parts[0] < 0 or (len(parts) == 2 and parts[1] < 1):
        raise UsageError(f"--epochs needs FIRST or FIRST:STEP (integers, STEP >= 1), got {text!r}")
    return parts[0], parts[1] if len(parts) == 2 else 1


def _cmd_select(args, pid, body, opts) -> int:
    which = args.select
    run_dir = Path(args.checkpoint if which == "checkpoint" else args.replacement)
    if not run_dir.is_dir():
        raise UsageError(f"--select needs a run directory as --{which}, got {run_dir}")
    epochs = _epoch_filter(args.epochs) if args.epochs is not None else (0, 1)
    if args.epochs is not None:
        from biped_mj.learning.training import list_checkpoints

        if not any(e >= epochs[0] and e % epochs[1] == 0 for e, _ in list_checkpoints(run_dir)):
            raise UsageError(f"{run_dir}: no checkpoint matches --epochs {args.epochs}")
    fixed = fixed_settings(args)
    if args.grids and (args.grid or args.configs):
        raise UsageError("give the selection sets either with --grids or with --grid/--configs")
    sel_text = args.grids or args.grid or args.configs or "val"
    table = Path(args.out) if args.out else run_dir / "selection.csv"
    if table.suffix != ".csv":
        raise UsageError(f"with --select, --out is the selection table and must end in .csv, "
                         f"got {table}")  # fmt: skip
    check_writable(table, "--out" if args.out else "selection table")
    other = None
    if args.pipeline == "nn+nn":
        other = args.replacement if which == "checkpoint" else args.checkpoint
    spec = SelectionSpec(
        pipeline=args.pipeline, run_dir=run_dir, which=which, other=other, pid=pid, body=body,
        options=opts, sweep=sweep_settings(args), physics=physics_from_args(args),
        selection_sets=config_sets(sel_text, fixed),
        track_sets=config_sets(args.track, fixed), final_sets=config_sets(args.final, fixed),
        table=table, plot=Path(args.plot) if args.plot else None,
        eval_dir=Path(args.eval_dir) if args.eval_dir else None,
        epochs=epochs,
        mse=not args.no_mse, data=args.data, fixed=fixed,
    )  # fmt: skip
    select_checkpoint(spec, log=lambda text: print(text, flush=True))
    return 0


def _results_out(args) -> Path:
    """One evaluation's configurations given and its results file, checked before any work."""
    if not (args.grid or args.configs):
        raise UsageError("give --grid NAME or --configs FILE.csv (or --select)")
    if not args.out:
        raise UsageError("--out is required (results .csv or .h5)")
    out = Path(args.out)
    if out.suffix not in (".csv", ".h5", ".hdf5"):
        raise UsageError(f"--out must end in .csv or .h5, got {args.out!r}")
    check_writable(out, "--out")
    return out


def _cmd_policy(args) -> int:
    """``--pipeline policy``: a PPO policy (biped_mj.gym.ppo) through the vector env."""
    from biped_mj.gym import ppo

    for flag in ("replacement", "mse", "map", "track", "epochs"):
        if getattr(args, flag):
            raise UsageError(f"--{flag} does not apply to --pipeline policy")
    if args.engine != "mujoco" or args.backend != "local":
        raise UsageError("--pipeline policy runs on the mujoco engine, locally")
    physics = physics_from_args(args)
    fixed = fixed_settings(args)
    try:
        if args.select:
            run_dir = Path(args.checkpoint)
            if not run_dir.is_dir():
                raise UsageError(f"--select needs a run directory as --checkpoint, got {run_dir}")
            if args.grids and (args.grid or args.configs):
                raise UsageError("give the selection sets either with --grids or with "
                                 "--grid/--configs")  # fmt: skip
            table = Path(args.out) if args.out else None
            if table is not None:
                check_writable(table, "--out")
            ppo.select_policy(run_dir, config_sets(args.grids or args.grid or args.configs
                                                   or "sub2_val", fixed),
                              physics, table, config_sets(args.final, fixed),
                              seconds=args.seconds, log=lambda t: print(t, flush=True))
            return 0
        out = _results_out(args)
        policy = ppo.load_policy(args.checkpoint)
    except FileNotFoundError as e:
        raise UsageError(str(e)) from None
    label, cfgs = config_set(args.grid or args.configs, fixed)
    print(f"policy: {policy.path} ({policy.settings.variant}, {policy.env_steps:,} env-steps) "
          f"on {label} ({len(cfgs)} configurations, {args.seconds:g} s, {physics.mode})",
          flush=True)  # fmt: skip
    t0 = time.time()
    rows, reused = ppo.evaluate_to_file(policy, label, cfgs, out, physics, args.seconds,
                                        reuse=not args.no_resume)  # fmt: skip
    sc = score(rows)
    print(score_line(f"policy on {label}", sc, time.time() - t0, reused)
          + f"; {failures_text(rows)}; wrote {out}")
    return 0


@register("eval", _eval_args)
def cmd_eval(args) -> int:
    """Run the success test of a trained pipeline on configurations (or select a checkpoint)."""
    if args.pipeline == "policy":
        return _cmd_policy(args)
    _check_common(args)
    pid = pid_from_args(args)
    body, opts, _ = build_model_params(args.set, args.option, args.cpg_preset)
    if args.select:
        return _cmd_select(args, pid, body, opts)
    if args.grids or args.track or args.epochs:
        raise UsageError("--grids, --track and --epochs are for --select; give --grid or "
                         "--configs")  # fmt: skip
    out = _results_out(args)
    sweep, physics = sweep_settings(args), physics_from_args(args)
    label, cfgs = config_set(args.grid or args.configs, fixed_settings(args))
    net = LoadedNet.load(args.checkpoint)
    rep = LoadedNet.load(args.replacement) if args.replacement else None
    factory = make_factory(args.pipeline, net, rep, pid, body)
    job = job_description(args.pipeline, factory, label, cfgs, sweep, physics, body, opts)
    _note_options(net, opts)
    print(f"{args.pipeline}: {net.path} (epoch {net.epoch})"
          + (f" + {rep.path} (epoch {rep.epoch})" if rep else "")
          + (f" + PID {pid}" if pid else "") + f" on {label} ({len(cfgs)} configurations, "
          f"{args.seconds:g} s)", flush=True)  # fmt: skip
    rows, wall, _ = run_evaluation(factory, cfgs, out, job, sweep, physics, body, opts,
                                   f"{args.pipeline} {label}",
                                   Path(args.map) if args.map else None,
                                   reuse=False, progress=sys.stderr.isatty())  # fmt: skip
    sc = score(rows)
    print(score_line(f"{args.pipeline} on {label}", sc, wall, False)
          + f"; {failures_text(rows)}; wrote {out}" + (f" and {args.map}" if args.map else ""))
    if args.mse:
        record: dict[str, Any] = {"provenance": provenance(), "networks": []}
        for i, n in enumerate([net] + ([rep] if rep else [])):
            t0 = time.time()
            by_step = approximation_error_by_step(n, args.data if i == 0 else None)
            start = {k: startup_share(v) for k, v in by_step.items() if v.size}
            print(f"approximation MSE of {n.path} (scaled): "
                  + ", ".join(f"{k} {v['mean']:.6g}" for k, v in start.items())
                  + f" ({time.time() - t0:.1f} s)")  # fmt: skip
            for k, v in start.items():
                print(f"  {k}: MSE of samples 0..4 "
                      + " ".join(f"{e:.3g}" for e in v["first"])
                      + f"; sample 0 carries {100 * v['sample0_share']:.2f} % of the loss")
            record["networks"].append({"checkpoint": str(n.path), "epoch": n.epoch,
                                       "scaled": True, "splits": start})  # fmt: skip
        mse_path = Path(out).with_suffix(".mse.json")
        atomic_write_text(mse_path, json.dumps(plain(record), indent=1) + "\n")
        print(f"wrote {mse_path}")
    return 0


