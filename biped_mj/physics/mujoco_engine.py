"""Batched MuJoCo engine: many configurations in one ``mujoco.batch.Batch``, stepped by one
compiled loop.

MuJoCo integrates qpos = [x1, x2, theta1, theta3 - theta1, theta2, theta4 - theta2] (slides and
hinges; the maps to and from the paper's q are :mod:`biped_mj.physics.geometry`'s). Everything
the page defines beyond rigid-body dynamics is an actuator whose force MuJoCo evaluates at every
integrator stage, with a ctrl written here once per physics step (``mjcb_control`` is
process-global and a Batch refuses Python callbacks, so the step loop is ours):

* ground: per foot a site actuator relative to a mocap *anchor* site, force
  ``gate * (-kg (p - p0) - bg v)`` along x and ``gate * (-kg (y - y0))`` plus the one-sided damper
  ``gate_down * (-bg y')`` along y. ``gate`` = foot below the terrain, ``gate_down`` = gate and
  sinking, both decided at the step start; the anchor (mocap position) is refreshed at the step
  start while the foot is above the terrain, exactly as the reference does.
* hip damping ``-b1 |theta - pi/2| theta'``: ctrl = |theta - pi/2| (held over the step),
  gain -b1 theta'.
* knee stopper (spring form): ctrl = h(theta1 - theta3), gain ``-kk q_knee - bk q_knee'``.
  (``knee = printed``: the whole torque, held over the step.)
* knee damping b2: MuJoCo joint damping on the knee hinges.

Why actuators rather than ``qfrc_applied``: an applied force is frozen over the step, so with
RK4 the ground spring (50 rad/s on a foot) would be integrated to first order; as an actuator
with affine gain its force follows the state through the four RK4 stages and only the switching
instants are resolved per step, as in the reference. Integrator: RK4 (the reference's method;
``implicitfast`` and ``Euler`` are options, compared in ``benchmarks/agreement.py``).

Per-simulation model fields: gravity (ramps, ``opt.gravity`` tilted in the robot frame) and the
masses and inertias (mass scale). Torque limits (per simulation or per joint) clip the motor
torques; the plant removes the ankle torque of a foot in the air (Decision D4,
``Options.ankle_flight``), for every controller.

The step loop: the Batch holds each simulation's state row and per-simulation model fields;
:meth:`MujocoEngine.run_cpg`, :meth:`~MujocoEngine.run_torque` and (for a sweep, with its
success test) :meth:`~MujocoEngine.run_checked` advance the active rows by a stretch of steps
in one numba call (:mod:`biped_mj.physics.fused_step`): the per-step rules of
:mod:`biped_mj.physics.step_kernel`, the CPG's RK4 and MuJoCo's ``mj_step`` on each row, with
no Python round trip per step; :meth:`~MujocoEngine.step` and :meth:`~MujocoEngine.step_cpg`
are one step of it. Results are the same bits for any ``nthread`` and any packing of
configurations into batches. A simulation that MuJoCo reports as diverged (a warning) is
marked and stops being stepped.
"""

from __future__ import annotations

import os
from typing import Any

import mujoco
import mujoco.batch
import numba
import numpy as np

from biped_mj.physics import fused_step, step_kernel
from biped_mj.physics.fused_step import DIVERGED, Checks
from biped_mj.physics.geometry import feet_from_q, q_to_qpos, qpos_to_q
from biped_mj.physics.model import build_model
from biped_mj.physics.observation import Observation
from biped_mj.physics.params import DT, BodyParams, Options, initial_q, torque_limits
from biped_mj.physics.reference import gravity_components
from biped_mj.physics.terrain import Terrain, height, terrain_table

#: Where in a physics step the switches and held factors are decided (fraction of dt): at the
#: step's midpoint, predicted from the step-start state (see :meth:`MujocoEngine.step`).
MIDPOINT = 0.5


def _vec(a, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(a, dtype=float), (n,)).copy()


