"""The batched engine's per-physics-step rules, compiled (numba): state, gates, anchors, torques.

:class:`~biped_mj.physics.mujoco_engine.MujocoEngine` refreshes the gates, held factors and
touchdown anchors of every simulation before each physics step (``mjcb_control`` is
process-global and a ``Batch`` refuses Python callbacks). Each rule is a row function here
(``observe_row``, ``prepare_row``, ``apply_row``): the step loops
(:mod:`biped_mj.physics.fused_step`: the batched one, and ``run_data`` for the one simulation of
a dm_control suite Physics) call them per simulation and step, and the functions
:func:`observe`, :func:`prepare` and :func:`apply_torques` loop them over the active rows for
Python callers (the observation, also the suite's, the tests, a physics-rate controller that is
not the compiled CPG). :func:`height_at` is the terrain height and :func:`_state` the
kinematics (q and the feet) of one simulation: the only per-row forms of those rules.

The rules are those of their homes, written once more in loop form: the kinematics of
:func:`biped_mj.physics.geometry.feet_from_q`, the terrain height of
:func:`biped_mj.physics.terrain.height`, the ground law of :mod:`biped_mj.physics.ground` and the
switches of :meth:`MujocoEngine.step` (see its docstring). ``tests/test_step_kernel.py`` holds
every function here to the NumPy forms (to rounding: the kernel evaluates each formula in the
same order, but NumPy's vectorised ``sin``/``cos`` may differ from libm's in the last bit).

Array conventions: ``qpos``, ``qvel`` (n, 6), ``ctrl`` (n, NU), ``mocap`` (n, 2, 3) are the
Batch's bound arrays (all simulations, possibly strided); ``ids`` (k,) the active simulations
in row order; ``anchor`` (n, 2, 2) the anchors [right, left] x [x, y]; ``table`` (n or 1,
N_CELLS + 2) the padded cell heights (``flat`` skips it); per-row outputs have k rows.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from biped_mj.physics.model import ACT
from biped_mj.physics.params import HALF_PI
from biped_mj.physics.terrain import CELL, N_CELLS, X_START

_TORQUE = ACT["torque"].start
_HIP = ACT["hip_damping"].start
_KNEE = ACT["knee_stop"].start
_GX_R, _GX_L = ACT["ground_x"]
_GY_R, _GY_L = ACT["ground_y"]
_GD_R, _GD_L = ACT["ground_damper"]
if (ACT["torque"].stop - _TORQUE, ACT["hip_damping"].stop - _HIP,
        ACT["knee_stop"].stop - _KNEE) != (6, 2, 2):  # fmt: skip
    raise ImportError(f"biped_mj.physics.model.ACT no longer has the kernel's layout: {ACT}")


@njit(cache=True, inline="always")
def height_at(table, i, flat, linear, x):
    """yg(x) (m) of simulation i: :func:`biped_mj.physics.terrain.height` for one position,
    with the ``"linear"`` reading when ``linear`` (else ``"step"``)."""
    if flat:
        return 0.0
    u = (x - X_START) / CELL
    if not np.isfinite(u):
        return table[i, 0]
    if linear:  # samples at the cell centres, straight lines between them
        u += 0.5
        k = np.floor(u)
        if k < 0.0:
            k = 0.0
        elif k > N_CELLS:
            k = float(N_CELLS)
        f = u - k
        if f < 0.0:
            f = 0.0
        elif f > 1.0:
            f = 1.0
        ik = int(k)
        return table[i, ik] * (1.0 - f) + table[i, ik + 1] * f
    v = np.floor(u)  # a float (math.floor would be an integer)
    v += 1.0
    if v < 0.0:
        v = 0.0
    elif v > N_CELLS + 1:
        v = N_CELLS + 1.0
    return table[i, int(v)]


@njit(cache=True, inline="always")
def _state(qpos, qvel, i, l1, l2, q, qd, f):
    """q, qd (6,) with absolute angles and feet f (8,) = [p_rx, p_ry, p_lx, p_ly, v_rx, v_ry,
    v_lx, v_ly] (m, m/s) of simulation i (:func:`feet_from_q` and :func:`qpos_to_q`)."""
    q[0], q[1], q[2], q[3] = qpos[i, 0], qpos[i, 1], qpos[i, 2], qpos[i, 4]
    q[4], q[5] = qpos[i, 2] + qpos[i, 3], qpos[i, 4] + qpos[i, 5]
    qd[0], qd[1], qd[2], qd[3] = qvel[i, 0], qvel[i, 1], qvel[i, 2], qvel[i, 4]
    qd[4], qd[5] = qvel[i, 2] + qvel[i, 3], qvel[i, 4] + qvel[i, 5]
    c1, s1, c2, s2 = math.cos(q[2]), math.sin(q[2]), math.cos(q[3]), math.sin(q[3])
    c3, s3, c4, s4 = math.cos(q[4]), math.sin(q[4]), math.cos(q[5]), math.sin(q[5])
    f[0] = q[0] + l1 * c1 + l2 * c3
    f[1] = q[1] - l1 * s1 - l2 * s3
    f[2] = q[0] + l1 * c2 + l2 * c4
    f[3] = q[1] - l1 * s2 - l2 * s4
    f[4] = qd[0] - l1 * s1 * qd[2] - l2 * s3 * qd[4]
    f[5] = qd[1] - l1 * c1 * qd[2] - l2 * c3 * qd[4]
    f[6] = qd[0] - l1 * s2 * qd[3] - l2 * s4 * qd[5]
    f[7] = qd[1] - l1 * c2 * qd[3] - l2 * c4 * qd[5]


@njit(cache=True, inline="always")
def _refresh_anchor(anchor, table, i, s, flat, linear, at_anchor, px, py):
    """Whether foot s of simulation i at (px, py) is below the terrain at the step start (read
    under its anchor's x with ``at_anchor``, D8); a foot above it carries its anchor along."""
    below = py < height_at(table, i, flat, linear, anchor[i, s, 0] if at_anchor else px)
    if not below:
        anchor[i, s, 0], anchor[i, s, 1] = px, py
    return below


@njit(cache=True, inline="always")
def observe_row(qpos, qvel, i, anchor, table, flat, linear, at_anchor, l1, l2, kg, bg, q, qd,
                 f, contact, fg):  # fmt: skip
    """The step-start observation of simulation i into q, qd (6,), feet f (8,) (as
    :func:`_state`), contact (2,) and fg (4,) = Fg1..Fg4 (N); refreshes the anchors of its feet
    above the terrain (the step starts here, as in the reference)."""
    _state(qpos, qvel, i, l1, l2, q, qd, f)
    for s in range(2):
        px, py, vx, vy = f[2 * s], f[2 * s + 1], f[4 + 2 * s], f[5 + 2 * s]
        below = _refresh_anchor(anchor, table, i, s, flat, linear, at_anchor, px, py)
        contact[s] = below
        if below:  # ground.forces
            fg[2 * s] = -kg * (px - anchor[i, s, 0]) - bg * vx
            fg[2 * s + 1] = -kg * (py - anchor[i, s, 1]) + bg * max(0.0, -vy)
        else:
            fg[2 * s] = 0.0
            fg[2 * s + 1] = 0.0


@njit(cache=True)
def observe(qpos, qvel, ids, anchor, table, flat, linear, at_anchor, l1, l2, kg, bg, q, qd, feet,
            feet_vel, contact, fg):  # fmt: skip
    """The step-start observation of the active rows, written into q, qd (k, 6), feet,
    feet_vel (k, 2, 2), contact (k, 2) and fg (k, 4) (:func:`observe_row` per row).
    ``linear``: the terrain reading; ``at_anchor``: the contact test reads the terrain under
    the anchor's x (Decision D8)."""
    qi, qdi, f = np.empty(6), np.empty(6), np.empty(8)
    below, fgi = np.empty(2, dtype=np.bool_), np.empty(4)
    for j in range(ids.shape[0]):
        observe_row(qpos, qvel, ids[j], anchor, table, flat, linear, at_anchor, l1, l2, kg, bg,
                     qi, qdi, f, below, fgi)  # fmt: skip
        for c in range(6):
            q[j, c], qd[j, c] = qi[c], qdi[c]
        for s in range(2):
            feet[j, s, 0], feet[j, s, 1] = f[2 * s], f[2 * s + 1]
            feet_vel[j, s, 0], feet_vel[j, s, 1] = f[4 + 2 * s], f[5 + 2 * s]
            contact[j, s] = below[s]
        for c in range(4):
            fg[j, c] = fgi[c]


@njit(cache=True, inline="always")
def prepare_row(qpos, qvel, i, j, anchor, table, flat, linear, at_anchor, l1, l2, kg, bg, kk,
                 bk, printed, h, ctrl, mocap, theta_mid, omega_shank, fg_mid, qi, qdi,
                 f):  # fmt: skip
    """:func:`prepare` for simulation i, whose outputs are row j; qi, qdi (6,), f (8,) are
    scratch."""
    _state(qpos, qvel, i, l1, l2, qi, qdi, f)
    for c in range(4):
        theta_mid[j, c] = qi[2 + c] + h * qdi[2 + c]
    omega_shank[j, 0], omega_shank[j, 1] = qdi[4], qdi[5]
    for s in range(2):
        px, py, vx, vy = f[2 * s], f[2 * s + 1], f[4 + 2 * s], f[5 + 2 * s]
        _refresh_anchor(anchor, table, i, s, flat, linear, at_anchor, px, py)
        mx, my = px + h * vx, py + h * vy
        gate = my < height_at(table, i, flat, linear, anchor[i, s, 0] if at_anchor else mx)
        g = 1.0 if gate else 0.0
        ctrl[i, _GX_R if s == 0 else _GX_L] = g
        ctrl[i, _GY_R if s == 0 else _GY_L] = g
        ctrl[i, _GD_R if s == 0 else _GD_L] = 1.0 if (gate and vy < 0.0) else 0.0
        mocap[i, s, 0], mocap[i, s, 2] = anchor[i, s, 0], anchor[i, s, 1]
        # the vertical force of ground.forces at the predicted point, with the step-start
        # velocity (what MujocoEngine.step_cpg gives the CPG)
        fg_mid[j, s] = (-kg * (my - anchor[i, s, 1]) + bg * max(0.0, -vy)) * g
        th_thigh, th_shank = theta_mid[j, s], theta_mid[j, 2 + s]
        ctrl[i, _HIP + s] = abs(th_thigh - HALF_PI)
        hyper = th_thigh > th_shank  # the knee hyperextended
        if printed:  # Q_knee = kk h(-q) - bk f(-q) q', held
            qk_dot = qdi[4 + s] - qdi[2 + s]
            ctrl[i, _KNEE + s] = kk * hyper - bk * max(th_thigh - th_shank, 0.0) * qk_dot
        else:
            ctrl[i, _KNEE + s] = 1.0 if hyper else 0.0


@njit(cache=True)
def prepare(qpos, qvel, ids, anchor, table, flat, linear, at_anchor, l1, l2, kg, bg, kk, bk,
            printed, h, ctrl, mocap, theta_mid, omega_shank, fg_mid):  # fmt: skip
    """Everything of a physics step but the motor torques, for the active rows.

    Refreshes the anchors of feet above the terrain; writes into ``ctrl`` the hip-damping
    factors |theta - pi/2|, the knee-stop gates (``printed``: the held printed torque), the
    ground gates and the sinking-damper gates, decided at ``h`` (s) into the step (predicted
    from the step-start state: positions + h velocities), and the anchors into ``mocap``.
    Returns, per row, the feedback the CPG reads at that point: limb angles theta_mid (k, 4)
    (rad), shank rates omega_shank (k, 2) (rad/s, at the step start) and the vertical ground
    forces fg_mid (k, 2) = Fg2, Fg4 (N).
    """
    qi, qdi, f = np.empty(6), np.empty(6), np.empty(8)
    for j in range(ids.shape[0]):
        prepare_row(qpos, qvel, ids[j], j, anchor, table, flat, linear, at_anchor, l1, l2, kg,
                     bg, kk, bk, printed, h, ctrl, mocap, theta_mid, omega_shank, fg_mid, qi,
                     qdi, f)  # fmt: skip


@njit(cache=True, inline="always")
def apply_row(i, j, torque, limit, clip, gate_ankles, fg_mid, ctrl, applied):
    """:func:`apply_torques` for simulation i, row j."""
    for c in range(6):
        t = torque[j, c]
        if clip:
            lim = limit[i, c]
            t = lim if t > lim else (-lim if t < -lim else t)
        if gate_ankles and c >= 4 and not fg_mid[j, c - 4] > 0.0:
            t = 0.0
        ctrl[i, _TORQUE + c] = t
        applied[j, c] = t


@njit(cache=True)
def apply_torques(ids, torque, limit, clip, gate_ankles, fg_mid, ctrl, applied):
    """Motor torques Tr1..Tr6 (k, 6) (N m) into ``ctrl``: clipped to ``limit`` (n, 6) when
    ``clip``, the ankle torque of a foot whose vertical ground force fg_mid (k, 2) is not
    positive removed when ``gate_ankles`` (the plant's ankle gate); ``applied`` (k, 6) gets
    what was applied."""
    for j in range(ids.shape[0]):
        apply_row(ids[j], j, torque, limit, clip, gate_ankles, fg_mid, ctrl, applied)
