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
the same local times as in a batch of its own. Between two refills the engine runs one
compiled call (:meth:`~biped_mj.physics.mujoco_engine.MujocoEngine.run_checked`) with the
success test inside (:func:`biped_mj.physics.kernels.success.judge`, every 1 ms of each
simulation's clock): it returns at the first check where a simulation failed, ended or
diverged, or at a discrete controller's next control step, and Python refills the freed slots
at that step, as the former one-step loop did (records and step counts identical).

**Batch independence.** Every configuration's run is that of a batch of its own to the limit
the engine already has: MuJoCo's simulations in a ``Batch`` are independent and the per-row
compiled arithmetic is row-wise (a CPG sweep's records equal :func:`simulate`'s bit for bit;
``tests/test_fused_step.py``). The network pipelines run torch's float32 arithmetic on one
thread in MKL's reproducible mode (docs/architecture.md, "Determinism"). Their rows then agree
bit for bit in every batch of two or more rows. A batch of one row rounds differently, and so
does MKL without that mode on some CPUs. Measured with a 1-row against a 3-row chunking of
:func:`simulate`: mean speeds move by up to 5e-4 m/s over 2 s for NN + PID, and by 1e-6 m/s for
the torque network. A marginal configuration's verdict can flip. ``mj_setConst`` on
per-simulation masses may also round with the batch's make-up.

Controllers: a physics-rate controller is stepped by the engine; a CPG takes new rows by
:meth:`~biped_mj.control.cpg.CPG.extend`. A discrete controller (the network pipelines, the
PID) is made per refill by the factory and run in :class:`ControllerGroups`, each group seeing
its own rows and its own time; groups whose controllers can share one batched step
(``call_together``, the torque network's) are stepped together.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from biped_mj.errors import BipedError
from biped_mj.experiments.simulate import check_every_steps
from biped_mj.experiments.success import SuccessCriteria, SuccessMonitor
from biped_mj.physics.config import PhysicsMode, RunConfig, config_torque_limits
from biped_mj.physics.fused_step import DIVERGED, OVER, RUNNING, Checks
from biped_mj.physics.observation import Observation
from biped_mj.physics.params import BodyParams, Options, initial_q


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
        ctrls = [g[0] for g in self.groups]
        if len(ctrls) > 1 and hasattr(ctrls[0], "call_together") and all(
                ctrls[0].joins(c) for c in ctrls[1:]):  # fmt: skip
            # one network step for all groups (their clocks do not enter the inputs)
            return np.asarray(type(ctrls[0]).call_together(ctrls, obs), dtype=float)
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
    physics: PhysicsMode | None = None,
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
    physics = physics or PhysicsMode()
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
    # each simulation's own clock (s) is the engine's ``clock``: accumulated step by step as
    # the engine's own clock is, so that its times are those of a batch of its own to the bit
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
    judged = False  # whether the compiled loop has run the check of this step already

    def checks() -> Checks:
        return Checks(step, check_every, first_end, nsteps, slot_start, slot_cfg,
                      monitor.kernel_state())  # fmt: skip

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
            judged = False
        at_check = step % check_every == 0
        if at_check or step >= first_end:
            if not judged:  # the first step, or after idling: the check from here
                eng.check(checks(), np.arange(eng.active), at_check)
            over = eng.status == OVER  # failed the success test, or reached ``seconds``
            if over.any():
                pending.extend(int(i) for i in slot_cfg[eng.ids[over]])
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
                if physics_rate:
                    ctrl.extend(controller_factory(nc))
                else:
                    ctrl.add(nc, step * dt)
                torque = np.concatenate([torque, np.zeros((len(new_slots), 6))])
                # a new simulation is checked at its start, as in a batch of its own; as
                # before, that verdict is recorded but does not stop it (it cannot fail there)
                new_rows = np.arange(eng.active - len(new_slots), eng.active)
                eng.check(checks(), new_rows)
                eng.status[new_rows] = RUNNING
            first_end = int(slot_start[eng.ids].min()) + nsteps if eng.active else 0
            if eng.active == 0:
                continue
        # one compiled call up to the next control step (a discrete controller holds its
        # torque until then) or progress report, or the first check at which a simulation
        # fails, ends or has diverged: then the slots are refilled here, at that step
        until = (step // 1000 + 1) * 1000
        if not physics_rate:
            if step % every_ctrl == 0:
                torque = np.asarray(ctrl(_with_t(eng.observe(), step * dt)), dtype=float)
            until = min(until, (step // every_ctrl + 1) * every_ctrl)
        if physics_rate:
            step = eng.run_checked(checks(), until, cpg=ctrl)
        else:
            step = eng.run_checked(checks(), until, torque=torque)
        judged = True
        sim_steps += eng.sim_steps
        if step % 1000 == 0:
            report()
        bad = eng.status == DIVERGED
        if bad.any():
            # in the order they diverged (each clock stopped at its simulation's last step)
            rows = np.flatnonzero(bad)
            rows = rows[np.argsort(eng.clock[eng.ids[rows]], kind="stable")]
            gids = slot_cfg[eng.ids[rows]]
            monitor.fail(gids, "diverged", eng.clock[eng.ids[rows]])
            pending.extend(int(i) for i in gids)
            drop(~bad)
    flush(force=True)
    report()
    return monitor.result(seconds).to_records(), sim_steps


def _with_t(obs: Observation, t: float) -> Observation:
    """The observation at global time ``t`` (groups subtract their own start)."""
    return obs.rows(slice(None), t)
