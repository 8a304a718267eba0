"""Joint-constraint drift of the NumPy reference with and without Baumgarte stabilisation.

    python benchmarks/constraint_drift.py [--seconds 10] [--u0 6] [--alpha 500] [--plot drift.png]

The reference integrates the 14 maximal coordinates with RK4 and enforces the 8 joint
constraints only through their second derivative, so without stabilisation the joints drift
apart. This runs Taga's CPG (model page defaults, level ground) twice in lockstep, with
``Options(stabilization=alpha)`` and with ``stabilization=0``, and prints:

* the max over time of the constraint error max_i |c_i| (m) of both runs, and its final value;
* the hip height x2 at the end of both runs (and their difference);
* when the unstabilised error first exceeds 1e-6 m and 1e-3 m;
* when the hip first drops below 0.6 m (the paper's failure criterion): only the feet touch the
  ground, so a robot that falls sinks through the floor, and the errors after that instant are
  those of a tumbling body, not of a walk. With Taga's multipliers u0 = 6 on the level falls at
  about 2.9 s; u0 = 4.5 walks for 10 s.

``--plot`` writes |c| against time (log scale) for both runs (matplotlib, Agg backend).
About 2 ms of wall time per simulated 0.1 ms step for the two runs together: 10 s takes minutes,
so progress is printed every ``--progress`` simulated seconds.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from biped_mj.control.cpg import CPG, CPGParams
from biped_mj.physics.params import DT, Options
from biped_mj.physics.reference import ReferenceEngine

THRESHOLDS = (1e-6, 1e-3)  # m
LOW_HIP = 0.6  # m, the paper's minimum hip height


def run(seconds: float, u0: float, alpha: float, progress: float, sample: int = 10):
    """Step both engines; return t (S,), |c| (2, S) and hip height (2, S) every ``sample`` steps."""
    alphas = (alpha, 0.0)
    engines = [ReferenceEngine(1, options=Options(stabilization=a)) for a in alphas]
    cpgs = [CPG(CPGParams(u0=u0), n=1, options=e.options) for e in engines]
    nsteps = int(round(seconds / DT))
    ts, errs, hips = [0.0], [[0.0, 0.0]], [[e.x[0, 1] for e in engines]]
    next_report = progress
    t0 = time.time()
    for step in range(1, nsteps + 1):
        for e, c in zip(engines, cpgs, strict=True):
            e.step(cpg=c)
        if step % sample == 0 or step == nsteps:
            ts.append(step * DT)
            errs.append([float(np.abs(e.constraint_error()).max()) for e in engines])
            hips.append([float(e.x[0, 1]) for e in engines])
        if step * DT >= next_report - 1e-12 or step == nsteps:
            wall = time.time() - t0
            eta = wall / step * (nsteps - step)
            print(f"  t = {step * DT:6.2f} s   |c| stabilised {errs[-1][0]:.2e} m, unstabilised "
                  f"{errs[-1][1]:.2e} m   hip {hips[-1][0]:.4f} / {hips[-1][1]:.4f} m   "
                  f"({wall:.0f} s, {eta:.0f} s to go)", file=sys.stderr, flush=True)  # fmt: skip
            next_report += progress
    return np.array(ts), np.array(errs).T, np.array(hips).T


def first_exceeding(t: np.ndarray, err: np.ndarray, level: float) -> float:
    idx = np.flatnonzero(~(err <= level))  # NaN counts as exceeding
    return float(t[idx[0]]) if len(idx) else math.nan


def plot(path: str, t: np.ndarray, err: np.ndarray, alpha: float, u0: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    floor = 1e-18  # |c| is exactly 0 at t = 0
    ax.semilogy(t, np.maximum(err[0], floor), label=f"Baumgarte alpha = beta = {alpha:g} 1/s")
    ax.semilogy(t, np.maximum(err[1], floor), label="no stabilisation")
    for level in THRESHOLDS:
        ax.axhline(level, color="0.6", lw=0.8, ls="--")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("max_i |c_i| (m)")
    ax.set_title(f"Reference engine, joint-constraint error (CPG u0 = {u0:g}, level, dt = {DT:g})")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated time (s)")
    ap.add_argument("--u0", type=float, default=6.0, help="CPG speed excitation")
    ap.add_argument("--alpha", type=float, default=500.0, help="Baumgarte gain (1/s)")
    ap.add_argument("--progress", type=float, default=0.5, help="report every N simulated s")
    ap.add_argument("--plot", default=None, metavar="PNG", help="write |c| vs t to this file")
    args = ap.parse_args(argv)
    if not (math.isfinite(args.seconds) and args.seconds > 0):
        ap.error("--seconds must be > 0")
    if not (math.isfinite(args.alpha) and args.alpha > 0):
        ap.error("--alpha must be > 0")
    print(f"reference engine, Taga's CPG u0 = {args.u0:g}, level, dt = {DT:g} s, "
          f"{args.seconds:g} s; stabilisation {args.alpha:g} 1/s vs 0", flush=True)  # fmt: skip
    t0 = time.time()
    t, err, hip = run(args.seconds, args.u0, args.alpha, args.progress)
    print(f"\n({time.time() - t0:.0f} s of compute)")
    for k, name in enumerate((f"stabilised (alpha = {args.alpha:g})", "unstabilised")):
        at = t[np.nanargmax(err[k])]
        print(f"{name:28s} max |c| {np.nanmax(err[k]):.3e} m (at t = {at:.3f} s), "
              f"final |c| {err[k, -1]:.3e} m, final hip height {hip[k, -1]:.6f} m")  # fmt: skip
    print(f"hip height difference at the end (unstabilised - stabilised): "
          f"{(hip[1, -1] - hip[0, -1]) * 1e3:+.4f} mm; max over the run "
          f"{np.nanmax(np.abs(hip[1] - hip[0])) * 1e3:.4f} mm")  # fmt: skip
    for level in THRESHOLDS:
        when = first_exceeding(t, err[1], level)
        text = f"t = {when:.3f} s" if math.isfinite(when) else f"never within {args.seconds:g} s"
        print(f"unstabilised |c| first exceeds {level:.0e} m: {text}")
        when = first_exceeding(t, err[0], level)
        text = f"t = {when:.3f} s" if math.isfinite(when) else f"never within {args.seconds:g} s"
        print(f"  stabilised |c| first exceeds {level:.0e} m: {text}")
    for k, name in enumerate(("stabilised", "unstabilised")):
        fell = np.flatnonzero(~(hip[k] >= LOW_HIP))
        text = f"t = {t[fell[0]]:.3f} s" if len(fell) else f"never within {args.seconds:g} s"
        print(f"{name:>12s} run: hip first below {LOW_HIP} m (the robot fell): {text}")
    if args.plot:
        plot(args.plot, t, err, args.alpha, args.u0)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
