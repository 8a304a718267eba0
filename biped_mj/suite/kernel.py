"""The suite's per-physics-step kernel: one simulation's step logic in scalar Python.

Why this module exists
----------------------
The biped's ground, hip damping and knee stop are gated MuJoCo actuators whose gates and touchdown
anchors must be refreshed before EVERY physics step (:mod:`biped_mj.physics.mujoco_engine`), and
Taga's CPG runs at the physics rate. :class:`~biped_mj.physics.mujoco_engine.MujocoEngine` does
that with NumPy over a batch of simulations; the dm_control suite holds ONE simulation on one
MjData, where NumPy's per-call overhead on arrays of 2-6 numbers dominates. This module is the
same step logic for one simulation in float arithmetic: about 3x faster than
``MujocoEngine(1)`` + :class:`~biped_mj.control.cpg.CPG` driven by
:func:`biped_mj.experiments.simulate.simulate` (measured figures in ``tests/test_suite_kernel.py``).
It is a *copy kept for speed*: every rule in it exists first in its home, and the parity tests
in ``tests/test_suite_kernel.py`` hold it to them.

What each part copies, and where the rules and constants come from
-------------------------------------------------------------------
* :meth:`Kernel.run` = :meth:`MujocoEngine.step` / :meth:`MujocoEngine.step_cpg` for one
  simulation: anchors refreshed at the step start for feet above the terrain
  (:func:`biped_mj.physics.ground.refresh_anchors`); hip-damping factor, knee-stop gate, ground
  gates and sinking-damper gate decided at the predicted point ``MIDPOINT * dt`` into the step
  (:data:`biped_mj.physics.mujoco_engine.MIDPOINT`); the plant's ankle gate (Decision D4,
  ``Options.ankle_flight``) on the applied torque, CPG or held action; the actuator layout from
  :data:`biped_mj.physics.model.ACT`; the gains from the :class:`BodyParams`; pi/2 from
  :data:`biped_mj.physics.params.HALF_PI`; the kinematics, terrain height and ground force from
  :func:`biped_mj.physics.geometry.feet_from_q_scalar`,
  :func:`biped_mj.physics.terrain.height_scalar` and
  :func:`biped_mj.physics.ground.vertical_force_scalar`.
* :class:`FastCPG` = :meth:`biped_mj.control.cpg.CPG.step` for one simulation (same equations,
  RK4 over one physics step with the feedback held, midpoint torque hold, ankle gate), the 24
  neuron states advanced as one affine system; it differs from ``CPG.step`` by rounding only.
* :meth:`Kernel.fall_check` = the per-check criteria of :mod:`biped_mj.experiments.success`
  (thresholds from the :class:`SuccessCriteria`, codes from ``REASONS``, tested in
  ``CHECK_ORDER``), run every :data:`CHECK_EVERY` physics steps, the default period of
  :func:`biped_mj.experiments.simulate.simulate`.

State: all of it lives in MjData (qpos, qvel, the anchors in ``mocap_pos`` and ``userdata`` =
[CPG u (12), CPG v (12), held action (6), fall code, fall time]; see :data:`NUSERDATA`), so a
copied or pickled Physics carries it.
"""

from __future__ import annotations

import math

import mujoco as mj
import numpy as np

from biped_mj.control import cpg as cpg_module
from biped_mj.experiments.simulate import check_every_steps
from biped_mj.experiments.success import CHECK_ORDER, REASONS, SuccessCriteria
from biped_mj.physics.geometry import feet_from_q_scalar, qpos_to_q_scalar
from biped_mj.physics.ground import vertical_force_scalar
from biped_mj.physics.model import ACT, NU
from biped_mj.physics.mujoco_engine import MIDPOINT
from biped_mj.physics.params import DT, HALF_PI, BodyParams, Options
from biped_mj.physics.terrain import Terrain, height_scalar, terrain_table

#: physics steps between fall checks: simulate()'s default (1 ms at dt = 1e-4 s)
CHECK_EVERY: int = check_every_steps(DT)

# userdata layout
U, V, ACTION = slice(0, 12), slice(12, 24), slice(24, 30)  #: CPG u, v; held action (N m)
FALL_CODE, FALL_TIME = 30, 31  #: index into REASONS (0 = none yet); time of the fall (s)
NUSERDATA = 32

