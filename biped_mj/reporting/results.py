"""Trained pipelines beside the CPG on the same configurations, from their run directories.

A trained pipeline's walking success means little alone: the paper always reads it against
the CPG that produced the training data (its Tables 5, 7 and 8 mark in bold the cells that beat
the CPG). :func:`summarise_run` therefore matches the rows of a pipeline's evaluation with the
CPG's rows of the SAME configurations (:func:`biped_mj.reporting.sources.compare`), and
reports both success counts, their ratio and the split of the configurations into walked by
both / by the network only / by the CPG only / by neither. This is what makes a sub-grid
evaluation (e.g. the quarter grids ``out/grids/sub2_*.csv``) comparable with the CPG.

``biped-mj results RUN [RUN ...] --cpg out/grids --out table.md [--maps DIR]`` reads each
run's ``selected.json`` (written by ``biped-mj eval --select``) and its per-set results, and
writes one Markdown table (:func:`biped_mj.reporting.markdown.results_table`): one row per run
and split with the run's success, the CPG's on the same configurations, the ratio, and the
paper's cell and ratio where the paper has one. ``--maps`` draws the comparison maps (the
paper's Figs. 11 and 14, :func:`biped_mj.viz.report_plots.comparison_map`).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from biped_mj.errors import BipedError
from biped_mj.reporting.paper import SPLITS, cpg_pct, paper_cell
from biped_mj.reporting.sources import compare, config_key, cpg_file, split_of


def _note(text: str) -> None:
    print(text, file=sys.stderr)


def comparison_map(rows: list[dict[str, Any]], cpg_rows: list[dict[str, Any]],
                   path: str | Path, title: str = "") -> None:  # fmt: skip
    """The map of a pipeline's rows against the CPG's on the same configurations (the paper's
    Figs. 11 and 14), drawn by :func:`biped_mj.viz.maps.comparison_map`."""
    from biped_mj.viz.maps import comparison_map as draw

    compare(rows, cpg_rows, title)  # a configuration the CPG lacks: one clear error
    cpg = {config_key(r): bool(r["success"]) for r in cpg_rows}
    draw([r["u0"] for r in rows], [r["ramp_deg"] for r in rows],
         [bool(r["success"]) for r in rows], [cpg[config_key(r)] for r in rows], path, title)


def _run_info(run: Path, log=_note) -> tuple[dict[str, Any], dict[str, Any]]:
    """(selected.json, the selected checkpoint's training config) of a run directory.

    A missing ``selected.pt`` only costs the training settings (L2, M: the paper column) and
    is noted through ``log``; an unreadable one is a BipedError naming it.
    """
    from biped_mj.files import read_json

    if not run.is_dir():
        raise BipedError(f"run directory {run} does not exist" if not run.exists()
                         else f"{run} is not a run directory")  # fmt: skip
    sel_path = run / "selected.json"
    if not sel_path.exists():
        raise BipedError(f"{run}: no selected.json (run `biped-mj eval --select` first)")
    sel = read_json(sel_path, "selection record")
    if not isinstance(sel, dict) or not isinstance(sel.get("epoch"), int | float):
        raise BipedError(f"selection record {sel_path} has no epoch (not written by "
                         "`biped-mj eval --select`?)")  # fmt: skip
    ck_path = run / "selected.pt"
    if not ck_path.is_file():
        log(f"note: {ck_path} is missing: no training settings (L2, M), so no paper column")
        return sel, {}
    import torch

    try:
        ck = torch.load(ck_path, map_location="cpu", weights_only=True)
    except Exception as e:  # any unpickling failure: the file is not a checkpoint
        first = " ".join(str(e).split())[:200]
        raise BipedError(f"{ck_path} is not a readable checkpoint ({type(e).__name__}: "
                         f"{first})") from None  # fmt: skip
    if not isinstance(ck, dict):
        raise BipedError(f"{ck_path} is not a biped-mj checkpoint (not a dict)")
    cfg = dict(ck.get("train_config") or {})
    cfg["arch"] = (ck.get("metadata") or {}).get("arch")
    net = ck.get("net_config") or {}
    cfg["dropout"] = float(net.get("dropout", 0.0)) if isinstance(net, dict) else 0.0
    cfg["initial_state"] = net.get("initial", "zero") if isinstance(net, dict) else None
    return sel, cfg


def _cpg_rows(cpg_dir: Path, split: str, cache: dict, seconds: float,
              preset: str = "taga") -> list[dict[str, Any]]:  # fmt: skip
    from biped_mj.experiments.grid import read_header, read_results

    path = cpg_file(cpg_dir, split, preset)
    key = (preset, split)
    if key not in cache:
        if not path.exists():
            flag = "" if preset == "taga" else f" --cpg-preset {preset}"
            raise BipedError(f"no CPG results {path} (run `biped-mj grid --grid {split}{flag} "
                             f"--out {path}`)")  # fmt: skip
        cache[key] = (read_results(path), read_header(path).get("seconds"))
    rows, cpg_seconds = cache[key]
    if cpg_seconds is not None and abs(float(cpg_seconds) - float(seconds)) > 1e-9:
        raise BipedError(f"{path} was simulated for {cpg_seconds} s but the network for "
                         f"{seconds} s: the verdicts are not comparable")  # fmt: skip
    return rows


def summarise_run(run: str | Path, cpg_dir: str | Path, maps: str | Path | None = None,
                  cache: dict | None = None, log=_note,
                  cpg_preset: str = "taga") -> list[dict[str, Any]]:  # fmt: skip
    """One row per evaluated split of a run's selected checkpoint, compared with the CPG
    (``log``: notes such as a missing optional file, on stderr by default; ``cpg_preset``: the
    CPG compared with, whose results :func:`cpg_file` names; the paper's cell is given only
    for Taga's CPG, whose data the paper's Tables 5 and 7 were trained on)."""
    from biped_mj.experiments.grid import read_header, read_results

    run, cpg_dir = Path(run), Path(cpg_dir)
    cache = {} if cache is None else cache
    sel, cfg = _run_info(run, log)
    epoch = int(sel["epoch"])
    eval_dir = Path(sel.get("eval_dir") or run / "eval")
    pipeline = sel.get("pipeline", "?")
    l2, m = cfg.get("l2"), cfg.get("batch_size")
    paper = paper_cell(pipeline, l2, m) if cpg_preset == "taga" else None
    out = []
    for label in sel.get("scores", {}):
        split = split_of(label)
        if split is None:
            continue
        path = eval_dir / f"{label}_epoch{epoch:06d}.csv"
        if not path.exists():
            raise BipedError(f"{run}: missing {path}")
        rows = read_results(path)
        cpg_rows = _cpg_rows(cpg_dir, split, cache, sel.get("seconds", 10.0), cpg_preset)
        c = compare(rows, cpg_rows, f"{run.name} {label}")
        if maps is not None:
            comparison_map(rows, cpg_rows, Path(maps) / f"{run.name}_{label}.png",
                           f"{run.name} (epoch {epoch}) vs CPG, {label}")  # fmt: skip
        p = None if paper is None else paper[SPLITS.index(split)]
        out.append({
            "run": run.name, "pipeline": pipeline, "arch": cfg.get("arch"), "l2": l2,
            "batch_size": m, "epoch": epoch, "set": label, "split": split, "n": c.n,
            "walks": c.walks, "rate": c.rate, "cpg_walks": c.cpg_walks, "cpg_rate": c.cpg_rate,
            "ratio": c.ratio, "only_net": c.only_net, "only_cpg": c.only_cpg,
            "paper": p, "paper_ratio": None if p is None else p / cpg_pct(split),
            "mse": (sel.get("mse") or {}).get(split),
            "curriculum": (f"{cfg['horizon_start']}:{cfg['horizon_epochs']}"
                           if cfg.get("horizon_epochs") else None),
            "dropout": cfg.get("dropout"), "initial_state": cfg.get("initial_state"),
            "cpg_preset": cpg_preset,
            "physics": ((read_header(path).get("job") or {}).get("physics") or {}).get("mode",
                                                                                      "exact"),
        })  # fmt: skip
    return out


def selection_table(rows: list[dict[str, Any]], table: str, command: str) -> dict[str, Any]:
    """The rows of :func:`summarise_run` as a self-describing JSON table (the report's
    ``rows`` shape: controller, grid, walks, configs, condition, CPG ratio, MSE), e.g. Table 3
    (architectures) or Remark 1 (dropout)."""
    from biped_mj.files import provenance

    out = []
    for r in rows:
        cond = {
            "architecture": r.get("arch"),
            "l2": r.get("l2"),
            "M": r.get("batch_size"),
            "dropout": r.get("dropout") or 0.0,
            "initial_state": r.get("initial_state"),
        }
        if r.get("cpg_preset", "taga") != "taga":  # the CPG that made the data and is compared
            cond["cpg_preset"] = r["cpg_preset"]
        out.append({
            "controller": r["pipeline"], "grid": r["set"], "walks": r["walks"], "configs": r["n"],
            "cpg_walks": r["cpg_walks"], "cpg_ratio": r["ratio"], "condition": cond,
            "mse": r.get("mse"), "epoch": r["epoch"], "run": r["run"], "physics": r["physics"],
        })  # fmt: skip
    return {"table": table, "rows": out, "command": command,
            "protocol": {"selection": "most walks on the selection sets (selected.json)",
                         "cpg": "the CPG's verdicts on the same configurations",
                         "mse": "approximation MSE (scaled) of the selected network on the "
                                "data sets it was measured on"},
            "provenance": provenance()}  # fmt: skip


def compare_files(files: list[tuple[str, str | Path]], cpg_dir: str | Path,
                  cache: dict | None = None, maps: str | Path | None = None,
                  cpg_preset: str = "taga") -> str:  # fmt: skip
    """A Markdown table of evaluation result files, each beside the CPG on the same
    configurations (its grid's results in ``cpg_dir``, named by :func:`cpg_file`), with the
    physics mode and the plant's ankle gate read from each file's header.

    Args:
        files: (label, results CSV written by ``biped-mj eval``/``grid``) pairs.
        cpg_dir: folder of the CPG's full-grid results.
        maps: folder for one comparison map per file, ``<label>.png`` (None: no maps).
        cpg_preset: the CPG compared with (``taga``, ``wide``, ...).
    """
    from biped_mj.experiments.grid import read_header, read_results

    cache = {} if cache is None else cache
    head = ("| result | set | configurations | walks | CPG, same configurations | ratio | "
            "network only / CPG only | physics | ankle torque in the air |\n"
            "|---|---|---|---|---|---|---|---|---|\n")  # fmt: skip
    lines = []
    for label, path in files:
        path = Path(path)
        if not path.is_file():
            raise BipedError(f"no results file {path}")
        header = read_header(path)
        job = header.get("job") or {}
        grid = str(job.get("set", ""))
        split = split_of(grid)
        if split is None:
            raise BipedError(f"{path}: its set {grid!r} is not a paper grid or a sub-grid of one")
        rows = read_results(path)
        seconds = float(header.get("seconds") or job.get("seconds") or 10.0)
        cpg_rows = _cpg_rows(Path(cpg_dir), split, cache, seconds, cpg_preset)
        c = compare(rows, cpg_rows, label)
        if maps is not None:
            comparison_map(rows, cpg_rows, Path(maps) / f"{label}.png", f"{label} ({grid})")
        phys = job.get("physics") or {}
        mode = phys.get("mode", "exact (not recorded)") if isinstance(phys, dict) else phys
        flight = (job.get("options") or {}).get("ankle_flight", "applied (before D4)")
        lines.append(f"| {label} | {grid} | {c.n} | {c.walks} ({100 * c.rate:.2f} %) | "
                     f"{c.cpg_walks} ({100 * c.cpg_rate:.2f} %) | {c.ratio:.2f} | "
                     f"{c.only_net} / {c.only_cpg} | {mode} | {flight} |")  # fmt: skip
    return head + "\n".join(lines) + "\n"
