"""MuJoCo engine vs the NumPy reference: a CI-sized version of benchmarks/agreement.py.

Both engines integrate docs/model.md's equations with RK4 at dt = 1e-4 s, the reference in
maximal coordinates with Baumgarte stabilisation, MuJoCo in generalized coordinates with the
ground, hip damping and knee stop as actuators whose switches are decided once per step. The
trajectories are compared every 1 ms on the hip position (m) and the four limb angles (rad).

Thresholds are 2-3x the values measured on this machine (numpy 2, mujoco 4.0.1), written beside
them; the slow test holds the issue's target (hip <= 1 mm over 2 s).
"""

from __future__ import annotations

import numpy as np
import pytest

from biped_mj.experiments import agreement
from biped_mj.physics.config import RunConfig
from biped_mj.physics.params import DT

CPG_CASES = [RunConfig(u0=4.0, ramp_deg=0.0), RunConfig(u0=4.5, ramp_deg=-2.8),
             RunConfig(u0=6.0, ramp_deg=4.2)]  # fmt: skip


def trajectory(engine: str, configs: list[RunConfig], seconds: float, cpg: bool) -> np.ndarray:
    """q (T, n, 6) every 1 ms, one MuJoCo thread (see biped_mj.experiments.agreement.trajectory)."""
    return agreement.trajectory(engine, configs, seconds, DT, cpg=cpg, nthread=1)


def differences(configs: list[RunConfig], seconds: float, cpg: bool) -> tuple[float, float]:
    """(max |hip difference| (m), max |angle difference| (rad)) between the engines."""
    ref = trajectory("reference", configs, seconds, cpg)
    mj = trajectory("mujoco", configs, seconds, cpg)
    assert ref.shape == mj.shape == (int(round(seconds / 1e-3)) + 1, len(configs), 6)
    assert np.all(np.isfinite(ref)) and np.all(np.isfinite(mj))
    d = np.abs(ref - mj)
    return float(d[..., :2].max()), float(d[..., 2:].max())


def test_open_loop_constant_torques():
    """Tr = (10, -10, 5, -5, 0, 0) N m for 0.3 s (the right foot lands at 27 ms)."""
    hip, ang = differences([RunConfig()], 0.3, cpg=False)
    assert hip < 1e-5  # measured 4.5e-6 m (issue bound 1e-4 m)
    assert ang < 2e-5  # measured 6.6e-6 rad (issue bound 1e-4 rad)


def test_cpg_driven_on_a_ramp():
    """Taga's CPG, u0 = 4.5 on a -2.8 degree ramp, 0.3 s."""
    hip, ang = differences([RunConfig(u0=4.5, ramp_deg=-2.8)], 0.3, cpg=True)
    assert hip < 3e-5  # measured 1.1e-5 m (issue bound 1e-4 m)
    assert ang < 1.5e-4  # measured 6.3e-5 rad (issue bound 5e-4 rad)


def test_open_loop_constant_torques_mass_scale():
    """As the open-loop test with every mass and inertia x 1.2 (paper sec. 4.4): the reference
    scales its masses, MuJoCo its compiled body_mass / body_inertia; same bounds as at 1.0."""
    hip, ang = differences([RunConfig(mass_scale=1.2)], 0.3, cpg=False)
    assert hip < 1e-5  # measured 5.5e-6 m (4.5e-6 m at mass scale 1)
    assert ang < 2e-5  # measured 1.4e-5 rad (6.6e-6 rad at mass scale 1)


def test_cpg_driven_mass_scale():
    """Taga's CPG, u0 = 4 on the level with mass scale 1.2, 0.3 s; the CPG test's bounds.

    (Measured, not tested: u0 = 4.5 at -2.8 degrees with mass scale 1.2 gives 2.6e-5 m and
    3.1e-4 rad, above this file's 1.5e-4 rad bound but within the issue's 5e-4 rad.)
    """
    hip, ang = differences([RunConfig(u0=4.0, mass_scale=1.2)], 0.3, cpg=True)
    assert hip < 3e-5  # measured 5.0e-6 m
    assert ang < 1.5e-4  # measured 5.1e-5 rad


@pytest.mark.slow
def test_cpg_driven_two_seconds():
    """The issue's target: the benchmark's three CPG cases agree to 1 mm on the hip over 2 s.

    Measured (hip, angles): u0 = 4 level 0.19 mm, 0.63 mrad; u0 = 4.5 at -2.8 deg 0.56 mm,
    1.57 mrad; u0 = 6 at +4.2 deg 0.45 mm, 1.85 mrad. About 35 s.
    """
    hip, ang = differences(CPG_CASES, 2.0, cpg=True)
    print(f"\n2 s, 3 CPG cases: hip {hip * 1e3:.3f} mm, angles {ang * 1e3:.3f} mrad")
    assert hip <= 1e-3
    assert ang < 1e-2  # no target in the issue: reported; a loose sanity bound
