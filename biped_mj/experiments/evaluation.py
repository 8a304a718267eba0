"""``biped-mj eval``: the success test of a trained pipeline, checkpoint selection, and the MSE.

One evaluation::

    biped-mj eval --pipeline torque --checkpoint runs/torque_l2-0.5_m199/ckpt_epoch000500.pt \
        --grid val [--seconds 10] [--roughness R --mass-scale S --torque-limit L] \
        --out results.csv [--map map.png]
    biped-mj eval --pipeline nn+pid --checkpoint runs/position/ --configs my.csv --out r.csv \
        [--pid-gains KP,KI,KD --pid-rate 1000 --pid-reference linear]
    biped-mj eval --pipeline nn+nn --checkpoint runs/position/ --replacement runs/pid/ ...

Every configuration is simulated for ``--seconds`` (10 s, as the paper) with the pipeline's
controller (:mod:`biped_mj.control.pipelines`) and judged by the success test; the rows (one per
configuration) and an optional success map are written as by ``biped-mj grid``. A run
DIRECTORY given as ``--checkpoint`` / ``--replacement`` means its ``selected.pt`` when there
is one, else its latest checkpoint.

Checkpoint selection (the paper's Fig. 9 and its choice of the network)::

    biped-mj eval --pipeline torque --checkpoint runs/torque_l2-0.5_m199/ --select \
        [--grids val] [--track train,test] [--final train,val,test] [--out RUN/selection.csv] \
        [--plot RUN/selection.png]

evaluates EVERY recorded checkpoint of the run on the selection set(s) ``--grids`` (paper
grid names or configuration CSVs, comma-separated; default ``val``), selects the one that
walks the most configurations (summed over the selection sets; ties go to the earliest
epoch), then evaluates it on ``--final``. Sets given with ``--track`` are evaluated at every
checkpoint too and drawn against epoch (the paper's Fig. 9 has train, val and test curves)
but take no part in the choice. The selected checkpoint is evaluated on ``--final``
(default ``train,val,test``; ``none`` to skip).
Written: the selection table (one row per checkpoint: epoch, walks/n/rate per set, train
and val loss, selected flag), a plot of success rate vs epoch, ``RUN/selected.pt`` (a copy of
the chosen checkpoint, atomic) and ``RUN/selected.json`` (its epoch, scores, approximation
MSE). Each (checkpoint, set) result is kept in ``RUN/eval/<set>_epoch<E>.csv`` with the job
description in its header, so an interrupted selection resumes and a repeated one reuses
them. ``--select replacement`` selects among the checkpoints of the ``--replacement`` run
(``nn+nn``) with the position network fixed.

The approximation MSE (the paper's second test, :func:`approximation_mse`) is the mean over
patterns, time steps and output channels of the squared difference between the network's
open-loop sequence outputs on the data set's scaled inputs and the scaled desired outputs,
per split. (Its relation to the training loss: eq. 15's mean per-pattern loss equals
``0.5 * dt * T * C_out * MSE``.)
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import math
import shutil
import sys
import time
from pathlib import Path
from typing import Any

from biped_mj.cli import (
    COMMANDS,
    UsageError,
    _add_model_args,
    _limit,
    _pos_float,
    build_model_params,
    grid_name,
)

#: keep in step with biped_mj.control.pipelines.PIPELINES (this module must import light)
PIPELINE_NAMES = ("torque", "nn+pid", "nn+nn")
GRID_NAMES = ("train", "val", "test")


# ----------------------------------------------------------------------------- MSE


def approximation_mse(checkpoint, dataset_path=None, splits=None,
                      batch_size: int = 64) -> dict[str, float]:  # fmt: skip
    """Per-split MSE of a network's open-loop sequence outputs on a data set (scaled units).

    Args:
        checkpoint: checkpoint file, run directory or :class:`~biped_mj.control.pipelines.LoadedNet`.
        dataset_path: the data set file; default the one recorded in the checkpoint.
        splits: the splits to score (default all of the file's).
        batch_size: patterns per forward pass.

    Returns:
        ``{split: mse}``, the mean of ``(o - d)^2`` over patterns, steps and output channels,
        with ``o`` the network's outputs and ``d`` the targets, both in the scaling of the
        checkpoint (the file's arrays are re-mapped if the checkpoint's scaling differs);
        NaN for a split without patterns.
    """
    import numpy as np
    import torch

    from biped_mj.control.pipelines import _as_loaded
    from biped_mj.learning.dataset_files import read_dataset
    from biped_mj.learning.scaling import MinMaxScaling

    net = _as_loaded(checkpoint)
    if dataset_path is None:
        dataset_path = (net.metadata.get("dataset") or {}).get("path")
        if not dataset_path:
            raise ValueError(f"checkpoint {net.path} records no data set path; pass one")
    ds = read_dataset(dataset_path)
    for label, have, want in (("inputs", ds.input_names, net.input_names),
                              ("outputs", ds.output_names, net.output_names)):  # fmt: skip
        if sorted(have) != sorted(want):
            raise ValueError(f"{ds.path} has {label} {list(have)}; the network {net.path} "
                             f"{list(want)}")  # fmt: skip
    in_idx = [ds.input_names.index(c) for c in net.input_names]
    out_idx = [ds.output_names.index(c) for c in net.output_names]
    file_in = ds.scaling_in.subset(net.input_names)
    file_out = ds.scaling_out.subset(net.output_names)
    md = net.metadata
    net_in = MinMaxScaling.from_dict(md["scaling_in"]) if md.get("scaling_in") else None
    net_out = MinMaxScaling.from_dict(md["scaling_out"]) if md.get("scaling_out") else None

    def remap(a, file_s, net_s):
        if net_s is not None and net_s.equals(file_s):
            return a
        phys = file_s.inverse(a)
        return phys if net_s is None else net_s.transform(phys)

    out: dict[str, float] = {}
    model = net.net.eval()
    for split in splits or ds.splits:
        x, y, _ = ds.split(split)
        if x.shape[0] == 0:
            out[split] = math.nan
            continue
        x = remap(x[..., in_idx], file_in, net_in).astype(np.float32)
        y = remap(y[..., out_idx], file_out, net_out)
        sse = 0.0
        with torch.no_grad():
            for i in range(0, x.shape[0], batch_size):
                o, _ = model(torch.as_tensor(x[i : i + batch_size]))
                d = o.double().numpy() - y[i : i + batch_size]
                sse += float(np.sum(d * d))
        out[split] = sse / y.size
    return out


# ----------------------------------------------------------------------------- helpers


def _fixed_settings(args) -> dict[str, Any]:
    fixed = {}
    for name in ("roughness", "mass_scale", "torque_limit"):
        v = getattr(args, name, None)
        if v is not None:
            fixed[name] = v
    return fixed


def config_set(item: str, fixed: dict[str, Any]) -> tuple[str, list]:
    """(label, configurations) of a paper grid name or a configuration CSV."""
    import dataclasses

    from biped_mj.experiments.grid import grid_configs, is_grid_name
    from biped_mj.physics.config import read_configs_csv

    if is_grid_name(item):
        return item, grid_configs(item, **fixed)
    p = Path(item)
    if p.suffix != ".csv":
        raise UsageError(f"configuration set {item!r} is neither a grid ({', '.join(GRID_NAMES)}, "
                         "sub2_val, ...) nor a .csv file")  # fmt: skip
    cfgs = read_configs_csv(p)
    if fixed:
        cfgs = [dataclasses.replace(c, **fixed) for c in cfgs]
    return p.stem, cfgs


def _set_list(text: str | None, fixed: dict[str, Any]) -> list[tuple[str, list]]:
    if text is None or text.strip().lower() in ("", "none"):
        return []
    sets = [config_set(t.strip(), fixed) for t in text.split(",") if t.strip()]
    labels = [s[0] for s in sets]
    if len(set(labels)) != len(labels):
        raise UsageError(f"configuration sets with the same name: {labels}")
    return sets


def _pid_from_args(args, pipeline: str | None = None,
                   flag: str = "--pipeline") -> dict[str, Any] | None:  # fmt: skip
    """PID settings from the options of :func:`add_pid_args` (None unless ``pipeline``, default
    ``args.pipeline``, is nn+pid; ``flag`` names the option choosing it in errors)."""
    given = any(getattr(args, k) is not None for k in
                ("pid_gains", "pid_rate", "pid_reference", "pid_sign", "pid_torque_limit",
                 "pid_json"))  # fmt: skip
    if (args.pipeline if pipeline is None else pipeline) != "nn+pid":
        if given:
            raise UsageError(f"the --pid-* options only apply to {flag} nn+pid")
        return None
    from biped_mj.experiments.pid_data import DEFAULT_PID

    pid = dict(DEFAULT_PID)
    if args.pid_json:
        p = Path(args.pid_json)
        if not p.exists():
            raise FileNotFoundError(f"{p}: no such PID settings file")
        doc = json.loads(p.read_text())
        if "tuned" in doc:  # a `biped-mj tune-pid` report
            pid.update({k: doc["tuned"][k] for k in ("kp", "ki", "kd")})
            pid.update(doc.get("chosen", {}))
            if doc.get("torque_limit") is not None:
                pid["torque_limit"] = doc["torque_limit"]
        else:
            pid.update(doc)
    if args.pid_gains:
        from biped_mj.experiments.pid_data import parse_gains

        pid.update(parse_gains(args.pid_gains))
    if args.pid_rate is not None:
        pid["rate_hz"] = args.pid_rate
    if args.pid_reference is not None:
        pid["reference"] = args.pid_reference
    if args.pid_sign is not None:
        pid["sign_convention"] = args.pid_sign
    if args.pid_torque_limit is not None:
        pid["torque_limit"] = None if math.isinf(args.pid_torque_limit) else args.pid_torque_limit
    from biped_mj.control.pipelines import resolve_pid_settings

    return resolve_pid_settings(pid)


def _plain(obj: Any) -> Any:
    return json.loads(json.dumps(obj, default=str))


def read_header(path: str | Path) -> dict[str, Any]:
    """The ``# key: json`` header lines of a results CSV (unparsable values as text)."""
    out: dict[str, Any] = {}
    try:
        with open(path) as f:
            for line in f:
                if not line.startswith("# "):
                    break
                k, _, v = line[2:].rstrip("\n").partition(": ")
                try:
                    out[k] = json.loads(v)
                except json.JSONDecodeError:
                    out[k] = v
    except OSError:
        pass
    return out


def _config_digest(cfgs: list) -> str:
    text = json.dumps([c.to_dict() for c in cfgs], default=str, sort_keys=True)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def run_evaluation(factory, cfgs: list, out: Path, job: dict[str, Any], args, body, opts,
                   label: str, map_path: Path | None = None, reuse: bool = True):  # fmt: skip
    """Run (or, when ``out`` holds the same job, reuse) one evaluation; returns
    ``(rows, wall_seconds, reused)``. Writes ``out`` (and the map) atomically."""
    from biped_mj.experiments.grid import (
        GridResult,
        read_results,
        run_grid,
        success_map,
        write_results,
    )

    job = _plain(job)
    if reuse and out.exists():
        head = read_header(out)
        if head.get("job") == job:
            rows = read_results(out)
            if map_path is not None and not map_path.exists():
                success_map(rows, map_path, label)
            return rows, float(head.get("wall_seconds") or 0.0), True
    parts = None if args.no_resume else out.with_name(out.name + ".parts")
    t0 = time.time()
    res = run_grid(cfgs, factory, engine=args.engine, seconds=args.seconds, body=body,
                   options=opts, chunk=args.chunk, nthread=args.threads, parts_dir=parts,
                   progress=sys.stderr.isatty(), desc=label)  # fmt: skip
    wall = time.time() - t0
    from biped_mj import __version__

    meta = {
        "package": f"biped-mj {__version__}",
        "command": " ".join(["biped-mj"] + sys.argv[1:]) if sys.argv else "",
        "job": job,
        "wall_seconds": round(wall, 2),
    }
    write_results(out, GridResult(res.configs, res.rows, wall, res.sim_steps), meta)
    if map_path is not None:
        success_map(res.rows, map_path, label)
    if parts is not None and parts.exists():
        shutil.rmtree(parts)
    return res.rows, wall, False


def _score(rows) -> dict[str, Any]:
    walks = int(sum(int(bool(r["success"])) for r in rows))
    n = len(rows)
    return {"walks": walks, "n": n, "rate": walks / n if n else math.nan}


def _line(what: str, sc: dict[str, Any], wall: float, reused: bool) -> str:
    t = f"(reused, took {wall:.1f} s)" if reused else f"in {wall:.1f} s"
    return f"{what}: {sc['walks']}/{sc['n']} walk ({100 * sc['rate']:.2f} %) {t}"


# ----------------------------------------------------------------------------- CLI


def add_pid_args(p: argparse.ArgumentParser) -> None:
    """The ``--pid-*`` options of the nn+pid pipeline (read by :func:`_pid_from_args`)."""
    g = p.add_argument_group("PID (nn+pid)")
    g.add_argument("--pid-gains", default=None, help="KP,KI,KD (default: biped_mj DEFAULT_PID)")
    g.add_argument("--pid-rate", type=_pos_float, default=None, help="PID rate (Hz)")
    g.add_argument("--pid-reference", choices=["hold", "linear"], default=None)
    g.add_argument("--pid-sign", choices=["stable", "paper", "stable_ankle"], default=None)
    g.add_argument("--pid-torque-limit", type=_limit, default=None, help="PID output clip (N m)")
    g.add_argument("--pid-json", default=None,
                   help="PID settings JSON (DEFAULT_PID keys, or a tune-pid report)")


def _eval_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--pipeline", choices=PIPELINE_NAMES, required=True,
                   help="torque: torque net; nn+pid: position net + PID; nn+nn: position net + "
                        "PID-replacement net")  # fmt: skip
    p.add_argument("--checkpoint", required=True,
                   help="checkpoint file or run directory (torque or position network)")
    p.add_argument("--replacement", default=None, help="PID-replacement network (nn+nn)")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--grid", type=grid_name, metavar="GRID",
                     help="one of the paper's grids (train, val, test) or a sub-grid (sub2_val)")
    src.add_argument("--configs", help="CSV with columns u0, ramp_deg [, roughness, ...]")
    p.add_argument("--seconds", type=_pos_float, default=10.0)
    p.add_argument("--roughness", type=float, default=None, help="for every configuration (m)")
    p.add_argument("--mass-scale", type=_pos_float, default=None)
    p.add_argument("--torque-limit", type=_limit, default=None, help="N m per joint")
    p.add_argument("--out", "-o", default=None,
                   help="results .csv/.h5 (with --select: the selection table .csv)")
    p.add_argument("--map", default=None, help="success map PNG (one evaluation)")
    p.add_argument("--mse", action="store_true",
                   help="also print the approximation MSE per split of the checkpoint")
    p.add_argument("--data", default=None,
                   help="data set for the MSE (default: the one the checkpoint was trained on)")
    p.add_argument("--engine", choices=["mujoco", "reference"], default="mujoco")
    p.add_argument("--chunk", type=int, default=640, help="simulations stepped in lockstep")
    p.add_argument("--threads", type=int, default=0, help="MuJoCo threads (0 = all cores)")
    p.add_argument("--no-resume", action="store_true", help="ignore partial/earlier results")
    add_pid_args(p)
    s = p.add_argument_group("checkpoint selection")
    s.add_argument("--select", nargs="?", const="checkpoint", choices=["checkpoint", "replacement"],
                   default=None, help="evaluate every checkpoint of the run directory given as "
                   "--checkpoint (or --replacement) and select the best")  # fmt: skip
    s.add_argument("--grids", default=None,
                   help="selection sets, comma-separated grid names or CSVs (default: --grid / "
                        "--configs, else val)")  # fmt: skip
    s.add_argument("--epochs", default=None, metavar="FIRST[:STEP]",
                   help="only checkpoints with epoch >= FIRST (and a multiple of STEP), to keep "
                        "a long run's selection affordable")
    s.add_argument("--track", default=None,
                   help="sets evaluated at EVERY checkpoint and plotted against epoch, but not "
                        "used to select (the paper's Fig. 9 curves for train and test)")
    s.add_argument("--final", default="train,val,test",
                   help="sets the selected checkpoint is evaluated on ('none' to skip)")
    s.add_argument("--plot", default=None, help="success-vs-epoch PNG (default: beside --out)")
    s.add_argument("--eval-dir", default=None, help="per-checkpoint results (default RUN/eval)")
    s.add_argument("--no-mse", action="store_true", help="skip the MSE of the selected network")
    _add_model_args(p)


