"""The CPG's compiled step (numba), the home of its arithmetic: :func:`step_block`.

:class:`biped_mj.control.cpg.CPG` (the controller: parameters, state, ``step``) calls it
through its block loop, and :mod:`biped_mj.physics.fused_step` inside the step loop. The
equations are those of :mod:`biped_mj.control.cpg` (docs/model.md, "The CPG"); the constants
arrive as one tuple, :func:`kernel_params` (the sparse forms of W^T, K and P of
:func:`sparse_columns`, beta, 1/tau, 1/tau', the torque hold and the ankle-gate form).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from biped_mj.physics.params import HALF_PI

#: rows per block of the compiled step: its scratch arrays (12 x block) stay in the L1 cache
BLOCK = 64


def sparse_columns(m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The nonzeros of ``m`` (r, c) by column: (ptr (c + 1,), row index, value), for
    ``out[col] = sum(a[row] * value)`` loops over a sparse matrix product ``a @ m``."""
    ptr, idx, val = [0], [], []
    for col in range(m.shape[1]):
        rows = np.flatnonzero(m[:, col])
        idx.extend(rows.tolist())
        val.extend(m[rows, col].tolist())
        ptr.append(len(idx))
    return np.array(ptr, np.int64), np.array(idx, np.int64), np.array(val, float)


def kernel_params(wt: np.ndarray, k: np.ndarray, p: np.ndarray, beta: float,
                  inv_tau: np.ndarray, inv_tau_a: np.ndarray, midpoint: bool,
                  force_gate: bool) -> tuple:  # fmt: skip
    """:func:`step_block`'s ``prm`` from the dense W^T (12, 12), K (20, 12) and P (12, 6),
    beta, 1/tau and 1/tau' (12,) (1/s), the torque hold (the midpoint state's torque, else the
    start state's) and the ankle-gate form (``force_gate``: max(0, Fg), else h(Fg))."""
    return (*sparse_columns(wt), *sparse_columns(k), *sparse_columns(p), float(beta),
            np.asarray(inv_tau, dtype=float), np.asarray(inv_tau_a, dtype=float),
            bool(midpoint), bool(force_gate))  # fmt: skip


def idle_params() -> tuple:
    """A ``prm`` of the types :func:`kernel_params` gives, for a loop that runs no CPG (so that
    the loop is compiled once)."""
    return kernel_params(np.zeros((12, 12)), np.zeros((20, 12)), np.zeros((12, 6)), 0.0,
                         np.ones(12), np.ones(12), True, False)  # fmt: skip


@njit(cache=True, inline="always")
def _rate(m, u, v, drive, wt_ptr, wt_idx, wt_val, beta, inv_tau, inv_tau_a, y, du, dv):
    """(u', v') of m simulations, neuron-major (12, block), into du, dv: ``CPG._rate``'s
    operations in its order (so the same rounding), each a loop over the rows that vectorises."""
    for c in range(12):
        for j in range(m):
            y[c, j] = max(u[c, j], 0.0)
    for r in range(12):
        for j in range(m):
            du[r, j] = 0.0
        for e in range(wt_ptr[r], wt_ptr[r + 1]):
            w, src = wt_val[e], wt_idx[e]
            for j in range(m):
                du[r, j] += y[src, j] * w
        a, b = inv_tau[r], inv_tau_a[r]
        for j in range(m):
            du[r, j] = ((du[r, j] - u[r, j]) - beta * v[r, j] + drive[r, j]) * a
            dv[r, j] = (y[r, j] - v[r, j]) * b


@njit(cache=True, inline="always")
def _axpy(m, x, a, d, out):
    """out = x + a d over (12, m)."""
    for c in range(12):
        for j in range(m):
            out[c, j] = x[c, j] + a * d[c, j]


@njit(cache=True)
def cpg_scratch():
    """Scratch arrays (z, drive, scratch) of :func:`step_block` for one block (one per
    thread)."""
    return np.empty((20, BLOCK)), np.empty((12, BLOCK)), np.empty((13, 12, BLOCK))


