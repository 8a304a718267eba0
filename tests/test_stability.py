"""Section 4.6 analyses (biped_mj.experiments.stability): ZMP and COG, the return-map code on a
system whose multipliers are known in closed form, and bit-identical snapshot/restore."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from biped_mj.control.pid import pid_settings_from_doc, resolve_pid_settings
from biped_mj.errors import BipedError
from biped_mj.experiments.rollout import RolloutSpec
from biped_mj.experiments.simulate import simulate
from biped_mj.experiments.stability import (
    ClosedLoop,
    CriteriaMeter,
    StabilitySpec,
    biped_system,
    cog_projection,
    collect_sections,
    controller_for,
    decay,
    jacobian,
    settle,
    zmp,
)
from biped_mj.files import read_json
from biped_mj.physics.config import RunConfig, make_engine
from biped_mj.physics.geometry import q_to_x
from biped_mj.physics.params import BodyParams, initial_q
from biped_mj.physics.reference import gravity_components

REPO = Path(__file__).resolve().parents[1]
CKPT = REPO / "checkpoints"


# ----------------------------------------------------------------------------- ZMP, COG


@pytest.mark.parametrize("ramp", [0.0, 5.0, -7.0])
def test_zmp_of_a_static_pose_is_the_cog_projection(ramp):
    body = BodyParams()
    q = np.array([initial_q(), [0.1, 1.0, 1.2, 1.9, 1.4, 1.7]])
    x, _ = q_to_x(q, np.zeros_like(q), body)
    gx, gy = gravity_components(np.full(2, ramp), body.g)
    p, fy = zmp(x, np.zeros_like(x), body, gx, gy)
    np.testing.assert_allclose(p, cog_projection(x, body, gx, gy), rtol=0, atol=1e-12)
    np.testing.assert_allclose(fy, body.total_mass * body.g * math.cos(math.radians(ramp)))
    # a pure acceleration of the whole robot along the ground moves it by -y_c a / g
    acc = np.zeros_like(x)
    acc[:, [0, 2, 5, 8, 11]] = 1.0
    p2, _ = zmp(x, acc, body, np.zeros(2), np.full(2, -body.g))
    yc = (x[:, [1, 3, 6, 9, 12]] @ [body.M, body.m1, body.m1, body.m2, body.m2]) / body.total_mass
    np.testing.assert_allclose(p2 - cog_projection(x, body, 0.0, -body.g), -yc / body.g)


def test_zmp_from_accelerations_agrees_with_the_ground_forces():
    """Along a CPG walk (0.4 s, exact mode) the acceleration ZMP and the ZMP of the external
    forces (ground forces, ankle and hip couples) agree up to the step's discretisation."""
    cfg = RunConfig(u0=4.5)
    eng = make_engine("mujoco", [cfg], dt=1e-4, nthread=1)
    meter = CriteriaMeter(1, BodyParams(), np.zeros(1), 1e-4)
    simulate(eng, controller_for(RolloutSpec(), [cfg]), 0.4, observer=meter)
    agr = meter.agreement()
    assert agr["zmp_vs_forces_m"][0] < 2e-3  # metres, mean over the steps
    assert agr["zmp_vs_cop_m"][0] > 10 * agr["zmp_vs_forces_m"][0]  # the couples matter
    sh = meter.shares()[0]
    assert 0.0 < sh[0] <= 1.0 and np.all((sh >= 0) & (sh <= 1))


# ----------------------------------------------------------------------------- return map


class DrivenOscillator:
    """x'' + 2 zeta w x' + w^2 x = F cos(phi), phi' = W, n rows, RK4. Section: downward zero of
    x' with x > 0; h = (x, x', phi mod 2 pi)."""

    def __init__(self, n: int, w: float, zeta: float, big_w: float, f: float = 1.0,
                 dt: float = 1e-3) -> None:  # fmt: skip
        self.z = np.zeros((n, 3))
        self.w, self.zeta, self.big_w, self.f, self._dt, self._t = w, zeta, big_w, f, dt, 0.0

    n = property(lambda self: len(self.z))
    dt = property(lambda self: self._dt)
    t = property(lambda self: self._t)

    def _rate(self, z):
        x, v, phi = z.T
        a = self.f * np.cos(phi) - 2 * self.zeta * self.w * v - self.w**2 * x
        return np.stack([v, a, np.full_like(x, self.big_w)], axis=1)

    def step(self):
        h, z = self._dt, self.z
        k1 = self._rate(z)
        k2 = self._rate(z + 0.5 * h * k1)
        k3 = self._rate(z + 0.5 * h * k2)
        k4 = self._rate(z + h * k3)
        self.z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        self._t += h

    def section_state(self):
        h = self.z.copy()
        h[:, 2] %= 2 * math.pi  # the drive's phase; the section lies far from the wrap
        return h, self.z[:, 1].copy(), self.z[:, 0] > 0

    def perturb(self, dh):
        self.z = self.z + dh

    def snapshot(self, rows=None):
        idx = slice(None) if rows is None else np.asarray(rows)
        return {"z": self.z[idx].copy(), "t": self._t}

    def restore(self, s):
        self.z, self._t = s["z"].copy(), s["t"]