def _check_common(args) -> None:
    if args.chunk < 1:
        raise UsageError(f"--chunk must be >= 1, got {args.chunk}")
    if args.threads < 0:
        raise UsageError(f"--threads must be >= 0, got {args.threads}")
    if args.pipeline == "nn+nn" and not args.replacement:
        raise UsageError("--pipeline nn+nn needs --replacement (the PID-replacement network)")
    if args.replacement and args.pipeline != "nn+nn":
        raise UsageError("--replacement only applies to --pipeline nn+nn")
    if args.select == "replacement" and args.pipeline != "nn+nn":
        raise UsageError("--select replacement only applies to --pipeline nn+nn")
    if args.map and Path(args.map).suffix != ".png":
        raise UsageError(f"--map must end in .png, got {args.map!r}")
    if args.plot and Path(args.plot).suffix != ".png":
        raise UsageError(f"--plot must end in .png, got {args.plot!r}")
    for name in ("checkpoint", "replacement"):
        v = getattr(args, name)
        if v and not Path(v).exists():
            raise FileNotFoundError(f"--{name} {v}: no such file or directory")


def cmd_eval(args) -> int:
    """Run the success test of a trained pipeline on configurations (or select a checkpoint)."""
    _check_common(args)
    pid = _pid_from_args(args)
    body, opts, _ = build_model_params(args.set, args.option, args.cpg_preset)
    if args.select:
        return _cmd_select(args, pid, body, opts)
    if args.grids or args.track or args.epochs:
        raise UsageError("--grids, --track and --epochs are for --select; give --grid or "
                         "--configs")  # fmt: skip
    if not (args.grid or args.configs):
        raise UsageError("give --grid NAME or --configs FILE.csv (or --select)")
    if not args.out:
        raise UsageError("--out is required (results .csv or .h5)")
    out = Path(args.out)
    if out.suffix not in (".csv", ".h5", ".hdf5"):
        raise UsageError(f"--out must end in .csv or .h5, got {args.out!r}")
    from biped_mj.control.pipelines import LoadedNet, make_factory

    net = LoadedNet.load(args.checkpoint)
    rep = LoadedNet.load(args.replacement) if args.replacement else None
    factory = make_factory(args.pipeline, net, rep, pid, body)
    label, cfgs = config_set(args.grid or args.configs, _fixed_settings(args))
    job = _job(args, factory, label, cfgs, body, opts)
    _note_options(net, opts)
    print(f"{args.pipeline}: {net.path} (epoch {net.epoch})"
          + (f" + {rep.path} (epoch {rep.epoch})" if rep else "")
          + (f" + PID {pid}" if pid else "") + f" on {label} ({len(cfgs)} configurations, "
          f"{args.seconds:g} s)", flush=True)  # fmt: skip
    rows, wall, _ = run_evaluation(factory, cfgs, out, job, args, body, opts,
                                   f"{args.pipeline} {label}",
                                   Path(args.map) if args.map else None,
                                   reuse=False)  # fmt: skip
    from collections import Counter

    sc = _score(rows)
    counts = Counter(r["reason"] for r in rows)
    print(_line(f"{args.pipeline} on {label}", sc, wall, False)
          + f"; failures: {dict(counts)}; wrote {out}" + (f" and {args.map}" if args.map else ""))
    if args.mse:
        for i, n in enumerate([net] + ([rep] if rep else [])):
            t0 = time.time()
            mse = approximation_mse(n, args.data if i == 0 else None)
            print(f"approximation MSE of {n.path} (scaled): "
                  + ", ".join(f"{k} {v:.6g}" for k, v in mse.items())
                  + f" ({time.time() - t0:.1f} s)")  # fmt: skip
    return 0


