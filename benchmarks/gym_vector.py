"""Env-steps per second of the batched vector env against SyncVectorEnv of single envs.

    python benchmarks/gym_vector.py [--envs 1,16,64,256] [--modes exact,fast]
                                    [--cpg residual] [--seconds 1.0] [--out DIR]

For each physics mode and number of environments N it makes, in the same run,
``gymnasium.make_vec("biped_mj/TagaBiped-walk-v0", N, vectorization_mode=...)`` twice:

* ``batched``: ``vector_entry_point``, :class:`biped_mj.gym.vector.TagaBipedVectorEnv` (one
  ``mujoco.batch`` of N simulations, the engine's compiled step, one thread: ``nthread=1``);
* ``sync``: ``SyncVectorEnv`` of N :class:`biped_mj.gym.env.TagaBipedEnv` (the suite's
  Physics and its compiled step, one simulation per env, stepped one after the other);

both with per-env configurations drawn from ``{"u0": (3, 8), "ramp_deg": (-5, 5)}`` (seed 0),
the CPG in the residual mode (``--cpg none`` for open loop, whose falls autoreset) and small
random actions (+-0.05, the same for both). After two warm-up steps it times vector steps for
at least ``--seconds`` of wall time (and 3 steps), and reports env-steps/s (vector steps x N
per second) by wall time and by this process's CPU time (the measure other jobs on the cores
distort least), and the ratio batched / sync (CPU time). Prints a Markdown table; with
``--out``, writes ``gym_vector.json`` / ``gym_vector.md`` there with the machine, its load and
provenance. A benchmark, not a test.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import gymnasium
import numpy as np

import biped_mj.gym
from biped_mj.files import atomic_write_text, provenance

ENV_ID = biped_mj.gym.IDS["walk"]
OPTIONS = {"u0": (3.0, 8.0), "ramp_deg": (-5.0, 5.0)}
KINDS = {"batched": "vector_entry_point", "sync": "sync"}


def measure(kind: str, n: int, mode: str, cpg: str, seconds: float) -> dict[str, float]:
    """Env-steps/s of one vector env (wall and CPU time) and the seconds it took to make."""
    kw = {"nthread": 1} if kind == "batched" else {}
    t0 = time.perf_counter()
    envs = gymnasium.make_vec(ENV_ID, n, vectorization_mode=KINDS[kind], physics=mode, cpg=cpg,
                              options=OPTIONS, **kw)  # fmt: skip
    envs.reset(seed=0)
    made = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    for _ in range(2):
        envs.step(rng.uniform(-0.05, 0.05, (n, 6)))
    steps, wall0, cpu0 = 0, time.perf_counter(), time.process_time()
    while steps < 3 or time.perf_counter() - wall0 < seconds:
        envs.step(rng.uniform(-0.05, 0.05, (n, 6)))
        steps += 1
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    envs.close()
    return {"wall": steps * n / wall, "cpu": steps * n / cpu, "steps": steps, "made_s": made}


def table(results: dict) -> str:
    lines = ["| mode | N | batched env-steps/s (wall / CPU) | sync env-steps/s (wall / CPU) "
             "| batched / sync (CPU) |", "|---|---|---|---|---|"]  # fmt: skip
    for (mode, n), r in results.items():
        b, s = r["batched"], r["sync"]
        lines.append(f"| {mode} | {n} | {b['wall']:,.0f} / {b['cpu']:,.0f} | "
                     f"{s['wall']:,.0f} / {s['cpu']:,.0f} | {b['cpu'] / s['cpu']:.2f} |")
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--envs", default="1,16,64,256", help="numbers of environments")
    ap.add_argument("--modes", default="exact,fast")
    ap.add_argument("--cpg", default="residual", choices=("residual", "none"))
    ap.add_argument("--seconds", type=float, default=1.0, help="wall seconds timed per cell")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    sizes = [int(v) for v in args.envs.split(",")]
    modes = args.modes.split(",")
    for mode in modes:  # warm-up: compile and load the steps before anything is timed
        for kind in KINDS:
            measure(kind, 1, mode, args.cpg, 0.0)
    results = {}
    for mode in modes:
        for n in sizes:
            results[(mode, n)] = {k: measure(k, n, mode, args.cpg, args.seconds) for k in KINDS}
            r = results[(mode, n)]
            print(f"{mode} N={n}: batched {r['batched']['cpu']:,.0f}, sync "
                  f"{r['sync']['cpu']:,.0f} env-steps/s (CPU)", flush=True)
    load = os.getloadavg()
    head = (f"gym vector env-steps/s, {ENV_ID}, cpg={args.cpg}, one thread; load average "
            f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores")  # fmt: skip
    text = table(results)
    print(head)
    print(text)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        doc = {"provenance": provenance(), "load": load, "cpus": os.cpu_count(),
               "cpg": args.cpg, "seconds": args.seconds,
               "results": [{"mode": m, "envs": n, **{k: v for k, v in r.items()}}
                           for (m, n), r in results.items()]}  # fmt: skip
        atomic_write_text(args.out / "gym_vector.json", json.dumps(doc, indent=1) + "\n")
        atomic_write_text(args.out / "gym_vector.md", f"{head}\n\n{text}\n")


if __name__ == "__main__":
    main()
