"""``biped-mj report``: every table and figure of the paper beside ours, from the result files."""

from __future__ import annotations

import argparse

from biped_mj.cli.common import add_out_arg
from biped_mj.cli.registry import register


def _args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--results", default="docs/results",
                   help="folder of the result files (default: docs/results)")
    add_out_arg(p, "the report, Markdown (default: docs/report.md)", default="docs/report.md")
    p.add_argument("--figures", default=None,
                   help="folder for the report's figures (default: figures/report beside --out)")
    p.add_argument("--readme", default=None,
                   help="also rewrite this README's block between <!-- results:begin --> and "
                        "<!-- results:end --> with the headline table")
    p.add_argument("--check", action="store_true",
                   help="write nothing; exit 1 if --out (or --readme) is not what the results "
                        "give")


def cmd_report(args) -> int:
    """Every table and figure of the paper beside ours, built from the result files alone."""
    from biped_mj.experiments.report import check, write
    from biped_mj.files import check_writable, check_writable_dir

    if args.check:
        stale = check(args.results, args.out, args.figures, args.readme)
        for line in stale:
            print(f"stale: {line}")
        print("up to date" if not stale else "run `biped-mj report` to regenerate")
        return 1 if stale else 0
    check_writable(args.out, "--out")
    if args.figures:
        check_writable_dir(args.figures, "--figures")
    if args.readme:
        check_writable(args.readme, "--readme")
    done = write(args.results, args.out, args.figures, args.readme)
    counts: dict[str, int] = {}
    for status in done["status"].values():
        counts[status] = counts.get(status, 0) + 1
    print(f"wrote {done['report']} and {len(done['figures'])} figures"
          + (f"; updated {done['readme']}" if done["readme"] else "") + ": "
          + ", ".join(f"{n} {k}" for k, n in sorted(counts.items())))
    return 0


register("report", _args)(cmd_report)