def _job(args, factory, label, cfgs, body, opts) -> dict[str, Any]:
    return {
        "pipeline": args.pipeline,
        "controller": getattr(factory, "description", None),
        "set": label,
        "n": len(cfgs),
        "configs_sha1": _config_digest(cfgs),
        "seconds": args.seconds,
        "engine": args.engine,
        "body": body.__dict__,
        "options": opts.__dict__,
    }


def _note_options(net, opts) -> None:
    ds_opts = net.dataset_value("options")
    if isinstance(ds_opts, dict):
        diff = {k: (ds_opts[k], v) for k, v in opts.__dict__.items() if k in ds_opts
                and ds_opts[k] != v}  # fmt: skip
        if diff:
            print(f"note: the simulated model's options differ from the data set's: {diff}")


# ----------------------------------------------------------------------------- selection


def _epoch_filter(text: str) -> tuple[int, int]:
    """``"FIRST[:STEP]"`` -> (first, step)."""
    try:
        parts = [int(v) for v in text.split(":")]
    except ValueError:
        parts = []
    if len(parts) not in (1, 2) or parts[0] < 0 or (len(parts) == 2 and parts[1] < 1):
        raise UsageError(f"--epochs needs FIRST or FIRST:STEP (integers, STEP >= 1), got {text!r}")
    return parts[0], parts[1] if len(parts) == 2 else 1


