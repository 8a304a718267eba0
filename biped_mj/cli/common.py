"""Argument helpers shared by the sub-commands: numbers, model and controller options, PID,
and every option that more than one command takes (``--seconds``, ``--threads``, ``--chunk``,
``--out``, the physics, backend and sweep groups), declared once, each with its one validator.

Library functions never see an argparse Namespace: these helpers turn the options into the
library's typed values (:class:`~biped_mj.physics.config.RunConfig`,
:class:`~biped_mj.physics.config.PhysicsMode`, :class:`~biped_mj.experiments.grid.SweepSettings`,
body, options, CPG and PID settings), and bad values into an argparse error or a
:class:`~biped_mj.errors.UsageError` (one line, exit 2).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path
from typing import Any

from biped_mj.errors import BipedError, UsageError


def number(text: str, kind: type = float, lo: float | None = None, lo_open: bool = False,
           hi: float | None = None, hi_open: bool = False) -> Any:  # fmt: skip
    """``text`` as a finite ``kind`` (float or int) within the bounds (``lo_open``: ``> lo``,
    else ``>= lo``; likewise ``hi``); argparse.ArgumentTypeError naming it otherwise. The one
    validator under every numeric option type (:func:`positive_float`, :func:`nonneg_int`...)."""
    try:
        v = kind(text)
    except ValueError:
        what = "an integer" if kind is int else "a number"
        raise argparse.ArgumentTypeError(f"not {what}: {text!r}") from None
    if kind is float and not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise argparse.ArgumentTypeError(f"must be {'>' if lo_open else '>='} {lo:g}, got {text!r}")
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise argparse.ArgumentTypeError(f"must be {'<' if hi_open else '<='} {hi:g}, got {text!r}")
    return v


def finite_float(text: str) -> float:
    """argparse type: a finite number."""
    return number(text)


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0 (a duration, a rate, a scale)."""
    return number(text, lo=0.0, lo_open=True)


