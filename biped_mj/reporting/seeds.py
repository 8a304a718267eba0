"""Training seeds: is each shipped network one lucky run? (``biped-mj seeds``)

Each shipped network (``checkpoints/torque.pt``, ``position.pt``, ``pid_replacement.pt``) is
seed 0 of its protocol; ``train/seeds.sh`` trains the same protocol again with other seeds,
selects each run the same way (most walks on ``sub2_val``, fast mode) and evaluates every
selected network on the three full grids in the fast mode. This module reads those files and
writes one table: per network and seed the success on each grid and its ratio to the CPG on
the same configurations (the CPG in the same physics mode where its file exists), the mean,
sample standard deviation and range over the seeds, and whether the paper's number lies below
the seed minimum. NN + NN's seeds pair each replacement seed with the shipped
``position.pt``. Nothing here simulates.

Files read (``results``: the results folder, ``seeds``: its ``seeds/`` folder):

* seed 0: ``checkpoints/<network>.json`` (selection record) and
  ``<results>/<pipeline>_<grid>_full_fast.csv``;
* seed s: ``<seeds>/selected_<network>_s<s>.json`` and ``<seeds>/<pipeline>_s<s>_<grid>_fast.csv``;
* the CPG: ``<results>/cpg_mujoco_<grid>_fast.csv`` (else the exact ``cpg_mujoco_<grid>.csv``);
* a continued run (the position network to the paper's 4000 epochs):
  ``<seeds>/selected_position_s<s>_e4000.json`` and ``nn_pid_s<s>_e4000_<grid>_fast.csv``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from biped_mj.errors import BipedError
from biped_mj.reporting import paper
from biped_mj.reporting.paper import SPLITS
from biped_mj.reporting.sources import NAMES, compare
from biped_mj.reporting.verdicts import tolerance_pts


@dataclass(frozen=True)
class Network:
    """One shipped network and the files of its seeds."""

    name: str  #: the checkpoint's name (``torque``, ``position``, ``pid_replacement``)
    run: str  #: the seeds' run name in ``train/seeds.sh`` (``torque``, ``position``, ...)
    controller: str  #: the pipeline it is judged in
    files: str  #: the pipeline's file stem (``torque``, ``nn_pid``, ``nn_nn``)
    protocol: str


NETWORKS = (
    Network("torque", "torque", "torque", "torque",
            "c1 (LSTM 50), L2 0.5, M 40, 400 epochs, checkpoints every 50, learned initial "
            "state; selected by sub2_val walks (fast)"),
    Network("position", "position", "nn+pid", "nn_pid",
            "c1 (LSTM 50), L2 0.05, M 199, horizon 150:1000, 2600 epochs, checkpoints every "
            "100, learned initial state; with checkpoints/pid.json; selected by sub2_val walks "
            "of NN + PID (fast)"),
    Network("pid_replacement", "replacement", "nn+nn", "nn_nn",
            "c1 (LSTM 50), L2 0, M 40, 600 epochs, checkpoints every 50, zero initial state; "
            "selected by sub2_val walks of NN + NN with the shipped position.pt (fast); every "
            "NN + NN seed pairs its replacement with the shipped position.pt"),
)  # fmt: skip

_SEED = re.compile(r"^selected_(?P<run>[a-z_]+?)_s(?P<seed>\d+)\.json$")


def _csv(path: Path) -> list[dict[str, Any]] | None:
    from biped_mj.experiments.grid import read_results

    return read_results(path) if path.is_file() else None


def _cpg(results: Path, split: str) -> tuple[list[dict[str, Any]], str] | None:
    for name, mode in ((f"cpg_mujoco_{split}_fast.csv", "fast"), (f"cpg_mujoco_{split}.csv",
                                                                   "exact")):  # fmt: skip
        rows = _csv(results / name)
        if rows is not None:
            return rows, mode
    return None


def _grids(stem: str, folder: Path, results: Path, seed_label: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for s in SPLITS:
        path = folder / stem.format(grid=s)
        rows = _csv(path)
        if rows is None:
            continue
        cpg = _cpg(results, s)
        entry: dict[str, Any] = {"file": path.name, "n": len(rows),
                                 "walks": sum(bool(r["success"]) for r in rows)}
        entry["pct"] = 100.0 * entry["walks"] / entry["n"] if entry["n"] else math.nan
        if cpg is not None:
            c = compare(rows, cpg[0], f"{seed_label} {s}")
            entry.update(cpg_walks=c.cpg_walks, cpg_physics=cpg[1],
                         ratio=c.walks / c.cpg_walks if c.cpg_walks else None)  # fmt: skip
        out[s] = entry
    return out


def _record(path: Path) -> dict[str, Any] | None:
    from biped_mj.files import read_json

    if not path.is_file():
        return None
    rec = read_json(path, "selection record")
    if not isinstance(rec, dict) or "epoch" not in rec:
        raise BipedError(f"{path}: a selection record needs an 'epoch'")
    return rec


def _selection(rec: dict[str, Any] | None) -> dict[str, Any]:
    if rec is None:
        return {}
    val = (rec.get("scores") or {}).get("sub2_val") or {}
    return {"epoch": rec["epoch"], "sub2_val_walks": val.get("walks"), "sub2_val_n": val.get("n"),
            "checkpoint": rec.get("checkpoint"), "sha256": rec.get("sha256")}  # fmt: skip


def _stats(seeds: list[dict[str, Any]], controller: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for s in SPLITS:
        have = [x["grids"][s] for x in seeds if s in x["grids"]]
        if not have:
            continue
        pct = np.array([g["pct"] for g in have])
        ratios = np.array([g["ratio"] for g in have if g.get("ratio") is not None])
        p_pct, _ = paper.selected_pct(controller, s)
        p_ratio = p_pct / paper.cpg_pct(s)
        row: dict[str, Any] = {
            "seeds": len(have), "mean_pct": float(pct.mean()),
            "sd_pct": float(pct.std(ddof=1)) if len(pct) > 1 else None,
            "min_pct": float(pct.min()), "max_pct": float(pct.max()),
            "paper_pct": p_pct, "paper_below_min_pct": bool(p_pct < pct.min()),
            "paper_ratio": p_ratio,
        }  # fmt: skip
        if len(ratios) == len(have):
            row.update(mean_ratio=float(ratios.mean()),
                       sd_ratio=float(ratios.std(ddof=1)) if len(ratios) > 1 else None,
                       min_ratio=float(ratios.min()), max_ratio=float(ratios.max()),
                       paper_below_min_ratio=bool(p_ratio < ratios.min()))  # fmt: skip
        out[s] = row
    return out


def _warnings(name: str, seeds: list[dict[str, Any]]) -> list[str]:
    """A seed below the shipped network by more than the tolerance of its rate, said plainly."""
    shipped = next((x for x in seeds if x["seed"] == 0), None)
    if shipped is None:
        return []
    out = []
    for x in seeds:
        if x["seed"] == 0:
            continue
        for s, g in x["grids"].items():
            ref = shipped["grids"].get(s)
            if ref is None:
                continue
            gap = ref["pct"] - g["pct"]
            tol = tolerance_pts(g["pct"], g["n"])
            if gap > tol:
                out.append(f"{name} seed {x['seed']} walks {gap:.2f} points below the shipped "
                           f"network on {s} ({g['pct']:.2f} vs {ref['pct']:.2f} %; the "
                           f"tolerance of its rate is {tol:.2f} points)")  # fmt: skip
    return out


def summarise(results: str | Path, checkpoints: str | Path = "checkpoints",
              seeds_dir: str | Path | None = None) -> dict[str, Any]:
    """The seeds table as a document (see the module doc)."""
    from biped_mj.files import shown_path

    results = Path(results)
    checkpoints = Path(checkpoints)
    folder = Path(seeds_dir) if seeds_dir is not None else results / "seeds"
    if not results.is_dir():
        raise BipedError(f"results folder {results} does not exist")
    found: dict[str, list[int]] = {}
    for path in sorted(folder.glob("selected_*.json")) if folder.is_dir() else []:
        m = _SEED.match(path.name)
        if m:
            found.setdefault(m["run"], []).append(int(m["seed"]))
    nets: dict[str, Any] = {}
    for net in NETWORKS:
        seeds = [{"seed": 0, "shipped": True,
                  "selection": _selection(_record(checkpoints / f"{net.name}.json")),
                  "grids": _grids(f"{net.files}_{{grid}}_full_fast.csv", results, results,
                                  f"{net.name} seed 0")}]  # fmt: skip
        for s in sorted(found.get(net.run, [])):
            seeds.append({"seed": s, "shipped": False,
                          "selection": _selection(_record(folder / f"selected_{net.run}_s{s}"
                                                                   ".json")),
                          "grids": _grids(f"{net.files}_s{s}_{{grid}}_fast.csv", folder,
                                          results, f"{net.name} seed {s}")})  # fmt: skip
        nets[net.name] = {"controller": net.controller, "protocol": net.protocol,
                          "seeds": seeds, "stats": _stats(seeds, net.controller),
                          "warnings": _warnings(NAMES[net.controller], seeds)}  # fmt: skip
    continued = []
    for path in sorted(folder.glob("selected_position_s*_e*.json")) if folder.is_dir() else []:
        m = re.match(r"^selected_position_s(\d+)_e(\d+)\.json$", path.name)
        if not m:
            continue
        s, e = int(m[1]), int(m[2])
        continued.append({"seed": s, "epochs": e, "selection": _selection(_record(path)),
                          "grids": _grids(f"nn_pid_s{s}_e{e}_{{grid}}_fast.csv", folder, results,
                                          f"position seed {s} to {e} epochs")})  # fmt: skip
    return {"kind": "training_seeds", "results": shown_path(results),
            "seeds_folder": shown_path(folder), "physics": "fast", "networks": nets,
            "continued": continued}  # fmt: skip


def write(results: str | Path, out: str | Path, checkpoints: str | Path = "checkpoints",
          seeds_dir: str | Path | None = None) -> dict[str, Any]:
    """Write ``out`` (Markdown) and the JSON beside it, atomically; returns the document."""
    import json

    from biped_mj.files import atomic_write_text, command_line, plain, provenance
    from biped_mj.reporting.markdown import seeds_table

    doc = summarise(results, checkpoints, seeds_dir)
    doc["command"] = command_line()
    doc["provenance"] = provenance()
    out = Path(out)
    atomic_write_text(out.with_suffix(".json"), json.dumps(plain(doc), indent=1) + "\n")
    atomic_write_text(out, seeds_table(doc))
    return doc
