"""The robustness tables' summaries (Tables 6 and 8, 9, 10), from their cell files alone.

The robustness experiment (:mod:`biped_mj.experiments.robustness`) writes one results CSV per
cell (table, controller, grid, level, seed) with the cell in its header. :func:`summarise`
reads whatever cell files exist under a root and writes the table's summary: a
self-describing JSON (rows: success averaged over terrain seeds with its spread, walks,
configurations, the ratio to the CPG on the same grid, condition and seeds; the protocol the
cells share; the paper's numbers; cells of another physics mode compared with ours) and its
Markdown (:func:`biped_mj.reporting.markdown.robustness_table`). Nothing here simulates.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from biped_mj.errors import BipedError
from biped_mj.experiments.evaluation import score
from biped_mj.experiments.grid import read_header, read_results
from biped_mj.experiments.robustness import table_spec
from biped_mj.files import atomic_write_text, plain, provenance
from biped_mj.reporting.markdown import robustness_table
from biped_mj.reporting.paper import paper_numbers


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


def summarise(root: str | Path, table: str, command: str,
              json_out: str | Path, md_out: str | Path, notes: Sequence[str] = (),
              figure: str | Path | None = None,
              confirm_root: str | Path | None = None) -> dict[str, Any]:  # fmt: skip
    """Write a table's summary JSON and Markdown from its cell files under ``root``; returns
    the summary. Its ``paper`` entry is :func:`biped_mj.reporting.paper.paper_numbers` (the
    paper's % per controller, grid and level, with a ``page`` entry); ``notes`` are lines for
    the Markdown; cells of the same table under ``confirm_root`` (another physics mode) are
    compared with ours (``confirmation``)."""
    paper = paper_numbers(table)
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
    atomic_write_text(md_out, robustness_table(doc, spec, notes))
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


# ----------------------------------------------------------------- readings of Table 10's limit


def limit_readings_table(readings: str | Path, root: str | Path,
                         flat: dict[str, str | Path] | None = None) -> dict[str, Any]:  # fmt: skip
    """The CPG under every reading of Table 10's limit (``biped-mj torque-limits --readings`` and
    the Table 10 cells of the CPG under each reading's limits, under ``root``), each against the
    paper's CPG column (26.77 / 18.78 / 15.59 %): success per grid, the difference in points,
    its root mean square over the grids; sorted best first. ``flat``: the CPG's results without
    a limit per grid (same physics), for the share of level-ground success each keeps."""
    from biped_mj.experiments.robustness import level_tag
    from biped_mj.files import read_json, shown_path
    from biped_mj.reporting.sources import split_of

    doc = read_json(readings, "limit readings")
    if not isinstance(doc, dict) or not isinstance(doc.get("readings"), list):
        raise BipedError(f"{readings}: a readings JSON (torque-limits --readings) needs a "
                         "'readings' list")
    cells = [c for c in read_cells(root, "10") if c.controller == "cpg"]
    by_tag: dict[tuple[str, str], CellResult] = {}
    for c in cells:
        lim = c.condition.get("torque_limit")
        by_tag[(level_tag("torque_limit", lim), c.grid)] = c
    paper = paper_numbers("10")["cpg"]
    base = {}
    for g, path in (flat or {}).items():
        rows = read_results(path)
        base[g] = (sum(bool(r["success"]) for r in rows), len(rows))
    rows = []
    for r in doc["readings"]:
        tag = level_tag("torque_limit", r["limits"])
        grids = {}
        for (t, g), c in by_tag.items():
            if t == tag and split_of(g) is not None:
                grids[g] = {"walks": c.walks, "configs": c.configs,
                            "pct": 100.0 * c.walks / c.configs,
                            "paper_pct": paper[split_of(g)]["limit"]}  # fmt: skip
                grids[g]["diff_pts"] = grids[g]["pct"] - grids[g]["paper_pct"]
                if g in base and base[g][0]:
                    grids[g]["kept_of_flat"] = c.walks / base[g][0]
        diffs = [v["diff_pts"] for v in grids.values()]
        rows.append({**{k: r[k] for k in ("name", "rate", "patterns", "statistic", "joints",
                                          "limits")},
                     "grids": grids,
                     "rms_pts": float(np.sqrt(np.mean(np.square(diffs)))) if diffs else None,
                     "max_abs_pts": float(np.max(np.abs(diffs))) if diffs else None})  # fmt: skip
    rows.sort(key=lambda x: (x["rms_pts"] is None, x["rms_pts"] or 0.0, x["name"]))
    return {"kind": "table10_readings", "readings": shown_path(readings),
            "root": shown_path(root), "paper_cpg": {s: paper[s]["limit"] for s in paper
                                                    if isinstance(paper[s], dict)},
            "flat": {g: {"walks": w, "configs": n} for g, (w, n) in base.items()},
            "grid": doc.get("grid"), "physics_peaks": doc.get("physics"), "rows": rows}  # fmt: skip