def nonneg_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    return number(text, lo=0.0)


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (a count: epochs, simulations in lockstep)."""
    return number(text, int, lo=1)


def nonneg_int(text: str) -> int:
    """argparse type: an integer >= 0 (a terrain seed, a thread count with 0 = all)."""
    return number(text, int, lo=0)


def parse_torque_limits(text: str, flag: str = "--torque-limit") -> float | tuple[float, ...]:
    """One limit for every joint or six (Tr1..Tr6), comma-separated (N m, > 0; inf = none)."""
    parts = [t.strip() for t in text.split(",")]
    if len(parts) not in (1, 6) or not all(parts):
        raise UsageError(f"{flag} needs one number or six comma-separated numbers (N m), "
                         f"got {text!r}")  # fmt: skip
    vals = []
    for t in parts:
        if t.lower() in ("inf", "none"):
            vals.append(math.inf)
            continue
        try:
            v = float(t)
        except ValueError:
            raise UsageError(f"{flag}: not a number: {t!r}") from None
        if math.isnan(v) or v <= 0:
            raise UsageError(f"{flag} must be > 0 (inf = none), got {t!r}")
        vals.append(v)
    return vals[0] if len(vals) == 1 else tuple(vals)


def torque_limit_arg(text: str) -> float | tuple[float, ...]:
    """argparse type of ``--torque-limit``: one number or six (Tr1..Tr6), N m."""
    try:
        return parse_torque_limits(text)
    except UsageError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def read_limits_file(path: str, flag: str = "--limits") -> tuple[float, ...]:
    """The six limits (Tr1..Tr6, N m) of a limits JSON from ``biped-mj torque-limits`` (its
    ``"limits"``); a file without six positive ones is a UsageError naming it."""
    from biped_mj.files import read_json

    doc = read_json(path, flag)  # names the file itself
    lim = doc.get("limits") if isinstance(doc, dict) else None
    if not (isinstance(lim, list) and len(lim) == 6
            and all(isinstance(v, int | float) and not isinstance(v, bool) and v > 0
                    for v in lim)):  # fmt: skip
        raise UsageError(f"{flag} {path}: no six positive 'limits'")
    return tuple(float(v) for v in lim)


def limit_option(value, limits_file: str | None, value_flag: str,
                 file_flag: str = "--limits") -> float | list[float] | None:  # fmt: skip
    """One torque limit from ``value_flag`` (one number or six, :func:`torque_limit_arg`) or
    ``file_flag`` (a limits JSON), not both: None (no limit), a number, or six (N m)."""
    from biped_mj.control.pid import pid_torque_limit

    if value is not None and limits_file:
        raise UsageError(f"give {value_flag} or {file_flag}, not both")
    lim = read_limits_file(limits_file, file_flag) if limits_file else value
    return pid_torque_limit(list(lim) if isinstance(lim, tuple) else lim)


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
    from biped_mj.control.cpg import CPGParams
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
    cpg = cpg_preset_arg(cpg_preset).with_overrides(cpg_vals)
    return body, opts, cpg


def cpg_preset_arg(text: str):
    """The CPGParams of ``--cpg-preset``: a shipped preset's name or a preset file
    (:func:`biped_mj.control.cpg.preset`); a UsageError naming the option otherwise."""
    from biped_mj.control.cpg import preset

    try:
        return preset(text)
    except BipedError as e:
        raise UsageError(f"--cpg-preset: {e}") from None


PRESET_HELP = ("CPG parameter set: a shipped preset's name (taga, the default; wide) or a "
               "preset file (.json or .toml, e.g. what tune-cpg --out wrote)")


def add_model_args(p: argparse.ArgumentParser, preset_help: str = PRESET_HELP) -> None:
    """``--set``, ``--option`` and ``--cpg-preset`` (read by :func:`build_model_params`)."""
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="override a model or CPG parameter by its name on the docs/model.md")
    p.add_argument("--option", action="append", default=[], metavar="NAME=VALUE",
                   help="pick a Decision's alternative, e.g. knee=printed")
    add_cpg_preset_arg(p, preset_help)


def add_cpg_preset_arg(p: argparse.ArgumentParser, help: str = PRESET_HELP) -> None:
    p.add_argument("--cpg-preset", default="taga", metavar="NAME|FILE", help=help)


# ----------------------------------------------------------------------------- shared options
#
# Every option that several commands take is declared once, here, with its one validator (the
# argparse types above): a bad value is refused while parsing, in one line naming it, exit
# status 2. A command adds an option with its add_* helper; where its purpose differs, it may
# pick its own default (``--seconds``: a 3 s video, a 60 s viewer episode) and help, never its
# own type. The translation into the library's typed values is here too: the physics group
# -> :class:`~biped_mj.physics.config.PhysicsMode` (:func:`physics_from_args`), the sweep options
# -> :class:`~biped_mj.experiments.grid.SweepSettings` (:func:`sweep_settings`).

#: the default of every ``--threads``: 0, all cores (MuJoCo; for ``train``, torch's default).
#: The physics gives the same bits on any number of threads (tests/test_fused_step.py), so it
#: changes the wall time only.
THREADS_DEFAULT = 0


def add_seconds_arg(p: argparse.ArgumentParser, default: float = 10.0,
                    help: str = "simulated time per configuration (s; the paper: 10)",
                    ) -> None:  # fmt: skip
    p.add_argument("--seconds", type=positive_float, default=default, help=help)


def add_threads_arg(p: argparse.ArgumentParser,
                    help: str = "MuJoCo threads (0 = all cores)") -> None:  # fmt: skip
    p.add_argument("--threads", type=nonneg_int, default=THREADS_DEFAULT, help=help)


def add_chunk_arg(p: argparse.ArgumentParser, default: int = 640,
                  help: str = "simulations stepped in lockstep") -> None:  # fmt: skip
    p.add_argument("--chunk", type=positive_int, default=default, help=help)


def add_out_arg(p: argparse.ArgumentParser, help: str, default: str | None = None,
                required: bool = False) -> None:  # fmt: skip
    """``--out`` / ``-o``, the command's output file or folder (the command checks it with
    :func:`biped_mj.files.check_writable` or ``check_writable_dir`` before any work)."""
    p.add_argument("--out", "-o", default=default, required=required, help=help)


#: what the reference engine costs, for the help of the commands that offer it (measured
#: on this project's 2-core machine: a 2 s rollout in 16-18 s of CPU, mujoco's in about 1 s)
REFERENCE_COST = ("the NumPy reference is slow: about 8 s of CPU per simulated second for one "
                  "rollout, 10-20x mujoco's")


def add_engine_arg(p: argparse.ArgumentParser,
                   engines: tuple[str, ...] = ("mujoco", "reference")) -> None:  # fmt: skip
    p.add_argument("--engine", choices=engines, default="mujoco",
                   help=f"mujoco, or the reference engine (the exact mode only; {REFERENCE_COST})"
                   if "reference" in engines else None)  # fmt: skip


RESUME_HELP = "ignore the finished pieces of an earlier run"


def add_resume_arg(p: argparse.ArgumentParser, help: str = RESUME_HELP) -> None:
    p.add_argument("--no-resume", action="store_true", help=help)


def add_physics_args(p: argparse.ArgumentParser) -> None:
    """``--physics exact|fast`` and its overrides ``--integrator`` and ``--dt``."""
    from biped_mj.physics.config import INTEGRATOR_NAMES, PHYSICS_MODES

    g = p.add_argument_group("physics mode")
    modes = ", ".join(f"{k}: {v[0]} at {v[1]:g} s" for k, v in PHYSICS_MODES.items())
    g.add_argument("--physics", choices=tuple(PHYSICS_MODES), default="exact",
                   help=f"integrator and physics step ({modes}); exact is the paper's model")
    g.add_argument("--integrator", choices=INTEGRATOR_NAMES, default=None,
                   help="override the mode's integrator")
    g.add_argument("--dt", type=positive_float, default=None,
                   help="override the mode's physics step (s; must divide 1 ms)")


def add_backend_args(p: argparse.ArgumentParser) -> None:
    """``--backend local|ray``, ``--ray-address`` and ``--task-size`` of the sweeps."""
    g = p.add_argument_group("backend")
    g.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local: this process; ray: tasks of --task-size configurations on Ray")
    g.add_argument("--ray-address", default=None,
                   help="Ray cluster (HOST:PORT, auto); default: start a local Ray")
    g.add_argument("--task-size", type=positive_int, default=None,
                   help="configurations per task (default: all locally, 4 x --chunk on Ray)")


def add_sweep_args(p: argparse.ArgumentParser,
                   engines: tuple[str, ...] = ("mujoco", "reference"),
                   resume_help: str = RESUME_HELP) -> None:  # fmt: skip
    """The options of a sweep, read by :func:`sweep_settings` and :func:`physics_from_args`:
    ``--engine``, ``--seconds``, ``--chunk``, ``--threads``, ``--no-resume``, the physics mode
    and the backend."""
    add_engine_arg(p, engines)
    add_seconds_arg(p)
    add_chunk_arg(p)
    add_threads_arg(p)
    add_resume_arg(p, resume_help)
    add_physics_args(p)
    add_backend_args(p)


def physics_from_args(args):
    """The :class:`~biped_mj.physics.config.PhysicsMode` of :func:`add_physics_args`' options;
    the reference engine integrates only the exact mode."""
    from biped_mj.physics.config import PhysicsMode

    phys = PhysicsMode.named(args.physics, args.integrator, args.dt)
    if getattr(args, "engine", "mujoco") == "reference" and not phys.is_exact:
        raise UsageError(f"the reference engine integrates the exact mode (RK4 at 1e-4 s) only; "
                         f"--physics {args.physics} / --integrator / --dt apply to --engine "
                         "mujoco")  # fmt: skip
    return phys


def sweep_settings(args):
    """The :class:`~biped_mj.experiments.grid.SweepSettings` of :func:`add_sweep_args`'
    options (the physics mode beside it: :func:`physics_from_args`)."""
    from biped_mj.experiments.grid import SweepSettings

    return SweepSettings(engine=args.engine, seconds=args.seconds, chunk=args.chunk,
                         nthread=args.threads, resume=not args.no_resume,
                         backend=args.backend, ray_address=args.ray_address,
                         task_size=args.task_size)  # fmt: skip


#: the video frame size by default (pixels, width x height), and the larger one offered for
#: a screen (``--size 1280x720``)
VIDEO_SIZE, SCREEN_SIZE = (640, 360), (1280, 720)


def video_size(text: str) -> tuple[int, int]:
    """argparse type of ``--size``: ``WIDTHxHEIGHT`` in pixels, both even (H.264 yuv420p)."""
    from biped_mj.viz.video import check_size

    w, sep, h = text.lower().partition("x")
    try:
        size = (int(w), int(h))
    except ValueError:
        size = None
    if not sep or size is None:
        raise argparse.ArgumentTypeError(f"not WIDTHxHEIGHT (e.g. 1280x720): {text!r}")
    try:
        check_size(*size)
    except BipedError as e:
        raise argparse.ArgumentTypeError(f"{e} in {text!r}") from None
    return size


def add_video_size_args(p: argparse.ArgumentParser) -> None:
    """``--size WxH`` and its overrides ``--width``, ``--height`` (read by
    :func:`video_size_from_args`)."""
    g = p.add_argument_group("frame size")
    g.add_argument("--size", type=video_size, default=VIDEO_SIZE, metavar="WxH",
                   help=f"pixels, even (default {VIDEO_SIZE[0]}x{VIDEO_SIZE[1]}; "
                        f"{SCREEN_SIZE[0]}x{SCREEN_SIZE[1]} for a screen, about twice the "
                        "rendering time on a CPU)")  # fmt: skip
    g.add_argument("--width", type=positive_int, default=None, help="override --size's width")
    g.add_argument("--height", type=positive_int, default=None,
                   help="override --size's height")


def video_size_from_args(args) -> tuple[int, int]:
    """(width, height) of :func:`add_video_size_args`' options, checked."""
    from biped_mj.viz.video import check_size

    w = args.width if args.width is not None else args.size[0]
    h = args.height if args.height is not None else args.size[1]
    try:
        check_size(w, h)
    except BipedError as e:
        raise UsageError(f"--{str(e).split()[0]}: {e}") from None
    return w, h