def _analyse_oscillator(w, zeta, big_w, dt=2e-4):
    """Settle (from the steady response at t = 0, so in a few strides), snapshot."""
    osc = DrivenOscillator(1, w, zeta, big_w, dt=dt)
    resp = 1.0 / complex(w**2 - big_w**2, 2 * zeta * w * big_w)
    osc.z[0] = [resp.real, (1j * big_w * resp).real, 0.0]
    st = settle(osc, tol=1e-10, max_strides=200, min_gap=0.5, max_time=10.0, confirm=2)
    one = osc.snapshot()

    def make(m):
        return DrivenOscillator(m, w, zeta, big_w, dt=dt)

    def snap(m):
        return {"z": np.repeat(one["z"], m, axis=0), "t": one["t"]}

    return st, make, snap


def test_return_map_of_a_driven_oscillator_has_the_analytic_multipliers():
    """The Poincare map's eigenvalues are the non-trivial Floquet multipliers exp(lambda T)
    (and 0 for x', fixed at the section). The snapshot lies up to one step past the section,
    which biases D by O(dt |lambda|): 1.2e-3 at dt = 1e-3, 2e-4 at the 2e-4 used here."""
    w, zeta, big_w = 2 * math.pi * 1.3, 0.1, 2 * math.pi
    st, make, snap = _analyse_oscillator(w, zeta, big_w)
    assert st.settled and st.strides is not None
    amp = 1.0 / math.hypot(w**2 - big_w**2, 2 * zeta * w * big_w)
    assert abs(st.h_star[0] - amp) < 1e-6 and abs(st.h_star[1]) < 1e-12
    assert abs(st.period - 2 * math.pi / big_w) < 1e-9
    jac = jacobian(make, snap, [1e-5, 1e-3], 0.5, 5.0, st.t[-1])
    period = 2 * math.pi / big_w
    lam = complex(-zeta * w, w * math.sqrt(1 - zeta**2))
    mu = np.exp(lam * period)
    for i in range(2):
        ev, mod = jac.eigen(i)
        np.testing.assert_allclose(sorted(ev, key=lambda z: z.imag), [mu.conjugate(), 0, mu],
                                   atol=5e-4)  # fmt: skip
        np.testing.assert_allclose(mod[:2], abs(mu), atol=5e-4)
        assert np.all(np.abs(jac.matrices[i][1]) < 1e-8)  # x' at the section is 0
    assert np.max(np.abs(jac.base_next - st.h_star)) < 1e-9  # on the cycle
    two = jacobian(make, snap, [1e-4], 0.5, 5.0, st.t[-1], period=2)  # the second return
    ev, _ = two.eigen(0)
    want = sorted([mu**2, mu.conjugate() ** 2, 0], key=lambda z: z.imag)
    np.testing.assert_allclose(sorted(ev, key=lambda z: z.imag), want, atol=5e-4)


def test_direct_simulation_decays_as_the_largest_multiplier():
    w, zeta, big_w = 2.0, 1.5, 2 * math.pi  # overdamped: real multipliers
    st, make, snap = _analyse_oscillator(w, zeta, big_w, dt=1e-3)
    jac = jacobian(make, snap, [1e-4], 0.5, 5.0, st.t[-1])
    vals, vecs = np.linalg.eig(jac.matrices[0])
    k = int(np.argmax(np.abs(vals)))
    expect = math.exp(w * (-zeta + math.sqrt(zeta**2 - 1)) * 2 * math.pi / big_w)
    assert abs(abs(vals[k]) - expect) < 1e-4
    dec = decay(make, snap, 1e-4 * np.real(vecs[:, k]), 6, 0.5, 10.0, st.t[-1])
    assert abs(dec.factor - expect) < 2e-3


def test_a_perturbation_that_reverses_the_velocity_skips_the_immediate_crossing():
    st, make, snap = _analyse_oscillator(2 * math.pi * 1.3, 0.1, 2 * math.pi, dt=1e-3)
    osc = make(1)
    osc.restore(snap(1))
    osc.perturb(np.array([[0.0, 1e-3, 0.0]]))  # rising again: crosses within a few ms
    sec = collect_sections(osc, 1, 0.5, 5.0, last_t=st.t[-1])
    assert sec.t[0, 0] - st.t[-1] > 0.9


# ----------------------------------------------------------------------------- snapshots


