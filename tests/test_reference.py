"""Physics checks of the NumPy reference (and the same invariants of the MuJoCo engine).

Invariants of docs/model.md's equations that hold whatever the parameters:

* with every dissipative and ground gain at 0 and no torque, the total energy is conserved;
* the joint constraints hold (Baumgarte stabilisation keeps them, and drift appears without it);
* the joint forces are internal: in flight the centre of mass falls with the (tilted) gravity
  g (-sin r, -cos r), and with ground forces it gets their sum / total mass on top;
* simulations of a batch are independent of one another (also when one of them is NaN).

Measured values (this machine, numpy 2, mujoco 4.0.1) are in the comments beside each
tolerance. The whole file runs in about 15 s on one core.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from biped_mj.control.cpg import CPG
from biped_mj.experiments.simulate import ConstantController, simulate
from biped_mj.physics.config import RunConfig, make_engine
from biped_mj.physics.geometry import q_to_x
from biped_mj.physics.mujoco_engine import MujocoEngine
from biped_mj.physics.params import BodyParams, Options, initial_q
from biped_mj.physics.reference import ReferenceEngine, gravity_components

#: every dissipative term, the knee stop and the ground off: a conservative free fall
FREE = BodyParams(b1=0.0, b2=0.0, bk=0.0, kk=0.0, kg=0.0, bg=0.0)
#: nonzero initial rates [x1', x2', theta1'..theta4'] (m/s, rad/s)
QD0 = np.array([0.3, 0.5, 2.0, -1.5, 1.0, -2.0])
STEPS_03 = 3000  # 0.3 s at dt = 1e-4 s
#: Relative energy drift max_t |E(t) - E(0)| / |E(0)| over 0.3 s of free fall. Measured: 1.8e-14
#: (reference) and 6.2e-15 (MuJoCo) for QD0 and three random rate vectors: rounding level (the RK4
#: truncation error at dt = 1e-4 is far below it). The issue's bound is 1e-6; 1e-13 is a few
#: times the measured value.
ENERGY_TOL = 1e-13


def engine(kind: str, n: int = 1, **kw):
    if kind == "mujoco":
        return MujocoEngine(n, nthread=1, **kw)
    return ReferenceEngine(n, **kw)


def masses(body: BodyParams) -> np.ndarray:
    """Masses of the hip, thighs and shanks in the order of their x, y in the maximal coords."""
    return np.array([body.M, body.m1, body.m1, body.m2, body.m2])


POS = [(0, 1), (2, 3), (5, 6), (8, 9), (11, 12)]  # (x, y) of hip, thighs, shanks


def com(x: np.ndarray, body: BodyParams) -> np.ndarray:
    """Centre of mass (..., 2) of maximal coordinates x (..., 14)."""
    m = masses(body)
    return sum(mi * x[..., list(p)] for mi, p in zip(m, POS, strict=True)) / m.sum()


def test_gravity_components():
    gx, gy = gravity_components(np.array([0.0, 30.0, -90.0]), 9.8)
    np.testing.assert_allclose(gx, [0.0, -4.9, 9.8], atol=1e-12)
    np.testing.assert_allclose(gy, [-9.8, -9.8 * math.sqrt(3) / 2, 0.0], atol=1e-12)


# ----------------------------------------------------------------------------- energy


@pytest.fixture(scope="module")
def free_fall_reference():
    """0.3 s of conservative free fall in the reference: (energies every 10 steps, max |c|)."""
    e = ReferenceEngine(1, body=FREE)
    e.reset(initial_q(), QD0)
    energies, cmax = [e.energy()[0]], 0.0
    for i in range(STEPS_03):
        e.step(np.zeros((1, 6)))
        if i % 10 == 9:
            energies.append(e.energy()[0])
            cmax = max(cmax, float(np.abs(e.constraint_error()).max()))
    assert np.isclose(e.t, 0.3)
    return np.array(energies), cmax, e


def relative_drift(energies: np.ndarray) -> float:
    return float(np.max(np.abs(energies - energies[0])) / abs(energies[0]))


def test_energy_conserved_reference(free_fall_reference):
    energies, _, e = free_fall_reference
    assert relative_drift(energies) < ENERGY_TOL  # measured 1.8e-14
    # the fall really happened: the hip moved and the limbs swung
    assert e.x[0, 1] < 0.9 and np.all(np.isfinite(e.x))


def test_energy_conserved_mujoco():
    e = MujocoEngine(1, body=FREE, nthread=1)
    e.reset(initial_q(), QD0)
    energies = [e.energy()[0]]
    for i in range(STEPS_03):
        e.step(np.zeros((1, 6)))
        if i % 10 == 9:
            energies.append(e.energy()[0])
    assert relative_drift(np.array(energies)) < ENERGY_TOL  # measured 3.6e-15
    assert not e.diverged.any()


def test_initial_energy_same_in_both_engines():
    """Same state, same energy: MuJoCo's mj_energyPos/Vel equal the reference's sum."""
    rng = np.random.default_rng(5)
    q = initial_q() + rng.normal(0, 0.2, (3, 6))
    qd = rng.normal(0, 2, (3, 6))
    ref, mj = ReferenceEngine(3), MujocoEngine(3, nthread=1)
    ref.reset(q, qd)
    mj.reset(q, qd)
    np.testing.assert_allclose(mj.energy(), ref.energy(), rtol=1e-12)


def test_energy_decreases_with_damping():
    """Passive terms only dissipate: with b1, b2 on (no stop contact, no ground), E decreases."""
    body = BodyParams(kk=0.0, bk=0.0, kg=0.0, bg=0.0)
    e = ReferenceEngine(1, body=body)
    e.reset(initial_q(), QD0)
    energies = [e.energy()[0]]
    for _ in range(500):
        e.step()
        energies.append(e.energy()[0])
    assert np.all(np.diff(energies) < 1e-9)
    assert energies[0] - energies[-1] > 0.1  # J


# ----------------------------------------------------------------------------- constraints


def test_constraint_error_free_fall(free_fall_reference):
    _, cmax, _ = free_fall_reference
    assert cmax < 1e-9  # measured 5.3e-13 (and 7e-15 without stabilisation: no drift in 0.3 s)


SHORT = 600  # 60 ms: the right foot lands at about 27 ms, then the ground springs act


@pytest.fixture(scope="module")
def cpg_reference_runs():
    """A CPG-driven walk start (u0 = 6, level) in the reference, stabilised and not, 0.3 s.

    Returns {alpha: (max |c| over the run, final |c|, q after SHORT steps)}.
    """
    out = {}
    for alpha in (500.0, 0.0):
        e = ReferenceEngine(1, options=Options(stabilization=alpha))
        c = CPG(n=1, u0=6.0)
        cmax, q_short = 0.0, None
        for i in range(STEPS_03):
            e.step(cpg=c)
            if i % 10 == 9:
                cmax = max(cmax, float(np.abs(e.constraint_error()).max()))
            if i == SHORT - 1:
                q_short = e.observe().q[0].copy()
        out[alpha] = (cmax, float(np.abs(e.constraint_error()).max()), q_short)
    return out


def test_constraint_error_with_and_without_stabilisation(cpg_reference_runs):
    """With contact, knee stop and ankle switching the unstabilised constraints drift.

    Measured over 0.3 s: stabilised max 1.4e-9 m (a transient at a switch at t = 0.217 s that
    the Baumgarte terms then damp), final 1.2e-12 m; unstabilised max = final = 1.6e-7 m, growing.
    """
    stab_max, stab_end, _ = cpg_reference_runs[500.0]
    free_max, free_end, _ = cpg_reference_runs[0.0]
    assert stab_max < 5e-9
    assert stab_end < 1e-10
    assert free_max > 3e-8
    assert free_max > 30 * stab_max and free_end > 1e3 * stab_end


def test_constraint_error_of_initial_state():
    e = ReferenceEngine(2)
    rng = np.random.default_rng(0)
    e.reset(initial_q() + rng.normal(0, 0.3, (2, 6)), rng.normal(0, 1, (2, 6)))
    assert np.abs(e.constraint_error()).max() < 1e-15
    x = e.x.copy()
    x[0, 8] += 1e-3  # move the right shank centre: the right knee x-constraint breaks by 1 mm
    c = e.constraint_error(x)
    assert c[0, 4] == pytest.approx(-1e-3, abs=1e-12)
    assert np.abs(np.delete(c[0], 4)).max() < 1e-15 and np.abs(c[1]).max() < 1e-15


# ----------------------------------------------------------------------------- gravity, ramps

RAMPS = np.array([0.0, 4.2, -7.0, 15.0])


def test_hip_falls_freely_at_t0():
    """At rest in the initial state nothing but gravity acts (feet above ground, knees at 0)."""
    for ramp in RAMPS:
        e = ReferenceEngine(1, ramp_deg=ramp)
        fg, below, _, _ = e.ground_forces(e.x, e.xd)
        assert not below.any() and np.all(fg == 0)
        acc = e.accelerations(e.x, e.xd, np.zeros((1, 6)), fg)[0]
        g = 9.8 * np.array([-math.sin(math.radians(ramp)), -math.cos(math.radians(ramp))])
        if ramp == 0.0:
            np.testing.assert_allclose(acc[:2], [0.0, -9.8], rtol=0, atol=1e-9)
        for p in POS:  # every segment falls with g: the body translates as one
            np.testing.assert_allclose(acc[list(p)], g, rtol=0, atol=1e-9)
        np.testing.assert_allclose(acc[[4, 7, 10, 13]], 0.0, atol=1e-9)


def test_com_acceleration_is_gravity_plus_ground_force_reference():
    """Joint forces and motor torques are internal: m_tot a_com = m_tot g_vec + sum Fg."""
    rng = np.random.default_rng(7)
    n = len(RAMPS)
    e = ReferenceEngine(n, ramp_deg=RAMPS)
    q = initial_q() + rng.normal(0, 0.3, (n, 6))
    e.reset(q, rng.normal(0, 2, (n, 6)))
    tr = rng.normal(0, 50, (n, 6))
    fg = rng.normal(0, 300, (n, 2, 2))
    acc = e.accelerations(e.x, e.xd, tr, fg)
    a_com = com(acc, e.body)
    gx, gy = gravity_components(RAMPS, 9.8)
    want = np.column_stack([gx, gy]) + fg.sum(axis=1) / e.body.total_mass
    np.testing.assert_allclose(a_com, want, rtol=0, atol=1e-9)
    # and they keep the joints together: c'' = 0 (second difference of c along the Taylor
    # expansion x(t +- h) = x +- h x' + h^2/2 x''; truncation ~ h^2 |x''|^2 l, rounding ~ eps / h^2:
    # measured 4e-4 at h = 1e-6 for accelerations up to 2.4e4 rad/s^2)
    e0 = ReferenceEngine(n, ramp_deg=RAMPS, options=Options(stabilization=0))
    e0.reset(q, e.xd[:, [0, 1, 4, 7, 10, 13]])
    acc0 = e0.accelerations(e0.x, e0.xd, tr, fg)
    h = 1e-6
    xp = e0.x + h * e0.xd + 0.5 * h * h * acc0
    xm = e0.x - h * e0.xd + 0.5 * h * h * acc0
    c = e0.constraint_error
    c2 = (c(xp) - 2 * c(e0.x) + c(xm)) / (h * h)
    assert np.abs(acc0).max() > 1e3  # (m/s^2, rad/s^2): not trivially small
    assert np.abs(c2).max() < 1e-7 * np.abs(acc0).max()


@pytest.mark.parametrize("kind", ["reference", "mujoco"])
def test_com_falls_along_tilted_gravity(kind):
    """In flight with torques and spinning limbs the centre of mass follows g (-sin r, -cos r).

    Second differences over 1 ms of the CoM computed from q (so the reference's 1e-13 m joint
    errors show up divided by (1 ms)^2); measured error 6e-8 m/s^2 (reference) and 6e-10 m/s^2
    (MuJoCo); for the hip at rest 3e-10 m/s^2 in both.
    """
    n = len(RAMPS)
    e = engine(kind, n, body=FREE, ramp_deg=RAMPS)
    rng = np.random.default_rng(8)
    e.reset(np.broadcast_to(initial_q(), (n, 6)), QD0 + rng.normal(0, 1, (n, 6)))
    tr = np.broadcast_to([10.0, -10.0, 5.0, -5.0, 20.0, -20.0], (n, 6))
    coms = []
    for step in range(21):
        if step % 10 == 0:
            o = e.observe()
            coms.append(com(q_to_x(o.q, o.qd, e.body)[0], e.body))
        if step < 20:
            e.step(tr)
    a = (coms[2] - 2 * coms[1] + coms[0]) / 1e-3**2
    gx, gy = gravity_components(RAMPS, 9.8)
    np.testing.assert_allclose(a, np.column_stack([gx, gy]), rtol=0, atol=1e-5)
    # at rest the hip itself falls with g (every segment does)
    e = engine(kind, n, ramp_deg=RAMPS)
    hips = []
    for step in range(21):
        if step % 10 == 0:
            hips.append(e.observe().q[:, :2].copy())
        if step < 20:
            e.step(np.zeros((n, 6)))
    a = (hips[2] - 2 * hips[1] + hips[0]) / 1e-3**2
    np.testing.assert_allclose(a, np.column_stack([gx, gy]), rtol=0, atol=1e-5)
    np.testing.assert_allclose(a[0], [0.0, -9.8], atol=1e-5)


# ----------------------------------------------------------------------------- options


def _cpg_run(kind: str, options: Options, steps: int = SHORT) -> np.ndarray:
    e = engine(kind, 1, options=options)
    c = CPG(n=1, u0=6.0, options=options)
    for _ in range(steps):
        e.step_cpg(c)
    return e.observe().q[0]


@pytest.mark.parametrize("kind", ["reference", "mujoco"])
def test_knee_printed_runs(kind, cpg_reference_runs):
    q_printed = _cpg_run(kind, Options(knee="printed"))
    q_spring = cpg_reference_runs[500.0][2] if kind == "reference" else _cpg_run(kind, Options())
    assert np.all(np.isfinite(q_printed))
    assert 1.0 < q_printed[1] < 1.1  # hip still up
    # a different stop, a different motion: the limbs differ by 10-20 mrad (reference) and
    # 27-65 mrad (MuJoCo) after 60 ms
    assert np.abs(q_printed - q_spring)[2:].max() > 1e-3


def test_ground_moment_false_runs_in_reference(cpg_reference_runs):
    q_off = _cpg_run("reference", Options(ground_moment=False))
    q_on = cpg_reference_runs[500.0][2]
    assert np.all(np.isfinite(q_off))
    # the right foot is on the ground from about 27 ms: without its moment the right shank
    # (theta3) turns differently (measured 5.6 mrad after 60 ms)
    assert abs(q_off[4] - q_on[4]) > 1e-3


def test_ground_moment_false_refused_by_mujoco():
    with pytest.raises(ValueError, match="ground_moment"):
        MujocoEngine(1, options=Options(ground_moment=False))
    with pytest.raises(ValueError, match="ground_moment"):
        make_engine("mujoco", [RunConfig()], options=Options(ground_moment=False))


def test_torque_and_cpg_exclusive():
    e = ReferenceEngine(1)
    with pytest.raises(ValueError):
        e.step(torque=np.zeros((1, 6)), cpg=CPG(n=1))


# ----------------------------------------------------------------------------- batches

CONFIGS = [RunConfig(u0=4.0), RunConfig(u0=6.0, ramp_deg=4.2, mass_scale=1.2),
           RunConfig(u0=5.0, ramp_deg=-2.8, roughness=0.02, torque_limit=30.0)]  # fmt: skip
BATCH_STEPS = SHORT


def _cpg_configs(kind: str, configs: list[RunConfig], steps: int = BATCH_STEPS) -> np.ndarray:
    kw = {"nthread": 1} if kind == "mujoco" else {}
    e = make_engine(kind, configs, **kw)
    c = CPG(n=len(configs), u0=np.array([cf.u0 for cf in configs]))
    for _ in range(steps):
        e.step_cpg(c)
    o = e.observe()
    return np.concatenate([o.q, o.qd, c.u, o.ground_force], axis=1)


@pytest.mark.parametrize("kind", ["reference", "mujoco"])
def test_batch_members_equal_single_runs(kind):
    together = _cpg_configs(kind, CONFIGS)
    alone = np.concatenate([_cpg_configs(kind, [c]) for c in CONFIGS])
    # measured: equal to rounding, not bit-for-bit (vectorised NumPy on 3 rows vs 1 rounds
    # differently): max relative difference 1.6e-15 (reference) and 1.5e-15 (MuJoCo)
    np.testing.assert_allclose(together, alone, rtol=1e-12, atol=1e-12)
    assert np.all(np.isfinite(together))
    # the configurations really differ (so the comparison means something)
    assert np.abs(together[0] - together[1]).max() > 1e-3


def test_nan_simulation_does_not_touch_the_others_reference():
    n = 3
    q = np.tile(initial_q(), (n, 1))
    q[1, 3] = np.nan
    u0 = np.array([5.0, 6.0, 7.0])
    e, c = ReferenceEngine(n), CPG(n=n, u0=u0)
    e.reset(q)
    ok, c_ok = ReferenceEngine(n), CPG(n=n, u0=u0)
    for _ in range(BATCH_STEPS):
        e.step(cpg=c)
        ok.step(cpg=c_ok)
    assert np.all(np.isnan(e.x[1]))
    np.testing.assert_array_equal(e.x[[0, 2]], ok.x[[0, 2]])
    np.testing.assert_array_equal(e.xd[[0, 2]], ok.xd[[0, 2]])
    np.testing.assert_array_equal(c.u[[0, 2]], c_ok.u[[0, 2]])


def _simulate_with_nan(kind: str, column: int):
    """simulate() of 3 runs, the middle one starting with q[column] = NaN, and of 3 clean runs."""
    n = 3
    q = np.tile(initial_q(), (n, 1))
    q[1, column] = np.nan
    results = []
    for start in (q, None):
        e = engine(kind, n)
        e.reset(start)
        ctrl = ConstantController([10.0, -10.0, 5.0, -5.0, 0.0, 0.0])
        results.append(simulate(e, ctrl, 0.03, record_every=100))
    bad, good = results
    assert list(bad.success.reason) == [good.success.reason[0], bad.success.reason[1],
                                        good.success.reason[2]]  # fmt: skip
    assert bad.success.reason[1] in ("nonfinite", "diverged")
    qb, qg = bad.recording.arrays()["q"], good.recording.arrays()["q"]
    np.testing.assert_array_equal(qb[:, [0, 2]], qg[:, [0, 2]])
    assert np.all(np.isfinite(qb[:, [0, 2]]))
    assert np.all(np.isnan(qb[-1, 1]))


def test_nan_simulation_dropped_by_simulate_reference():
    """Through the step loop: the NaN run fails "nonfinite", the others are unchanged."""
    _simulate_with_nan("reference", 2)  # theta1 = NaN


@pytest.mark.parametrize(("kind", "column"), [("reference", 0), ("mujoco", 2)])
def test_nan_initial_state_does_not_stop_the_batch(kind, column, capfd):
    """Known issue: a NaN x1 (reference) or any NaN in qpos (MuJoCo: generalized() is a matrix
    product, so one NaN fills the row) at t = 0 makes simulate() raise for all simulations."""
    try:
        _simulate_with_nan(kind, column)
    finally:
        capfd.readouterr()  # MuJoCo prints a warning for the bad one
