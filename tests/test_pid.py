"""Tests of the limb-angle PID (paper eqs. 16-24) and the reference reader."""

from __future__ import annotations

import math

import numpy as np
import pytest

from biped_mj.control.pid import (
    PID,
    PIDGains,
    ReferenceTrack,
    segment_torques,
    torques_from_pid,
)
from biped_mj.physics.params import BodyParams

BODY = BodyParams()
I1 = 7.0 * 0.5**2 / 12.0  # thigh, kg m^2
I2 = 4.0 * 0.6**2 / 12.0  # shank
HALF_PI = math.pi / 2


def make(n: int = 1, **kw) -> PID:
    kw.setdefault("control_dt", 0.01)
    return PID(n, kw.pop("gains", PIDGains()), BODY, **kw)


# ------------------------------------------------------------------ the law


def test_inertias() -> None:
    assert BODY.I1 == pytest.approx(I1)
    assert BODY.I2 == pytest.approx(I2)


@pytest.mark.parametrize("conv", ["paper", "stable", "stable_ankle"])
def test_single_step_against_hand_computation(conv: str) -> None:
    pid = make(sign_convention=conv)
    theta = np.array([[1.5, 1.7, 1.6, 1.8]])
    e = np.array([0.01, -0.02, 0.03, 0.005])
    thd = np.array([[0.5, -1.0, 0.0, 2.0]])
    refd = np.array([[1.0, 0.0, -0.5, 2.5]])
    tr = pid(theta + e, refd, theta, thd)[0]
    # By hand, kp = 2000, ki = 400, kd = 150, dt = 0.01: se = e * 0.01, edot = refd - thd.
    p1 = 2000 * 0.01 + 400 * 0.0001 + 150 * 0.5  # 95.04
    p2 = 2000 * -0.02 + 400 * -0.0002 + 150 * 1.0  # 109.92
    p3 = 2000 * 0.03 + 400 * 0.0003 + 150 * -0.5  # -14.88
    p4 = 2000 * 0.005 + 400 * 0.00005 + 150 * 0.5  # 85.02
    assert (p1, p2, p3, p4) == pytest.approx((95.04, 109.92, -14.88, 85.02))
    if conv == "paper":
        want = [I1 * p1, I1 * p2, I1 * p1 - I2 * p3, I1 * p2 - I2 * p4, I2 * p3, I2 * p4]
    elif conv == "stable":
        want = [I1 * p1 + I2 * p3, I1 * p2 + I2 * p4, -I2 * p3, -I2 * p4, 0.0, 0.0]
    else:
        want = [I1 * p1, I1 * p2, 0.0, 0.0, -I2 * p3, -I2 * p4]
    np.testing.assert_allclose(tr, want, rtol=1e-12, atol=1e-12)


def test_segment_torques_of_each_convention() -> None:
    pidv = np.array([[1.0, 2.0, 3.0, 4.0]])
    for conv in ("stable", "stable_ankle"):
        net = segment_torques(torques_from_pid(pidv, I1, I2, conv))
        np.testing.assert_allclose(net, [[I1, 2 * I1, 3 * I2, 4 * I2]])
    # The printed law: thigh 2 I1 PID1 - I2 PID3, shank -I1 PID1 (no own-error feedback).
    net = segment_torques(torques_from_pid(pidv, I1, I2, "paper"))
    np.testing.assert_allclose(net, [[2 * I1 - 3 * I2, 4 * I1 - 4 * I2, -I1, -2 * I1]])


def test_bad_convention() -> None:
    with pytest.raises(ValueError, match="sign_convention"):
        make(sign_convention="wrong")


