"""The step loop that couples an engine, a controller and the success test.

``mjcb_control`` is process-global and a ``mujoco.batch.Batch`` refuses Python callbacks, so
controllers are driven from here: every physics step (dt = 1e-4 s) for the CPG, every control
period (0.01 s for the paper's networks) for discrete controllers, whose torques are then held.

Controllers are plain objects over batched arrays (leading dimension = active simulations):

* a *physics-rate* controller (the CPG) has ``physics_rate = True`` and is stepped by the
  engine itself (``engine.step_cpg``), so the reference can integrate it inside its RK4 stages;
* a *discrete* controller has ``control_dt`` (s) and ``__call__(obs) -> torques (k, 6)``.

Either may have ``select(keep)`` to drop the state of simulations that failed: a failed
simulation stops costing time (early exit) and never takes the others down.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from biped_mj.experiments.success import SuccessCriteria, SuccessMonitor, SuccessResult
from biped_mj.physics.observation import Observation
from biped_mj.physics.terrain import height


class Controller(Protocol):
    control_dt: float

    def __call__(self, obs: Observation) -> np.ndarray: ...


class ZeroController:
    """No torque."""

    control_dt = 0.01

    def __call__(self, obs: Observation) -> np.ndarray:
        return np.zeros((obs.q.shape[0], 6))


class ConstantController:
    """The same torques Tr1..Tr6 (N m) for every simulation, all the time."""

    def __init__(self, torques: np.ndarray, control_dt: float = 0.01) -> None:
        self.torques = np.asarray(torques, dtype=float).reshape(6)
        if not np.all(np.isfinite(self.torques)):
            raise ValueError(f"torques must be finite, got {self.torques}")
        self.control_dt = control_dt

    def __call__(self, obs: Observation) -> np.ndarray:
        return np.broadcast_to(self.torques, (obs.q.shape[0], 6)).copy()


def terrain_under(engine: Any, xs: np.ndarray) -> np.ndarray:
    """Terrain height (m) under positions xs (k, ...) for the engine's active simulations."""
    table = getattr(engine, "table", None)
    if table is None:
        return np.zeros_like(xs)
    in_order = getattr(engine, "in_order", len(table) == engine.active)
    rows = table if in_order else table[engine.ids]
    opts = getattr(engine, "options", None)
    return height(rows, xs, getattr(opts, "terrain", "step"))


@dataclass
class Recording:
    """Arrays recorded every ``every`` physics steps for all n simulations (NaN once failed)."""

    every: int
    t: list[float] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)
    qd: list[np.ndarray] = field(default_factory=list)
    torque: list[np.ndarray] = field(default_factory=list)
    ground_force: list[np.ndarray] = field(default_factory=list)
    contact: list[np.ndarray] = field(default_factory=list)
    cpg_u: list[np.ndarray] = field(default_factory=list)
    cpg_v: list[np.ndarray] = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        out = {"t": np.asarray(self.t)}
        for name in ("q", "qd", "torque", "ground_force", "contact", "cpg_u", "cpg_v"):
            vals = getattr(self, name)
            if vals:
                out[name] = np.stack(vals, axis=0)
        return out


@dataclass
class SimResult:
    success: SuccessResult
    recording: Recording | None
    reasons: dict[int, str]
    seconds: float


#: how often the success test looks at the state (s): 1 ms, every 10 steps of the exact mode
CHECK_PERIOD = 1e-3


def check_every_steps(dt: float) -> int:
    """Physics steps between success checks at step ``dt`` (s): :data:`CHECK_PERIOD` / dt."""
    return max(1, int(round(CHECK_PERIOD / dt)))


def _scatter(n: int, ids: np.ndarray, rows: np.ndarray, fill: float = np.nan) -> np.ndarray:
    out = np.full((n,) + rows.shape[1:], fill, dtype=float)
    out[ids] = rows
    return out


