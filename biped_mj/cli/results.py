"""``biped-mj results``: selected networks beside the CPG on the same configurations."""

from __future__ import annotations

import argparse
from pathlib import Path

from biped_mj.cli.common import add_out_arg
from biped_mj.cli.registry import register
from biped_mj.control.cpg import is_preset_file, preset
from biped_mj.errors import BipedError, UsageError
from biped_mj.reporting.markdown import results_table
from biped_mj.reporting.results import compare_files, selection_table, summarise_run


def _args(p: argparse.ArgumentParser) -> None:
    p.add_argument("runs", nargs="*", help="run directories with selected.json")
    p.add_argument("--files", nargs="+", default=[], metavar="LABEL=CSV",
                   help="evaluation results files, each beside the CPG on the same "
                        "configurations (instead of runs)")
    p.add_argument("--cpg", default="out/grids",
                   help="folder with the CPG's cpg_mujoco_{train,val,test}.csv (or "
                        "cpg_<preset>_<split>.csv with --cpg-preset)")
    p.add_argument("--cpg-preset", default="taga", metavar="NAME",
                   help="compare with this CPG preset's results (e.g. wide: Table 13, "
                        "networks trained on the wide CPG's data); default taga")
    add_out_arg(p, "Markdown table (default: print only)")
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
    if is_preset_file(args.cpg_preset):
        raise UsageError(f"--cpg-preset {args.cpg_preset}: results compares with a shipped "
                         "preset's grid results (cpg_<name>_<split>.csv in --cpg), so it "
                         "takes a preset name, not a file")
    try:  # a preset the package knows, so that its results file name is one
        preset(args.cpg_preset)
    except BipedError as e:
        raise UsageError(f"--cpg-preset: {e}") from None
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
        text = compare_files(pairs, args.cpg, cache, args.maps, args.cpg_preset)
    else:
        rows = []
        for run in args.runs:
            rows += summarise_run(run, args.cpg, args.maps, cache, cpg_preset=args.cpg_preset)
        text = results_table(rows)
        if args.json:
            import json

            from biped_mj.files import command_line

            doc = selection_table(rows, args.table, command_line())
            atomic_write_text(args.json, json.dumps(doc, indent=1) + "\n")
    print(text, end="")
    wrote = []
    if args.out:
        atomic_write_text(args.out, text)
        wrote.append(str(args.out))
    if args.json:
        wrote.append(str(args.json))
    if args.maps:
        wrote.append(f"the comparison maps (PNG) in {args.maps}")
    if wrote:
        print(f"wrote {', '.join(wrote)}")
    return 0


register("results", _args)(cmd_results)


def _mse_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("checkpoint", help="network checkpoint (.pt) or run directory")
    p.add_argument("--data", default=None,
                   help="data set file (.h5); default the one recorded in the checkpoint")
    p.add_argument("--splits", default=None,
                   help="splits to score, comma-separated (default: all of the file's)")
    add_out_arg(p, "JSON record, e.g. docs/results/fig10_torque_mse.json", required=True)
    p.add_argument("--plot", default=None, help="also draw the per-pattern maps (PNG)")


def cmd_mse(args) -> int:
    """The paper's Fig. 10: a network's approximation MSE per pattern of its data set."""
    import json

    from biped_mj.experiments.evaluation import pattern_error_record
    from biped_mj.files import atomic_write_text, check_writable

    check_writable(args.out, "--out")
    if args.plot:
        check_writable(args.plot, "--plot")
    splits = None
    if args.splits:
        splits = [s.strip() for s in args.splits.split(",") if s.strip()]
        bad = [s for s in splits if s not in ("train", "val", "test")]
        if bad or not splits:
            raise UsageError(f"--splits: expected train, val and/or test, got {args.splits!r}")
    rec = pattern_error_record(args.checkpoint, args.data, splits)
    atomic_write_text(args.out, json.dumps(rec, indent=1) + "\n")
    for split, e in rec["splits"].items():
        share = e.get("outer_share")
        print(f"{split}: {e['patterns']} patterns, mean MSE {e['mean']:.4g} (scaled)"
              + ("" if share is None else f", boundary / interior x{share:.2f}"))
    if args.plot:
        from biped_mj.viz.report_plots import error_maps

        error_maps(rec["splits"], args.plot,
                   f"approximation MSE per pattern, {rec['checkpoint']['path']}")
        print(f"wrote {args.plot}")
    print(f"wrote {args.out}")
    return 0


register("mse", _mse_args)(cmd_mse)


def _reproduce_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--pair", nargs=2, action="append", required=True,
                   metavar=("COMMITTED", "RERUN"),
                   help="a committed results file and the same job run again (repeat)")
    add_out_arg(p, "Markdown page (its .json beside it); default: print only")


@register("reproduce", _reproduce_args)
def cmd_reproduce(args) -> int:
    """Committed results files against reruns of the same jobs: verdict agreement, walks,
    bit-equal rows and the mean speeds' differences."""
    import json

    from biped_mj.files import atomic_write_text, check_writable, command_line, plain, provenance
    from biped_mj.reporting.reproduce import compare, markdown

    if args.out:
        check_writable(args.out, "--out")
    try:
        rows = compare([tuple(p) for p in args.pair])
    except BipedError as e:
        raise UsageError(str(e)) from None
    text = markdown(rows, command_line())
    for r in rows:
        print(f"{r['controller']} {r['set']}: walks {r['walks']['committed']} committed, "
              f"{r['walks']['rerun']} rerun; verdicts agree on {r['verdicts_agree']}/"
              f"{r['configs']}; {r['bit_equal_rows']} rows bit-equal")  # fmt: skip
    if args.out:
        out = Path(args.out)
        atomic_write_text(out.with_suffix(".json"), json.dumps(
            plain({"provenance": provenance(), "rows": rows}), indent=1) + "\n")  # fmt: skip
        atomic_write_text(out, text)
        print(f"wrote {out}, {out.with_suffix('.json')}")
    return 0