def add_config_args(p: argparse.ArgumentParser) -> None:
    """The one configuration of a single run (read by :func:`run_config`)."""
    p.add_argument("--u0", type=finite_float, default=4.5,
                   help="speed excitation (4.5 walks on the level)")
    p.add_argument("--ramp", type=finite_float, default=0.0, help="ramp angle (deg, + uphill)")
    add_condition_args(p)


def add_condition_args(p: argparse.ArgumentParser, every: bool = False) -> None:
    """``--roughness``, ``--terrain-seed``, ``--mass-scale`` and ``--torque-limit``: of the one
    run (level ground, seed 0, the paper's masses, no limit), or with ``every`` the settings
    applied to every configuration of a grid or CSV (default: each configuration's own; read
    by :func:`fixed_settings`)."""
    every_one = " for every configuration" if every else ""
    defaults = dict.fromkeys(("roughness", "seed", "mass", "limit")) if every else {
        "roughness": 0.0, "seed": 0, "mass": 1.0, "limit": math.inf}  # fmt: skip
    p.add_argument("--roughness", type=finite_float, default=defaults["roughness"],
                   help=f"terrain multiplier (m){every_one}")
    p.add_argument("--terrain-seed", type=nonneg_int, default=defaults["seed"],
                   help=f"terrain draw{every_one} (default 0)")
    p.add_argument("--mass-scale", type=positive_float, default=defaults["mass"],
                   help=f"factor on every mass{every_one}")
    p.add_argument("--torque-limit", type=torque_limit_arg, default=defaults["limit"],
                   help=f"joint torque limit (N m; one number or six, Tr1..Tr6){every_one}")


