"""``biped-mj results``: selected networks beside the CPG on the same configurations."""

from __future__ import annotations

import argparse

from biped_mj.cli.registry import register
from biped_mj.experiments.results import summarise_run, table_markdown


def _args(p: argparse.ArgumentParser) -> None:
    p.add_argument("runs", nargs="+", help="run directories with selected.json")
    p.add_argument("--cpg", default="out/grids",
                   help="folder with the CPG's cpg_mujoco_{train,val,test}.csv")
    p.add_argument("--out", "-o", default=None, help="Markdown table (default: print only)")
    p.add_argument("--maps", default=None, help="folder for the comparison maps (PNG)")


def cmd_results(args) -> int:
    """Success of selected networks beside the CPG on the same configurations, and the paper."""
    from biped_mj.files import atomic_write_text, check_writable, check_writable_dir

    if args.out:  # the outputs, before any work
        check_writable(args.out, "--out")
    if args.maps:
        check_writable_dir(args.maps, "--maps")
    cache: dict = {}
    rows = []
    for run in args.runs:
        rows += summarise_run(run, args.cpg, args.maps, cache)
    text = table_markdown(rows)
    print(text, end="")
    if args.out:
        atomic_write_text(args.out, text)
        print(f"wrote {args.out}")
    return 0


register("results", _args)(cmd_results)
