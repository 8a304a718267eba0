"""Energy conservation of both engines in a conservative free fall.

    python benchmarks/energy.py [--seconds 1] [--dt 1e-4 5e-4 1e-3]

The biped with every dissipative gain, the knee stop and the ground switched off
(b1 = b2 = bk = kk = kg = bg = 0), no torque, starts from the paper's initial posture with
rates qd = [x1', x2', theta1'..theta4'] = [0.3, 0.5, 2, -1.5, 1, -2] and falls (and spins)
freely: kinetic + potential energy must stay constant. For each engine and time step this
prints E(0), the max relative drift max_t |E(t) - E(0)| / |E(0)|, the final relative drift, and
the drift per second (least-squares slope of (E(t) - E(0)) / |E(0)|, 1/s). The energy is
sampled every 1 ms.

Engines: the reference (RK4, Baumgarte 500 1/s and without stabilisation) and MuJoCo (RK4 and,
for comparison, its implicitfast and Euler integrators, which are not energy-conserving).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from biped_mj.physics.mujoco_engine import MujocoEngine
from biped_mj.physics.params import BodyParams, Options, initial_q
from biped_mj.physics.reference import ReferenceEngine

FREE = BodyParams(b1=0.0, b2=0.0, bk=0.0, kk=0.0, kg=0.0, bg=0.0)
QD0 = np.array([0.3, 0.5, 2.0, -1.5, 1.0, -2.0])

VARIANTS = {
    "reference RK4, Baumgarte 500": lambda dt: ReferenceEngine(1, body=FREE, dt=dt),
    "reference RK4, no stabilisation": lambda dt: ReferenceEngine(
        1, body=FREE, dt=dt, options=Options(stabilization=0.0)
    ),
    "mujoco RK4": lambda dt: MujocoEngine(1, body=FREE, dt=dt, nthread=1),
    "mujoco implicitfast": lambda dt: MujocoEngine(
        1, body=FREE, dt=dt, nthread=1, integrator="implicitfast"
    ),
    "mujoco Euler": lambda dt: MujocoEngine(1, body=FREE, dt=dt, nthread=1, integrator="Euler"),
}


def measure(make, dt: float, seconds: float) -> dict[str, float]:
    e = make(dt)
    e.reset(initial_q(), QD0)
    nsteps = int(round(seconds / dt))
    every = max(1, int(round(1e-3 / dt)))
    t, energy = [0.0], [float(e.energy()[0])]
    t0 = time.time()
    for step in range(1, nsteps + 1):
        e.step(np.zeros((1, 6)))
        if step % every == 0 or step == nsteps:
            t.append(step * dt)
            energy.append(float(e.energy()[0]))
    t_arr, en = np.array(t), np.array(energy)
    rel = (en - en[0]) / abs(en[0])
    slope = float(np.polyfit(t_arr, rel, 1)[0]) if np.all(np.isfinite(rel)) else float("nan")
    return {"E0": en[0], "max": float(np.max(np.abs(rel))), "final": float(rel[-1]),
            "per_s": slope, "wall": time.time() - t0}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=1.0, help="free-fall duration (s)")
    ap.add_argument("--dt", type=float, nargs="+", default=[1e-4, 5e-4, 1e-3],
                    help="time steps to try (s)")  # fmt: skip
    ap.add_argument("--engines", nargs="+", default=list(VARIANTS), choices=list(VARIANTS),
                    metavar="NAME", help=f"subset of: {', '.join(VARIANTS)}")  # fmt: skip
    args = ap.parse_args(argv)
    if not args.seconds > 0 or not all(d > 0 for d in args.dt):
        ap.error("--seconds and --dt must be > 0")
    print(f"conservative free fall, {args.seconds:g} s, qd0 = {QD0.tolist()}, energy every 1 ms")
    print(f"{'engine':34s} {'dt (s)':>8s} {'E(0) (J)':>10s} {'max |dE|/E0':>12s} "
          f"{'final dE/E0':>12s} {'drift (1/s)':>12s} {'wall (s)':>8s}")  # fmt: skip
    for name in args.engines:
        for dt in args.dt:
            r = measure(VARIANTS[name], dt, args.seconds)
            print(f"{name:34s} {dt:8.0e} {r['E0']:10.4f} {r['max']:12.3e} {r['final']:+12.3e} "
                  f"{r['per_s']:+12.3e} {r['wall']:8.1f}", flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
