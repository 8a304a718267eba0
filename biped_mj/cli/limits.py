"""``biped-mj torque-limits`` and ``torque-limits-table``: Table 10's "25 % of the highest joint
torques generated", read every way it can be read.

``torque-limits`` runs the CPG on a grid (by default every configuration of the training grid,
in the exact mode, the data set's physics) once, gathers the peaks and histograms of its
generated torques (:func:`biped_mj.experiments.robustness.cpg_torque_statistics`) and writes
the limits of one reading (``--reading``, default Decision D9's) and, with ``--readings``,
every reading's six limits (:func:`~biped_mj.experiments.robustness.limit_readings`), each
ready for ``biped-mj robustness --table 10 --levels``. ``torque-limits-table`` puts the CPG's
success under each reading beside the paper's CPG column.
"""

from __future__ import annotations

import argparse
import json

from biped_mj.cli.common import (
    add_model_args,
    add_out_arg,
    add_physics_args,
    add_seconds_arg,
    add_threads_arg,
    build_model_params,
    grid_name,
    physics_from_args,
    positive_float,
    progress_bar,
)
from biped_mj.cli.registry import register
from biped_mj.errors import UsageError


def _args(p: argparse.ArgumentParser) -> None:
    from biped_mj.experiments.robustness import DEFAULT_READING

    p.add_argument("--grid", type=grid_name, default="train",
                   help="the configurations whose CPG torques are read (default: the training "
                        "grid, every pattern of the data set's generation)")  # fmt: skip
    p.add_argument("--data", default=None,
                   help="the torque data set (.h5) for the decimated readings (its train "
                        "split's Tr1..Tr6); none: physics-rate readings only")  # fmt: skip
    p.add_argument("--fraction", type=positive_float, default=0.25,
                   help="limit = fraction x the statistic (the paper: 0.25)")
    p.add_argument("--reading", default=DEFAULT_READING,
                   help=f"the reading --out gets (default: {DEFAULT_READING}, Decision D9 of "
                        "docs/model.md)")  # fmt: skip
    p.add_argument("--readings", default=None, metavar="FILE",
                   help="also write every reading (JSON), for `torque-limits-table`")
    p.add_argument("--from-readings", default=None, metavar="FILE",
                   help="take the readings from this file (written by --readings) instead of "
                        "simulating")  # fmt: skip
    add_seconds_arg(p)
    add_threads_arg(p)
    add_out_arg(p, "limits JSON", required=True)
    add_physics_args(p)
    add_model_args(p)


