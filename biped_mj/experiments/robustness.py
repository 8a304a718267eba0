"""The robustness experiments of the paper's Sections 4.3-4.5: rough terrain (Tables 6 and 8,
Fig. 12), a heavier robot (Table 9) and a torque limit (Table 10).

Every controller (the CPG, the torque network, NN + PID, NN + NN) runs, untrained for the
condition, on each grid under each condition level, and for rough terrain on several terrain
draws (seeds). One *cell* is (table, controller, grid, level, seed); its result is one results
CSV (the ``grid``/``eval`` format, with the job and provenance in its header) at
``<root>/<table>/<controller>/<grid>_<level>_s<seed>.csv``. :func:`run_cells` runs the cells
whose file is missing or was made by another job (another checkpoint, physics mode, model
option...), several cells of one controller in one sweep (a full batch), resuming an
interrupted sweep from its parts folder. The table's summary (JSON and Markdown, the paper
beside ours, the ratio to the CPG) is built from whatever cell files exist by
:func:`biped_mj.reporting.robustness.summarise`, so re-running a cell updates the tables.
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from biped_mj.errors import BipedError
from biped_mj.experiments.evaluation import job_description, score
from biped_mj.experiments.grid import (
    GridResult,
    SweepSettings,
    grid_configs,
    read_header,
    read_results,
    run_grid,
    write_results,
)
from biped_mj.files import plain, provenance, sha256_file
from biped_mj.physics.config import PhysicsMode
from biped_mj.physics.terrain import PAPER_ROUGHNESS

#: The controllers of every table, in the paper's column order.
CONTROLLERS = ("cpg", "torque", "nn+pid", "nn+nn")
#: The paper's grids and the quarter grids (every 2nd u0 and ramp).
PAPER_GRIDS = ("train", "val", "test")
#: Table 9's mass scales (the paper's levels are not legible in its text).
MASS_SCALES = (1.0, 1.05, 1.10, 1.15, 1.20, 1.25, 1.30)
#: Terrain seeds of the rough-terrain table (the same for every controller).
TERRAIN_SEEDS = (0, 1, 2)


@dataclass(frozen=True)
class TableSpec:
    """One table: the condition it varies (a :class:`~biped_mj.physics.config.RunConfig`
    field), its levels and whether the terrain seed matters (rough terrain only)."""

    name: str
    axis: str
    levels: tuple[Any, ...]
    seeded: bool
    title: str


TABLES: dict[str, TableSpec] = {
    "6_8": TableSpec("6_8", "roughness", PAPER_ROUGHNESS, True,
                     "Rough terrain (Tables 6 and 8)"),
    "9": TableSpec("9", "mass_scale", MASS_SCALES, False, "Heavier robot (Table 9)"),
    "10": TableSpec("10", "torque_limit", (), False, "Torque limit (Table 10)"),
}  # fmt: skip


def table_spec(name: str) -> TableSpec:
    if name not in TABLES:
        raise BipedError(f"unknown robustness table {name!r} (known: {', '.join(TABLES)})")
    return TABLES[name]


# ----------------------------------------------------------------------------- controllers


@dataclass(frozen=True)
class ControllerSpec:
    """A controller of the tables: ``name`` (a column label, e.g. ``torque`` or
    ``torque_l2-0.05``), its pipeline (``cpg``, ``torque``, ``nn+pid``, ``nn+nn``), its
    network checkpoints and PID settings (``nn+pid``)."""

    name: str
    pipeline: str
    checkpoint: str | None = None
    replacement: str | None = None
    pid: dict[str, Any] | None = None

    def files(self) -> dict[str, str]:
        """{role: path} of the checkpoints it uses."""
        out = {}
        if self.checkpoint:
            out["checkpoint"] = self.checkpoint
        if self.replacement:
            out["replacement"] = self.replacement
        return out


def default_controllers(checkpoints: str | Path | None = None) -> dict[str, ControllerSpec]:
    """The four controllers of the tables from the selected checkpoints: the CPG (Taga's
    values), ``torque.pt``, ``position.pt`` + the PID in ``pid.json`` (the PID its data set was
    recorded and it was selected with) and ``position.pt`` + ``pid_replacement.pt``, in the
    folder ``checkpoints`` (default: ``checkpoints/`` of the working folder when there is one,
    else the shipped networks: :func:`biped_mj.learning.shipped.networks_folder`)."""
    from biped_mj.files import read_json
    from biped_mj.learning.shipped import networks_folder

    d = networks_folder(checkpoints)
    pid = read_json(d / "pid.json", "PID settings") if (d / "pid.json").exists() else None
    return {
        "cpg": ControllerSpec("cpg", "cpg"),
        "torque": ControllerSpec("torque", "torque", str(d / "torque.pt")),
        "nn+pid": ControllerSpec("nn+pid", "nn+pid", str(d / "position.pt"), pid=pid),
        "nn+nn": ControllerSpec("nn+nn", "nn+nn", str(d / "position.pt"),
                                str(d / "pid_replacement.pt")),
    }  # fmt: skip


def make_controller_factory(spec: ControllerSpec, body, options, cpg_params=None):
    """The ``configs -> controller`` factory of a controller spec (with its description)."""
    if spec.pipeline == "cpg":
        from biped_mj.control.cpg import preset
        from biped_mj.experiments.grid import cpg_factory

        params = cpg_params or preset("taga")
        factory = cpg_factory(params, options)
        factory.description = {"controller": "cpg", **params.to_dict()}
        return factory
    from biped_mj.control.pid import resolve_pid_settings
    from biped_mj.control.pipelines import LoadedNet, make_factory

    net = LoadedNet.load(spec.checkpoint)
    rep = LoadedNet.load(spec.replacement) if spec.replacement else None
    pid = resolve_pid_settings(spec.pid) if spec.pipeline == "nn+pid" and spec.pid else None
    return make_factory(spec.pipeline, net, rep, pid, body)


# ----------------------------------------------------------------------------- cells


def level_tag(axis: str, level: Any) -> str:
    """The file-name part of a level: ``r0.01``, ``m1.1``, ``tl<sha1 of the six limits>``."""
    if axis == "roughness":
        return f"r{float(level):g}"
    if axis == "mass_scale":
        return f"m{float(level):g}"
    if axis == "torque_limit":
        if np.ndim(level) == 0:
            return "tlinf" if math.isinf(float(level)) else f"tl{float(level):g}"
        vals = ",".join(f"{float(v):.6g}" for v in level)
        return "tl" + hashlib.sha1(vals.encode()).hexdigest()[:8]
    raise BipedError(f"unknown condition {axis!r}")


def controller_dir(name: str) -> str:
    return name.replace("+", "_")


@dataclass(frozen=True)
class Cell:
    """One results file: a controller on a grid under one level of the table's condition
    (and a terrain seed)."""

    table: str
    controller: str
    grid: str
    level: Any
    seed: int = 0

    @property
    def axis(self) -> str:
        return table_spec(self.table).axis

    def condition(self) -> dict[str, Any]:
        lv = self.level
        if self.axis == "torque_limit" and np.ndim(lv) > 0:
            lv = [float(v) for v in lv]
        else:
            lv = float(lv)
        return {self.axis: lv}

    def configs(self) -> list:
        level = self.level
        if self.axis == "torque_limit" and np.ndim(level) > 0:
            level = tuple(float(v) for v in level)
        fixed: dict[str, Any] = {self.axis: level}
        if table_spec(self.table).seeded:
            fixed["terrain_seed"] = int(self.seed)
        return grid_configs(self.grid, **fixed)

    def path(self, root: str | Path) -> Path:
        tag = level_tag(self.axis, self.level)
        seed = f"_s{self.seed}" if table_spec(self.table).seeded else ""
        return (Path(root) / self.table / controller_dir(self.controller)
                / f"{self.grid}_{tag}{seed}.csv")  # fmt: skip


def table_cells(table: str, controllers: Sequence[str], grids: Sequence[str],
                levels: Sequence[Any] | None = None,
                seeds: Sequence[int] | None = None) -> list[Cell]:  # fmt: skip
    """Every cell of a table, ordered level by level (all controllers of a level before the
    next level, so an interrupted run leaves whole levels); a flat level (roughness 0) has
    one seed, 0, its terrain being the same for every seed."""
    spec = table_spec(table)
    levels = spec.levels if levels is None else tuple(levels)
    if not levels:
        raise BipedError(f"table {table}: give the levels")
    seeds = (TERRAIN_SEEDS if seeds is None else tuple(seeds)) if spec.seeded else (0,)
    out = []
    for lv in levels:
        lv_seeds = (0,) if spec.seeded and float(lv) == 0.0 else seeds
        for c in controllers:
            for g in grids:
                out.extend(Cell(table, c, g, lv, s) for s in lv_seeds)
    return out


def cell_job(cell: Cell, factory, sweep: SweepSettings, physics: PhysicsMode, body, options,
             spec: ControllerSpec) -> dict[str, Any]:  # fmt: skip
    """What identifies a cell's result (a file holding the same job is complete)."""
    cfgs = cell.configs()
    job = job_description(spec.pipeline, factory, cell.grid, cfgs, sweep, physics, body, options)
    job["cell"] = {"table": cell.table, "controller": cell.controller, "grid": cell.grid,
                   "condition": cell.condition(), "seed": int(cell.seed)}  # fmt: skip
    job["checkpoints"] = {role: {"path": p, "sha256": sha256_file(p)}
                          for role, p in spec.files().items()}  # fmt: skip
    return plain(job)