def test_integral_accumulates_over_calls() -> None:
    pid = make(gains=PIDGains(kp=0.0, ki=1.0, kd=0.0), sign_convention="stable_ankle")
    theta = np.zeros((1, 4))
    errs = [np.array([[0.1, 0.2, -0.1, 0.0]]), np.array([[0.3, -0.2, 0.1, 0.4]])] * 2
    total = np.zeros((1, 4))
    for e in errs:
        tr = pid(e, np.zeros((1, 4)), theta, np.zeros((1, 4)))
        total += e * 0.01
        np.testing.assert_allclose(pid.integral, total)
        # stable_ankle: Tr1 = I1 ki se1, Tr5 = -I2 ki se3.
        np.testing.assert_allclose(tr[0, [0, 1]], I1 * total[0, :2])
        np.testing.assert_allclose(tr[0, [4, 5]], -I2 * total[0, 2:])
    pid.reset()
    np.testing.assert_array_equal(pid.integral, 0.0)


def test_derivative_path_given_and_backward_difference() -> None:
    gains = PIDGains(kp=0.0, ki=0.0, kd=1.0)
    z = np.zeros((2, 4))
    # Given reference derivative: edot = refd - thd.
    pid = make(2, gains=gains, sign_convention="stable_ankle")
    refd = np.array([[1.0, 2.0, 3.0, 4.0], [0.0, 0.0, 0.0, 0.0]])
    thd = np.array([[0.5, 0.5, 0.5, 0.5], [1.0, -1.0, 1.0, -1.0]])
    tr = pid(z, refd, z, thd)
    np.testing.assert_allclose(tr[:, :2], I1 * (refd - thd)[:, :2])
    np.testing.assert_allclose(tr[:, 4:], -I2 * (refd - thd)[:, 2:])
    # No derivative given: backward difference over control_dt, 0 on the first call.
    pid = make(2, gains=gains, sign_convention="stable_ankle")
    r0 = np.full((2, 4), 1.0)
    r1 = r0 + np.array([[0.01, 0.02, 0.03, 0.04], [-0.01, 0.0, 0.0, 0.05]])
    np.testing.assert_allclose(pid(r0, None, r0, z), 0.0)
    tr = pid(r1, None, r1, z)
    slope = (r1 - r0) / 0.01
    np.testing.assert_allclose(tr[:, :2], I1 * slope[:, :2])
    np.testing.assert_allclose(tr[:, 4:], -I2 * slope[:, 2:])
    pid.reset()  # forgets the previous reference
    np.testing.assert_allclose(pid(r0, None, r0, z), 0.0)


def test_torque_limit_clips_each_joint() -> None:
    free = make(sign_convention="paper")
    lim = make(sign_convention="paper", torque_limit=5.0)
    args = (
        np.array([[0.1, -0.3, 0.002, -0.05]]),
        np.zeros((1, 4)),
        np.zeros((1, 4)),
        np.zeros((1, 4)),
    )
    raw = free(*args)
    clipped = lim(*args)
    assert np.abs(raw).max() > 5.0 and (np.abs(raw) < 5.0).any()
    np.testing.assert_allclose(clipped, np.clip(raw, -5.0, 5.0))
    with pytest.raises(ValueError, match="torque_limit"):
        make(torque_limit=-1.0)


def test_torque_limit_per_joint() -> None:
    """Six limits (Tr1..Tr6, Table 10's): each joint clipped to its own; inf = none."""
    free = make(2, sign_convention="paper")
    limits = [5.0, 1.0, 0.5, 2.0, 3.0, math.inf]
    lim = make(2, sign_convention="paper", torque_limit=limits)
    args = (np.array([[0.1, -0.3, 0.002, -0.05], [-0.2, 0.3, -0.01, 0.05]]),
            np.zeros((2, 4)), np.zeros((2, 4)), np.zeros((2, 4)))  # fmt: skip
    raw = free(*args)
    np.testing.assert_allclose(lim(*args), np.clip(raw, -np.array(limits), np.array(limits)))
    for bad in ([1.0] * 5, [1.0, 2.0, 3.0, 4.0, 5.0, 0.0], [1.0] * 5 + [math.nan]):
        with pytest.raises(ValueError, match="torque_limit"):
            make(torque_limit=bad)


