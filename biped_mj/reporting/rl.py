"""The RL baseline beside imitation (issue 30), from result files only.

Reads ``docs/results/rl/`` (written by ``train/rl_ppo.sh`` and ``eval/rl_ppo.sh``): each
variant's learning curve, run record and selection record, its selected policy's results on
the full grids (fast), the exact-mode confirmation on the sub4 grids, and its robustness cells;
beside them the CPG and the imitation networks on the same configurations (the committed
full-grid files and the Table 6/8 and 9 cells). :func:`summary` gathers the numbers,
:func:`markdown` renders them; the learning-curve figure is :func:`biped_mj.viz.maps.rl_curve`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from biped_mj.experiments.success import MIN_TOUCHDOWNS, two_legged
from biped_mj.files import read_json, read_number_csv
from biped_mj.reporting.sources import config_key

VARIANTS = ("scratch", "residual")
GRIDS = ("train", "val", "test")
#: the imitation controllers' full-grid fast files (docs/results/<name>_<grid>_full_fast.csv)
IMITATION = {"torque": "torque", "nn+pid": "nn_pid", "nn+nn": "nn_nn"}
#: their folders of robustness cells (docs/results/robustness/<table>/<folder>/)
CELL_FOLDER = {"cpg": "cpg", "torque": "torque", "nn+pid": "nn_pid", "nn+nn": "nn_nn"}
ROUGH = (0.01, 0.02)
MASS = 1.2


def _rows(path: Path) -> list[dict[str, Any]] | None:
    """A results CSV's rows (numbers parsed), or a learning curve's; None: no such file."""
    from biped_mj.experiments.grid import read_results

    if not path.is_file():
        return None
    if not path.name.endswith("_curve.csv"):
        return read_results(path)
    return read_number_csv(path)


def _walks(rows: list[dict[str, Any]]) -> int:
    return int(sum(int(r["success"]) for r in rows))


def _on_same(rows: list[dict[str, Any]], other: list[dict[str, Any]] | None) -> int | None:
    """Walks of ``other`` on the configurations of ``rows`` (None: not all of them found)."""
    if other is None:
        return None
    by = {config_key(r): r for r in other}
    found = [by.get(config_key(r)) for r in rows]
    if any(f is None for f in found):
        return None
    return _walks(found)  # type: ignore[arg-type]


def _two_legged(rows: list[dict[str, Any]]) -> int | None:
    if not rows or "touchdowns_r" not in rows[0]:
        return None
    return int(sum(1 for r in rows if int(r["success"]) and two_legged(r)))


def _cell(results: Path, table: str, ctrl: str, name: str) -> list[dict[str, Any]] | None:
    return _rows(results / "robustness" / table / CELL_FOLDER[ctrl] / name)


def summary(results: str | Path) -> dict[str, Any] | None:
    """Every number of the RL section (None when no variant has results)."""
    results = Path(results)
    base = results / "rl"
    if not base.is_dir():
        return None
    cpg = {}
    for g in GRIDS:
        cpg[g] = _rows(results / f"cpg_mujoco_{g}_fast.csv")
    imitation = {k: {g: _rows(results / f"{v}_{g}_full_fast.csv") for g in GRIDS}
                 for k, v in IMITATION.items()}  # fmt: skip
    out: dict[str, Any] = {"variants": {}, "imitation": {}, "cpg": {}}
    for g in GRIDS:
        if cpg[g] is not None:
            out["cpg"][g] = {"walks": _walks(cpg[g]), "n": len(cpg[g]),
                             "mean_speed": _walk_speed(cpg[g])}  # fmt: skip
    for k, per in imitation.items():
        out["imitation"][k] = {}
        for g, rows in per.items():
            if rows is None:
                continue
            out["imitation"][k][g] = {"walks": _walks(rows), "n": len(rows),
                                      "cpg": _on_same(rows, cpg[g]),
                                      "mean_speed": _walk_speed(rows)}  # fmt: skip
    for v in VARIANTS:
        curve = _rows(base / f"{v}_curve.csv")
        if curve is None:
            continue
        run = read_json(base / f"{v}_run.json", "RL run record") if (
            base / f"{v}_run.json").is_file() else {}  # fmt: skip
        sel_file = base / f"selected_{v}.json"
        sel = read_json(sel_file, "RL selection record") if sel_file.is_file() else None
        d: dict[str, Any] = {"curve": curve, "run": run, "selected": sel, "grids": {},
                             "exact": {}, "rough": {}, "mass": {}}  # fmt: skip
        for g in GRIDS:
            rows = _rows(base / f"{v}_{g}_fast.csv")
            if rows is None:
                continue
            d["grids"][g] = {"walks": _walks(rows), "n": len(rows), "cpg": _on_same(rows, cpg[g]),
                             "two_legged": _two_legged(rows),
                             "mean_speed": _walk_speed(rows)}  # fmt: skip
            ex = _rows(base / f"{v}_sub4_{g}_exact.csv")
            if ex is not None:
                by = {config_key(r): r for r in rows}
                same = [by.get(config_key(r)) for r in ex]
                agree = sum(1 for a, b in zip(ex, same, strict=True)
                            if b is not None and int(a["success"]) == int(b["success"]))
                d["exact"][g] = {"walks": _walks(ex), "n": len(ex), "agree": agree,
                                 "fast_walks": _walks([b for b in same if b is not None])}
            for level in ROUGH:
                name = f"{g}_r{level:g}_s0.csv"
                r = _rows(base / f"{v}_{g}_r{level:g}_fast.csv")
                if r is None:
                    continue
                cell = {"walks": _walks(r), "n": len(r), "two_legged": _two_legged(r)}
                for ctrl in CELL_FOLDER:
                    other = _cell(results, "6_8", ctrl, name)
                    cell[ctrl] = _on_same(r, other)
                d["rough"].setdefault(f"{level:g}", {})[g] = cell
            r = _rows(base / f"{v}_sub4_{g}_m{MASS:g}_fast.csv")
            if r is not None:
                cell = {"walks": _walks(r), "n": len(r), "two_legged": _two_legged(r)}
                for ctrl in CELL_FOLDER:
                    cell[ctrl] = _on_same(r, _cell(results, "9", ctrl,
                                                   f"sub4_{g}_m{MASS:g}.csv"))  # fmt: skip
                d["mass"][g] = cell
        out["variants"][v] = d
    return out if out["variants"] else None


def _walk_speed(rows: list[dict[str, Any]]) -> float | None:
    """The mean speed (m/s) of the runs that walk."""
    return _mean([r["mean_speed"] for r in rows if int(r["success"])])


def _mean(xs: list[float]) -> float | None:
    xs = [x for x in xs if math.isfinite(x)]
    return sum(xs) / len(xs) if xs else None


def _speeds(per: dict[str, Any]) -> str:
    """The mean walking speeds of train / val / test (m/s)."""
    return " / ".join("-" if per.get(g, {}).get("mean_speed") is None else
                      f"{per[g]['mean_speed']:.2f}" for g in GRIDS)  # fmt: skip


def _pct(w: int | None, n: int) -> str:
    return "-" if w is None else f"{100 * w / n:.2f} %"


def _ratio(w: int | None, c: int | None) -> str:
    if w is None or c is None:
        return "-"
    return f"x{w / c:.2f}" if c else "-"


def markdown(s: dict[str, Any], figure_link: str | None = None) -> list[str]:
    """The RL section's lines (Markdown)."""
    names = {"scratch": "PPO from scratch", "residual": "PPO residual on the CPG"}
    out = ["PPO (Stable-Baselines3) on the batched vector env, two variants: *from scratch* "
           "(the action is the six torques) and *residual* (the action is added to Taga's "
           "CPG torque at every physics step). Episodes draw a (u0, ramp) point of the "
           "training grid uniformly; the reward is the env's (forward progress, alive bonus, "
           "torque cost; docs/gym.md), which knows nothing of the success test; each variant "
           "was selected as the imitation networks are (most walks on `sub2_val`, fast). "
           "Protocol and settings: docs/rl.md.", ""]
    if figure_link:
        out += [f"![learning curves]({figure_link})", ""]
    out += ["**Full grids, fast mode.** Walks (success rate), ratio to the CPG on the same "
            "configurations; *two-legged*: walks in which each foot came down at least "
            f"{MIN_TOUCHDOWNS} times after the first second (the success test does not ask "
            "for it); speed: the mean speed of the walks (train / val / test).", "",
            "| controller | train | val | test | two-legged (train / val / test) | mean speed "
            "(m/s) |", "|---|---|---|---|---|---|"]
    cpg = s["cpg"]
    if cpg:
        out.append("| CPG | " + " | ".join(
            f"{cpg[g]['walks']}/{cpg[g]['n']} ({_pct(cpg[g]['walks'], cpg[g]['n'])})"
            if g in cpg else "-" for g in GRIDS) + f" | - | {_speeds(cpg)} |")  # fmt: skip
    for k, per in s["imitation"].items():
        out.append(f"| {k} (imitation) | " + " | ".join(
            f"{per[g]['walks']}/{per[g]['n']} ({_pct(per[g]['walks'], per[g]['n'])}, "
            f"{_ratio(per[g]['walks'], per[g]['cpg'])})" if g in per else "-"
            for g in GRIDS) + f" | - | {_speeds(per)} |")  # fmt: skip
    for v, d in s["variants"].items():
        gr = d["grids"]
        if not gr:
            continue
        tl = " / ".join(str(gr[g]["two_legged"]) if g in gr else "-" for g in GRIDS)
        speed = _speeds(gr)
        cells = " | ".join(f"{gr[g]['walks']}/{gr[g]['n']} ({_pct(gr[g]['walks'], gr[g]['n'])}, "
                           f"{_ratio(gr[g]['walks'], gr[g]['cpg'])})" if g in gr else "-"
                           for g in GRIDS)  # fmt: skip
        out.append(f"| {names[v]} | {cells} | {tl} | {speed} |")
    out.append("")
    rows = []
    for v, d in s["variants"].items():
        for g, e in d["exact"].items():
            rows.append(f"| {names[v]} | sub4_{g} | {e['walks']}/{e['n']} | {e['fast_walks']} | "
                        f"{e['agree']}/{e['n']} |")
    if rows:
        out += ["**The selected policies in the exact mode** (RK4 at 1e-4 s, the paper's "
                "model), on the sub4 grids, against the fast mode on the same configurations:",
                "", "| policy | grid | exact walks | fast walks | verdicts agree |",
                "|---|---|---|---|---|", *rows, ""]
    rows = []
    for v, d in s["variants"].items():
        for level, per in d["rough"].items():
            for g, c in per.items():
                rows.append(f"| {names[v]} | rough {level} m | {g} | {c['walks']}/{c['n']} | "
                            f"{c['two_legged']} | " + " | ".join(
                                "-" if c[k] is None else str(c[k]) for k in CELL_FOLDER) + " |")
        for g, c in d["mass"].items():
            rows.append(f"| {names[v]} | mass x{MASS:g} | sub4_{g} | {c['walks']}/{c['n']} | "
                        f"{c['two_legged']} | " + " | ".join(
                            "-" if c[k] is None else str(c[k]) for k in CELL_FOLDER) + " |")
    if rows:
        out += ["**Robustness** (untrained for it; rough ground: terrain seed 0, the full "
                "grids, as Tables 6/8's full-grid cells; mass: the sub4 grids, as Table 9's "
                "cells). Walks of the policy, its two-legged walks, and the other controllers' "
                "walks on the same configurations:", "",
                "| policy | condition | grid | walks | two-legged | CPG | torque | NN + PID | "
                "NN + NN |", "|---|---|---|---|---|---|---|---|---|", *rows, ""]
    rows = []
    for v, d in s["variants"].items():
        run, sel = d["run"], d["selected"]
        if not run:
            continue
        steps = run.get("env_steps")
        rows.append(f"| {names[v]} | {steps:,} | {run.get('cpu_s', math.nan) / 3600:.2f} | "
                    f"{run.get('wall_s', math.nan) / 3600:.2f} | "
                    + (f"{sel['env_steps']:,} ({sel['selection']['sub2_val']['walks']}/"
                       f"{sel['selection']['sub2_val']['n']} on sub2_val)" if sel else "-")
                    + " |")  # fmt: skip
    if rows:
        out += ["**Cost.** Environment steps (10 ms each) and the training process's CPU and "
                "wall time, with the learning-curve evaluations (one core each; two jobs "
                "shared the machine's 2 cores):", "",
                "| variant | env-steps | core-hours | wall hours | selected checkpoint |",
                "|---|---|---|---|---|", *rows, ""]
    return out


