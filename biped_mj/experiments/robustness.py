"""The robustness experiments of the paper's Sections 4.3-4.5: rough terrain (Tables 6 and 8,
Fig. 12), a heavier robot (Table 9) and a torque limit (Table 10).

Every controller (the CPG, the torque network, NN + PID, NN + NN) runs, untrained for the
condition, on each grid under each condition level, and for rough terrain on several terrain
draws (seeds). One *cell* is (table, controller, grid, level, seed); its result is one results
CSV (the ``grid``/``eval`` format, with the job and provenance in its header) at
``<root>/<table>/<controller>/<grid>_<level>_s<seed>.csv``. :func:`run_cells` runs the cells
whose file is missing or was made by another job (another checkpoint, physics mode, model
option...), several cells of one controller in one sweep (a full batch), resuming an
interrupted sweep from its parts folder. :func:`summarise` builds the table's summary
(JSON and Markdown, the paper beside ours, the ratio to the CPG) from whatever cell files
exist, so re-running a cell updates the tables.
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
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
from biped_mj.files import atomic_write_text, plain, provenance, sha256_file
from biped_mj.physics.config import Physics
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


def default_controllers(checkpoints: str | Path = "checkpoints") -> dict[str, ControllerSpec]:
    """The four controllers of the tables from the selected checkpoints: the CPG (Taga's
    values), ``torque.pt``, ``position.pt`` + the PID in ``pid.json`` (the PID its data set was
    recorded and it was selected with) and ``position.pt`` + ``pid_replacement.pt``."""
    from biped_mj.files import read_json

    d = Path(checkpoints)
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


def cell_job(cell: Cell, factory, sweep: SweepSettings, physics: Physics, body, options,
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
              sweep: SweepSettings, physics: Physics, body, options, root: str | Path,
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


# ----------------------------------------------------------------------------- summaries


@dataclass
class CellResult:
    """A cell file read back: its cell, walks, configurations and header."""

    controller: str
    grid: str
    condition: dict[str, Any]
    seed: int
    walks: int
    configs: int
    header: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None


def read_cells(root: str | Path, table: str) -> list[CellResult]:
    """Every cell file of a table under ``root`` (files without a cell record are skipped)."""
    out = []
    for path in sorted((Path(root) / table).glob("*/*.csv")):
        head = read_header(path)
        cell = (head.get("job") or {}).get("cell")
        if not cell or cell.get("table") != table:
            continue
        rows = read_results(path)
        sc = score(rows)
        out.append(CellResult(cell["controller"], cell["grid"], cell["condition"],
                              int(cell["seed"]), sc["walks"], sc["n"], head, path))  # fmt: skip
    return out


def _cond_key(cond: dict[str, Any]) -> str:
    return json.dumps(cond, sort_keys=True)


def summary_rows(results: Sequence[CellResult]) -> list[dict[str, Any]]:
    """One row per (controller, grid, condition): success % averaged over the seeds, the
    spread (sample std over seeds), walks (mean), configurations and the ratio to the CPG
    (mean success / the CPG's mean success on the same grid, condition and seeds; None when
    the CPG has none or walks nowhere)."""
    groups: dict[tuple[str, str, str], list[CellResult]] = {}
    for r in results:
        groups.setdefault((r.controller, r.grid, _cond_key(r.condition)), []).append(r)
    rows = []
    for (ctrl, grid, ck), rs in groups.items():
        rs = sorted(rs, key=lambda r: r.seed)
        pct = np.array([100.0 * r.walks / r.configs for r in rs])
        row: dict[str, Any] = {
            "controller": ctrl, "grid": grid, "condition": json.loads(ck),
            "seeds": [r.seed for r in rs],
            "success_pct": round(float(pct.mean()), 3),
            "walks": float(np.mean([r.walks for r in rs])) if len(rs) > 1 else rs[0].walks,
            "configs": rs[0].configs,
        }  # fmt: skip
        if len(rs) > 1:
            row["spread_pct"] = round(float(pct.std(ddof=1)), 3)
            row["per_seed_pct"] = [round(float(p), 3) for p in pct]
        rows.append(row)
    by = {(r["controller"], r["grid"], _cond_key(r["condition"])): r for r in rows}
    for r in rows:
        cpg = by.get(("cpg", r["grid"], _cond_key(r["condition"])))
        ratio = None
        if cpg is not None and cpg["seeds"] == r["seeds"] and cpg["success_pct"] > 0:
            ratio = round(r["success_pct"] / cpg["success_pct"], 3)
        r["cpg_ratio"] = ratio
    return rows


def protocol(results: Sequence[CellResult]) -> dict[str, Any]:
    """The protocol the cells share (grids, physics, seconds, seeds, checkpoints), from their
    headers; a field on which cells differ is listed with every value."""
    grids = sorted({r.grid for r in results})
    phys = sorted({json.dumps(r.header["job"]["physics"], sort_keys=True) for r in results})
    modes = sorted({json.loads(p)["mode"] for p in phys})
    secs = sorted({r.header["job"]["seconds"] for r in results})
    seeds = sorted({r.seed for r in results})
    ckpts: dict[str, Any] = {}
    for r in results:
        for role, c in (r.header["job"].get("checkpoints") or {}).items():
            name = Path(c["path"]).stem
            if name in ("selected", "last") or name.startswith("ckpt_"):
                name = f"{r.controller}_{role}"
            ckpts.setdefault(name, {"path": c["path"], "sha256": c["sha256"]})
    opts = sorted({json.dumps(r.header["job"]["options"], sort_keys=True) for r in results})
    return {"grids": grids, "physics": modes[0] if len(modes) == 1 else modes,
            "physics_detail": [json.loads(p) for p in phys],
            "seconds": secs[0] if len(secs) == 1 else secs, "seeds": seeds,
            "checkpoints": ckpts, "options": [json.loads(o) for o in opts]}  # fmt: skip


def confirmation(results: Sequence[CellResult],
                 other: Sequence[CellResult]) -> list[dict[str, Any]]:  # fmt: skip
    """Cells run in another physics mode (``other``, e.g. exact) against ``results``: for each
    cell of ``other``, the cell of ``results`` with the same controller, condition, seed and
    paper grid (``sub8_train`` is compared with ``sub4_train``: every 8th point is also every
    4th), on the configurations they share: walks in each mode and the share of configurations
    with the same verdict."""
    from biped_mj.experiments.grid import read_results

    out = []
    for o in other:
        base = o.grid.rpartition("_")[2]
        match = [r for r in results if r.controller == o.controller and r.seed == o.seed
                 and r.grid.rpartition("_")[2] == base
                 and _cond_key(r.condition) == _cond_key(o.condition)]  # fmt: skip
        if not match or o.path is None:
            continue
        b = {(x["u0"], x["ramp_deg"]): int(x["success"]) for x in read_results(o.path)}
        r = max(match, key=lambda m: len(set(b) & {(x["u0"], x["ramp_deg"])
                                                  for x in read_results(m.path)}))  # fmt: skip
        a = {(x["u0"], x["ramp_deg"]): int(x["success"]) for x in read_results(r.path)}
        common = [k for k in b if k in a]
        if not common:
            continue
        mode_a = r.header["job"]["physics"]["mode"]
        mode_b = o.header["job"]["physics"]["mode"]
        wa, wb = sum(a[k] for k in common), sum(b[k] for k in common)
        same = sum(a[k] == b[k] for k in common)
        out.append({"controller": o.controller, "grid": o.grid, "compared_with": r.grid,
                    "condition": o.condition, "seed": o.seed, "configs": len(common),
                    "walks": {mode_a: wa, mode_b: wb},
                    "success_pct": {mode_a: round(100 * wa / len(common), 3),
                                    mode_b: round(100 * wb / len(common), 3)},
                    "verdict_agreement_pct": round(100 * same / len(common), 2)})  # fmt: skip
    return out


def summarise(root: str | Path, table: str, paper: dict[str, Any], command: str,
              json_out: str | Path, md_out: str | Path, notes: Sequence[str] = (),
              figure: str | Path | None = None,
              confirm_root: str | Path | None = None) -> dict[str, Any]:  # fmt: skip
    """Write a table's summary JSON and Markdown from its cell files under ``root``; returns
    the summary. ``paper`` maps controller -> grid -> level text -> the paper's % (with a
    ``page`` entry), ``notes`` are lines for the Markdown; cells of the same table under
    ``confirm_root`` (another physics mode) are compared with ours (``confirmation``)."""
    results = read_cells(root, table)
    if not results:
        raise BipedError(f"no results for table {table} under {Path(root) / table}")
    rows = summary_rows(results)
    spec = table_spec(table)
    doc = {"table": table, "paper": paper, "protocol": protocol(results), "command": command,
           "provenance": provenance(), "rows": rows}  # fmt: skip
    if confirm_root is not None and (Path(confirm_root) / table).is_dir():
        doc["confirmation"] = confirmation(results, read_cells(confirm_root, table))
    atomic_write_text(json_out, json.dumps(plain(doc), indent=1) + "\n")
    atomic_write_text(md_out, markdown(doc, spec, notes))
    if figure is not None and spec.axis == "roughness":
        from biped_mj.viz.plots import lines_with_spread

        series: dict[str, list[tuple[float, float, float]]] = {}
        for r in rows:
            series.setdefault(f"{r['controller']} {r['grid']}", []).append(
                (r["condition"]["roughness"], r["success_pct"], r.get("spread_pct", 0.0)))
        for ctrl in sorted({r["controller"] for r in rows}):  # the paper's training grid
            pts = (paper.get(ctrl) or {}).get("train") or {}
            if pts:
                series[f"{ctrl} paper-train"] = [(float(k), float(v), 0.0)
                                                 for k, v in pts.items()]  # fmt: skip
        lines_with_spread(series, figure, "roughness multiplier (m)", "walking success (%)",
                          f"Fig. 12: success against roughness ({doc['protocol']['physics']} "
                          f"physics, mean +- std over terrain seeds)")  # fmt: skip
    return doc


def _level_text(axis: str, cond: dict[str, Any]) -> str:
    v = cond[axis]
    if isinstance(v, list):
        return "[" + ", ".join(f"{x:.4g}" for x in v) + "]"
    return f"{v:g}"


def markdown(doc: dict[str, Any], spec: TableSpec, notes: Sequence[str] = ()) -> str:
    """The table as Markdown: per level and grid, ours (mean +- spread, walks/configs) and the
    paper's number for each controller, and each network's ratio to the CPG."""
    rows = doc["rows"]
    paper = doc["paper"]
    ctrls = [c for c in CONTROLLERS if any(r["controller"] == c for r in rows)]
    ctrls += sorted({r["controller"] for r in rows} - set(ctrls))
    by = {(r["controller"], r["grid"], _level_text(spec.axis, r["condition"])): r for r in rows}
    levels = sorted({_level_text(spec.axis, r["condition"]) for r in rows},
                    key=lambda t: (len(t) if t.startswith("[") else 0, t if t.startswith("[")
                                   else float(t)))  # fmt: skip
    grids = sorted({r["grid"] for r in rows}, key=lambda g: [
        i for i, b in enumerate(PAPER_GRIDS) if g.endswith(b)] or [9])  # fmt: skip
    p = doc["protocol"]
    out = [f"# {spec.title}", "",
           f"Physics: {p['physics']}; {p['seconds']} s per run; grids {', '.join(p['grids'])}; "
           f"terrain seeds {p['seeds']}. Command: `{doc['command']}`.", "",
           "Each cell: ours, success % (mean over seeds +- sample std, walks / configurations), "
           "then the paper's % on the full grid in brackets; `x` = ratio to the CPG on the "
           "same configurations, condition and seeds.", ""]  # fmt: skip
    out += [f"- {n}" for n in notes] + ([""] if notes else [])
    head = f"| {spec.axis} | grid | " + " | ".join(ctrls) + " |"
    out += [head, "|" + "---|" * (2 + len(ctrls))]
    for lv in levels:
        for g in grids:
            if not any((c, g, lv) in by for c in ctrls):
                continue  # a grid not run at this level (the paper's numbers are in the JSON)
            cells = []
            for c in ctrls:
                r = by.get((c, g, lv))
                base = g.rpartition("_")[2]
                key = "limit" if spec.axis == "torque_limit" else lv
                pv = ((paper.get(c) or {}).get(base) or {}).get(key)
                ptxt = f" [{pv:g}]" if isinstance(pv, int | float) else ""
                if r is None:
                    cells.append("-" + ptxt)
                    continue
                sp = f" +- {r['spread_pct']:.1f}" if "spread_pct" in r else ""
                w = r["walks"]
                wt = f"{w:.1f}" if isinstance(w, float) and not float(w).is_integer() else f"{w:g}"
                ratio = f", x{r['cpg_ratio']:.2f}" if r["cpg_ratio"] is not None and c != "cpg" \
                    else ""  # fmt: skip
                cells.append(f"{r['success_pct']:.2f}{sp} ({wt}/{r['configs']}{ratio}){ptxt}")
            out.append(f"| {lv} | {g} | " + " | ".join(cells) + " |")
    if spec.axis == "torque_limit":  # the paper's columns, ours or not
        cols = [k for k, v in paper.items() if isinstance(v, dict) and "train" in v]
        out += ["", "The paper's Table 10 (full grids, train / val / test %): " + "; ".join(
            f"{k} " + " / ".join(f"{paper[k][g]['limit']:g}" for g in PAPER_GRIDS if g in paper[k])
            for k in cols) + "."]  # fmt: skip
    conf = doc.get("confirmation") or []
    if conf:
        out += ["", "## Confirmation in another physics mode", "",
                "| controller | grid (cells compared) | condition | seed | configs | walks | "
                "verdict agreement |",
                "|---|---|---|---|---|---|---|"]  # fmt: skip
        for c in conf:
            walks = ", ".join(f"{k} {v}" for k, v in c["walks"].items())
            out.append(f"| {c['controller']} | {c['grid']} vs {c['compared_with']} | "
                       f"{json.dumps(c['condition'])} | "
                       f"{c['seed']} | {c['configs']} | {walks} | "
                       f"{c['verdict_agreement_pct']:.1f} % |")  # fmt: skip
    return "\n".join(out) + "\n"


# ----------------------------------------------------------------------------- the paper


def paper_numbers(table: str) -> dict[str, Any]:
    """The paper's numbers for a table's summary, from :mod:`biped_mj.experiments.paper` (their
    one home): controller -> grid -> level -> success % (full grids), with ``page``; Table 10's
    columns are keyed as this module's controllers (``torque_l2-<L2>`` for the retrained torque
    networks, ``nn+pid_limit``, ``nn+nn_limit``) with level ``limit``; Table 9 (whose numbers
    the text lost) carries the paper's claims instead."""
    from biped_mj.experiments import paper

    table_spec(table)
    out: dict[str, Any] = {}
    if table == "6_8":
        items = ("Table 6", "Table 8")
        for item in items:
            for c in paper.cells(item):
                lv = f"{c.cond()['roughness']:g}"
                out.setdefault(c.controller, {}).setdefault(c.split, {})[lv] = c.pct
    elif table == "10":
        items = ("Table 10",)
        names = {"cpg": "cpg", "nn+pid": "nn+pid_limit", "nn+nn": "nn+nn_limit"}
        for c in paper.cells("Table 10"):
            name = names.get(c.controller) or f"torque_l2-{c.cond()['l2']:g}"
            out.setdefault(name, {}).setdefault(c.split, {})["limit"] = c.pct
        out["pid_gains_limited"] = list(paper.ITEMS["Table 10"].facts["pid_gains_limited"])
    else:
        items = ("Table 9",)
        out["claims"] = {cl.key: cl.text for cl in paper.ITEMS["Table 9"].claims}
        out["note"] = "the text lost the body of Table 9 (its levels and numbers)"
    out["page"] = "; ".join(f"{i} (p. {paper.ITEMS[i].page}, {paper.ITEMS[i].where})"
                            for i in items)  # fmt: skip
    return out