@pytest.mark.parametrize("field", ["kp", "ki", "kd"])
@pytest.mark.parametrize("bad", [-1.0, math.nan, math.inf, "3", None, True])
def test_gains_validation(field: str, bad: object) -> None:
    with pytest.raises(ValueError, match=f"PIDGains.{field}.*{bad!r}".replace("(", r"\(")):
        PIDGains(**{field: bad})


def test_gains_defaults_and_zero_ok() -> None:
    assert PIDGains() == PIDGains(2000.0, 400.0, 150.0)
    assert PIDGains(kp=0, ki=0, kd=0).kp == 0.0


def test_constructor_validation() -> None:
    with pytest.raises(ValueError, match="control_dt"):
        make(control_dt=0.0)
    with pytest.raises(ValueError, match="delay_steps"):
        make(delay_steps=-1)
    with pytest.raises(TypeError, match="gains"):
        PID(1, {"kp": 1.0}, BODY, 0.01)  # type: ignore[arg-type]
    pid = make(3)
    with pytest.raises(ValueError, match=r"theta must have shape \(3, 4\)"):
        pid(np.zeros((3, 4)), None, np.zeros((2, 4)), np.zeros((3, 4)))


# ------------------------------------------------------------------ subsets


def _random_step(rng: np.random.Generator, m: int) -> tuple[np.ndarray, ...]:
    return tuple(rng.normal(scale=0.1, size=(m, 4)) for _ in range(4))


def test_subset_updates_leave_others_untouched() -> None:
    rng = np.random.default_rng(0)
    full = make(4)
    ref = make(4)
    a = _random_step(rng, 4)
    full(*a)
    ref(*a)
    # Update sims 3 and 1 only, in that order.
    b = _random_step(rng, 2)
    out = full(*b, ids=np.array([3, 1]))
    before = ref.integral
    after = full.integral
    np.testing.assert_array_equal(after[[0, 2]], before[[0, 2]])
    np.testing.assert_allclose(after[[3, 1]], before[[3, 1]] + (b[0] - b[2]) * 0.01)
    # The subset's torques equal those of separate single-sim PIDs with the same history.
    for row, sim in enumerate((3, 1)):
        single = make(1)
        single(*(x[sim : sim + 1] for x in a))
        np.testing.assert_allclose(out[row], single(*(x[row : row + 1] for x in b))[0])


def test_subset_backward_difference_is_per_sim() -> None:
    pid = make(3, gains=PIDGains(0.0, 0.0, 1.0), sign_convention="stable_ankle")
    z3, z1 = np.zeros((3, 4)), np.zeros((1, 4))
    pid(z3, None, z3, z3)
    pid(np.ones((1, 4)), None, z1, z1, ids=[2])  # sim 2's reference moves
    tr = pid(np.ones((3, 4)), None, z3, z3)
    # sims 0, 1 saw the reference jump from 0 to 1 now; sim 2 already had 1.
    np.testing.assert_allclose(tr[:2, 0], I1 * 100.0)
    np.testing.assert_allclose(tr[2], 0.0)


def test_select_and_reset_ids() -> None:
    rng = np.random.default_rng(1)
    pid = make(4)
    pid(*_random_step(rng, 4))
    integ = pid.integral
    pid.reset(ids=[0])
    np.testing.assert_array_equal(pid.integral[0], 0.0)
    np.testing.assert_array_equal(pid.integral[1:], integ[1:])
    assert pid.select(np.array([False, True, False, True])) is pid
    assert pid.n == 2
    np.testing.assert_array_equal(pid.integral, integ[[1, 3]])
    pid.select([1])
    np.testing.assert_array_equal(pid.integral, integ[[3]])
    with pytest.raises(ValueError, match="out of range"):
        pid.select([5])
    pid.reset(n=7)
    assert pid.integral.shape == (7, 4)
    np.testing.assert_array_equal(pid.integral, 0.0)


