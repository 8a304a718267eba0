"""Walking metrics of a recorded trajectory (``biped-mj demo`` prints them).

Runs Taga's CPG on the level (u0 = 4.5) for 10 s in MuJoCo, prints the walking metrics (the
success test's verdict and metrics, distance, steps and cadence), and writes ``walk.mp4``
(side view tracking the hip) and ``walk.rrd`` (Rerun recording) into ``--out``.
"""

from __future__ import annotations

import numpy as np


def walking_metrics(traj: dict) -> dict[str, float]:
    """Distance, touchdowns and cadence from a recorded trajectory."""
    t, q, contact = traj["t"], traj["q"], traj["contact"] > 0.5
    touchdowns = [int(np.sum(~contact[:-1, f] & contact[1:, f])) for f in (0, 1)]
    duration = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    steps = sum(touchdowns)
    return {
        "distance_m": float(q[-1, 0] - q[0, 0]),
        "touchdowns_right": touchdowns[0],
        "touchdowns_left": touchdowns[1],
        "cadence_steps_per_s": steps / duration if duration else float("nan"),
        "mean_step_length_m": float(q[-1, 0] - q[0, 0]) / steps if steps else float("nan"),
    }
