"""The limb-angle PID tracker of Catalbas & Morgul (eqs. 16-24) and a reference reader.

The paper tracks reference limb angles theta^ref (from a neural network or from recorded CPG
patterns, 100 Hz) with one PID law per limb angle, theta1..theta4 (right thigh, left thigh,
right shank, left shank; absolute angles, rad, from +x clockwise, see
:mod:`biped_mj.physics.params`):

    e_i    = theta_i^ref - theta_i                       (rad)
    edot_i = thetadot_i^ref - thetadot_i                 (rad/s)
    se_i   = sum over control steps of e_i * control_dt  (rad s)
    PID_i  = Kp e_i + Ki se_i + Kd edot_i                (rad/s^2: an angular acceleration)

and maps the four PID values to the six torques Tr1..Tr6 (N m) of the model, in the order of
:data:`biped_mj.physics.params.TORQUE_NAMES`: Tr1/Tr2 hip torques (right/left), Tr3/Tr4 knee
torques,
Tr5/Tr6 ankle torques. In the model's equations of motion (``docs/model.md``) the
net torque each segment receives from the actuators is

    right thigh  (theta1):  Tr1 + Tr3        right shank (theta3):  -Tr3 - Tr5
    left thigh   (theta2):  Tr2 + Tr4        left shank  (theta4):  -Tr4 - Tr6

(the knee torque acts +Tr on the thigh and -Tr on the shank; the ankle torque acts -Tr on the
shank). A tracker is stabilising when each segment's net torque is I_k PID_k with I_k > 0,
i.e. pushes the segment towards its own reference.

Sign analysis (``sign_convention``):

* ``"paper"``, eqs. 19-24 exactly as printed: Tr1 = I1 PID1, Tr3 = I1 PID1 - I2 PID3,
  Tr5 = I2 PID3 (and the same for the left leg with 2, 4, 6). The net torques are then

      thigh: Tr1 + Tr3  =  2 I1 PID1 - I2 PID3
      shank: -Tr3 - Tr5 = -I1 PID1

  so the shank gets *no* feedback on its own error and is driven by minus the thigh's PID,
  while the thigh gets twice its own PID minus the shank's. The loop
  e3 > 0 -> thigh pushed back (e1 grows) -> shank pushed by -I1 PID1 < 0 -> e3 grows
  is positive feedback: for two decoupled segments (I theta'' = net torque) with the paper's
  gains the linearised closed loop has an eigenvalue at +73 1/s (the shank's error e-folds
  in 14 ms). No choice of signs alone fixes it (the thigh would need Tr1 + Tr3 = I1 PID1 with
  Tr1 = +-I1 PID1 and Tr3 = +-I1 PID1 -+ I2 PID3), so the printed law is kept only to
  reproduce the paper as written.
* ``"stable"`` (default): solve thigh net = I1 PID1, shank net = I2 PID3 with the shank
  driven through the knee and the ankle left out:

      Tr1 = I1 PID1 + I2 PID3,   Tr3 = -I2 PID3,   Tr5 = 0

  The knee torque moves the shank (-Tr3 = I2 PID3) and the hip cancels the knee's reaction on
  the thigh. It uses hip and knee joints only, so it is unaffected by whether a model gates the
  ankle torque by ground contact (Taga's h(Fg2)), and a swing shank stays controlled.
* ``"stable_ankle"``: the other natural solution, keeping the printed Tr1 and the magnitude of
  Tr5 but flipping its sign and dropping the knee torque:

      Tr1 = I1 PID1,   Tr3 = 0,   Tr5 = -I2 PID3

  It needs an ungated ankle torque (the ankle acts in swing too, which a point foot cannot do
  physically). Both stable conventions give each segment exactly I_k PID_k (eigenvalues
  -135, -14.6 and -0.2 1/s, each twice, for the decoupled segments).

Timing: eq. 19 writes Tr[t+1] from the errors at t. With the runner holding the returned
torques over the next control interval (zero-order hold), that is ``delay_steps=0``: the torque
computed from the state at t acts on [t, t + control_dt). ``delay_steps=1`` reads the index as
an extra transport delay of one control step (the torque computed at t acts on
[t + dt, t + 2 dt)); at a 100 Hz control rate that delay destabilises even the ideal decoupled
loop (discrete spectral radius 1.27), at 200 Hz and above it is harmless (< 1).

The integral includes the current sample: se[k] = sum_{j <= k} e[j] control_dt.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any, Literal

import numpy as np

from biped_mj.errors import BipedError
from biped_mj.physics.params import BodyParams

SignConvention = Literal["paper", "stable", "stable_ankle"]
SIGN_CONVENTIONS: tuple[str, ...] = ("paper", "stable", "stable_ankle")
RefMode = Literal["hold", "linear"]

#: Tolerance (in units of one reference period) for deciding that a time lies on a sample.
_SAMPLE_TOL = 1e-9


@dataclass(frozen=True)
class PIDGains:
    """Gains of the paper's PID law (eq. 19), shared by the four limb angles.

    With the torque I_k PID(e_k), the gains are per unit inertia: ``kp`` in 1/s^2, ``ki`` in
    1/s^3, ``kd`` in 1/s. The paper's values are Kp = 2000, Ki = 400, Kd = 150 (and
    Kp = 4500, Ki = 0, Kd = 600 under its 25 % torque limit, sec. 4.5).
    """

    kp: float = 2000.0
    ki: float = 400.0
    kd: float = 150.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            ok = isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool)
            if not ok or not math.isfinite(float(v)) or float(v) < 0.0:
                raise ValueError(f"PIDGains.{f.name} must be a finite number >= 0, got {v!r}")
            object.__setattr__(self, f.name, float(v))


def torques_from_pid(
    pid: np.ndarray, I1: float, I2: float, sign_convention: SignConvention = "stable"
) -> np.ndarray:
    """Map the four PID values to the six model torques.

    Args:
        pid: (..., 4) PID values PID_1..PID_4 (rad/s^2), for theta1..theta4.
        I1: thigh moment of inertia (kg m^2).
        I2: shank moment of inertia (kg m^2).
        sign_convention: ``"paper"``, ``"stable"`` or ``"stable_ankle"`` (module docstring).

    Returns:
        (..., 6) torques Tr1..Tr6 (N m).
    """
    _check_convention(sign_convention)
    pid = np.asarray(pid, dtype=float)
    if pid.shape[-1:] != (4,):
        raise ValueError(f"pid must have a last axis of 4, got shape {pid.shape}")
    thigh = I1 * pid[..., 0:2]  # right, left
    shank = I2 * pid[..., 2:4]
    zero = np.zeros_like(thigh)
    if sign_convention == "paper":
        hip, knee, ankle = thigh, thigh - shank, shank
    elif sign_convention == "stable":
        hip, knee, ankle = thigh + shank, -shank, zero
    else:  # stable_ankle
        hip, knee, ankle = thigh, zero, -shank
    return np.concatenate([hip, knee, ankle], axis=-1)


def segment_torques(torques: np.ndarray) -> np.ndarray:
    """Net actuator torque on each segment, in the model's equations of motion.

    Args:
        torques: (..., 6) Tr1..Tr6 (N m).

    Returns:
        (..., 4) net torques (N m) on [right thigh, left thigh, right shank, left shank]:
        [Tr1 + Tr3, Tr2 + Tr4, -Tr3 - Tr5, -Tr4 - Tr6].
    """
    tr = np.asarray(torques, dtype=float)
    if tr.shape[-1:] != (6,):
        raise ValueError(f"torques must have a last axis of 6, got shape {tr.shape}")
    return np.stack(
        [
            tr[..., 0] + tr[..., 2],
            tr[..., 1] + tr[..., 3],
            -tr[..., 2] - tr[..., 4],
            -tr[..., 3] - tr[..., 5],
        ],
        axis=-1,
    )


def _check_convention(sign_convention: str) -> None:
    if sign_convention not in SIGN_CONVENTIONS:
        raise ValueError(
            f"sign_convention must be one of {SIGN_CONVENTIONS}, got {sign_convention!r}"
        )


def _positive_finite(name: str, v: float) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
        raise ValueError(f"{name} must be a positive finite number, got {v!r}")
    if not (math.isfinite(float(v)) and float(v) > 0.0):
        raise ValueError(f"{name} must be a positive finite number, got {v!r}")
    return float(v)


def _torque_limit(v) -> float | np.ndarray | None:
    """None, one positive finite limit, or six positive limits (Tr1..Tr6, inf = none) as an
    array (N m)."""
    if v is None:
        return None
    if np.ndim(v) == 0:
        return _positive_finite("torque_limit", v)
    arr = np.asarray(v, dtype=float)
    if arr.shape != (6,) or not np.all(arr > 0):  # NaN fails too
        raise ValueError(f"torque_limit must be one number or six (Tr1..Tr6), each > 0, got {v!r}")
    return arr


def _count(name: str, n: int) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
        raise ValueError(f"{name} must be an integer >= 0, got {n!r}")
    return int(n)


class PID:
    """The paper's limb-angle PID, batched over ``n`` simulations (leading axis).

    Each call advances the error integrals by one control step and returns the six torques.
    State per simulation: the error integrals se (rad s), the previous reference (for the
    backward-difference reference derivative) and, with ``delay_steps > 0``, the torques still
    in the delay line.

    Args:
        n: number of simulations.
        gains: the PID gains (``PIDGains()`` is the paper's 2000, 400, 150).
        body: body parameters; only ``I1`` (thigh) and ``I2`` (shank) are used (kg m^2).
        control_dt: the period between calls (s), used for the integral and, when no
            reference derivative is given, for its backward difference.
        torque_limit: per-joint clip |Tr_j| <= torque_limit (N m), applied to the output:
            one number for every joint or six (Tr1..Tr6; inf = none for that joint); ``None``
            for no limit. (No anti-windup: the integral keeps the unclipped error.)
        sign_convention: ``"stable"`` (default), ``"paper"`` or ``"stable_ankle"``; see the
            module docstring for the derivation and why the printed law is unstable.
        delay_steps: extra transport delay in control steps (default 0; see module docstring).
            The first ``delay_steps`` calls after a reset return zero torques.
    """

    def __init__(
        self,
        n: int,
        gains: PIDGains,
        body: BodyParams,
        control_dt: float,
        torque_limit: float | Sequence[float] | None = None,
        sign_convention: SignConvention = "stable",
        delay_steps: int = 0,
    ) -> None:
        if not isinstance(gains, PIDGains):
            raise TypeError(f"gains must be a PIDGains, got {type(gains).__name__}")
        self.gains = gains
        self.body = body
        self.control_dt = _positive_finite("control_dt", control_dt)
        self.torque_limit = _torque_limit(torque_limit)
        _check_convention(sign_convention)
        self.sign_convention: SignConvention = sign_convention
        self.delay_steps = _count("delay_steps", delay_steps)
        self.reset(n)

    # ------------------------------------------------------------------ state

    @property
    def n(self) -> int:
        """Number of simulations."""
        return self._integral.shape[0]

    @property
    def integral(self) -> np.ndarray:
        """A copy of the error integrals se, (n, 4) (rad s)."""
        return self._integral.copy()

    def reset(self, n: int | None = None, ids: np.ndarray | None = None) -> None:
        """Zero the integrals, forget the previous reference and empty the delay line.

        Args:
            n: new number of simulations (default: keep the current one). Not with ``ids``.
            ids: reset only these simulations (indices into the current batch).
        """
        if ids is not None:
            if n is not None:
                raise ValueError("give either n or ids to reset, not both")
            idx = self._ids(ids)
            self._integral[idx] = 0.0
            self._prev_ref[idx] = 0.0
            self._has_prev[idx] = False
            self._delay[:, idx] = 0.0
            return
        n = self.n if n is None else _count("n", n)
        self._integral = np.zeros((n, 4))
        self._prev_ref = np.zeros((n, 4))
        self._has_prev = np.zeros(n, dtype=bool)
        self._delay = np.zeros((self.delay_steps, n, 6))

    def select(self, ids: np.ndarray) -> PID:
        """Keep only the simulations ``ids`` (in that order), e.g. to drop failed ones.

        Returns ``self``, renumbered: simulation ``ids[j]`` becomes ``j``.
        """
        idx = self._ids(ids)
        self._integral = self._integral[idx].copy()
        self._prev_ref = self._prev_ref[idx].copy()
        self._has_prev = self._has_prev[idx].copy()
        self._delay = self._delay[:, idx].copy()
        return self

    def snapshot(self, rows: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Copies of the integrals se (rad s), the previous reference (rad), its flag and the
        delay line (N m) of simulations ``rows`` (may repeat; default all)."""
        idx = slice(None) if rows is None else np.asarray(rows, dtype=np.intp)
        return {"integral": self._integral[idx].copy(), "prev_ref": self._prev_ref[idx].copy(),
                "has_prev": self._has_prev[idx].copy(),
                "delay": self._delay[:, idx].copy()}  # fmt: skip

    def restore(self, state: dict[str, np.ndarray]) -> None:
        """Take a :meth:`snapshot`'s rows as this PID's simulations."""
        self._integral = np.array(state["integral"], dtype=float)
        self._prev_ref = np.array(state["prev_ref"], dtype=float)
        self._has_prev = np.array(state["has_prev"], dtype=bool)
        self._delay = np.array(state["delay"], dtype=float)

    def _ids(self, ids: np.ndarray) -> np.ndarray:
        idx = np.asarray(ids)
        if idx.dtype == bool:
            if idx.shape != (self.n,):
                raise ValueError(f"boolean ids must have shape ({self.n},), got {idx.shape}")
            return np.flatnonzero(idx)
        if idx.size == 0:
            return np.zeros(0, dtype=np.intp)
        if idx.ndim != 1 or not np.issubdtype(idx.dtype, np.integer):
            raise ValueError(f"ids must be a 1-D array of integers, got {ids!r}")
        idx = idx.astype(np.intp)
        if idx.size and (idx.min() < -self.n or idx.max() >= self.n):
            raise ValueError(f"ids out of range for n = {self.n}: {ids!r}")
        idx = np.where(idx < 0, idx + self.n, idx)
        if np.unique(idx).size != idx.size:
            raise ValueError(f"ids must not repeat, got {ids!r}")
        return idx

    # ------------------------------------------------------------------ law

    def __call__(
        self,
        theta_ref: np.ndarray,
        theta_ref_dot: np.ndarray | None,
        theta: np.ndarray,
        theta_dot: np.ndarray,
        *,
        ids: np.ndarray | None = None,
    ) -> np.ndarray:
        """One control step: advance the integrals by ``control_dt`` and return the torques.

        Args:
            theta_ref: (m, 4) reference limb angles (rad).
            theta_ref_dot: (m, 4) reference angular velocities (rad/s), or ``None`` for the
                backward difference (theta_ref - previous theta_ref) / control_dt, 0 on the
                first call after a reset.
            theta: (m, 4) actual limb angles (rad).
            theta_dot: (m, 4) actual angular velocities (rad/s).
            ids: the simulations these rows belong to (m of them, indices into the batch);
                ``None`` for all (m = n). The other simulations' state is left untouched.

        Returns:
            (m, 6) torques Tr1..Tr6 (N m), clipped to ``torque_limit``.
        """
        idx = slice(None) if ids is None else self._ids(ids)
        m = self.n if ids is None else len(idx)
        ref = self._rows("theta_ref", theta_ref, m)
        th = self._rows("theta", theta, m)
        thd = self._rows("theta_dot", theta_dot, m)
        if theta_ref_dot is None:
            has_prev = self._has_prev[idx]
            ref_dot = np.where(
                has_prev[:, None], (ref - self._prev_ref[idx]) / self.control_dt, 0.0
            )
        else:
            ref_dot = self._rows("theta_ref_dot", theta_ref_dot, m)
        self._prev_ref[idx] = ref
        self._has_prev[idx] = True

        e = ref - th
        edot = ref_dot - thd
        se = self._integral[idx] + e * self.control_dt
        self._integral[idx] = se
        g = self.gains
        pid = g.kp * e + g.ki * se + g.kd * edot
        tr = torques_from_pid(pid, self.body.I1, self.body.I2, self.sign_convention)
        if self.torque_limit is not None:
            tr = np.clip(tr, -self.torque_limit, self.torque_limit)
        if self.delay_steps:
            line = self._delay[:, idx]  # (delay, m, 6), a copy
            out = line[0].copy()
            self._delay[:, idx] = np.concatenate([line[1:], tr[None]], axis=0)
            return out
        return tr

    @staticmethod
    def _rows(name: str, a: np.ndarray, m: int) -> np.ndarray:
        arr = np.asarray(a, dtype=float)
        if arr.shape != (m, 4):
            raise ValueError(f"{name} must have shape ({m}, 4), got {arr.shape}")
        return arr


class ReferenceTrack:
    """Read a sampled reference (e.g. 100 Hz) at arbitrary times of a faster control loop.

    Sample k of ``ref`` is the reference at time k * dt_ref (s).

    * ``mode="hold"``: zero-order hold, theta_ref(t) = ref[k] for t in [k dt, (k+1) dt);
      the derivative is the backward difference (ref[k] - ref[k-1]) / dt_ref over that
      interval (0 for k = 0). Backward, because it is causal: a network producing the
      reference online has not produced ref[k+1] yet at time k dt.
    * ``mode="linear"``: linear interpolation between samples k and k+1, the derivative the
      segment's slope (ref[k+1] - ref[k]) / dt_ref (right-continuous at the samples: at
      t = k dt it is the slope of the segment that starts there).

    Beyond the last sample (t >= (T-1) dt for ``linear``, t >= T dt for ``hold``, whose last
    sample is held for its own period first) the value is the last sample and the derivative 0.

    Args:
        ref: (n, T, 4) reference limb angles (rad), T >= 1.
        dt_ref: sample period (s), 0.01 for the paper's 100 Hz patterns.
        mode: ``"hold"`` or ``"linear"``.
    """

    def __init__(self, ref: np.ndarray, dt_ref: float = 0.01, mode: RefMode = "hold") -> None:
        arr = np.array(ref, dtype=float)
        if arr.ndim != 3 or arr.shape[1] < 1 or arr.shape[2] != 4:
            raise ValueError(f"ref must have shape (n, T >= 1, 4), got {arr.shape}")
        if mode not in ("hold", "linear"):
            raise ValueError(f"mode must be 'hold' or 'linear', got {mode!r}")
        self.ref = arr
        self.dt_ref = _positive_finite("dt_ref", dt_ref)
        self.mode: RefMode = mode
        # Per-sample slopes: backward (hold) and forward (linear), (n, T, 4), 0 at the ends.
        diff = np.diff(arr, axis=1) / self.dt_ref
        zero = np.zeros_like(arr[:, :1])
        self._back = np.concatenate([zero, diff], axis=1)
        self._fwd = np.concatenate([diff, zero], axis=1)

    @property
    def n(self) -> int:
        """Number of simulations."""
        return self.ref.shape[0]

    @property
    def T(self) -> int:  # noqa: N802 (the usual name of a sequence length)
        """Number of samples."""
        return self.ref.shape[1]

    @property
    def duration(self) -> float:
        """Time of the last sample, (T - 1) dt_ref (s)."""
        return (self.T - 1) * self.dt_ref

    def select(self, ids: np.ndarray) -> ReferenceTrack:
        """Keep only the simulations ``ids`` (in that order); returns ``self``."""
        idx = np.asarray(ids)
        if idx.dtype == bool:
            idx = np.flatnonzero(idx)
        self.ref = self.ref[idx].copy()
        self._back = self._back[idx].copy()
        self._fwd = self._fwd[idx].copy()
        return self

    def snapshot(self, rows: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The recorded references of simulations ``rows`` (may repeat; default all)."""
        idx = slice(None) if rows is None else np.asarray(rows, dtype=np.intp)
        return {"ref": self.ref[idx].copy(), "back": self._back[idx].copy(),
                "fwd": self._fwd[idx].copy()}  # fmt: skip

    def restore(self, state: dict[str, np.ndarray]) -> None:
        self.ref, self._back, self._fwd = (np.array(state[k]) for k in ("ref", "back", "fwd"))

    def at(self, t: float, ids: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The reference and its time derivative at time ``t``.

        Args:
            t: time (s), >= 0.
            ids: simulations to read (default all).

        Returns:
            theta_ref (m, 4) (rad) and theta_ref_dot (m, 4) (rad/s).
        """
        if isinstance(t, bool) or not math.isfinite(float(t)):
            raise ValueError(f"t must be a finite time >= 0, got {t!r}")
        s = float(t) / self.dt_ref
        if s < -_SAMPLE_TOL:
            raise ValueError(f"t must be >= 0, got {t!r}")
        k = max(0, math.floor(s + _SAMPLE_TOL))
        rows = slice(None) if ids is None else np.asarray(ids)
        last = self.T - 1
        if self.mode == "hold":
            if k > last:
                value = self.ref[rows, last]
                return value.copy(), np.zeros_like(value)
            return self.ref[rows, k].copy(), self._back[rows, k].copy()
        if k >= last:
            value = self.ref[rows, last]
            return value.copy(), np.zeros_like(value)
        frac = min(max(s - k, 0.0), 1.0)
        slope = self._fwd[rows, k]
        return self.ref[rows, k] + frac * self.dt_ref * slope, slope.copy()


# ----------------------------------------------------------------------------- settings

#: PID settings used unless told otherwise: the paper's gains, at the rate and reference reading
#: chosen by measurement (`biped-mj tune-pid`, 40 training patterns x 5 s: the paper's gains walk
#: 22 at 100 Hz hold, 21 at 1 kHz hold, 15 at 1 kHz linear, 12 at 100 Hz linear)
DEFAULT_PID = {"kp": 2000.0, "ki": 400.0, "kd": 150.0, "rate_hz": 100.0, "reference": "hold",
               "sign_convention": "stable", "torque_limit": None}  # fmt: skip


def parse_gains(text: str) -> dict[str, float]:
    """``"KP,KI,KD"`` -> {"kp", "ki", "kd"}; a :class:`~biped_mj.errors.BipedError` names a bad
    value."""
    try:
        kp, ki, kd = (float(v) for v in text.split(","))
    except ValueError:
        raise BipedError(f"PID gains need KP,KI,KD, got {text!r}") from None
    if min(kp, ki, kd) < 0 or not all(map(math.isfinite, (kp, ki, kd))):
        raise BipedError(f"PID gains must be finite and >= 0, got {text!r}")
    return {"kp": kp, "ki": ki, "kd": kd}


def resolve_pid_settings(settings: dict[str, Any] | None) -> dict[str, Any]:
    """:data:`DEFAULT_PID` updated with ``settings``, checked (a bad value is a BipedError)."""
    s = {**DEFAULT_PID, **(settings or {})}
    unknown = sorted(set(s) - set(DEFAULT_PID))
    if unknown:
        raise BipedError(f"unknown PID setting(s) {unknown} (known: {sorted(DEFAULT_PID)})")
    try:
        rate = float(s["rate_hz"])
        gains = [float(s[k]) for k in ("kp", "ki", "kd")]
    except (TypeError, ValueError):
        raise BipedError(f"PID gains and rate must be numbers, got {s}") from None
    if not (math.isfinite(rate) and 0 < rate <= 10000):
        raise BipedError(f"PID rate must be in (0, 10000] Hz, got {s['rate_hz']!r}")
    if min(gains) < 0 or not all(map(math.isfinite, gains)):
        raise BipedError(f"PID gains must be finite and >= 0, got {gains}")
    if s["reference"] not in ("hold", "linear"):
        raise BipedError(f"PID reference must be 'hold' or 'linear', got {s['reference']!r}")
    if s["sign_convention"] not in SIGN_CONVENTIONS:
        raise BipedError(f"PID sign convention must be one of {SIGN_CONVENTIONS}, got "
                         f"{s['sign_convention']!r}")  # fmt: skip
    s["torque_limit"] = pid_torque_limit(s["torque_limit"])
    return s


def pid_torque_limit(lim: Any) -> float | list[float] | None:
    """A PID settings' ``torque_limit`` checked and normalised: None (no limit; also inf or
    six infs), one number > 0, or a list of six (Tr1..Tr6, N m, each > 0; inf = none for that
    joint). A bad value is a BipedError."""
    if lim is None:
        return None

    def num(v: Any) -> bool:
        return isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool)

    if num(lim):
        if not float(lim) > 0:
            raise BipedError(f"PID torque limit must be > 0 N m or None, got {lim!r}")
        return None if math.isinf(float(lim)) else float(lim)
    if isinstance(lim, list | tuple | np.ndarray) and len(lim) == 6 and all(map(num, lim)):
        vals = [float(v) for v in lim]
        if not all(v > 0 for v in vals):
            raise BipedError(f"PID torque limits must be > 0 N m, got {list(lim)!r}")
        return None if all(map(math.isinf, vals)) else vals
    raise BipedError(f"PID torque limit must be one number or six (Tr1..Tr6, N m) or None, got "
                     f"{lim!r}")  # fmt: skip


def pid_settings_from_doc(doc: dict[str, Any]) -> dict[str, Any]:
    """PID settings from a JSON document: plain :data:`DEFAULT_PID` keys, a ``tune-pid``
    report (``tuned`` gains + ``chosen`` rate and reference), or a selection record
    (``selected.json``, its ``pid``). Resolved and checked."""
    if not isinstance(doc, dict):
        raise BipedError(f"PID settings must be a JSON object, got {type(doc).__name__}")
    if "tuned" in doc:  # a `biped-mj tune-pid` report
        tuned, chosen = doc["tuned"], doc.get("chosen", {})
        missing = [k for k in ("kp", "ki", "kd") if not isinstance(tuned, dict) or k not in tuned]
        if missing or not isinstance(chosen, dict):
            raise BipedError(f"a tune-pid report needs 'tuned' gains kp, ki, kd and a 'chosen' "
                             f"object; missing {missing or ['chosen']}")  # fmt: skip
        s = {k: tuned[k] for k in ("kp", "ki", "kd")}
        s.update(chosen)
        if doc.get("torque_limit") is not None:
            s["torque_limit"] = doc["torque_limit"]
        return resolve_pid_settings(s)
    if "pid" in doc and isinstance(doc["pid"], dict):  # a selection record
        return resolve_pid_settings(doc["pid"])
    return resolve_pid_settings(doc)


class TrackingPID:
    """The PID at its own rate tracking a reference: a discrete controller for
    :func:`biped_mj.experiments.simulate.simulate`.

    Args:
        reference: an object with ``at(t) -> (theta_ref, theta_ref_dot)`` ((n, 4) rad and
            rad/s) and ``select(ids)``: recorded angles (:class:`ReferenceTrack`) or a
            position network.
        n: number of simulations.
        body: the body whose inertias the PID uses (eqs. 16-24).
        settings: like :data:`DEFAULT_PID` (missing keys default).
    """

    def __init__(self, reference, n: int, body: BodyParams,
                 settings: dict[str, Any] | None) -> None:  # fmt: skip
        self.settings = resolve_pid_settings(settings)
        s = self.settings
        self.control_dt = 1.0 / float(s["rate_hz"])
        self.reference = reference
        self.pid = PID(n, PIDGains(s["kp"], s["ki"], s["kd"]), body, self.control_dt,
                       torque_limit=s["torque_limit"],
                       sign_convention=s["sign_convention"])  # fmt: skip
        self.n = n
        self.last_ref = np.zeros((n, 4))

    def __call__(self, obs) -> np.ndarray:
        ref, ref_dot = self.reference.at(obs.t)
        self.last_ref = ref
        return self.pid(ref, ref_dot, obs.theta, obs.omega)

    def snapshot(self, rows: np.ndarray | None = None) -> dict[str, Any]:
        """The reference's state (``reference.snapshot``), the PID's and the last reference
        of simulations ``rows`` (may repeat; default all)."""
        idx = slice(None) if rows is None else np.asarray(rows, dtype=np.intp)
        return {"reference": self.reference.snapshot(rows), "pid": self.pid.snapshot(rows),
                "last_ref": self.last_ref[idx].copy()}  # fmt: skip

    def restore(self, state: dict[str, Any]) -> None:
        """Take a :meth:`snapshot`'s rows as this tracker's simulations."""
        self.reference.restore(state["reference"])
        self.pid.restore(state["pid"])
        self.last_ref = np.array(state["last_ref"], dtype=float)
        self.n = len(self.last_ref)

    def reference_at(self, t: float) -> np.ndarray:
        return self.reference.at(t)[0]

    def select(self, keep) -> None:
        keep = np.asarray(keep)
        ids = np.flatnonzero(keep) if keep.dtype == bool else keep
        self.reference.select(ids)
        self.pid.select(ids)
        self.last_ref = self.last_ref[ids]
        self.n = len(ids)


class PIDTracker(TrackingPID):
    """Track recorded ``ref`` (n, T, 4) limb angles, sampled every 0.01 s (the data sets)."""

    def __init__(self, ref: np.ndarray, body: BodyParams, settings: dict[str, Any] | None) -> None:
        s = resolve_pid_settings(settings)
        ref = np.asarray(ref, dtype=float)
        super().__init__(ReferenceTrack(ref, 0.01, s["reference"]), len(ref), body, s)
