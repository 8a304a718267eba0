"""How close a CPG grid sweep comes to MuJoCo's raw stepping speed, in one run.

    python benchmarks/grid_speed.py [--configs 320] [--seconds 2] [--threads 0]
                                    [--alive-seconds 0.5] [--chunk N] [--raw-steps 1000]

Measures, on the same machine and thread count:

(a) raw physics: the biped model in a ``mujoco.batch.Batch`` of N copies stepped in C by
    ``batch.step(nstep=K)`` with no controller (sim-steps/s), the same batch stepped one
    ``batch.step()`` call per step (what the engine does), and single-thread ``mujoco.mj_step``
    (us/step, in C with ``nstep`` and from a Python loop);
(b) the CPG grid sweep: :func:`biped_mj.experiments.grid.run_grid` on N configurations of the
training grid
    (evenly spaced over its 1240 u0-major points, so every u0 and every ramp of the 40 x 31 grid
    is represented), ``--seconds`` long. Its rate counts only the steps actually simulated
    (``GridResult.sim_steps``, which early exit shrinks) over the wall time (engine
    construction included);
(c) the same sweep over ``--alive-seconds`` (0.5 s: nothing has failed yet), whose rate is that
    of a full batch.

Prints both rates and their ratio (target >= 0.70 with all cores), the measured early-exit
saving and an extrapolated time for the whole training grid at the paper's 10 s. The raw rate
is measured before and after the sweeps; the ratio uses their mean. On shared cores the
numbers are noisy (the load average is printed with them), so the sweep also times its own
``Batch.step`` calls: their share of the wall, times the measured cost of stepping one call per
step rather than K per call, estimates the ratio independently of how busy the cores were.
"""

from __future__ import annotations

import argparse
import os
import time

import mujoco
import numpy as np

from biped_mj.experiments.grid import cpg_factory, grid_points, run_grid
from biped_mj.physics.config import RunConfig
from biped_mj.physics.model import build_model
from biped_mj.physics.mujoco_engine import MujocoEngine
from biped_mj.physics.params import DT

TRAIN_SECONDS = 10.0  #: the paper's run length
TARGET = 0.70


def sub_grid(n: int) -> list[RunConfig]:
    """About n configurations of the training grid covering all its 40 u0 and 31 ramp values.

    Every u0 row keeps ``k = round(n / 40)`` ramps, evenly spaced and shifted by one ramp from
    row to row, so that all 31 ramps occur (320: 8 ramps per u0). Fewer than 40: evenly spaced
    points of the u0-major list.
    """
    pts = grid_points("train")
    n_u0, n_ramp = 40, 31
    if n < n_u0:
        idx = np.unique(np.round(np.linspace(0, len(pts) - 1, n)).astype(int))
    else:
        k = min(n_ramp, max(1, round(n / n_u0)))
        idx = np.array([i * n_ramp + (int(m * n_ramp / k) + i) % n_ramp
                        for i in range(n_u0) for m in range(k)])  # fmt: skip
        idx = np.unique(idx)
    return [RunConfig(u0=float(u), ramp_deg=float(r)) for u, r in pts[idx]]


def raw_batch_rate(n: int, nthread: int, nstep: int, repeats: int = 3) -> tuple[float, float]:
    """Best-of sim-steps/s of a Batch of n bipeds: one ``step(nstep=K)`` call, and K calls."""
    eng = MujocoEngine(n=n, nthread=nthread)  # the engine's model and batch, initial state
    best_c = best_py = 0.0
    for _ in range(repeats):
        eng.reset()
        t0 = time.perf_counter()
        eng.batch.step(nstep=nstep)
        best_c = max(best_c, n * nstep / (time.perf_counter() - t0))
        eng.reset()
        t0 = time.perf_counter()
        for _ in range(nstep):
            eng.batch.step()
        best_py = max(best_py, n * nstep / (time.perf_counter() - t0))
    return best_c, best_py


def single_thread_us(nstep: int) -> tuple[float, float]:
    """us per ``mj_step`` on one thread: with ``nstep`` in C, and one call per step."""
    m = build_model(scene=False)
    d = mujoco.MjData(m)
    best_c = best_py = np.inf
    for _ in range(3):
        mujoco.mj_resetData(m, d)
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, nstep=nstep)
        best_c = min(best_c, (time.perf_counter() - t0) / nstep * 1e6)
        mujoco.mj_resetData(m, d)
        t0 = time.perf_counter()
        for _ in range(nstep):
            mujoco.mj_step(m, d)
        best_py = min(best_py, (time.perf_counter() - t0) / nstep * 1e6)
    return best_c, best_py


class _StepClock:
    """Wall time spent inside ``mujoco.batch.Batch.step`` (the C stepping) during a sweep."""

    def __init__(self) -> None:
        self.seconds = 0.0

    def __enter__(self):
        self._orig = orig = mujoco.batch.Batch.step

        def timed(batch, *a, **k):
            t0 = time.perf_counter()
            try:
                return orig(batch, *a, **k)
            finally:
                self.seconds += time.perf_counter() - t0

        mujoco.batch.Batch.step = timed
        return self

    def __exit__(self, *exc) -> None:
        mujoco.batch.Batch.step = self._orig


