"""The CPG (biped_mj.control.cpg) against the docs/model.md, section "The CPG".

Checks: the Matsuoka neuron pair's known behaviour (sustained anti-phase oscillation, period,
amplitude proportional to u0, no oscillation without adaptation), the weight matrix, the signs
and switching of every feedback term, the torque gating, the fast paths against the readable
functions, the RK4 step, and parameter files / presets. No robot is simulated: the whole file
runs in a few seconds.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from biped_mj.control.cpg import (
    CPG,
    CPGParams,
    ankle_gate,
    feedback,
    feedback_matrix,
    preset,
    torques,
)
from biped_mj.physics.params import Options

HALF_PI = 0.5 * math.pi
SYM = Options()
CPP = Options(feedback="cpp")


# --------------------------------------------------------------------------- helpers
def _neutral(k: int = 1):
    """theta = pi/2 for all limbs, no shank rates, no ground force: every Feed is 0."""
    return np.full((k, 4), HALF_PI), np.zeros((k, 2)), np.zeros((k, 2))


def _run_isolated(params: CPGParams, u0: np.ndarray, seconds: float, dt: float = 1e-3):
    """Integrate the CPG with zero feedback and the inter-joint couplings off.

    With w_rl = w_hka = 0 every joint's flexor/extensor pair is an isolated Matsuoka pair:
    ``tau u' = -u + w y_other - beta v + u0``, ``tau' v' = -v + y``. Neuron 1 (hip) and 5 (knee)
    start at 0.1 to break the symmetry (from u = v = 0 the two neurons stay equal forever).
    Returns y (T, k, 12) sampled after every step and the times (T,).
    """
    c = CPG(params, n=len(u0), u0=u0)
    c.u[:, 0] = 0.1
    c.u[:, 4] = 0.1
    th, om, fg = _neutral(c.n)
    n = int(round(seconds / dt))
    ys = np.empty((n, c.n, 12))
    for k in range(n):
        c.step(th, om, fg, dt)
        ys[k] = np.maximum(c.u, 0.0)
    return ys, dt * np.arange(1, n + 1)


def _crossings(t: np.ndarray, d: np.ndarray, up: bool = True) -> np.ndarray:
    """Linearly interpolated times at which d crosses 0 upwards (or downwards)."""
    s = d if up else -d
    i = np.flatnonzero((s[:-1] < 0.0) & (s[1:] >= 0.0))
    return t[i] + (t[i + 1] - t[i]) * (-s[i]) / (s[i + 1] - s[i])


def _pair_rk4(u0: float, beta: float, w: float, tau: float, tau_a: float, seconds: float,
              dt: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """An independent 2-neuron integrator (plain RK4) of the same equations: y (T, 2), t (T,)."""

    def rate(s):
        u, v = s[:2], s[2:]
        y = np.maximum(u, 0.0)
        du = (-u + w * y[::-1] - beta * v + u0) / tau
        dv = (-v + y) / tau_a
        return np.concatenate([du, dv])

    s = np.array([0.1, 0.0, 0.0, 0.0])
    n = int(round(seconds / dt))
    ys = np.empty((n, 2))
    for k in range(n):
        k1 = rate(s)
        k2 = rate(s + 0.5 * dt * k1)
        k3 = rate(s + 0.5 * dt * k2)
        k4 = rate(s + dt * k3)
        s = s + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        ys[k] = np.maximum(s[:2], 0.0)
    return ys, dt * np.arange(1, n + 1)


# --------------------------------------------------------------------------- neuron pair
#: the isolated hip pair (tau = 0.05 s, tau' = 0.6 s, beta = 2.5, w = -2): period measured
#: 1.12586 s with RK4 at dt = 1e-3, 2e-4 and 1e-4 s alike (the three agree to 1e-5 s, so the
#: number is the equations', not the integrator's). The approximation from Matsuoka's analysis
#: omega ~ (1/tau') sqrt(((tau + tau') beta - tau |w|) / (tau |w|)) gives 0.97 s, 14 % short
#: in this strongly nonlinear regime. The band below is +-2 % of the measurement: wide against
#: integration error (1e-5 s) and exact in u0 (the period does not depend on it), narrow against
#: a change of a constant (measured: tau' = 0.5 gives 0.987 s, beta = 2 gives 1.380 s,
#: w = -1.8 gives 1.021 s, tau = 0.045 gives 1.097 s).
HIP_PERIOD = 1.12586
#: the knee/ankle pairs have tau, tau' halved (0.025, 0.3 s): time scaling gives exactly half.
KNEE_PERIOD = 0.5 * HIP_PERIOD


@pytest.fixture(scope="module")
def pair_runs():
    p = CPGParams(w_rl=0.0, w_hka=0.0)  # beta = 2.5, w_fe = -2, Taga's time constants
    ys, t = _run_isolated(p, np.array([2.0, 4.0]), seconds=8.0)
    return ys, t


def test_pair_period_and_antiphase(pair_runs):
    ys, t = pair_runs
    late = t > 3.0  # the limit cycle is reached after one period
    for sim in range(2):
        for flex, period in ((0, HIP_PERIOD), (4, KNEE_PERIOD)):
            y1, y2 = ys[:, sim, flex], ys[:, sim, flex + 1]
            d = (y1 - y2)[late]
            up, down = _crossings(t[late], d), _crossings(t[late], d, up=False)
            assert len(up) >= 3, "no sustained oscillation"
            periods = np.diff(up)
            assert np.ptp(periods) < 1e-3 * period, periods  # a steady limit cycle
            assert abs(periods.mean() - period) < 0.02 * period, periods.mean()
            # anti-phase: the extensor's burst is the flexor's, half a period later
            first_down = down[down > up[0]][0]
            assert abs((first_down - up[0]) - 0.5 * period) < 0.05 * period
            y1l, y2l = y1[late], y2[late]
            m = max(y1l.max(), y2l.max())
            assert abs(y1l.max() - y2l.max()) < 1e-3 * m  # same amplitude
            # never both strongly active (measured: 0.099 of the peak)
            assert y2l[y1l > 0.5 * m].max() < 0.15 * m
            assert y1l[y2l > 0.5 * m].max() < 0.15 * m
            assert np.corrcoef(y1l, y2l)[0, 1] < -0.8  # measured -0.915


def test_pair_agrees_with_independent_integrator(pair_runs):
    ys, t = pair_runs
    yi, ti = _pair_rk4(2.0, 2.5, -2.0, 0.05, 0.6, seconds=8.0)
    np.testing.assert_allclose(ys[:, 0, :2], yi, atol=1e-9)


def test_pair_amplitude_proportional_to_u0(pair_runs):
    """The model is piecewise linear and homogeneous in (u, v, u0): amplitude scales with u0."""
    ys, t = pair_runs
    late = t > 3.0
    amp2 = ys[late, 0, :2].max()
    amp4 = ys[late, 1, :2].max()
    assert amp2 == pytest.approx(1.1246, rel=2e-3)  # measured peak output at u0 = 2
    assert amp4 / amp2 == pytest.approx(2.0, rel=5e-3)
    # the period does not depend on u0 (same crossing spacing for both)
    d2 = ys[late, 0, 0] - ys[late, 0, 1]
    d4 = ys[late, 1, 0] - ys[late, 1, 1]
    p2 = np.diff(_crossings(t[late], d2)).mean()
    p4 = np.diff(_crossings(t[late], d4)).mean()
    assert p2 == pytest.approx(p4, rel=1e-4)


@pytest.mark.parametrize("beta", [0.0, 2.5])
def test_pair_settles_with_weak_inhibition(beta):
    """w = -0.5 is below Matsuoka's oscillation threshold |w| > 1 + tau/tau': it settles.

    Equilibrium with both neurons active: u = u0 / (1 + beta - w).
    """
    p = CPGParams(beta=beta, w_fe=-0.5, w_rl=0.0, w_hka=0.0)
    ys, t = _run_isolated(p, np.array([2.0]), seconds=4.0)
    tail = ys[t > 3.0, 0, :2]
    assert np.ptp(tail, axis=0).max() < 1e-6
    np.testing.assert_allclose(tail[-1], 2.0 / (1.0 + beta + 0.5), rtol=1e-6)


# --------------------------------------------------------------------------- weights
def test_weights_nonzeros_are_the_model_page():
    p = CPGParams(w_fe=-2.0, w_rl=-1.0, w_hka=-1.0)
    w = p.weights()
    assert w.shape == (12, 12)
    expected = {}
    for a in range(1, 12, 2):  # w12 = w21, ..., w11,12 = w12,11 (1-based)
        expected[(a, a + 1)] = expected[(a + 1, a)] = -2.0
    for i, j in ((1, 3), (3, 1), (2, 4), (4, 2)):
        expected[(i, j)] = -1.0
    for i, j in ((6, 1), (6, 2), (10, 1), (10, 2), (8, 3), (8, 4), (12, 3), (12, 4)):
        expected[(i, j)] = -1.0
    got = {(i + 1, j + 1): w[i, j] for i, j in zip(*np.nonzero(w), strict=True)}
    assert got == expected
    # each weight is its own parameter
    w2 = CPGParams(w_fe=-3.0, w_rl=-0.25, w_hka=-0.5).weights()
    assert w2[0, 1] == w2[11, 10] == -3.0
    assert w2[0, 2] == w2[3, 1] == -0.25
    assert w2[5, 0] == w2[11, 3] == -0.5


def test_derivative_uses_w_ij_from_j_to_i():
    """u_i' contains sum_j w_ij y_j: a lone active hip neuron 1 inhibits 2, 3, 6 and 10 only."""
    c = CPG(n=1)
    u = np.zeros((1, 12))
    u[0, 0] = 1.0
    du, dv = c.derivative(u, np.zeros((1, 12)), np.zeros((1, 12)), np.zeros(1))
    tau, tau_a = c.params.time_constants()
    expect = np.zeros(12)
    expect[0] = -1.0 / tau[0]
    expect[1] = -2.0 / tau[1]  # w_fe
    expect[2] = -1.0 / tau[2]  # w_rl
    expect[5], expect[9] = -1.0 / tau[5], -1.0 / tau[9]  # w_hka
    np.testing.assert_allclose(du[0], expect)
    np.testing.assert_allclose(dv[0], np.r_[1.0 / tau_a[0], np.zeros(11)])


