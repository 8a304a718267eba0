"""Walking-success criteria of the paper (sec. 3.1), one judge for the CPG and every controller.

A 10 s run is a *success* when all of these hold:

* **mean speed**: ``(x1(t_end) - x1(0)) / t_end >= min_mean_speed`` (0.6 m/s), with x1 the
  hip's forward coordinate (m) and t_end the run's duration (s);
* **hip height**: at every check, hip y minus the terrain height under the hip,
  ``x2 - yg(x1)``, is ``>= min_hip_height`` (0.6 m);
* **no jump**: the jump height (defined below) is never ``> max_jump`` (0.2 m);
* **feet below the hip**: neither foot's y is ever ``>`` the hip's y;
* **no NaN / instability**: every input is finite, and no |coordinate| (m) and no
  |velocity| (m/s or rad/s) exceeds ``max_abs_state`` (1e3).

Frames and units: SI (m, s). Positions are in the robot (slope) frame of
:mod:`biped_mj.physics.params`: x forward along the walking surface, y along its normal, so the
terrain height ``yg(x)`` (:mod:`biped_mj.physics.terrain`) and every height here are along the slope
normal. The caller passes the terrain height under the hip and under each foot, already
evaluated (``terrain.height(table, x)``), so this module needs no terrain.

**Jump.** A *flight phase* is any time at which neither foot is in contact with the ground.
At a time in flight the *jump height* is the clearance of the LOWER foot above the terrain
under it, ``min over feet of (foot_y - yg(foot_x))`` (m); at a time with a foot in contact
the jump height is not defined (a stance foot is on the ground). The run fails with
``'jump'`` at the first time in flight whose jump height exceeds ``max_jump``.
Why this definition: the paper's text only says "maximum jumping height". Definitions based
on the hip (hip rise above its standing height, or above its value at take-off) confuse a tall
stride or an upright posture with a jump, and also flag a sim that merely straightens its
knees; a foot swinging high while the other foot stands is a stride, not a jump. The body is
off the ground by exactly the clearance of its lowest foot, so that is the height jumped.
``max_jump`` in the result is the largest jump height seen (0 if the robot was never in
flight, or never higher than the terrain while in flight).

**Check order.** Within one check (one time row) the criteria are tested in this order and the
FIRST that fails is the reason: ``nonfinite``, ``unstable``, ``low_hip``, ``foot_above_hip``,
``jump``. ``slow`` is decided only at the end of the run (:meth:`SuccessMonitor.result`), for
sims that failed nothing else; its ``t_fail`` is ``t_end``. ``diverged`` is never found by the
checks: it is reserved for failures the engine reports (a MuJoCo warning, a solver error),
recorded through :meth:`SuccessMonitor.fail`.

**Metrics.** A sim that failed is never updated again: its metrics freeze at the failure. The
row that fails for ``low_hip``, ``foot_above_hip`` or ``jump`` still enters the metrics (so
``min_height`` shows the offending height); a row that fails for ``nonfinite`` or
``unstable`` does not (its state is garbage), so NaN never enters ``min_height``,
``max_jump`` or ``mean_speed``. For a sim that failed early, ``mean_speed`` is its mean speed
up to its last trustworthy sample, ``(x1(t) - x1(0)) / t`` (0 if there is none after t = 0).

Online use (a runner can stop failed sims early)::

    mon = SuccessMonitor(n, criteria, x1_start=hip0[:, 0])
    for each check time t:
        newly_failed = mon.update(t, hip, feet, hip_ground, feet_ground, contact)
        ...  # on an engine error: mon.fail(ids, "diverged", t)
    res = mon.result(t_end)   # make the last update at t = t_end

Offline use: :func:`evaluate` on recorded trajectories gives the same verdicts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numba import njit

# the reasons and the check order are defined with the compiled judge (their codes are its)
from biped_mj.physics.kernels.success import CHECK_ORDER as CHECK_ORDER
from biped_mj.physics.kernels.success import REASONS, judge, monitor_arrays

_OK = REASONS.index("ok")
_SLOW = REASONS.index("slow")
_REASON_ARRAY = np.array(REASONS)


@dataclass(frozen=True)
class SuccessCriteria:
    """Thresholds of the success test (paper sec. 3.1). All must be finite and > 0."""

    min_mean_speed: float = 0.6  #: m/s, (x1(t_end) - x1(0)) / t_end must be >= this
    min_hip_height: float = 0.6  #: m, hip y - yg(hip x) must be >= this at every check
    max_jump: float = 0.2  #: m, lower-foot clearance in flight must be <= this
    max_abs_state: float = 1e3  #: any |coordinate| (m) or |velocity| above this = 'unstable'

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            try:
                ok = (
                    not isinstance(value, bool)
                    and math.isfinite(float(value))
                    and float(value) > 0.0
                )
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise ValueError(
                    f"SuccessCriteria.{f.name} must be a positive finite number, got {value!r}"
                )
            object.__setattr__(self, f.name, float(value))

    def kernel_params(self) -> tuple[float, float, float]:
        """(min_hip_height, max_jump, max_abs_state) for the compiled check, :func:`judge`."""
        return (self.min_hip_height, self.max_jump, self.max_abs_state)


#: The paper's criteria (the default everywhere).
DEFAULT_CRITERIA = SuccessCriteria()


@dataclass
class SuccessResult:
    """Verdicts for a batch of n simulations (one entry per sim).

    Attributes:
        success: (n,) bool.
        reason: (n,) str, ``'ok'`` for success, else the first criterion that failed
            (one of :data:`REASONS`).
        mean_speed: (n,) m/s, ``(x1(t_end) - x1(0)) / t_end``; for early failures up to the
            last trustworthy sample before the failure.
        min_height: (n,) m, smallest hip height above the terrain under the hip seen
            (NaN if no trustworthy sample was seen).
        max_jump: (n,) m, largest jump height seen (lower-foot clearance in flight; 0 if none).
        t_fail: (n,) s, time of the failure; NaN for success; ``t_end`` for ``'slow'``.
    """

    success: np.ndarray
    reason: np.ndarray
    mean_speed: np.ndarray
    min_height: np.ndarray
    max_jump: np.ndarray
    t_fail: np.ndarray

    def __len__(self) -> int:
        return int(self.success.shape[0])

    @property
    def rate(self) -> float:
        """Fraction of successful sims (NaN for an empty batch)."""
        return float(np.mean(self.success)) if len(self) else math.nan

    def counts(self) -> dict[str, int]:
        """Number of sims per reason, every reason of :data:`REASONS` present (maybe 0)."""
        return {r: int(np.count_nonzero(self.reason == r)) for r in REASONS}

    def to_records(self) -> list[dict[str, Any]]:
        """One dict per sim (plain Python types), for CSV writing.

        Keys: ``sim`` (index), ``success``, ``reason``, ``mean_speed`` (m/s),
        ``min_height`` (m), ``max_jump`` (m), ``t_fail`` (s, NaN for success).
        """
        return [
            {
                "sim": i,
                "success": bool(self.success[i]),
                "reason": str(self.reason[i]),
                "mean_speed": float(self.mean_speed[i]),
                "min_height": float(self.min_height[i]),
                "max_jump": float(self.max_jump[i]),
                "t_fail": float(self.t_fail[i]),
            }
            for i in range(len(self))
        ]


@njit(cache=True)
def _update_rows(t, hip, feet, hip_ground, feet_ground, contact, vmax, sel, crit, alive, code,
                 t_fail, min_h, max_j, x_last, t_x, newly):  # fmt: skip
    """:meth:`SuccessMonitor.update` for rows r of sims sel[r] (alive), each at t[r]."""
    for r in range(sel.shape[0]):
        b = sel[r]
        c = judge(t[r], hip[r, 0], hip[r, 1], feet[r, 0, 0], feet[r, 0, 1], feet[r, 1, 0],
                  feet[r, 1, 1], hip_ground[r], feet_ground[r, 0], feet_ground[r, 1],
                  contact[r, 0], contact[r, 1], vmax[r], crit, b, alive, code, t_fail, min_h,
                  max_j, x_last, t_x)  # fmt: skip
        if c != _OK:
            newly[b] = True


@njit(cache=True)
def _update_series(t, hip, feet, hip_ground, feet_ground, contact, vmax, crit, alive, code,
                   t_fail, min_h, max_j, x_last, t_x):  # fmt: skip
    """The rows of (R, n, ...) arrays in time order, each for every sim still alive."""
    for r in range(t.shape[0]):
        for b in range(alive.shape[0]):
            if alive[b]:
                judge(t[r], hip[r, b, 0], hip[r, b, 1], feet[r, b, 0, 0], feet[r, b, 0, 1],
                      feet[r, b, 1, 0], feet[r, b, 1, 1], hip_ground[r, b],
                      feet_ground[r, b, 0], feet_ground[r, b, 1], contact[r, b, 0],
                      contact[r, b, 1], vmax[r, b], crit, b, alive, code, t_fail, min_h, max_j,
                      x_last, t_x)  # fmt: skip


def _as_float(a: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
    return a


def _as_bool(a: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    a = np.asarray(a, dtype=bool)
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
    return a


def _read_only(a: np.ndarray) -> np.ndarray:
    """A read-only view of ``a`` (it changes as ``a`` does)."""
    v = a.view()
    v.flags.writeable = False
    return v


class SuccessMonitor:
    """Online judge of n simulations, updated from the simulation's step loop.

    Lets a runner stop failed sims early: :attr:`alive` is False once a sim failed, and
    :meth:`update` returns the sims that failed in that update. A sim that failed is never
    updated again (its metrics freeze at the failure; see the module docstring).

    Args:
        n: number of simulations.
        criteria: thresholds.
        x1_start: hip x (m) at ``t_start``, scalar or (n,): the origin of the mean speed.
        t_start: time (s) of the start of the run (the paper's runs start at 0).
    """

    def __init__(
        self,
        n: int,
        criteria: SuccessCriteria = DEFAULT_CRITERIA,
        x1_start: float | np.ndarray = 0.0,
        t_start: float = 0.0,
    ) -> None:
        if int(n) != n or n < 0:
            raise ValueError(f"n must be a non-negative integer, got {n!r}")
        n = int(n)
        if not isinstance(criteria, SuccessCriteria):
            raise TypeError(f"criteria must be a SuccessCriteria, got {type(criteria).__name__}")
        x0 = np.broadcast_to(np.asarray(x1_start, dtype=float), (n,)).copy()
        if not np.isfinite(x0).all():
            raise ValueError("x1_start must be finite")
        if not math.isfinite(t_start):
            raise ValueError(f"t_start must be finite, got {t_start!r}")
        self.n = n
        self.criteria = criteria
        self.t_start = float(t_start)
        self.x1_start = x0
        # per sim: alive, failure code and time, min height, max jump, the last trustworthy
        # hip x (m) and its time (s)
        (self._alive, self._code, self._t_fail, self._min_h, self._max_j, self._x_last,
         self._t_x) = monitor_arrays(x0, self.t_start)  # fmt: skip

    @property
    def alive(self) -> np.ndarray:
        """(n,) bool, False once a sim failed (a read-only view; it changes with updates)."""
        return _read_only(self._alive)

    @property
    def min_height(self) -> np.ndarray:
        """(n,) the lowest hip height above the terrain so far (m), a read-only view."""
        return _read_only(self._min_h)

    @property
    def max_jump(self) -> np.ndarray:
        """(n,) the highest jump so far (m), a read-only view."""
        return _read_only(self._max_j)

    @property
    def n_alive(self) -> int:
        return int(np.count_nonzero(self._alive))

    def update(
        self,
        t: float,
        hip: np.ndarray,
        feet: np.ndarray,
        hip_ground: np.ndarray,
        feet_ground: np.ndarray,
        contact: np.ndarray,
        velocity_max: np.ndarray | None = None,
        ids: np.ndarray | None = None,
    ) -> np.ndarray:
        """Check the state of k sims at time t (s).

        Args:
            t: simulation time (s): one for all rows, or (k,) each row's own (a sweep that
                refills its batch runs simulations started at different times).
            hip: (k, 2) hip [x, y] (m), slope frame.
            feet: (k, 2, 2) feet [right, left] x [x, y] (m).
            hip_ground: (k,) terrain height under the hip, yg(hip x) (m).
            feet_ground: (k, 2) terrain height under each foot (m).
            contact: (k, 2) bool, foot [right, left] in contact with the ground.
            velocity_max: (k,) optional max |velocity| of the state (m/s, rad/s).
            ids: (k,) distinct indices of the n sims these rows are; None = all n (k = n).
                Rows of sims that already failed are ignored.

        Returns:
            (n,) bool mask of the sims that failed in THIS update.
        """
        hip = np.asarray(hip, dtype=float)
        k = hip.shape[0] if hip.ndim else -1
        if ids is None:
            if k != self.n:
                raise ValueError(
                    f"hip must have shape ({self.n}, 2) when ids is None, got {hip.shape}"
                )
            sel: slice | np.ndarray = slice(None)
        else:
            sel = np.asarray(ids, dtype=np.intp).reshape(-1)
            if sel.shape[0] != k:
                raise ValueError(f"ids has {sel.shape[0]} entries but hip has {k} rows")
        hip = _as_float(hip, (k, 2), "hip")
        feet = _as_float(feet, (k, 2, 2), "feet")
        hip_ground = _as_float(hip_ground, (k,), "hip_ground")
        feet_ground = _as_float(feet_ground, (k, 2), "feet_ground")
        contact = _as_bool(contact, (k, 2), "contact")
        if velocity_max is not None:
            velocity_max = _as_float(velocity_max, (k,), "velocity_max")
        t_arr = np.asarray(t, dtype=float)
        if t_arr.ndim not in (0, 1) or (t_arr.ndim == 1 and t_arr.shape[0] != k):
            raise ValueError(f"t must be a scalar or have shape ({k},), got {t_arr.shape}")
        if not np.all(np.isfinite(t_arr)):
            raise ValueError(f"t must be finite, got {t!r}")

        newly = np.zeros(self.n, dtype=bool)
        live = self._alive[sel]
        if not live.all():  # drop the rows of sims that already failed
            if isinstance(sel, slice):
                sel = np.arange(self.n)
            sel = sel[live]
            hip, feet, hip_ground = hip[live], feet[live], hip_ground[live]
            if t_arr.ndim:
                t_arr = t_arr[live]
            feet_ground, contact = feet_ground[live], contact[live]
            if velocity_max is not None:
                velocity_max = velocity_max[live]
            if sel.size == 0:
                return newly

        if isinstance(sel, slice):
            sel = np.arange(self.n)
        k = sel.shape[0]
        vmax = np.zeros(k) if velocity_max is None else np.abs(velocity_max)
        _update_rows(np.broadcast_to(t_arr, (k,)), hip, feet, hip_ground, feet_ground, contact,
                     vmax, sel, *self.kernel_state(), newly)  # fmt: skip
        return newly

    def kernel_state(self) -> tuple:
        """What the compiled checks update in place: (criteria, alive, code, t_fail,
        min_height, max_jump, last trustworthy hip x, its time), per sim (see :func:`judge`)."""
        return (self.criteria.kernel_params(), self._alive, self._code, self._t_fail,
                self._min_h, self._max_j, self._x_last, self._t_x)  # fmt: skip

    def _update_block(
        self,
        t: np.ndarray,
        hip: np.ndarray,
        feet: np.ndarray,
        hip_ground: np.ndarray,
        feet_ground: np.ndarray,
        contact: np.ndarray,
        velocity_max: np.ndarray | None,
    ) -> None:
        """As ``update`` called for each row in turn, for all n sims: t (R,), arrays (R, n, ...)."""
        vmax = np.zeros(t.shape + (self.n,)) if velocity_max is None else np.abs(velocity_max)
        _update_series(t, hip, feet, hip_ground, feet_ground, contact, vmax,
                       *self.kernel_state())  # fmt: skip

    def fail(self, ids: Any, reason: str, t: float) -> None:
        """Record an external failure (engine divergence, solver error) of some sims at t (s).

        Args:
            ids: an index, a sequence of indices, or an (n,) bool mask of the failed sims.
                Sims that already failed keep their first reason.
            reason: one of :data:`REASONS` other than ``'ok'``; normally ``'diverged'``.
            t: time of the failure (s), one for all or one per index.
        """
        if reason not in REASONS or reason == "ok":
            raise ValueError(f"reason must be one of {REASONS[1:]}, got {reason!r}")
        t = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(t)):
            raise ValueError(f"t must be finite, got {t!r}")
        a = np.asarray(ids)
        if a.dtype == bool:
            if a.shape != (self.n,):
                raise ValueError(f"a bool ids mask must have shape ({self.n},), got {a.shape}")
            idx = np.flatnonzero(a)
        else:
            idx = a.astype(np.intp).reshape(-1)
        live = self._alive[idx]
        if t.ndim:
            t = np.broadcast_to(t, idx.shape)[live]
        idx = idx[live]
        self._alive[idx] = False
        self._code[idx] = REASONS.index(reason)
        self._t_fail[idx] = t

    def restart(self, ids: Any, x1_start: float | np.ndarray = 0.0) -> None:
        """Start the runs of sims ``ids`` again (a slot that takes a new episode), from hip x
        ``x1_start`` (m, scalar or one per id) at ``t_start``: their verdict state becomes a
        fresh monitor's (alive, no failure, no metrics)."""
        idx = np.asarray(ids, dtype=np.intp).reshape(-1)
        x0 = np.broadcast_to(np.asarray(x1_start, dtype=float), idx.shape)
        if not np.isfinite(x0).all():
            raise ValueError("x1_start must be finite")
        fresh = monitor_arrays(x0, self.t_start)
        for own, new in zip(self.kernel_state()[1:], fresh, strict=True):
            own[idx] = new

    def failures(self) -> tuple[np.ndarray, np.ndarray]:
        """(reason (n,) str, t_fail (n,) s) of the failures so far: ``'ok'`` and NaN for a sim
        that has not failed (``slow`` is decided only by :meth:`result`)."""
        return _REASON_ARRAY[self._code], self._t_fail.copy()

    def result(self, t_end: float) -> SuccessResult:
        """The verdicts at the end of the run, ``t_end`` (s); applies the mean-speed criterion.

        For sims still alive, x1(t_end) is the hip x of the last update, so make the last
        update at ``t_end``. Does not change the monitor (it can be called again).
        """
        if not (math.isfinite(t_end) and t_end > self.t_start):
            raise ValueError(f"t_end must be finite and > t_start = {self.t_start}, got {t_end!r}")
        disp = self._x_last - self.x1_start
        elapsed = self._t_x - self.t_start
        speed_fail = np.divide(disp, elapsed, out=np.zeros(self.n), where=elapsed > 0)
        speed = np.where(self._alive, disp / (t_end - self.t_start), speed_fail)
        slow = self._alive & (speed < self.criteria.min_mean_speed)
        code = np.where(slow, _SLOW, self._code)
        t_fail = np.where(slow, float(t_end), self._t_fail)
        return SuccessResult(
            success=code == _OK,
            reason=_REASON_ARRAY[code],
            mean_speed=speed,
            min_height=np.where(np.isinf(self._min_h), np.nan, self._min_h),
            max_jump=self._max_j.copy(),
            t_fail=t_fail,
        )


