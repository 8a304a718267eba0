"""Supervised data sets from CPG rollouts (paper sec. 3.1): ``biped-mj datasets build|info``.

For each split's grid the default CPG drives the MuJoCo biped at 10 kHz for 10 s on every
configuration; the runs that pass the success test become *patterns*. What the data sets need
is recorded at the physics rate, then decimated to 100 Hz (zero-phase equiripple FIR cascade,
passband <= 40 Hz, stopband from 50 Hz, >= 60 dB: :mod:`biped_mj.learning.decimate`), giving 1000
samples per pattern at t = 0, 0.01, ..., 9.99 s, and rescaled to [-0.5, 0.5] with the training
split's min/max (:mod:`biped_mj.learning.scaling`). Three files:

* ``torque.h5``: inputs (32) Feed1..Feed12, theta1..theta4, x1'..x14', u0, bias -> Tr1..Tr6;
* ``position.h5``: inputs (3) u0, ramp angle (deg), bias -> theta1..theta4;
* ``pid.h5``: inputs (8) theta1..4 reference, theta1..4 actual -> the six PID torques, from
  runs where the PID (:mod:`biped_mj.control.pid`) tracks each pattern's 100 Hz limb angles on the
  pattern's ramp; only the PID runs that walk are kept (documented in the file).

Feed1..Feed12 are computed from the observed state at each physics step (as a controller at
run time computes them), the torques are the CPG torques applied over that step.

Generation is chunked: every finished chunk is saved under ``<out>/.build/`` so an interrupted
build resumes; the final files are written atomically and replace existing ones (the rule of
every biped-mj command), only once the build has succeeded.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from biped_mj.errors import BipedError
from biped_mj.learning.names import (
    ANGLES,
    PID_INPUTS,
    POSITION_INPUTS,
    TORQUE_INPUT_UNITS,
    TORQUE_INPUTS,
    TORQUES,
)
from biped_mj.physics.params import DT

#: physics-rate channels recorded per step: Feed (12), theta (4), xd (14), torque (6)
REC_CHANNELS = 36
SAMPLES = 1000


class Recorder:
    """Preallocated float32 buffers, (n, T, 36), filled by the simulate() observer (also the
    recorder of the shadow-CPG rollouts, :mod:`biped_mj.experiments.aggregation`)."""

    def __init__(self, n: int, nsteps: int, feed_fn) -> None:
        self.buf = np.zeros((n, nsteps, REC_CHANNELS), dtype=np.float32)
        self.nsteps = nsteps
        self.feed_fn = feed_fn

    def __call__(self, step: int, obs, torque: np.ndarray, engine) -> None:
        if step >= self.nsteps:
            return
        rows = self.buf[engine.ids, step]
        rows[:, :12] = self.feed_fn(obs.theta, obs.omega[:, 2:], obs.fg_vertical)
        rows[:, 12:16] = obs.theta
        rows[:, 16:30] = obs.xd
        rows[:, 30:36] = torque
        self.buf[engine.ids, step] = rows


def record_cpg_patterns(configs, cpg_params, body, options, seconds, progress=None):
    """Simulate configurations with the CPG; return (result, decimated (P, 1000, 36) of walks)."""
    from biped_mj.control.cpg import CPG
    from biped_mj.experiments.simulate import simulate
    from biped_mj.learning.decimate import decimate, design
    from biped_mj.physics.config import make_engine

    nsteps = int(round(seconds / DT))
    cpg = CPG(cpg_params, n=len(configs), u0=np.array([c.u0 for c in configs]), options=options)
    cpg.physics_rate = True
    rec = Recorder(len(configs), nsteps, cpg.feedback)
    eng = make_engine("mujoco", configs, body, options)
    res = simulate(eng, cpg, seconds, progress=progress, count_sim_steps=True, observer=rec)
    ok = np.flatnonzero(res.success.success)
    dec = decimate(rec.buf[ok], design(), axis=1) if len(ok) else np.zeros((0, SAMPLES, 36))
    return res, dec.astype(np.float32)


def _chunks(items: list, size: int) -> list[list]:
    return [items[i : i + size] for i in range(0, len(items), size)]


def build_split(name, configs, cpg_params, body, options, seconds, work: Path, chunk: int,
                bar) -> dict[str, Any]:  # fmt: skip
    """Record one split (resumable per chunk); returns the patterns and the full verdict table."""
    recs, tables = [], []
    for ci, cfgs in enumerate(_chunks(configs, chunk)):
        part = work / f"{name}_{ci:04d}.npz"
        if part.exists():
            rec, table = _read_part(part, len(cfgs))
            recs.append(rec)
            tables.append(table)
            bar.update(len(cfgs) * int(round(seconds / DT)))
            continue
        done = [0]

        def prog(k, done=done):
            done[0] += k
            bar.update(k)

        res, dec = record_cpg_patterns(cfgs, cpg_params, body, options, seconds, prog)
        bar.update(len(cfgs) * int(round(seconds / DT)) - done[0])
        table = [{**c.to_dict(), **r} for c, r in zip(cfgs, res.success.to_records(), strict=True)]
        from biped_mj.files import atomic_path, plain

        with atomic_path(part) as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, rec=dec, table=np.array(json.dumps(plain(table))))
        recs.append(dec)
        tables.append(table)
    table = [r for t in tables for r in t]
    rec = np.concatenate(recs) if recs else np.zeros((0, SAMPLES, 36), np.float32)
    walked = [r for r in table if r["success"]]
    return {"rec": rec, "table": table, "walked": walked}


def _read_part(part: Path, n: int) -> tuple[np.ndarray, list[dict[str, Any]]]:
    """The recording and verdicts of a finished chunk of ``n`` configurations; a file that is
    not one is a BipedError naming it."""
    import zipfile
    import zlib

    try:
        with np.load(part, allow_pickle=False) as z:
            rec, table = z["rec"], json.loads(str(z["table"]))
    except (zipfile.BadZipFile, zlib.error, EOFError, ValueError, OSError, KeyError,
            AttributeError, TypeError) as e:  # fmt: skip
        reason = " ".join(str(e).split()) or type(e).__name__
        raise BipedError(f"partial build {part} is unreadable ({reason}); delete it or pass "
                         "--force to discard the partial build") from None  # fmt: skip
    ok = isinstance(table, list) and len(table) == n and all(isinstance(r, dict) for r in table)
    if not ok or len(rec) != sum(bool(r.get("success")) for r in table):
        raise BipedError(f"partial build {part} does not hold {n} configurations; delete it or "
                         "pass --force to discard the partial build")  # fmt: skip
    return rec, table


def _pattern_columns(walked: list[dict]) -> dict[str, np.ndarray]:
    cols = {}
    for k in ("u0", "ramp_deg", "mean_speed", "min_height", "max_jump"):
        cols[k] = np.array([float(r[k]) if r[k] is not None else math.nan for r in walked])
    return cols


def torque_split(data) -> tuple[np.ndarray, np.ndarray]:
    rec = data["rec"]
    p = len(rec)
    u0 = np.array([r["u0"] for r in data["walked"]], dtype=np.float32)
    x = np.empty((p, rec.shape[1], 32), np.float32)
    x[:, :, :30] = rec[:, :, :30]
    x[:, :, 30] = u0[:, None]
    x[:, :, 31] = 1.0
    return x, rec[:, :, 30:36]


def position_split(data) -> tuple[np.ndarray, np.ndarray]:
    rec = data["rec"]
    p = len(rec)
    x = np.empty((p, rec.shape[1], 3), np.float32)
    x[:, :, 0] = np.array([r["u0"] for r in data["walked"]])[:, None]
    x[:, :, 1] = np.array([r["ramp_deg"] for r in data["walked"]])[:, None]
    x[:, :, 2] = 1.0
    return x, rec[:, :, 12:16]


def build(out: Path, grids: dict[str, list], cpg_params, body, options, seconds: float = 10.0,
          chunk: int = 64, force: bool = False, pid: dict | None = None,
          command: str = "", progress: bool = True, log=print,
          grid_results: Path | None = None,
          splits: tuple[str, ...] | None = None,
          write: tuple[str, ...] = ("torque", "position"),
          pid_path: Path | None = None,
          pid_source: dict[str, str] | None = None) -> dict[str, Any]:  # fmt: skip
    """Build torque.h5, position.h5 (those of ``write``) and pid.h5 (unless pid is None, at
    ``pid_path``, default ``out/pid.h5``) in ``out``.

    ``splits`` (default: all of ``grids``) are the splits recorded and written; the resume
    manifest still describes every grid, so a build of ``("train",)`` and a later full build
    share their finished chunks (the training split, which fixes the scaling, is the same).
    The manifest holds only the CPG's settings: a build of pid.h5 alone with another PID
    (``write=()``, e.g. under a torque limit) reuses a full build's finished chunks.

    With a PID ``torque_limit`` (one number or six, N m) the PID's torques are clipped, and
    so are the decimated targets of pid.h5 (the decimation filter's ripple would otherwise
    overshoot the limit where the PID saturates): ``|Tr_j| <= limit_j`` in the file, whose
    ``pid`` attribute records the limit (``pid_source``: where the settings came from).
    """
    from tqdm import tqdm

    from biped_mj.learning.dataset_files import SplitData, write_dataset
    from biped_mj.learning.decimate import design
    from biped_mj.learning.scaling import MinMaxScaling

    out.mkdir(parents=True, exist_ok=True)
    work = out / ".build"
    manifest = {"grids": {k: [c.to_dict() for c in v] for k, v in grids.items()},
                "cpg": cpg_params.to_dict(), "seconds": seconds, "chunk": chunk,
                "body": body.__dict__, "options": options.__dict__}  # fmt: skip
    _check_manifest(work, manifest, force)
    nsteps = int(round(seconds / DT))
    t0 = time.time()
    data = {}
    for split, cfgs in grids.items():
        if splits is not None and split not in splits:
            continue
        bar = tqdm(total=len(cfgs) * nsteps, desc=f"CPG {split}", unit="sim-step",
                   unit_scale=True, disable=not progress)  # fmt: skip
        data[split] = build_split(split, cfgs, cpg_params, body, options, seconds, work, chunk,
                                  bar)  # fmt: skip
        bar.close()
        n, k = len(cfgs), len(data[split]["walked"])
        log(f"{split}: {k} of {n} configurations walk ({100 * k / n:.2f} %)")
        if grid_results is not None:
            _write_grid_results(grid_results, split, cfgs, data[split]["table"], cpg_params,
                                seconds, command)  # fmt: skip
            log(f"wrote {grid_results / f'cpg_mujoco_{split}.csv'} and "
                f"{grid_results / f'cpg_mujoco_{split}.png'}")
    if "train" in data and not data["train"]["walked"]:
        raise BipedError(f"the CPG walks on none of the {len(grids['train'])} training "
                         f"configurations in {seconds:g} s: no patterns to build the data sets "
                         f"from (the finished chunks are kept in {work})")  # fmt: skip
    filt = design().to_attrs()
    common = {"cpg_params": cpg_params.to_dict(), "body": body.__dict__,
              "options": options.__dict__, "filter": filt, "seconds": seconds,
              "grids": {k: _grid_desc(grids[k]) for k in data},
              "table2": {k: {"configurations": len(v["table"]), "patterns": len(v["walked"])}
                         for k, v in data.items()}}  # fmt: skip
    summary = {"table2": common["table2"]}
    for scenario, fn, in_names, in_units, out_names, out_units in (
        ("torque", torque_split, TORQUE_INPUTS, TORQUE_INPUT_UNITS, TORQUES, ["N m"] * 6),
        ("position", position_split, POSITION_INPUTS, ["1", "deg", "1"], ANGLES, ["rad"] * 4),
    ):
        if scenario not in write:
            continue
        splits = {s: SplitData(*fn(d), patterns=_pattern_columns(d["walked"]))
                  for s, d in data.items()}  # fmt: skip
        s_in = MinMaxScaling.fit(splits["train"].inputs, in_names)
        s_out = MinMaxScaling.fit(splits["train"].outputs, out_names)
        path = write_dataset(out / f"{scenario}.h5", scenario, splits, in_names, out_names,
                             in_units, out_units, s_in, s_out, meta=common, command=command,
                             overwrite=True)  # fmt: skip
        log(f"wrote {path}")
    if pid:
        from biped_mj.experiments.pid_data import build_pid_split

        splits = {}
        pid_counts = {}
        for split, d in data.items():
            refs = d["rec"][:, :, 12:16]
            walked = d["walked"]
            x, y, cols, n_ok = build_pid_split(refs, walked, body, options, pid, seconds,
                                               progress=progress, desc=f"PID {split}")  # fmt: skip
            splits[split] = SplitData(x, y, patterns=cols)
            pid_counts[split] = {"patterns": len(walked), "pid_walks": n_ok}
            log(f"PID {split}: walks on {n_ok} of {len(walked)} patterns")
        summary["pid_counts"] = pid_counts
        if len(splits["train"].inputs) == 0:
            log("the PID walked on no training pattern: pid.h5 not written (try tuned gains: "
                "biped-mj tune-pid, then --pid-gains KP,KI,KD)")
            summary["wall_seconds"] = round(time.time() - t0, 1)
            return summary
        s_in = MinMaxScaling.fit(splits["train"].inputs, PID_INPUTS)
        s_out = MinMaxScaling.fit(splits["train"].outputs, TORQUES)
        meta = {**common, "pid": pid, "pid_counts": pid_counts,
                "pid_torque_limit": pid.get("torque_limit")}  # fmt: skip
        if pid.get("torque_limit") is not None:
            meta["pid_targets"] = ("the PID's torques, clipped to its torque_limit (N m, one "
                                   "for every joint or Tr1..Tr6) before and after decimation")
        if pid_source:
            meta["pid_source"] = pid_source
        path = write_dataset(pid_path or out / "pid.h5", "pid", splits, PID_INPUTS, TORQUES,
                             ["rad"] * 8, ["N m"] * 6, s_in, s_out, meta=meta,
                             command=command, overwrite=True)  # fmt: skip
        log(f"wrote {path}")
    log(f"the recorded CPG patterns stay in {work} (a later build of the same settings reuses "
        "them)")
    summary["wall_seconds"] = round(time.time() - t0, 1)
    return summary


def _write_grid_results(out: Path, split, cfgs, table, cpg_params, seconds, command) -> None:
    """The sweep's verdicts as a grid results file and map (same as ``biped-mj grid``)."""
    from biped_mj.experiments.grid import RESULT_COLUMNS, GridResult, write_results
    from biped_mj.viz.maps import success_map

    rows = [{k: r.get(k) for k in RESULT_COLUMNS} for r in table]
    for r in rows:
        r["success"] = int(bool(r["success"]))
    res = GridResult(list(cfgs), rows, 0.0, 0)
    meta = {"package": "biped-mj", "command": command, "engine": "mujoco", "seconds": seconds,
            "grid": split, "cpg": cpg_params.to_dict(),
            "source": "datasets build sweep"}  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    write_results(out / f"cpg_mujoco_{split}.csv", res, meta)
    success_map(rows, out / f"cpg_mujoco_{split}.png", f"CPG (MuJoCo) {split}")


