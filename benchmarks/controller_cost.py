"""What a network pipeline costs on a grid compared with the CPG sweep of the same grid.

    python benchmarks/controller_cost.py [--configs 160] [--seconds 1] [--threads 0]
        [--torque checkpoints/torque.pt] [--position checkpoints/position.pt]
        [--replacement checkpoints/pid_replacement.pt]

Runs :func:`biped_mj.experiments.grid.run_grid` on the same N configurations of the training grid
(evenly
spaced over its u0-major points) with the CPG and with each network pipeline whose checkpoint
exists (torque network; position network + PID; position network + PID-replacement network),
in this order, in one process, and prints for each: wall time, simulated physics steps,
sim-steps per second, and the ratio of its rate to the CPG's measured in the same run.

Rates count the steps actually simulated (``GridResult.sim_steps``; early exit removes the
failed simulations), so a pipeline that falls early is not flattered; ``--seconds 1`` keeps
most simulations alive. The issue's target: a network pipeline costs at most a few times the
CPG sweep (ratio of rates >= ~0.3).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from biped_mj.control.pipelines import make_factory
from biped_mj.experiments.grid import SweepSettings, cpg_factory, grid_points, run_grid
from biped_mj.physics.config import PhysicsMode, RunConfig

CHECKPOINTS = Path(__file__).resolve().parent.parent / "checkpoints"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--configs", type=int, default=160)
    p.add_argument("--seconds", type=float, default=1.0)
    p.add_argument("--threads", type=int, default=0)
    p.add_argument("--torque", default=str(CHECKPOINTS / "torque.pt"))
    p.add_argument("--position", default=str(CHECKPOINTS / "position.pt"))
    p.add_argument("--replacement", default=str(CHECKPOINTS / "pid_replacement.pt"))
    args = p.parse_args()
    pts = grid_points("train")
    idx = np.linspace(0, len(pts) - 1, min(args.configs, len(pts))).round().astype(int)
    cfgs = [RunConfig(u0=float(u), ramp_deg=float(r)) for u, r in pts[idx]]
    pipelines = [("cpg", lambda: cpg_factory())]
    if Path(args.torque).exists():
        pipelines.append(("torque", lambda: make_factory("torque", args.torque)))
    if Path(args.position).exists():
        pipelines.append(("nn+pid", lambda: make_factory("nn+pid", args.position)))
        if Path(args.replacement).exists():
            pipelines.append(("nn+nn", lambda: make_factory("nn+nn", args.position,
                                                            args.replacement)))
    skipped = {"torque", "nn+pid", "nn+nn"} - {n for n, _ in pipelines}
    print(f"{len(cfgs)} configurations x {args.seconds:g} s, threads {args.threads or 'all'}, "
          f"load average {os.getloadavg()[0]:.2f}")  # fmt: skip
    if skipped:
        print(f"(no checkpoint for {', '.join(sorted(skipped))}: skipped)")
    base = None
    print(f"{'pipeline':<8} {'wall s':>8} {'sim-steps':>11} {'steps/s':>10} {'walks':>6} "
          f"{'rate vs CPG':>12}")  # fmt: skip
    for name, make in pipelines:
        factory = make()
        t0 = time.perf_counter()
        res = run_grid(cfgs, factory, SweepSettings(seconds=args.seconds, nthread=args.threads),
                       PhysicsMode(), progress=False, desc=name)  # fmt: skip
        wall = time.perf_counter() - t0
        rate = res.sim_steps / wall
        base = rate if base is None else base
        walks = sum(r["success"] for r in res.rows)
        print(f"{name:<8} {wall:>8.2f} {res.sim_steps:>11,d} {rate:>10,.0f} {walks:>6d} "
              f"{rate / base:>12.2f}", flush=True)  # fmt: skip
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