def run_config(args):
    from biped_mj.physics.config import RunConfig

    return RunConfig(u0=args.u0, ramp_deg=args.ramp, roughness=args.roughness,
                     terrain_seed=args.terrain_seed, mass_scale=args.mass_scale,
                     torque_limit=args.torque_limit)  # fmt: skip


def parse_torques(text: str) -> tuple[float, ...]:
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


#: how a network option says that it takes a shipped network's name
SHIPPED_HELP = "a shipped network's name (torque, position, ...: checkpoints/)"


def add_controller_args(p: argparse.ArgumentParser) -> None:
    """``--controller`` (CPG, zero, constant torques or a trained network pipeline) and its
    ``--torques``, ``--checkpoint``, ``--replacement`` and ``--pid-*`` options."""
    from biped_mj.experiments.rollout import CONTROLLERS

    p.add_argument("--controller", choices=(*CONTROLLERS, "policy"), default="cpg",
                   help="cpg: Taga's CPG; zero; constant: --torques; torque: torque network; "
                        "nn+pid: position network + PID; nn+nn: position network + "
                        "PID-replacement network; policy: a PPO policy of train-rl (rollout "
                        "only; then video/rerun the saved .npz)")  # fmt: skip
    p.add_argument("--torques", default=None,
                   help='Tr1..Tr6 (N m) for --controller constant, e.g. "10,-10,5,-5,0,0"')
    p.add_argument("--checkpoint", default=None,
                   help="torque (torque) or position (nn+pid, nn+nn) network: a checkpoint "
                        "file, a run directory (its selected.pt, else its latest checkpoint) "
                        f"or {SHIPPED_HELP}")  # fmt: skip
    p.add_argument("--replacement", default=None,
                   help="PID-replacement network for --controller nn+nn (file, run directory "
                        "or shipped name: pid_replacement)")  # fmt: skip
    add_pid_args(p)


