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

import csv
import hashlib
import json
import math
import shutil
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from biped_mj.control.pipelines import PIPELINES
from biped_mj.errors import BipedError
from biped_mj.experiments.grid import SweepSettings, read_header
from biped_mj.files import (
    atomic_path,
    atomic_write_bytes,
    atomic_write_text,
    check_writable,
    check_writable_dir,
    plain,
    provenance,
)
from biped_mj.physics.config import PhysicsMode

PIPELINE_NAMES = PIPELINES
GRID_NAMES = ("train", "val", "test")


# ----------------------------------------------------------------------------- MSE


def approximation_mse(checkpoint, dataset_path=None, splits=None,
                      batch_size: int = 64) -> dict[str, float]:  # fmt: skip
    """Per-split MSE of a network's open-loop sequence outputs on a data set (scaled units):
    the mean over time of :func:`approximation_error_by_step` (see there for the arguments);
    NaN for a split without patterns."""
    return {k: float(np.mean(v)) if v.size else math.nan
            for k, v in approximation_error_by_step(checkpoint, dataset_path, splits,
                                                    batch_size).items()}  # fmt: skip


def startup_share(error_by_step: np.ndarray, k: int = 5) -> dict[str, Any]:
    """The start-up transient in an :func:`approximation_error_by_step` curve: the MSE of the
    first ``k`` samples (scaled units) and the share of the whole-sequence loss that sample 0
    carries (eq. 15 sums the squared error over the samples, so that share is its weight)."""
    e = np.asarray(error_by_step, dtype=float)
    return {"first": [float(v) for v in e[:k]], "sample0_share": float(e[0] / e.sum()),
            "mean": float(e.mean())}  # fmt: skip


def _recorded_dataset(net) -> Path:
    """The data set a network was trained on, found where this checkout keeps it
    (:func:`biped_mj.learning.dataset_files.locate_dataset`)."""
    from biped_mj.learning.dataset_files import locate_dataset

    ds = net.metadata.get("dataset") or {}
    if not ds.get("path"):
        raise BipedError(f"checkpoint {net.path} records no data set path; pass one with --data")
    return locate_dataset(ds["path"], ds)


