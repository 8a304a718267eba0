"""``biped-mj tune-cpg``: CMA-ES search of a wider-walking CPG (the paper's Remark 2)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from biped_mj.cli.common import (
    add_model_args,
    add_out_arg,
    add_physics_args,
    add_resume_arg,
    add_seconds_arg,
    add_threads_arg,
    build_model_params,
    physics_from_args,
    positive_float,
)
from biped_mj.cli.registry import register
from biped_mj.errors import UsageError
from biped_mj.experiments.tune_cpg import TuneSettings, tune
from biped_mj.files import check_writable


def _args(p: argparse.ArgumentParser) -> None:
    add_out_arg(p, "preset JSON to write", required=True)
    p.add_argument("--generations", type=int, default=12)
    p.add_argument("--popsize", type=int, default=10)
    p.add_argument("--sigma0", type=positive_float, default=0.15)
    add_seconds_arg(p, default=5.0, help="run length per evaluation (s)")
    p.add_argument("--u0", default="3,4.75,6.5,8.25,10", help="sub-grid speed excitations")
    p.add_argument("--ramps", default=None,
                   help="sub-grid ramps (deg), e.g. --ramps=-7,0,7; default 8 in [-7, 7]")
    p.add_argument("--seed", type=int, default=1)
    add_threads_arg(p)
    add_resume_arg(p, "start afresh, ignoring <out>.state.pkl")
    add_model_args(p, preset_help="the CPG parameter set the search starts from")
    add_physics_args(p)


def _floats(text: str, what: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise UsageError(f"{what}: not a comma-separated list of numbers: {text!r}") from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise UsageError(f"{what}: need finite numbers, got {text!r}")
    return vals


def cmd_tune(args) -> int:
    """CMA-ES search of CPG parameters maximising walking success on a sub-grid."""
    out = Path(args.out)
    if out.suffix != ".json":
        raise UsageError(f"--out must end in .json, got {args.out!r}")
    if args.generations < 1 or args.popsize < 2:
        raise UsageError(f"--generations must be >= 1 and --popsize >= 2, got "
                         f"{args.generations} and {args.popsize}")  # fmt: skip
    check_writable(out, "--out")  # and its resume state beside it, before any simulation
    body, opts, base = build_model_params(args.set, args.option, args.cpg_preset)
    settings = TuneSettings(
        physics=physics_from_args(args),
        u0=_floats(args.u0, "--u0"),
        ramps=_floats(args.ramps, "--ramps") if args.ramps else TuneSettings().ramps,
        seconds=args.seconds, sigma0=args.sigma0, popsize=args.popsize,
        generations=args.generations, seed=args.seed,
    )  # fmt: skip
    state = tune(out, settings, base, body, opts, resume=not args.no_resume, nthread=args.threads)
    print(json.dumps({"preset": str(out), "score": state.best_score,
                      "generations": state.generation}))  # fmt: skip
    print(f"wrote {out} (use it as --cpg-preset {out}) and {out}.state.pkl (the search's "
          "state: a rerun with more --generations continues it)")
    return 0


register("tune-cpg", _args)(cmd_tune)
