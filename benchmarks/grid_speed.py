"""How close a grid sweep comes to MuJoCo's raw stepping speed, per physics mode and controller.

    python benchmarks/grid_speed.py [--grid train] [--modes exact,fast] [--controllers cpg,nn+pid]
                                    [--seconds 10] [--chunk 640] [--threads 0] [--out DIR]

For each (controller, physics mode) it measures, in the same run and on the same threads:

* the raw rate: a ``mujoco.batch.Batch`` of ``--chunk`` copies of the model stepped in C by
  ``batch.step(nstep=K)``, no controller (sim-steps/s), before and after the sweep (their mean
  is the baseline), twice: with MuJoCo's stage timers off, as the engine's loop steps
  (:func:`biped_mj.physics.fused_step.stage_timers_off`; the baseline of ``ratio``), and as
  the bindings leave them (their time callback on: ``raw_default``, ``ratio_default``), which
  costs the step itself about a sixth;
* the sweep: :func:`biped_mj.experiments.grid.run_grid` (a full-batch
  :func:`~biped_mj.experiments.sweep.sweep`: a slot takes the next configuration when its
  simulation falls) over the whole grid and the whole ``--seconds``, counting only the steps
  actually simulated (early exit never counts), and the share of its wall time spent inside
  the compiled step loop (per-step kernels and MuJoCo's steps, one call per stretch of steps;
  the rest is Python: refills, controllers at their own rate);
* the same two rates by this process's CPU time instead of wall time (``ratio by CPU time``:
  the measure that other jobs on the cores do not distort);
* cost per 10 s rollout in core-seconds (CPU time / equivalent full rollouts), beside
  the public serial C++ reimplementation of Taga's model (RK4 at 1e-4 s: 0.47 s on one core).

Prints a table and writes ``grid_speed.json`` / ``grid_speed.md`` into ``--out`` (with the
machine, the load average and provenance). Target: sweep rate >= 0.85 x raw in both modes.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import time
from pathlib import Path

from biped_mj.control.pipelines import make_factory
from biped_mj.experiments.grid import SweepSettings, cpg_factory, grid_configs, run_grid
from biped_mj.files import atomic_write_text, provenance
from biped_mj.physics.config import PhysicsMode
from biped_mj.physics.fused_step import stage_timers_off
from biped_mj.physics.mujoco_engine import MujocoEngine

TARGET = 0.85
CPP_SECONDS_PER_ROLLOUT = 0.47  #: serial C++ reimplementation, RK4 1e-4 s, one core, 10 s
CHECKPOINTS = Path(__file__).resolve().parent.parent / "checkpoints"


def raw_rate(n: int, physics: PhysicsMode, nthread: int, seconds: float = 0.05,
             timers: bool = False) -> tuple[float, float]:  # fmt: skip
    """Best of three (wall, CPU) sim-steps/s of a Batch of n bipeds stepped in C, ``seconds``
    each (CPU: this process's CPU time, all threads; robust to other jobs on the cores), with
    MuJoCo's stage timers as the bindings leave them (``timers``) or off."""
    eng = MujocoEngine(n=n, dt=physics.dt, integrator=physics.integrator, nthread=nthread)
    k = max(1, int(round(seconds / physics.dt)))
    best = best_cpu = 0.0
    for _ in range(3):
        eng.reset()
        with contextlib.nullcontext() if timers else stage_timers_off():
            t0, c0 = time.perf_counter(), time.process_time()
            eng.batch.step(nstep=k)
            best = max(best, n * k / (time.perf_counter() - t0))
            best_cpu = max(best_cpu, n * k / (time.process_time() - c0))
    return best, best_cpu


class StepClock:
    """Wall time spent inside the engine's compiled step loop (``MujocoEngine._run``: the
    kernels and MuJoCo's steps, :mod:`biped_mj.physics.fused_step`) during a sweep."""

    def __init__(self) -> None:
        self.seconds = 0.0

    def __enter__(self):
        self._orig = orig = MujocoEngine._run

        def timed(engine, *a, **k):
            t0 = time.perf_counter()
            try:
                return orig(engine, *a, **k)
            finally:
                self.seconds += time.perf_counter() - t0

        MujocoEngine._run = timed
        return self

    def __exit__(self, *exc) -> None:
        MujocoEngine._run = self._orig


def factory(controller: str):
    if controller == "cpg":
        return cpg_factory()
    if controller == "nn+pid":
        return make_factory("nn+pid", CHECKPOINTS / "position.pt")
    if controller == "torque":
        return make_factory("torque", CHECKPOINTS / "torque.pt")
    raise SystemExit(f"unknown controller {controller!r}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--grid", default="train", help="grid name (train, sub2_train, ...)")
    ap.add_argument("--modes", default="exact,fast")
    ap.add_argument("--controllers", default="cpg,nn+pid")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--chunk", type=int, default=640, help="simulations in lockstep")
    ap.add_argument("--threads", type=int, default=0, help="MuJoCo threads (0 = all cores)")
    ap.add_argument("--out", default=None, help="folder for grid_speed.json/.md (default: print)")
    args = ap.parse_args()
    cfgs = grid_configs(args.grid)
    cores = os.cpu_count() or 1
    threads = args.threads or cores
    load0 = os.getloadavg()
    print(f"{args.grid}: {len(cfgs)} configurations x {args.seconds:g} s, {args.chunk} slots, "
          f"{threads} thread(s) on {cores} cores; load {load0[0]:.1f}", flush=True)
    rows = []
    for controller in args.controllers.split(","):
        fac = factory(controller)
        for mode in args.modes.split(","):
            phys = PhysicsMode.named(mode)
            slots = min(args.chunk, len(cfgs))
            before, before_cpu = raw_rate(slots, phys, args.threads)
            before_d, _ = raw_rate(slots, phys, args.threads, timers=True)
            c0 = time.process_time()
            with StepClock() as clock:
                sweep = SweepSettings(seconds=args.seconds, chunk=slots, nthread=args.threads)
                res = run_grid(cfgs, fac, sweep, phys, progress=False)
            cpu = time.process_time() - c0
            after, after_cpu = raw_rate(slots, phys, args.threads)
            after_d, _ = raw_rate(slots, phys, args.threads, timers=True)
            raw = 0.5 * (before + after)
            raw_default = 0.5 * (before_d + after_d)
            raw_cpu = 0.5 * (before_cpu + after_cpu)
            rate = res.sim_steps / res.wall_seconds
            rate_cpu = res.sim_steps / cpu
            # core-seconds: this process's CPU time (all threads) per equivalent 10 s rollout
            per_rollout = cpu / (res.sim_steps * phys.dt / 10.0)
            row = {
                "controller": controller, "mode": mode, "integrator": phys.integrator,
                "dt": phys.dt, "configs": len(cfgs), "walks": int(res.success.sum()),
                "sim_steps": res.sim_steps, "wall_s": round(res.wall_seconds, 1),
                "rate_k": round(rate / 1e3, 1), "raw_k": round(raw / 1e3, 1),
                "raw_before_k": round(before / 1e3, 1), "raw_after_k": round(after / 1e3, 1),
                "ratio": round(rate / raw, 3),
                "raw_default_k": round(raw_default / 1e3, 1),
                "ratio_default": round(rate / raw_default, 3),
                "cpu_s": round(cpu, 1), "rate_cpu_k": round(rate_cpu / 1e3, 1),
                "raw_cpu_k": round(raw_cpu / 1e3, 1), "ratio_cpu": round(rate_cpu / raw_cpu, 3),
                "c_share": round(clock.seconds / res.wall_seconds, 3),
                "core_s_per_rollout": round(per_rollout, 3),
                "vs_cpp": round(CPP_SECONDS_PER_ROLLOUT / per_rollout, 2),
            }  # fmt: skip
            rows.append(row)
            print(f"{controller:7s} {mode:5s}: {res.sim_steps / 1e6:7.1f} M sim-steps in "
                  f"{res.wall_seconds:6.1f} s = {rate / 1e3:6.1f} k/s; raw {raw / 1e3:6.1f} k/s;"
                  f" ratio {rate / raw:.2f} (target {TARGET}; against the Batch with the "
                  f"bindings' timers, {raw_default / 1e3:.1f} k/s: {rate / raw_default:.2f}), "
                  "by CPU time "
                  f"{rate_cpu / raw_cpu:.2f}; "
                  f"{100 * row['c_share']:.0f} % in the compiled loop; {per_rollout:.3f} core-s "
                  "per 10 s rollout "
                  f"(C++ {CPP_SECONDS_PER_ROLLOUT} s: x{row['vs_cpp']:.2f}); walks "
                  f"{row['walks']}", flush=True)  # fmt: skip
    load1 = os.getloadavg()
    if args.out:
        out = Path(args.out)
        doc = {"provenance": provenance(), "machine": {"cpu_count": cores, "threads": threads,
               "load_start": load0, "load_end": load1}, "grid": args.grid,
               "seconds": args.seconds, "chunk": args.chunk, "target": TARGET,
               "cpp_seconds_per_rollout": CPP_SECONDS_PER_ROLLOUT, "rows": rows}  # fmt: skip
        atomic_write_text(out / "grid_speed.json", json.dumps(doc, indent=1) + "\n")
        head = ("| controller | mode | configs | M sim-steps | wall (s) | k sim-steps/s | raw k/s "
                "| ratio | raw k/s, bindings' timers on | ratio to it | CPU (s) "
                "| ratio by CPU time | in the compiled loop "
                "| core-s per 10 s rollout | C++ / ours |\n"
                "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n")
        body = "".join(
            f"| {r['controller']} | {r['mode']} ({r['integrator']} {r['dt']:g} s) | "
            f"{r['configs']} | {r['sim_steps'] / 1e6:.1f} | {r['wall_s']} | {r['rate_k']} | "
            f"{r['raw_k']} | {r['ratio']:.2f} | {r['raw_default_k']} | "
            f"{r['ratio_default']:.2f} | {r['cpu_s']} | {r['ratio_cpu']:.2f} | "
            f"{100 * r['c_share']:.0f} % | "
            f"{r['core_s_per_rollout']:.3f} | {r['vs_cpp']:.2f} |\n" for r in rows)
        note = (f"\n{args.grid} grid, {args.seconds:g} s, {args.chunk} slots, {threads} thread(s) "
                f"on {cores} cores; load average {load0[0]:.1f} at the start, {load1[0]:.1f} "
                "at the end. `python benchmarks/grid_speed.py`\n")
        atomic_write_text(out / "grid_speed.md", head + body + note)
        print(f"wrote {out / 'grid_speed.json'} and {out / 'grid_speed.md'}")


if __name__ == "__main__":
    main()
