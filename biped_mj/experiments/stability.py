"""The paper's Section 4.6: COG and ZMP criteria along a walk (Table 11) and the stability of
the walk's limit cycle by its Poincare return map (eqs. 27-30, Table 12, Fig. 15).

Frames and units: everything is in the robot (slope) frame of :mod:`biped_mj.physics`: x along
the walking surface, y normal to it, the ground line is y = 0, gravity ``(gx, gy)`` is tilted
on a ramp (:func:`biped_mj.physics.reference.gravity_components`); m, s, kg, N, N m; angles
clockwise from +x.

**COG and ZMP** (docs/stability.md). The point feet give no support polygon; as in the paper
the *support interval* is the segment between the two feet's x (their projections on the
ground line), touching or not. Per physics step the centre of mass of the five bodies (hip
mass M, two thighs m1, two shanks m2) is projected on the ground line along gravity and the
zero-moment point is computed from the bodies' accelerations (backward differences of the
velocities over one physics step, at the step's midpoint)::

    x_zmp = [sum m_i x_i (y_i'' - gy) - sum m_i y_i (x_i'' - gx) - sum I_i theta_i''] /
            sum m_i (y_i'' - gy)

(:func:`zmp`; moments clockwise, the segments' inertias I1, I2 about their centres). The same
point follows from the external forces other than gravity (:func:`zmp_from_forces`): the ground
forces at the feet, the ankle torques (their reaction goes to the ground) and, in Taga's model,
the hip torques and hip damping (their reaction goes to the point-mass trunk, which cannot
rotate, so the world takes it). The centre of pressure of the ground forces alone is
:func:`centre_of_pressure`. :class:`CriteriaMeter` accumulates, per simulation, the share of
time each point lies in the support interval, and how far the acceleration and force forms
of the ZMP differ.

**Return map.** The section is the apex: the right thigh in front of the hip (theta1 < pi/2)
and the hip at its highest point, i.e. a downward zero of x2' (m/s), located between physics
steps by quadratic interpolation; the section vector is h = (x2, x1', x2') (eq. 27). The walk runs
to its limit cycle (successive apexes agree to ``tol``), the complete closed-loop state is
snapshot just after an apex (engine, controller state, held torque and step counter:
:class:`ClosedLoop`), each component of h is perturbed by +-delta in one batch, every row runs
to its next apex and the Jacobian D of eq. 30 is formed by central differences
(:func:`jacobian`). The generic pieces (:func:`collect_sections`, :func:`settle`,
:func:`jacobian`, :func:`decay`) work on any :class:`SectionSystem`; the tests check them on a
driven damped oscillator whose multipliers are known in closed form.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from biped_mj.errors import BipedError
from biped_mj.experiments.rollout import RolloutSpec, make_controller
from biped_mj.experiments.simulate import simulate
from biped_mj.files import plain, provenance
from biped_mj.physics.config import RunConfig, make_engine
from biped_mj.physics.observation import Observation
from biped_mj.physics.params import HALF_PI, BodyParams
from biped_mj.physics.reference import gravity_components

#: names of the section vector's components (eq. 27) and their units
SECTION_NAMES = ("x2", "x1_dot", "x2_dot")
SECTION_UNITS = ("m", "m/s", "m/s")

# ----------------------------------------------------------------------------- COG and ZMP


def _bodies(body: BodyParams) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list]:
    """Index arrays of the five bodies' centres in x1..x14, their masses, the segments' angle
    indices and inertias."""
    cx = np.array([0, 2, 5, 8, 11])
    m = np.array([body.M, body.m1, body.m1, body.m2, body.m2])
    ang = np.array([4, 7, 10, 13])
    inertia = np.array([body.I1, body.I1, body.I2, body.I2])
    return cx, cx + 1, m, ang, inertia


def centre_of_mass(x: np.ndarray, body: BodyParams) -> np.ndarray:
    """(..., 2) centre of mass of the five bodies (m) from maximal coordinates x (..., 14).

    A uniform mass scale does not move it (only ratios of masses enter)."""
    ix, iy, m, _, _ = _bodies(body)
    x = np.asarray(x, dtype=float)
    tot = m.sum()
    return np.stack([x[..., ix] @ m / tot, x[..., iy] @ m / tot], axis=-1)


def cog_projection(x: np.ndarray, body: BodyParams, gx, gy) -> np.ndarray:
    """(...,) x where the line of gravity through the centre of mass meets the ground line
    y = 0 (m): ``x_c - y_c gx / gy``; on level ground the centre of mass's x."""
    c = centre_of_mass(x, body)
    return c[..., 0] - c[..., 1] * np.asarray(gx) / np.asarray(gy)


