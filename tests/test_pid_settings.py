"""PID settings (resolve_pid_settings, pid_settings_from_doc, parse_gains) and TrackingPID.

The settings come from three kinds of documents: plain :data:`DEFAULT_PID` keys
(``checkpoints/pid.json``), a ``biped-mj tune-pid`` report, and a selection record
(``selected.json`` / ``checkpoints/position.json``, its ``pid``). TrackingPID is checked
against the PID law written out by hand on a real MuJoCo observation.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from biped_mj.control.pid import (
    DEFAULT_PID,
    PIDTracker,
    ReferenceTrack,
    TrackingPID,
    parse_gains,
    pid_settings_from_doc,
    resolve_pid_settings,
    torques_from_pid,
)
from biped_mj.errors import BipedError
from biped_mj.files import read_json
from biped_mj.physics.config import RunConfig, make_engine
from biped_mj.physics.params import BodyParams

CKPT = Path(__file__).resolve().parent.parent / "checkpoints"


# ----------------------------------------------------------------------------- settings


def test_resolve_defaults_and_overrides() -> None:
    s = resolve_pid_settings(None)
    assert s == DEFAULT_PID and s is not DEFAULT_PID
    s["kp"] = -1.0  # a copy: the default is untouched
    assert DEFAULT_PID["kp"] == 2000.0
    s = resolve_pid_settings({"kp": 10, "reference": "linear", "torque_limit": 50.0})
    assert (s["kp"], s["reference"], s["torque_limit"]) == (10, "linear", 50.0)
    assert s["ki"] == DEFAULT_PID["ki"] and s["rate_hz"] == DEFAULT_PID["rate_hz"]
    assert set(s) == set(DEFAULT_PID)


def test_resolve_torque_limits() -> None:
    """One limit or six (Tr1..Tr6, JSON lists); inf, or six infs, is no limit."""
    six = [150.0, 166.3, 24.6, 25.3, 148.2, 150.9]
    assert resolve_pid_settings({"torque_limit": six})["torque_limit"] == six
    assert resolve_pid_settings({"torque_limit": tuple(six)})["torque_limit"] == six
    assert resolve_pid_settings({"torque_limit": 30})["torque_limit"] == 30.0
    assert resolve_pid_settings({"torque_limit": math.inf})["torque_limit"] is None
    assert resolve_pid_settings({"torque_limit": [math.inf] * 6})["torque_limit"] is None
    report = {"tuned": {"kp": 4500.0, "ki": 0.0, "kd": 600.0}, "chosen": {}, "torque_limit": six}
    assert pid_settings_from_doc(report)["torque_limit"] == six


@pytest.mark.parametrize(
    "bad, match",
    [
        ({"gain": 1.0}, "unknown PID setting"),
        ({"rate_hz": 0}, "rate"),
        ({"rate_hz": 20000}, "rate"),
        ({"rate_hz": "fast"}, "must be numbers"),
        ({"kp": -1.0}, "finite and >= 0"),
        ({"kd": math.nan}, "finite and >= 0"),
        ({"ki": math.inf}, "finite and >= 0"),
        ({"reference": "cubic"}, "'hold' or 'linear'"),
        ({"sign_convention": "upside_down"}, "sign convention"),
        ({"torque_limit": 0}, "torque limit"),
        ({"torque_limit": -5.0}, "torque limit"),
        ({"torque_limit": "10"}, "torque limit"),
        ({"torque_limit": [1.0, 2.0]}, "torque limit"),
        ({"torque_limit": [1.0, 2.0, 3.0, 4.0, 5.0, 0.0]}, "torque limits must be > 0"),
        ({"torque_limit": [1.0, 2.0, 3.0, 4.0, 5.0, "6"]}, "torque limit"),
    ],
)
def test_resolve_refuses_bad_settings(bad, match) -> None:
    with pytest.raises(BipedError, match=match):
        resolve_pid_settings(bad)


def test_settings_from_plain_keys() -> None:
    doc = read_json(CKPT / "pid.json")
    s = pid_settings_from_doc(doc)
    assert s == resolve_pid_settings(doc)
    assert (s["kp"], s["ki"], s["kd"], s["rate_hz"], s["reference"]) == (
        4524.6, 519.6, 235.9, 100.0, "hold")  # fmt: skip
    assert pid_settings_from_doc({"kd": 1.0}) == {**DEFAULT_PID, "kd": 1.0}


def test_settings_from_a_tune_pid_report() -> None:
    report = {"provenance": {"version": "0"}, "patterns": 40, "seconds": 5.0,
              "torque_limit": 30.0, "paper_gains": {"100Hz_hold": 22},
              "chosen": {"rate_hz": 1000.0, "reference": "linear"},
              "tuned": {"kp": 4000.0, "ki": 0.0, "kd": 600.0, "walks": 25}}  # fmt: skip
    s = pid_settings_from_doc(report)
    assert (s["kp"], s["ki"], s["kd"]) == (4000.0, 0.0, 600.0)  # "walks" is not a setting
    assert (s["rate_hz"], s["reference"], s["torque_limit"]) == (1000.0, "linear", 30.0)
    assert s["sign_convention"] == DEFAULT_PID["sign_convention"]
    report["torque_limit"] = None
    assert pid_settings_from_doc(report)["torque_limit"] is None
    report["tuned"]["kp"] = -3.0  # checked like any other settings
    with pytest.raises(BipedError, match=">= 0"):
        pid_settings_from_doc(report)


def test_settings_from_a_selection_record() -> None:
    rec = read_json(CKPT / "position.json")
    s = pid_settings_from_doc(rec)
    assert s == resolve_pid_settings(rec["pid"])
    assert s == pid_settings_from_doc(read_json(CKPT / "pid.json"))
    # a record of a network not selected with a PID is no PID settings
    with pytest.raises(BipedError, match="unknown PID setting"):
        pid_settings_from_doc(read_json(CKPT / "torque.json"))
    with pytest.raises(BipedError, match="JSON object"):
        pid_settings_from_doc([1, 2, 3])


def test_parse_gains() -> None:
    assert parse_gains("4524.6, 519.6,235.9") == {"kp": 4524.6, "ki": 519.6, "kd": 235.9}
    for bad in ("1,2", "1,2,3,4", "a,b,c", "1,-2,3", "nan,1,1", "inf,1,1"):
        with pytest.raises(BipedError, match="PID gains"):
            parse_gains(bad)


# ----------------------------------------------------------------------------- tracking


def _obs(n: int):
    cfgs = [RunConfig(u0=4.5), RunConfig(u0=6.0, ramp_deg=2.0), RunConfig(u0=5.0)][:n]
    obs = make_engine("mujoco", cfgs, nthread=1).observe()
    # a moving robot: non-zero limb velocities, so the derivative term matters
    qd = obs.qd.copy()
    qd[:, 2:6] = np.linspace(-1.0, 1.0, 4 * n).reshape(n, 4)
    return dataclasses.replace(obs, qd=qd)


def _ref(n: int, T: int = 5) -> np.ndarray:
    t = np.arange(T)[None, :, None] * 0.01
    base = np.array([1.4, 1.75, 1.5, 1.6])[None, None, :]
    return base + 0.2 * np.sin(6.0 * t + np.arange(n)[:, None, None])


@pytest.mark.parametrize("mode", ["hold", "linear"])
def test_tracking_pid_is_the_pid_law(mode) -> None:
    """TrackingPID on a ReferenceTrack = eqs. 16-24 by hand, step by step (200 Hz)."""
    body = BodyParams()
    settings = {"kp": 3000.0, "ki": 500.0, "kd": 200.0, "rate_hz": 200.0, "reference": mode}
    ref = _ref(2)
    ctrl = TrackingPID(ReferenceTrack(ref, 0.01, mode), 2, body, settings)
    assert ctrl.control_dt == 1.0 / 200.0
    obs = _obs(2)
    dt = ctrl.control_dt
    se = np.zeros((2, 4))
    for k in range(6):
        t = k * dt
        o = dataclasses.replace(obs, t=t)
        j, frac = divmod(round(t / 0.01 * 2), 2)  # sample j, half-way (frac 1) or on it
        if mode == "hold":
            r = ref[:, j]
            rdot = np.zeros((2, 4)) if j == 0 else (ref[:, j] - ref[:, j - 1]) / 0.01
        else:
            rdot = (ref[:, j + 1] - ref[:, j]) / 0.01
            r = ref[:, j] + 0.5 * frac * (ref[:, j + 1] - ref[:, j])
        e = r - o.theta
        se = se + e * dt
        pid = 3000.0 * e + 500.0 * se + 200.0 * (rdot - o.omega)
        want = torques_from_pid(pid, body.I1, body.I2, "stable")
        np.testing.assert_allclose(ctrl(o), want, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(ctrl.last_ref, r, atol=1e-12)


def test_pid_tracker_is_tracking_pid_on_100_hz_samples_and_selects() -> None:
    body = BodyParams()
    settings = {**DEFAULT_PID, "rate_hz": 500.0, "torque_limit": 40.0}
    ref = _ref(3, T=8)
    a = PIDTracker(ref, body, settings)
    b = TrackingPID(ReferenceTrack(ref, 0.01, "hold"), 3, body, settings)
    obs = _obs(3)
    for k in range(5):
        o = dataclasses.replace(obs, t=k * 0.002)
        ua = a(o)
        np.testing.assert_array_equal(ua, b(o))
        assert np.abs(ua).max() <= 40.0
    # dropping a simulation keeps the others' state (integrals, previous reference)
    full = PIDTracker(ref, body, settings)
    for k in range(5):
        full(dataclasses.replace(obs, t=k * 0.002))
    a.select(np.array([True, False, True]))
    o = dataclasses.replace(obs, t=0.01)
    sub = dataclasses.replace(o, q=o.q[[0, 2]], qd=o.qd[[0, 2]], feet=o.feet[[0, 2]],
                              feet_vel=o.feet_vel[[0, 2]], ground_force=o.ground_force[[0, 2]],
                              contact=o.contact[[0, 2]])  # fmt: skip
    np.testing.assert_allclose(a(sub), full(o)[[0, 2]], rtol=1e-12, atol=1e-12)
    assert a.n == 2 and a.last_ref.shape == (2, 4)


def test_pid_options_take_six_torque_limits(tmp_path) -> None:
    """--pid-torque-limit (eval, rollout, ...) takes one value or six; --pid-json a tune-pid
    report whose limit it applies; inf is no limit."""
    import argparse

    from biped_mj.cli.common import add_pid_args, pid_from_args

    p = argparse.ArgumentParser()
    add_pid_args(p)
    p.add_argument("--pipeline", default="nn+pid")
    s = pid_from_args(p.parse_args(["--pid-torque-limit", "1,2,3,4,5,6", "--pid-gains", "1,0,1"]))
    assert s["torque_limit"] == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    assert pid_from_args(p.parse_args(["--pid-torque-limit", "inf", "--pid-gains", "1,0,1"]))[
        "torque_limit"] is None  # fmt: skip
    report = tmp_path / "tuned.json"
    report.write_text(json.dumps({"tuned": {"kp": 4500.0, "ki": 0.0, "kd": 600.0},
                                  "chosen": {"rate_hz": 100.0, "reference": "hold"},
                                  "torque_limit": [9.0] * 6}))  # fmt: skip
    s = pid_from_args(p.parse_args(["--pid-json", str(report)]))
    assert s["torque_limit"] == [9.0] * 6 and s["kd"] == 600.0
    s = pid_from_args(p.parse_args(["--pid-json", str(report), "--pid-torque-limit", "7"]))
    assert s["torque_limit"] == 7.0  # the option overrides the report