def is_complete(path: Path, job: dict[str, Any]) -> bool:
    if not path.exists():
        return False
    try:
        head = read_header(path)
        return head.get("job") == job and len(read_results(path)) == job["n"]
    except (OSError, ValueError, KeyError):
        return False


def run_cells(cells: Sequence[Cell], controllers: dict[str, ControllerSpec],
              sweep: SweepSettings, physics: PhysicsMode, body, options, root: str | Path,
              parts_root: str | Path = "out/robustness.parts", cpg_params=None,
              log: Callable[[str], None] = print, dry_run: bool = False) -> list[Cell]:  # fmt: skip
    """Run every cell whose results file is not complete; returns the cells run.

    The cells of one controller and one level (every grid and seed) are one sweep; an
    interrupted sweep resumes from ``<parts_root>/<table>/<controller>_<digest>``. Each cell's
    file is written (atomically) as soon as its sweep ends.
    """
    from biped_mj.physics.params import BodyParams, Options

    body = body or BodyParams()
    options = options or Options()
    factories: dict[str, Any] = {}
    groups: dict[tuple[str, str], list[tuple[Cell, dict[str, Any]]]] = {}
    order: list[tuple[str, str]] = []
    for cell in cells:
        if cell.controller not in controllers:
            raise BipedError(f"no controller {cell.controller!r} (have {list(controllers)})")
        spec = controllers[cell.controller]
        if cell.controller not in factories:
            factories[cell.controller] = make_controller_factory(spec, body, options,
                                                                 cpg_params)  # fmt: skip
        job = cell_job(cell, factories[cell.controller], sweep, physics, body, options, spec)
        if is_complete(cell.path(root), job):
            continue
        key = (cell.controller, level_tag(cell.axis, cell.level))
        if key not in groups:
            groups[key] = []
            order.append(key)
        groups[key].append((cell, job))
    ran: list[Cell] = []
    for key in order:
        members = groups[key]
        ctrl = key[0]
        cfgs: list = []
        spans = []
        for cell, _ in members:
            c = cell.configs()
            spans.append((len(cfgs), len(cfgs) + len(c)))
            cfgs.extend(c)
        names = ", ".join(f"{c.grid}/s{c.seed}" for c, _ in members)
        log(f"{members[0][0].table} {ctrl} {key[1]}: {len(members)} cell(s) ({names}), "
            f"{len(cfgs)} configurations")  # fmt: skip
        if dry_run:
            ran.extend(c for c, _ in members)
            continue
        digest = hashlib.sha1(json.dumps([j for _, j in members], sort_keys=True,
                                         default=str).encode()).hexdigest()[:12]  # fmt: skip
        parts = None
        if sweep.resume:
            name = f"{controller_dir(ctrl)}_{key[1]}_{digest}"
            parts = Path(parts_root) / members[0][0].table / name
        t0 = time.time()
        res = run_grid(cfgs, factories[ctrl], sweep, physics, body=body, options=options,
                       parts_dir=parts, progress=False)  # fmt: skip
        wall = time.time() - t0
        for (cell, job), (a, b) in zip(members, spans, strict=True):
            rows = res.rows[a:b]
            share = round(wall * (b - a) / len(cfgs), 2)
            meta = {**provenance(), "job": job, "wall_seconds": share,
                    "sweep": {"configs": len(cfgs), "cells": len(members),
                              "wall_seconds": round(wall, 2)}}  # fmt: skip
            path = cell.path(root)
            path.parent.mkdir(parents=True, exist_ok=True)
            write_results(path, GridResult(res.configs[a:b], rows, wall, 0), meta)
            sc = score(rows)
            log(f"  {cell.grid} s{cell.seed}: {sc['walks']}/{sc['n']} walk "
                f"({100 * sc['rate']:.2f} %) -> {path}")  # fmt: skip
            ran.append(cell)
        log(f"  ({wall:.0f} s)")
        if parts is not None and parts.exists():
            shutil.rmtree(parts)
    return ran