# --------------------------------------------------------------------------- feedback
def _feed(theta=None, omega=None, stance=(0.0, 0.0), p=None, options=SYM):
    th = np.full((1, 4), HALF_PI) if theta is None else np.asarray(theta, float)[None]
    om = np.zeros((1, 2)) if omega is None else np.asarray(omega, float)[None]
    return feedback(th, om, np.asarray(stance, float)[None], p or CPGParams(), options)[0]


def test_feed_antisymmetric_pairs():
    rng = np.random.default_rng(0)
    th = HALF_PI + rng.normal(0, 0.4, (50, 4))
    om = rng.normal(0, 3, (50, 2))
    st = rng.integers(0, 2, (50, 2)).astype(float)
    f = feedback(th, om, st, CPGParams(), SYM)
    np.testing.assert_array_equal(f[:, 1::2], -f[:, 0::2])


def test_feed_neutral_state_is_zero_without_stance():
    np.testing.assert_array_equal(_feed(), np.zeros(12))


def test_feed_hip_terms():
    p = CPGParams()
    # right stance, right shank behind the vertical (theta3 > pi/2): a3 (x11 - pi/2) > 0
    f = _feed([HALF_PI, HALF_PI, HALF_PI + 0.2, HALF_PI], stance=(1, 0))
    assert f[0] == pytest.approx(p.a3 * 0.2) and f[0] > 0
    assert f[1] == pytest.approx(-p.a3 * 0.2)
    assert f[2] == pytest.approx(p.a4)  # a4 h(Fg2) in Feed3
    # the same posture without stance: no a3 term
    f = _feed([HALF_PI, HALF_PI, HALF_PI + 0.2, HALF_PI])
    assert f[0] == 0.0 and f[2] == 0.0
    # a1, a2: thigh angles, own and contralateral
    f = _feed([HALF_PI + 0.1, HALF_PI - 0.3, HALF_PI, HALF_PI])
    assert f[0] == pytest.approx(p.a1 * 0.1 - p.a2 * -0.3)
    assert f[2] == pytest.approx(p.a1 * -0.3 - p.a2 * 0.1)
    # a4 h(Fg4) appears in Feed1 only with left stance (and a4 h(Fg2) in Feed3 only with right)
    assert _feed(stance=(0, 1))[0] == pytest.approx(p.a4)
    assert _feed(stance=(1, 0))[0] == 0.0
    assert _feed(stance=(1, 0))[2] == pytest.approx(p.a4)
    assert _feed(stance=(0, 1))[2] == 0.0
    both = _feed(stance=(1, 1))
    assert both[0] == pytest.approx(p.a4) and both[2] == pytest.approx(p.a4)
    # theta4 enters Feed3 through a3 only in left stance
    f = _feed([HALF_PI, HALF_PI, HALF_PI, HALF_PI + 0.2], stance=(0, 1))
    assert f[2] == pytest.approx(p.a3 * 0.2)
    assert f[0] == pytest.approx(p.a4)


