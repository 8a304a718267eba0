"""``biped-mj robustness``: the rough-terrain, heavier-robot and torque-limit tables.

Run the missing cells of a table and write its summary::

    biped-mj robustness --table 6_8 --grids sub2_train,sub2_val,sub2_test --physics fast \\
        [--controllers cpg,torque,nn+pid,nn+nn] [--levels 0,0.01] [--seeds 0,1,2] [--threads 1]
    biped-mj robustness --table 10 --levels 'L1 L2 L3 L4 L5 L6' ...
    biped-mj robustness --table 9 --report-only      # summary from the cell files only

The library side is :mod:`biped_mj.experiments.robustness`.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from biped_mj.cli.common import (
    add_model_args,
    add_out_arg,
    add_sweep_args,
    build_model_params,
    grid_names,
    parse_torque_limits,
    physics_from_args,
    read_limits_file,
    sweep_settings,
)
from biped_mj.cli.registry import register
from biped_mj.errors import BipedError, UsageError

SUMMARY_NAMES = {"6_8": "table6_8_rough", "9": "table9_mass", "10": "table10_torque_limit"}


def _reading_levels(path: str) -> list[tuple[float, ...]]:
    """The distinct six-limit sets of a readings file, in its order."""
    from biped_mj.files import read_json

    doc = read_json(path, "--readings")
    rows = doc.get("readings") if isinstance(doc, dict) else None
    if not isinstance(rows, list) or not rows:
        raise UsageError(f"--readings {path}: no 'readings' list")
    out: list[tuple[float, ...]] = []
    for r in rows:
        lim = tuple(float(v) for v in r.get("limits") or ())
        if len(lim) != 6 or min(lim) <= 0:
            raise UsageError(f"--readings {path}: reading {r.get('name')!r} has no six limits")
        if lim not in out:
            out.append(lim)
    return out


def _args(p: argparse.ArgumentParser) -> None:
    from biped_mj.experiments.robustness import TABLES

    p.add_argument("--table", choices=tuple(TABLES), required=True,
                   help="6_8: roughness; 9: mass scale; 10: torque limit")
    p.add_argument("--controllers", default="cpg,torque,nn+pid,nn+nn",
                   help="comma-separated: cpg, torque, nn+pid, nn+nn (or names given with "
                        "--controller)")  # fmt: skip
    p.add_argument("--controller", action="append", default=[], metavar="NAME=SPEC",
                   help="another column: NAME=torque:CKPT, NAME=nn+pid:CKPT:PID.json or "
                        "NAME=nn+nn:CKPT:REPLACEMENT")  # fmt: skip
    p.add_argument("--grids", default="sub2_train,sub2_val,sub2_test",
                   help="comma-separated grid names (train, val, test, sub2_val, ...)")
    p.add_argument("--levels", default=None,
                   help="comma-separated levels (default: the table's); table 10: ';'-separated "
                        "limits, each one number or six comma-separated numbers (N m)")
    p.add_argument("--limits", default=None,
                   help="table 10: a limits JSON from `biped-mj torque-limits` (its six limits)")
    p.add_argument("--readings", default=None, metavar="FILE",
                   help="table 10: every reading of `torque-limits --readings FILE` as a level "
                        "(each distinct set of six limits once)")
    p.add_argument("--seeds", default=None, help="terrain seeds (table 6_8; default 0,1,2)")
    p.add_argument("--checkpoints", default=None,
                   help="folder of torque.pt, position.pt, pid.json, pid_replacement.pt "
                        "(default: checkpoints/ here, else the shipped networks)")  # fmt: skip
    p.add_argument("--root", default="docs/results/robustness", help="cell results folder")
    p.add_argument("--parts", default="out/robustness.parts",
                   help="partial sweeps (resume) folder")
    p.add_argument("--summary", default="docs/results",
                   help="folder of the summary JSON and Markdown")
    p.add_argument("--figure", default="docs/figures/fig12_rough.png",
                   help="Fig. 12 (table 6_8 only; 'none' to skip)")
    p.add_argument("--confirm", default=None,
                   help="cell results folder of another physics mode to compare with")
    p.add_argument("--summary-command", default=None,
                   help="the command to record in the summary (default: this command line)")
    p.add_argument("--note", action="append", default=[], help="a line for the Markdown")
    p.add_argument("--report-only", action="store_true", help="only write the summary")
    p.add_argument("--list", action="store_true", help="print the cells to run, run nothing")
    add_sweep_args(p, engines=("mujoco",), resume_help="ignore partial sweeps")
    add_model_args(p)


def _levels(table: str, text: str | None) -> list | None:
    if text is None:
        return None
    if table == "10":
        out = []
        for item in text.split(";"):
            if item.strip():
                lim = parse_torque_limits(item.strip(), "--levels")
                out.append(lim if isinstance(lim, tuple) else float(lim))
        if not out:
            raise UsageError("--levels: no torque limit given")
        return out
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UsageError(f"--levels must be comma-separated numbers, got {text!r}") from None
    if not vals or not all(math.isfinite(v) and v >= 0 for v in vals):
        raise UsageError(f"--levels must be finite numbers >= 0, got {text!r}")
    return vals


def _controllers(args):
    from biped_mj.control.pid import pid_settings_from_doc
    from biped_mj.experiments.robustness import ControllerSpec, default_controllers
    from biped_mj.files import read_json
    from biped_mj.learning.shipped import resolve_shipped

    have = default_controllers(args.checkpoints)
    for item in args.controller:
        name, _, spec = item.partition("=")
        parts = spec.split(":")
        if not name or parts[0] not in ("torque", "nn+pid", "nn+nn") or len(parts) < 2:
            raise UsageError(f"--controller NAME=torque:CKPT | nn+pid:CKPT:PID.json | "
                             f"nn+nn:CKPT:REPLACEMENT, got {item!r}")  # fmt: skip
        for i, f in enumerate(parts[1:], start=1):  # a file or a shipped network's name
            kind = "pid" if parts[0] == "nn+pid" and i == 2 else "network"
            try:
                parts[i] = str(resolve_shipped(f, kind))
            except FileNotFoundError as e:
                raise UsageError(f"--controller {name}: {e}") from None
        if parts[0] == "torque":
            have[name] = ControllerSpec(name, "torque", parts[1])
        elif parts[0] == "nn+pid":  # DEFAULT_PID keys, a tune-pid report or a selection record
            pid = None
            if len(parts) > 2:
                doc = read_json(parts[2], "PID settings")  # names the file itself
                try:
                    pid = pid_settings_from_doc(doc)
                except BipedError as e:  # the settings are bad: name the file
                    raise UsageError(f"--controller {name}: {parts[2]}: {e}") from None
            have[name] = ControllerSpec(name, "nn+pid", parts[1], pid=pid)
        else:
            if len(parts) < 3:
                raise UsageError(f"--controller {name}: nn+nn needs CKPT:REPLACEMENT")
            have[name] = ControllerSpec(name, "nn+nn", parts[1], parts[2])
    names = [c.strip() for c in args.controllers.split(",") if c.strip()]
    unknown = [c for c in names if c not in have]
    if unknown:
        raise UsageError(f"--controllers: unknown {unknown} (known: {', '.join(have)})")
    for n in names:
        for f in have[n].files().values():
            if not Path(f).exists():
                raise UsageError(f"controller {n}: {f}: no such file")
    return names, have


@register("robustness", _args)
def cmd_robustness(args) -> int:
    """Run the missing cells of a robustness table, then write its summary."""
    from biped_mj.experiments.robustness import run_cells, table_cells
    from biped_mj.reporting.robustness import summarise

    grids = grid_names(args.grids)
    levels = _levels(args.table, args.levels)
    if args.limits:
        if args.table != "10":
            raise UsageError("--limits only applies to --table 10")
        levels = (levels or []) + [read_limits_file(args.limits)]
    if args.readings:
        if args.table != "10":
            raise UsageError("--readings only applies to --table 10")
        levels = (levels or []) + _reading_levels(args.readings)
    if args.table == "10" and levels is None and not args.report_only:
        raise UsageError("--table 10 needs --levels (the torque limit(s), N m)")
    seeds = None
    if args.seeds is not None:
        try:
            seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
        except ValueError:
            raise UsageError(f"--seeds must be comma-separated integers, got "
                             f"{args.seeds!r}") from None  # fmt: skip
        if not seeds or min(seeds) < 0:
            raise UsageError(f"--seeds must be integers >= 0, got {args.seeds!r}")
    body, opts, cpg = build_model_params(args.set, args.option, args.cpg_preset)
    if not args.report_only:
        names, specs = _controllers(args)
        sweep, physics = sweep_settings(args), physics_from_args(args)
        cells = table_cells(args.table, names, grids, levels, seeds)
        ran = run_cells(cells, specs, sweep, physics, body, opts, args.root, args.parts, cpg,
                        log=lambda t: print(t, flush=True), dry_run=args.list)  # fmt: skip
        print(f"{len(ran)} cell(s) {'to run' if args.list else 'run'}, "
              f"{len(cells) - len(ran)} already complete")  # fmt: skip
        if args.list:
            return 0
    name = SUMMARY_NAMES[args.table]
    out = Path(args.summary)
    fig = None if args.figure.lower() == "none" or args.table != "6_8" else args.figure
    from biped_mj.files import command_line

    command = args.summary_command or command_line()
    doc = summarise(args.root, args.table, command, out / f"{name}.json", out / f"{name}.md",
                    args.note, fig, args.confirm)  # fmt: skip
    print(f"table {args.table}: {len(doc['rows'])} rows -> {out / name}.json, .md"
          + (f", {fig}" if fig else ""))
    return 0


def _readings_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("files", nargs="+", help="CPG grid results on rough terrain (one reading, "
                   "roughness and seed each, from `biped-mj grid --option terrain=...`)")
    p.add_argument("--flat", required=True, help="the same grid's CPG results on level ground")
    add_out_arg(p, "Markdown (the JSON goes beside it)", required=True)


@register("terrain-readings", _readings_args)
def cmd_terrain_readings(args) -> int:
    """The CPG's success against roughness under each terrain reading, beside the paper's."""
    import json

    from biped_mj.files import atomic_write_text, check_writable, plain
    from biped_mj.reporting.markdown import readings_table
    from biped_mj.reporting.robustness import reading_curves

    out = check_writable(args.out, "--out")
    if out.suffix != ".md":
        raise UsageError(f"--out must end in .md, got {args.out!r}")
    for f in [args.flat, *args.files]:
        if not Path(f).is_file():
            raise UsageError(f"{f}: no such results file")
    doc = reading_curves(args.files, args.flat)
    atomic_write_text(out.with_suffix(".json"), json.dumps(plain(doc), indent=1) + "\n")
    atomic_write_text(out, readings_table(doc))
    print(f"{len(doc['rows'])} runs -> {out} and {out.with_suffix('.json')}")
    return 0