# ----------------------------------------------------------------------------- torque limit


# ----------------------------------------------------------------- readings of the limit


#: the start-up transient left out by the "after the transient" readings (s): the CPG's first
#: second, where its torques peak before the gait settles
TRANSIENT_S = 1.0
#: bin width (N m) and range of the |torque| histograms behind the percentile readings
HIST_STEP = 1.0
HIST_MAX = 2000.0
#: the percentiles of the percentile readings
PERCENTILES = (99.0, 99.9)
#: the reading of "25 % of the highest joint torques generated" Table 10 uses (Decision D9 of
#: docs/model.md; :func:`limit_readings` names every reading)
DEFAULT_READING = "physics-all-peak-per_joint"
JOINTS = ("Tr1", "Tr2", "Tr3", "Tr4", "Tr5", "Tr6")


@dataclass
class TorqueStatistics:
    """The CPG's generated torques |Tr1..Tr6| (N m) on a set of configurations, at the physics
    rate: per configuration and joint the peak over the run and after :data:`TRANSIENT_S`, and
    histograms (bins of :data:`HIST_STEP`) of every sample, over the run and after the
    transient; a failed run counts up to its fall."""

    configs: list
    success: np.ndarray  #: (n,) bool
    peak: np.ndarray  #: (n, 6)
    peak_late: np.ndarray  #: (n, 6), after the transient
    hist: np.ndarray  #: (n, 6, bins) int64, every sample
    hist_late: np.ndarray  #: (n, 6, bins), after the transient
    physics: Any
    seconds: float