def test_feed_knee_terms():
    p = CPGParams()
    x11 = HALF_PI + 0.25
    # Feed7 = a5 (pi/2 - x11) h(Fg2): contralateral (left) knee from the right shank
    f = _feed([HALF_PI, HALF_PI, x11, HALF_PI], stance=(1, 0))
    assert f[6] == pytest.approx(-p.a5 * 0.25)
    assert f[7] == pytest.approx(p.a5 * 0.25)
    assert f[4] == 0.0  # Feed5 does not see x11
    assert _feed([HALF_PI, HALF_PI, x11, HALF_PI], stance=(0, 1))[6] == 0.0
    # Feed5 = a5 (pi/2 - x14) h(Fg4)
    f = _feed([HALF_PI, HALF_PI, HALF_PI, x11], stance=(0, 1))
    assert f[4] == pytest.approx(-p.a5 * 0.25)
    assert f[6] == 0.0
    assert _feed([HALF_PI, HALF_PI, HALF_PI, x11], stance=(1, 0))[4] == 0.0


def test_feed_ankle_terms():
    p = CPGParams()
    # Feed9 = (a6 (pi/2 - x11) - a8 x11') h(Fg2) + a7 (pi/2 - x14) h(Fg4)
    f = _feed(omega=[2.0, 0.0], stance=(1, 0))
    assert f[8] == pytest.approx(-p.a8 * 2.0)
    assert f[9] == pytest.approx(p.a8 * 2.0)
    assert _feed(omega=[2.0, 0.0], stance=(0, 1))[8] == 0.0  # x11' only in right stance
    assert _feed(omega=[2.0, 0.0], stance=(0, 0))[8] == 0.0
    f = _feed([HALF_PI, HALF_PI, HALF_PI + 0.1, HALF_PI - 0.2], stance=(1, 1))
    assert f[8] == pytest.approx(-p.a6 * 0.1 + p.a7 * 0.2)
    assert f[10] == pytest.approx(p.a6 * 0.2 - p.a7 * 0.1)
    f = _feed([HALF_PI, HALF_PI, HALF_PI + 0.1, HALF_PI - 0.2], stance=(0, 1))
    assert f[8] == pytest.approx(p.a7 * 0.2)  # only the a7 (pi/2 - x14) h(Fg4) term
    assert f[10] == pytest.approx(p.a6 * 0.2)
    # Feed11's own rate term
    assert _feed(omega=[0.0, -1.0], stance=(0, 1))[10] == pytest.approx(p.a8)


