"""Tests of biped_mj.experiments.success on hand-made trajectories (SI units, slope frame)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from biped_mj.experiments.success import (
    CHECK_ORDER,
    DEFAULT_CRITERIA,
    REASONS,
    SuccessCriteria,
    SuccessMonitor,
    SuccessResult,
    evaluate,
)

DT = 0.01
T_END = 10.0
N_T = int(round(T_END / DT)) + 1


def walk(speed: float = 0.8, n_t: int = N_T) -> dict[str, np.ndarray]:
    """A nominal gait of one sim, (T, 1, ...) arrays: passes every criterion.

    Hip at 0.9 m +- 2 cm moving at ``speed``; the feet alternate stance (on the ground, in
    contact) and swing (up to 0.15 m) every 0.5 s, with a short double support; each step
    also has a 20 ms flight with both feet 5 cm up (a harmless "jump").
    """
    t = np.arange(n_t) * DT
    hip = np.zeros((n_t, 1, 2))
    hip[:, 0, 0] = speed * t
    hip[:, 0, 1] = 0.9 + 0.02 * np.sin(2 * np.pi * t)
    feet = np.zeros((n_t, 1, 2, 2))
    contact = np.zeros((n_t, 1, 2), dtype=bool)
    phase = (t % 1.0) / 1.0  # right swings in [0, 0.5), left in [0.5, 1)
    for f, (lo, hi) in enumerate(((0.0, 0.5), (0.5, 1.0))):
        swing = (phase >= lo + 0.05) & (phase < hi - 0.05)
        feet[:, 0, f, 0] = hip[:, 0, 0] + np.where(swing, 0.0, 0.3)
        feet[:, 0, f, 1] = np.where(swing, 0.15 * np.sin(np.pi * (phase - lo - 0.05) / 0.4), 0.0)
        contact[:, 0, f] = ~swing
    flight = (np.abs(phase - 0.25) < 0.011) | (np.abs(phase - 0.75) < 0.011)
    contact[flight, 0, :] = False
    feet[flight, 0, :, 1] = np.maximum(feet[flight, 0, :, 1], 0.05)
    return {
        "t": t,
        "hip": hip,
        "feet": feet,
        "hip_ground": np.zeros((n_t, 1)),
        "feet_ground": np.zeros((n_t, 1, 2)),
        "contact": contact,
    }


def row(tr: dict[str, np.ndarray], time: float) -> int:
    return int(np.argmin(np.abs(tr["t"] - time)))


def stack(trs: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    out = {k: np.concatenate([tr[k] for tr in trs], axis=1) for k in trs[0] if k != "t"}
    out["t"] = trs[0]["t"]
    return out


def ev(tr: dict[str, np.ndarray], criteria: SuccessCriteria = DEFAULT_CRITERIA) -> SuccessResult:
    return evaluate(
        tr["t"],
        tr["hip"],
        tr["feet"],
        tr["hip_ground"],
        tr["feet_ground"],
        tr["contact"],
        criteria,
        velocity_max=tr.get("vmax"),
    )


def run_monitor(tr: dict[str, np.ndarray], split: bool = False) -> SuccessResult:
    """Feed the rows one by one to a SuccessMonitor (optionally in two id halves per row)."""
    B = tr["hip"].shape[1]
    mon = SuccessMonitor(B, x1_start=tr["hip"][0, :, 0], t_start=float(tr["t"][0]))
    vmax = tr.get("vmax")
    for i, ti in enumerate(tr["t"]):
        args = [tr[k][i] for k in ("hip", "feet", "hip_ground", "feet_ground", "contact")]
        v = None if vmax is None else vmax[i]
        if split:
            for ids in (np.arange(0, B, 2), np.arange(1, B, 2)):
                mon.update(
                    float(ti),
                    *[a[ids] for a in args],
                    velocity_max=None if v is None else v[ids],
                    ids=ids,
                )
        else:
            mon.update(float(ti), *args, velocity_max=v)
    return mon.result(float(tr["t"][-1]))


# ---------------------------------------------------------------- one scenario per criterion


def make_low_hip() -> dict[str, np.ndarray]:
    tr = walk()
    i = row(tr, 3.0)
    tr["hip"][i:, 0, 1] = np.linspace(0.55, 0.3, N_T - i)  # sinks below 0.6 m at t = 3 s
    tr["feet"][i:, 0, :, 1] = np.minimum(tr["feet"][i:, 0, :, 1], 0.0)
    return tr


def make_low_hip_terrain() -> dict[str, np.ndarray]:
    """Hip y stays 0.9 m, but it walks over a 0.35 m plateau from x = 2.4 m (t = 3 s)."""
    tr = walk()
    tr["hip_ground"][:, 0] = np.where(tr["hip"][:, 0, 0] >= 2.4 - 1e-9, 0.35, 0.0)
    tr["hip"][:, 0, 1] = 0.9
    return tr


def make_jump() -> dict[str, np.ndarray]:
    tr = walk()
    i, j = row(tr, 4.0), row(tr, 4.2)
    tr["contact"][i:j, 0, :] = False
    tr["feet"][i:j, 0, :, 1] = 0.25
    tr["hip"][i:j, 0, 1] = 1.2
    return tr


def make_foot_above() -> dict[str, np.ndarray]:
    tr = walk()
    i = row(tr, 5.0)
    tr["contact"][i, 0, :] = [False, True]
    tr["feet"][i, 0, :, 1] = [tr["hip"][i, 0, 1] + 0.01, 0.0]
    return tr


def make_nonfinite() -> dict[str, np.ndarray]:
    tr = walk()
    tr["hip"][row(tr, 6.0) :, 0, 1] = np.nan
    return tr


def make_unstable() -> dict[str, np.ndarray]:
    tr = walk()
    tr["feet"][row(tr, 7.0) :, 0, 0, 0] = 2000.0
    return tr


def make_unstable_velocity() -> dict[str, np.ndarray]:
    tr = walk()
    tr["vmax"] = np.full((N_T, 1), 3.0)
    tr["vmax"][row(tr, 7.5) :, 0] = 5e3
    return tr


SCENARIOS = {
    # name: (builder, reason, t_fail)
    "ok": (walk, "ok", math.nan),
    "slow": (lambda: walk(speed=0.5), "slow", T_END),
    "low_hip": (make_low_hip, "low_hip", 3.0),
    "low_hip_terrain": (make_low_hip_terrain, "low_hip", 3.0),
    "jump": (make_jump, "jump", 4.0),
    "foot_above_hip": (make_foot_above, "foot_above_hip", 5.0),
    "nonfinite": (make_nonfinite, "nonfinite", 6.0),
    "unstable": (make_unstable, "unstable", 7.0),
    "unstable_velocity": (make_unstable_velocity, "unstable", 7.5),
}


def test_nominal_walk_passes_with_sensible_metrics() -> None:
    res = ev(walk())
    assert res.success.tolist() == [True]
    assert res.reason.tolist() == ["ok"]
    assert np.isnan(res.t_fail[0])
    assert res.mean_speed[0] == pytest.approx(0.8)
    assert res.min_height[0] == pytest.approx(0.88, abs=1e-6)
    assert res.max_jump[0] == pytest.approx(0.05)  # the short flights, lower foot at 5 cm
    assert res.rate == 1.0


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_each_criterion_fails_alone(name: str) -> None:
    build, reason, t_fail = SCENARIOS[name]
    tr = build()
    res = ev(tr)
    assert res.reason.tolist() == [reason]
    assert res.success[0] == (reason == "ok")
    if math.isnan(t_fail):
        assert np.isnan(res.t_fail[0])
    else:
        assert res.t_fail[0] == pytest.approx(t_fail)
    for arr in (res.mean_speed, res.max_jump):
        assert np.isfinite(arr).all()
    assert np.isfinite(res.min_height).all()
    # the same verdict online
    mres = run_monitor(tr)
    assert mres.reason.tolist() == [reason]


def test_early_failure_mean_speed_is_up_to_failure() -> None:
    res = ev(make_low_hip())
    assert res.mean_speed[0] == pytest.approx(0.8)
    res = ev(make_nonfinite())  # hip x is finite, hip y NaN: last trustworthy row is t < 6 s
    assert res.mean_speed[0] == pytest.approx(0.8)


def test_metrics_freeze_at_failure() -> None:
    res = ev(make_low_hip())
    assert res.min_height[0] == pytest.approx(0.55)  # not 0.3, reached after the failure
    res = ev(make_jump())
    assert res.max_jump[0] == pytest.approx(0.25)
    res = ev(make_nonfinite())
    assert res.min_height[0] == pytest.approx(0.88, abs=1e-6)  # NaN did not propagate
    res = ev(make_unstable())
    assert np.isfinite(res.min_height[0]) and res.mean_speed[0] == pytest.approx(0.8)


def test_monitor_ignores_updates_after_failure() -> None:
    mon = SuccessMonitor(1)
    ok = dict(
        hip=[[0.0, 0.9]],
        feet=[[[0.0, 0.0], [0.1, 0.0]]],
        hip_ground=[0.0],
        feet_ground=[[0.0, 0.0]],
        contact=[[True, True]],
    )
    assert not mon.update(0.0, **ok).any()
    low = dict(ok, hip=[[0.5, 0.58]])
    assert mon.update(1.0, **low).tolist() == [True]
    assert mon.alive.tolist() == [False]
    lower = dict(ok, hip=[[9.0, 0.1]], feet=[[[9.0, 5.0], [9.0, 5.0]]], contact=[[False, False]])
    assert not mon.update(2.0, **lower).any()  # already failed: not failed "in this update"
    res = mon.result(10.0)
    assert res.reason.tolist() == ["low_hip"]
    assert res.t_fail[0] == 1.0
    assert res.min_height[0] == pytest.approx(0.58)
    assert res.max_jump[0] == 0.0
    assert res.mean_speed[0] == pytest.approx(0.5)  # 0.5 m in 1 s, up to the failure


# ---------------------------------------------------------------- boundaries


def test_exact_thresholds_pass() -> None:
    tr = walk(speed=0.6)  # x(10 s) = 6.0, exactly 0.6 m/s
    tr["hip"][-1, 0, 0] = 6.0
    i = row(tr, 2.0)
    tr["hip"][i, 0, 1] = 0.6  # hip height exactly 0.6 m
    tr["feet"][i, 0, :, 1] = [0.0, 0.0]
    j = row(tr, 3.0)
    tr["contact"][j, 0, :] = False
    tr["feet"][j, 0, :, 1] = [0.2, 0.3]  # lower foot exactly 0.2 m up in flight
    k = row(tr, 4.0)
    tr["contact"][k, 0, :] = [True, False]
    tr["feet"][k, 0, :, 1] = [0.0, tr["hip"][k, 0, 1]]  # foot level with the hip
    m = row(tr, 5.0)
    tr["feet"][m, 0, 0, 0] = 1e3  # |coordinate| exactly max_abs_state
    tr["vmax"] = np.full((N_T, 1), 1e3)
    res = ev(tr)
    assert res.reason.tolist() == ["ok"], res
    assert res.mean_speed[0] == 0.6
    assert res.min_height[0] == 0.6
    assert res.max_jump[0] == 0.2


def test_just_past_thresholds_fail() -> None:
    tr = walk(speed=0.6)
    tr["hip"][-1, 0, 0] = 6.0 - 1e-9
    assert ev(tr).reason.tolist() == ["slow"]
    tr = walk()
    tr["hip"][row(tr, 2.0), 0, 1] = 0.6 - 1e-9
    assert ev(tr).reason.tolist() == ["low_hip"]
    tr = walk()
    j = row(tr, 3.0)
    tr["contact"][j, 0, :] = False
    tr["feet"][j, 0, :, 1] = [0.2 + 1e-9, 0.3]
    assert ev(tr).reason.tolist() == ["jump"]


def test_jump_is_lower_foot_clearance_in_flight() -> None:
    # A tall stride: one foot swings 0.5 m high while the other stands -> not a jump.
    tr = walk()
    i = row(tr, 2.0)
    tr["contact"][i, 0, :] = [False, True]
    tr["feet"][i, 0, :, 1] = [0.5, 0.0]
    res = ev(tr)
    assert res.reason.tolist() == ["ok"]
    assert res.max_jump[0] == pytest.approx(0.05)
    # In flight with one foot high: the lower foot's clearance counts.
    tr = walk()
    tr["contact"][i, 0, :] = False
    tr["feet"][i, 0, :, 1] = [0.5, 0.12]
    res = ev(tr)
    assert res.reason.tolist() == ["ok"] and res.max_jump[0] == pytest.approx(0.12)
    # Clearance is above the terrain under each foot: 0.3 m up over a 0.15 m bump = 0.15 m.
    tr = walk()
    tr["contact"][i, 0, :] = False
    tr["feet"][i, 0, :, 1] = [0.3, 0.3]
    tr["feet_ground"][i, 0, :] = [0.15, 0.0]
    res = ev(tr)
    assert res.reason.tolist() == ["ok"] and res.max_jump[0] == pytest.approx(0.15)
    # Both feet more than 0.2 m above the terrain under them: a jump.
    tr["feet"][i, 0, :, 1] = [0.3, 0.45]
    tr["feet_ground"][i, 0, :] = [0.0, 0.2]
    res = ev(tr)
    assert res.reason.tolist() == ["jump"] and res.max_jump[0] == pytest.approx(0.25)
    assert res.t_fail[0] == pytest.approx(2.0)


def test_check_order_first_failing_wins() -> None:
    assert CHECK_ORDER == ("nonfinite", "unstable", "low_hip", "foot_above_hip", "jump")
    base = dict(
        hip=np.array([[0.0, 0.9]]),
        feet=np.array([[[0.0, 0.0], [0.1, 0.0]]]),
        hip_ground=np.zeros(1),
        feet_ground=np.zeros((1, 2)),
        contact=np.ones((1, 2), bool),
    )

    def reason_of(**changes: np.ndarray) -> str:
        mon = SuccessMonitor(1)
        mon.update(0.5, **{**base, **changes})
        return str(mon.result(1.0).reason[0])

    # low hip + foot above hip + jump -> low_hip
    assert (
        reason_of(
            hip=np.array([[0.0, 0.5]]),
            feet=np.array([[[0.0, 0.6], [0.0, 0.7]]]),
            contact=np.zeros((1, 2), bool),
        )
        == "low_hip"
    )
    # foot above hip + jump -> foot_above_hip
    assert (
        reason_of(feet=np.array([[[0.0, 0.95], [0.0, 0.3]]]), contact=np.zeros((1, 2), bool))
        == "foot_above_hip"
    )
    # unstable + low hip -> unstable
    assert reason_of(hip=np.array([[5e3, 0.5]])) == "unstable"
    # nonfinite + unstable -> nonfinite
    assert reason_of(hip=np.array([[5e3, np.nan]])) == "nonfinite"
    assert reason_of(hip_ground=np.array([np.inf])) == "nonfinite"
    assert reason_of(feet_ground=np.array([[0.0, np.nan]])) == "nonfinite"
    assert reason_of(velocity_max=np.array([np.nan])) == "nonfinite"


# ---------------------------------------------------------------- batches


def batch() -> tuple[dict[str, np.ndarray], list[str], list[float]]:
    names = list(SCENARIOS)
    trs = []
    for name in names:
        tr = SCENARIOS[name][0]()
        tr.setdefault("vmax", np.full((N_T, 1), 3.0))
        trs.append(tr)
    return stack(trs), [SCENARIOS[n][1] for n in names], [SCENARIOS[n][2] for n in names]


def test_batch_mixing_scenarios() -> None:
    tr, reasons, t_fail = batch()
    res = ev(tr)
    assert res.reason.tolist() == reasons
    np.testing.assert_allclose(res.t_fail, t_fail, atol=1e-9)
    assert res.success.tolist() == [r == "ok" for r in reasons]
    assert res.rate == pytest.approx(1 / len(reasons))
    counts = res.counts()
    assert counts["low_hip"] == 2 and counts["unstable"] == 2 and counts["diverged"] == 0
    assert set(counts) == set(REASONS)
    recs = res.to_records()
    assert len(recs) == len(reasons)
    assert recs[0] == {
        "sim": 0,
        "success": True,
        "reason": "ok",
        "mean_speed": pytest.approx(0.8),
        "min_height": pytest.approx(0.88, abs=1e-6),
        "max_jump": pytest.approx(0.05),
        "t_fail": recs[0]["t_fail"],
    }
    assert math.isnan(recs[0]["t_fail"])
    assert all(type(r["reason"]) is str and type(r["success"]) is bool for r in recs)


def assert_same(a: SuccessResult, b: SuccessResult) -> None:
    for f in ("success", "reason", "mean_speed", "min_height", "max_jump", "t_fail"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def test_evaluate_equals_monitor_row_by_row() -> None:
    tr, _, _ = batch()
    off = ev(tr)
    assert_same(off, run_monitor(tr))
    assert_same(off, run_monitor(tr, split=True))  # ids: two halves per row
    for rows in (1, 7, 333, 5000):
        blk = evaluate(
            tr["t"],
            tr["hip"],
            tr["feet"],
            tr["hip_ground"],
            tr["feet_ground"],
            tr["contact"],
            velocity_max=tr["vmax"],
            block_rows=rows,
        )
        assert_same(off, blk)


def test_evaluate_equals_monitor_random() -> None:
    rng = np.random.default_rng(1)
    T, B = 60, 40
    t = np.linspace(0.0, 1.0, T)
    hip = np.stack([np.cumsum(rng.uniform(0, 0.02, (T, B)), 0), rng.normal(0.9, 0.12, (T, B))], -1)
    feet = np.stack([hip[..., :1].repeat(2, -1), rng.normal(0.05, 0.08, (T, B, 2))], -1)
    feet[rng.random((T, B, 2)) < 0.003] = np.nan
    tr = {
        "t": t,
        "hip": hip,
        "feet": feet,
        "hip_ground": rng.normal(0, 0.05, (T, B)),
        "feet_ground": rng.normal(0, 0.05, (T, B, 2)),
        "contact": rng.random((T, B, 2)) < 0.6,
        "vmax": rng.exponential(200.0, (T, B)),
    }
    off = ev(tr)
    assert len(set(off.reason.tolist())) >= 4  # a real mix of reasons
    assert_same(off, run_monitor(tr))
    assert_same(off, run_monitor(tr, split=True))
    assert_same(
        off,
        evaluate(
            t,
            hip,
            feet,
            tr["hip_ground"],
            tr["feet_ground"],
            tr["contact"],
            velocity_max=tr["vmax"],
            block_rows=3,
        ),
    )


def test_monitor_ids_and_returned_mask() -> None:
    mon = SuccessMonitor(4, x1_start=np.array([0.0, 0.0, 1.0, 0.0]))
    hip = np.array([[0.7, 0.9], [0.7, 0.5], [1.7, 0.9]])
    feet = np.zeros((3, 2, 2))
    out = mon.update(
        1.0,
        hip,
        feet,
        np.zeros(3),
        np.zeros((3, 2)),
        np.ones((3, 2), bool),
        ids=np.array([0, 3, 2]),
    )
    assert out.tolist() == [False, False, False, True]
    assert mon.alive.tolist() == [True, True, True, False]
    assert mon.n_alive == 3
    with pytest.raises(ValueError):
        mon.alive[0] = False  # read-only view
    # sim 3 again (dead) and sim 1: only sim 1 is judged
    out = mon.update(
        1.0,
        hip[:2],
        feet[:2],
        np.zeros(2),
        np.zeros((2, 2)),
        np.ones((2, 2), bool),
        ids=np.array([3, 1]),
    )
    assert out.tolist() == [False, True, False, False]
    res = mon.result(1.0)
    assert res.reason.tolist() == ["ok", "low_hip", "ok", "low_hip"]
    # the failing low_hip row still counts for the metrics (it is a trustworthy state)
    np.testing.assert_allclose(res.mean_speed, [0.7, 0.7, 0.7, 0.7])
    np.testing.assert_allclose(res.min_height, [0.9, 0.5, 0.9, 0.5])
    np.testing.assert_array_equal(res.t_fail, [np.nan, 1.0, np.nan, 1.0])


def test_fail_diverged() -> None:
    tr = stack([walk(), walk(), walk()])
    mon = SuccessMonitor(3)
    for i, ti in enumerate(tr["t"]):
        args = [tr[k][i] for k in ("hip", "feet", "hip_ground", "feet_ground", "contact")]
        mon.update(float(ti), *args)
        if ti == pytest.approx(2.5):
            mon.fail([1], "diverged", float(ti))
            assert mon.alive.tolist() == [True, False, True]
            mon.fail(np.array([False, True, True]), "diverged", float(ti))
            mon.fail(2, "diverged", 9.0)  # already failed: keeps the first failure
    res = mon.result(T_END)
    assert res.reason.tolist() == ["ok", "diverged", "diverged"]
    assert res.t_fail[1] == pytest.approx(2.5) and res.t_fail[2] == pytest.approx(2.5)
    assert res.mean_speed[1] == pytest.approx(0.8)
    assert res.min_height[1] == pytest.approx(0.88, abs=1e-3)
    assert_same(res, mon.result(T_END))  # result() does not change the monitor
    with pytest.raises(ValueError, match="reason"):
        mon.fail([0], "ok", 1.0)
    with pytest.raises(ValueError, match="reason"):
        mon.fail([0], "exploded", 1.0)


def test_restart_gives_a_fresh_run_and_failures_reads_them() -> None:
    """A restarted sim is judged as in a monitor of its own from then on; the others keep
    their state; failures() reports the fall criteria so far ('ok' / NaN for none)."""
    low, ok = make_low_hip(), walk()
    tr = stack([low, ok])
    mon = SuccessMonitor(2)
    for i, ti in enumerate(tr["t"]):
        mon.update(float(ti), *[tr[k][i] for k in ("hip", "feet", "hip_ground", "feet_ground",
                                                   "contact")])  # fmt: skip
    reasons, t_fail = mon.failures()
    assert reasons.tolist() == ["low_hip", "ok"]
    assert t_fail[0] == pytest.approx(3.0) and math.isnan(t_fail[1])
    mon.restart([0], x1_start=0.0)
    assert mon.alive.tolist() == [True, True]
    assert mon.failures()[0].tolist() == ["ok", "ok"]
    for i, ti in enumerate(ok["t"]):  # sim 0 now walks the nominal gait
        mon.update(float(ti), *[ok[k][i] for k in ("hip", "feet", "hip_ground", "feet_ground",
                                                   "contact")], ids=[0])  # fmt: skip
    fresh = run_monitor(ok)
    res = mon.result(T_END)
    assert res.reason.tolist() == ["ok", "ok"]
    for name in ("mean_speed", "min_height", "max_jump"):
        assert getattr(res, name)[0] == getattr(fresh, name)[0]
        assert getattr(res, name)[1] == getattr(fresh, name)[0]
    with pytest.raises(ValueError, match="x1_start"):
        mon.restart([1], x1_start=math.nan)


def test_never_updated_and_empty() -> None:
    res = SuccessMonitor(2).result(10.0)
    assert res.reason.tolist() == ["slow", "slow"]
    assert np.isnan(res.min_height).all() and (res.max_jump == 0).all()
    assert (res.mean_speed == 0).all()
    empty = SuccessMonitor(0).result(10.0)
    assert len(empty) == 0 and math.isnan(empty.rate) and empty.to_records() == []


# ---------------------------------------------------------------- validation


@pytest.mark.parametrize("field", ["min_mean_speed", "min_hip_height", "max_jump", "max_abs_state"])
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, "x", None])
def test_bad_criteria_raise_naming_field(field: str, bad: object) -> None:
    with pytest.raises(ValueError, match=field) as info:
        SuccessCriteria(**{field: bad})
    assert repr(bad) in str(info.value)


def test_criteria_custom_thresholds() -> None:
    c = SuccessCriteria(min_mean_speed=0.9)
    assert ev(walk(), c).reason.tolist() == ["slow"]
    c = SuccessCriteria(max_jump=0.01)
    assert ev(walk(), c).reason.tolist() == ["jump"]


def test_bad_inputs_raise() -> None:
    mon = SuccessMonitor(2)
    good = dict(
        hip=np.zeros((2, 2)),
        feet=np.zeros((2, 2, 2)),
        hip_ground=np.zeros(2),
        feet_ground=np.zeros((2, 2)),
        contact=np.ones((2, 2), bool),
    )
    with pytest.raises(ValueError, match="feet"):
        mon.update(0.0, **{**good, "feet": np.zeros((2, 2))})
    with pytest.raises(ValueError, match="hip"):
        mon.update(0.0, **{**good, "hip": np.zeros((3, 2))})
    with pytest.raises(ValueError, match="ids"):
        mon.update(0.0, **good, ids=np.array([0]))
    with pytest.raises(ValueError, match="t_end"):
        mon.result(0.0)
    with pytest.raises(ValueError, match="x1_start"):
        SuccessMonitor(2, x1_start=np.array([0.0, np.nan]))
    with pytest.raises(ValueError, match="n must"):
        SuccessMonitor(-1)
