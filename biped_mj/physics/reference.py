"""NumPy reference of the Taga biped in maximal coordinates x1..x14 (docs/model.md, verbatim).

Newton-Euler equations of the hip point mass and the four segments with the 8 constraint
forces F1..F8 as unknowns: the accelerations are linear in F, ``x'' = P(x) F + Q(x, x', T, Fg)``,
and the twice-differentiated joint constraints read ``C(x) x'' = D(x, x')``, so

    F = (C P)^-1 (D - C Q),     x'' = P F + Q.

Integration: classical RK4 on (x, x', u, v) at dt = 1e-4 s. Contact (``y < yg(x)``) and every
other switch (knee stop, ankle gate, stance feedback) is evaluated at every RK stage; the
touchdown anchors are refreshed once per step, at its start, for a foot above the terrain.

Constraint stabilisation (Baumgarte): the constraint rows are ``c'' + 2 alpha c' + alpha^2 c = 0``
with ``alpha = Options.stabilization`` (500 1/s), i.e. ``D = -J' x' - 2 alpha J x' - alpha^2 c``.
With it the joint constraints hold below 1e-7 m over a 10 s CPG walk (max 3.5e-8 m measured at
u0 = 4.5); with ``stabilization=0`` the error grows without bound: it passes 1e-6 m after about
0.6 s and 1e-3 m by 10 s (measured: ``benchmarks/constraint_drift.py``).

Ramps tilt gravity in the robot frame: ``g_vec = g (-sin r, -cos r)``; the ground stays y = 0.

Every array has a leading dimension B (simulations). The engine can drop simulations that
failed (``select``) so that they stop costing time.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from biped_mj.physics import ground
from biped_mj.physics.geometry import feet_from_x, q_to_x, x_to_q
from biped_mj.physics.observation import Observation
from biped_mj.physics.params import DT, HALF_PI, BodyParams, Options, initial_q, torque_limits
from biped_mj.physics.terrain import Terrain, terrain_table


def gravity_components(ramp_deg: np.ndarray, g: float) -> tuple[np.ndarray, np.ndarray]:
    """Gravity in the slope frame, (gx, gy) = g (-sin r, -cos r), each (B,) (m/s^2)."""
    r = np.deg2rad(np.asarray(ramp_deg, dtype=float))
    return -g * np.sin(r), -g * np.cos(r)


class ReferenceEngine:
    """Batched RK4 integration of the maximal-coordinate equations.

    Args:
        n: number of simulations.
        body: physical parameters (shared by all simulations, but see ``mass_scale``).
        options: docs/model.md's Decisions.
        ramp_deg: (n,) or scalar ramp angle, positive uphill (degrees).
        terrains: n Terrain objects (or one for all); None = flat.
        mass_scale: (n,) or scalar factor on every mass and inertia.
        torque_limit: |torque| limit (N m; inf = none): scalar, (n,) per simulation, or (n, 6)
            / (1, 6) per joint (:func:`biped_mj.physics.params.torque_limits`).
        dt: time step (s).
    """

    def __init__(
        self,
        n: int = 1,
        body: BodyParams | None = None,
        options: Options | None = None,
        ramp_deg: float | np.ndarray = 0.0,
        terrains: list[Terrain] | Terrain | None = None,
        mass_scale: float | np.ndarray = 1.0,
        torque_limit: float | np.ndarray = np.inf,
        dt: float = DT,
    ) -> None:
        self.body = body or BodyParams()
        self.options = options or Options()
        self.n = n
        self.dt = float(dt)
        b = self.body
        vec = lambda a: np.broadcast_to(np.asarray(a, dtype=float), (n,)).copy()  # noqa: E731
        ms = vec(mass_scale)
        self.M, self.m1, self.m2 = b.M * ms, b.m1 * ms, b.m2 * ms
        self.I1, self.I2 = b.I1 * ms, b.I2 * ms
        self.gx, self.gy = gravity_components(vec(ramp_deg), b.g)
        self.torque_limit = torque_limits(torque_limit, n)
        if isinstance(terrains, Terrain):
            terrains = [terrains] * n
        self.table = None
        if terrains is not None and any(not t.flat for t in terrains):
            self.table = terrain_table(terrains)
        self.ids = np.arange(n)  # original index of each active row
        self.t = 0.0
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, q: np.ndarray | None = None, qd: np.ndarray | None = None) -> None:
        """Set the state from generalized coordinates (default: the paper's initial state)."""
        k = len(self.ids)
        q = np.broadcast_to(initial_q() if q is None else q, (k, 6))
        qd = np.zeros((k, 6)) if qd is None else np.broadcast_to(qd, (k, 6))
        self.x, self.xd = q_to_x(q, qd, self.body)
        self.x, self.xd = self.x.copy(), self.xd.copy()
        self.t = 0.0
        # every anchor starts at its foot, also for a foot that starts below a rough cell
        self.anchor = feet_from_x(self.x, self.xd, self.body)[0].copy()

    def select(self, keep: np.ndarray) -> None:
        """Keep only the active rows ``keep`` (local indices or a boolean mask)."""
        for name in ("x", "xd", "anchor", "M", "m1", "m2", "I1", "I2", "gx", "gy",
                     "torque_limit", "ids"):  # fmt: skip
            setattr(self, name, getattr(self, name)[keep])
        if self.table is not None:
            self.table = self.table[keep]

    def snapshot(self, rows: np.ndarray | None = None) -> dict[str, Any]:
        """The dynamic state of active rows ``rows`` (local indices, may repeat; default all),
        as copies: maximal coordinates ``x``, ``xd`` (k, 14), ground anchors (k, 2, 2) (m) and
        the clock ``t`` (s). :meth:`restore` on an engine of ``len(rows)`` simulations with
        the same per-simulation settings continues exactly as this one would have."""
        idx = slice(None) if rows is None else np.asarray(rows, dtype=np.intp)
        return {"x": self.x[idx].copy(), "xd": self.xd[idx].copy(),
                "anchor": self.anchor[idx].copy(), "t": float(self.t)}  # fmt: skip

    def restore(self, state: dict[str, Any]) -> None:
        """Set the active simulations to the rows of a :meth:`snapshot` (one per row)."""
        if len(state["x"]) != self.active:
            raise ValueError(f"a snapshot of {len(state['x'])} simulations for {self.active}")
        self.x = np.array(state["x"], dtype=float)
        self.xd = np.array(state["xd"], dtype=float)
        self.anchor = np.array(state["anchor"], dtype=float)
        self.t = float(state["t"])

    def set_generalized(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Overwrite the active simulations' q, qd (k, 6) (absolute angles) as a consistent
        maximal state; anchors and clock are kept (a perturbation)."""
        self.x, self.xd = q_to_x(q, qd, self.body)

    @property
    def active(self) -> int:
        return len(self.ids)

    # ------------------------------------------------------------------ ground
    def _refresh(self) -> None:
        p, _ = feet_from_x(self.x, self.xd, self.body)
        ground.refresh_anchors(self.anchor, p, self._below(p))

    def _below(self, p: np.ndarray) -> np.ndarray:
        """Feet below the terrain (Decisions D7, D8: the reading, and under the anchor)."""
        at = self.anchor if self.options.terrain_contact == "anchor" else None
        return ground.below(p, self.table, self.options.terrain, at)

    def ground_forces(self, x: np.ndarray, xd: np.ndarray):
        """(Fg (k, 2, 2), below (k, 2), feet, feet_vel) at a state, with the current anchors."""
        p, v = feet_from_x(x, xd, self.body)
        is_below = self._below(p)
        fg = ground.forces(p, v, self.anchor, is_below, self.body.kg, self.body.bg)
        return fg, is_below, p, v

    def observe(self) -> Observation:
        fg, is_below, p, v = self.ground_forces(self.x, self.xd)
        q, qd = x_to_q(self.x, self.xd)
        return Observation(self.t, q, qd, p, v, fg.reshape(-1, 4), is_below, self.body,
                           self.x, self.xd)  # fmt: skip

    def step_cpg(self, cpg, obs: Observation | None = None) -> np.ndarray:
        """One step with the CPG integrated inside the RK4 stages; returns the step-start torque."""
        self.step(cpg=cpg)
        return self.last_torque

    # ------------------------------------------------------------------ dynamics
    def constraint_error(self, x: np.ndarray | None = None) -> np.ndarray:
        """The 8 joint-constraint residuals c(x) (k, 8) (m)."""
        x = self.x if x is None else x
        h1, h2 = 0.5 * self.body.l1, 0.5 * self.body.l2
        c = np.empty((x.shape[0], 8))
        for leg, (cx, cy, a, sx, sy, s) in enumerate(((2, 3, 4, 8, 9, 10), (5, 6, 7, 11, 12, 13))):
            ca, sa = np.cos(x[:, a]), np.sin(x[:, a])
            cs, ss = np.cos(x[:, s]), np.sin(x[:, s])
            c[:, 2 * leg] = x[:, cx] - h1 * ca - x[:, 0]
            c[:, 2 * leg + 1] = x[:, cy] + h1 * sa - x[:, 1]
            c[:, 4 + 2 * leg] = x[:, cx] + h1 * ca - x[:, sx] + h2 * cs
            c[:, 5 + 2 * leg] = x[:, cy] - h1 * sa - x[:, sy] - h2 * ss
        return c

    def joint_torques(self, x: np.ndarray, xd: np.ndarray, tr: np.ndarray) -> np.ndarray:
        """Torques (k, 4) on x5, x8, x11, x14 from motors, hip damping and the knees (N m)."""
        b, opt = self.body, self.options
        out = np.empty((x.shape[0], 4))
        for leg, (a, s) in enumerate(((4, 10), (7, 13))):
            sdiff = x[:, a] - x[:, s]  # > 0: knee hyperextended
            ds = xd[:, a] - xd[:, s]
            hyper = sdiff > 0.0
            if opt.knee == "spring":
                stop = b.kk * np.maximum(sdiff, 0.0) + (b.b2 + b.bk * hyper) * ds
            else:  # printed: -kk h() - (b2 + bk f()) (...)
                stop = b.kk * hyper + (b.b2 + b.bk * np.maximum(sdiff, 0.0)) * ds
            hip_damp = b.b1 * np.abs(x[:, a] - HALF_PI) * xd[:, a]
            out[:, leg] = -hip_damp - stop + tr[:, leg] + tr[:, 2 + leg]
            out[:, 2 + leg] = stop - tr[:, 2 + leg] - tr[:, 4 + leg]
        return out

    def accelerations(
        self, x: np.ndarray, xd: np.ndarray, tr: np.ndarray, fg: np.ndarray
    ) -> np.ndarray:
        """x'' (k, 14) for torques Tr1..Tr6 (k, 6) and ground forces (k, 2, 2)."""
        k = x.shape[0]
        h1, h2 = 0.5 * self.body.l1, 0.5 * self.body.l2
        alpha = self.options.stabilization
        iM, im1, im2 = 1.0 / self.M, 1.0 / self.m1, 1.0 / self.m2
        iI1, iI2 = 1.0 / self.I1, 1.0 / self.I2
        ang = x[:, [4, 7, 10, 13]]
        w = xd[:, [4, 7, 10, 13]]
        cs, sn = np.cos(ang), np.sin(ang)
        tq = self.joint_torques(x, xd, tr)

        # P (k, 14, 8): accelerations per unit constraint force
        P = np.zeros((k, 14, 8))
        P[:, 0, 0] = P[:, 0, 2] = iM
        P[:, 1, 1] = P[:, 1, 3] = iM
        for leg in range(2):
            cx, cy, a, sx, sy, s = (2, 3, 4, 8, 9, 10) if leg == 0 else (5, 6, 7, 11, 12, 13)
            fh, fk = 2 * leg, 4 + 2 * leg  # F1/F3 (hip) and F5/F7 (knee) column of the leg
            P[:, cx, fh] = -im1
            P[:, cx, fk] = im1
            P[:, cy, fh + 1] = -im1
            P[:, cy, fk + 1] = im1
            P[:, a, fh] = P[:, a, fk] = -h1 * sn[:, leg] * iI1
            P[:, a, fh + 1] = P[:, a, fk + 1] = -h1 * cs[:, leg] * iI1
            P[:, sx, fk] = -im2
            P[:, sy, fk + 1] = -im2
            P[:, s, fk] = -h2 * sn[:, 2 + leg] * iI2
            P[:, s, fk + 1] = -h2 * cs[:, 2 + leg] * iI2

        # Q (k, 14): everything but the constraint forces
        Q = np.empty((k, 14))
        gx, gy = self.gx, self.gy
        Q[:, 0] = gx
        Q[:, 1] = gy
        for leg in range(2):
            cx, cy, a, sx, sy, s = (2, 3, 4, 8, 9, 10) if leg == 0 else (5, 6, 7, 11, 12, 13)
            fgx, fgy = fg[:, leg, 0], fg[:, leg, 1]
            Q[:, cx] = gx
            Q[:, cy] = gy
            Q[:, a] = tq[:, leg] * iI1
            Q[:, sx] = fgx * im2 + gx
            Q[:, sy] = fgy * im2 + gy
            moment = 0.0
            if self.options.ground_moment:
                moment = h2 * (fgx * sn[:, 2 + leg] + fgy * cs[:, 2 + leg])
            Q[:, s] = (tq[:, 2 + leg] - moment) * iI2

        # constraint Jacobian C = J (k, 8, 14) and D = -J' x' - 2 a J x' - a^2 c
        J = np.zeros((k, 8, 14))
        D = np.empty((k, 8))
        for leg in range(2):
            cx, cy, a, sx, sy, s = (2, 3, 4, 8, 9, 10) if leg == 0 else (5, 6, 7, 11, 12, 13)
            r = 2 * leg  # hip rows 0,1 (right) / 2,3 (left)
            kr = 4 + 2 * leg  # knee rows
            ca, sa, ct, st = cs[:, leg], sn[:, leg], cs[:, 2 + leg], sn[:, 2 + leg]
            wa, wt = w[:, leg], w[:, 2 + leg]
            J[:, r, cx] = 1.0
            J[:, r, a] = h1 * sa
            J[:, r, 0] = -1.0
            J[:, r + 1, cy] = 1.0
            J[:, r + 1, a] = h1 * ca
            J[:, r + 1, 1] = -1.0
            J[:, kr, cx] = 1.0
            J[:, kr, a] = -h1 * sa
            J[:, kr, sx] = -1.0
            J[:, kr, s] = -h2 * st
            J[:, kr + 1, cy] = 1.0
            J[:, kr + 1, a] = -h1 * ca
            J[:, kr + 1, sy] = -1.0
            J[:, kr + 1, s] = -h2 * ct
            D[:, r] = -h1 * ca * wa**2
            D[:, r + 1] = h1 * sa * wa**2
            D[:, kr] = h1 * ca * wa**2 + h2 * ct * wt**2
            D[:, kr + 1] = -h1 * sa * wa**2 - h2 * st * wt**2
        if alpha > 0.0:
            cdot = np.einsum("kij,kj->ki", J, xd)
            D -= 2.0 * alpha * cdot + alpha**2 * self.constraint_error(x)
        CP = J @ P
        rhs = D - np.einsum("kij,kj->ki", J, Q)
        F = np.linalg.solve(CP, rhs[..., None])[..., 0]
        return np.einsum("kij,kj->ki", P, F) + Q

    # ------------------------------------------------------------------ stepping
    def _clip(self, tr: np.ndarray) -> np.ndarray:
        if np.all(np.isinf(self.torque_limit)):
            return tr
        return np.clip(tr, -self.torque_limit, self.torque_limit)

    def _plant(self, tr: np.ndarray, fg_vertical: np.ndarray) -> np.ndarray:
        """The torques that act: clipped, and with the ankle torque of a foot whose vertical
        ground force is not positive removed (Decision D4, ``Options.ankle_flight``)."""
        tr = self._clip(tr)
        if self.options.ankle_flight == "removed":
            tr = tr.copy()
            tr[:, 4:6] *= fg_vertical > 0.0
        return tr

    def step(self, torque: np.ndarray | None = None, cpg=None) -> None:
        """Advance every active simulation by one RK4 step of ``dt``.

        Args:
            torque: (k, 6) Tr1..Tr6 held over the step (N m); None = zero.
            cpg: a :class:`biped_mj.control.cpg.CPG` integrated *with* the robot: its neurons are
                part of the RK4 state and its torques, feedback and gates are evaluated at every
                stage (docs/model.md's formulation). Mutually exclusive with ``torque``.
        """
        dt = self.dt
        x0, v0 = self.x, self.xd
        if cpg is None:
            tr = np.zeros((x0.shape[0], 6)) if torque is None else self._clip(np.asarray(torque))

            def f(x, v):
                fg, _, _, _ = self.ground_forces(x, v)
                return v, self.accelerations(x, v, self._plant(tr, fg[:, :, 1]), fg)

            k1 = f(x0, v0)
            k2 = f(x0 + 0.5 * dt * k1[0], v0 + 0.5 * dt * k1[1])
            k3 = f(x0 + 0.5 * dt * k2[0], v0 + 0.5 * dt * k2[1])
            k4 = f(x0 + dt * k3[0], v0 + dt * k3[1])
            self.x = x0 + dt / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            self.xd = v0 + dt / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        else:
            if torque is not None:
                raise ValueError("give either torque or cpg, not both")
            u0v, v0v, ex = cpg.u, cpg.v, cpg.u0
            self.last_torque = None

            def f(x, v, u, a):
                fg, _, _, _ = self.ground_forces(x, v)
                fgy = fg[:, :, 1]
                tr = self._plant(cpg.torques(u, fgy), fgy)
                if self.last_torque is None:
                    self.last_torque = tr
                feed = cpg.feedback(x[:, [4, 7, 10, 13]], v[:, [10, 13]], fgy)
                du, da = cpg.derivative(u, a, feed, ex)
                return v, self.accelerations(x, v, tr, fg), du, da

            s0 = (x0, v0, u0v, v0v)
            k1 = f(*s0)
            k2 = f(*(s + 0.5 * dt * d for s, d in zip(s0, k1, strict=True)))
            k3 = f(*(s + 0.5 * dt * d for s, d in zip(s0, k2, strict=True)))
            k4 = f(*(s + dt * d for s, d in zip(s0, k3, strict=True)))
            new = [
                s + dt / 6.0 * (a + 2 * b + 2 * c + d)
                for s, a, b, c, d in zip(s0, k1, k2, k3, k4, strict=True)
            ]
            self.x, self.xd, cpg.u, cpg.v = new
        self.t += dt
        self._refresh()

    # ------------------------------------------------------------------ energy
    def energy(self) -> np.ndarray:
        """Kinetic + gravitational potential energy (k,) (J), in the slope frame."""
        x, v = self.x, self.xd
        ke = 0.5 * self.M * (v[:, 0] ** 2 + v[:, 1] ** 2)
        pe = -self.M * (self.gx * x[:, 0] + self.gy * x[:, 1])
        segments = ((2, 3, 4, self.m1, self.I1), (5, 6, 7, self.m1, self.I1),
                    (8, 9, 10, self.m2, self.I2), (11, 12, 13, self.m2, self.I2))  # fmt: skip
        for cx, cy, a, m, inertia in segments:
            ke = ke + 0.5 * m * (v[:, cx] ** 2 + v[:, cy] ** 2) + 0.5 * inertia * v[:, a] ** 2
            pe = pe - m * (self.gx * x[:, cx] + self.gy * x[:, cy])
        return ke + pe
