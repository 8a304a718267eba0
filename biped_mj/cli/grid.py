"""``biped-mj grid``: the success test of the CPG on a grid or a CSV of configurations."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from biped_mj.cli.common import (
    add_condition_args,
    add_model_args,
    add_out_arg,
    add_sweep_args,
    build_model_params,
    failures_text,
    fixed_settings,
    grid_name,
    physics_from_args,
    sweep_settings,
)
from biped_mj.cli.registry import register
from biped_mj.errors import UsageError
from biped_mj.files import check_writable, provenance


def _grid_args(p: argparse.ArgumentParser) -> None:
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--grid", type=grid_name, metavar="GRID",
                     help="one of the paper's grids (train, val, test) or a sub-grid (sub2_val)")
    src.add_argument("--configs", help="CSV with columns u0, ramp_deg [, roughness, terrain_seed, "
                     "mass_scale, torque_limit]")  # fmt: skip
    p.add_argument("--controller", choices=["cpg"], default="cpg")
    add_condition_args(p, every=True)
    add_out_arg(p, "results .csv or .h5", required=True)
    p.add_argument("--map", default=None, help="success map PNG (u0 x ramp, as Fig. 11)")
    add_sweep_args(p, resume_help="ignore finished chunks in <out>.parts")
    add_model_args(p)


def grid_configs_from_args(args) -> tuple[list, dict]:
    """The configurations of ``--grid`` or ``--configs`` (with the fixed settings applied) and
    their description for the results header."""
    from biped_mj.experiments.evaluation import config_set
    from biped_mj.experiments.grid import PAPER_GRIDS

    fixed = fixed_settings(args)
    if args.grid:
        _, cfgs = config_set(args.grid, fixed)
        base = args.grid.rpartition("_")[2]
        return cfgs, {"grid": args.grid, **PAPER_GRIDS[base].__dict__, "fixed": fixed}
    if not str(args.configs).endswith(".csv"):
        raise UsageError(f"--configs must be a .csv file, got {args.configs!r}")
    _, cfgs = config_set(args.configs, fixed)
    return cfgs, {"configs_file": str(args.configs), "n": len(cfgs), "fixed": fixed}


@register("grid", _grid_args)
def cmd_grid(args) -> int:
    """Run the success test on every configuration of a grid (or a CSV of configurations)."""
    from biped_mj.experiments.grid import cpg_factory, run_grid, write_results
    from biped_mj.viz.maps import success_map

    out = check_writable(args.out, "--out")
    if out.suffix not in (".csv", ".h5", ".hdf5"):
        raise UsageError(f"--out must end in .csv or .h5, got {args.out!r}")
    if args.map:
        if Path(args.map).suffix != ".png":
            raise UsageError(f"--map must end in .png, got {args.map!r}")
        check_writable(args.map, "--map")
    sweep, physics = sweep_settings(args), physics_from_args(args)
    body, opts, cpg = build_model_params(args.set, args.option, args.cpg_preset)
    cfgs, desc = grid_configs_from_args(args)
    factory = cpg_factory(cpg, opts)
    factory.description = {"controller": "cpg", "preset": args.cpg_preset, **cpg.to_dict()}
    parts = sweep.parts_dir(out)
    t0 = time.time()
    res = run_grid(cfgs, factory, sweep, physics, body=body, options=opts, parts_dir=parts,
                   progress=sys.stderr.isatty(),
                   desc=f"{args.engine} {args.grid or 'configs'}")  # fmt: skip
    meta = {
        **provenance(),
        "engine": args.engine,
        "physics": physics.to_dict(),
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
    print(f"{args.engine} {args.controller} on {len(cfgs)} configurations: "
          f"{int(res.success.sum())} walk ({100 * res.rate:.2f} %) in {res.wall_seconds:.0f} s; "
          f"{failures_text(res.rows)}; wrote {out}" + (f" and {args.map}" if args.map else ""))
    if parts and parts.exists():
        import shutil

        shutil.rmtree(parts)
    return 0