def simulate(
    engine: Any,
    controller: Any,
    seconds: float,
    criteria: SuccessCriteria | None = None,
    record_every: int | None = None,
    check_every: int | None = None,
    progress: Callable[[int], None] | None = None,
    stop_failed: bool = True,
    count_sim_steps: bool = False,
    observer: Callable[[int, Observation, np.ndarray, Any], None] | None = None,
) -> SimResult:
    """Run ``seconds`` of simulated time and judge every simulation.

    Args:
        engine: a MujocoEngine or ReferenceEngine (fresh or reset).
        controller: a CPG (physics rate) or a discrete controller (see module docstring).
        seconds: duration (s).
        criteria: the success test's thresholds.
        record_every: record the state every this many physics steps (None: no recording).
        check_every: run the success monitor every this many physics steps (default: every
            :data:`CHECK_PERIOD`, 1 ms).
        progress: called with the number of physics steps done since the last call (or, with
            ``count_sim_steps``, of simulation-steps: steps x active simulations).
        stop_failed: drop failed simulations (early exit). Recording then shows NaN for them.
        observer: called every physics step as ``observer(step, obs, torque, engine)`` with the
            step-start observation and the controller's torque for the step (active rows, whose
            original indices are ``engine.ids``; before the plant's clip and ankle gate, whose
            result the MuJoCo engine keeps in ``last_applied``), e.g. to record data sets.
    """
    if not (np.isfinite(seconds) and seconds > 0):
        raise ValueError(f"seconds must be a positive number, got {seconds!r}")
    n = engine.n
    dt = engine.dt
    nsteps = int(round(seconds / dt))
    if check_every is None:
        check_every = check_every_steps(dt)
    physics_rate = getattr(controller, "physics_rate", False)
    every_ctrl = 1 if physics_rate else max(1, int(round(controller.control_dt / dt)))
    x1 = engine.observe().q[:, 0]
    # a non-finite start must not stop the batch: the first check fails that simulation alone
    x1 = np.where(np.isfinite(x1), x1, 0.0)
    monitor = SuccessMonitor(n, criteria or SuccessCriteria(), x1_start=x1)
    rec = Recording(record_every) if record_every else None
    reasons: dict[int, str] = {}
    torque = np.zeros((n, 6))
    tick = 0

    def check(obs: Observation) -> None:
        ids = engine.ids
        hip_ground = terrain_under(engine, obs.q[:, 0])
        feet_ground = terrain_under(engine, obs.feet[:, :, 0])
        vmax = np.abs(obs.qd).max(axis=1)
        failed = monitor.update(obs.t, obs.q[:, :2], obs.feet, hip_ground, feet_ground,
                                obs.contact, velocity_max=vmax, ids=ids)  # fmt: skip
        if stop_failed and failed.any():
            drop(~failed[ids])

    def drop(keep: np.ndarray) -> None:
        nonlocal torque
        engine.select(keep)
        if hasattr(controller, "select"):
            controller.select(keep)
        torque = torque[keep]

    torque = torque[: engine.active]
    for step in range(nsteps + 1):
        if engine.active == 0:
            break
        at_check = step % check_every == 0 or step == nsteps
        at_record = rec is not None and step % record_every == 0
        at_control = not physics_rate and step % every_ctrl == 0
        # the observation is built only when something reads it (a physics-rate controller
        # takes its feedback inside the engine's step)
        obs = None
        if at_check or at_record or at_control or observer is not None:
            obs = engine.observe()
        if at_check:
            check(obs)
            if engine.active == 0:
                break
            obs = engine.observe()
        if at_record:
            ids = engine.ids
            rec.t.append(obs.t)
            rec.q.append(_scatter(n, ids, obs.q))
            rec.qd.append(_scatter(n, ids, obs.qd))
            rec.ground_force.append(_scatter(n, ids, obs.ground_force))
            rec.contact.append(_scatter(n, ids, obs.contact.astype(float), 0.0))
            if physics_rate:
                rec.cpg_u.append(_scatter(n, ids, controller.u))
                rec.cpg_v.append(_scatter(n, ids, controller.v))
        if step == nsteps:
            break
        obs_ids = engine.ids
        if physics_rate:
            applied = engine.step_cpg(controller, obs)
            bad = getattr(engine, "last_bad", np.zeros(0, dtype=np.intp))
        else:
            if at_control:
                torque = np.asarray(controller(obs), dtype=float)
            applied = torque
            bad = engine.step(torque)
            if bad is None:  # the reference reports nothing; NaNs are caught by the monitor
                bad = np.zeros(0, dtype=np.intp)
        if observer is not None:
            observer(step, obs, np.asarray(applied), engine)
        if at_record:  # what acted: clipped and ankle-gated where the engine says so
            rec.torque.append(_scatter(n, obs_ids, getattr(engine, "last_applied", applied)))
        if len(bad):
            gids = engine.ids[bad]
            for g in gids:
                reasons[int(g)] = getattr(engine, "reason", {}).get(int(g), "diverged")
            monitor.fail(gids, "diverged", engine.t)
            keep = np.ones(engine.active, dtype=bool)
            keep[bad] = False
            drop(keep)
        tick += engine.active if count_sim_steps else 1
        if progress is not None and tick >= (1000 * engine.n if count_sim_steps else 1000):
            progress(tick)
            tick = 0
    if progress is not None and tick:
        progress(tick)
    if rec is not None and len(rec.torque) < len(rec.t):
        rec.torque.append(np.full((n, 6), np.nan))
    return SimResult(monitor.result(seconds), rec, reasons, seconds)