# ----------------------------------------------------------------------------- torque limit


def cpg_peak_torques(configs: Sequence, cpg_params=None, body=None, options=None,
                     physics=None, seconds: float = 10.0,
                     nthread: int = 1) -> dict[str, Any]:  # fmt: skip
    """The largest |Tr1..Tr6| (N m) the CPG applies, at the physics rate, over the runs of
    ``configs`` that pass the success test (the training data set's successful patterns, when
    ``configs`` is the training grid); returns ``{"peak": [6], "walks": n, "configs": n,
    "argmax": [6 (u0, ramp)]}``."""
    from biped_mj.control.cpg import CPG, preset
    from biped_mj.experiments.simulate import simulate
    from biped_mj.physics.config import Physics, make_engine
    from biped_mj.physics.params import BodyParams, Options

    configs = list(configs)
    if not configs:
        raise BipedError("no configurations for the peak CPG torques")
    physics = physics or Physics()
    body, options = body or BodyParams(), options or Options()
    params = cpg_params or preset("taga")
    cpg = CPG(params, n=len(configs), u0=np.array([c.u0 for c in configs]), options=options)
    cpg.physics_rate = True
    eng = make_engine("mujoco", configs, body, options, dt=physics.dt,
                      integrator=physics.integrator, nthread=nthread)  # fmt: skip
    peak = np.zeros((len(configs), 6))

    def observe(step: int, obs, torque: np.ndarray, engine) -> None:
        ids = engine.ids
        peak[ids] = np.maximum(peak[ids], np.abs(np.asarray(torque, dtype=float)))

    res = simulate(eng, cpg, seconds, observer=observe)
    ok = np.flatnonzero(res.success.success)
    if len(ok) == 0:
        raise BipedError("no configuration walks: no peak torques")
    best = peak[ok].max(axis=0)
    arg = ok[peak[ok].argmax(axis=0)]
    return {"peak": [float(v) for v in best], "walks": int(len(ok)), "configs": len(configs),
            "argmax": [[configs[i].u0, configs[i].ramp_deg] for i in arg]}  # fmt: skip


