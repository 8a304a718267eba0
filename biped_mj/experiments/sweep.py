"""A sweep that keeps its batch full: when a simulation falls, its slot takes the next
configuration from the queue.

:func:`simulate` steps one batch of configurations to the end; its falls leave holes (early
exit), so a grid sweep spends its last seconds on a shrinking batch whose per-step Python cost
no longer shrinks. :func:`sweep` steps ``slots`` simulations in lockstep over a queue of any
length: every simulation that fails the success test, diverges, or reaches ``seconds`` frees
its slot, and the slot restarts at the paper's initial state with the next configuration
(:meth:`~biped_mj.physics.mujoco_engine.MujocoEngine.restart`). Each simulation keeps its
own clock (``t`` since its start); slots are refilled only at a success-check step, and for a
discrete controller only at a control step, so every simulation is checked and controlled at
the same local times as in a batch of its own.

**Batch independence.** Every configuration's run is that of a batch of its own to the limit
the engine already has: MuJoCo's simulations in a ``Batch`` are independent and the per-row
NumPy arithmetic is row-wise (a CPG sweep's records equal :func:`simulate`'s to ~1e-15;
``tests/test_sweep.py``), but torch's float32 network arithmetic rounds differently with the
number of rows, in a sweep as between two chunkings of :func:`simulate` (measured: mean speeds
move by up to 5e-4 m/s over 2 s for NN + PID, 1e-6 for the torque network; a marginal
configuration's verdict can flip), and ``mj_setConst`` on per-simulation masses may round
with the batch's make-up.

Controllers: a physics-rate controller is stepped by the engine; a CPG takes new rows by
:meth:`~biped_mj.control.cpg.CPG.extend`. A discrete controller (the network pipelines, the
PID) is made per refill by the factory and run in :class:`ControllerGroups`, each group seeing
its own rows and its own time.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from biped_mj.errors import BipedError
from biped_mj.experiments.simulate import check_every_steps, terrain_under
from biped_mj.experiments.success import SuccessCriteria, SuccessMonitor
from biped_mj.physics.config import Physics, RunConfig, config_torque_limits
from biped_mj.physics.observation import Observation
from biped_mj.physics.params import BodyParams, Options, initial_q
from biped_mj.physics.step_kernel import advance_clock


class ControllerGroups:
    """Discrete controllers made for successive refills, run side by side.

    Group ``g`` drives a contiguous block of the active rows (the engine appends refilled slots
    after the active ones and drops rows in order, so blocks stay contiguous) and sees the
    time since its own start.
    """

    def __init__(self, factory: Callable[[list[RunConfig]], Any]) -> None:
        self.factory = factory
        self.groups: list[list[Any]] = []  # [controller, rows, t0 (s)]
        self.control_dt: float | None = None

    def add(self, configs: list[RunConfig], t0: float) -> None:
        ctrl = self.factory(configs)
        dt = float(ctrl.control_dt)
        if self.control_dt is not None and abs(dt - self.control_dt) > 1e-12:
            raise BipedError(f"controllers of one sweep must share control_dt, got {dt} and "
                             f"{self.control_dt}")  # fmt: skip
        self.control_dt = dt
        self.groups.append([ctrl, len(configs), t0])

    def __call__(self, obs: Observation) -> np.ndarray:
        out, r = [], 0
        for ctrl, k, t0 in self.groups:
            sub = obs.rows(slice(r, r + k), round(obs.t - t0, 12))
            out.append(np.asarray(ctrl(sub), dtype=float))
            r += k
        return np.concatenate(out) if out else np.zeros((0, 6))

    def select(self, keep: np.ndarray) -> None:
        keep = np.asarray(keep)
        if keep.dtype != bool:
            mask = np.zeros(sum(g[1] for g in self.groups), dtype=bool)
            mask[keep] = True
            keep = mask
        r, groups = 0, []
        for g in self.groups:
            ctrl, k, _ = g
            sub = keep[r : r + k]
            r += k
            if not sub.any():
                continue
            if not sub.all():
                if hasattr(ctrl, "select"):  # a stateless controller has nothing to drop
                    ctrl.select(sub)
                g[1] = int(sub.sum())
            groups.append(g)
        self.groups = groups


def sweep(
    configs: Sequence[RunConfig],
    controller_factory: Callable[[list[RunConfig]], Any],
    seconds: float = 10.0,
    slots: int = 640,
    body: BodyParams | None = None,
    options: Options | None = None,
    criteria: SuccessCriteria | None = None,
    physics: Physics | None = None,
    nthread: int = 0,
    done: Callable[[list[int], list[dict[str, Any]]], None] | None = None,
    progress: Callable[[int], None] | None = None,
    flush_every: int = 64,
) -> tuple[list[dict[str, Any]], int]:
    """Judge every configuration with the MuJoCo engine, ``slots`` simulations at a time.

    Args:
        configs: the queue, run in order.
        controller_factory: ``configs -> controller`` (as for :func:`run_grid`).
        seconds: simulated time per configuration (s).
        slots: simulations stepped in lockstep.
        body, options, criteria: the model and the success test.
        physics: integrator and physics step (default: the exact mode).
        nthread: MuJoCo threads (0 = all cores).
        done: called with (indices, records) of finished configurations, at least every
            ``flush_every`` of them and at the end (e.g. to save a resume file).
        progress: called with a number of simulated steps (steps x simulations).

    Returns:
        (records, simulated steps): one success record per configuration, in the queue's
        order (the keys of :meth:`SuccessResult.to_records`), and the number of
        simulation-steps actually stepped.
    """
    from biped_mj.physics.mujoco_engine import MujocoEngine

    configs = list(configs)
    if not configs:
        raise BipedError("no configurations to run")
    if int(slots) != slots or slots < 1:
        raise BipedError(f"slots must be an integer >= 1, got {slots!r}")
    physics = physics or Physics()
    body, options = body or BodyParams(), options or Options()
    dt = physics.dt
    nsteps = int(round(seconds / dt))
    check_every = check_every_steps(dt)
    nslot = min(int(slots), len(configs))
    queue = deque(range(len(configs)))
    first = [queue.popleft() for _ in range(nslot)]
    cf = [configs[i] for i in first]
    eng = MujocoEngine(
        nslot, body, options,
        ramp_deg=np.array([c.ramp_deg for c in cf]),
        terrains=[c.terrain for c in cf],
        mass_scale=np.array([c.mass_scale for c in cf]),
        torque_limit=config_torque_limits(cf),
        dt=dt, integrator=physics.integrator, nthread=nthread,
        per_sim_masses=any(c.mass_scale != 1.0 for c in configs),
        rough=any(not c.terrain.flat for c in configs),
    )  # fmt: skip
    slot_cfg = np.array(first, dtype=np.intp)  # configuration index of each slot
    slot_start = np.zeros(nslot, dtype=np.int64)  # global step at which each slot started
    # each simulation's own clock (s), accumulated step by step as the engine's own clock is,
    # so that its times are those of a batch of its own to the last bit
    slot_t = np.zeros(nslot)
    probe = controller_factory(cf)
    physics_rate = getattr(probe, "physics_rate", False)
    if physics_rate:
        if not hasattr(probe, "extend"):
            raise BipedError("a physics-rate controller must support extend() to refill a sweep")
        ctrl: Any = probe
        every_ctrl = 1
    else:
        ctrl = ControllerGroups(controller_factory)
        ctrl.groups.append([probe, nslot, 0.0])
        ctrl.control_dt = float(probe.control_dt)
        every_ctrl = max(1, int(round(ctrl.control_dt / dt)))
    refill_every = int(np.lcm(check_every, every_ctrl))
    x1_start = float(initial_q()[0])
    monitor = SuccessMonitor(len(configs), criteria or SuccessCriteria(), x1_start=x1_start)
    sim_steps = 0
    torque = np.zeros((nslot, 6))
    step = 0
    pending: list[int] = []
    first_end = nsteps  # the earliest step at which an active simulation reaches ``seconds``

    def flush(force: bool = False) -> None:
        if done is None or not pending or (len(pending) < flush_every and not force):
            return
        res = monitor.result(seconds).to_records()
        done(list(pending), [res[i] for i in pending])
        pending.clear()

    def drop(keep: np.ndarray) -> None:
        nonlocal torque
        eng.select(keep)
        ctrl.select(keep)
        torque = torque[keep]

    if progress is not None:
        last = [0]

        def report() -> None:
            progress(sim_steps - last[0])
            last[0] = sim_steps
    else:

        def report() -> None:
            pass

    while True:
        if eng.active == 0:
            if not queue:
                break
            step = -(-step // refill_every) * refill_every  # idle until the next refill step
        ids = eng.ids
        at_check = step % check_every == 0
        if at_check or step >= first_end:
            ending = step - slot_start[ids] >= nsteps
            obs = eng.observe()
            rows = slice(None) if at_check else ending
            cfg_ids = slot_cfg[ids]
            failed = monitor.update(
                slot_t[ids][rows], obs.q[rows, :2], obs.feet[rows],
                terrain_under(eng, obs.q[:, 0])[rows], terrain_under(eng, obs.feet[:, :, 0])[rows],
                obs.contact[rows], velocity_max=np.abs(obs.qd).max(axis=1)[rows],
                ids=cfg_ids[rows])  # fmt: skip
            over = failed[cfg_ids] | ending
            if over.any():
                pending.extend(int(i) for i in cfg_ids[over])
                drop(~over)
                flush()
            free = nslot - eng.active
            if free and queue and step % refill_every == 0:
                busy = np.zeros(nslot, dtype=bool)
                busy[eng.ids] = True
                new_slots = np.flatnonzero(~busy)[: min(free, len(queue))]
                new_cfg = [queue.popleft() for _ in range(len(new_slots))]
                nc = [configs[i] for i in new_cfg]
                eng.restart(new_slots, np.array([c.ramp_deg for c in nc]),
                            np.array([c.mass_scale for c in nc]),
                            config_torque_limits(nc), [c.terrain for c in nc])
                slot_cfg[new_slots] = new_cfg
                slot_start[new_slots] = step
                slot_t[new_slots] = 0.0
                if physics_rate:
                    ctrl.extend(controller_factory(nc))
                else:
                    ctrl.add(nc, step * dt)
                torque = np.concatenate([torque, np.zeros((len(new_slots), 6))])
                # a new simulation is checked at its start, as in a batch of its own
                obs = eng.observe()
                new_rows = slice(eng.active - len(new_slots), None)
                monitor.update(0.0, obs.q[new_rows, :2], obs.feet[new_rows],
                               terrain_under(eng, obs.q[:, 0])[new_rows],
                               terrain_under(eng, obs.feet[:, :, 0])[new_rows],
                               obs.contact[new_rows],
                               velocity_max=np.abs(obs.qd).max(axis=1)[new_rows],
                               ids=np.asarray(new_cfg))  # fmt: skip
            first_end = int(slot_start[eng.ids].min()) + nsteps if eng.active else 0
            if eng.active == 0:
                continue
        if physics_rate:
            eng.step_cpg(ctrl)
            bad = eng.last_bad
        else:
            if step % every_ctrl == 0:
                torque = np.asarray(ctrl(_with_t(eng.observe(), step * dt)), dtype=float)
            bad = eng.step(torque)
        sim_steps += eng.active
        advance_clock(slot_t, eng.ids, dt)
        if step % 1000 == 0:
            report()
        if len(bad):
            gids = slot_cfg[eng.ids[bad]]
            t_bad = slot_t[eng.ids[bad]]
            monitor.fail(gids, "diverged", t_bad)
            pending.extend(int(i) for i in gids)
            keep = np.ones(eng.active, dtype=bool)
            keep[bad] = False
            drop(keep)
        step += 1
    flush(force=True)
    report()
    return monitor.result(seconds).to_records(), sim_steps


def _with_t(obs: Observation, t: float) -> Observation:
    """The observation at global time ``t`` (groups subtract their own start)."""
    return obs.rows(slice(None), t)