# the gated actuators form one ctrl block after the torques; positions inside it
TORQUE = ACT["torque"]
GATES = slice(TORQUE.stop, NU)
_N_GATES = GATES.stop - GATES.start
HIP_R, HIP_L = (i - GATES.start for i in range(*ACT["hip_damping"].indices(NU)))
KNEE_R, KNEE_L = (i - GATES.start for i in range(*ACT["knee_stop"].indices(NU)))
GROUND_X_R, GROUND_X_L = (i - GATES.start for i in ACT["ground_x"])
GROUND_Y_R, GROUND_Y_L = (i - GATES.start for i in ACT["ground_y"])
DAMPER_R, DAMPER_L = (i - GATES.start for i in ACT["ground_damper"])
if sorted((HIP_R, HIP_L, KNEE_R, KNEE_L, GROUND_X_R, GROUND_X_L, GROUND_Y_R, GROUND_Y_L,
           DAMPER_R, DAMPER_L)) != list(range(_N_GATES)):  # fmt: skip
    raise ImportError(f"biped_mj.physics.model.ACT no longer has the kernel's layout: {ACT}")

# fall codes, in the order the checks are tested (success.CHECK_ORDER)
_CODE = {name: REASONS.index(name) for name in CHECK_ORDER}

_INF = float("inf")


class FastCPG:
    """:meth:`biped_mj.control.cpg.CPG.step` for one simulation, fused for speed.

    Same equations, same RK4 over one physics step with the feedback held, same midpoint torque
    hold and ankle gate; it differs from ``CPG.step`` only by floating-point rounding (the 24
    neuron states are advanced as one affine system ``z' = A [u, v, y, 1]``). The state
    z = [u (12), v (12)] is passed in and returned.
    """

    def __init__(self, params: cpg_module.CPGParams, options: Options) -> None:
        p = self.p = params
        self.symmetric = options.feedback == "symmetric"
        self.step_gate = options.ankle_gate == "step"
        tau, tau_a = p.time_constants()
        self.inv_tau = 1.0 / tau
        a = np.zeros((24, 37))
        a[:12, :12] = -np.diag(self.inv_tau)
        a[:12, 12:24] = -p.beta * np.diag(self.inv_tau)
        a[:12, 24:36] = self.inv_tau[:, None] * p.weights()
        a[12:, 12:24] = -np.diag(1.0 / tau_a)
        a[12:, 24:36] = np.diag(1.0 / tau_a)
        self.a = a
        self.buf = np.ones(37)
        self.k = np.empty((4, 24))
        self.rk_w = np.array([1.0, 2.0, 2.0, 1.0])
        self.u0 = p.u0

    def feedback(self, th1, th2, th3, th4, w3, w4, hr, hl) -> list[float]:
        """Feed1..Feed12 exactly as biped_mj.control.cpg.feedback, for one state (scalars)."""
        p = self.p
        d1, d2, d3, d4 = th1 - HALF_PI, th2 - HALF_PI, th3 - HALF_PI, th4 - HALF_PI
        hip_r = p.a1 * d1 - p.a2 * d2 + p.a3 * d3 * hr
        hip_l = p.a1 * d2 - p.a2 * d1 + p.a3 * d4 * hl
        f0 = hip_r + p.a4 * hl
        f2 = hip_l + p.a4 * hr
        if self.symmetric:
            f1, f3 = -f0, -f2
        else:
            f1, f3 = -hip_r + p.a4 * hl, -hip_l + p.a4 * hr
        f4 = -p.a5 * d4 * hl
        f6 = -p.a5 * d3 * hr
        f8 = (-p.a6 * d3 - p.a8 * w3) * hr - p.a7 * d4 * hl
        f10 = (-p.a6 * d4 - p.a8 * w4) * hl - p.a7 * d3 * hr
        return [f0, f1, f2, f3, f4, -f4, f6, -f6, f8, -f8, f10, -f10]

    def step(self, z, theta, w3, w4, fgr, fgl, dt):
        """Advance z = [u, v] (24,) by dt; returns (z_new, [Tr1..Tr6])."""
        hr, hl = float(fgr > 0.0), float(fgl > 0.0)
        feed = self.feedback(*theta, w3, w4, hr, hl)
        a, buf, k = self.a, self.buf, self.k
        a[:12, 36] = (np.array(feed) + self.u0) * self.inv_tau
        h = 0.5 * dt  # RK4's half step
        mx, mm = np.maximum, np.matmul
        buf[:24] = z
        mx(z[:12], 0.0, out=buf[24:36])
        mm(a, buf, out=k[0])
        for j, c in ((1, h), (2, h), (3, dt)):
            np.multiply(k[j - 1], c, out=buf[:24])
            buf[:24] += z
            mx(buf[:12], 0.0, out=buf[24:36])
            mm(a, buf, out=k[j])
        zn = z + (dt / 6.0) * (self.rk_w @ k)
        y = np.maximum(0.5 * (z[:12] + zn[:12]), 0.0).tolist()  # the CPG's "midpoint" hold
        p = self.p
        if self.step_gate:
            gr, gl = hr, hl
        else:
            gr, gl = max(fgr, 0.0), max(fgl, 0.0)
        tr = [
            p.p_he * y[1] - p.p_hf * y[0],
            p.p_he * y[3] - p.p_hf * y[2],
            p.p_ke * y[5] - p.p_kf * y[4],
            p.p_ke * y[7] - p.p_kf * y[6],
            (p.p_ae * y[9] - p.p_af * y[8]) * gr,
            (p.p_ae * y[11] - p.p_af * y[10]) * gl,
        ]
        return zn, tr