def torque_limits_doc(peaks: dict[str, Any], fraction: float, source: str,
                      physics) -> dict[str, Any]:  # fmt: skip
    """The limits file: ``fraction`` of each joint's peak CPG torque, with how it was made."""
    if not (0 < fraction <= 1):
        raise BipedError(f"fraction must be in (0, 1], got {fraction!r}")
    return {"limits": [round(fraction * p, 6) for p in peaks["peak"]], "fraction": fraction,
            "joints": ["Tr1", "Tr2", "Tr3", "Tr4", "Tr5", "Tr6"], **peaks,
            "source": source, "physics": physics.to_dict(), **provenance()}  # fmt: skip


# ----------------------------------------------------------------------------- terrain readings


def reading_curves(files: Sequence[str | Path], flat: str | Path,
                   paper_flat: float = 32.1) -> dict[str, Any]:  # fmt: skip
    """The CPG's success against roughness under each terrain reading, from ``grid`` results
    files (same grid, each with its ``options.terrain``/``terrain_contact`` and fixed
    roughness and seed in its header) and the flat-ground run ``flat`` of the same grid: per
    file the walks, the ratio to flat ground, the verdicts flipped against flat ground (walks
    lost, walks gained) and the paper's ratio (Table 6's training grid, to its 32.1 %)."""
    flat_rows = read_results(flat)
    base = {(r["u0"], r["ramp_deg"]): int(r["success"]) for r in flat_rows}
    n_flat = sum(base.values())
    paper = paper_numbers("6_8")["cpg"]["train"]
    out = []
    for f in files:
        head = read_header(f)
        opts = head.get("options") or {}
        fixed = (head.get("grid") or {}).get("fixed") or {}
        rows = read_results(f)
        got = {(r["u0"], r["ramp_deg"]): int(r["success"]) for r in rows}
        lost = sum(1 for k, v in base.items() if v and not got.get(k, 0))
        gained = sum(1 for k, v in got.items() if v and not base.get(k, 0))
        walks = sum(got.values())
        r = float(fixed.get("roughness", 0.0))
        p = paper.get(f"{r:g}")
        out.append({"reading": opts.get("terrain", "step"),
                    "contact": opts.get("terrain_contact", "foot"), "roughness": r,
                    "seed": int(fixed.get("terrain_seed", 0)), "configs": len(rows),
                    "walks": walks, "ratio_to_flat": round(walks / n_flat, 3) if n_flat else None,
                    "lost": lost, "gained": gained,
                    "paper_ratio": round(p / paper_flat, 3) if p is not None else None,
                    "file": str(f)})  # fmt: skip
    out.sort(key=lambda d: (d["reading"], d["contact"], d["roughness"], d["seed"]))
    return {"flat": {"file": str(flat), "walks": n_flat, "configs": len(flat_rows),
                     "physics": read_header(flat).get("physics")}, "rows": out}  # fmt: skip


