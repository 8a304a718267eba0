"""Sub-commands of ``biped-mj`` beyond ``rollout`` (registered into :mod:`biped_mj.cli`)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from biped_mj import __version__
from biped_mj.cli import (
    COMMANDS,
    UsageError,
    _add_model_args,
    _limit,
    _pos_float,
    build_model_params,
    grid_name,
)


# ----------------------------------------------------------------------------- grid
def _grid_args(p: argparse.ArgumentParser) -> None:
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--grid", type=grid_name, metavar="GRID",
                     help="one of the paper's grids (train, val, test) or a sub-grid (sub2_val)")
    src.add_argument("--configs", help="CSV with columns u0, ramp_deg [, roughness, terrain_seed, "
                     "mass_scale, torque_limit]")  # fmt: skip
    p.add_argument("--controller", choices=["cpg"], default="cpg")
    p.add_argument("--engine", choices=["mujoco", "reference"], default="mujoco")
    p.add_argument("--roughness", type=float, default=None, help="for every grid point (m)")
    p.add_argument("--mass-scale", type=_pos_float, default=None)
    p.add_argument("--torque-limit", type=_limit, default=None)
    p.add_argument("--seconds", type=_pos_float, default=10.0, help="shorter runs for quick looks")
    p.add_argument("--chunk", type=int, default=640, help="simulations stepped in lockstep")
    p.add_argument("--threads", type=int, default=0, help="MuJoCo threads (0 = all cores)")
    p.add_argument("--out", "-o", required=True, help="results .csv or .h5")
    p.add_argument("--map", default=None, help="success map PNG (u0 x ramp, as Fig. 11)")
    p.add_argument("--no-resume", action="store_true", help="ignore finished chunks in <out>.parts")
    _add_model_args(p)


def grid_configs_from_args(args) -> tuple[list, dict]:
    from biped_mj.experiments.grid import PAPER_GRIDS, grid_configs
    from biped_mj.physics.config import read_configs_csv

    fixed = {}
    for name, key in (("roughness", "roughness"), ("mass_scale", "mass_scale"),
                      ("torque_limit", "torque_limit")):  # fmt: skip
        v = getattr(args, name, None)
        if v is not None:
            fixed[key] = v
    if args.grid:
        cfgs = grid_configs(args.grid, **fixed)
        base = args.grid.rpartition("_")[2]
        desc = {"grid": args.grid, **PAPER_GRIDS[base].__dict__, "fixed": fixed}
    else:
        cfgs = read_configs_csv(args.configs)
        if fixed:
            import dataclasses

            cfgs = [dataclasses.replace(c, **fixed) for c in cfgs]
        desc = {"configs_file": str(args.configs), "n": len(cfgs), "fixed": fixed}
    return cfgs, desc


def cmd_grid(args) -> int:
    """Run the success test on every configuration of a grid (or a CSV of configurations)."""
    from biped_mj.experiments.grid import cpg_factory, run_grid, success_map, write_results

    out = Path(args.out)
    if out.suffix not in (".csv", ".h5", ".hdf5"):
        raise UsageError(f"--out must end in .csv or .h5, got {args.out!r}")
    if args.map and Path(args.map).suffix != ".png":
        raise UsageError(f"--map must end in .png, got {args.map!r}")
    if args.chunk < 1:
        raise UsageError(f"--chunk must be >= 1, got {args.chunk}")
    body, opts, cpg = build_model_params(args.set, args.option, args.cpg_preset)
    cfgs, desc = grid_configs_from_args(args)
    factory = cpg_factory(cpg, opts)
    factory.description = {"controller": "cpg", "preset": args.cpg_preset, **cpg.to_dict()}
    parts = None if args.no_resume else out.with_name(out.name + ".parts")
    t0 = time.time()
    res = run_grid(cfgs, factory, engine=args.engine, seconds=args.seconds, body=body,
                   options=opts, chunk=args.chunk, nthread=args.threads, parts_dir=parts,
                   desc=f"{args.engine} {args.grid or 'configs'}")  # fmt: skip
    meta = {
        "package": f"biped-mj {__version__}",
        "command": " ".join(["biped-mj"] + sys.argv[1:]) if sys.argv else "",
        "engine": args.engine,
        "seconds": args.seconds,
        "grid": desc,
        "cpg": factory.description,
        "body": body.__dict__,
        "options": opts.__dict__,
        "wall_seconds": round(time.time() - t0, 1),
    }
    write_results(out, res, meta)
    if args.map:
        title = f"{args.engine} {args.controller} {args.grid or Path(args.configs).stem}"
        success_map(res.rows, args.map, title)
    from collections import Counter

    counts = Counter(r["reason"] for r in res.rows)
    print(f"{args.engine} {args.controller} on {len(cfgs)} configurations: "
          f"{int(res.success.sum())} walk ({100 * res.rate:.2f} %) in {res.wall_seconds:.0f} s; "
          f"failures: {dict(counts)}; wrote {out}" + (f" and {args.map}" if args.map else ""))
    if parts and parts.exists():
        import shutil

        shutil.rmtree(parts)
    return 0


COMMANDS["grid"] = (_grid_args, cmd_grid)

