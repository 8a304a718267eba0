"""The ``biped-mj`` command line. Bad arguments give a one-line error and exit status 2."""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")


class UsageError(ValueError):
    """A bad command-line value: reported in one line, exit status 2."""


def _float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return v


def _pos_float(text: str) -> float:
    v = _float(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return v


def _limit(text: str) -> float:
    if text.lower() in ("inf", "none"):
        return math.inf
    return _pos_float(text)


def parse_assignments(items: list[str], what: str) -> dict[str, str]:
    out = {}
    for item in items or []:
        if "=" not in item:
            raise UsageError(f"{what} expects NAME=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def build_model_params(sets: list[str], options: list[str], cpg_preset: str = "taga"):
    """(BodyParams, Options, CPGParams) from ``--set NAME=VALUE`` and ``--option NAME=VALUE``."""
    from biped_mj.control.cpg import CPGParams, preset
    from biped_mj.physics.params import BodyParams, Options, apply_body_overrides

    body_names = {f.name for f in dataclasses.fields(BodyParams)}
    cpg_names = {f.name for f in dataclasses.fields(CPGParams)}
    body_vals, cpg_vals = {}, {}
    for k, v in parse_assignments(sets, "--set").items():
        try:
            val = float(v)
        except ValueError:
            raise UsageError(f"--set {k}: not a number: {v!r}") from None
        if not math.isfinite(val):
            raise UsageError(f"--set {k}: must be finite, got {v!r}")
        if k in body_names:
            body_vals[k] = val
        elif k in cpg_names:
            cpg_vals[k] = val
        else:
            raise UsageError(
                f"--set: unknown parameter {k!r} (model: {', '.join(sorted(body_names))}; "
                f"CPG: {', '.join(sorted(cpg_names))})"
            )
    opt_fields = {f.name: f for f in dataclasses.fields(Options)}
    opt_vals: dict[str, Any] = {}
    for k, v in parse_assignments(options, "--option").items():
        if k not in opt_fields:
            raise UsageError(f"--option: unknown option {k!r} (known: {', '.join(opt_fields)})")
        if k == "ground_moment":
            if v.lower() not in ("true", "false", "1", "0"):
                raise UsageError(f"--option ground_moment must be true or false, got {v!r}")
            opt_vals[k] = v.lower() in ("true", "1")
        elif k == "stabilization":
            opt_vals[k] = float(v)
        else:
            opt_vals[k] = v
    body = apply_body_overrides(BodyParams(), body_vals)
    opts = Options(**opt_vals)
    cpg = preset(cpg_preset).with_overrides(cpg_vals)
    return body, opts, cpg


def _add_model_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="override a model or CPG parameter by its name on the model page")
    p.add_argument("--option", action="append", default=[], metavar="NAME=VALUE",
                   help="pick a Decision's alternative, e.g. knee=printed")
    p.add_argument("--cpg-preset", default="taga", help="CPG parameter set (taga, wide, ...)")


def _add_config_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--u0", type=_float, default=4.5,
                   help="speed excitation (4.5 walks on the level)")
    p.add_argument("--ramp", type=_float, default=0.0, help="ramp angle (deg, + uphill)")
    p.add_argument("--roughness", type=_float, default=0.0, help="terrain multiplier (m)")
    p.add_argument("--terrain-seed", type=int, default=0)
    p.add_argument("--mass-scale", type=_pos_float, default=1.0)
    p.add_argument("--torque-limit", type=_limit, default=math.inf, help="N m per joint")


def _config(args):
    from biped_mj.physics.config import RunConfig

    return RunConfig(u0=args.u0, ramp_deg=args.ramp, roughness=args.roughness,
                     terrain_seed=args.terrain_seed, mass_scale=args.mass_scale,
                     torque_limit=args.torque_limit)  # fmt: skip


def _parse_torques(text: str) -> tuple[float, ...]:
    parts = [p for p in text.replace(" ", "").split(",") if p]
    if len(parts) != 6:
        raise UsageError(f"--torques needs 6 comma-separated numbers, got {text!r}")
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError:
        raise UsageError(f"--torques: not numbers: {text!r}") from None
    if not all(math.isfinite(v) for v in vals):
        raise UsageError(f"--torques must be finite, got {text!r}")
    return vals


def _add_controller_args(p: argparse.ArgumentParser) -> None:
    """``--controller`` (CPG, zero, constant torques or a trained network pipeline) and its
    ``--torques``, ``--checkpoint``, ``--replacement`` and ``--pid-*`` options."""
    from biped_mj.experiments.evaluation import add_pid_args
    from biped_mj.experiments.rollout import CONTROLLERS

    p.add_argument("--controller", choices=CONTROLLERS, default="cpg",
                   help="cpg: Taga's CPG; zero; constant: --torques; torque: torque network; "
                        "nn+pid: position network + PID; nn+nn: position network + "
                        "PID-replacement network")  # fmt: skip
    p.add_argument("--torques", default=None,
                   help='Tr1..Tr6 (N m) for --controller constant, e.g. "10,-10,5,-5,0,0"')
    p.add_argument("--checkpoint", default=None,
                   help="torque (torque) or position (nn+pid, nn+nn) network: a checkpoint file "
                        "or a run directory (its selected.pt, else its latest checkpoint)")
    p.add_argument("--replacement", default=None,
                   help="PID-replacement network for --controller nn+nn (file or run directory)")
    add_pid_args(p)