@register("torque-limits", _args)
def cmd_torque_limits(args) -> int:
    """Table 10's limit: one reading of "25 % of the highest joint torques generated", from the
    CPG run on a grid (or from a readings file); every reading with --readings."""
    from pathlib import Path

    from biped_mj.experiments.grid import grid_configs
    from biped_mj.experiments.robustness import (
        cpg_torque_statistics,
        limit_readings,
        torque_limits_doc,
    )
    from biped_mj.files import atomic_write_text, check_writable, plain, provenance, read_json

    if args.fraction > 1:
        raise UsageError(f"--fraction must be in (0, 1], got {args.fraction}")
    out = check_writable(args.out, "--out")
    for flag, path in (("--out", args.out), ("--readings", args.readings)):
        if path is not None and Path(path).suffix != ".json":
            raise UsageError(f"{flag} must end in .json, got {path!r}")
    if args.readings:
        check_writable(args.readings, "--readings")
    if args.from_readings is not None:
        if args.readings or args.data:
            raise UsageError("--from-readings takes the readings from its file: no --readings "
                             "or --data with it")  # fmt: skip
        if not Path(args.from_readings).is_file():
            raise UsageError(f"--from-readings {args.from_readings}: no such file")
        doc = read_json(args.from_readings, "--from-readings")
        if not isinstance(doc, dict) or not isinstance(doc.get("readings"), list):
            raise UsageError(f"--from-readings {args.from_readings}: no 'readings' list")
        readings = doc["readings"]
        source = {k: doc.get(k) for k in ("grid", "configs", "walks", "seconds", "physics")}
        source["readings"] = str(args.from_readings)
    else:
        decimated = None
        if args.data is not None:
            from biped_mj.learning.dataset_files import read_dataset

            if not Path(args.data).is_file():
                raise UsageError(f"--data {args.data}: no such data set file")
            ds = read_dataset(args.data)
            if ds.scenario != "torque":
                raise UsageError(f"--data {args.data} is the {ds.scenario!r} data set, not the "
                                 "torque one")  # fmt: skip
            decimated = ds.physical("train")[1]
        body, opts, cpg = build_model_params(args.set, args.option, args.cpg_preset)
        phys = physics_from_args(args)
        cfgs = grid_configs(args.grid)
        bar = progress_bar(int(round(args.seconds / phys.dt)), f"CPG torques on {args.grid}")
        stats = cpg_torque_statistics(cfgs, cpg, body, opts, phys, args.seconds, args.threads,
                                      progress=bar.update)  # fmt: skip
        bar.close()
        readings = limit_readings(stats, decimated, args.fraction)
        source = {"grid": args.grid, "configs": len(cfgs), "walks": int(stats.success.sum()),
                  "seconds": args.seconds, "physics": phys.to_dict(), "data": args.data}
        if args.readings:
            doc = {**source, "readings": readings, **provenance(physics=phys.to_dict())}
            atomic_write_text(args.readings, json.dumps(plain(doc), indent=1) + "\n")
            for r in readings:
                print(f"{r['name']}: " + ", ".join(f"{v:.1f}" for v in r["limits"]))
            print(f"{len(readings)} readings from {len(cfgs)} configurations ({source['walks']} "
                  f"walk); wrote {args.readings}")  # fmt: skip
    pick = next((r for r in readings if r["name"] == args.reading), None)
    if pick is None:
        known = ", ".join(r["name"] for r in readings)
        raise UsageError(f"--reading {args.reading!r}: no such reading (known: {known})")
    atomic_write_text(out, json.dumps(plain(torque_limits_doc(pick, source)), indent=1) + "\n")
    print(f"{pick['name']}: limits (N m) " + ", ".join(f"{v:.2f}" for v in pick["limits"])
          + f"; wrote {out}")
    return 0


def _table_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--readings", default="docs/results/robustness/10/readings.json",
                   help="every reading (`torque-limits --readings`)")
    p.add_argument("--root", default="docs/results/robustness/10_readings",
                   help="the Table 10 cells of the CPG under each reading (`biped-mj robustness "
                        "--table 10 --controllers cpg --levels ... --root ROOT`)")  # fmt: skip
    p.add_argument("--flat", nargs="*", default=[], metavar="GRID=CSV",
                   help="the CPG's results without a limit, per grid (same physics)")
    add_out_arg(p, "the table, Markdown; the JSON goes beside it", required=True)


@register("torque-limits-table", _table_args)
def cmd_limit_readings_table(args) -> int:
    """The CPG under every reading of Table 10's limit beside the paper's CPG column."""
    from pathlib import Path

    from biped_mj.files import atomic_write_text, check_writable, command_line, plain, provenance
    from biped_mj.reporting.markdown import limit_readings_table
    from biped_mj.reporting.robustness import limit_readings_table as table

    out = check_writable(args.out, "--out")
    if out.suffix != ".md":
        raise UsageError(f"--out must end in .md, got {args.out!r}")
    if not Path(args.readings).is_file():
        raise UsageError(f"--readings {args.readings}: no such file")
    flat = {}
    for item in args.flat:
        g, sep, path = item.partition("=")
        if not sep or not Path(path).is_file():
            raise UsageError(f"--flat: expected GRID=CSV of an existing file, got {item!r}")
        flat[g] = path
    doc = table(args.readings, args.root, flat)
    doc["command"] = command_line()
    doc["provenance"] = provenance()
    atomic_write_text(out.with_suffix(".json"), json.dumps(plain(doc), indent=1) + "\n")
    atomic_write_text(out, limit_readings_table(doc))
    best = doc["rows"][0] if doc["rows"] else None
    if best is not None and best["rms_pts"] is not None:
        print(f"closest to the paper: {best['name']} (RMS {best['rms_pts']:.2f} points)")
    print(f"wrote {out} and {out.with_suffix('.json')}")
    return 0
