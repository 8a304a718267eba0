"""``biped-mj stability``, ``cog-zmp`` and ``stability-table``: the paper's Section 4.6.

* ``stability``: the Poincare return map of one walk (eqs. 27-30): fixed point, Jacobian,
  eigenvalues, delta sensitivity and a direct-simulation check, as JSON (Table 12's row).
* ``cog-zmp``: the share of walking time the COG and the ZMP lie between the feet, over the
  walking configurations of one or more grids, in one batch per grid (Table 11's rows).
* ``stability-table``: Table 11 or 12 (JSON and Markdown, beside the paper's statements) from
  the files of the two commands above, and Fig. 15 (``--plot``) from ``stability`` files.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from biped_mj.cli.common import (
    add_config_args,
    add_controller_args,
    add_model_args,
    add_out_arg,
    add_physics_args,
    add_seconds_arg,
    add_threads_arg,
    build_model_params,
    controller_fields,
    grid_names,
    physics_from_args,
    pipeline_line,
    positive_float,
    progress_bar,
    run_config,
)
from biped_mj.cli.registry import register
from biped_mj.errors import UsageError
from biped_mj.files import atomic_write_text, check_writable, command_line, plain, provenance


def _suffix(path: str | None, suffix: str, flag: str) -> None:
    if path is not None and Path(path).suffix != suffix:
        raise UsageError(f"{flag} must end in {suffix}, got {path!r}")


def _floats(text: str, flag: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise UsageError(f"{flag}: not numbers: {text!r}") from None
    if not vals or any(not (v > 0 and v < float("inf")) for v in vals):
        raise UsageError(f"{flag} needs positive numbers, got {text!r}")
    return vals


def _spec(args):
    from biped_mj.experiments.rollout import RolloutSpec

    body, opts, cpg = build_model_params(args.set, args.option, args.cpg_preset)
    cfg = run_config(args)
    return RolloutSpec(engine="mujoco", config=cfg, body=body, options=opts,
                       cpg=cpg.with_overrides({"u0": cfg.u0}), physics=physics_from_args(args),
                       **controller_fields(args))  # fmt: skip


# ----------------------------------------------------------------------------- stability


def _stability_args(p: argparse.ArgumentParser) -> None:
    add_controller_args(p)
    add_config_args(p)
    p.add_argument("--deltas", default="3e-3,1e-2,3e-2",
                   help="perturbation sizes of h = (x2 m, x1' m/s, x2' m/s), comma-separated; "
                        "the Jacobian reported is the median one")  # fmt: skip
    p.add_argument(
        "--tol",
        type=positive_float,
        default=2e-3,
        help="successive apexes closer than this (max norm) count as settled",
    )
    p.add_argument("--max-strides", type=int, default=40, help="apexes allowed to settle")
    p.add_argument(
        "--validate-strides", type=int, default=8, help="apexes the direct-simulation check follows"
    )
    p.add_argument("--period", type=int, default=1,
                   help="apexes per cycle: analyse the K-th return map of a gait that repeats "
                        "every K apexes (default 1, the paper's stride map)")  # fmt: skip
    p.add_argument("--section-leg", choices=("right", "left"), default="right",
                   help="the thigh whose angle < pi/2 the apex section requires: right (theta1, "
                        "the paper's) or left (theta2, the mirror section, for a gait whose hip "
                        "apexes all come with the left thigh in front)")  # fmt: skip
    p.add_argument("--validate-delta", type=positive_float, default=3e-2,
                   help="size (max norm) of its perturbation along the dominant eigenvector")
    add_out_arg(p, "result JSON", required=True)
    p.add_argument("--plot", default=None, help="also draw the limit cycle (PNG)")
    add_physics_args(p)
    add_model_args(p)


@register("stability", _stability_args)
def cmd_stability(args) -> int:
    """Return-map stability of one walk: apex section, Jacobian by central differences,
    eigenvalues (Table 12), checked against a direct simulation."""
    from biped_mj.experiments.stability import StabilitySpec, analyse

    _suffix(args.out, ".json", "--out")
    _suffix(args.plot, ".png", "--plot")
    check_writable(args.out, "--out")
    if args.plot:
        check_writable(args.plot, "--plot")
    if args.roughness:
        raise UsageError("the return map needs a periodic walk: --roughness must be 0")
    spec = StabilitySpec(_spec(args), deltas=_floats(args.deltas, "--deltas"), tol=args.tol,
                         max_strides=args.max_strides,
                         validate_strides=args.validate_strides,
                         validate_delta=args.validate_delta, period=args.period,
                         leg=args.section_leg)  # fmt: skip
    line = pipeline_line(spec.rollout)
    if line:
        print(line, flush=True)
    doc = analyse(spec, log=lambda s: print(s, flush=True))
    doc["command"] = command_line()
    atomic_write_text(args.out, json.dumps(doc, indent=1) + "\n")
    if args.plot:
        from biped_mj.viz.plots import limit_cycles_plot

        limit_cycles_plot({_label(doc): doc["cycle"]}, args.plot)
    print(f"eigenvalues {[complex(*z) for z in doc['eigenvalues']]}, moduli "
          f"{[round(m, 4) for m in doc['moduli']]}; wrote {args.out}"
          + (f" and {args.plot}" if args.plot else ""))  # fmt: skip
    return 0


def _label(doc: dict) -> str:
    c = doc["config"]
    return f"{doc['controller']}  (u0 {c['u0']:.3g}, ramp {c['ramp_deg']:g} deg)"


# ----------------------------------------------------------------------------- cog-zmp


def _cog_zmp_args(p: argparse.ArgumentParser) -> None:
    add_controller_args(p)
    p.add_argument(
        "--grids",
        default="sub2_train,sub2_val,sub2_test",
        help="comma-separated grids (train, val, test or sub<K>_<grid>)",
    )
    add_seconds_arg(p)
    add_threads_arg(p)
    add_out_arg(p, "result JSON", required=True)
    add_physics_args(p)
    add_model_args(p)


@register("cog-zmp", _cog_zmp_args)
def cmd_cog_zmp(args) -> int:
    """Share of walking time the COG and the ZMP lie between the feet (Table 11), over the
    walking configurations of each grid."""
    from biped_mj.experiments.grid import grid_configs
    from biped_mj.experiments.stability import CriteriaSettings, criteria_shares

    _suffix(args.out, ".json", "--out")
    check_writable(args.out, "--out")
    grids = grid_names(args.grids)
    args.u0, args.ramp, args.roughness, args.terrain_seed = 4.5, 0.0, 0.0, 0
    args.mass_scale, args.torque_limit = 1.0, float("inf")
    spec = _spec(args)
    line = pipeline_line(spec)
    if line:
        print(line, flush=True)
    settings = CriteriaSettings(spec, seconds=args.seconds, nthread=args.threads)
    rows = []
    for g in grids:
        cfgs = grid_configs(g)
        bar = progress_bar(int(round(args.seconds / spec.physics.dt)) * len(cfgs), g)
        res = criteria_shares(settings, cfgs, progress=bar.update)
        bar.close()
        res = {"controller": spec.controller, "grid": g, **res}
        rows.append(res)
        sh = res["shares"]
        print(
            f"{spec.controller} {g}: {res['walks']}/{res['n']} walk; COG "
            f"{_pct(sh['cog'])}, ZMP {_pct(sh['zmp'])} (forces {_pct(sh['zmp_forces'])}, "
            f"100 Hz {_pct(sh['zmp_100hz'])}, COP {_pct(sh['cop'])})",
            flush=True,
        )
    doc = plain({"kind": "cog_zmp", "controller": spec.controller,
                 "pipeline": spec.pipeline_factory().description
                 if spec.pipeline_factory() else None,
                 "physics": spec.physics.to_dict(), "seconds": args.seconds, "rows": rows,
                 "command": command_line(),
                 "provenance": provenance(physics=spec.physics.to_dict())})  # fmt: skip
    atomic_write_text(args.out, json.dumps(doc, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


def _pct(v) -> str:
    return "-" if v is None else f"{100 * v:.1f} %"


# ----------------------------------------------------------------------------- tables


def _table_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--table", choices=("11", "12"), required=True)
    p.add_argument("inputs", nargs="+", help="cog-zmp (11) or stability (12) result JSONs")
    add_out_arg(p, "table JSON (the .md is written beside)", required=True)
    p.add_argument("--plot", default=None, help="Table 12: Fig. 15, the limit cycles (PNG)")
    p.add_argument("--note", default="", help="a sentence added to the protocol")
    p.add_argument("--no-agreement", default="", metavar="CONTROLLERS",
                   help="Table 11: leave out the ZMP-agreement columns of these controllers "
                        "(comma-separated; e.g. inputs made before a fix of those columns)")


@register("stability-table", _table_args)
def cmd_stability_table(args) -> int:
    """Table 11 or 12 (JSON and Markdown beside the paper's statements) from the results of
    ``cog-zmp`` or ``stability``; Fig. 15 with ``--plot``."""
    from biped_mj.files import read_json
    from biped_mj.reporting import markdown
    from biped_mj.reporting import stability as tables

    _suffix(args.out, ".json", "--out")
    _suffix(args.plot, ".png", "--plot")
    if args.plot and args.table != "12":
        raise UsageError("--plot draws Fig. 15, from Table 12's inputs")
    md_path = Path(args.out).with_suffix(".md")
    check_writable(args.out, "--out")
    check_writable(md_path, "the Markdown table")
    docs = [read_json(p, "input") for p in args.inputs]
    want = "cog_zmp" if args.table == "11" else None
    for p, d in zip(args.inputs, docs, strict=True):
        if not isinstance(d, dict) or (d.get("kind") == "cog_zmp") != (want == "cog_zmp"):
            raise UsageError(f"{p}: not a {'cog-zmp' if want else 'stability'} result")
    if args.table == "11":
        drop = [c.strip() for c in args.no_agreement.split(",") if c.strip()]
        doc = tables.table11(docs, args.inputs, args.note, drop)
        md = markdown.table11(doc)
    else:
        doc = tables.table12(docs, args.inputs, args.note)
        md = markdown.table12(doc)
    doc["command"] = command_line()
    doc["provenance"] = provenance()
    atomic_write_text(args.out, json.dumps(plain(doc), indent=1) + "\n")
    atomic_write_text(md_path, md)
    if args.plot:
        from biped_mj.viz.plots import limit_cycles_plot

        title = "Fig. 15: the hip's limit cycles, from the apex snapshot on"
        limit_cycles_plot({_label(d): d["cycle"] for d in docs}, args.plot, title=title)
    print(md)
    print(f"wrote {args.out}, {md_path}" + (f", {args.plot}" if args.plot else ""))
    return 0