def approximation_errors(checkpoint, dataset_path=None, splits=None, batch_size: int = 64,
                         ) -> dict[str, tuple[np.ndarray, dict[str, np.ndarray]]]:  # fmt: skip
    """Per-split squared error of a network's open-loop sequence outputs, by pattern and step.

    Args:
        checkpoint: checkpoint file, run directory or
        :class:`~biped_mj.control.pipelines.LoadedNet`.
        dataset_path: the data set file; default the one recorded in the checkpoint.
        splits: the splits to score (default all of the file's).
        batch_size: patterns per forward pass.

    Returns:
        ``{split: (E, patterns)}``: ``E[p, k]`` is the mean of ``(o - d)^2`` over the output
        channels of pattern ``p`` at sample ``k`` (shape (P, T); (0, 0) for a split without
        patterns), with ``o`` the network's outputs (from its initial state at sample 0) and
        ``d`` the targets, both in the scaling of the checkpoint (the file's arrays are
        re-mapped if the checkpoint's scaling differs); ``patterns`` is the split's
        per-pattern table (u0, ramp_deg, ...) in the same order.
    """
    import torch

    from biped_mj.control.pipelines import as_loaded
    from biped_mj.learning.dataset_files import read_dataset
    from biped_mj.learning.scaling import MinMaxScaling

    net = as_loaded(checkpoint)
    if dataset_path is None:
        dataset_path = _recorded_dataset(net)
    ds = read_dataset(dataset_path)
    for label, have, want in (("inputs", ds.input_names, net.input_names),
                              ("outputs", ds.output_names, net.output_names)):  # fmt: skip
        if sorted(have) != sorted(want):
            raise BipedError(f"{ds.path} has {label} {list(have)}; the network {net.path} "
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

    out: dict[str, tuple[np.ndarray, dict[str, np.ndarray]]] = {}
    model = net.net.eval()
    for split in splits or ds.splits:
        x, y, patterns = ds.split(split)
        if x.shape[0] == 0:
            out[split] = (np.zeros((0, 0)), patterns)
            continue
        x = remap(x[..., in_idx], file_in, net_in).astype(np.float32)
        y = remap(y[..., out_idx], file_out, net_out)
        err = np.zeros(y.shape[:2])
        with torch.no_grad():
            for i in range(0, x.shape[0], batch_size):
                o, _ = model(torch.as_tensor(x[i : i + batch_size]))
                d = o.double().numpy() - y[i : i + batch_size]
                err[i : i + batch_size] = np.mean(d * d, axis=2)
        out[split] = (err, patterns)
    return out


def approximation_error_by_step(checkpoint, dataset_path=None, splits=None,
                                batch_size: int = 64) -> dict[str, np.ndarray]:  # fmt: skip
    """Per-split squared error of a network's open-loop sequence outputs, by time step:
    ``{split: (T,) array}``, sample ``k``'s mean over patterns and output channels of
    :func:`approximation_errors` (see there for the arguments); empty for a split without
    patterns."""
    return {k: e.mean(axis=0) if e.size else np.zeros(0)
            for k, (e, _) in approximation_errors(checkpoint, dataset_path, splits,
                                                  batch_size).items()}  # fmt: skip


def approximation_error_by_pattern(checkpoint, dataset_path=None, splits=None,
                                   batch_size: int = 64) -> dict[str, dict[str, Any]]:  # fmt: skip
    """The paper's Fig. 10: each pattern's MSE (scaled units, the mean over its samples and
    output channels) of :func:`approximation_errors` (see there for the arguments).

    Returns:
        ``{split: {"mse": [P floats], "u0": [...], "ramp_deg": [...]}}`` in the data set's
        pattern order (empty lists for a split without patterns).
    """
    out: dict[str, dict[str, Any]] = {}
    for k, (e, pat) in approximation_errors(checkpoint, dataset_path, splits,
                                            batch_size).items():  # fmt: skip
        row: dict[str, Any] = {"mse": [float(v) for v in (e.mean(axis=1) if e.size else [])]}
        for c in ("u0", "ramp_deg"):
            if c in pat:
                row[c] = [float(v) for v in pat[c]]
        out[k] = row
    return out


def pattern_error_record(checkpoint, dataset_path=None, splits=None) -> dict[str, Any]:
    """The paper's Fig. 10 as a self-describing record: the per-pattern approximation MSE of
    :func:`approximation_error_by_pattern` (scaled units) of one network on its data set,
    with each split's mean, the checkpoint's identity and provenance.

    The figure's claim (sec. 4.1) is about where the error grows: ``outer_share`` per split
    is the mean MSE of the patterns on the outer boundary of that split's walking region
    (the first and last u0 of each ramp, and the first and last ramp of each u0) over the
    mean of the others (> 1: larger at the boundary)."""
    from biped_mj.control.pipelines import as_loaded
    from biped_mj.files import command_line, provenance, sha256_file, shown_path

    net = as_loaded(checkpoint)
    dataset_path = dataset_path or _recorded_dataset(net)
    by = approximation_error_by_pattern(net, dataset_path, splits)
    out: dict[str, Any] = {}
    for split, row in by.items():
        e = np.asarray(row["mse"], float)
        entry = dict(row, patterns=int(e.size), mean=float(e.mean()) if e.size else math.nan)
        if e.size and "u0" in row and "ramp_deg" in row:
            edge = boundary_patterns(np.asarray(row["u0"]), np.asarray(row["ramp_deg"]))
            entry["boundary"] = [bool(b) for b in edge]
            if edge.any() and (~edge).any():
                entry["outer_share"] = float(e[edge].mean() / e[~edge].mean())
        out[split] = entry
    return {
        "figure": "Fig. 10",
        "what": "approximation MSE per pattern (mean over samples and output channels, scaled "
                "to [-0.5, 0.5]) of the network's open-loop outputs against the CPG's",
        "checkpoint": {"path": shown_path(net.path), "sha256": sha256_file(net.path),
                       "epoch": net.epoch, "scenario": net.metadata.get("scenario")},
        "dataset": shown_path(dataset_path), "dataset_sha256": sha256_file(dataset_path),
        "splits": out, "command": command_line(),
        "provenance": provenance(),
    }  # fmt: skip


def boundary_patterns(u0: np.ndarray, ramp_deg: np.ndarray) -> np.ndarray:
    """Which patterns lie on the outer boundary of a set of grid points: the lowest and
    highest u0 among those with the same ramp, and the lowest and highest ramp among those
    with the same u0 (values compared to 1e-6)."""
    u, r = np.round(np.asarray(u0, float), 6), np.round(np.asarray(ramp_deg, float), 6)
    edge = np.zeros(u.shape, bool)
    for a, b in ((u, r), (r, u)):
        for v in np.unique(b):
            idx = np.flatnonzero(b == v)
            edge[idx[np.argmin(a[idx])]] = True
            edge[idx[np.argmax(a[idx])]] = True
    return edge


# ----------------------------------------------------------------------------- helpers


def config_set(item: str, fixed: dict[str, Any]) -> tuple[str, list]:
    """(label, configurations) of a paper grid name or a configuration CSV."""
    import dataclasses

    from biped_mj.experiments.grid import grid_configs, is_grid_name
    from biped_mj.physics.config import read_configs_csv

    if is_grid_name(item):
        return item, grid_configs(item, **fixed)
    p = Path(item)
    if p.suffix != ".csv":
        raise BipedError(f"configuration set {item!r} is neither a grid ({', '.join(GRID_NAMES)}, "
                         "sub2_val, ...) nor a .csv file")  # fmt: skip
    cfgs = read_configs_csv(p)
    if fixed:
        cfgs = [dataclasses.replace(c, **fixed) for c in cfgs]
    return p.stem, cfgs


def config_sets(text: str | None, fixed: dict[str, Any]) -> list[tuple[str, list]]:
    if text is None or text.strip().lower() in ("", "none"):
        return []
    sets = [config_set(t.strip(), fixed) for t in text.split(",") if t.strip()]
    labels = [s[0] for s in sets]
    if len(set(labels)) != len(labels):
        raise BipedError(f"configuration sets with the same name: {labels}")
    return sets


def config_digest(cfgs: list) -> str:
    text = json.dumps([c.to_dict() for c in cfgs], default=str, sort_keys=True)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def job_description(pipeline: str, factory, label: str, cfgs: list, sweep: SweepSettings,
                    physics: PhysicsMode, body, opts) -> dict[str, Any]:  # fmt: skip
    """What identifies one evaluation (stored in its results header; a rerun of the same job
    reuses the file)."""
    return {
        "pipeline": pipeline,
        "controller": getattr(factory, "description", None),
        "set": label,
        "n": len(cfgs),
        "configs_sha1": config_digest(cfgs),
        "seconds": sweep.seconds,
        "engine": sweep.engine,
        "physics": physics.to_dict(),
        "body": body.__dict__,
        "options": opts.__dict__,
    }


def run_evaluation(factory, cfgs: list, out: Path, job: dict[str, Any], sweep: SweepSettings,
                   physics: PhysicsMode, body, opts, label: str, map_path: Path | None = None,
                   reuse: bool = True, progress: bool = False):  # fmt: skip
    """Run (or, when ``out`` holds the same job, reuse) one evaluation; returns
    ``(rows, wall_seconds, reused)``. Writes ``out`` (and the map) atomically."""
    from biped_mj.experiments.grid import GridResult, read_results, run_grid, write_results
    from biped_mj.viz.maps import success_map

    job = plain(job)
    if reuse and out.exists():
        head = read_header(out)
        if head.get("job") == job:
            rows = read_results(out)
            if map_path is not None and not map_path.exists():
                success_map(rows, map_path, label)
            return rows, float(head.get("wall_seconds") or 0.0), True
    parts = sweep.parts_dir(out)
    t0 = time.time()
    res = run_grid(cfgs, factory, sweep, physics, body=body, options=opts, parts_dir=parts,
                   progress=progress, desc=label)  # fmt: skip
    wall = time.time() - t0
    meta = {**provenance(), "job": job, "wall_seconds": round(wall, 2)}
    write_results(out, GridResult(res.configs, res.rows, wall, res.sim_steps), meta)
    if map_path is not None:
        success_map(res.rows, map_path, label)
    if parts is not None and parts.exists():
        shutil.rmtree(parts)
    return res.rows, wall, False


def score(rows) -> dict[str, Any]:
    walks = int(sum(int(bool(r["success"])) for r in rows))
    n = len(rows)
    return {"walks": walks, "n": n, "rate": walks / n if n else math.nan}


def score_line(what: str, sc: dict[str, Any], wall: float, reused: bool) -> str:
    t = f"(reused, took {wall:.1f} s)" if reused else f"in {wall:.1f} s"
    return f"{what}: {sc['walks']}/{sc['n']} walk ({100 * sc['rate']:.2f} %) {t}"




# ----------------------------------------------------------------------------- selection


@dataclass
class SelectionSpec:
    """A checkpoint selection (the paper's Fig. 9 and its choice of the network).

    Attributes:
        pipeline: ``"torque"``, ``"nn+pid"`` or ``"nn+nn"``.
        run_dir: the run directory whose checkpoints are candidates.
        which: ``"checkpoint"`` (the torque / position network) or ``"replacement"`` (the
            PID-replacement network of ``nn+nn``, the position network fixed).
        other: the fixed network of ``nn+nn`` (checkpoint file or run directory), else None.
        pid: resolved PID settings (``nn+pid``), else None.
        body, options: the simulated model.
        sweep: how each set is swept; physics: the integrator and physics step.
        selection_sets, track_sets, final_sets: ``(label, configs)`` lists: chosen on,
            drawn against epoch only, evaluated for the selected checkpoint.
        table, plot, eval_dir: where the selection table, the plot and the per-checkpoint
            results go.
        epochs: ``(first, step)``: only checkpoints with epoch >= first and a multiple of step.
        mse: also compute the selected network's approximation MSE.
        data: data set for the MSE (default: the checkpoint's own).
        fixed: settings applied to every configuration (recorded).
    """

    pipeline: str
    run_dir: Path
    which: str = "checkpoint"
    other: str | Path | None = None
    pid: dict[str, Any] | None = None
    body: Any = None
    options: Any = None
    sweep: SweepSettings = field(default_factory=SweepSettings)
    physics: PhysicsMode = field(default_factory=PhysicsMode)
    selection_sets: list = field(default_factory=list)
    track_sets: list = field(default_factory=list)
    final_sets: list = field(default_factory=list)
    table: Path | None = None
    plot: Path | None = None
    eval_dir: Path | None = None
    epochs: tuple[int, int] = (0, 1)
    mse: bool = True
    data: str | Path | None = None
    fixed: dict[str, Any] = field(default_factory=dict)



def selection_criterion(unit: str) -> str:
    """The selection rule, as the records state it; ``unit`` names what is selected (``epoch``
    for a network's run, ``checkpoint`` for a policy's)."""
    return f"most walks summed over the selection sets; ties: earliest {unit}"


def most_walks(rows: Sequence[dict[str, Any]], labels: Sequence[str],
               order: str) -> dict[str, Any]:  # fmt: skip
    """The row of the selected checkpoint (:func:`selection_criterion`): the most walks summed
    over the sets ``labels`` (each row's ``<label>_walks``), ties to the smallest ``order``
    (``epoch``, ``env_steps``)."""
    return max(rows, key=lambda r: (sum(r[f"{lb}_walks"] for lb in labels), -r[order]))


def select_checkpoint(spec: SelectionSpec, log=print) -> dict[str, Any]:
    """Evaluate every checkpoint of ``spec.run_dir`` on the selection sets, select the one that
    walks the most configurations (summed over the sets; ties go to the earliest epoch),
    evaluate it on the final sets, and write the selection table, the plot,
    ``RUN/selected.pt`` and ``RUN/selected.json``. Returns the selection record."""
    from biped_mj.control.pipelines import LoadedNet, make_factory
    from biped_mj.learning.training import list_checkpoints

    which = spec.which
    run_dir = Path(spec.run_dir)
    if not run_dir.is_dir():
        raise BipedError(f"selection needs a run directory as the {which}, got {run_dir}")
    ckpts = list_checkpoints(run_dir)
    if not ckpts:
        raise BipedError(f"{run_dir}: no checkpoints (ckpt_epoch*.pt) to select from")
    first, step = spec.epochs
    ckpts = [(e, p) for e, p in ckpts if e >= first and e % step == 0]
    if not ckpts:
        raise BipedError(f"{run_dir}: no checkpoint with epoch >= {first} and a multiple of "
                         f"{step}")  # fmt: skip
    sel_sets = spec.selection_sets
    if not sel_sets:
        raise BipedError("no selection set")
    track_sets = [st for st in spec.track_sets if st[0] not in {lb for lb, _ in sel_sets}]
    final_sets = spec.final_sets
    table = Path(spec.table) if spec.table else run_dir / "selection.csv"
    if table.suffix != ".csv":
        raise BipedError(f"the selection table must end in .csv, got {table}")
    plot = Path(spec.plot) if spec.plot else table.with_suffix(".png")
    eval_dir = Path(spec.eval_dir) if spec.eval_dir else run_dir / "eval"
    for path, what in ((table, "selection table"), (plot, "selection plot"),
                       (run_dir / "selected.pt", "selected checkpoint"),
                       (run_dir / "selected.json", "selection record")):  # fmt: skip
        check_writable(path, what)  # every output, before any simulation
    check_writable_dir(eval_dir, "evaluation folder")
    body, opts, pid, fixed = spec.body, spec.options, spec.pid, spec.fixed
    other = None
    if spec.pipeline == "nn+nn":
        if spec.other is None:
            raise BipedError("nn+nn selection needs the other network")
        other = LoadedNet.load(spec.other)

    def factory_for(net):
        if spec.pipeline != "nn+nn":
            return make_factory(spec.pipeline, net, None, pid, body)
        if which == "checkpoint":
            return make_factory("nn+nn", net, other, None, body)
        return make_factory("nn+nn", other, net, None, body)

    log(f"select among {len(ckpts)} checkpoints of {run_dir} ({spec.pipeline}) on "
          f"{', '.join(f'{lb} ({len(c)})' for lb, c in sel_sets)}, "
          f"{spec.sweep.seconds:g} s each")  # fmt: skip
    t_all = time.time()
    rows_out: list[dict[str, Any]] = []
    nets: dict[int, Any] = {}

    def evaluate(factory, label: str, cfgs: list, epoch: int, what: str,
                 with_map: bool = False) -> tuple[dict[str, Any], float, bool]:  # fmt: skip
        """One set at one checkpoint (reused when its results file holds the same job)."""
        res_path = eval_dir / f"{label}_epoch{epoch:06d}.csv"
        job = job_description(spec.pipeline, factory, label, cfgs, spec.sweep, spec.physics,
                              body, opts)  # fmt: skip
        rows, wall, reused = run_evaluation(factory, cfgs, res_path, job, spec.sweep,
                                            spec.physics, body, opts, f"{what} {label}",
                                            res_path.with_suffix(".png") if with_map else None,
                                            reuse=spec.sweep.resume)  # fmt: skip
        return score(rows), wall, reused

    for epoch, path in ckpts:
        net = LoadedNet.load(path)
        nets[epoch] = net
        factory = factory_for(net)
        row: dict[str, Any] = {"epoch": epoch, "checkpoint": path.name,
                               "train_loss": net.info.get("loss"),
                               "val_loss": net.info.get("val_loss"), "eval_seconds": 0.0}
        for label, cfgs in sel_sets + track_sets:
            sc, wall, reused = evaluate(factory, label, cfgs, epoch, f"epoch {epoch}")
            row.update({f"{label}_{k}": v for k, v in sc.items()})
            row["eval_seconds"] += wall
            log(score_line(f"epoch {epoch:>6} {label}", sc, wall, reused))
        rows_out.append(row)
    labels = [lb for lb, _ in sel_sets]
    track_labels = [lb for lb, _ in track_sets]
    best = most_walks(rows_out, labels, "epoch")
    b_epoch = best["epoch"]
    b_net = nets[b_epoch]
    factory = factory_for(b_net)
    final_scores: dict[str, dict[str, Any]] = {lb: {k: best[f"{lb}_{k}"] for k in
                                                    ("walks", "n", "rate")} for lb in labels}
    for label, _ in track_sets:
        final_scores[label] = {k: best[f"{label}_{k}"] for k in ("walks", "n", "rate")}
    for label, cfgs in final_sets:
        sc, wall, reused = evaluate(factory, label, cfgs, b_epoch, f"selected epoch {b_epoch}",
                                    with_map=True)  # fmt: skip
        final_scores[label] = sc
        best.update({f"{label}_{k}": v for k, v in sc.items()})
        best["eval_seconds"] += wall
        log(score_line(f"selected epoch {b_epoch} {label}", sc, wall, reused))
    for r in rows_out:
        r["selected"] = int(r["epoch"] == b_epoch)
    mse = None
    if spec.mse:
        t0 = time.time()
        try:
            mse = approximation_mse(b_net, spec.data)
            log("approximation MSE of the selected network (scaled): "
                  + ", ".join(f"{k} {v:.6g}" for k, v in mse.items())
                  + f" ({time.time() - t0:.1f} s)")  # fmt: skip
        except (FileNotFoundError, ValueError) as e:
            log(f"note: no approximation MSE ({e})")
    all_labels = labels + track_labels + [lb for lb, _ in final_sets
                                          if lb not in labels + track_labels]
    write_selection_table(table, rows_out, all_labels, {
        "run": str(run_dir), "pipeline": spec.pipeline, "selection_sets": labels,
        "tracked_sets": track_labels,
        "final_sets": [lb for lb, _ in final_sets], "seconds": spec.sweep.seconds,
        "criterion": selection_criterion("epoch"),
        "selected_epoch": b_epoch})  # fmt: skip
    from biped_mj.viz.maps import selection_plot

    selection_plot(plot, rows_out, labels + track_labels, [lb for lb, _ in final_sets], b_epoch,
                   f"{run_dir.name}: success vs epoch")  # fmt: skip
    src = b_net.path
    blob = src.read_bytes()  # copied and hashed from one read
    atomic_write_bytes(run_dir / "selected.pt", blob)
    doc = {
        "epoch": b_epoch,
        "checkpoint": str(src),
        "selected": str(run_dir / "selected.pt"),
        "sha256": hashlib.sha256(blob).hexdigest(),
        "pipeline": spec.pipeline,
        "selected_network": which,
        "other_network": None if other is None else other.describe(),
        "pid": pid,
        "selection_sets": labels,
        "tracked_sets": track_labels,
        "criterion": selection_criterion("epoch"),
        "scores": final_scores,
        "mse": mse,
        "seconds": spec.sweep.seconds,
        "engine": spec.sweep.engine,
        "physics": spec.physics.to_dict(),
        "fixed": fixed,
        "table": str(table),
        "plot": str(plot),
        "eval_dir": str(eval_dir),
        "train_loss": b_net.info.get("loss"),
        "val_loss": b_net.info.get("val_loss"),
        "wall_seconds": round(time.time() - t_all, 1),
        "provenance": provenance(),
    }
    atomic_write_text(run_dir / "selected.json", json.dumps(plain(doc), indent=1) + "\n")
    log(f"selected epoch {b_epoch} ({src.name}): "
          + ", ".join(f"{lb} {100 * s['rate']:.2f} %" for lb, s in final_scores.items())
          + f"; wrote {table}, {plot}, {run_dir / 'selected.pt'}, {run_dir / 'selected.json'} "
          f"and the per-checkpoint results in {eval_dir} in {time.time() - t_all:.1f} s")
    return doc




def write_selection_table(path: Path, rows: list[dict[str, Any]], labels: list[str],
                 meta: dict[str, Any]) -> None:  # fmt: skip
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