def test_delay_steps() -> None:
    rng = np.random.default_rng(2)
    now = make(2)
    late = make(2, delay_steps=1)
    steps = [_random_step(rng, 2) for _ in range(3)]
    outs_now = [now(*s) for s in steps]
    outs_late = [late(*s) for s in steps]
    np.testing.assert_array_equal(outs_late[0], 0.0)
    np.testing.assert_allclose(outs_late[1], outs_now[0])
    np.testing.assert_allclose(outs_late[2], outs_now[1])


# ------------------------------------------------------------------ reference track


def _track(mode: str) -> ReferenceTrack:
    # Two sims, three samples at 100 Hz.
    ref = np.zeros((2, 3, 4))
    ref[0, :, 0] = [1.0, 2.0, 4.0]
    ref[1, :, 3] = [0.0, -1.0, -1.5]
    return ReferenceTrack(ref, dt_ref=0.01, mode=mode)


def test_reference_hold() -> None:
    tr = _track("hold")
    cases = [  # t, value of sim 0 angle 0, its derivative
        (0.0, 1.0, 0.0),
        (0.005, 1.0, 0.0),
        (0.01, 2.0, 100.0),  # on a sample (0.01 / 0.01 is exact, 0.03 / 0.01 is not)
        (0.0149, 2.0, 100.0),
        (0.02, 4.0, 200.0),
        (0.03 - 1e-6, 4.0, 200.0),  # still inside the last sample's period
        (0.03, 4.0, 0.0),  # beyond: hold, derivative 0
        (5.0, 4.0, 0.0),
    ]
    for t, v, d in cases:
        val, der = tr.at(t)
        assert val.shape == der.shape == (2, 4)
        assert val[0, 0] == pytest.approx(v), t
        assert der[0, 0] == pytest.approx(d), t
    val, der = tr.at(0.02 + 0.004, ids=[1])
    np.testing.assert_allclose(val, [[0.0, 0.0, 0.0, -1.5]])
    np.testing.assert_allclose(der, [[0.0, 0.0, 0.0, -50.0]])


def test_reference_linear() -> None:
    tr = _track("linear")
    cases = [
        (0.0, 1.0, 100.0),
        (0.0025, 1.25, 100.0),
        (0.01, 2.0, 200.0),  # on a sample: the slope of the segment starting there
        (0.015, 3.0, 200.0),
        (0.02, 4.0, 0.0),  # last sample
        (0.025, 4.0, 0.0),
        (100.0, 4.0, 0.0),
    ]
    for t, v, d in cases:
        val, der = tr.at(t)
        assert val[0, 0] == pytest.approx(v), t
        assert der[0, 0] == pytest.approx(d), t
    val, der = tr.at(0.005)
    np.testing.assert_allclose(val[1], [0.0, 0.0, 0.0, -0.5])
    np.testing.assert_allclose(der[1], [0.0, 0.0, 0.0, -100.0])


def test_reference_sample_times_are_robust_to_rounding() -> None:
    ref = np.arange(100.0)[None, :, None] * np.ones((1, 100, 4))
    hold = ReferenceTrack(ref, mode="hold")
    lin = ReferenceTrack(ref, mode="linear")
    for k in range(99):
        t = k * 0.01  # e.g. 0.03 / 0.01 = 2.9999999999999996
        assert hold.at(t)[0][0, 0] == k
        assert lin.at(t)[0][0, 0] == pytest.approx(k)


def test_reference_validation_and_select() -> None:
    with pytest.raises(ValueError, match="shape"):
        ReferenceTrack(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="mode"):
        ReferenceTrack(np.zeros((1, 2, 4)), mode="cubic")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="t must"):
        _track("hold").at(-0.1)
    tr = _track("linear").select([1])
    assert tr.n == 1 and tr.T == 3 and tr.duration == pytest.approx(0.02)
    assert tr.at(0.01)[1][0, 3] == pytest.approx(-50.0)
    single = ReferenceTrack(np.ones((1, 1, 4)), mode="linear")
    np.testing.assert_allclose(single.at(0.5)[0], 1.0)