def cpg_torque_statistics(configs: Sequence, cpg_params=None, body=None, options=None,
                          physics=None, seconds: float = 10.0, nthread: int = 1,
                          progress: Callable[[int], None] | None = None,
                          ) -> TorqueStatistics:  # fmt: skip
    """Run the CPG on ``configs`` (e.g. every configuration of the training grid) and gather
    what every reading of Table 10's limit needs (:class:`TorqueStatistics`)."""
    from biped_mj.control.cpg import CPG, preset
    from biped_mj.experiments.simulate import simulate
    from biped_mj.physics.config import PhysicsMode, make_engine
    from biped_mj.physics.params import BodyParams, Options

    configs = list(configs)
    if not configs:
        raise BipedError("no configurations for the CPG's torque statistics")
    physics = physics or PhysicsMode()
    body, options = body or BodyParams(), options or Options()
    params = cpg_params or preset("taga")
    n = len(configs)
    cpg = CPG(params, n=n, u0=np.array([c.u0 for c in configs]), options=options)
    cpg.physics_rate = True
    eng = make_engine("mujoco", configs, body, options, dt=physics.dt,
                      integrator=physics.integrator, nthread=nthread)  # fmt: skip
    bins = int(round(HIST_MAX / HIST_STEP))
    peak, late = np.zeros((n, 6)), np.zeros((n, 6))
    hist = np.zeros((n, 6, bins), dtype=np.int64)
    hist_late = np.zeros((n, 6, bins), dtype=np.int64)
    joints = np.arange(6)[None, :]
    start_late = int(round(TRANSIENT_S / physics.dt))

    def observe(step: int, obs, torque: np.ndarray, engine) -> None:
        ids = engine.ids
        a = np.abs(np.asarray(torque, dtype=float))
        b = np.minimum((a / HIST_STEP).astype(np.int64), bins - 1)
        peak[ids] = np.maximum(peak[ids], a)
        np.add.at(hist, (ids[:, None], joints, b), 1)
        if step >= start_late:
            late[ids] = np.maximum(late[ids], a)
            np.add.at(hist_late, (ids[:, None], joints, b), 1)

    res = simulate(eng, cpg, seconds, observer=observe, progress=progress)
    return TorqueStatistics(configs, np.asarray(res.success.success, dtype=bool), peak, late,
                            hist, hist_late, physics, seconds)  # fmt: skip


