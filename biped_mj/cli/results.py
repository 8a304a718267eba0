"""``biped-mj results``: selected networks beside the CPG on the same configurations."""

from __future__ import annotations

import argparse

from biped_mj.cli.registry import register
from biped_mj.errors import UsageError
from biped_mj.experiments.results import (
    compare_files,
    selection_table,
    summarise_run,
    table_markdown,
)


def _args(p: argparse.ArgumentParser) -> None:
    p.add_argument("runs", nargs="*", help="run directories with selected.json")
    p.add_argument("--files", nargs="+", default=[], metavar="LABEL=CSV",
                   help="evaluation results files, each beside the CPG on the same "
                        "configurations (instead of runs)")
    p.add_argument("--cpg", default="out/grids",
                   help="folder with the CPG's cpg_mujoco_{train,val,test}.csv")
    p.add_argument("--out", "-o", default=None, help="Markdown table (default: print only)")
    p.add_argument("--maps", default=None, help="folder for the comparison maps (PNG)")
    p.add_argument("--json", default=None, metavar="FILE",
                   help="also write the runs' rows as a self-describing JSON table (with "
                        "--table), e.g. docs/results/table3_architectures.json")
    p.add_argument("--table", default=None, help="the table's name in --json (e.g. 'Table 3')")


def cmd_results(args) -> int:
    """Success of selected networks beside the CPG on the same configurations, and the paper."""
    from biped_mj.files import atomic_write_text, check_writable, check_writable_dir

    if args.out:  # the outputs, before any work
        check_writable(args.out, "--out")
    if args.maps:
        check_writable_dir(args.maps, "--maps")
    if args.json:
        check_writable(args.json, "--json")
        if args.files:
            raise UsageError("--json: needs run directories, not --files")
        if not args.table:
            raise UsageError("--json: give --table NAME too")
    if bool(args.runs) == bool(args.files):
        raise UsageError("give run directories or --files LABEL=CSV ..., one of the two")
    cache: dict = {}
    if args.files:
        pairs = []
        for item in args.files:
            label, sep, path = item.partition("=")
            if not sep or not label or not path:
                raise UsageError(f"--files: expected LABEL=CSV, got {item!r}")
            pairs.append((label, path))
        text = compare_files(pairs, args.cpg, cache, args.maps)
    else:
        rows = []
        for run in args.runs:
            rows += summarise_run(run, args.cpg, args.maps, cache)
        text = table_markdown(rows)
        if args.json:
            import json

            from biped_mj.files import command_line

            doc = selection_table(rows, args.table, command_line())
            atomic_write_text(args.json, json.dumps(doc, indent=1) + "\n")
    print(text, end="")
    if args.out:
        atomic_write_text(args.out, text)
        print(f"wrote {args.out}")
    return 0


register("results", _args)(cmd_results)