@njit(cache=True, inline="always")
def step_block(b0, m, status, u, v, u0, theta, omega_shank, fg_vertical, dt, prm, z, drive,
               scratch, un, vn, tr):  # fmt: skip
    """``CPG.step`` (:mod:`biped_mj.control.cpg`) for the m <= :data:`BLOCK` rows b0.. of
    every array: the feedback held, RK4 over dt, the torque of the midpoint (or start) state,
    the ankle gate. The rows are worked neuron-major, so that every loop runs over contiguous
    rows; a row whose ``status`` is not 0 is computed but its un, vn are not written (a
    simulation that stopped keeps its state). ``un``, ``vn`` may be ``u``, ``v``: the block's
    rows are read before any is written. ``prm`` = :func:`kernel_params`; z, drive, scratch
    from :func:`cpg_scratch`.
    """
    (wt_ptr, wt_idx, wt_val, k_ptr, k_idx, k_val, p_ptr, p_idx, p_val, beta, inv_tau,
     inv_tau_a, midpoint, force_gate) = prm  # fmt: skip
    uu, vv, y, ua, va = scratch[0], scratch[1], scratch[2], scratch[3], scratch[4]
    k1u, k1v, k2u, k2v = scratch[5], scratch[6], scratch[7], scratch[8]
    k3u, k3v, k4u, k4v = scratch[9], scratch[10], scratch[11], scratch[12]
    h, s = 0.5 * dt, dt / 6.0
    for j in range(m):
        row = b0 + j
        st_r = 1.0 if fg_vertical[row, 0] > 0.0 else 0.0
        st_l = 1.0 if fg_vertical[row, 1] > 0.0 else 0.0
        for c in range(4):
            z[c, j] = theta[row, c] - HALF_PI
        z[4, j], z[5, j] = omega_shank[row, 0], omega_shank[row, 1]
        for c in range(6):
            z[6 + c, j] = z[c, j] * st_r
            z[12 + c, j] = z[c, j] * st_l
        z[18, j], z[19, j] = st_r, st_l
        for c in range(12):
            uu[c, j], vv[c, j] = u[row, c], v[row, c]
    for r in range(12):  # drive = Feed + u0, Feed = z @ K
        for j in range(m):
            drive[r, j] = 0.0
        for e in range(k_ptr[r], k_ptr[r + 1]):
            w, src = k_val[e], k_idx[e]
            for j in range(m):
                drive[r, j] += z[src, j] * w
        for j in range(m):
            drive[r, j] += u0[b0 + j]
    _rate(m, uu, vv, drive, wt_ptr, wt_idx, wt_val, beta, inv_tau, inv_tau_a, y, k1u, k1v)
    _axpy(m, uu, h, k1u, ua)
    _axpy(m, vv, h, k1v, va)
    _rate(m, ua, va, drive, wt_ptr, wt_idx, wt_val, beta, inv_tau, inv_tau_a, y, k2u, k2v)
    _axpy(m, uu, h, k2u, ua)
    _axpy(m, vv, h, k2v, va)
    _rate(m, ua, va, drive, wt_ptr, wt_idx, wt_val, beta, inv_tau, inv_tau_a, y, k3u, k3v)
    _axpy(m, uu, dt, k3u, ua)
    _axpy(m, vv, dt, k3v, va)
    _rate(m, ua, va, drive, wt_ptr, wt_idx, wt_val, beta, inv_tau, inv_tau_a, y, k4u, k4v)
    for c in range(12):
        for j in range(m):
            un_c = uu[c, j] + s * ((((k2u[c, j] + k3u[c, j]) * 2.0) + k1u[c, j]) + k4u[c, j])
            vn_c = vv[c, j] + s * ((((k2v[c, j] + k3v[c, j]) * 2.0) + k1v[c, j]) + k4v[c, j])
            if status[b0 + j] == 0:
                un[b0 + j, c], vn[b0 + j, c] = un_c, vn_c
            y[c, j] = max(0.5 * (uu[c, j] + un_c) if midpoint else uu[c, j], 0.0)
    for j in range(m):
        row = b0 + j
        for col in range(6):
            acc = 0.0
            for e in range(p_ptr[col], p_ptr[col + 1]):
                acc += y[p_idx[e], j] * p_val[e]
            tr[row, col] = acc
        for a in range(2):
            f = fg_vertical[row, a]
            if force_gate:
                tr[row, 4 + a] *= max(f, 0.0)
            else:
                tr[row, 4 + a] *= 1.0 if f > 0.0 else 0.0
