"""The success test's per-check criteria, compiled (numba): :func:`judge`, their home.

:mod:`biped_mj.experiments.success` (the criteria's thresholds, the monitor, the verdicts;
its docstring states the rules) calls it for every check, and
:mod:`biped_mj.physics.fused_step` inside the step loop (a sweep's checks). The failure
reasons and their integer codes, and the per-simulation arrays the judge updates
(:func:`monitor_arrays`), are defined here with it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Failure reasons; ``'ok'`` is success. Index = the integer code used internally.
REASONS = ("ok", "slow", "low_hip", "jump", "foot_above_hip", "nonfinite", "unstable", "diverged")
#: Checks applied at every update, in the order in which they are tested (first failing wins).
CHECK_ORDER = ("nonfinite", "unstable", "low_hip", "foot_above_hip", "jump")

_OK = REASONS.index("ok")
_LOW = REASONS.index("low_hip")
_JUMP = REASONS.index("jump")
_ABOVE = REASONS.index("foot_above_hip")
_NONFINITE = REASONS.index("nonfinite")
_UNSTABLE = REASONS.index("unstable")


def monitor_arrays(x1_start: np.ndarray, t_start: float) -> tuple:
    """The per-simulation arrays :func:`judge` updates, for n = len(x1_start) simulations
    that start at hip x ``x1_start`` (m) at ``t_start`` (s): (alive, code, t_fail,
    min_height, max_jump, last trustworthy hip x, its time)."""
    n = x1_start.shape[0]
    return (np.ones(n, dtype=bool), np.zeros(n, dtype=np.int8), np.full(n, np.nan),
            np.full(n, np.inf), np.zeros(n), x1_start.copy(),
            np.full(n, float(t_start)))  # fmt: skip


@njit(cache=True, inline="always")
def judge(t, hx, hy, rx, ry, lx, ly, hg, gr, gl, c_r, c_l, vmax, crit, b, alive, code, t_fail,
          min_h, max_j, x_last, t_x):  # fmt: skip
    """One check of sim ``b`` (alive) at time t (s), the home of the per-check criteria.

    Inputs: hip (hx, hy), feet (rx, ry), (lx, ly) (m), the terrain heights under the hip and
    the feet hg, gr, gl (m), contact flags c_r, c_l, vmax the max |velocity| (m/s, rad/s; 0
    when unknown); ``crit`` = ``SuccessCriteria.kernel_params()``
    (:mod:`biped_mj.experiments.success`). Updates the monitor's per-sim arrays
    (:func:`monitor_arrays`) in place (metrics, and alive / code / t_fail on a failure) and
    returns the code of the first failing check of :data:`CHECK_ORDER` (0 = passed).
    """
    min_hip, max_jump, max_abs = crit
    # every value finite (hence no NaN below); the heights as one sum, as the vector form had
    finite = (math.isfinite(hx) and math.isfinite(hy) and math.isfinite(rx)
              and math.isfinite(ry) and math.isfinite(lx) and math.isfinite(ly)
              and math.isfinite(vmax) and math.isfinite(hg + gr + gl))  # fmt: skip
    if not finite:
        c = _NONFINITE
    else:
        big = max(abs(hx), abs(hy), abs(rx), abs(ry), abs(lx), abs(ly), abs(vmax))
        if big > max_abs:
            c = _UNSTABLE
        else:
            height = hy - hg
            clearance = min(ry - gr, ly - gl)
            flight = not (c_r or c_l)
            # the metrics of a trustworthy row, also of one that fails below
            if height < min_h[b]:
                min_h[b] = height
            if flight and clearance > max_j[b]:
                max_j[b] = clearance
            x_last[b], t_x[b] = hx, t
            if height < min_hip:
                c = _LOW
            elif ry > hy or ly > hy:
                c = _ABOVE
            elif flight and clearance > max_jump:
                c = _JUMP
            else:
                c = _OK
    if c != _OK:
        alive[b] = False
        code[b] = c
        t_fail[b] = t
    return c