def _cmd_select(args, pid, body, opts) -> int:
    from biped_mj.control.pipelines import LoadedNet, make_factory
    from biped_mj.files import atomic_write_bytes, atomic_write_text
    from biped_mj.learning.training import list_checkpoints

    which = args.select
    run_dir = Path(args.checkpoint if which == "checkpoint" else args.replacement)
    if not run_dir.is_dir():
        raise UsageError(f"--select needs a run directory as --{which}, got {run_dir}")
    ckpts = list_checkpoints(run_dir)
    if not ckpts:
        raise UsageError(f"{run_dir}: no checkpoints (ckpt_epoch*.pt) to select from")
    if args.epochs is not None:
        first, step = _epoch_filter(args.epochs)
        ckpts = [(e, p) for e, p in ckpts if e >= first and e % step == 0]
        if not ckpts:
            raise UsageError(f"{run_dir}: no checkpoint matches --epochs {args.epochs}")
    fixed = _fixed_settings(args)
    if args.grids and (args.grid or args.configs):
        raise UsageError("give the selection sets either with --grids or with --grid/--configs")
    sel_text = args.grids or args.grid or args.configs or "val"
    sel_sets = _set_list(sel_text, fixed)
    if not sel_sets:
        raise UsageError("no selection set")
    track_sets = [st for st in _set_list(args.track, fixed)
                  if st[0] not in {lb for lb, _ in sel_sets}]
    final_sets = _set_list(args.final, fixed)
    table = Path(args.out) if args.out else run_dir / "selection.csv"
    if table.suffix != ".csv":
        raise UsageError(f"with --select, --out is the selection table and must end in .csv, "
                         f"got {table}")  # fmt: skip
    plot = Path(args.plot) if args.plot else table.with_suffix(".png")
    eval_dir = Path(args.eval_dir) if args.eval_dir else run_dir / "eval"
    other = None
    if args.pipeline == "nn+nn":
        other = LoadedNet.load(args.replacement if which == "checkpoint" else args.checkpoint)

    def factory_for(net):
        if args.pipeline != "nn+nn":
            return make_factory(args.pipeline, net, None, pid, body)
        if which == "checkpoint":
            return make_factory("nn+nn", net, other, None, body)
        return make_factory("nn+nn", other, net, None, body)

    print(f"select among {len(ckpts)} checkpoints of {run_dir} ({args.pipeline}) on "
          f"{', '.join(f'{lb} ({len(c)})' for lb, c in sel_sets)}, {args.seconds:g} s each",
          flush=True)  # fmt: skip
    t_all = time.time()
    rows_out: list[dict[str, Any]] = []
    nets: dict[int, Any] = {}
    for epoch, path in ckpts:
        net = LoadedNet.load(path)
        nets[epoch] = net
        factory = factory_for(net)
        row: dict[str, Any] = {"epoch": epoch, "checkpoint": path.name,
                               "train_loss": net.info.get("loss"),
                               "val_loss": net.info.get("val_loss"), "eval_seconds": 0.0}
        for label, cfgs in sel_sets + track_sets:
            res_path = eval_dir / f"{label}_epoch{epoch:06d}.csv"
            job = _job(args, factory, label, cfgs, body, opts)
            rows, wall, reused = run_evaluation(factory, cfgs, res_path, job, args, body, opts,
                                                f"epoch {epoch} {label}",
                                                reuse=not args.no_resume)  # fmt: skip
            sc = _score(rows)
            row.update({f"{label}_{k}": v for k, v in sc.items()})
            row["eval_seconds"] += wall
            print(_line(f"epoch {epoch:>6} {label}", sc, wall, reused), flush=True)
        rows_out.append(row)
    labels = [lb for lb, _ in sel_sets]
    track_labels = [lb for lb, _ in track_sets]
    best = max(rows_out, key=lambda r: (sum(r[f"{lb}_walks"] for lb in labels), -r["epoch"]))
    b_epoch = best["epoch"]
    b_net = nets[b_epoch]
    factory = factory_for(b_net)
    final_scores: dict[str, dict[str, Any]] = {lb: {k: best[f"{lb}_{k}"] for k in
                                                    ("walks", "n", "rate")} for lb in labels}
    for label, _ in track_sets:
        final_scores[label] = {k: best[f"{label}_{k}"] for k in ("walks", "n", "rate")}
    for label, cfgs in final_sets:
        res_path = eval_dir / f"{label}_epoch{b_epoch:06d}.csv"
        job = _job(args, factory, label, cfgs, body, opts)
        rows, wall, reused = run_evaluation(factory, cfgs, res_path, job, args, body, opts,
                                            f"selected epoch {b_epoch} {label}",
                                            res_path.with_suffix(".png"),
                                            reuse=not args.no_resume)  # fmt: skip
        sc = _score(rows)
        final_scores[label] = sc
        best.update({f"{label}_{k}": v for k, v in sc.items()})
        best["eval_seconds"] += wall
        print(_line(f"selected epoch {b_epoch} {label}", sc, wall, reused), flush=True)
    for r in rows_out:
        r["selected"] = int(r["epoch"] == b_epoch)
    mse = None
    if not args.no_mse:
        t0 = time.time()
        try:
            mse = approximation_mse(b_net, args.data)
            print("approximation MSE of the selected network (scaled): "
                  + ", ".join(f"{k} {v:.6g}" for k, v in mse.items())
                  + f" ({time.time() - t0:.1f} s)")  # fmt: skip
        except (FileNotFoundError, ValueError) as e:
            print(f"note: no approximation MSE ({e})")
    all_labels = labels + track_labels + [lb for lb, _ in final_sets
                                          if lb not in labels + track_labels]
    _write_table(table, rows_out, all_labels, {
        "run": str(run_dir), "pipeline": args.pipeline, "selection_sets": labels,
        "tracked_sets": track_labels,
        "final_sets": [lb for lb, _ in final_sets], "seconds": args.seconds,
        "criterion": "most walks summed over the selection sets; ties: earliest epoch",
        "selected_epoch": b_epoch})  # fmt: skip
    _plot_selection(plot, rows_out, labels + track_labels, [lb for lb, _ in final_sets], b_epoch,
                    f"{run_dir.name}: success vs epoch")  # fmt: skip
    src = b_net.path
    atomic_write_bytes(run_dir / "selected.pt", src.read_bytes())
    doc = {
        "epoch": b_epoch,
        "checkpoint": str(src),
        "selected": str(run_dir / "selected.pt"),
        "sha256": hashlib.sha256(src.read_bytes()).hexdigest(),
        "pipeline": args.pipeline,
        "selected_network": which,
        "other_network": None if other is None else other.describe(),
        "pid": pid,
        "selection_sets": labels,
        "tracked_sets": track_labels,
        "criterion": "most walks summed over the selection sets; ties: earliest epoch",
        "scores": final_scores,
        "mse": mse,
        "seconds": args.seconds,
        "engine": args.engine,
        "fixed": fixed,
        "table": str(table),
        "plot": str(plot),
        "eval_dir": str(eval_dir),
        "train_loss": b_net.info.get("loss"),
        "val_loss": b_net.info.get("val_loss"),
        "wall_seconds": round(time.time() - t_all, 1),
    }
    atomic_write_text(run_dir / "selected.json", json.dumps(_plain(doc), indent=1) + "\n")
    print(f"selected epoch {b_epoch} ({src.name}): "
          + ", ".join(f"{lb} {100 * s['rate']:.2f} %" for lb, s in final_scores.items())
          + f"; wrote {table}, {plot}, {run_dir / 'selected.pt'}, {run_dir / 'selected.json'} "
          f"in {time.time() - t_all:.1f} s")  # fmt: skip
    return 0