def controller_fields(args) -> dict[str, Any]:
    """The RolloutSpec fields chosen by :func:`add_controller_args`'s options."""
    if args.torques and args.controller != "constant":
        raise UsageError(f"--torques only applies to --controller constant, not "
                         f"{args.controller!r}")  # fmt: skip
    if args.controller == "policy":
        raise UsageError("--controller policy: simulate it with `biped-mj rollout --controller "
                         "policy --checkpoint RUN -o traj.npz`, then `biped-mj video traj.npz` "
                         "or `biped-mj rerun traj.npz`")  # fmt: skip
    return {"controller": args.controller,
            "torques": parse_torques(args.torques) if args.torques else (0.0,) * 6,
            "checkpoint": args.checkpoint, "replacement": args.replacement,
            "pid": pid_from_args(args, args.controller, "--controller")}  # fmt: skip


def pipeline_line(spec) -> str | None:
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


def verdict_text(record: dict) -> str:
    """A run's verdict from its success record: ``walks``, ``fails (low_hip at 1.58 s)``, or
    ``fails (slow)`` (decided at the end of the run)."""
    if record["success"]:
        return "walks"
    if record["reason"] == "slow":
        return "fails (slow)"
    return f"fails ({record['reason']} at {float(record['t_fail']):.2f} s)"


def failures_text(rows) -> str:
    """The failed runs of result rows by reason, most frequent first ("failures: low_hip 12,
    jump 3"), or "no failures"; a walk (reason ``ok``) is no failure."""
    from collections import Counter

    counts = Counter(r["reason"] for r in rows if r["reason"] != "ok")
    if not counts:
        return "no failures"
    return "failures: " + ", ".join(f"{k} {v}" for k, v in counts.most_common())


def rerun_command(path: str | Path) -> str:
    """The shell command that opens a .rrd file from here: ``rerun FILE`` when the ``rerun``
    on PATH is this environment's, else the one beside this Python (a virtual environment's
    ``bin/rerun``, relative to the working folder when it is inside it)."""
    import os
    import shlex
    import shutil

    here = Path(sys.executable).parent / "rerun"
    on_path = shutil.which("rerun")
    if not here.is_file() or (on_path and os.path.samefile(on_path, here)):
        program = "rerun"
    else:
        try:
            program = str(here.relative_to(Path.cwd()))
        except ValueError:
            program = str(here)
    return f"{shlex.quote(program)} {shlex.quote(str(path))}"


def progress_bar(total: int, desc: str):
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="step", unit_scale=True, leave=False,
               disable=not sys.stderr.isatty())  # fmt: skip
    return bar


def grid_name(text: str) -> str:
    """argparse type: a paper grid (train, val, test) or a sub-grid such as sub2_val."""
    from biped_mj.experiments.grid import is_grid_name

    if not is_grid_name(text):
        raise argparse.ArgumentTypeError(
            f"unknown grid {text!r}: train, val, test, or sub<K>_<grid> (every K-th u0 and "
            "ramp, e.g. sub2_val)")
    return text


def grid_names(text: str, flag: str = "--grids") -> list[str]:
    """Comma-separated grid names, each a :func:`grid_name`; a UsageError naming a bad one."""
    grids = [g.strip() for g in text.split(",") if g.strip()]
    for g in grids:
        try:
            grid_name(g)
        except argparse.ArgumentTypeError as e:
            raise UsageError(f"{flag}: {e}") from None
    return grids