def _spec(controller: str) -> RolloutSpec:
    if controller == "cpg":
        return RolloutSpec(config=RunConfig(u0=4.5))
    if controller == "torque":
        return RolloutSpec(controller="torque", checkpoint=CKPT / "torque.pt",
                           config=RunConfig(u0=4.5))  # fmt: skip
    if controller == "nn+pid":
        pid = resolve_pid_settings(pid_settings_from_doc(read_json(CKPT / "pid.json")))
        return RolloutSpec(controller="nn+pid", checkpoint=CKPT / "position.pt", pid=pid,
                           config=RunConfig(u0=4.5))  # fmt: skip
    return RolloutSpec(
        controller="nn+nn",
        checkpoint=CKPT / "position.pt",
        replacement=CKPT / "pid_replacement.pt",
        config=RunConfig(u0=4.5),
    )


def _run(loop: ClosedLoop, steps: int) -> np.ndarray:
    for _ in range(steps):
        loop.step()
    obs = loop.engine.observe()
    return np.concatenate([obs.q, obs.qd], axis=1)


@pytest.mark.parametrize("controller", ["cpg", "torque", "nn+pid", "nn+nn"])
def test_snapshot_restore_continues_bit_for_bit(controller):
    spec = _spec(controller)
    a = biped_system(spec, 1)
    _run(a, 1234)  # off the 10 ms control grid: the held torque and counter matter
    snap = a.snapshot()
    ref = _run(a, 900)
    b = biped_system(spec, 1)
    _run(b, 77)  # a different state, overwritten by the restore
    b.restore(snap)
    np.testing.assert_array_equal(_run(b, 900), ref)
    c = biped_system(spec, 3)  # the same state, repeated: every row continues identically
    c.restore(_repeat(snap, spec))
    out = _run(c, 900)
    for r in range(1, 3):  # the rows of one batch agree exactly
        np.testing.assert_array_equal(out[r], out[0])
    # MuJoCo rows are independent of the batch; a float32 LSTM's matrix products round
    # differently for 1 and 3 rows, so across batch sizes the networks agree to ~1e-6 only
    atol = 0.0 if controller == "cpg" else 1e-5
    np.testing.assert_allclose(out[0], ref[0], rtol=0, atol=atol)


def _repeat(snap, spec):
    s = biped_system(spec, 1)
    s.restore(snap)
    return s.snapshot(np.zeros(3, dtype=np.intp))


def test_closed_loop_steps_as_simulate_does():
    spec = _spec("nn+pid")
    cfg = [spec.config]
    eng = make_engine("mujoco", cfg, dt=1e-4, nthread=1)
    simulate(eng, controller_for(spec, cfg), 0.25)
    loop = biped_system(spec, 1)
    _run(loop, 2500)
    np.testing.assert_array_equal(np.concatenate(loop.engine.generalized(), axis=1),
                                  np.concatenate(eng.generalized(), axis=1))  # fmt: skip


def test_the_left_thigh_section_is_the_mirror_of_the_right():
    """leg="left" puts the side condition on theta2 instead of theta1; the CPG's gait crosses
    either section once a stride."""
    spec = _spec("cpg")
    for leg, thigh in (("right", 2), ("left", 3)):
        loop = biped_system(spec, 1, leg)
        seen = set()
        for k in range(6000):
            loop.step()
            if k % 50 == 0:
                _, _, ok = loop.section_state()
                q = loop.engine.observe().q
                assert ok[0] == (q[0, thigh] < math.pi / 2)
                seen.add(bool(ok[0]))
        assert seen == {True, False}
        sec = collect_sections(biped_system(spec, 1, leg), 4, 0.3, 8.0)
        assert np.isfinite(sec.t).all()
        assert 0.8 < float(np.median(np.diff(sec.t[0]))) < 1.5  # one crossing a stride
    with pytest.raises(BipedError, match="section leg"):
        biped_system(spec, 1, "middle")
    with pytest.raises(BipedError, match="leg must be"):
        StabilitySpec(spec, leg="middle")


def test_reference_engine_snapshot_restore():
    from biped_mj.control.cpg import CPG

    def loop():
        cpg = CPG(n=1, u0=4.5)
        cpg.physics_rate = True
        return ClosedLoop(make_engine("reference", [RunConfig()]), cpg)

    a = loop()
    _run(a, 150)
    snap = a.snapshot()
    ref = _run(a, 100)
    b = loop()
    b.restore(snap)
    np.testing.assert_array_equal(_run(b, 100), ref)


def test_commands_refuse_bad_input_in_one_line(tmp_path, capsys):
    from biped_mj.cli import main

    assert main(["stability", "--controller", "cpg", "--out", str(tmp_path / "a.txt")]) == 2
    assert main(["stability", "--out", str(tmp_path / "a.json"), "--deltas", "1e-3,-1"]) == 2
    assert main(["cog-zmp", "--grids", "sub2_nope", "--out", str(tmp_path / "c.json")]) == 2
    bad = tmp_path / "b.json"
    bad.write_text('{"kind": "something else"}')
    assert main(["stability-table", "--table", "11", str(bad), "--out",
                 str(tmp_path / "t.json")]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 4 and all(line.startswith("biped-mj ") for line in err)
    assert not list(tmp_path.glob("t.*"))
