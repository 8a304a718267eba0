"""Agreement of the MuJoCo engine with the NumPy reference, beside each one's own dt error.

    python benchmarks/agreement.py [--seconds 3] [--open-loop-seconds 1]

Scenarios (model page defaults, Taga's CPG):
  (a) open loop, constant torques Tr = (10, -10, 5, -5, 0, 0) N m, 1 s;
  (b) CPG-driven, u0 = 4 level, u0 = 4.5 at -2.8 deg, u0 = 6 at +4.2 deg.
Each engine also runs at dt/2, so the disagreement can be read against the discretisation
error. Prints, per scenario and horizon, the max |difference| of the hip position (mm) and of the
four limb angles (mrad), and when the hip first differs by 1 mm.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from biped_mj.experiments.agreement import trajectory
from biped_mj.physics.config import RunConfig
from biped_mj.physics.params import DT

CPG_CASES = [RunConfig(u0=4.0, ramp_deg=0.0), RunConfig(u0=4.5, ramp_deg=-2.8),
             RunConfig(u0=6.0, ramp_deg=4.2)]  # fmt: skip


def compare(a: np.ndarray, b: np.ndarray, horizon: float) -> str:
    k = int(round(horizon / 1e-3)) + 1
    d = np.abs(a[:k] - b[:k])
    hip = np.nanmax(d[:, :, :2], axis=2)
    ang = np.nanmax(d[:, :, 2:], axis=2)
    first = []
    for s in range(hip.shape[1]):
        idx = np.flatnonzero(hip[:, s] > 1e-3)
        first.append(f"{idx[0] * 1e-3:.2f}s" if len(idx) else "-")
    return (f"hip {np.nanmax(hip) * 1e3:7.3f} mm  angles {np.nanmax(ang) * 1e3:7.3f} mrad  "
            f"first 1 mm: {', '.join(first)}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--open-loop-seconds", type=float, default=1.0)
    args = ap.parse_args()
    for name, configs, seconds, cpg in (
        ("(a) open loop, constant torques", [RunConfig()], args.open_loop_seconds, False),
        ("(b) CPG-driven, 3 configurations", CPG_CASES, args.seconds, True),
    ):
        t0 = time.time()
        runs = {(e, f): trajectory(e, configs, seconds, DT / f, cpg=cpg)
                for e in ("reference", "mujoco") for f in (1, 2)}  # fmt: skip
        print(f"\n{name}  ({time.time() - t0:.0f} s of compute)")
        horizons = sorted({h for h in (0.5, 1.0, 2.0, seconds) if h <= seconds})
        pairs = (("mujoco vs reference (dt)  ", ("mujoco", 1), ("reference", 1)),
                 ("reference dt vs dt/2      ", ("reference", 1), ("reference", 2)),
                 ("mujoco dt vs dt/2         ", ("mujoco", 1), ("mujoco", 2)),
                 ("mujoco vs reference (dt/2)", ("mujoco", 2), ("reference", 2)))  # fmt: skip
        for h in horizons:
            print(f"  horizon {h:.1f} s")
            for label, a, b in pairs:
                print(f"    {label}    {compare(runs[a], runs[b], h)}")


if __name__ == "__main__":
    main()
