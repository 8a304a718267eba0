"""How long logging a rollout to Rerun takes, against simulating it, measured in the same run.

    python benchmarks/rerun_speed.py [--seconds 10] [--every 10]

Simulates one CPG rollout (the exact mode, recorded every ``--every`` physics steps: 1 ms at
the default, T = 10001 frames for 10 s), then logs it to an in-memory Rerun recording twice:
the 2D drawing and the plots alone, and with the 3D MuJoCo model (one ``mj_kinematics`` per
frame). Prints each time and its ratio to the simulation's wall time (the baseline: logging a
walk should cost a small fraction of making it).
"""

from __future__ import annotations

import argparse
import time

import rerun as rr

from biped_mj.experiments.rollout import RolloutSpec, run
from biped_mj.viz import rerun_log as rl


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--every", type=int, default=10)
    args = ap.parse_args()
    t0 = time.perf_counter()
    traj, _ = run(RolloutSpec(seconds=args.seconds, every=args.every))
    sim = time.perf_counter() - t0
    traj = rl.validate_traj(traj)
    frames = len(traj["t"])
    print(f"rollout: {args.seconds:g} s simulated, {frames} frames, {sim:.2f} s wall")
    for model3d in (False, True):
        rec = rr.RecordingStream(rl.APP_ID, recording_id=f"speed-{model3d}")
        rec.memory_recording()
        t0 = time.perf_counter()
        rl.log_rollout(traj, recording=rec, model3d=model3d)
        rec.flush()
        wall = time.perf_counter() - t0
        what = "2D + plots + 3D model" if model3d else "2D + plots"
        print(f"log {what:22s}: {wall:6.2f} s = {wall / sim:.3f} x the simulation")


if __name__ == "__main__":
    main()