def _percentile(hist: np.ndarray, q: float) -> np.ndarray:
    """The q-th percentile (N m, the upper edge of its bin) of each joint's pooled histogram
    (6, bins)."""
    cum = np.cumsum(hist, axis=1)
    total = cum[:, -1:]
    idx = np.argmax(cum >= np.maximum(total * q / 100.0, 1), axis=1)
    return (idx + 1) * HIST_STEP


def limit_readings(stats: TorqueStatistics, decimated: np.ndarray | None = None,
                   fraction: float = 0.25) -> list[dict[str, Any]]:  # fmt: skip
    """Every reading of "25 % of the highest joint torques generated" (sec. 4.5), each a dict
    with its name, what it reads, the six limits (``fraction`` x the statistic, N m, Tr1..Tr6)
    and the statistic itself. The readings cross:

    * the patterns: every training pattern (a failed run up to its fall) or only the successful
      ones (the data set's);
    * the statistic: the peak over every sample, the peak after the start-up transient
      (:data:`TRANSIENT_S`), or a high percentile (:data:`PERCENTILES`) of every sample;
    * the rate: the physics rate, or the decimated 100 Hz data set (``decimated``: its torque
      targets, (P, T, 6) in N m; successful patterns only);
    * one limit per joint, or one for all joints (the largest of the six).
    """
    if not (0 < fraction <= 1):
        raise BipedError(f"fraction must be in (0, 1], got {fraction!r}")
    stat: dict[tuple[str, str, str], np.ndarray] = {}
    for pats, mask in (("all", np.ones(len(stats.success), bool)), ("successful", stats.success)):
        if not mask.any():
            continue
        stat[("physics", pats, "peak")] = stats.peak[mask].max(axis=0)
        stat[("physics", pats, "peak_after_transient")] = stats.peak_late[mask].max(axis=0)
        pooled = stats.hist[mask].sum(axis=0)
        top = stats.peak[mask].max(axis=0)
        for q in PERCENTILES:  # a bin's upper edge, never above the largest sample
            stat[("physics", pats, f"p{q:g}")] = np.minimum(_percentile(pooled, q), top)
    if decimated is not None and len(decimated):
        a = np.abs(np.asarray(decimated, dtype=float)).reshape(-1, decimated.shape[-1])
        steps = decimated.shape[1]
        skip = int(round(TRANSIENT_S * steps / stats.seconds))
        stat[("decimated", "successful", "peak")] = a.max(axis=0)
        stat[("decimated", "successful", "peak_after_transient")] = np.abs(
            decimated[:, skip:]).reshape(-1, decimated.shape[-1]).max(axis=0)
        for q in PERCENTILES:
            stat[("decimated", "successful", f"p{q:g}")] = np.percentile(a, q, axis=0)
    out = []
    for (rate, pats, what), v in stat.items():
        for joints in ("per_joint", "one"):
            vals = v if joints == "per_joint" else np.full(6, v.max())
            out.append({"name": f"{rate}-{pats}-{what}-{joints}", "rate": rate,
                        "patterns": pats, "statistic": what, "joints": joints,
                        "fraction": fraction, "statistic_nm": [round(float(x), 6) for x in vals],
                        "limits": [round(float(fraction * x), 6) for x in vals]})  # fmt: skip
    return out


def torque_limits_doc(reading: dict[str, Any], source: dict[str, Any]) -> dict[str, Any]:
    """The limits file of one reading (an item of :func:`limit_readings`), with what it was
    read from (``source``: grid, configurations, walks, seconds, physics, the readings file)
    and provenance: the file ``datasets clip``, ``tune-pid --limits``, ``datasets build
    --limits`` and ``robustness --limits`` take."""
    return {"limits": list(reading["limits"]), "fraction": reading["fraction"],
            "joints": list(JOINTS), "reading": reading["name"],
            "statistic_nm": list(reading["statistic_nm"]), "source": source,
            **provenance()}  # fmt: skip