def add_pid_args(p: argparse.ArgumentParser) -> None:
    """The ``--pid-*`` options of the nn+pid pipeline (read by :func:`pid_from_args`)."""
    g = p.add_argument_group("PID (nn+pid)")
    g.add_argument("--pid-gains", default=None, help="KP,KI,KD (default: biped_mj DEFAULT_PID)")
    g.add_argument("--pid-rate", type=positive_float, default=None, help="PID rate (Hz)")
    g.add_argument("--pid-reference", choices=["hold", "linear"], default=None)
    g.add_argument("--pid-sign", choices=["stable", "paper", "stable_ankle"], default=None)
    g.add_argument("--pid-torque-limit", type=torque_limit_arg, default=None,
                   help="PID output clip (N m)")
    g.add_argument("--pid-json", default=None,
                   help="PID settings JSON (DEFAULT_PID keys, or a tune-pid report), or the "
                        "shipped pid (checkpoints/pid.json) or pid_limit")  # fmt: skip


def read_pid_json(path: str) -> dict[str, Any]:
    """The PID settings of a ``--pid-json`` file (DEFAULT_PID keys, a selection record or a
    tune-pid report) or of the shipped settings of that name (``pid``, ``pid_limit``); a bad
    file is a usage error naming it."""
    from biped_mj.control.pid import pid_settings_from_doc
    from biped_mj.files import read_json
    from biped_mj.learning.shipped import resolve_shipped

    path = str(resolve_shipped(path, "pid", "--pid-json"))
    doc = read_json(path, "--pid-json")  # names the file itself
    try:
        return pid_settings_from_doc(doc)
    except BipedError as e:  # the settings are bad: name the file
        raise UsageError(f"--pid-json {path}: {e}") from None


def pid_from_args(args, pipeline: str | None = None,
                   flag: str = "--pipeline") -> dict[str, Any] | None:  # fmt: skip
    """PID settings from the options of :func:`add_pid_args` (None unless ``pipeline``, default
    ``args.pipeline``, is nn+pid; ``flag`` names the option choosing it in errors)."""
    given = any(getattr(args, k) is not None for k in
                ("pid_gains", "pid_rate", "pid_reference", "pid_sign", "pid_torque_limit",
                 "pid_json"))  # fmt: skip
    if (args.pipeline if pipeline is None else pipeline) != "nn+pid":
        if given:
            raise UsageError(f"the --pid-* options only apply to {flag} nn+pid")
        return None
    from biped_mj.control.pid import (
        DEFAULT_PID,
        parse_gains,
        resolve_pid_settings,
    )

    pid = dict(DEFAULT_PID)
    source = "the library default (the paper's gains)"
    if args.pid_json:
        pid.update(read_pid_json(args.pid_json))
        source = f"--pid-json {args.pid_json}"
    elif getattr(args, "checkpoint", None) and _network_exists(args.checkpoint):
        from biped_mj.control.pipelines import recorded_pid

        rec = recorded_pid(args.checkpoint)
        if rec is not None:  # the PID this network was selected with
            pid.update(rec[1])
            source = f"the checkpoint's selection record {rec[0]}"
    if args.pid_gains:
        pid.update(parse_gains(args.pid_gains))
    if args.pid_rate is not None:
        pid["rate_hz"] = args.pid_rate
    if args.pid_reference is not None:
        pid["reference"] = args.pid_reference
    if args.pid_sign is not None:
        pid["sign_convention"] = args.pid_sign
    if args.pid_torque_limit is not None:
        pid["torque_limit"] = limit_option(args.pid_torque_limit, None, "--pid-torque-limit")
    if not (args.pid_gains or args.pid_json):
        print(f"PID gains from {source}", file=sys.stderr)
    return resolve_pid_settings(pid)


def _network_exists(path: str) -> bool:
    """Whether ``path`` is a file or folder, or a shipped network's name."""
    from biped_mj.learning.shipped import shipped_file

    return Path(path).exists() or shipped_file(path) is not None


def fixed_settings(args) -> dict[str, Any]:
    fixed = {}
    for name in ("roughness", "terrain_seed", "mass_scale", "torque_limit"):
        v = getattr(args, name, None)
        if v is not None:
            fixed[name] = v
    return fixed

