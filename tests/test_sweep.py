"""A sweep keeps its batch full (slots refilled from the queue) and judges every configuration
as a batch of its own would (biped_mj.experiments.sweep).

Each case runs the same configurations through :func:`simulate` (one batch, early exit) and
through :func:`sweep` with fewer slots than configurations, so that slots are refilled while
others are mid-walk; falls are forced by zero or constant torques and by hard configurations.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from biped_mj.experiments.grid import SweepSettings, cpg_factory, run_grid
from biped_mj.experiments.simulate import ConstantController, simulate
from biped_mj.experiments.sweep import ControllerGroups, sweep
from biped_mj.physics.config import PhysicsMode, RunConfig, make_engine

KEYS = ("success", "reason", "mean_speed", "min_height", "max_jump", "t_fail")


def reference(cfgs, factory, seconds, physics):
    eng = make_engine("mujoco", cfgs, None, None, physics.dt, integrator=physics.integrator)
    return simulate(eng, factory(cfgs), seconds).success.to_records()


def assert_same(a, b, atol=1e-12):
    assert len(a) == len(b)
    for i, (x, y) in enumerate(zip(a, b, strict=True)):
        assert x["success"] == y["success"] and x["reason"] == y["reason"], (i, x, y)
        for k in ("mean_speed", "min_height", "max_jump", "t_fail"):
            if isinstance(x[k], float) and math.isnan(x[k]):
                assert math.isnan(y[k]), (i, k)
            else:
                assert abs(x[k] - y[k]) <= atol, (i, k, x[k], y[k])


MIXED = [RunConfig(u0=4.5), RunConfig(u0=2.0, ramp_deg=5.0), RunConfig(u0=6.0, ramp_deg=-3.0),
         RunConfig(u0=4.0, roughness=0.02), RunConfig(u0=5.0, mass_scale=1.2),
         RunConfig(u0=9.0, ramp_deg=7.0), RunConfig(u0=4.5, torque_limit=20.0),
         RunConfig(u0=1.0), RunConfig(u0=11.0, ramp_deg=-8.0)]  # fmt: skip


@pytest.mark.parametrize("mode", ["exact", "fast"])
def test_cpg_sweep_equals_batches_of_their_own(mode):
    phys = PhysicsMode.named(mode)
    seconds = 0.6 if mode == "exact" else 3.0
    want = reference(MIXED, cpg_factory(), seconds, phys)
    assert not all(r["success"] for r in want) and any(r["success"] for r in want)
    got, steps = sweep(MIXED, cpg_factory(), seconds, slots=3, physics=phys)
    assert_same(want, got)
    assert 0 < steps <= len(MIXED) * round(seconds / phys.dt)


def test_discrete_controller_groups_refill_with_their_own_clock():
    # constant torques topple some robots early; the refilled groups must see t from 0
    def factory(cfgs):
        return ConstantController(np.array([10.0, -10.0, 5.0, -5.0, 0.0, 0.0]))

    cfgs = [RunConfig(u0=4.5, ramp_deg=r) for r in (-6.0, -2.0, 0.0, 3.0, 6.0)]
    phys = PhysicsMode.named("fast")
    want = reference(cfgs, factory, 1.0, phys)
    got, _ = sweep(cfgs, factory, 1.0, slots=2, physics=phys)
    assert_same(want, got)
    assert any(r["reason"] != "ok" for r in want)


def test_controller_groups_split_rows_and_time():
    seen = []

    class Probe:
        control_dt = 0.01

        def __init__(self, tag):
            self.tag = tag

        def __call__(self, obs):
            seen.append((self.tag, obs.q.shape[0], obs.t))
            return np.full((obs.q.shape[0], 6), float(self.tag))

        def select(self, keep):
            pass

    tags = iter(range(10))
    groups = ControllerGroups(lambda cfgs: Probe(next(tags)))
    groups.add([RunConfig()] * 2, 0.0)
    groups.add([RunConfig()] * 3, 0.25)
    eng = make_engine("mujoco", [RunConfig()] * 5)
    obs = eng.observe()
    from biped_mj.physics.observation import Observation

    out = groups(Observation(0.5, obs.q, obs.qd, obs.feet, obs.feet_vel, obs.ground_force,
                             obs.contact, obs.body))  # fmt: skip
    assert seen == [(0, 2, 0.5), (1, 3, 0.25)]
    np.testing.assert_array_equal(out[:, 0], [0, 0, 1, 1, 1])
    groups.select(np.array([False, False, True, False, True]))
    assert [g[1] for g in groups.groups] == [2]  # the first group is gone, the second kept 2


def test_torque_groups_share_one_network_step():
    """The groups of a sweep's refills that run one torque network are stepped as one batch
    (TorqueNN.call_together): the same torques as their own calls (a lone row to float32
    rounding), one network call instead of one per group."""
    from pathlib import Path

    from biped_mj.control.pipelines import LoadedNet, TorqueNN

    net = LoadedNet.load(Path(__file__).resolve().parent.parent / "checkpoints" / "torque.pt")
    cfgs = [RunConfig(u0=4.0 + 0.5 * i) for i in range(6)]

    def make():
        groups = ControllerGroups(lambda c: TorqueNN(net, c))
        for part, t0 in ((cfgs[:3], 0.0), (cfgs[3:4], 0.25), (cfgs[4:], 0.5)):
            groups.add(part, t0)
        return groups

    merged, separate = make(), make()
    calls = []
    step = net.net.step
    net.net.step = lambda *a, **k: (calls.append(1), step(*a, **k))[1]
    eng = make_engine("mujoco", cfgs)
    try:
        for _ in range(5):
            obs = eng.observe()
            a = merged(obs)
            n = len(calls)
            b = np.concatenate([g[0](obs.rows(slice(r, r + g[1]), obs.t))
                                for g, r in zip(separate.groups, (0, 3, 4), strict=True)])
            assert n == 1 and len(calls) == 4  # one step for three groups, against three
            calls.clear()
            np.testing.assert_array_equal(a[[0, 1, 2, 4, 5]], b[[0, 1, 2, 4, 5]])
            np.testing.assert_allclose(a[3], b[3], rtol=0, atol=1e-3)  # N m, the lone row
            eng.run_torque(a, 100)
    finally:
        net.net.step = step


def test_run_grid_results_do_not_depend_on_slots_or_task_size(tmp_path):
    cfgs = MIXED[:6]
    a = run_grid(cfgs, cpg_factory(), SweepSettings(seconds=0.6, chunk=6), PhysicsMode(),
                 progress=False).rows  # fmt: skip
    b = run_grid(cfgs, cpg_factory(), SweepSettings(seconds=0.6, chunk=2, task_size=4),
                 PhysicsMode(), progress=False, parts_dir=tmp_path / "p").rows  # fmt: skip
    for x, y in zip(a, b, strict=True):
        assert x["success"] == y["success"] and x["reason"] == y["reason"]
        assert abs(x["mean_speed"] - y["mean_speed"]) <= 1e-12