def _controller_fields(args) -> dict[str, Any]:
    """The RolloutSpec fields chosen by :func:`_add_controller_args`'s options."""
    from biped_mj.experiments.evaluation import _pid_from_args

    if args.torques and args.controller != "constant":
        raise UsageError(f"--torques only applies to --controller constant, not "
                         f"{args.controller!r}")  # fmt: skip
    return {"controller": args.controller,
            "torques": _parse_torques(args.torques) if args.torques else (0.0,) * 6,
            "checkpoint": args.checkpoint, "replacement": args.replacement,
            "pid": _pid_from_args(args, args.controller, "--controller")}  # fmt: skip


def _pipeline_line(spec) -> str | None:
    """One line naming the network(s) a pipeline spec loaded (None for the other controllers)."""
    f = spec.pipeline_factory()
    if f is None:
        return None
    d = f.description
    nets = [d["checkpoint"]] + ([d["replacement"]] if d.get("replacement") else [])
    text = " + ".join(f"{n['path']} (epoch {n['epoch']})" for n in nets)
    if d.get("pid"):
        text += " + PID " + ", ".join(f"{k}={v}" for k, v in d["pid"].items())
    return f"{spec.controller}: {text}"


def _progress_bar(total: int, desc: str):
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="step", unit_scale=True, leave=False,
               disable=not sys.stderr.isatty())  # fmt: skip
    return bar


# ------------------------------------------------------------------------- commands


def cmd_rollout(args) -> int:
    """Simulate one configuration with either engine and save the trajectory (.npz)."""
    from biped_mj.experiments.rollout import RolloutSpec, run, save_npz

    body, opts, cpg = build_model_params(args.set, args.option, args.cpg_preset)
    cfg = _config(args)
    spec = RolloutSpec(engine=args.engine, config=cfg, seconds=args.seconds, every=args.every,
                       body=body, options=opts, cpg=cpg.with_overrides({"u0": cfg.u0}),
                       integrator=args.integrator, **_controller_fields(args))  # fmt: skip
    out = Path(args.out)
    if out.suffix != ".npz":
        raise UsageError(f"--out must end in .npz, got {args.out!r}")
    if args.plot and Path(args.plot).suffix != ".png":
        raise UsageError(f"--plot must end in .png, got {args.plot!r}")
    line = _pipeline_line(spec)  # loads the networks (and checks them) before simulating
    if line:
        print(line, flush=True)
    bar = _progress_bar(int(round(spec.seconds / spec.dt)), f"{args.engine} rollout")
    traj, res = run(spec, progress=bar.update)
    bar.close()
    save_npz(out, traj)
    if args.plot:
        from biped_mj.viz.plots import gait_plot

        gait_plot(traj, args.plot)
    r = res.success.to_records()[0]
    print(f"{args.engine}: {'walks' if r['success'] else 'fails (' + r['reason'] + ')'}; "
          f"mean speed {r['mean_speed']:.3f} m/s, min hip height {r['min_height']:.3f} m; "
          f"wrote {out} ({len(traj['t'])} frames)")  # fmt: skip
    return 0


def grid_name(text: str) -> str:
    """argparse type: a paper grid (train, val, test) or a sub-grid such as sub2_val."""
    from biped_mj.experiments.grid import is_grid_name

    if not is_grid_name(text):
        raise argparse.ArgumentTypeError(
            f"unknown grid {text!r}: train, val, test, or sub<K>_<grid> (every K-th u0 and "
            "ramp, e.g. sub2_val)")
    return text


COMMANDS: dict[str, tuple[Callable[[argparse.ArgumentParser], None], Callable[[Any], int]]] = {}


def register(name: str, add_args: Callable[[argparse.ArgumentParser], None]):
    """Decorator for a sub-command implemented in another module."""

    def deco(fn: Callable[[Any], int]):
        COMMANDS[name] = (add_args, fn)
        return fn

    return deco


def _rollout_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--engine", choices=["mujoco", "reference"], default="mujoco")
    _add_controller_args(p)
    _add_config_args(p)
    p.add_argument("--seconds", type=_pos_float, default=3.0)
    p.add_argument("--every", type=int, default=10, help="record every N physics steps")
    p.add_argument("--integrator", default="RK4", choices=["RK4", "implicitfast", "Euler"])
    p.add_argument("--out", "-o", default="traj.npz")
    p.add_argument("--plot", default=None, help="also draw the gait (hip, feet, angles) to a PNG")
    _add_model_args(p)


COMMANDS["rollout"] = (_rollout_args, cmd_rollout)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2
        self.exit(2, f"biped-mj: error: {message}\n")


def make_parser() -> argparse.ArgumentParser:
    _load_plugins()
    parser = _Parser(prog="biped-mj", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, (add_args, _) in COMMANDS.items():
        p = sub.add_parser(name, help=(_.__doc__ or "").strip().split("\n")[0])
        add_args(p)
    return parser


#: modules that register sub-commands into COMMANDS at import; their top-level imports must stay
#: light (heavy imports such as torch go inside the command functions)
PLUGINS = (
    "biped_mj.cli.grid",
    "biped_mj.experiments.tune_cpg",
    "biped_mj.cli.viz",
    "biped_mj.experiments.datasets",
    "biped_mj.experiments.pid_data",
    "biped_mj.cli.train",
    "biped_mj.experiments.evaluation",
    "biped_mj.experiments.results",
    "biped_mj.experiments.demo",
)


def _load_plugins() -> None:
    """Import the modules that register sub-commands (kept light: imports inside commands)."""
    import importlib

    for mod in PLUGINS:
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as e:
            if e.name != mod:
                raise


def main(argv: list[str] | None = None) -> int:
    parser = make_parser()
    args = parser.parse_args(argv)
    _, fn = COMMANDS[args.command]
    try:
        return int(fn(args) or 0)
    except (UsageError, ValueError, FileExistsError, FileNotFoundError) as e:
        print(f"biped-mj {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
