"""MujocoEngine's residual input (run_cpg / run_checked ``residual``): N m added to the CPG's
torques at every physics step inside the compiled loop, before the torque limit and the ankle
gate (the Gymnasium envs' ``cpg="residual"``). Units: SI (m, s, N m, rad)."""

from __future__ import annotations

import numpy as np
import pytest

from biped_mj.control.cpg import CPG
from biped_mj.physics.fused_step import Checks
from biped_mj.physics.mujoco_engine import MujocoEngine


def test_residual_is_added_before_the_limit_as_a_python_cpg_adds_it():
    """MujocoEngine.run_cpg's residual: zero gives the CPG's bits; a residual is added where
    a CPG stepped from Python (not the compiled loop's) adds it, before limit and gate."""
    n, nstep = 3, 200
    res = np.array([[5.0, -5.0, 1.0, 0.0, 2.0, 0.0], [0.0] * 6, [-20.0, 3.0, 0.0, 1.0, 0, 0]])

    def run(residual, wrapped):
        eng = MujocoEngine(n, nthread=1, ramp_deg=[0.0, 2.0, -2.0], torque_limit=60.0)
        cpg = CPG(n=n, u0=np.array([4.5, 5.0, 6.0]))
        if wrapped:  # a wrapped step: the engine steps it from Python, one step per call
            inner = cpg.step
            cpg.step = lambda *a, **k: inner(*a, **k)
        eng.run_cpg(cpg, nstep, residual=residual)
        return eng.qpos.copy(), cpg.u.copy()

    plain = run(None, False)
    assert all(np.array_equal(a, b) for a, b in zip(plain, run(np.zeros((n, 6)), False),
                                                    strict=True))  # fmt: skip
    compiled = run(res, False)
    assert not np.array_equal(compiled[0], plain[0])
    assert all(np.array_equal(a, b) for a, b in zip(compiled, run(res, True), strict=True))
    eng = MujocoEngine(2, nthread=1)
    with pytest.raises(ValueError, match=r"residual must have shape \(2, 6\)"):
        eng.run_cpg(CPG(n=2), 1, residual=np.zeros((3, 6)))


def test_run_checked_takes_a_residual_with_a_cpg_only():
    eng = MujocoEngine(1, nthread=1)
    checks = Checks(0, 10, 1 << 62, 1 << 62, np.zeros(1, dtype=np.int64),
                    np.zeros(1, dtype=np.intp), None)  # fmt: skip
    with pytest.raises(ValueError, match="residual is added to a CPG"):
        eng.run_checked(checks, 10, residual=np.zeros((1, 6)))