class MujocoEngine:
    """n simulations of the biped on ``nthread`` threads (0 = all cores).

    Args and their units are those of :class:`biped_mj.physics.reference.ReferenceEngine`, plus
    ``integrator`` ("RK4", "implicitfast", "Euler") and ``nthread``.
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
        integrator: str = "RK4",
        nthread: int = 0,
        predict: bool = True,
        per_sim_masses: bool = False,
        rough: bool = False,
    ) -> None:
        self.body = body or BodyParams()
        self.options = options or Options()
        self.n = n
        self.dt = float(dt)
        self.predict = predict
        self.model = build_model(self.body, self.options, None, integrator, dt, scene=False)
        self.batch = mujoco.batch.Batch(self.model, n, nthread)
        b = self.batch
        self.qpos, self.qvel = b.bind("qpos"), b.bind("qvel")
        self.ctrl, self.mocap = b.bind("ctrl"), b.bind("mocap_pos")
        self.time = b.bind("time")
        self.ramp_deg = _vec(ramp_deg, n)
        gx, gy = gravity_components(self.ramp_deg, self.body.g)
        grav = b.expand("opt.gravity")
        grav[:, 0], grav[:, 1], grav[:, 2] = gx, 0.0, gy
        self.mass_scale = _vec(mass_scale, n)
        self._mass = self._inertia = None
        if per_sim_masses or np.any(self.mass_scale != 1.0):
            self._mass, self._inertia = b.expand("body_mass"), b.expand("body_inertia")
            self._mass[:] = self.model.body_mass[None] * self.mass_scale[:, None]
            self._inertia[:] = self.model.body_inertia[None] * self.mass_scale[:, None, None]
            b.set_const()
        self.torque_limit = torque_limits(torque_limit, n)
        self._clip = bool(np.any(np.isfinite(self.torque_limit)))
        if isinstance(terrains, Terrain):
            terrains = [terrains] * n
        self.table = None
        if terrains is None:
            terrains = [Terrain()] * n
        if rough or any(not t.flat for t in terrains):
            self.table = terrain_table(terrains)
        self._flat_table = np.zeros((1, 1))
        self.diverged = np.zeros(n, dtype=bool)
        self.reason: dict[int, str] = {}
        fused_step.check_model(self.model, b.nstate)
        # the workers of the compiled loop: at most one per block of rows, each with its own
        # scratch mjData (results do not depend on their number)
        self.nthread = int(nthread) if nthread > 0 else (os.cpu_count() or 1)
        self._workers = fused_step.Workers(b, self.nthread)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, q: np.ndarray | None = None, qd: np.ndarray | None = None) -> None:
        """All simulations to the paper's initial state (or generalized q, qd with abs. angles)."""
        n = self.n
        self.batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        q = np.broadcast_to(initial_q() if q is None else q, (n, 6))
        qd = np.zeros((n, 6)) if qd is None else np.broadcast_to(qd, (n, 6))
        self.qpos[:] = q_to_qpos(q)
        self.qvel[:] = q_to_qpos(qd)
        self.ctrl[:] = 0.0
        self.ids = np.arange(n)
        self._sorted = self._ident = None
        self.t = 0.0
        # every anchor starts at its foot, also for a foot that starts below a rough cell
        self.anchor = feet_from_q(q, qd, self.body)[0].copy()
        self._cache = None
        self.last_applied = np.zeros((n, 6))
        self.last_torque = np.zeros((n, 6))
        self.clock = np.zeros(n)  # each simulation's own clock (s since its start)
        self.status = np.zeros(n, dtype=np.int8)

    def restart(self, slots: np.ndarray, ramp_deg: np.ndarray, mass_scale: np.ndarray,
                torque_limit: np.ndarray, terrains: list[Terrain]) -> None:  # fmt: skip
        """Start new simulations in the (inactive) ``slots``: the paper's initial state, with
        each slot's own ramp (deg), mass scale, torque limit (N m) and terrain; the slots
        become active, appended after the active ones (a sweep keeps its batch full this way).

        The engine must have been made with ``per_sim_masses`` if a mass scale changes, and
        with ``rough`` (or a rough terrain) if a terrain is rough.
        """
        slots = np.asarray(slots, dtype=np.intp)
        if np.isin(slots, self.ids).any():
            raise ValueError(f"slots {slots[np.isin(slots, self.ids)]} are still active")
        self.batch.reset(slots, stage=mujoco.mjtStage.mjSTAGE_NONE)
        self.ramp_deg[slots] = ramp_deg
        gx, gy = gravity_components(self.ramp_deg[slots], self.body.g)
        grav = self.batch.expand("opt.gravity")
        grav[slots, 0], grav[slots, 1], grav[slots, 2] = gx, 0.0, gy
        scale = np.asarray(mass_scale, dtype=float)
        if np.any(scale != self.mass_scale[slots]):
            if self._mass is None:
                raise ValueError("this engine was made without per-simulation masses")
            self.mass_scale[slots] = scale
            self._mass[slots] = self.model.body_mass[None] * scale[:, None]
            self._inertia[slots] = self.model.body_inertia[None] * scale[:, None, None]
            self.batch.set_const(slots)
        self.torque_limit[slots] = torque_limits(torque_limit, len(slots))
        self._clip = bool(np.any(np.isfinite(self.torque_limit)))
        if any(not t.flat for t in terrains) and self.table is None:
            raise ValueError("this engine was made for flat ground only")
        if self.table is not None:
            self.table[slots] = terrain_table(list(terrains))
        q = np.broadcast_to(initial_q(), (len(slots), 6))
        self.qpos[slots] = q_to_qpos(q)
        self.qvel[slots] = 0.0
        self.ctrl[slots] = 0.0
        self.batch.warning[slots] = 0
        self.anchor[slots] = feet_from_q(q, np.zeros_like(q), self.body)[0]
        self.diverged[slots] = False
        self.clock[slots] = 0.0
        for s in slots:
            self.reason.pop(int(s), None)
        self._workers.refresh(slots)  # the slots' new gravity and masses
        self.ids = np.concatenate([self.ids, slots])
        self.status = np.concatenate([self.status, np.zeros(len(slots), dtype=np.int8)])
        self._cache = self._sorted = self._ident = None

    # ------------------------------------------------------------------ snapshots
    def snapshot(self, rows: np.ndarray | None = None) -> dict[str, Any]:
        """The complete dynamic state of active rows ``rows`` (local indices, may repeat;
        default all), as copies: MuJoCo's qpos, qvel, qacc_warmstart, ctrl, mocap_pos and time,
        the ground anchors (m, robot frame), the clock ``t`` (s) and each simulation's own
        ``clock`` (s).

        :meth:`restore` on an engine of ``len(rows)`` simulations with the same per-simulation
        settings (ramp, masses, torque limit, terrain, in that row order) continues bit for bit
        as this engine would have (``tests/test_stability.py``).
        """
        ids = self.ids if rows is None else self.ids[np.asarray(rows, dtype=np.intp)]
        b = self.batch
        return {"qpos": self.qpos[ids].copy(), "qvel": self.qvel[ids].copy(),
                "qacc_warmstart": b.bind("qacc_warmstart")[ids].copy(),
                "ctrl": self.ctrl[ids].copy(), "mocap": self.mocap[ids].copy(),
                "time": self.time[ids].copy(), "anchor": self.anchor[ids].copy(),
                "t": float(self.t), "clock": self.clock[ids].copy()}  # fmt: skip

    def restore(self, state: dict[str, Any]) -> None:
        """Set every simulation to the rows of a :meth:`snapshot` (one row per simulation);
        all become active, in order."""
        k = len(state["qpos"])
        if k != self.n:
            raise ValueError(f"a snapshot of {k} simulations for an engine of {self.n}")
        self.qpos[:] = state["qpos"]
        self.qvel[:] = state["qvel"]
        self.batch.bind("qacc_warmstart")[:] = state["qacc_warmstart"]
        self.ctrl[:] = state["ctrl"]
        self.mocap[:] = state["mocap"]
        self.time[:] = state["time"]
        self.anchor = np.array(state["anchor"], dtype=float)
        self.t = float(state["t"])
        self.clock = np.array(state.get("clock", np.zeros(k)), dtype=float)
        self.batch.warning[:] = 0
        self.diverged[:] = False
        self.reason.clear()
        self.ids = np.arange(self.n)
        self.status = np.zeros(self.n, dtype=np.int8)
        self._cache = self._sorted = self._ident = None

    def set_generalized(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Overwrite the active simulations' q, qd (k, 6) (absolute angles; m, rad, m/s,
        rad/s) without touching the anchors, controls or clock (a perturbation)."""
        ids = self.ids
        self.qpos[ids] = q_to_qpos(q)
        self.qvel[ids] = q_to_qpos(qd)
        self._cache = None

    @property
    def in_order(self) -> bool:
        """Whether the active rows are all the simulations, in their natural order."""
        if self._ident is None:
            self._ident = len(self.ids) == self.n and bool(np.all(self.ids == np.arange(self.n)))
        return self._ident

    def _step_ids(self) -> np.ndarray:
        if self._sorted is None or len(self._sorted) != len(self.ids):
            self._sorted = np.sort(self.ids)
        return self._sorted

    @property
    def active(self) -> int:
        return len(self.ids)

    def select(self, keep: np.ndarray) -> None:
        """Keep stepping only the active rows ``keep`` (local indices or a boolean mask)."""
        self.ids = self.ids[keep]
        self.status = self.status[keep]
        self._cache = self._sorted = self._ident = None

    def generalized(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, qd) (k, 6) of the active simulations with absolute angles theta1..theta4."""
        if self.in_order:
            return qpos_to_q(self.qpos), qpos_to_q(self.qvel)
        return qpos_to_q(self.qpos[self.ids]), qpos_to_q(self.qvel[self.ids])

    # ------------------------------------------------------------------ ground
    def _below(self, p: np.ndarray, anchor: np.ndarray | None = None) -> np.ndarray:
        """Feet ``p`` (k, 2, 2) of the active simulations below the terrain; with
        ``terrain_contact = anchor`` the height is read under ``anchor`` (k, 2, 2)'s x."""
        if self.table is None:
            return p[..., 1] < 0.0
        at_anchor = self.options.terrain_contact == "anchor"
        x = anchor[..., 0] if at_anchor and anchor is not None else p[..., 0]
        return p[..., 1] < height(self.table[self.ids], x, self.options.terrain)

    def _kernel_args(self) -> tuple:
        b = self.body
        table = self._flat_table if self.table is None else self.table
        return (self.qpos, self.qvel, self.ids, self.anchor, table, self.table is None,
                self.options.terrain == "linear", self.options.terrain_contact == "anchor",
                b.l1, b.l2, b.kg,
                b.bg)  # fmt: skip

    def observe(self) -> Observation:
        """The step-start observation of the active simulations (cached until the next step).

        This is also where a step starts: the anchors of feet above the terrain move to them.
        """
        if self._cache is None:
            k = len(self.ids)
            q, qd = np.empty((k, 6)), np.empty((k, 6))
            p, v = np.empty((k, 2, 2)), np.empty((k, 2, 2))
            contact, fg = np.empty((k, 2), dtype=bool), np.empty((k, 4))
            step_kernel.observe(*self._kernel_args(), q, qd, p, v, contact, fg)
            self._cache = Observation(self.t, q, qd, p, v, fg, contact, self.body)
        return self._cache

    # ------------------------------------------------------------------ stepping
    def _prepare(self) -> None:
        """Gates, held factors and anchors of this step into ctrl and mocap (compiled)."""
        k = len(self.ids)
        self._theta_mid, self._omega_shank = np.empty((k, 4)), np.empty((k, 2))
        self._fg_mid = np.empty((k, 2))
        b = self.body
        h = MIDPOINT * self.dt if self.predict else 0.0
        step_kernel.prepare(*self._kernel_args(), b.kk, b.bk, self.options.knee == "printed", h,
                            self.ctrl, self.mocap, self._theta_mid, self._omega_shank,
                            self._fg_mid)  # fmt: skip

    def step(self, torque: np.ndarray | None = None) -> np.ndarray:
        """Advance the active simulations by one physics step with Tr1..Tr6 (k, 6) held (N m).

        The torques are clipped to the torque limit and, with ``Options.ankle_flight =
        "removed"`` (Decision D4, the default), the ankle torque of a foot whose vertical ground
        force at the step's midpoint is not positive is removed; ``last_applied`` (k, 6) holds
        what acted. Returns the local indices of simulations that diverged in this step (they
        are no longer stepped; the caller should mark them failed and ``select`` them away).
        This is :meth:`run_torque` with ``nstep = 1``.
        """
        return self.run_torque(torque, 1)

    def step_cpg(self, cpg, obs: Observation | None = None) -> np.ndarray:
        """One physics step driven by a :class:`biped_mj.control.cpg.CPG`; returns its torques.

        The CPG reads its feedback at the step's predicted midpoint (see :meth:`step`): the limb
        angles, the shank rates and the vertical ground forces there. This is :meth:`run_cpg`
        with ``nstep = 1``; the diverged rows are in ``last_bad``.
        """
        if _compiled(cpg):
            self.last_bad = self.run_cpg(cpg, 1)
            return self.last_torque
        tr = self._held_cpg_torque(cpg)
        self.last_bad = self.run_torque(tr, 1)
        self.last_torque = tr
        return tr

    def _held_cpg_torque(self, cpg) -> np.ndarray:
        """The torques of a physics-rate controller that is not the compiled CPG (a bank of
        CPGs, a wrapped ``step``) for this step: its ``step`` fed the midpoint feedback. The
        step's own prepare then repeats :meth:`_prepare` on the same state, which changes
        nothing (the anchor refresh is idempotent)."""
        self._prepare()
        return np.asarray(cpg.step(self._theta_mid, self._omega_shank, self._fg_mid, self.dt),
                          dtype=float)  # fmt: skip

    def run_torque(self, torque: np.ndarray | None, nstep: int) -> np.ndarray:
        """Advance the active simulations by ``nstep`` physics steps with the motor torques
        Tr1..Tr6 (k, 6) (N m) held, in one compiled call (:mod:`biped_mj.physics.fused_step`).

        Each step is :meth:`step`'s; a simulation that diverges stops there. Returns the local
        indices of the simulations that diverged in this call (``diverged``, ``reason``).
        """
        k = len(self.ids)
        tr = np.zeros((k, 6)) if torque is None else np.asarray(torque, dtype=float)
        if tr.shape != (k, 6):
            raise ValueError(f"torque must have shape ({k}, 6), got {tr.shape}")
        return self._bad(self._run(self.step_count + nstep, np.ascontiguousarray(tr)))

    def run_cpg(self, cpg, nstep: int, residual: np.ndarray | None = None) -> np.ndarray:
        """Advance the active simulations by ``nstep`` physics steps driven by a
        :class:`~biped_mj.control.cpg.CPG` (whose rows are the active rows, its state updated in
        place), in one compiled call; ``last_torque`` (k, 6) has the motor torques of the last
        step (N m, before the plant's limit and gate). Returns the diverged rows, as
        :meth:`run_torque`.

        ``residual`` (k, 6) (N m, optional) is held over the call and added to the CPG's
        torques at every physics step, before the torque limit and the ankle gate: a policy's
        correction to the CPG (a zero residual gives the CPG's own bits).
        """
        res = self._residual(residual)
        if not _compiled(cpg):
            bad = np.zeros(0, dtype=np.intp)
            for _ in range(nstep):
                if res.shape[0]:
                    tr = self._held_cpg_torque(cpg) + res
                    self.last_bad = self.run_torque(tr, 1)
                    self.last_torque = tr
                else:
                    self.step_cpg(cpg)
                bad = np.union1d(bad, self.last_bad)
            return bad.astype(np.intp)
        return self._bad(self._run(self.step_count + nstep, None, cpg, residual=res))

    def _residual(self, residual: np.ndarray | None) -> np.ndarray:
        """A residual for the CPG's torques as the loop takes it: (k, 6) float64, C order, or
        :data:`~biped_mj.physics.fused_step.NO_RESIDUAL` (none)."""
        if residual is None:
            return fused_step.NO_RESIDUAL
        k = len(self.ids)
        res = np.ascontiguousarray(residual, dtype=float)
        if res.shape != (k, 6):
            raise ValueError(f"residual must have shape ({k}, 6), got {res.shape}")
        return res

    def run_checked(self, checks: Checks, until: int, cpg=None,
                    torque: np.ndarray | None = None,
                    residual: np.ndarray | None = None) -> int:  # fmt: skip
        """A sweep's stretch: from global step ``checks.step`` towards ``until``, with its
        success test in the loop (:class:`~biped_mj.physics.fused_step.Checks`). Returns the
        step reached: ``until``, or the first check step at which a row failed, ended
        (``status`` OVER) or diverged before it (``status`` DIVERGED, also in ``diverged``,
        ``reason``). Each simulation's ``clock`` advances with its own steps. With a ``cpg``,
        ``residual`` (k, 6) (N m) is added to its torques as in :meth:`run_cpg`."""
        if residual is not None and cpg is None:
            raise ValueError("a residual is added to a CPG's torques: pass the cpg, or the "
                             "whole torque as torque")  # fmt: skip
        res = self._residual(residual)
        if cpg is not None and not _compiled(cpg):  # one step, its torque from Python
            torque, cpg, until = self._held_cpg_torque(cpg), None, int(checks.step) + 1
            if res.shape[0]:
                torque = torque + res
        if cpg is None:
            k = len(self.ids)
            torque = np.zeros((k, 6)) if torque is None else torque
            torque = np.ascontiguousarray(torque, dtype=float)
            res = fused_step.NO_RESIDUAL
        reached = self._run(until, torque, cpg, checks, res)
        self._bad(reached)
        return reached

    def check(self, checks: Checks, rows: np.ndarray, at_check: bool = True) -> np.ndarray:
        """The in-loop success test of :meth:`run_checked`, for the local ``rows`` now (at
        global step ``checks.step``): marks ``status`` OVER where a row failed or ended and
        returns that mask over the active rows."""
        geo, qpos, qvel, anchor, table = self._geo()
        fused_step.check_rows(np.asarray(rows, dtype=np.intp), int(checks.step), at_check,
                              self.ids, self.status, self.clock, geo, qpos, qvel, anchor, table,
                              checks.slot_start, checks.nsteps, checks.slot_cfg,
                              checks.monitor)  # fmt: skip
        return self.status == fused_step.OVER

    @property
    def step_count(self) -> int:
        """Physics steps taken since the last reset (the loop's global step count)."""
        return int(round(self.t / self.dt))

    def _geo(self) -> tuple:
        """The model constants of the row kernels and the arrays they read and write."""
        b, o = self.body, self.options
        h = MIDPOINT * self.dt if self.predict else 0.0
        table = self._flat_table if self.table is None else self.table
        geo = (self.table is None, o.terrain == "linear", o.terrain_contact == "anchor",
               float(b.l1), float(b.l2), float(b.kg), float(b.bg), float(b.kk), float(b.bk),
               o.knee == "printed", float(h))  # fmt: skip
        return geo, self.qpos, self.qvel, self.anchor, table

    def _run(self, until: int, torque: np.ndarray | None, cpg=None,
             checks: Checks | None = None,
             residual: np.ndarray = fused_step.NO_RESIDUAL) -> int:  # fmt: skip
        """The compiled loop over the active rows up to global step ``until`` (see
        :mod:`biped_mj.physics.fused_step`); returns the step reached. ``residual``: the
        loop's (k, 6) or (0, 6) residual on a CPG's torques (:meth:`_residual`)."""
        k = len(self.ids)
        geo, qpos, qvel, anchor, table = self._geo()
        # rows of simulations that diverged before stay where they are
        self.status = np.where(self.diverged[self.ids], np.int8(DIVERGED), np.int8(0))
        self._bad_before = self.status == DIVERGED
        self._theta_mid, self._omega_shank = np.zeros((k, 4)), np.zeros((k, 2))
        self._fg_mid = np.zeros((k, 2))
        self.last_applied = np.zeros((k, 6))
        if cpg is not None:
            if cpg.u.shape != (k, 12):
                raise ValueError(f"the CPG has {cpg.u.shape[0]} rows for {k} active simulations")
            tq = self.last_torque = np.zeros((k, 6))
            u, v, u0, prm = cpg.u, cpg.v, cpg.u0, cpg.kernel_params()
        else:
            tq = torque
            u, v, u0, prm = fused_step.NO_CPG
        if checks is None:
            step, judging, check_every, first_end = self.step_count, False, 1, 0
            slot_start, nsteps, slot_cfg = _NO_SLOTS, 0, _NO_SLOTS
            mon = fused_step.NO_MONITOR
        else:
            step, judging, check_every = int(checks.step), True, int(checks.check_every)
            first_end, nsteps = int(checks.first_end), int(checks.nsteps)
            slot_start, slot_cfg, mon = checks.slot_start, checks.slot_cfg, checks.monitor
        nworker = min(self.nthread, max(1, -(-k // fused_step.BLOCK)))
        counts = np.zeros(nworker, dtype=np.int64)
        t = np.array([self.t])
        fns = (fused_step.MJ_STEP, fused_step.SET_STATE, fused_step.GET_STATE)
        w = self._workers
        state = self.batch.state
        sims = (state, state.view(np.uint64), w.per_sim, w.mptr, w.faddr, w.foff, w.dptr,
                w.wptr, self.batch.warning, w.copy_in, w.static, w.caddr,
                w.copy_ok)  # fmt: skip
        rows = (self.ids, self.status, self.clock, tq, self.last_applied, self._theta_mid,
                self._omega_shank, self._fg_mid)  # fmt: skip
        arrays = (qpos, qvel, self.ctrl, self.mocap, anchor, table, self.torque_limit)
        plant = (self._clip, self.options.ankle_flight == "removed")
        args = (step, int(until), nworker, self.dt, t, geo, plant, fns, sims, rows, arrays,
                (cpg is not None, u, v, u0, prm, residual),
                (judging, check_every, first_end, slot_start, nsteps, slot_cfg, mon),
                counts)  # fmt: skip
        with fused_step.stage_timers_off():
            if nworker == 1:
                reached = fused_step.run_serial(*args)
            else:
                before = numba.get_num_threads()
                numba.set_num_threads(min(nworker, numba.config.NUMBA_NUM_THREADS))
                try:
                    reached = fused_step.run_parallel(*args)
                finally:
                    numba.set_num_threads(before)
        self.t = float(t[0])
        self.sim_steps = int(counts.sum())
        self._cache = None
        return reached

    def _bad(self, reached: int) -> np.ndarray:
        """The rows that diverged in the last call: marked, with MuJoCo's reason."""
        bad = np.flatnonzero((self.status == DIVERGED) & ~self._bad_before)
        for i in self.ids[bad]:
            self.reason.setdefault(int(i), "MuJoCo warning")
        self.diverged[self.ids[bad]] = True
        return bad

    # ------------------------------------------------------------------ energy
    def energy(self) -> np.ndarray:
        """Kinetic + gravitational potential energy of the active simulations (J)."""
        out = np.empty(len(self.ids))
        for j, i in enumerate(self.ids):
            m = self.batch.get_model(int(i))
            d = self.batch.get_data(int(i))
            mujoco.mj_forward(m, d)
            mujoco.mj_energyPos(m, d)
            mujoco.mj_energyVel(m, d)
            out[j] = d.energy[0] + d.energy[1]
        return out


# a sweep's slot arrays where there is no sweep (of the type the compiled loop always gets)
_NO_SLOTS = np.zeros(1, dtype=np.intp)
_compiled = fused_step.runs_compiled