def sweep(configs, seconds: float, nthread: int, chunk: int):
    with _StepClock() as clock:
        res = run_grid(configs, cpg_factory(), seconds=seconds, chunk=chunk, nthread=nthread,
                       progress=False)  # fmt: skip
    nsteps = int(round(seconds / DT))
    full = len(configs) * nsteps
    alive = sum(r["reason"] in ("ok", "slow") for r in res.rows)
    return res, res.sim_steps / res.wall_seconds, full, alive, clock.seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--configs", type=int, default=320, help="configurations (of 1240)")
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated time of the sweep (s)")
    ap.add_argument("--threads", type=int, default=0, help="MuJoCo threads (0 = all cores)")
    ap.add_argument("--alive-seconds", type=float, default=0.5,
                    help="length of the all-alive sweep (s; 0 = skip)")  # fmt: skip
    ap.add_argument("--chunk", type=int, default=None, help="lockstep batch (default: all)")
    ap.add_argument("--raw-steps", type=int, default=1000, help="K for batch.step(nstep=K)")
    args = ap.parse_args()

    configs = sub_grid(args.configs)
    n = len(configs)
    chunk = args.chunk or n
    cores = os.cpu_count()
    threads = args.threads or cores
    print(f"{n} configurations of the training grid ({len({c.u0 for c in configs})} u0 x "
          f"{len({c.ramp_deg for c in configs})} ramp values), chunk {chunk}, "
          f"{threads} thread(s) on {cores} cores; load average "
          f"{', '.join(f'{x:.1f}' for x in os.getloadavg())}")  # fmt: skip

    # (a) raw physics
    raw_batch = min(chunk, n)
    c_before, py_before = raw_batch_rate(raw_batch, args.threads, args.raw_steps)
    us_c, us_py = single_thread_us(max(2000, args.raw_steps))
    print(
        f"raw physics, Batch of {raw_batch}: {c_before / 1e3:8.1f} k sim-steps/s with "
        f"step(nstep={args.raw_steps}), {py_before / 1e3:8.1f} k with one step() per step"
    )
    print(f"single thread mj_step: {us_c:.2f} us/step in C (nstep), {us_py:.2f} us/step from a "
          f"Python loop ({1e6 / us_c / 1e3:.1f} k steps/s)")  # fmt: skip

    # (c) all alive first (short), then (b) the sweep with early exit
    alive_line = None
    if args.alive_seconds > 0:
        res_a, rate_a, full_a, alive_a, c_a = sweep(configs, args.alive_seconds, args.threads,
                                                    chunk)  # fmt: skip
        failed = n - alive_a
        alive_line = (rate_a, failed, res_a.sim_steps / full_a, res_a.wall_seconds, c_a)
    res, rate, full, alive, c_sweep = sweep(configs, args.seconds, args.threads, chunk)

    c_after, py_after = raw_batch_rate(raw_batch, args.threads, args.raw_steps)
    raw = 0.5 * (c_before + c_after)
    print(f"raw physics again after the sweeps: {c_after / 1e3:8.1f} k sim-steps/s "
          f"(mean {raw / 1e3:.1f} k); load average {os.getloadavg()[0]:.1f}")  # fmt: skip

    per_call = 0.5 * (py_before / c_before + py_after / c_after)  # back to back: same load
    saving = 1.0 - res.sim_steps / full
    print(f"\nCPG sweep, {args.seconds:g} s: {res.sim_steps / 1e6:.2f} M sim-steps simulated of "
          f"{full / 1e6:.2f} M in {res.wall_seconds:.1f} s = {rate / 1e3:.1f} k env-steps/s; "
          f"ratio to raw {rate / raw:.2f} (target >= {TARGET:.2f})")  # fmt: skip
    print(f"  in C stepping: {c_sweep:.1f} s of {res.wall_seconds:.1f} s "
          f"({100 * c_sweep / res.wall_seconds:.0f} %: the Python step loop costs the rest); "
          f"stepping rate inside it {res.sim_steps / c_sweep / 1e3:.1f} k sim-steps/s")  # fmt: skip
    print(f"  load-robust estimate of the ratio: C share {c_sweep / res.wall_seconds:.2f} x "
          f"step()/step(nstep) {per_call:.2f} = {per_call * c_sweep / res.wall_seconds:.2f} "
          "(the ratio if the stepping inside the sweep ran at the raw speed)")  # fmt: skip
    print(f"  early exit: {n - alive}/{n} failed before {args.seconds:g} s, saving "
          f"{100 * saving:.1f} % of the steps; {int(res.success.sum())} walk")  # fmt: skip
    if alive_line:
        rate_a, failed, frac, wall, c_a = alive_line
        note = "nothing failed" if failed == 0 else f"{failed} failed already"
        print(f"CPG sweep, {args.alive_seconds:g} s ({note}; {100 * frac:.1f} % of the steps "
              f"run): {rate_a / 1e3:.1f} k env-steps/s in {wall:.1f} s; ratio to raw "
              f"{rate_a / raw:.2f}; in C stepping {100 * c_a / wall:.0f} % of it, estimate "
              f"{per_call * c_a / wall:.2f}")  # fmt: skip

    # extrapolation to the whole training grid at 10 s
    nsteps10 = int(round(TRAIN_SECONDS / DT))
    scale = 1240 / n
    no_exit = 1240 * nsteps10 / rate
    # survivors at --seconds are assumed to run to the end (an upper bound on the steps)
    steps10 = scale * (res.sim_steps + alive * (nsteps10 - int(round(args.seconds / DT))))
    with_exit = steps10 / rate
    print(f"\nwhole training grid (1240 x {TRAIN_SECONDS:g} s = {1240 * nsteps10 / 1e6:.0f} M "
          f"sim-steps) at {rate / 1e3:.1f} k env-steps/s: {no_exit / 60:.1f} min without early "
          f"exit; {with_exit / 60:.1f} min with it ({100 * (1 - steps10 / (1240 * nsteps10)):.0f}"
          f" % of the steps saved if the {alive}/{n} alive at {args.seconds:g} s all run to "
          f"{TRAIN_SECONDS:g} s)")  # fmt: skip


if __name__ == "__main__":
    main()