def test_feed_cpp_keeps_a4_in_feed2():
    p = CPGParams()
    sym, cpp = _feed(stance=(0, 1)), _feed(stance=(0, 1), options=CPP)
    assert sym[0] == cpp[0] == pytest.approx(p.a4)
    assert sym[1] == pytest.approx(-p.a4)
    assert cpp[1] == pytest.approx(+p.a4)
    cpp_r = _feed(stance=(1, 0), options=CPP)
    assert cpp_r[2] == cpp_r[3] == pytest.approx(p.a4)
    # otherwise the same: every other feed, and the angle terms of Feed2
    th = [HALF_PI + 0.1, HALF_PI - 0.2, HALF_PI + 0.3, HALF_PI]
    a, b = _feed(th, [1.0, 2.0], (1, 1)), _feed(th, [1.0, 2.0], (1, 1), options=CPP)
    np.testing.assert_array_equal(a[4:], b[4:])
    assert b[1] - a[1] == pytest.approx(2 * p.a4)
    assert b[3] - a[3] == pytest.approx(2 * p.a4)


def _random_params(rng) -> CPGParams:
    names = ("a1", "a2", "a3", "a4", "a5", "a6", "a7", "a8",
             "p_hf", "p_he", "p_kf", "p_ke", "p_af", "p_ae")  # fmt: skip
    return CPGParams(**{n: float(rng.uniform(0.5, 5.0) * (30 if n[0] == "p" else 1))
                        for n in names})  # fmt: skip


