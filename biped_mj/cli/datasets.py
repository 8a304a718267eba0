"""``biped-mj datasets build|info|clip``: the supervised data sets (torque, position, PID)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from biped_mj.cli.common import (
    add_chunk_arg,
    add_model_args,
    add_out_arg,
    add_seconds_arg,
    build_model_params,
    limit_option,
    positive_float,
    read_limits_file,
    read_pid_json,
    torque_limit_arg,
)
from biped_mj.cli.registry import register
from biped_mj.control.pid import DEFAULT_PID, parse_gains
from biped_mj.errors import UsageError
from biped_mj.experiments.datasets import build
from biped_mj.files import check_writable, check_writable_dir, command_line


def _args(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="action", required=True)
    b = sub.add_parser("build", help="build torque.h5, position.h5 and pid.h5",
                       description="Record the CPG's patterns and build the data sets, in the "
                       "exact mode (RK4 at 1e-4 s: the decimation filter is designed for "
                       "10 kHz): there is no physics mode to choose.")
    add_out_arg(b, "output directory", default="data")
    for split in ("train", "val", "test"):
        b.add_argument(f"--configs-{split}", default=None,
                       help=f"CSV of configurations instead of the paper's {split} grid")
    b.add_argument("--splits", default="train,val,test",
                   help="the splits to record and write, e.g. train (train first: the networks "
                   "need only it; a later full build reuses its finished chunks)")
    add_seconds_arg(b, help="simulated time per pattern (s)")
    add_chunk_arg(b, default=64, help="simulations per chunk (memory)")
    b.add_argument("--no-pid", action="store_true", help="skip pid.h5")
    b.add_argument("--only", default=None, metavar="SETS",
                   help="write only these data sets, comma-separated torque, position, pid "
                        "(e.g. pid: the PID data set under a torque limit, from the CPG "
                        "patterns of the finished chunks in <out>/.build)")  # fmt: skip
    b.add_argument("--out-pid", default=None, metavar="FILE",
                   help="the PID data set's file (.h5; default <out>/pid.h5)")
    g = b.add_argument_group("PID of pid.h5 (default: the paper's gains at 100 Hz, hold)")
    g.add_argument("--pid-json", default=None, metavar="FILE",
                   help="PID settings JSON (DEFAULT_PID keys, a tune-pid report or a selection "
                        "record: gains, rate, reference, sign, torque limit), or the shipped "
                        "pid or pid_limit; the --pid-* options below override it")  # fmt: skip
    g.add_argument("--pid-rate", type=positive_float, default=None,
                   help="PID rate (Hz); default: tuned")
    g.add_argument("--pid-reference", choices=["hold", "linear"], default=None)
    g.add_argument("--pid-gains", default=None, help="KP,KI,KD (default: the paper's)")
    g.add_argument("--pid-torque-limit", type=torque_limit_arg, default=None,
                   help="clip the PID's torques (N m): one number for every joint or six, "
                        "Tr1..Tr6 (Table 10); the recorded targets are clipped too")  # fmt: skip
    g.add_argument("--limits", default=None, metavar="FILE",
                   help="the PID torque limit from a limits JSON of `biped-mj torque-limits` "
                        "(its six 'limits'), instead of --pid-torque-limit")  # fmt: skip
    b.add_argument("--grid-results", default=None,
                   help="also write the sweep's verdicts as grid CSVs and maps into this dir")
    b.add_argument("--force", action="store_true",
                   help="discard a partial build (<out>/.build) made with other settings")
    add_model_args(b)  # no --physics: the data sets are recorded in the exact mode only
    i = sub.add_parser("info", help="summarise a data set file")
    i.add_argument("path")
    c = sub.add_parser("clip", help="copy a data set with its torque targets clipped (Table 10)")
    c.add_argument("path", help="the data set to copy (torque.h5 or pid.h5)")
    c.add_argument("--limits", required=True,
                   help="a limits JSON from `biped-mj torque-limits` (Tr1..Tr6, N m)")
    add_out_arg(c, "the clipped copy (.h5)", required=True)


def cmd_datasets(args) -> int:
    """Build or inspect the supervised data sets (torque, position, PID)."""
    if args.action == "info":
        from biped_mj.learning.dataset_files import info

        print(info(args.path))
        return 0
    if args.action == "clip":
        return _clip(args)
    from biped_mj.experiments.grid import grid_configs
    from biped_mj.physics.config import read_configs_csv

    out = check_writable_dir(args.out, "--out")  # the data sets go into a directory
    sets = _only(args)
    pid = _pid_settings(args) if "pid" in sets else None
    pid_path = None
    if pid is not None:
        pid_path = out / "pid.h5"
        if args.out_pid:
            pid_path = check_writable(args.out_pid, "--out-pid")
            if pid_path.suffix != ".h5":
                raise UsageError(f"--out-pid must end in .h5, got {args.out_pid!r}")
    if args.grid_results:
        check_writable_dir(args.grid_results, "--grid-results")
    splits = tuple(s.strip() for s in args.splits.split(","))
    bad = [s for s in splits if s not in ("train", "val", "test")]
    if bad or "train" not in splits or len(set(splits)) != len(splits):
        raise UsageError(f"--splits must name train and optionally val, test, each once, got "
                         f"{args.splits!r}")  # fmt: skip
    body, opts, cpg = build_model_params(args.set, args.option, args.cpg_preset)
    grids = {}
    for split in ("train", "val", "test"):
        path = getattr(args, f"configs_{split}")
        grids[split] = read_configs_csv(path) if path else grid_configs(split)
    summary = build(out, grids, cpg, body, opts, seconds=args.seconds,
                    chunk=args.chunk, force=args.force, pid=pid, splits=splits,
                    command=command_line(), progress=sys.stderr.isatty(),
                    grid_results=Path(args.grid_results) if args.grid_results else None,
                    write=tuple(s for s in ("torque", "position") if s in sets),
                    pid_path=pid_path, pid_source=_pid_source(args))  # fmt: skip
    print(json.dumps(summary))
    return 0


DATA_SETS = ("torque", "position", "pid")


def _only(args) -> tuple[str, ...]:
    """The data sets to write (``--only``, less pid with ``--no-pid``); checks the PID options
    apply."""
    sets = DATA_SETS
    if args.only is not None:
        sets = tuple(s.strip() for s in args.only.split(",") if s.strip())
        bad = [s for s in sets if s not in DATA_SETS]
        if bad or not sets or len(set(sets)) != len(sets):
            raise UsageError(f"--only names torque, position, pid, each once, got {args.only!r}")
    if args.no_pid:
        if args.only is not None and "pid" in sets:
            raise UsageError("--no-pid contradicts --only pid")
        sets = tuple(s for s in sets if s != "pid")
    if "pid" not in sets:  # (--pid-rate, --pid-reference and --pid-gains are ignored there)
        given = [f for f, v in (("--out-pid", args.out_pid), ("--pid-json", args.pid_json),
                                ("--pid-torque-limit", args.pid_torque_limit),
                                ("--limits", args.limits)) if v is not None]  # fmt: skip
        if given:
            raise UsageError(f"{', '.join(given)}: pid.h5 is not built (--no-pid or --only)")
    return sets


def _pid_settings(args) -> dict:
    """The PID recording pid.h5: --pid-json (or the paper's gains at the tuned rate), then the
    --pid-* options and the torque limit."""
    from biped_mj.control.pid import resolve_pid_settings

    pid = dict(DEFAULT_PID)
    if args.pid_json:
        pid.update(read_pid_json(args.pid_json))
    if args.pid_rate:
        pid["rate_hz"] = args.pid_rate
    if args.pid_reference:
        pid["reference"] = args.pid_reference
    if args.pid_gains:
        pid.update(parse_gains(args.pid_gains))
    if args.pid_torque_limit is not None or args.limits:
        pid["torque_limit"] = limit_option(args.pid_torque_limit, args.limits,
                                           "--pid-torque-limit")  # fmt: skip
    return resolve_pid_settings(pid)


def _pid_source(args) -> dict[str, str]:
    """Where the PID settings and its torque limit came from (recorded in pid.h5)."""
    src = {}
    if args.pid_json:  # the file (a shipped name as its path)
        from biped_mj.learning.shipped import resolve_shipped

        src["settings"] = str(resolve_shipped(args.pid_json, "pid", "--pid-json"))
    if args.limits:
        src["torque_limit"] = str(args.limits)
    elif args.pid_torque_limit is not None:
        src["torque_limit"] = "--pid-torque-limit"
    return src


def _clip(args) -> int:
    from biped_mj.learning.dataset_files import clip_outputs
    from biped_mj.learning.names import TORQUES

    lim = list(read_limits_file(args.limits))
    if not Path(args.path).is_file():
        raise UsageError(f"{args.path}: no such data set file")
    out = check_writable(args.out, "--out")
    if out.suffix != ".h5":
        raise UsageError(f"--out must end in .h5, got {args.out!r}")
    try:
        path = clip_outputs(args.path, out, dict(zip(TORQUES, lim, strict=True)),
                            command_line())  # fmt: skip
    except ValueError as e:
        raise UsageError(str(e)) from None
    print(f"wrote {path}: {args.path} with Tr1..Tr6 clipped to {lim} N m")
    return 0


register("datasets", _args)(cmd_datasets)
