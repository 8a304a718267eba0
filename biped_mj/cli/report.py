"""``biped-mj report``: every table and figure of the paper beside ours, from the result files."""

from __future__ import annotations

import argparse
from pathlib import Path

from biped_mj.cli.common import add_out_arg
from biped_mj.cli.registry import register
from biped_mj.errors import UsageError


def _args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--results", default="docs/results",
                   help="folder of the result files (default: docs/results)")
    add_out_arg(p, "the report, Markdown (default: docs/report.md)", default="docs/report.md")
    p.add_argument("--figures", default=None,
                   help="folder for the report's figures (default: figures/report beside --out)")
    p.add_argument("--readme", default=None,
                   help="also rewrite this README's block between <!-- results:begin --> and "
                        "<!-- results:end --> with the headline table")
    p.add_argument("--docs", action="append", default=[], metavar="FILE",
                   help="also rebuild the generated tables of this hand-written document "
                        "(<!-- generated: KIND ARGS --> ... <!-- /generated -->; repeatable)")
    p.add_argument("--check", action="store_true",
                   help="write nothing; exit 1 if --out (or --readme) is not what the results "
                        "give")


def cmd_report(args) -> int:
    """Every table and figure of the paper beside ours, built from the result files alone."""
    from biped_mj.files import check_writable, check_writable_dir
    from biped_mj.reporting.report import check, write

    if args.check:
        stale = check(args.results, args.out, args.figures, args.readme, args.docs)
        for line in stale:
            print(f"stale: {line}")
        print("up to date" if not stale else "run `biped-mj report` to regenerate")
        return 1 if stale else 0
    check_writable(args.out, "--out")
    if args.figures:
        check_writable_dir(args.figures, "--figures")
    if args.readme:
        check_writable(args.readme, "--readme")
    for d in args.docs:
        check_writable(d, "--docs")
    done = write(args.results, args.out, args.figures, args.readme, args.docs)
    counts: dict[str, int] = {}
    for status in done["status"].values():
        counts[status] = counts.get(status, 0) + 1
    print(f"wrote {done['report']} and {len(done['figures'])} figures"
          + (f" in {Path(done['figures'][0]).parent}" if done["figures"] else "")
          + (f"; updated {done['readme']}" if done["readme"] else "") + ": "
          + ", ".join(f"{n} {k}" for k, n in sorted(counts.items())))
    return 0


register("report", _args)(cmd_report)


def _seeds_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--results", default="docs/results",
                   help="folder of the result files (default: docs/results)")
    p.add_argument("--seeds", default=None,
                   help="folder of the seeds' files (default: <results>/seeds)")
    p.add_argument("--checkpoints", default="checkpoints",
                   help="folder of the shipped networks' selection records (seed 0)")
    add_out_arg(p, "the table, Markdown; the JSON goes beside it (default: "
                   "docs/results/seeds.md)", default="docs/results/seeds.md")


def cmd_seeds(args) -> int:
    """Each shipped network beside its protocol's other training seeds (train/seeds.sh)."""
    from biped_mj.files import check_writable
    from biped_mj.reporting.seeds import write

    out = check_writable(args.out, "--out")
    if out.suffix != ".md":
        raise UsageError(f"--out must end in .md, got {args.out!r}")
    check_writable(out.with_suffix(".json"), "the JSON beside --out")
    doc = write(args.results, out, args.checkpoints, args.seeds)
    for name, net in doc["networks"].items():
        seeds = [str(x["seed"]) for x in net["seeds"] if x["grids"]]
        print(f"{name}: seeds {', '.join(seeds) or 'none'} on the full grids"
              + "".join(f"; {w}" for w in net["warnings"]))
    print(f"wrote {out} and {Path(out).with_suffix('.json')}")
    return 0


register("seeds", _seeds_args)(cmd_seeds)