def readings_markdown(doc: dict[str, Any]) -> str:
    """:func:`reading_curves` as a Markdown table: one row per roughness, one column per
    reading (walks, ratio to flat ground, walks lost / gained), the paper's ratio last."""
    rows = doc["rows"]
    keys = sorted({(r["reading"], r["contact"]) for r in rows})
    levels = sorted({r["roughness"] for r in rows})
    by = {(r["reading"], r["contact"], r["roughness"]): r for r in rows if r["seed"] == 0}
    f = doc["flat"]
    out = ["# The CPG on rough terrain under each terrain reading", "",
           f"Flat ground: {f['walks']}/{f['configs']} walk ({f['file']}; physics "
           f"{(f.get('physics') or {}).get('mode', '?')}). Each cell: walks, ratio to flat "
           "ground, verdicts flipped against flat ground (-lost / +gained). Paper: its CPG's "
           "training-grid success at that multiplier / its 32.1 % on level ground (Table 6).",
           "", "| roughness (m) | " + " | ".join(f"{a} / {b}" for a, b in keys)
           + " | paper ratio |", "|---|" + "---|" * (len(keys) + 1)]  # fmt: skip
    for lv in levels:
        cells = []
        for a, b in keys:
            r = by.get((a, b, lv))
            cells.append("-" if r is None else f"{r['walks']} (x{r['ratio_to_flat']:.2f}; "
                         f"-{r['lost']} +{r['gained']})")  # fmt: skip
        pr = next((r["paper_ratio"] for r in rows if r["roughness"] == lv
                   and r["paper_ratio"] is not None), None)  # fmt: skip
        out.append(f"| {lv:g} | " + " | ".join(cells) + f" | {'-' if pr is None else pr} |")
    return "\n".join(out) + "\n"