def cost_lines(cost: dict[str, Any]) -> list[str]:
    """The imitation networks' cost beside the RL variants' (``rl/imitation_cost.json``)."""
    if not cost:
        return []
    out = ["**The imitation networks' cost** (one core): the data sets are the CPG's runs on "
           "the training grid"]
    sim = cost.get("cpg_rollouts_train_exact")
    if sim:
        out[0] += (f" ({sim['configs']} exact-mode 10 s runs: {sim['cpu_s'] / 3600:.2f} "
                   f"core-hours, `{sim['source']}`; the PID data set is one more set of runs "
                   "of the training patterns)")
    out[0] += ", then each network's training to its selected epoch (its checkpoint's history):"
    out += ["", "| network | data | selected epoch | training core-hours |", "|---|---|---|---|"]
    for name, d in cost.get("networks", {}).items():
        out.append(f"| {name} | {d['data']} | {d['epoch']} | {d['training_s'] / 3600:.2f} |")
    out.append("")
    return out


#: the learning curve's grid and the controllers drawn across it (from their full val files)
CURVE_GRID = "sub4_val"
_LEVELS = (("CPG", "cpg_mujoco_val_fast.csv"), ("torque", "torque_val_full_fast.csv"),
           ("NN + PID", "nn_pid_val_full_fast.csv"), ("NN + NN", "nn_nn_val_full_fast.csv"))


def curve_figure(s: dict[str, Any], results: str | Path) -> dict[str, Any]:
    """The arguments of :func:`biped_mj.viz.maps.rl_curve` for a summary: each variant's
    curve and selected checkpoint, and the other controllers' walks on the curve's grid
    (their full val-grid results on its configurations)."""
    from biped_mj.experiments.grid import grid_configs

    results = Path(results)
    keys = {config_key(c.to_dict()) for c in grid_configs(CURVE_GRID)}
    levels = {}
    for name, file in _LEVELS:
        rows = _rows(results / file)
        if rows is not None:
            levels[name] = sum(int(r["success"]) for r in rows if config_key(r) in keys)
    curves, marks = {}, {}
    for v, d in s["variants"].items():
        curves[f"PPO {v}"] = ([r["env_steps"] for r in d["curve"]],
                              [r["walks"] for r in d["curve"]])
        if d["selected"]:
            marks[f"PPO {v}"] = d["selected"]["env_steps"]
    return {"curves": curves, "levels": levels, "n": len(keys), "grid": CURVE_GRID,
            "marks": marks}