class Kernel:
    """The per-physics-step update of one biped on one MjData (see the module docstring).

    Args:
        body: lengths and ground/knee gains (the model must have been built from the same).
        options: the model's Decisions (knee form; with a CPG, feedback and ankle gate).
        terrain: the surface the contact sees.
        torque_limit: per-joint |torque| bound (N m) of CPG + residual; inf = none.
        cpg: CPG parameters to run inside the physics (the held action is then a residual), or
            None (the held action is the torque).
        criteria: the success test's thresholds of the fall check.
    """

    def __init__(self, body: BodyParams, options: Options, terrain: Terrain,
                 torque_limit: float, cpg: cpg_module.CPGParams | None,
                 criteria: SuccessCriteria) -> None:  # fmt: skip
        self.body = body
        self.options = options
        self.terrain = terrain
        self.torque_limit = float(torque_limit)
        self.criteria = criteria
        self.flat = terrain.flat
        self.row = terrain_table([terrain])[0].tolist()
        self.cpg = None if cpg is None else FastCPG(cpg, options)

    def terrain_height(self, x: float) -> float:
        """yg(x) (m) of this kernel's terrain (0 on flat ground)."""
        if self.flat:
            return 0.0
        return height_scalar(self.row, x, self.options.terrain)

    def run(self, m: mj.MjModel, d: mj.MjData, nstep: int, step=mj.mj_step) -> None:
        """Advance ``d`` by ``nstep`` physics steps (``step``, default ``mj_step``), refreshing
        gates first.

        Each step is :meth:`MujocoEngine.step` (or ``step_cpg`` with a CPG) for one simulation;
        the fall criteria are checked every :data:`CHECK_EVERY` steps of the episode (and at
        the end state), the first failure recorded in ``userdata``.

        ``step=None`` only *prepares* one step (``nstep`` must be 1): fall check, anchors,
        gates and, with a CPG, its torques written to ``d``, but no ``mj_step``; MuJoCo's own
        physics loop then takes the step (the control callback of
        :mod:`biped_mj.suite.native`).
        """
        if step is None and nstep != 1:
            raise ValueError(f"step=None prepares exactly one step, got nstep={nstep}")
        qpos, qvel, ctrl, mocap, ud = d.qpos, d.qvel, d.ctrl, d.mocap_pos, d.userdata
        b = self.body
        l1, l2, kg, bg, kk, bk = b.l1, b.l2, b.kg, b.bg, b.kk, b.bk
        printed = self.options.knee == "printed"
        yg = self.terrain_height
        flat = self.flat
        at_anchor = self.options.terrain_contact == "anchor"
        dt = m.opt.timestep
        h = MIDPOINT * dt
        to_q, feet = qpos_to_q_scalar, feet_from_q_scalar
        fy = vertical_force_scalar
        hip_r, hip_l, knee_r, knee_l = HIP_R, HIP_L, KNEE_R, KNEE_L
        gx_r, gy_r, gd_r = GROUND_X_R, GROUND_Y_R, DAMPER_R
        gx_l, gy_l, gd_l = GROUND_X_L, GROUND_Y_L, DAMPER_L
        gates_at, torque_at = GATES, TORQUE
        every = CHECK_EVERY
        cpg = self.cpg
        lim = self.torque_limit
        clip = lim != _INF
        # the held action: the torque, or the residual added to the CPG's
        residual = ud[ACTION].tolist()
        gate_ankles = self.options.ankle_flight == "removed"  # Decision D4
        if cpg is not None:
            z = np.array(ud[:24])
            cstep = cpg.step
        k0 = int(round(d.time / dt))
        check = not ud[FALL_CODE]
        gates = [0.0] * _N_GATES
        for i in range(nstep + 1):
            q = to_q(qpos.tolist())
            qd = to_q(qvel.tolist())
            x1, x2, t1, t2, t3, t4 = q
            v1, v2, w1, w2, w3, w4 = qd
            prx, pry, plx, ply, vrx, vry, vlx, vly = feet(q, qd, l1, l2)
            if flat:
                below_r, below_l = pry < 0.0, ply < 0.0
            elif at_anchor:  # the height under the anchors (terrain_contact = anchor)
                below_r, below_l = pry < yg(mocap[0, 0]), ply < yg(mocap[1, 0])
            else:
                below_r, below_l = pry < yg(prx), ply < yg(plx)
            if check and (k0 + i) % every == 0:
                # max |qd| with NaN kept (Python's max drops a NaN that is not first)
                vmax = max(abs(v1), abs(v2), abs(w1), abs(w2), abs(w3), abs(w4))
                if any(v != v for v in qd):
                    vmax = math.nan
                code = self.fall_check(x1, x2, prx, pry, plx, ply, below_r or below_l, vmax)
                if code:
                    ud[FALL_CODE] = code
                    ud[FALL_TIME] = d.time
                    check = False
            if i == nstep:
                break
            # anchors: feet above the terrain at the step start carry their anchor along
            if not below_r:
                mocap[0, 0], mocap[0, 2] = prx, pry
            if not below_l:
                mocap[1, 0], mocap[1, 2] = plx, ply
            # switches and held factors at the step's predicted midpoint
            th1, th2 = t1 + h * w1, t2 + h * w2
            th3, th4 = t3 + h * w3, t4 + h * w4
            mrx, mry, mlx, mly = prx + h * vrx, pry + h * vry, plx + h * vlx, ply + h * vly
            if flat:
                gr, gl = mry < 0.0, mly < 0.0
            elif at_anchor:
                gr, gl = mry < yg(mocap[0, 0]), mly < yg(mocap[1, 0])
            else:
                gr, gl = mry < yg(mrx), mly < yg(mlx)
            gates[hip_r] = abs(th1 - HALF_PI)
            gates[hip_l] = abs(th2 - HALF_PI)
            if printed:  # kk h(-q) - bk f(-q) q', held
                gates[knee_r] = kk * (th1 > th3) - bk * max(th1 - th3, 0.0) * (w3 - w1)
                gates[knee_l] = kk * (th2 > th4) - bk * max(th2 - th4, 0.0) * (w4 - w2)
            else:
                gates[knee_r] = float(th1 > th3)
                gates[knee_l] = float(th2 > th4)
            gates[gx_r] = gates[gy_r] = float(gr)
            gates[gd_r] = float(gr and vry < 0.0)
            gates[gx_l] = gates[gy_l] = float(gl)
            gates[gd_l] = float(gl and vly < 0.0)
            ctrl[gates_at] = gates
            if cpg is not None or gate_ankles:  # vertical forces at the predicted midpoint
                fgr = fy(mry, vry, mocap[0, 2], gr, kg, bg)
                fgl = fy(mly, vly, mocap[1, 2], gl, kg, bg)
            if cpg is not None:  # MujocoEngine.step_cpg: feedback at the predicted midpoint
                z, tr = cstep(z, (th1, th2, th3, th4), w3, w4, fgr, fgl, dt)
                for j in range(6):
                    t = tr[j] + residual[j]
                    tr[j] = (lim if t > lim else (-lim if t < -lim else t)) if clip else t
                if gate_ankles:  # the plant's ankle gate (MujocoEngine.step)
                    tr[4] = tr[4] if fgr > 0.0 else 0.0
                    tr[5] = tr[5] if fgl > 0.0 else 0.0
                ctrl[torque_at] = tr
            elif gate_ankles:  # the held action (already clipped), ankles gated
                ctrl[torque_at.start + 4] = residual[4] if fgr > 0.0 else 0.0
                ctrl[torque_at.start + 5] = residual[5] if fgl > 0.0 else 0.0
            if step is None:  # prepared: the caller's physics loop takes the step
                break
            step(m, d)
        if cpg is not None:
            ud[:24] = z

    def fall_check(self, x1, x2, prx, pry, plx, ply, any_contact, vmax) -> int:
        """The success test's per-check criteria for one state: 0 = passed, else a REASONS index.

        Args: hip x, y; right foot x, y; left foot x, y (m); whether a foot is below the
        terrain; the largest |generalized velocity| (m/s, rad/s).
        """
        c = self.criteria
        hg = self.terrain_height(x1)
        gr, gl = self.terrain_height(prx), self.terrain_height(plx)
        isfinite = math.isfinite
        if not (isfinite(x1) and isfinite(x2) and isfinite(prx) and isfinite(pry)
                and isfinite(plx) and isfinite(ply) and isfinite(vmax)
                and isfinite(hg + gr + gl)):  # fmt: skip
            return _CODE["nonfinite"]
        big = max(abs(x1), abs(x2), abs(prx), abs(pry), abs(plx), abs(ply), vmax)
        if big > c.max_abs_state:
            return _CODE["unstable"]
        if x2 - hg < c.min_hip_height:
            return _CODE["low_hip"]
        if pry > x2 or ply > x2:
            return _CODE["foot_above_hip"]
        if not any_contact and min(pry - gr, ply - gl) > c.max_jump:
            return _CODE["jump"]
        return 0