def _write_table(path: Path, rows: list[dict[str, Any]], labels: list[str],
                 meta: dict[str, Any]) -> None:  # fmt: skip
    from biped_mj.files import atomic_path

    cols = ["epoch", "checkpoint"]
    for lb in labels:
        cols += [f"{lb}_walks", f"{lb}_n", f"{lb}_rate"]
    cols += ["train_loss", "val_loss", "selected", "eval_seconds"]

    def fmt(v):
        if v is None:
            return ""
        if isinstance(v, float):
            return "" if math.isnan(v) else f"{v:.6g}"
        return v

    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        for k, v in meta.items():
            f.write(f"# {k}: {json.dumps(v, default=str)}\n")
        w = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({c: fmt(r.get(c)) for c in cols})


def read_selection_table(path: str | Path) -> list[dict[str, Any]]:
    """Rows of a selection table (numbers parsed; blank = None)."""
    with open(path, newline="") as f:
        lines = [ln for ln in f if not ln.startswith("#")]
    out = []
    for r in csv.DictReader(lines):
        row: dict[str, Any] = {}
        for k, v in r.items():
            if k == "checkpoint":
                row[k] = v
            elif v in ("", None):
                row[k] = None
            else:
                fv = float(v)
                row[k] = int(fv) if k in ("epoch", "selected") or k.endswith(("_walks", "_n")) \
                    else fv  # fmt: skip
        out.append(row)
    return out