def evaluate(
    t: np.ndarray,
    hip: np.ndarray,
    feet: np.ndarray,
    hip_ground: np.ndarray,
    feet_ground: np.ndarray,
    contact: np.ndarray,
    criteria: SuccessCriteria = DEFAULT_CRITERIA,
    velocity_max: np.ndarray | None = None,
    t_end: float | None = None,
    block_rows: int | None = None,
) -> SuccessResult:
    """Offline judgement of recorded trajectories of B sims at T times.

    Gives the same verdicts and metrics as a :class:`SuccessMonitor` with
    ``x1_start = hip[0, :, 0]`` and ``t_start = t[0]`` fed the rows in order and asked for
    ``result(t_end)``.

    Args:
        t: (T,) times (s), increasing; ``t[0]`` is the start of the run.
        hip: (T, B, 2) hip [x, y] (m), slope frame.
        feet: (T, B, 2, 2) feet [right, left] x [x, y] (m).
        hip_ground: (T, B) terrain height under the hip (m).
        feet_ground: (T, B, 2) terrain height under each foot (m).
        contact: (T, B, 2) bool, foot in contact.
        criteria: thresholds.
        velocity_max: (T, B) optional max |velocity| of the state.
        t_end: end of the run (s); default ``t[-1]``.
        block_rows: rows processed at once (memory bound); default about 1e6 / B.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.shape[0] < 1:
        raise ValueError(f"t must have shape (T,) with T >= 1, got {t.shape}")
    hip = np.asarray(hip, dtype=float)
    if hip.ndim != 3:
        raise ValueError(f"hip must have shape (T, B, 2), got {hip.shape}")
    T, B = t.shape[0], hip.shape[1]
    hip = _as_float(hip, (T, B, 2), "hip")
    feet = _as_float(feet, (T, B, 2, 2), "feet")
    hip_ground = _as_float(hip_ground, (T, B), "hip_ground")
    feet_ground = _as_float(feet_ground, (T, B, 2), "feet_ground")
    contact = _as_bool(contact, (T, B, 2), "contact")
    if velocity_max is not None:
        velocity_max = _as_float(velocity_max, (T, B), "velocity_max")
    if not np.isfinite(t).all():
        raise ValueError("t must be finite")
    x0 = hip[0, :, 0]
    mon = SuccessMonitor(
        B, criteria, x1_start=np.where(np.isfinite(x0), x0, 0.0), t_start=float(t[0])
    )
    step = max(1, (1 << 20) // max(B, 1)) if block_rows is None else int(block_rows)
    if step < 1:
        raise ValueError(f"block_rows must be >= 1, got {block_rows!r}")
    for a in range(0, T, step):
        b = slice(a, a + step)
        mon._update_block(
            t[b],
            hip[b],
            feet[b],
            hip_ground[b],
            feet_ground[b],
            contact[b],
            None if velocity_max is None else velocity_max[b],
        )
        if not mon._alive.any():
            break
    return mon.result(float(t[-1]) if t_end is None else float(t_end))


#: touchdowns per foot after the first second that make a run two-legged (:func:`two_legged`)
MIN_TOUCHDOWNS = 3


def two_legged(row: dict[str, Any], least: int = MIN_TOUCHDOWNS) -> bool:
    """Whether a result row's run came down on both feet at least ``least`` times each after
    the first second (its ``touchdowns_r``, ``touchdowns_l``; the CPG's walk: about 9 per foot
    in 9 s). The success test does not ask for it: a hop on one leg can pass it."""
    return min(row.get("touchdowns_r", 0), row.get("touchdowns_l", 0)) >= least