def _grid_desc(cfgs: list) -> dict[str, Any]:
    u = sorted({c.u0 for c in cfgs})
    r = sorted({c.ramp_deg for c in cfgs})
    return {"n": len(cfgs), "u0": [u[0], u[-1], len(u)], "ramp_deg": [r[0], r[-1], len(r)]}


def _check_manifest(work: Path, manifest: dict, force: bool = False) -> None:
    """Resume a partial build of the same settings; one of other settings (or unreadable) is
    refused, or discarded with ``force`` (a partial build of the same settings is kept)."""
    import shutil

    from biped_mj.files import atomic_write_text, differences, plain, read_json

    manifest = plain(manifest, default=str)
    path = work / "manifest.json"
    if work.exists():
        old = None
        try:
            old = read_json(path, "partial build manifest") if path.exists() else None
            same = old == manifest
        except BipedError:
            if not force:
                raise
            same = False
        if not same and any(work.iterdir()):
            if not force:
                why = (f" ({differences(old, manifest)})" if isinstance(old, dict)
                       else " (no manifest)")  # fmt: skip
                raise BipedError(f"{work} holds a partial build with other settings{why}; "
                                 "rerun with those, delete it, or pass --force to discard "
                                 "it")  # fmt: skip
            shutil.rmtree(work)  # other settings: discarded, never mixed in
    work.mkdir(exist_ok=True)
    if not path.exists():
        atomic_write_text(path, json.dumps(manifest))