def zmp(x: np.ndarray, xdd: np.ndarray, body: BodyParams, gx, gy) -> tuple[np.ndarray, np.ndarray]:
    """The zero-moment point on the ground line from the bodies' accelerations.

    Args:
        x: (..., 14) maximal coordinates (m, rad).
        xdd: (..., 14) their second derivatives (m/s^2, rad/s^2).
        body: masses and inertias (a uniform mass scale cancels).
        gx, gy: gravity in the robot frame (m/s^2), broadcast against ``x[..., 0]``.

    Returns:
        (x_zmp (...,) in m, the vertical force sum m_i (y_i'' - gy) (...,) in N); x_zmp is NaN
        where that force is not positive (no support: the ZMP is undefined).
    """
    ix, iy, m, ang, inertia = _bodies(body)
    x, xdd = np.asarray(x, dtype=float), np.asarray(xdd, dtype=float)
    fy = (xdd[..., iy] - np.asarray(gy)[..., None]) * m
    fx = (xdd[..., ix] - np.asarray(gx)[..., None]) * m
    moment = (x[..., ix] * fy).sum(-1) - (x[..., iy] * fx).sum(-1) - xdd[..., ang] @ inertia
    den = fy.sum(-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(den > 1e-9, moment / den, np.nan)
    return out, den


def hip_couples(theta: np.ndarray, omega: np.ndarray, torque: np.ndarray, b1: float) -> np.ndarray:
    """(...,) clockwise torque (N m) the world takes through the non-rotating hip mass: hip
    torques Tr1 + Tr2 plus the hip damping -b1 |theta - pi/2| theta' of both thighs."""
    th, w = np.asarray(theta)[..., :2], np.asarray(omega)[..., :2]
    damping = -b1 * np.abs(th - HALF_PI) * w
    return np.asarray(torque)[..., 0] + np.asarray(torque)[..., 1] + damping.sum(-1)


def centre_of_pressure(feet: np.ndarray, ground_force: np.ndarray) -> np.ndarray:
    """(...,) x of the ground forces' centre of pressure on y = 0 (m), moments about points
    of the line (the feet sink slightly: ``sum (x_f Fy_f - y_f Fx_f) / sum Fy_f``); NaN when no
    foot pushes."""
    f = np.asarray(ground_force).reshape(*np.shape(ground_force)[:-1], 2, 2)
    p = np.asarray(feet)
    num = (p[..., 0] * f[..., 1] - p[..., 1] * f[..., 0]).sum(-1)
    den = f[..., 1].sum(-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 1e-9, num / den, np.nan)


def zmp_from_forces(feet, ground_force, torque, theta, omega, body: BodyParams) -> np.ndarray:
    """(...,) the ZMP from the external forces other than gravity (m): the ground forces Fg1..4
    (N) at the feet (m), the ankle torques Tr5, Tr6 (the shank gets -Tr, the ground the
    reaction) and the hip couples (:func:`hip_couples`). Equal to :func:`zmp` for exact
    accelerations (the angular momentum balance about a point of the ground line)."""
    f = np.asarray(ground_force).reshape(*np.shape(ground_force)[:-1], 2, 2)
    p = np.asarray(feet)
    tr = np.asarray(torque)
    num = (p[..., 0] * f[..., 1] - p[..., 1] * f[..., 0]).sum(-1)
    num = num + tr[..., 4] + tr[..., 5] - hip_couples(theta, omega, tr, body.b1)
    den = f[..., 1].sum(-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 1e-9, num / den, np.nan)


def support_interval(feet: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) (...,) the interval between the two feet's x (m) (the paper's redefined
    support polygon: independent of contact; a point when the feet are aligned)."""
    fx = np.asarray(feet)[..., 0]
    return fx.min(-1), fx.max(-1)


#: the vertical force (share of the weight) above which the ZMP's two forms are compared
SUPPORTED = 0.05

#: the shares :class:`CriteriaMeter` reports, in the order of its ``shares``' columns
SHARE_NAMES = ("cog", "zmp", "zmp_forces", "cop", "zmp_100hz")


class CriteriaMeter:
    """An ``observer`` for :func:`~biped_mj.experiments.simulate.simulate`: per simulation the
    share of physics steps in which each point lies in the support interval.

    Points (:data:`SHARE_NAMES`): ``cog`` the centre of mass projected along gravity; ``zmp``
    from the accelerations over each physics step (:func:`zmp`, at the step's midpoint);
    ``zmp_forces`` the same point from the external forces (:func:`zmp_from_forces`, averaged
    over the step's ends); ``cop`` the ground forces' centre of pressure; ``zmp_100hz`` the
    acceleration ZMP from velocities sampled every 10 ms (central differences), the rate of
    the paper's recorded data. Where the ZMP is undefined (no support) it counts as outside.
    Also accumulated: the mean absolute difference (m) between ``zmp`` and ``zmp_forces`` and
    between ``zmp`` and ``cop``, and the RMS of ``zmp`` minus the COG projection.

    Args:
        n: simulations (global ids 0..n-1).
        body: the nominal body (a uniform mass scale does not change these points).
        ramp_deg: (n,) ramps (deg).
        dt: physics step (s).
        coarse_dt: sampling of ``zmp_100hz`` (s).
    """

    def __init__(self, n: int, body: BodyParams, ramp_deg: np.ndarray, dt: float,
                 coarse_dt: float = 0.01) -> None:  # fmt: skip
        self.n, self.body, self.dt = n, body, float(dt)
        self.gx, self.gy = gravity_components(np.broadcast_to(ramp_deg, (n,)), body.g)
        self.coarse_every = max(1, int(round(coarse_dt / dt)))
        self.coarse_dt = self.coarse_every * self.dt
        self.count = np.zeros(n)
        self.inside = np.zeros((n, len(SHARE_NAMES)))
        self.coarse_count = np.zeros(n)
        self.undefined = np.zeros(n)
        self.diff_forces = np.zeros(n)
        self.diff_cop = np.zeros(n)
        self.cop_count = np.zeros(n)
        self.sup_count = np.zeros(n)
        self.zmp_cog_sq = np.zeros(n)
        self._prev: dict[str, np.ndarray] = {}
        self._has_prev = np.zeros(n, dtype=bool)
        self._coarse: list[dict[str, np.ndarray]] = []

    def __call__(self, step: int, obs: Observation, torque: np.ndarray, engine: Any) -> None:
        ids = engine.ids
        x, xd = obs.x, obs.xd
        # what acted over the step: the MuJoCo engine's clipped, ankle-gated torque (Decision
        # D4), else the controller's
        tau = np.asarray(getattr(engine, "last_applied", torque), dtype=float)
        cur = {"x": x, "xd": xd, "feet": obs.feet, "fg": obs.ground_force, "tau": tau}
        if not self._prev:
            self._prev = {k: np.zeros((self.n,) + v.shape[1:]) for k, v in cur.items()}
        has = self._has_prev[ids]
        if has.any():
            r, g = ids[has], np.flatnonzero(has)
            self._accumulate(r, {k: v[g] for k, v in cur.items()},
                             {k: v[r] for k, v in self._prev.items()})  # fmt: skip
        for k, v in cur.items():
            self._prev[k][ids] = v
        self._has_prev[ids] = True
        if step % self.coarse_every == 0:
            self._coarse_sample(ids, x, xd, obs.feet)

    def _accumulate(self, r: np.ndarray, cur: dict, prev: dict) -> None:
        b, gx, gy = self.body, self.gx[r], self.gy[r]
        xm = 0.5 * (cur["x"] + prev["x"])
        xdm = 0.5 * (cur["xd"] + prev["xd"])
        xdd = (cur["xd"] - prev["xd"]) / self.dt
        feet = 0.5 * (cur["feet"] + prev["feet"])
        fg = 0.5 * (cur["fg"] + prev["fg"])
        lo, hi = support_interval(feet)
        p_cog = cog_projection(xm, b, gx, gy)
        p_zmp, den = zmp(xm, xdd, b, gx, gy)
        theta, omega = xm[:, [4, 7, 10, 13]], xdm[:, [4, 7, 10, 13]]
        p_force = zmp_from_forces(feet, fg, prev["tau"], theta, omega, b)
        p_cop = centre_of_pressure(feet, fg)
        pts = np.stack([p_cog, p_zmp, p_force, p_cop], axis=1)
        with np.errstate(invalid="ignore"):
            inside = (pts >= lo[:, None]) & (pts <= hi[:, None])
        self.inside[r, :4] += inside
        self.count[r] += 1
        self.undefined[r] += np.isnan(p_zmp)
        # the comparisons only where the robot is supported (vertical force > 5 % of its
        # weight): near zero force both forms of the ZMP run off to infinity together
        sup = np.isfinite(p_zmp) & (den > SUPPORTED * b.total_mass * b.g)
        ok = sup & np.isfinite(p_force)
        self.diff_forces[r] += np.where(ok, np.abs(p_zmp - p_force), 0.0)
        okc = sup & np.isfinite(p_cop)
        self.diff_cop[r] += np.where(okc, np.abs(p_zmp - p_cop), 0.0)
        self.cop_count[r] += okc
        self.sup_count[r] += sup
        self.zmp_cog_sq[r] += np.where(sup, (p_zmp - p_cog) ** 2, 0.0)

    def _coarse_sample(self, ids: np.ndarray, x, xd, feet) -> None:
        """Central differences on the 10 ms samples: the ZMP of the previous sample."""
        full = {"x": np.full((self.n, 14), np.nan), "xd": np.full((self.n, 14), np.nan),
                "feet": np.full((self.n, 2, 2), np.nan)}  # fmt: skip
        full["x"][ids], full["xd"][ids], full["feet"][ids] = x, xd, feet
        self._coarse.append(full)
        if len(self._coarse) < 3:
            return
        a, m, c = self._coarse[-3:]
        self._coarse = self._coarse[-2:]
        ok = np.isfinite(a["xd"][:, 0]) & np.isfinite(c["xd"][:, 0])
        r = np.flatnonzero(ok)
        xdd = (c["xd"][r] - a["xd"][r]) / (2.0 * self.coarse_dt)
        p, _ = zmp(m["x"][r], xdd, self.body, self.gx[r], self.gy[r])
        lo, hi = support_interval(m["feet"][r])
        with np.errstate(invalid="ignore"):
            self.inside[r, 4] += (p >= lo) & (p <= hi)
        self.coarse_count[r] += 1

    def shares(self) -> np.ndarray:
        """(n, 5) share of time (0..1) inside the support interval, per :data:`SHARE_NAMES`."""
        out = np.full((self.n, len(SHARE_NAMES)), np.nan)
        with np.errstate(invalid="ignore", divide="ignore"):
            out[:, :4] = self.inside[:, :4] / self.count[:, None]
            out[:, 4] = self.inside[:, 4] / self.coarse_count
        return out

    def agreement(self) -> dict[str, np.ndarray]:
        """Per simulation: mean |zmp - zmp_forces| and |zmp - cop| (m) and RMS(zmp - cog) (m)
        over the supported steps (vertical force above :data:`SUPPORTED` of the weight), and
        the share of steps with an undefined ZMP."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return {"zmp_vs_forces_m": self.diff_forces / self.sup_count,
                    "zmp_vs_cop_m": self.diff_cop / self.cop_count,
                    "zmp_minus_cog_rms_m": np.sqrt(self.zmp_cog_sq / self.sup_count),
                    "zmp_undefined_share": self.undefined / self.count}  # fmt: skip


@dataclass(frozen=True)
class CriteriaSettings:
    """How :func:`criteria_shares` runs: the controller spec (its ``config`` is ignored: the
    configurations are given), the duration (s) and the MuJoCo threads (0 = all cores)."""

    spec: RolloutSpec
    seconds: float = 10.0
    nthread: int = 0


def criteria_shares(settings: CriteriaSettings, configs: Sequence[RunConfig],
                    progress: Callable[[int], None] | None = None) -> dict[str, Any]:  # fmt: skip
    """COG and ZMP shares (Table 11) over ``configs``, all in one batch (MuJoCo engine).

    Failed simulations are dropped as they fail (the success test of the paper); shares are
    reported for the walking ones. Returns ``{"n", "walks", "shares": {name: mean over the
    walks}, "std": {...}, "agreement": {...}, "per_config": [...]}``.
    """
    spec = settings.spec
    cfgs = list(configs)
    if not cfgs:
        raise BipedError("no configurations")
    phys = spec.physics
    engine = make_engine("mujoco", cfgs, spec.body, spec.options, phys.dt,
                         integrator=phys.integrator, nthread=settings.nthread)  # fmt: skip
    ctrl = controller_for(spec, cfgs)
    meter = CriteriaMeter(len(cfgs), spec.body, np.array([c.ramp_deg for c in cfgs]), phys.dt)
    res = simulate(engine, ctrl, settings.seconds, observer=meter, progress=progress,
                   count_sim_steps=True)  # fmt: skip
    recs = res.success.to_records()
    walks = np.array([bool(r["success"]) for r in recs])
    sh = meter.shares()
    agr = meter.agreement()
    out: dict[str, Any] = {"n": len(cfgs), "walks": int(walks.sum()), "shares": {}, "std": {},
                           "agreement": {}}  # fmt: skip
    for j, name in enumerate(SHARE_NAMES):
        v = sh[walks, j]
        out["shares"][name] = float(np.mean(v)) if len(v) else None
        out["std"][name] = float(np.std(v)) if len(v) else None
    for k, v in agr.items():
        out["agreement"][k] = float(np.nanmean(v[walks])) if walks.any() else None
    out["per_config"] = [
        {"u0": c.u0, "ramp_deg": c.ramp_deg, "walks": bool(w),
         **{n: (float(sh[i, j]) if w else None) for j, n in enumerate(SHARE_NAMES)}}
        for i, (c, w) in enumerate(zip(cfgs, walks, strict=True))
    ]  # fmt: skip
    return out


def controller_for(spec: RolloutSpec, cfgs: Sequence[RunConfig]):
    """The spec's controller for the configurations ``cfgs`` (the CPG with each one's u0)."""
    if spec.controller == "cpg":
        from biped_mj.control.cpg import CPG

        cpg = CPG(spec.cpg, n=len(cfgs), u0=np.array([c.u0 for c in cfgs]), options=spec.options)
        cpg.physics_rate = True
        return cpg
    if spec.pipeline_factory() is not None:
        return spec.pipeline_factory()(list(cfgs))
    return make_controller(spec, len(cfgs))


# ----------------------------------------------------------------------------- closed loop


class ClosedLoop:
    """An engine and its controller stepped as :func:`~biped_mj.experiments.simulate.simulate`
    steps them (the CPG every physics step inside the engine, a discrete controller every
    ``control_dt`` with its torque held), with the loop's own state (step counter, held
    torque) so that the whole closed loop can be snapshot and restored.

    A simulation that diverges is an error here (the analysis needs every row).
    """

    def __init__(self, engine: Any, controller: Any) -> None:
        self.engine, self.controller = engine, controller
        self.physics_rate = bool(getattr(controller, "physics_rate", False))
        self.every = 1 if self.physics_rate else max(
            1, int(round(controller.control_dt / engine.dt)))  # fmt: skip
        self.steps = 0
        self.torque = np.zeros((engine.active, 6))

    @property
    def n(self) -> int:
        return int(self.engine.active)

    @property
    def dt(self) -> float:
        return float(self.engine.dt)

    @property
    def t(self) -> float:
        return float(self.engine.t)

    def step(self) -> tuple[Observation, np.ndarray]:
        """One physics step; returns (the step-start observation, the torque applied, N m)."""
        eng = self.engine
        obs = eng.observe()
        if self.physics_rate:
            applied = eng.step_cpg(self.controller, obs)
            bad = getattr(eng, "last_bad", None)
        else:
            if self.steps % self.every == 0:
                self.torque = np.asarray(self.controller(obs), dtype=float)
            applied = self.torque
            bad = eng.step(self.torque)
        self.steps += 1
        if bad is not None and len(bad):
            raise BipedError(f"simulation(s) {list(np.asarray(eng.ids)[bad])} diverged at "
                             f"t = {eng.t:.4f} s")  # fmt: skip
        return obs, np.asarray(applied)

    def snapshot(self, rows: np.ndarray | None = None) -> dict[str, Any]:
        """The complete closed-loop state of rows ``rows`` (may repeat; default all)."""
        idx = slice(None) if rows is None else np.asarray(rows, dtype=np.intp)
        return {"engine": self.engine.snapshot(rows), "controller": self.controller.snapshot(rows),
                "steps": self.steps, "torque": self.torque[idx].copy()}  # fmt: skip

    def restore(self, state: dict[str, Any]) -> None:
        """Continue from a :meth:`snapshot` (the engine must hold as many simulations)."""
        self.engine.restore(state["engine"])
        self.controller.restore(state["controller"])
        self.steps = int(state["steps"])
        self.torque = np.array(state["torque"], dtype=float)


# ----------------------------------------------------------------------------- sections


class SectionSystem(Protocol):
    """What the return-map code needs of a batched system (rows = simulations)."""

    @property
    def n(self) -> int: ...

    @property
    def dt(self) -> float: ...

    @property
    def t(self) -> float: ...

    def step(self) -> Any: ...

    def section_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(h (n, d), g (n,), ok (n,) bool): the section vector, the function whose downward
        zero is the section, and whether the side condition holds."""
        ...

    def perturb(self, dh: np.ndarray) -> None: ...

    def snapshot(self, rows: np.ndarray | None = None) -> Any: ...

    def restore(self, state: Any) -> None: ...


#: the thigh angle whose ``< pi/2`` is the apex section's side condition, by leg (q index)
SECTION_LEGS = {"right": 2, "left": 3}


class BipedSection(ClosedLoop):
    """The biped's apex section: g = x2' (m/s), side condition theta1 < pi/2 (the right thigh
    in front of the hip; ``leg="left"``: theta2 < pi/2, the mirror section for a gait whose
    hip apexes all come with the left thigh in front), h = (x2, x1', x2') (eq. 27)."""

    def __init__(self, engine: Any, controller: Any, leg: str = "right") -> None:
        super().__init__(engine, controller)
        if leg not in SECTION_LEGS:
            raise BipedError(f"section leg must be one of {sorted(SECTION_LEGS)}, got {leg!r}")
        self.thigh = SECTION_LEGS[leg]

    def section_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        obs = self.engine.observe()
        h = np.stack([obs.q[:, 1], obs.qd[:, 0], obs.qd[:, 1]], axis=1)
        return h, obs.qd[:, 1].copy(), obs.q[:, self.thigh] < HALF_PI

    def perturb(self, dh: np.ndarray) -> None:
        """Add dh (n, 3) to (x2, x1', x2'): the whole robot moves and moves with the hip."""
        obs = self.engine.observe()
        q, qd = obs.q.copy(), obs.qd.copy()
        q[:, 1] += dh[:, 0]
        qd[:, 0] += dh[:, 1]
        qd[:, 1] += dh[:, 2]
        self.engine.set_generalized(q, qd)


@dataclass
class Sections:
    """Section crossings of every row: times ``t`` (n, k) (s) and vectors ``h`` (n, k, d),
    NaN where a row found none before the time limit; ``trace`` the section vector of the
    rows asked for, every ``trace_every`` steps (T, rows, d), with times ``trace_t``."""

    t: np.ndarray
    h: np.ndarray
    trace: np.ndarray | None = None
    trace_t: np.ndarray | None = None


def collect_sections(system: SectionSystem, count: int, min_gap: float, max_time: float,
                     last_t: np.ndarray | float | None = None, trace_rows: Sequence[int] = (),
                     trace_every: int = 10) -> Sections:  # fmt: skip
    """Step ``system`` until every row has crossed the section ``count`` more times.

        A crossing is a step over which g goes from > 0 to <= 0 with the side condition true at
        the step's end and at least ``min_gap`` (s) after the row's previous crossing (``last_t``,
        default: none); its time and h are interpolated between the steps (h's
        section component is then 0 to rounding). The crossing is located on the parabola through
    the last three steps (linear for the first step of the call). ``max_time`` (s) bounds the
    whole call.
    """
    n = system.n
    d = system.section_state()[0].shape[1]
    t_out = np.full((n, count), np.nan)
    h_out = np.full((n, count, d), np.nan)
    got = np.zeros(n, dtype=int)
    last = np.full(n, -np.inf) if last_t is None else np.broadcast_to(last_t, (n,)).astype(float)
    h0, g0, _ = system.section_state()
    hm = gm = None  # the state one step before (h0, g0), for the quadratic interpolation
    t0, t_start = system.t, system.t
    trace, trace_t = [], []
    rows = list(trace_rows)
    k = 0
    while (got < count).any():
        if system.t - t_start > max_time:
            break
        if rows and k % trace_every == 0:
            trace.append(h0[rows].copy())
            trace_t.append(t0)
        system.step()
        k += 1
        h1, g1, ok1 = system.section_state()
        t1 = system.t
        with np.errstate(invalid="ignore", divide="ignore"):
            s = np.where(g0 - g1 != 0, g0 / (g0 - g1), 0.0)
        tc = t0 + s * (t1 - t0)
        hit = (g0 > 0) & (g1 <= 0) & ok1 & (tc - last >= min_gap) & (got < count)
        for i in np.flatnonzero(hit):
            if gm is None:
                si, hi = s[i], h0[i] + s[i] * (h1[i] - h0[i])
            else:
                si, hi = _quadratic_crossing(gm[i], g0[i], g1[i], hm[i], h0[i], h1[i], s[i])
            t_out[i, got[i]] = t0 + si * (t1 - t0)
            h_out[i, got[i]] = hi
            got[i] += 1
            last[i] = t_out[i, got[i] - 1]
        hm, gm = h0, g0
        h0, g0, t0 = h1, g1, t1
    return Sections(t_out, h_out, np.array(trace) if rows else None,
                    np.array(trace_t) if rows else None)  # fmt: skip


def _quadratic_crossing(gm: float, g0: float, g1: float, hm: np.ndarray, h0: np.ndarray,
                        h1: np.ndarray, s_lin: float) -> tuple[float, np.ndarray]:  # fmt: skip
    """The zero in (0, 1] (in steps after the state 0) of the parabola through g at steps
    -1, 0, 1, and h on the parabola through its three values there; the linear estimate
    ``s_lin`` where the parabola has no such zero. Its error is O(dt^3), so the Jacobian's
    differences are not spoilt by the O(dt) slope error of linear interpolation."""
    a, b = 0.5 * (g1 + gm) - g0, 0.5 * (g1 - gm)
    s = s_lin
    if abs(a) > 1e-12 * (abs(b) + abs(g0)):
        disc = b * b - 4.0 * a * g0
        if disc >= 0.0:
            roots = [(-b + sg * math.sqrt(disc)) / (2.0 * a) for sg in (1.0, -1.0)]
            inside = [r for r in roots if -1e-9 <= r <= 1.0 + 1e-9]
            if inside:
                s = min(inside, key=lambda r: abs(r - s_lin))
    ha, hb = 0.5 * (h1 + hm) - h0, 0.5 * (h1 - hm)
    return float(s), h0 + s * hb + s * s * ha


@dataclass
class Settled:
    """The walk's approach to its limit cycle (one row): apex times (s) and vectors, the
    strides it took (the first stride whose change and the next's are below the tolerance),
    whether it settled, and the closed-loop snapshot taken just after the last apex."""

    t: np.ndarray
    h: np.ndarray
    strides: int | None
    settled: bool
    snapshot: Any
    h_star: np.ndarray
    period: float


def settle(system: SectionSystem, tol: float, max_strides: int, min_gap: float,
           max_time: float, confirm: int = 3, snapshot_rows: int = 1,
           period: int = 1) -> Settled:  # fmt: skip
    """Run a one-row system from its present state until ``confirm`` successive apexes differ
    by less than ``tol`` (max norm of h) from the apex ``period`` before them, or
    ``max_strides`` apexes have passed, then snapshot it (``snapshot_rows`` copies of the row)
    just after the last apex."""
    if system.n != 1:
        raise BipedError(f"settle runs one simulation, got {system.n}")
    ts, hs = [], []
    last = None
    strides = None
    while len(hs) < max_strides:
        sec = collect_sections(system, 1, min_gap, max_time, last_t=last)
        if not np.isfinite(sec.t[0, 0]):
            raise BipedError(f"no apex within {max_time:g} s after t = {system.t:.3f} s "
                             "(the walk does not cross the section)")  # fmt: skip
        last = sec.t[0, 0]
        ts.append(last)
        hs.append(sec.h[0, 0])
        if len(hs) > confirm + period - 1:
            diffs = [np.max(np.abs(hs[-j] - hs[-j - period])) for j in range(1, confirm + 1)]
            if max(diffs) < tol:
                strides = len(hs) - confirm
                break
    h = np.array(hs)
    t = np.array(ts)
    period = float(np.median(np.diff(t[-min(len(t), 5) :]))) if len(t) > 1 else float("nan")
    snap = system.snapshot(np.zeros(snapshot_rows, dtype=np.intp))
    return Settled(t, h, strides, strides is not None, snap, h[-1], period)


@dataclass
class Jacobian:
    """Central-difference Jacobians of the return map, one per delta."""

    deltas: list[float]
    matrices: list[np.ndarray]
    base_next: np.ndarray
    base_time: float
    trace: np.ndarray | None = None
    trace_t: np.ndarray | None = None

    def eigen(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(eigenvalues (d,) complex, moduli (d,)) of delta ``i``, by decreasing modulus."""
        ev = np.linalg.eigvals(self.matrices[i])
        order = np.argsort(-np.abs(ev), kind="stable")
        return ev[order], np.abs(ev[order])


def jacobian(make: Callable[[int], SectionSystem], snapshot_of: Callable[[int], Any],
             deltas: Sequence[float], min_gap: float, max_time: float, last_t: float,
             trace_every: int = 10, period: int = 1) -> Jacobian:  # fmt: skip
    """D of eq. 30 by central differences, every perturbation in one batch.

    Args:
        make: ``m -> system`` of m rows (same settings as the settled one).
        snapshot_of: ``m -> snapshot`` of the settled state repeated m times.
        deltas: perturbation sizes (in h's units).
        min_gap: the shortest return time (s), so that a perturbation that moves the state
            back before the section does not count the same apex.
        max_time: time limit (s).
        last_t: the time (s) of the apex the snapshot follows.
        period: apexes per cycle: the map is the ``period``-th return (S composed
            ``period`` times), for a gait that repeats only every ``period`` apexes.

    Row 0 is the unperturbed continuation (S(h*)); then for each delta and each component j
    the rows +delta e_j and -delta e_j.
    """
    probe = make(1)
    probe.restore(snapshot_of(1))
    d = probe.section_state()[0].shape[1]
    m = 1 + 2 * d * len(deltas)
    sysm = make(m)
    sysm.restore(snapshot_of(m))
    dh = np.zeros((m, d))
    for a, delta in enumerate(deltas):
        for j in range(d):
            dh[1 + 2 * (a * d + j), j] = delta
            dh[2 + 2 * (a * d + j), j] = -delta
    sysm.perturb(dh)
    sec = collect_sections(sysm, period, min_gap, max_time, last_t=last_t, trace_rows=(0,),
                           trace_every=trace_every)  # fmt: skip
    h = sec.h[:, period - 1]
    if not np.all(np.isfinite(h)):
        bad = np.flatnonzero(~np.isfinite(h[:, 0]))
        raise BipedError(f"rows {bad.tolist()} found no next apex within {max_time:g} s")
    mats = []
    for a, delta in enumerate(deltas):
        dmat = np.empty((d, d))
        for j in range(d):
            plus, minus = h[1 + 2 * (a * d + j)], h[2 + 2 * (a * d + j)]
            dmat[:, j] = (plus - minus) / (2.0 * delta)
        mats.append(dmat)
    return Jacobian(list(deltas), mats, h[0], float(sec.t[0, period - 1]), sec.trace,
                    sec.trace_t)  # fmt: skip


@dataclass
class Decay:
    """A perturbation followed over ``strides`` apexes: deviation norms (max norm of h)
    per apex, and the fitted decay factor per stride (least squares on log norms)."""

    direction: np.ndarray
    norms: np.ndarray
    factor: float
    base: np.ndarray
    trace: np.ndarray | None = None
    trace_t: np.ndarray | None = None


def fit_decay(initial: float, norms: Sequence[float], floor: float = 0.0,
              skip: int = 0) -> float:  # fmt: skip
    """Decay factor per stride of a perturbation: least squares on log deviation against the
    stride, over the initial size (stride 0) and the deviations at the following apexes
    (strides 1, 2, ...), from stride ``skip`` on and up to the first that is not above
    ``floor`` (the map's noise level). NaN with fewer than two points."""
    seq = np.concatenate([[initial], np.asarray(norms, dtype=float)])
    k = np.arange(len(seq))
    above = np.isfinite(seq) & (seq > max(floor, 0.0))
    low = np.flatnonzero(~above & (k >= skip))
    end = low[0] if len(low) else len(seq)
    use = (k >= skip) & (k < end)
    if use.sum() < 2:
        return float("nan")
    return float(np.exp(np.polyfit(k[use], np.log(seq[use]), 1)[0]))


def jitter(apex_h: np.ndarray, last: int = 3) -> float:
    """The apex-to-apex jitter left on a settled cycle: the largest max-norm change of h over
    the ``last`` changes (m, m/s); the return map's noise floor."""
    h = np.asarray(apex_h, dtype=float)
    if len(h) < 2:
        return 0.0
    return float(np.max(np.abs(np.diff(h[-(last + 1):], axis=0))))


def decay(make: Callable[[int], SectionSystem], snapshot_of: Callable[[int], Any],
          direction: np.ndarray, strides: int, min_gap: float, max_time: float, last_t: float,
          skip: int = 0, trace_every: int = 10, floor: float = 0.0,
          period: int = 1) -> Decay:  # fmt: skip
    """Validate the linearisation by direct simulation: rows (unperturbed, perturbed by
    ``direction``) run ``strides`` apexes; the deviation's decay factor per stride is
    :func:`fit_decay` of the perturbation's size and the deviations (max norm of h)."""
    sysm = make(2)
    sysm.restore(snapshot_of(2))
    dh = np.zeros((2, len(direction)))
    dh[1] = direction
    sysm.perturb(dh)
    sec = collect_sections(sysm, strides * period, min_gap, max_time, last_t=last_t,
                           trace_rows=(0,), trace_every=trace_every)  # fmt: skip
    dev = np.max(np.abs(sec.h[1] - sec.h[0]), axis=1)[period - 1 :: period]
    factor = fit_decay(float(np.max(np.abs(direction))), dev, floor, skip)
    return Decay(np.asarray(direction, dtype=float), dev, factor, sec.h[0], sec.trace,
                 sec.trace_t)  # fmt: skip


# ----------------------------------------------------------------------------- the biped


@dataclass(frozen=True)
class StabilitySpec:
    """One return-map analysis of the biped (units: s, m, m/s).

    Attributes:
        rollout: controller, configuration, physics mode, model (its seconds/engine unused:
            the MuJoCo engine always).
        deltas: perturbation sizes for the Jacobian (each component of h, both signs); the
            one reported is the median, the others show the sensitivity.
        tol: apexes that differ by less than this (max norm of h) count as settled. The
            exact mode's walks keep an apex-to-apex jitter of about 1e-3 (m/s, in x1') that
            does not decay (the contact switches are decided per physics step), so the
            default is 2e-3 and the deltas lie above that floor.
        max_strides: give up settling after this many apexes (reported as not settled).
        confirm: successive small changes required.
        min_gap: shortest time (s) between two apexes of a row.
        max_time: time limit (s) for each search of apexes.
        validate_strides: apexes the direct-simulation check follows.
        validate_delta: size of its perturbation (along the dominant eigenvector).
        period: apexes per cycle (1: the paper's stride map; K: the K-th return, for a gait
            that repeats every K apexes; strides then count cycles of K apexes).
        leg: the thigh of the section's side condition: "right" (theta1 < pi/2, the paper's)
            or "left" (theta2 < pi/2), for a gait that never has its hip apex with the right
            thigh in front.
    """

    rollout: RolloutSpec
    deltas: tuple[float, ...] = (3e-3, 1e-2, 3e-2)
    tol: float = 2e-3
    max_strides: int = 40
    confirm: int = 3
    min_gap: float = 0.3
    max_time: float = 60.0
    validate_strides: int = 8
    validate_delta: float = 3e-2
    period: int = 1
    leg: str = "right"

    def __post_init__(self) -> None:
        if self.leg not in SECTION_LEGS:
            raise BipedError(f"leg must be one of {sorted(SECTION_LEGS)}, got {self.leg!r}")
        if not self.deltas or any(not (math.isfinite(d) and d > 0) for d in self.deltas):
            raise BipedError(f"deltas must be positive numbers, got {self.deltas!r}")
        for name in ("tol", "min_gap", "max_time", "validate_delta"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise BipedError(f"{name} must be a positive number, got {v!r}")
        if int(self.period) < 1:
            raise BipedError(f"period must be an integer >= 1, got {self.period!r}")
        for name in ("max_strides", "confirm", "validate_strides"):
            if int(getattr(self, name)) < 2:
                raise BipedError(f"{name} must be an integer >= 2, got {getattr(self, name)!r}")

    def settings(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d.pop("rollout")
        return d


def biped_system(spec: RolloutSpec, m: int, leg: str = "right") -> BipedSection:
    """m copies of the spec's configuration, MuJoCo engine (one thread) and controller; the
    section's side condition on the ``leg`` thigh."""
    cfgs = [spec.config] * m
    phys = spec.physics
    eng = make_engine("mujoco", cfgs, spec.body, spec.options, phys.dt,
                      integrator=phys.integrator, nthread=1)  # fmt: skip
    return BipedSection(eng, controller_for(spec, cfgs), leg)


def _pairs(ev: np.ndarray) -> list[list[float]]:
    return [[float(z.real), float(z.imag)] for z in ev]


def analyse(spec: StabilitySpec, log: Callable[[str], None] | None = None) -> dict[str, Any]:
    """The return-map analysis of one walk: settle, snapshot, Jacobian for every delta in one
    batch, eigenvalues, fixed-point residual, direct-simulation check, and the limit cycle's
    trace (for Fig. 15). Returns a JSON-able dict (see ``biped-mj stability``)."""
    rs = spec.rollout
    log = log or (lambda s: None)
    t0 = time.perf_counter()
    base = biped_system(rs, 1, spec.leg)
    st = settle(base, spec.tol, spec.max_strides, spec.min_gap, spec.max_time, spec.confirm,
                period=spec.period)  # fmt: skip
    log(f"{rs.controller}: {'settled after ' + str(st.strides) if st.settled else 'not settled in'}"
        f" {len(st.h) if not st.settled else ''} strides; apex h* = {np.round(st.h_star, 5)}, "
        f"stride {st.period:.4f} s, t = {st.t[-1]:.2f} s")  # fmt: skip
    one = base.snapshot(np.zeros(1, dtype=np.intp))
    gap = max(spec.min_gap, 0.5 * st.period) if math.isfinite(st.period) else spec.min_gap

    def snapshot_of(m: int) -> Any:
        b = biped_system(rs, 1, spec.leg)
        b.restore(one)
        return b.snapshot(np.zeros(m, dtype=np.intp))

    def make(m: int) -> BipedSection:
        return biped_system(rs, m, spec.leg)

    jac = jacobian(make, snapshot_of, spec.deltas, gap, spec.max_time, st.t[-1],
                   period=spec.period)  # fmt: skip
    residual = jac.base_next - st.h_star
    per_delta = []
    for i, delta in enumerate(jac.deltas):
        ev, mod = jac.eigen(i)
        per_delta.append({"delta": delta, "jacobian": jac.matrices[i].tolist(),
                          "eigenvalues": _pairs(ev), "moduli": mod.tolist()})  # fmt: skip
    main = int(np.argsort(np.array(jac.deltas))[(len(jac.deltas) - 1) // 2])  # the median
    ev, mod = jac.eigen(main)
    vals, vecs = np.linalg.eig(jac.matrices[main])
    k = int(np.argmax(np.abs(vals)))
    v = np.real(vecs[:, k])
    if np.max(np.abs(v)) == 0:
        v = np.imag(vecs[:, k])
    direction = spec.validate_delta * v / np.max(np.abs(v))
    floor = jitter(st.h, spec.confirm)
    dec = decay(make, snapshot_of, direction, spec.validate_strides, gap, spec.max_time,
                st.t[-1], floor=spec.tol, period=spec.period)  # fmt: skip
    log(f"{rs.controller}: moduli {np.round(mod, 4)} (delta {jac.deltas[main]:g}); direct "
        f"simulation decays by {dec.factor:.4f} per stride")  # fmt: skip
    trace = dec.trace if dec.trace is not None else np.zeros((0, 1, 3))
    return plain({
        "section": {"vector": list(SECTION_NAMES), "units": list(SECTION_UNITS), "leg": spec.leg,
                    "definition": "apex: downward zero of x2' (hip at its highest) with "
                                  + ("theta1 < pi/2 (right thigh in front of the hip)"
                                     if spec.leg == "right" else "theta2 < pi/2 (left thigh in "
                                     "front of the hip; the paper's section mirrored)")
                                  + ", located on the parabola through three physics steps "
                                    "(eq. 27)"},
        "controller": rs.controller,
        "config": rs.config.to_dict(),
        "physics": rs.physics.to_dict(),
        "pipeline": rs.pipeline_factory().description if rs.pipeline_factory() else None,
        "settings": spec.settings(),
        "settle": {"settled": st.settled, "strides": st.strides, "apexes": len(st.h),
                   "apex_times_s": st.t.tolist(), "apex_h": st.h.tolist(),
                   "stride_period_s": st.period,
                   "jitter": floor,
                   "jitter_definition": "max over the last `confirm` apex-to-apex changes of "
                                        "max |dh| (m, m/s): the return map's noise floor"},
        "fixed_point": st.h_star.tolist(),
        "fixed_point_residual": residual.tolist(),
        "fixed_point_residual_norm": float(np.max(np.abs(residual))),
        "delta": jac.deltas[main],
        "jacobian": jac.matrices[main].tolist(),
        "eigenvalues": _pairs(ev),
        "moduli": mod.tolist(),
        "per_delta": per_delta,
        "validation": {"direction": dec.direction.tolist(), "strides": spec.validate_strides,
                       "deviation_per_apex": dec.norms.tolist(),
                       "decay_per_stride": dec.factor,
                       "largest_modulus": float(mod[0]),
                       "fit": "least squares of log(max |h - h_base|) against the stride, "
                              "from the perturbation (stride 0) over the apexes while above "
                              "tol (the exact mode's apex noise level); perturbation along the "
                              "dominant eigenvector's real part, max norm validate_delta"},
        "cycle": {"t": (dec.trace_t - dec.trace_t[0]).tolist() if dec.trace_t is not None
                  else [], "x2": trace[:, 0, 0].tolist(), "x1_dot": trace[:, 0, 1].tolist(),
                  "x2_dot": trace[:, 0, 2].tolist()},
        "wall_seconds": round(time.perf_counter() - t0, 1),
        "provenance": provenance(physics=rs.physics.to_dict()),
    })  # fmt: skip


__all__ = [
    "SECTION_LEGS",
    "SECTION_NAMES",
    "SHARE_NAMES",
    "BipedSection",
    "ClosedLoop",
    "CriteriaMeter",
    "CriteriaSettings",
    "Decay",
    "Jacobian",
    "Sections",
    "Settled",
    "StabilitySpec",
    "analyse",
    "biped_system",
    "centre_of_mass",
    "centre_of_pressure",
    "cog_projection",
    "collect_sections",
    "controller_for",
    "criteria_shares",
    "decay",
    "fit_decay",
    "jitter",
    "hip_couples",
    "jacobian",
    "settle",
    "support_interval",
    "zmp",
    "zmp_from_forces",
]
