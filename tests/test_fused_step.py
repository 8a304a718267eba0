"""The compiled step loop (biped_mj.physics.fused_step) against the former one-step loop.

The former loop, rebuilt here from its pieces, is per physics step: the compiled ``prepare``,
``CPG.step``, the compiled ``apply_torques``, then ``mujoco.batch.Batch.step`` and its warning
counters. The fused loop must give the same bits (``np.array_equal`` on the whole state rows,
the anchors, the CPG's neurons, the applied torques and the clocks) for any stretch length,
any thread count and any packing of simulations into batches, through ramps, mass scales,
torque limits, rough terrain, rows out of order, refilled slots and a diverging simulation.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from biped_mj.control.cpg import CPG
from biped_mj.experiments.grid import cpg_factory
from biped_mj.experiments.simulate import ConstantController, simulate
from biped_mj.experiments.sweep import sweep
from biped_mj.physics import step_kernel
from biped_mj.physics.config import PhysicsMode, RunConfig, make_engine
from biped_mj.physics.mujoco_engine import MujocoEngine
from biped_mj.physics.terrain import Terrain

N = 70  # two blocks of rows, the second one partial


def legacy_step(eng: MujocoEngine, cpg: CPG | None = None, torque=None) -> np.ndarray:
    """One physics step as the engine made it before the fused loop; returns the local
    indices of the simulations whose warning counters rose."""
    k = len(eng.ids)
    eng._prepare()
    if cpg is not None:
        torque = cpg.step(eng._theta_mid, eng._omega_shank, eng._fg_mid, eng.dt)
    applied = np.empty((k, 6))
    step_kernel.apply_torques(eng.ids, torque, eng.torque_limit, eng._clip,
                              eng.options.ankle_flight == "removed", eng._fg_mid, eng.ctrl,
                              applied)  # fmt: skip
    eng.batch.step(None if k == eng.n else np.sort(eng.ids))
    eng.t += eng.dt
    eng.clock[eng.ids] += eng.dt
    eng._cache = None
    eng.last_applied = applied
    return np.flatnonzero((eng.batch.warning[eng.ids, :, 1] != 0).any(axis=1))


def make(nthread: int = 1, n: int = N, dt: float = 1e-4, integrator: str = "RK4"):
    """An engine with every per-simulation setting varied, and its CPG."""
    terrains = [Terrain(0.02 * (i % 3), i) for i in range(n)]
    eng = MujocoEngine(n, ramp_deg=np.linspace(-4, 4, n), mass_scale=np.linspace(0.8, 1.3, n),
                       torque_limit=np.where(np.arange(n) % 2, 25.0, np.inf), terrains=terrains,
                       nthread=nthread, dt=dt, integrator=integrator)  # fmt: skip
    cpg = CPG(n=n, u0=np.linspace(2.0, 10.0, n))
    return eng, cpg


def assert_same(a: MujocoEngine, b: MujocoEngine, ca: CPG | None = None, cb: CPG | None = None):
    assert np.array_equal(a.batch.state, b.batch.state)
    assert np.array_equal(a.anchor, b.anchor)
    assert np.array_equal(a.batch.warning, b.batch.warning)
    assert np.array_equal(a.ids, b.ids) and a.t == b.t
    assert np.array_equal(a.clock, b.clock)
    if ca is not None:
        assert np.array_equal(ca.u, cb.u) and np.array_equal(ca.v, cb.v)


ORDER = np.random.default_rng(1).permutation(N)[:60]  # out of order, some slots inactive


@pytest.mark.parametrize("nstep", [1, 7, 3000])
def test_fused_cpg_equals_the_one_step_loop(nstep):
    (a, ca), (b, cb) = make(), make()
    for e, c in ((a, ca), (b, cb)):
        e.select(ORDER)
        c.select(ORDER)
    for _ in range(3000):  # 0.3 s
        assert len(legacy_step(a, ca)) == 0
    done = 0
    while done < 3000:
        m = min(nstep, 3000 - done)
        assert len(b.run_cpg(cb, m)) == 0
        done += m
    assert_same(a, b, ca, cb)
    assert b.sim_steps == 60 * m  # the last call's steps x simulations
    assert np.ptp(a.qpos[ORDER, 0]) > 0.05  # the simulations went their own ways


def test_fused_held_torques_equal_the_one_step_loop():
    (a, _), (b, _) = make(), make()
    tr = np.random.default_rng(2).normal(0.0, 30.0, (N, 6))  # some above the limit of 25
    for _ in range(30):  # the torque held over 100 steps, as a network at 100 Hz
        for _step in range(100):
            legacy_step(a, torque=tr)
        b.run_torque(tr, 100)
        np.testing.assert_array_equal(a.last_applied, b.last_applied)
        tr = np.roll(tr, 1, axis=0)
    assert_same(a, b)
    assert np.abs(b.last_applied[1::2]).max() <= 25.0 < np.abs(b.last_applied[::2]).max()


def test_the_loop_steps_without_stage_timers_and_restores_the_callback():
    """The loop's steps leave the stage timers of its scratch mjData at zero duration, where
    a plain mj_step under the bindings' callback times them. The callback is back after the
    call, and after nested switches. (The same bits with timers on: the tests above.)"""
    import mujoco

    from biped_mj.physics import fused_step

    before = fused_step.time_callback()
    assert before is not None  # the bindings install one; else this test shows nothing
    eng, cpg = make(n=8)
    eng.run_cpg(cpg, 20)
    step_timer = int(mujoco.mjtTimer.mjTIMER_STEP)
    scratch = eng._workers.data[0]
    assert scratch.timer[step_timer].number > 0  # steps are counted, not timed
    assert scratch.timer[step_timer].duration == 0.0
    assert fused_step.time_callback() == before
    mujoco.mj_step(eng._workers.models[0], scratch)
    assert scratch.timer[step_timer].duration > 0.0
    with fused_step.stage_timers_off():
        with fused_step.stage_timers_off():
            assert fused_step.time_callback() is None
        assert fused_step.time_callback() is None
    assert fused_step.time_callback() == before


def test_rows_that_differ_beyond_what_a_step_changes_take_the_whole_state():
    """The loop copies into its scratch mjData only what a step changes (and the controls)
    while every row has the same applied forces and mocap orientations; a row with its own
    (an applied force here, in both halves of the block loop's rows) makes its worker load
    whole rows again, as Batch.step: same bits either way, and after it the copy again."""
    (a, ca), (b, cb) = make(nthread=2), make(nthread=2)
    for e in (a, b):
        e.batch.bind("xfrc_applied")[[4, 66], 1, 0] = [3.0, -2.0]  # N on body 1
        e.batch.bind("qfrc_applied")[10, 0] = -0.0  # the same value, another bit pattern
    for _ in range(300):
        legacy_step(a, ca)
    b.run_cpg(cb, 300)
    assert_same(a, b, ca, cb)
    for e in (a, b):
        e.batch.bind("xfrc_applied")[:] = 0.0
        e.batch.bind("qfrc_applied")[:] = 0.0
    for _ in range(100):
        legacy_step(a, ca)
    b.run_cpg(cb, 100)
    assert_same(a, b, ca, cb)


def test_restarted_slots_and_snapshots_follow():
    """New gravity, masses, limits and terrain for refilled slots (the per-worker model takes
    each simulation's fields) and a state written by restore / set_generalized."""
    (a, ca), (b, cb) = make(), make()
    for _ in range(500):
        legacy_step(a, ca)
    b.run_cpg(cb, 500)
    slots = np.array([5, 40, 69])
    for e, c in ((a, ca), (b, cb)):
        e.select(np.setdiff1d(np.arange(N), slots)[::-1])
        c.select(np.setdiff1d(np.arange(N), slots)[::-1])
        e.restart(slots, np.array([6.0, -7.0, 0.5]), np.array([1.25, 0.85, 1.0]),
                  np.array([np.inf, 10.0, 30.0]),
                  [Terrain(0.03, 9), Terrain(), Terrain(0.01, 2)])  # fmt: skip
        c.extend(CPG(n=3, u0=np.array([4.0, 8.0, 6.0])))
    for _ in range(700):
        legacy_step(a, ca)
    b.run_cpg(cb, 700)
    assert_same(a, b, ca, cb)
    snap, q, qd = b.snapshot(), *b.generalized()
    for e in (a, b):
        e.restore(snap)
        e.set_generalized(q + 0.01, qd)
    c2a, c2b = CPG(n=N), CPG(n=N)
    for _ in range(300):
        legacy_step(a, c2a)
    b.run_cpg(c2b, 300)
    assert_same(a, b, c2a, c2b)


def test_a_diverging_simulation_stops_alone():
    (a, ca), (b, cb) = make(), make()
    for e in (a, b):
        e.qvel[3, 2] = 1e30  # MuJoCo warns, as the former loop saw
    bad_a = legacy_step(a, ca)
    a.diverged[a.ids[bad_a]] = True
    keep = np.setdiff1d(np.arange(N), a.ids[bad_a])
    a.select(keep)
    ca.select(keep)
    for _ in range(199):
        legacy_step(a, ca)
    bad_b = b.run_cpg(cb, 200)
    np.testing.assert_array_equal(bad_a, [3])
    np.testing.assert_array_equal(bad_b, [3])
    assert b.diverged[3] and b.reason[3] == "MuJoCo warning"
    assert np.array_equal(a.batch.state[keep], b.batch.state[keep])
    assert np.array_equal(a.batch.state[3], b.batch.state[3])  # stepped once, then left
    assert np.array_equal(a.batch.warning, b.batch.warning)
    assert np.array_equal(ca.u, cb.u[keep])
    assert b.clock[3] == b.dt and len(b.run_cpg(cb, 5)) == 0  # not stepped again


@pytest.mark.parametrize("integrator, dt", [("RK4", 1e-4), ("implicitfast", 5e-4)])
def test_thread_count_changes_nothing(integrator, dt):
    runs = []
    for nthread in (1, 2, 3):
        eng, cpg = make(nthread, n=150, dt=dt, integrator=integrator)
        eng.select(np.random.default_rng(3).permutation(150)[:140])
        cpg.select(np.random.default_rng(3).permutation(150)[:140])
        eng.run_cpg(cpg, 400)
        runs.append((eng, cpg))
    for eng, cpg in runs[1:]:
        assert_same(runs[0][0], eng, runs[0][1], cpg)


def test_packing_into_batches_changes_nothing():
    """A simulation's bits do not depend on its batch-mates (their number, order, settings)."""
    eng, cpg = make()
    eng.run_cpg(cpg, 1000)
    for rows in (np.array([17]), np.array([60, 17, 3])):
        terrains = [Terrain(0.02 * (i % 3), i) for i in rows]
        sub = MujocoEngine(len(rows), ramp_deg=eng.ramp_deg[rows],
                           mass_scale=eng.mass_scale[rows], torque_limit=eng.torque_limit[rows],
                           terrains=terrains, nthread=1)  # fmt: skip
        sub_cpg = CPG(n=len(rows), u0=np.linspace(2.0, 10.0, N)[rows])
        sub.run_cpg(sub_cpg, 1000)
        assert np.array_equal(sub.batch.state, eng.batch.state[rows])
        assert np.array_equal(sub_cpg.u, cpg.u[rows])


MIXED = [RunConfig(u0=4.5), RunConfig(u0=2.0, ramp_deg=5.0), RunConfig(u0=6.0, ramp_deg=-3.0),
         RunConfig(u0=4.0, roughness=0.02), RunConfig(u0=5.0, mass_scale=1.2),
         RunConfig(u0=9.0, ramp_deg=7.0), RunConfig(u0=4.5, torque_limit=20.0),
         RunConfig(u0=1.0), RunConfig(u0=11.0, ramp_deg=-8.0)]  # fmt: skip


@pytest.mark.parametrize("nthread", [1, 2])
@pytest.mark.parametrize("controller", ["cpg", "constant"])
def test_sweep_verdicts_equal_batches_of_their_own_to_the_bit(controller, nthread):
    """The sweep (checks in the compiled loop, slots refilled) against simulate() of one
    batch (the one-step API): every record the same bits, as its own clock runs alike."""
    phys = PhysicsMode.named("fast")
    if controller == "cpg":
        factory = cpg_factory()
    else:
        def factory(cfgs):
            return ConstantController(np.array([10.0, -10.0, 5.0, -5.0, 3.0, 0.0]))
    eng = make_engine("mujoco", MIXED, None, None, phys.dt, integrator=phys.integrator)
    want = simulate(eng, factory(MIXED), 2.0).success.to_records()
    got, steps = sweep(MIXED, factory, 2.0, slots=3, physics=phys, nthread=nthread)
    assert json.dumps(got) == json.dumps(want)  # floats by their exact repr, NaN included
    reasons = {r["reason"] for r in got}
    assert "ok" in reasons or controller == "constant"
    assert len(reasons) > 1 or controller == "constant"
    assert 0 < steps < len(MIXED) * 4000