def _plot_selection(path: Path, rows, labels, final_labels, best_epoch, title: str) -> None:
    """Success rate (%) vs epoch per selection set (the paper's Fig. 9), atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from biped_mj.files import atomic_path

    epochs = [r["epoch"] for r in rows]
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    for lb in labels:
        ax.plot(epochs, [100 * r[f"{lb}_rate"] for r in rows], marker="o", ms=3, label=lb)
    best = next(r for r in rows if r["epoch"] == best_epoch)
    for lb in final_labels:
        if lb not in labels and f"{lb}_rate" in best:
            ax.plot([best_epoch], [100 * best[f"{lb}_rate"]], marker="*", ms=10, ls="none",
                    label=f"{lb} (selected)")  # fmt: skip
    ax.axvline(best_epoch, color="0.5", ls="--", lw=0.8, label=f"selected: epoch {best_epoch}")
    ax.set_xlabel("epoch")
    ax.set_ylabel("success rate (%)")
    ax.set_ylim(-2, 102)
    losses = [r.get("val_loss") for r in rows]
    if any(v is not None for v in losses):
        ax2 = ax.twinx()
        ax2.plot(epochs, [math.nan if v is None else v for v in losses], color="0.6", lw=0.8,
                 ls=":", label="val loss")  # fmt: skip
        ax2.set_ylabel("val loss (eq. 15)", color="0.4")
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax2.legend(h1 + h2, l1 + l2, loc="best", fontsize=8, framealpha=0.9)
    else:
        ax.legend(loc="best", fontsize=8, framealpha=0.9)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


COMMANDS["eval"] = (_eval_args, cmd_eval)