# ------------------------------------------------------------------ closed loop

STEP = np.array([0.1, -0.1, 0.2, -0.05])  # reference step per limb (rad)


def simulate(
    conv: str,
    t_end: float = 2.0,
    control_dt: float = 1e-3,
    physics_dt: float = 1e-4,
    delay_steps: int = 0,
    ref_dot_given: bool = True,
    step: np.ndarray = STEP,
) -> tuple[np.ndarray, np.ndarray]:
    """Four decoupled 1-DoF segments, I_k theta_k'' = net torque_k, tracking a step.

    Returns the reference (4,) and the trajectory of the errors (steps, 4).
    """
    pid = PID(1, PIDGains(), BODY, control_dt, sign_convention=conv, delay_steps=delay_steps)
    inertia = np.array([I1, I1, I2, I2])
    theta = np.array([[0.45, 0.57, 0.45, 0.57]]) * math.pi
    omega = np.zeros((1, 4))
    ref = theta + step
    sub = round(control_dt / physics_dt)
    errs = []
    for _ in range(round(t_end / control_dt)):
        tr = pid(ref, np.zeros((1, 4)) if ref_dot_given else None, theta, omega)
        acc = segment_torques(tr) / inertia
        for _ in range(sub):  # exact for a constant torque over the step
            theta = theta + omega * physics_dt + 0.5 * acc * physics_dt**2
            omega = omega + acc * physics_dt
        errs.append((ref - theta)[0])
        if not np.all(np.isfinite(theta)) or np.abs(errs[-1]).max() > 10.0:
            break
    return ref[0], np.array(errs)


@pytest.mark.parametrize("conv", ["stable", "stable_ankle"])
@pytest.mark.parametrize("ref_dot_given", [True, False])
def test_stable_conventions_track_a_step(conv: str, ref_dot_given: bool) -> None:
    _, errs = simulate(conv, ref_dot_given=ref_dot_given)
    rel = errs / STEP  # error over the step size, per limb
    assert len(errs) == 2000
    # 90 % of the step in 0.2 s, overshoot ~1.3 %, then the integral unwinds slowly
    # (closed-loop pole -0.2 1/s = -Ki/Kp): ~1 % left after 2 s, and shrinking.
    assert np.abs(rel[200]).max() < 0.1
    assert np.abs(rel[500:]).max() < 0.015
    assert np.abs(rel[-1]).max() < 0.9 * np.abs(rel[1000]).max()
    assert np.all(rel[0] > 0.9) and np.all(rel > -0.015)  # no large overshoot


def test_paper_convention_is_unstable() -> None:
    _, errs = simulate("paper", t_end=1.0)
    # The shank is driven by minus the thigh's PID: its error runs away (eigenvalue +73 1/s).
    assert len(errs) < 1000
    assert np.abs(errs[-1]).max() > 10.0
    # It diverges even for a step of the right thigh alone: the shanks start on target.
    thigh_only = np.array([0.1, 0.0, 0.0, 0.0])
    _, errs = simulate("paper", t_end=1.0, step=thigh_only)
    assert np.abs(errs[-1]).max() > 10.0
    _, errs = simulate("stable", t_end=1.0, step=thigh_only)
    assert np.abs(errs[-1]).max() < 0.002


def test_one_step_delay_at_100_hz_is_unstable_but_fine_at_1_khz() -> None:
    _, errs = simulate("stable", t_end=3.0, control_dt=0.01, delay_steps=1)
    assert np.abs(errs[-1]).max() > 1.0
    _, errs = simulate("stable", t_end=2.0, control_dt=0.01, delay_steps=0)
    assert np.abs(errs[-1] / STEP).max() < 0.015
    _, errs = simulate("stable", t_end=2.0, control_dt=1e-3, delay_steps=1)
    assert np.abs(errs[-1] / STEP).max() < 0.015
