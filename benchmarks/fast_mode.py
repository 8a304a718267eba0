"""Is the fast physics mode good enough? Fast against exact, per controller and grid.

    python benchmarks/fast_mode.py --threads 2                      # the default set below
    python benchmarks/fast_mode.py --controllers cpg --grids val --noise-grids sub4_val
    python benchmarks/fast_mode.py --no-run                          # what the cache holds

Modes (:data:`biped_mj.physics.config.PHYSICS_MODES`): ``exact`` = RK4 at 1e-4 s (the
paper's model), ``fast`` = implicitfast at 5e-4 s; ``half`` = RK4 at 5e-5 s (dt/2), used only
for the exact mode's own noise floor. For each controller (the CPG; NN + PID,
``checkpoints/position.pt`` with the PID of its selection record; the torque network,
``checkpoints/torque.pt``) and each grid it reports, all runs 10 s with the paper's success
test:

* **agreement**: % of configurations whose success verdict is the same in fast and exact;
* **walks** in each mode and the success-rate difference fast - exact (percentage points);
* **speed**: wall time exact / fast. Measured when both cells were run by this script (the
  cache counts: each cell's own wall time is kept with its rows); when exact comes from a
  committed file, its header's ``wall_seconds`` is used and the table says so (that run's
  thread count and load were not this run's); a committed file without ``wall_seconds`` (the
  CPG's) gives no full-grid ratio, and the ratio measured on the noise grids stands beside it;
* **noise floor**: agreement of RK4 at dt/2 with RK4 at dt on the noise grids (default
  ``sub4_*``: every 4th u0 and ramp of a paper grid), both computed here. A fast mode cannot
  be asked to agree with exact better than exact agrees with itself at half the step.
  On the noise grids the fast mode is run too (its agreement and a speed ratio measured on the
  same configurations and machine), and the recomputed exact verdicts are compared with the
  committed ones where a committed file covers the grid (does today's code reproduce them?).

Targets, printed beside: agreement >= 95 %, |rate difference| <= 1.5 points, speed >= 8x.

Exact verdicts can be read from committed full-grid files (``--exact-from DIR``, default
``docs/results``; ``--exact-from ''`` computes them): ``cpg_mujoco_<grid>.csv`` (the CPG,
Taga's values) and ``nn_pid_<grid>_full.csv`` (NN + PID). Their rows must be the grid's
configurations in order (u0, ramp), and their headers must name the same controller (CPG
parameters; checkpoint and PID) and the exact mode; anything else is refused. A sub-grid of a
paper grid (``sub2_val``) takes its rows out of the full grid's file. Where the cache also
holds an exact cell computed here for a grid whose verdicts are committed (an earlier
``--exact-from ''`` run of that grid), the verdicts stay the committed ones, the speed ratio is
measured from that cell, and the two exact runs are compared (does today's code reproduce them?).

The run behind ``docs/results/fast_mode.md`` (2 cores, shared)::

    python benchmarks/fast_mode.py --threads 2 --controllers cpg,nn+pid --grids val \
        --exact-from '' --noise-grids '' --out-json out/fast_mode_val_exact.json \
        --out-md out/fast_mode_val_exact.md          # exact on val: a full-grid speed ratio
    python benchmarks/fast_mode.py --threads 2

Resumable per cell (controller, grid, mode): each finished cell's rows are cached as
``<cache>/<controller>_<grid>_<mode>.csv`` (``write_results``, header with the cell's
description, wall time, steps, threads, load); a rerun reuses every cell whose description
matches and refuses one that does not (delete it). The JSON and Markdown reports are written
atomically once every cell is done, with the provenance, the machine (``os.cpu_count()``,
load average at start and end) and the state of the working tree the code was imported from.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import tqdm  # noqa: F401

# Import everything the sweeps use now, once: the code is fixed for the whole run even if the
# working tree is edited while it runs (several modules import lazily).
import biped_mj
import biped_mj.control.cpg  # noqa: F401
import biped_mj.control.pipelines  # noqa: F401
import biped_mj.experiments.simulate  # noqa: F401
import biped_mj.physics.mujoco_engine  # noqa: F401
from biped_mj.control.cpg import CPGParams
from biped_mj.control.pipelines import make_factory
from biped_mj.errors import BipedError
from biped_mj.experiments.grid import (
    SUBGRID,
    GridResult,
    SweepSettings,
    cpg_factory,
    grid_configs,
    is_grid_name,
    read_header,
    read_results,
    run_grid,
    write_results,
)
from biped_mj.files import (
    atomic_write_text,
    check_writable,
    check_writable_dir,
    plain,
    provenance,
    shown_path,
)
from biped_mj.physics.config import PHYSICS_MODES, PhysicsMode
from biped_mj.physics.params import DT

#: the checkout the package was imported from (``PYTHONPATH=<snapshot>`` runs a clean copy)
CODE_ROOT = Path(biped_mj.__file__).resolve().parent.parent
SECONDS = 10.0  #: the paper's run length
CONTROLLERS = ("cpg", "nn+pid", "torque")
CHECKPOINTS = {"nn+pid": "checkpoints/position.pt", "torque": "checkpoints/torque.pt"}
#: committed exact-mode results on the full paper grids
COMMITTED = {"cpg": "cpg_mujoco_{grid}.csv", "nn+pid": "nn_pid_{grid}_full.csv"}
DEFAULT_GRIDS = {"cpg": "train,val,test", "nn+pid": "train,val,test",
                 "torque": "sub2_val,sub2_test"}  # fmt: skip
MODES: dict[str, PhysicsMode] = {
    "exact": PhysicsMode.named("exact"),
    "fast": PhysicsMode.named("fast"),
    "half": PhysicsMode.named("exact", dt=DT / 2),  # the exact mode at dt/2 (noise floor)
}
TARGETS = {"agreement_pct": 95.0, "abs_rate_diff_pts": 1.5, "speed": 8.0}
TOL = 1e-6  #: u0 / ramp match between a committed file and a grid


def slug(controller: str) -> str:
    return controller.replace("+", "_")


def parent_grid(grid: str) -> tuple[str, int]:
    """(paper grid, stride): ``sub4_val`` -> (``val``, 4), ``val`` -> (``val``, 1)."""
    m = SUBGRID.match(grid)
    return (m.group(2), int(m.group(1))) if m else (grid, 1)


def configs_sha1(cfgs) -> str:
    text = json.dumps([c.to_dict() for c in cfgs], default=str, sort_keys=True)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def loadavg() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def tree_state() -> dict[str, Any]:
    """Uncommitted changes of the checkout the package was imported from."""
    def git(*a: str) -> str:
        try:
            return subprocess.run(["git", "-C", str(CODE_ROOT), *a], capture_output=True, text=True,
                                  timeout=30).stdout  # fmt: skip
        except (OSError, subprocess.SubprocessError):
            return ""

    changed = [ln for ln in git("status", "--porcelain").splitlines() if ln.strip()]
    diff = git("diff", "HEAD", "--", "biped_mj")
    return {"code_root": shown_path(CODE_ROOT), "changed": changed,
            "biped_mj_diff_sha1": hashlib.sha1(diff.encode()).hexdigest()[:16],
            "biped_mj_dirty": bool(diff.strip())}  # fmt: skip


# ----------------------------------------------------------------------------- controllers


class Controllers:
    """The factories, built once each (networks loaded once)."""

    def __init__(self) -> None:
        self._f: dict[str, Any] = {}

    def factory(self, name: str):
        if name not in self._f:
            if name == "cpg":
                self._f[name] = cpg_factory()
            else:
                self._f[name] = make_factory(name, CHECKPOINTS[name])
        return self._f[name]

    def description(self, name: str) -> dict[str, Any]:
        return plain(getattr(self.factory(name), "description", {"controller": name}),
                     default=str)  # fmt: skip


# ----------------------------------------------------------------------------- cells


def cell_id(controller: str, grid: str, mode: str) -> str:
    return f"{slug(controller)}_{grid}_{mode}"


def cell_description(ctrls: Controllers, controller: str, grid: str, mode: str,
                     cfgs) -> dict[str, Any]:  # fmt: skip
    return plain({"controller": controller, "grid": grid, "mode": mode,
                  "physics": MODES[mode].to_dict(), "seconds": SECONDS, "engine": "mujoco",
                  "n": len(cfgs), "configs_sha1": configs_sha1(cfgs),
                  "controller_description": ctrls.description(controller)})  # fmt: skip


def check_rows(rows, cfgs, where: str) -> None:
    """The rows are the configurations, in order (u0, ramp; the other fields at defaults)."""
    if len(rows) != len(cfgs):
        raise BipedError(f"{where}: {len(rows)} rows for the {len(cfgs)} configurations")
    for i, (r, c) in enumerate(zip(rows, cfgs, strict=True)):
        if abs(r["u0"] - c.u0) > TOL or abs(r["ramp_deg"] - c.ramp_deg) > TOL:
            raise BipedError(f"{where}: row {i} is (u0 {r['u0']}, ramp {r['ramp_deg']}), the "
                             f"grid's configuration {i} is (u0 {c.u0}, ramp {c.ramp_deg})")
        tl = r.get("torque_limit", math.inf)
        tl = math.inf if (tl is None or (isinstance(tl, float) and math.isnan(tl))) else tl
        if (r.get("roughness", 0.0) != c.roughness or r.get("mass_scale", 1.0) != c.mass_scale
                or r.get("terrain_seed", c.terrain_seed) != c.terrain_seed
                or tl != c.torque_limit):  # fmt: skip
            got = [r.get(k) for k in ("roughness", "mass_scale", "terrain_seed", "torque_limit")]
            raise BipedError(f"{where}: row {i} has roughness/mass/seed/torque limit {got}, "
                             f"not the grid's defaults")  # fmt: skip


def run_cell(ctrls: Controllers, cache: Path, controller: str, grid: str, mode: str,
             threads: int, chunk: int, allow_run: bool, log) -> dict[str, Any] | None:  # fmt: skip
    """One (controller, grid, mode): from the cache, else simulated and cached."""
    cfgs = grid_configs(grid)
    desc = cell_description(ctrls, controller, grid, mode, cfgs)
    path = cache / f"{cell_id(controller, grid, mode)}.csv"
    if path.exists():
        head = read_header(path)
        if head.get("cell") != desc:
            raise BipedError(f"{path} holds a different cell ({head.get('cell')}); delete it")
        rows = read_results(path)
        check_rows(rows, cfgs, str(path))
        return {"rows": rows, "source": "computed", "cached": True, "file": str(path),
                **{k: head.get(k) for k in ("wall_seconds", "sim_steps", "threads", "chunk",
                                            "load_start", "load_end", "created")}}  # fmt: skip
    if not allow_run:
        return None
    phys = MODES[mode]
    log(f"{time.strftime('%H:%M:%S')} run {cell_id(controller, grid, mode)}: {len(cfgs)} "
        f"configurations x {SECONDS:g} s, {phys.integrator} at {phys.dt:g} s, {threads} "
        f"thread(s), load {loadavg()}")  # fmt: skip
    l0 = loadavg()
    sweep = SweepSettings(seconds=SECONDS, chunk=chunk, nthread=threads)
    res: GridResult = run_grid(cfgs, ctrls.factory(controller), sweep, phys, progress=False)
    l1 = loadavg()
    meta = {**provenance(), "cell": desc, "physics": phys.to_dict(),
            "wall_seconds": round(res.wall_seconds, 2), "sim_steps": int(res.sim_steps),
            "threads": threads, "chunk": chunk, "cpu_count": os.cpu_count(),
            "load_start": l0, "load_end": l1}  # fmt: skip
    write_results(path, res, meta)
    walks = int(sum(int(bool(r["success"])) for r in res.rows))
    log(f"{time.strftime('%H:%M:%S')} done {cell_id(controller, grid, mode)}: {walks}/"
        f"{len(cfgs)} walk, {res.wall_seconds:.1f} s wall, {res.sim_steps / 1e6:.1f} M "
        f"sim-steps, load {l1}")  # fmt: skip
    rows = read_results(path)  # as every later (resumed) run will see them
    return {"rows": rows, "source": "computed", "cached": False, "file": str(path),
            "wall_seconds": meta["wall_seconds"], "sim_steps": meta["sim_steps"],
            "threads": threads, "chunk": chunk, "load_start": l0, "load_end": l1,
            "created": meta["created"]}  # fmt: skip


def committed_exact(ctrls: Controllers, exact_from: Path | None, controller: str,
                    grid: str) -> dict[str, Any] | None:  # fmt: skip
    """Exact verdicts of a committed full-grid file (or the sub-grid's rows out of it)."""
    if exact_from is None or controller not in COMMITTED:
        return None
    parent, stride = parent_grid(grid)
    path = exact_from / COMMITTED[controller].format(grid=parent)
    if not path.exists():
        return None
    head = read_header(path)
    where = str(path)
    # the same controller and model, the exact mode, 10 s
    if head.get("physics") not in (None, MODES["exact"].to_dict()):
        raise BipedError(f"{where}: physics {head.get('physics')} is not the exact mode")
    if controller == "cpg":
        if head.get("engine") != "mujoco" or float(head.get("seconds", -1)) != SECONDS:
            raise BipedError(f"{where}: engine/seconds {head.get('engine')}/"
                             f"{head.get('seconds')}, not mujoco/{SECONDS}")  # fmt: skip
        cpg = {k: v for k, v in (head.get("cpg") or {}).items() if k in CPGParams().to_dict()}
        if cpg != CPGParams().to_dict():
            raise BipedError(f"{where}: CPG parameters {head.get('cpg')} are not Taga's values")
    else:
        job = head.get("job") or {}
        mine = ctrls.description(controller)
        theirs = job.get("controller") or {}
        if (job.get("engine") != "mujoco" or float(job.get("seconds", -1)) != SECONDS
                or job.get("physics") not in (None, MODES["exact"].to_dict())):  # fmt: skip
            raise BipedError(f"{where}: job {job.get('engine')}, {job.get('seconds')} s, "
                             f"{job.get('physics')} is not the exact mode at {SECONDS} s")
        for key in ("pid",):
            if theirs.get(key) != mine.get(key):
                raise BipedError(f"{where}: {key} {theirs.get(key)} differs from "
                                 f"{mine.get(key)}")  # fmt: skip
        ck_t, ck_m = theirs.get("checkpoint") or {}, mine.get("checkpoint") or {}
        if any(ck_t.get(k) != ck_m.get(k) for k in ("path", "epoch", "scenario", "created")):
            raise BipedError(f"{where}: checkpoint {ck_t} is not {ck_m}")
    rows = read_results(path)
    cfgs = grid_configs(grid)
    if stride == 1:
        check_rows(rows, cfgs, where)
        sel = rows
    else:
        check_rows(rows, grid_configs(parent), where)
        by_key = {(round(r["u0"], 6), round(r["ramp_deg"], 6)): r for r in rows}
        sel = []
        for c in cfgs:
            r = by_key.get((round(c.u0, 6), round(c.ramp_deg, 6)))
            if r is None:
                raise BipedError(f"{where}: no row for (u0 {c.u0}, ramp {c.ramp_deg}) of {grid}")
            sel.append(r)
        check_rows(sel, cfgs, f"{where} (subset {grid})")
    wall = head.get("wall_seconds")
    cmd = str(head.get("command", ""))
    threads = None
    if "--threads" in cmd.split():
        parts = cmd.split()
        try:
            threads = int(parts[parts.index("--threads") + 1])
        except (ValueError, IndexError):
            threads = None
    return {"rows": sel, "source": "committed" if stride == 1 else "committed subset",
            "file": str(path),
            "wall_seconds": (float(wall) if wall is not None and stride == 1 else None),
            "threads": threads, "command": cmd, "sim_steps": None}  # fmt: skip


# ----------------------------------------------------------------------------- comparison


def compare(a_rows, b_rows) -> dict[str, Any]:
    """Verdicts of b (fast, half...) against a (exact) on the same configurations, in order."""
    n = len(a_rows)
    sa = [bool(r["success"]) for r in a_rows]
    sb = [bool(r["success"]) for r in b_rows]
    same = sum(x == y for x, y in zip(sa, sb, strict=True))
    wa, wb = sum(sa), sum(sb)
    dis = [{"u0": ra["u0"], "ramp_deg": ra["ramp_deg"], "a": ra["reason"], "b": rb["reason"]}
           for ra, rb, x, y in zip(a_rows, b_rows, sa, sb, strict=True) if x != y]  # fmt: skip
    return {"n": n, "agree": same, "agreement_pct": 100.0 * same / n, "walks_a": wa,
            "walks_b": wb, "rate_a_pct": 100.0 * wa / n, "rate_b_pct": 100.0 * wb / n,
            "rate_diff_pts": 100.0 * (wb - wa) / n,
            "a_only": sum(x and not y for x, y in zip(sa, sb, strict=True)),
            "b_only": sum(y and not x for x, y in zip(sa, sb, strict=True)),
            "reasons": {f"{k[0]} -> {k[1]}": v
                        for k, v in Counter((d["a"], d["b"]) for d in dis).most_common()},
            "disagreements": dis}  # fmt: skip


def verdict(value: float | None, target: float, kind: str) -> dict[str, Any]:
    """met / missed by how much (kind: 'min' = value >= target, 'absmax' = |value| <= target)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return {"met": None, "miss": None}
    if kind == "min":
        return {"met": value >= target, "miss": max(0.0, target - value)}
    return {"met": abs(value) <= target, "miss": max(0.0, abs(value) - target)}


# ----------------------------------------------------------------------------- report


def f1(x, nd=2, suffix=""):
    return "—" if x is None else f"{x:.{nd}f}{suffix}"


def load_txt(cell: dict[str, Any] | None) -> str:
    """The 1-min load average at a computed cell's start and end (how shared the cores were)."""
    if not cell or not cell.get("load_start") or not cell.get("load_end"):
        return "—"
    return f"{cell['load_start'][0]:.1f}-{cell['load_end'][0]:.1f}"


def mark(v: dict[str, Any]) -> str:
    return "" if v["met"] is None else (" ✓" if v["met"] else " ✗")


def build_markdown(doc: dict[str, Any]) -> str:
    t = doc["targets"]
    lines = [
        "# Fast mode against exact (`python benchmarks/fast_mode.py`)",
        "",
        f"fast = {doc['modes']['fast']['integrator']} at {doc['modes']['fast']['dt']:g} s; "
        f"exact = {doc['modes']['exact']['integrator']} at {doc['modes']['exact']['dt']:g} s; "
        f"noise floor = RK4 at {doc['modes']['half']['dt']:g} s against RK4 at "
        f"{doc['modes']['exact']['dt']:g} s. {doc['seconds']:g} s per configuration, the "
        f"paper's success test. "
        f"Targets: agreement >= {t['agreement_pct']:g} %, |rate difference| <= "
        f"{t['abs_rate_diff_pts']:g} points, speed >= {t['speed']:g}x (✓ met, ✗ missed).",
        "",
        "| controller | grid | n | agreement fast/exact | walks exact | walks fast | rate diff "
        "(pts) | wall exact / fast (s) | load exact / fast | speed exact/fast | noise floor "
        "(dt/2 vs dt) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in doc["rows"]:
        c = r["fast_vs_exact"]
        sp = r["speed"]
        sp_txt = "—" if sp["ratio"] is None else f"{sp['ratio']:.2f}x{mark(r['targets']['speed'])}"
        if sp["note"]:
            sp_txt += f" ({sp['note']})"
        nf = r["noise_floor"]
        nf_txt = "not run" if nf is None else (f"{nf['agreement_pct']:.2f} % on {nf['grid']} "
                                               f"({nf['agree']}/{nf['n']})")  # fmt: skip
        wall = f"{f1(r['wall_exact_s'], 1)} / {f1(r['wall_fast_s'], 1)}"
        cl = r["cells"]
        ex_cell = cl.get("exact_recomputed") or (cl["exact"] if r["exact_source"] == "computed"
                                                 else None)  # fmt: skip
        wall += f" | {load_txt(ex_cell)} / {load_txt(cl.get('fast'))}"
        src = "" if r["exact_source"] == "computed" else f" [{r['exact_source']}]"
        rc = r.get("exact_recomputed_vs_committed")
        if rc is not None:
            src += f"; recomputed: {rc['walks_b']}, {rc['agreement_pct']:.2f} % same"
        lines.append(
            f"| {r['controller']} | {r['grid']} | {c['n']} | {c['agreement_pct']:.2f} % "
            f"({c['agree']}){mark(r['targets']['agreement'])} | {c['walks_a']} "
            f"({c['rate_a_pct']:.2f} %){src} | {c['walks_b']} ({c['rate_b_pct']:.2f} %) | "
            f"{c['rate_diff_pts']:+.2f}{mark(r['targets']['rate_diff'])} | {wall} | {sp_txt} | "
            f"{nf_txt} |")  # fmt: skip
    if doc["pooled"]:
        lines += ["", "Pooled over each controller's grids:", "",
                  "| controller | grids | n | agreement | walks exact | walks fast | "
                  "rate diff (pts) |",
                  "|---|---|---|---|---|---|---|"]  # fmt: skip
        for p in doc["pooled"]:
            c = p["fast_vs_exact"]
            lines.append(f"| {p['controller']} | {', '.join(p['grids'])} | {c['n']} | "
                         f"{c['agreement_pct']:.2f} % ({c['agree']}) | {c['walks_a']} | "
                         f"{c['walks_b']} | {c['rate_diff_pts']:+.2f} |")  # fmt: skip
    if doc["noise"]:
        lines += [
            "",
            "Noise grids (exact, dt/2 and fast all computed here, same machine and threads):",
            "",
            "| controller | grid | n | walks exact | walks dt/2 | agreement dt/2 vs dt | "
            "walks fast | agreement fast vs exact | wall exact / dt/2 / fast (s) | speed "
            "exact/fast | recomputed exact vs committed |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in doc["noise"]:
            h, fz = r["half_vs_exact"], r["fast_vs_exact"]
            rep = r.get("exact_vs_committed")
            rep_txt = ("—" if rep is None else
                       f"{rep['agreement_pct']:.2f} % ({rep['agree']}/{rep['n']})")  # fmt: skip
            fast_w = "—" if fz is None else f"{fz['walks_b']}"
            fast_a = "—" if fz is None else f"{fz['agreement_pct']:.2f} % ({fz['agree']})"
            lines.append(
                f"| {r['controller']} | {r['grid']} | {h['n']} | {h['walks_a']} | {h['walks_b']} | "
                f"{h['agreement_pct']:.2f} % ({h['agree']}) | {fast_w} | {fast_a} | "
                f"{f1(r['wall_exact_s'], 1)} / {f1(r['wall_half_s'], 1)} / "
                f"{f1(r['wall_fast_s'], 1)} | {f1(r['speed'], 2, 'x')} | {rep_txt} |")  # fmt: skip
    m = doc["machine"]
    p = doc["provenance"]
    computed = [c for r in doc["rows"] + doc["noise"] for c in r["cells"].values()
                if c.get("source") == "computed" and c.get("load_start")]  # fmt: skip
    span = ""
    if computed:
        loads = [x for c in computed for x in (c["load_start"][0], c["load_end"][0])]
        made = sorted(c.get("created") or "" for c in computed)
        span = (f" The {len(computed)} cells computed here were finished between {made[0]} and "
                f"{made[-1]}; 1-min load average {min(loads):.1f}-{max(loads):.1f} at their starts "
                f"and ends (per cell in the JSON: the cores are shared, so wall times and ratios "
                f"carry that noise).")  # fmt: skip
    lines += [
        "",
        f"Machine: {m['cpu_count']} CPU cores, {doc['threads']} MuJoCo thread(s); load average "
        f"{m['load_start']} at start, {m['load_end']} at end; this run {doc['wall_seconds']:.0f} s "
        f"(cells reused from the cache keep the wall time of the run that made them).{span} "
        f"Code: {p['package']} from {doc['tree']['code_root']}, commit {p['git_commit']}"
        + (", working tree of biped_mj/ modified (diff sha1 "
           f"{doc['tree']['biped_mj_diff_sha1']})" if doc["tree"]["biped_mj_dirty"] else
           ", biped_mj/ unmodified") + f"; {p['created']}. Command: `{p['command']}`.",
    ]  # fmt: skip
    notes = sorted({r["speed"]["explain"] for r in doc["rows"] if r["speed"].get("explain")})
    for n_ in notes:
        lines += ["", n_]
    return "\n".join(lines) + "\n"


def print_table(doc: dict[str, Any]) -> None:
    print(build_markdown(doc))


# ----------------------------------------------------------------------------- main


def parse_list(text: str, what: str, known=None) -> list[str]:
    items = [x.strip() for x in text.split(",") if x.strip()]
    for x in items:
        if known is not None and x not in known:
            raise BipedError(f"{what}: unknown {x!r} (known: {', '.join(known)})")
        if known is None and not is_grid_name(x):
            raise BipedError(f"{what}: unknown grid {x!r}")
    return items


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--controllers", default=",".join(CONTROLLERS),
                    help="comma list of cpg, nn+pid, torque")
    ap.add_argument("--grids", default=None,
                    help="grids for every controller (default: train,val,test for cpg and "
                         "nn+pid, sub2_val,sub2_test for torque, which has no committed exact "
                         "full-grid results)")
    ap.add_argument("--grids-for", action="append", default=[], metavar="CONTROLLER=G1,G2",
                    help="grids of one controller (after --grids; repeatable)")
    ap.add_argument("--noise-grids", default="sub4_train,sub4_val,sub4_test",
                    help="grids of the noise floor (RK4 dt/2 vs dt; '' = none)")
    ap.add_argument("--noise-controllers", default="cpg,nn+pid",
                    help="controllers whose noise floor is measured (comma list; '' = none)")
    ap.add_argument("--exact-from", default="docs/results",
                    help="folder of committed exact results ('' = compute exact everywhere)")
    ap.add_argument("--threads", type=int, default=0, help="MuJoCo threads (0 = all cores)")
    ap.add_argument("--chunk", type=int, default=640, help="simulations per batch")
    ap.add_argument("--cache", default="out/fast_mode", help="folder of the per-cell results")
    ap.add_argument("--out-json", default="docs/results/fast_mode.json")
    ap.add_argument("--out-md", default="docs/results/fast_mode.md")
    ap.add_argument("--seconds", type=float, default=SECONDS,
                    help="simulated seconds per configuration (the paper: 10; committed exact "
                         "files are used only at 10)")
    ap.add_argument("--no-run", action="store_true",
                    help="simulate nothing: print what the cache holds, write no report")
    args = ap.parse_args(argv)
    try:
        return _main(args)
    except BipedError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


def _main(args) -> int:
    global SECONDS
    if not (math.isfinite(args.seconds) and args.seconds > 0):
        raise BipedError(f"--seconds must be > 0, got {args.seconds}")
    SECONDS = float(args.seconds)
    t_start = time.time()
    load_start = loadavg()
    tree = tree_state()
    controllers = parse_list(args.controllers, "--controllers", CONTROLLERS)
    grids = {c: parse_list(DEFAULT_GRIDS[c] if args.grids is None else args.grids, "--grids")
             for c in controllers}  # fmt: skip
    for spec in args.grids_for:
        c, eq, g = spec.partition("=")
        if not eq or c.strip() not in CONTROLLERS:
            raise BipedError(f"--grids-for wants CONTROLLER=G1,G2 with a controller of "
                             f"{CONTROLLERS}, got {spec!r}")  # fmt: skip
        if c.strip() in grids:
            grids[c.strip()] = parse_list(g, "--grids-for")
    noise_grids = parse_list(args.noise_grids, "--noise-grids")
    noise_ctrls = [c for c in parse_list(args.noise_controllers, "--noise-controllers",
                                         CONTROLLERS) if c in controllers]  # fmt: skip
    if args.threads < 0 or args.chunk < 1:
        raise BipedError(f"--threads must be >= 0 and --chunk >= 1, got {args.threads}, "
                         f"{args.chunk}")  # fmt: skip
    exact_from = Path(args.exact_from) if args.exact_from and SECONDS == 10.0 else None
    if exact_from is not None and not exact_from.is_dir():
        raise BipedError(f"--exact-from {exact_from} is not a folder")
    cache = check_writable_dir(args.cache, "--cache")
    out_json = check_writable(args.out_json, "--out-json")
    out_md = check_writable(args.out_md, "--out-md")
    cache.mkdir(parents=True, exist_ok=True)
    ctrls = Controllers()

    def log(msg: str) -> None:
        print(msg, flush=True)

    log(f"{time.strftime('%H:%M:%S')} fast_mode: controllers {controllers}, grids {grids}, "
        f"noise {noise_ctrls} on {noise_grids}, exact from {exact_from}, threads "
        f"{args.threads}, {os.cpu_count()} cores, load {load_start}; biped_mj/ "
        f"{'MODIFIED' if tree['biped_mj_dirty'] else 'clean'} (code from {CODE_ROOT})")  # fmt: skip

    allow = not args.no_run
    cells: dict[tuple[str, str, str], dict[str, Any] | None] = {}
    exact_main: dict[tuple[str, str], dict[str, Any] | None] = {}

    def cell(c: str, g: str, m: str):
        if (c, g, m) not in cells:
            cells[(c, g, m)] = run_cell(ctrls, cache, c, g, m, args.threads, args.chunk,
                                        allow, log)  # fmt: skip
        return cells[(c, g, m)]

    # the main grids: fast, and exact unless committed (read first: a mismatch stops at once)
    for c in controllers:
        for g in grids[c]:
            exact_main[(c, g)] = committed_exact(ctrls, exact_from, c, g)
            if exact_main[(c, g)] is not None:
                log(f"exact {c} {g}: {exact_main[(c, g)]['source']} {exact_main[(c, g)]['file']}")
    for c in controllers:
        for g in grids[c]:
            cell(c, g, "fast")
            if exact_main[(c, g)] is None:
                exact_main[(c, g)] = cell(c, g, "exact")
    # the noise floor: exact, dt/2 and fast, all computed
    for c in noise_ctrls:
        for g in noise_grids:
            for m in ("exact", "half", "fast"):
                cell(c, g, m)

    # ---- the report
    rows_out, noise_out, pooled = [], [], []
    missing = [cell_id(*k) for k, v in cells.items() if v is None]
    missing += [f"{cell_id(c, g, 'exact')}" for (c, g), v in exact_main.items() if v is None
                and cell_id(c, g, "exact") not in missing]  # fmt: skip
    for c in noise_ctrls:
        for g in noise_grids:
            ex, ha, fa = cells[(c, g, "exact")], cells[(c, g, "half")], cells[(c, g, "fast")]
            if ex is None or ha is None:
                continue
            rep = None
            com = committed_exact(ctrls, exact_from, c, g)
            if com is not None:
                rep = compare(com["rows"], ex["rows"])
                rep["file"] = com["file"]
            we, wf = ex.get("wall_seconds"), (fa or {}).get("wall_seconds")
            noise_out.append({
                "controller": c, "grid": g, "half_vs_exact": compare(ex["rows"], ha["rows"]),
                "fast_vs_exact": None if fa is None else compare(ex["rows"], fa["rows"]),
                "exact_vs_committed": rep, "wall_exact_s": we,
                "wall_half_s": ha.get("wall_seconds"), "wall_fast_s": wf,
                "speed": (we / wf) if (we and wf) else None,
                "cells": {m: {k: v for k, v in x.items() if k != "rows"}
                          for m, x in (("exact", ex), ("half", ha), ("fast", fa)) if x},
            })  # fmt: skip

    def noise_for(c: str, g: str) -> dict[str, Any] | None:
        """The noise floor measured on a sub-grid of g's paper grid, for controller c."""
        parent = parent_grid(g)[0]
        cands = [n for n in noise_out
                 if n["controller"] == c and parent_grid(n["grid"])[0] == parent]  # fmt: skip
        if not cands:
            return None
        n = cands[0]
        return {"grid": n["grid"], **{k: n["half_vs_exact"][k] for k in
                                      ("n", "agree", "agreement_pct", "rate_diff_pts")}}

    for c in controllers:
        pool_a, pool_b, pool_g = [], [], []
        for g in grids[c]:
            ex, fa = exact_main[(c, g)], cells[(c, g, "fast")]
            if ex is None or fa is None:
                continue
            cmp_ = compare(ex["rows"], fa["rows"])
            pool_a += ex["rows"]
            pool_b += fa["rows"]
            pool_g.append(g)
            we, wf = ex.get("wall_seconds"), fa.get("wall_seconds")
            note, explain, ratio = "", "", None
            # an exact cell computed here beside a committed one (an earlier run with
            # --exact-from ''): its wall time gives a measured ratio, its verdicts a check
            recomputed = None if ex["source"] == "computed" else run_cell(
                ctrls, cache, c, g, "exact", args.threads, args.chunk, False, log)
            rep_main = None
            if recomputed is not None:
                rep_main = compare(ex["rows"], recomputed["rows"])
                we = recomputed["wall_seconds"]
            if ex["source"] == "computed" or recomputed is not None:
                ratio = we / wf
                if recomputed is not None:
                    note = "exact recomputed here"
            elif we:
                ratio = we / wf
                th = ex.get("threads")
                note = f"exact wall from {Path(ex['file']).name}'s header"
                explain = (f"Speed where exact is committed: the exact wall time is the committed "
                           f"file's header `wall_seconds` (that run: "
                           f"{f'{th} thread(s)' if th else 'threads unknown'}, its own load), "
                           f"the fast one measured here with {args.threads or os.cpu_count()} "
                           f"thread(s); the noise-grid rows give a ratio measured on one machine "
                           f"state.")  # fmt: skip
            else:
                nz = [n for n in noise_out if n["controller"] == c and n["speed"]]
                if nz:
                    ratio = sum(n["wall_exact_s"] for n in nz) / sum(n["wall_fast_s"] for n in nz)
                    note = f"measured on {', '.join(n['grid'] for n in nz)}"
                    explain = ("Speed where the committed exact file records no wall time (the "
                               "CPG's): the ratio of the summed wall times on the noise grids, "
                               "exact and fast run here on the same configurations.")
                else:
                    note = "committed file records no wall time"
            rows_out.append({
                "controller": c, "grid": g, "exact_source": ex["source"],
                "exact_file": ex.get("file"), "fast_file": fa.get("file"),
                "fast_vs_exact": cmp_, "wall_exact_s": we, "wall_fast_s": wf,
                "sim_steps_exact": ex.get("sim_steps"), "sim_steps_fast": fa.get("sim_steps"),
                "speed": {"ratio": ratio, "note": note, "explain": explain},
                "exact_recomputed_vs_committed": rep_main,
                "noise_floor": noise_for(c, g),
                "targets": {
                    "agreement": verdict(cmp_["agreement_pct"], TARGETS["agreement_pct"], "min"),
                    "rate_diff": verdict(cmp_["rate_diff_pts"], TARGETS["abs_rate_diff_pts"],
                                         "absmax"),
                    "speed": verdict(ratio, TARGETS["speed"], "min"),
                },
                "cells": {m: {k: v for k, v in x.items() if k != "rows"}
                          for m, x in (("exact", ex), ("fast", fa),
                                       ("exact_recomputed", recomputed)) if x},
            })  # fmt: skip
        if len(pool_g) > 1:
            pooled.append({"controller": c, "grids": pool_g,
                           "fast_vs_exact": compare(pool_a, pool_b)})  # fmt: skip
    doc = {
        "provenance": provenance(),
        "machine": {"cpu_count": os.cpu_count(), "load_start": load_start,
                    "load_end": loadavg()},
        "tree": tree,
        "threads": args.threads,
        "chunk": args.chunk,
        "seconds": SECONDS,
        "modes": {k: v.to_dict() for k, v in MODES.items()},
        "physics_modes": {k: list(v) for k, v in PHYSICS_MODES.items()},
        "targets": TARGETS,
        "exact_from": str(exact_from) if exact_from else None,
        "wall_seconds": round(time.time() - t_start, 1),
        "rows": rows_out,
        "pooled": pooled,
        "noise": noise_out,
        "complete": not missing,
        "missing": missing,
    }
    doc = plain(doc, default=str)
    md = build_markdown(doc)
    print(md, flush=True)
    if missing:
        print(f"not run yet: {', '.join(missing)} (run without --no-run to compute them)")
    if args.no_run:
        return 0
    if missing:
        return 1
    atomic_write_text(out_json, json.dumps(doc, indent=1) + "\n")
    atomic_write_text(out_md, md)
    log(f"wrote {out_json} and {out_md} in {doc['wall_seconds']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