@pytest.mark.parametrize("options", [SYM, CPP], ids=["symmetric", "cpp"])
def test_fast_feedback_equals_readable(options):
    rng = np.random.default_rng(1)
    for _ in range(3):
        p = _random_params(rng)  # distinct gains, so a swapped coefficient shows
        c = CPG(p, n=200, options=options)
        assert c.K.shape == (20, 12)
        np.testing.assert_array_equal(c.K, feedback_matrix(p, options))
        th = HALF_PI + rng.normal(0, 0.5, (200, 4))
        om = rng.normal(0, 4, (200, 2))
        fg = rng.normal(0, 300, (200, 2))
        fg[:10] = 0.0  # exactly 0 is no stance (h(0) = 0)
        slow = feedback(th, om, (fg > 0).astype(float), p, options)
        np.testing.assert_allclose(c.feedback(th, om, fg), slow, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("gate", ["step", "force"])
def test_fast_torques_equal_readable(gate):
    rng = np.random.default_rng(2)
    opts = Options(ankle_gate=gate)
    p = _random_params(rng)
    c = CPG(p, n=100, options=opts)
    u = rng.normal(0, 1, (100, 12))
    fg = rng.normal(0, 300, (100, 2))
    fg[:5] = 0.0
    slow = torques(u, ankle_gate(fg, opts), p)
    np.testing.assert_allclose(c.torques(u, fg), slow, rtol=1e-12, atol=1e-10)


# --------------------------------------------------------------------------- torques
def test_torque_formulas_and_ankle_gate():
    p = CPGParams()
    u = np.arange(1.0, 13.0)[None] * np.array([1, -1] * 6)[None] + 0.5  # mixed signs: y = f(u)
    y = np.maximum(u[0], 0)
    no_stance = torques(u, ankle_gate(np.array([[0.0, -5.0]]), SYM), p)[0]
    expect = [p.p_he * y[1] - p.p_hf * y[0], p.p_he * y[3] - p.p_hf * y[2],
              p.p_ke * y[5] - p.p_kf * y[4], p.p_ke * y[7] - p.p_kf * y[6], 0.0, 0.0]  # fmt: skip
    np.testing.assert_allclose(no_stance, expect)
    stance = torques(u, ankle_gate(np.array([[0.1, 800.0]]), SYM), p)[0]
    np.testing.assert_allclose(stance[4], p.p_ae * y[9] - p.p_af * y[8])
    np.testing.assert_allclose(stance[5], p.p_ae * y[11] - p.p_af * y[10])
    np.testing.assert_allclose(stance[:4], expect[:4])
    # the seed's printed gate max(0, Fg2) scales the torque by the force
    force = Options(ankle_gate="force")
    g = ankle_gate(np.array([[-3.0, 800.0]]), force)
    np.testing.assert_array_equal(g, [[0.0, 800.0]])
    tf = torques(u, g, p)[0]
    assert tf[4] == 0.0
    assert tf[5] == pytest.approx(800.0 * (p.p_ae * y[11] - p.p_af * y[10]))
    # the CPG class applies the same gate from the raw forces
    c = CPG(p, n=1, options=force)
    np.testing.assert_allclose(c.torques(u, np.array([[-3.0, 800.0]]))[0], tf)
    c = CPG(p, n=1)
    np.testing.assert_allclose(c.torques(u, np.array([[0.0, -5.0]]))[0], no_stance)


# --------------------------------------------------------------------------- stepping
@pytest.mark.parametrize("hold", ["midpoint", "start"])
def test_step_is_rk4_of_derivative(hold):
    rng = np.random.default_rng(3)
    n, dt = 7, 1e-3
    c = CPG(n=n, u0=rng.uniform(2, 10, n), hold=hold)
    c.u = rng.normal(0, 1, (n, 12))
    c.v = rng.uniform(0, 1, (n, 12))
    th = HALF_PI + rng.normal(0, 0.3, (n, 4))
    om = rng.normal(0, 2, (n, 2))
    fg = rng.normal(0, 300, (n, 2))
    u, v = c.u.copy(), c.v.copy()
    feed = c.feedback(th, om, fg)

    def f(uu, vv):
        return c.derivative(uu, vv, feed, c.u0)

    k1 = f(u, v)
    k2 = f(u + 0.5 * dt * k1[0], v + 0.5 * dt * k1[1])
    k3 = f(u + 0.5 * dt * k2[0], v + 0.5 * dt * k2[1])
    k4 = f(u + dt * k3[0], v + dt * k3[1])
    un = u + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
    vn = v + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    tr = c.step(th, om, fg, dt)
    np.testing.assert_allclose(c.u, un, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(c.v, vn, rtol=1e-12, atol=1e-12)
    held = u if hold == "start" else 0.5 * (u + un)  # zero-order hold vs the step's average
    np.testing.assert_allclose(tr, c.torques(held, fg), rtol=1e-12, atol=1e-9)
    other = CPG(n=n, hold="start" if hold == "midpoint" else "midpoint")
    assert other.hold != hold


def test_step_with_ids_advances_only_those():
    rng = np.random.default_rng(4)
    c = CPG(n=5, u0=np.arange(1.0, 6.0))
    c.u = rng.normal(0, 1, (5, 12))
    ref = CPG(n=5, u0=np.arange(1.0, 6.0))
    ref.u = c.u.copy()
    before = c.u.copy()
    ids = np.array([1, 3])
    th, om, fg = _neutral(2)
    tr = c.step(th, om, fg, 1e-3, ids=ids)
    assert tr.shape == (2, 6)
    ref.step(*_neutral(5), 1e-3)
    np.testing.assert_array_equal(c.u[[0, 2, 4]], before[[0, 2, 4]])
    np.testing.assert_allclose(c.u[ids], ref.u[ids], rtol=1e-13, atol=1e-13)


def test_rate_equals_derivative():
    rng = np.random.default_rng(5)
    c = CPG(n=4, u0=np.array([1.0, 3.0, 6.0, 12.0]))
    u, v, feed = rng.normal(size=(4, 12)), rng.normal(size=(4, 12)), rng.normal(size=(4, 12))
    a = c.derivative(u, v, feed, c.u0)
    b = c._rate(u, v, feed + c.u0[:, None])
    np.testing.assert_allclose(a[0], b[0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a[1], b[1], rtol=1e-12, atol=1e-12)


def test_select_keeps_rows():
    c = CPG(n=4, u0=np.array([1.0, 2.0, 3.0, 4.0]))
    c.u = np.arange(48.0).reshape(4, 12)
    c.v = -np.arange(48.0).reshape(4, 12)
    c.select(np.array([3, 1]))
    assert c.n == 2
    np.testing.assert_array_equal(c.u0, [4.0, 2.0])
    np.testing.assert_array_equal(c.u[:, 0], [36.0, 12.0])
    np.testing.assert_array_equal(c.v[:, 0], [-36.0, -12.0])
    c.select(np.array([False, True]))
    assert c.n == 1 and c.u0[0] == 2.0 and c.u[0, 0] == 12.0
    c.reset()
    assert np.all(c.u == 0) and np.all(c.v == 0) and c.u.shape == (1, 12)


def test_constructor_validation():
    with pytest.raises(ValueError, match="hold"):
        CPG(hold="end")
    with pytest.raises(ValueError, match="u0"):
        CPG(n=2, u0=np.array([1.0, np.nan]))
    with pytest.raises(ValueError, match="tau"):
        CPGParams(tau=0.0)
    with pytest.raises(ValueError, match="finite"):
        CPGParams(a1=math.inf)
    assert CPG(CPGParams(u0=7.5), n=3).u0.tolist() == [7.5] * 3


# --------------------------------------------------------------------------- files, presets
def test_save_load_json_round_trip(tmp_path):
    p = CPGParams(u0=4.25, p_af=10.0, p_ae=124.0, a8=0.75)
    path = tmp_path / "cpg.json"
    p.save(path, provenance={"by": "test"})
    doc = json.loads(path.read_text())
    assert doc["provenance"] == {"by": "test"} and doc["cpg"]["p_ae"] == 124.0
    assert CPGParams.load(path) == p
    # top-level parameters (no "cpg" table) load too
    path2 = tmp_path / "flat.json"
    path2.write_text(json.dumps({"p_af": 12.0}))
    assert CPGParams.load(path2) == CPGParams(p_af=12.0)


def test_load_toml(tmp_path):
    t1 = tmp_path / "a.toml"
    t1.write_text("[cpg]\np_af = 10\np_ae = 124.0\nu0 = 5.5\n")
    assert CPGParams.load(t1) == CPGParams(p_af=10.0, p_ae=124.0, u0=5.5)
    t2 = tmp_path / "b.toml"
    t2.write_text("beta = 2.0\nw_fe = -1.5\n")
    assert CPGParams.load(t2) == CPGParams(beta=2.0, w_fe=-1.5)
    bad = tmp_path / "c.toml"
    bad.write_text("beta = = 2\n")
    with pytest.raises(ValueError, match="not a valid toml"):
        CPGParams.load(bad)


def test_save_toml_path_round_trip(tmp_path):
    p = CPGParams(p_af=10.0)
    p.save(tmp_path / "cpg.toml")
    assert CPGParams.load(tmp_path / "cpg.toml") == p


def test_unknown_names_raise(tmp_path):
    with pytest.raises(ValueError, match="unknown CPG parameter"):
        CPGParams.from_dict({"p_af": 1.0, "p_zz": 2.0})
    with pytest.raises(ValueError, match="p_zz"):
        CPGParams().with_overrides({"p_zz": 2.0})
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"cpg": {"alpha": 1.0}}))
    with pytest.raises(ValueError, match="alpha"):
        CPGParams.load(path)
    path.write_text("{not json")
    with pytest.raises(ValueError, match="not a valid"):
        CPGParams.load(path)


def test_presets():
    assert preset("taga") == CPGParams()
    assert preset("default") == CPGParams()
    with pytest.raises(ValueError, match="unknown CPG preset") as e:
        preset("no_such_preset")
    assert "taga" in str(e.value)


def test_preset_file(tmp_path):
    """A preset file (.json or .toml, top level or under 'cpg') is a preset too."""
    params = CPGParams().with_overrides({"p_af": 90.0})
    for name in ("p.json", "p.toml"):
        params.save(tmp_path / name)
        assert preset(str(tmp_path / name)) == params
    (tmp_path / "flat.json").write_text(json.dumps(params.to_dict()))
    assert preset(tmp_path / "flat.json") == params
    with pytest.raises(ValueError, match="no such file"):
        preset(str(tmp_path / "none.json"))
    (tmp_path / "list.json").write_text("[1, 2]")
    with pytest.raises(ValueError, match="list.json: holds no CPG parameters"):
        preset(str(tmp_path / "list.json"))
    (tmp_path / "other.json").write_text('{"kp": 1}')
    with pytest.raises(ValueError, match=r"other.json: unknown CPG parameter"):
        preset(str(tmp_path / "other.json"))
    d = CPGParams().to_dict()
    assert (d["p_hf"], d["p_he"], d["p_kf"], d["p_ke"], d["p_af"], d["p_ae"]) == (
        15.0, 85.0, 15.0, 15.0, 100.0, 75.0)  # fmt: skip
    assert (d["tau_hip"], d["tau_hip_adapt"], d["tau"], d["tau_adapt"], d["beta"]) == (
        0.05, 0.6, 0.025, 0.3, 2.5)  # fmt: skip
    assert [d[f"a{i}"] for i in range(1, 9)] == [1.5, 1.0, 1.5, 1.5, 3.0, 1.5, 3.0, 1.5]
