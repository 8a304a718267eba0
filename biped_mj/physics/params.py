"""Physical parameters, modelling decisions and the initial state of the Taga biped.

Everything here follows ``shared/docs/taga_model.md`` (the complete model page). Units are
SI: kg, m, s, N, N m, rad. Angles are measured from the +x axis turning clockwise in the
walking plane (x forward, y up), so a segment hanging straight down has angle pi/2.

The page's **Decisions** are the fields of :class:`Options`, each defaulting to the page's
choice; the alternative reading of the seed is kept so that it can be switched and compared.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from typing import Any, Literal

import numpy as np

KneeStop = Literal["spring", "printed"]
AnkleGate = Literal["step", "force"]
Feedback = Literal["symmetric", "cpp"]


@dataclass(frozen=True)
class BodyParams:
    """Masses (kg), lengths (m), passive gains and ground gains of the biped.

    ``m1``/``l1`` are the thigh, ``m2``/``l2`` the shank (the appendix values and the initial
    conditions make l1, m1 the thigh, whatever Table 1's labels say).
    """

    M: float = 48.0  #: hip point mass (kg)
    m1: float = 7.0  #: thigh mass (kg)
    m2: float = 4.0  #: shank mass (kg)
    l1: float = 0.5  #: thigh length (m)
    l2: float = 0.6  #: shank length (m)
    g: float = 9.8  #: gravitational acceleration (m/s^2)
    b1: float = 10.0  #: hip damping gain, torque -b1 |theta - pi/2| theta' (N m s)
    b2: float = 10.0  #: knee viscous damping (N m s / rad)
    bk: float = 1000.0  #: knee stopper damping (N m s / rad)
    kk: float = 10000.0  #: knee stopper stiffness (N m / rad)
    kg: float = 10000.0  #: ground stiffness (N/m)
    bg: float = 1000.0  #: ground damping (N s / m)

    @property
    def I1(self) -> float:  # noqa: N802 (the paper's name)
        """Thigh moment of inertia about its centre, m1 l1^2 / 12 (kg m^2)."""
        return self.m1 * self.l1**2 / 12.0

    @property
    def I2(self) -> float:  # noqa: N802
        """Shank moment of inertia about its centre, m2 l2^2 / 12 (kg m^2)."""
        return self.m2 * self.l2**2 / 12.0

    @property
    def total_mass(self) -> float:
        return self.M + 2.0 * (self.m1 + self.m2)

    def scaled(self, mass_scale: float) -> BodyParams:
        """The same robot with every mass multiplied by ``mass_scale`` (paper sec. 4.4)."""
        if not (math.isfinite(mass_scale) and mass_scale > 0):
            raise ValueError(f"mass_scale must be a positive finite number, got {mass_scale!r}")
        return dataclasses.replace(
            self, M=self.M * mass_scale, m1=self.m1 * mass_scale, m2=self.m2 * mass_scale
        )


@dataclass(frozen=True)
class Options:
    """The model page's Decisions, each a named option with the page's choice as default.

    * ``ground_moment``: the ground force's moment on the shank (Fg1, Fg2 terms of the shank
      equation). ``True`` is physics; ``False`` reproduces a public C++ reimplementation's bug.
    * ``knee``: knee stopper form. ``"spring"`` is ``-kk f(x5-x11) - (b2 + bk h(x5-x11))(...)``,
      a stiff one-sided spring-damper; ``"printed"`` is the appendix as printed, ``-kk h(...)``
      and ``bk f(...)``: a constant 10 kN m torque switching at the limit (ill-posed).
    * ``ankle_gate``: ankle torque gate. ``"step"`` is h(Fg2) (ankle acts in stance only);
      ``"force"`` is the seed's eq. 8, max(0, Fg2), which scales the torque by the force.
    * ``feedback``: ``"symmetric"`` is the page's mirror-symmetric feedback with
      Feed2 = -Feed1 in full; ``"cpp"`` keeps ``+a4 h()`` in Feed2 (and Feed4) as the public
      C++ reimplementation does.
    * ``stabilization``: Baumgarte gain alpha = beta (1/s) for the reference's joint
      constraints; 0 switches stabilisation off (the constraint error then grows to ~1 mm in
      10 s; see benchmarks/constraint_drift.py).
    """

    ground_moment: bool = True
    knee: KneeStop = "spring"
    ankle_gate: AnkleGate = "step"
    feedback: Feedback = "symmetric"
    stabilization: float = 500.0

    def __post_init__(self) -> None:
        if self.knee not in ("spring", "printed"):
            raise ValueError(f"knee must be 'spring' or 'printed', got {self.knee!r}")
        if self.ankle_gate not in ("step", "force"):
            raise ValueError(f"ankle_gate must be 'step' or 'force', got {self.ankle_gate!r}")
        if self.feedback not in ("symmetric", "cpp"):
            raise ValueError(f"feedback must be 'symmetric' or 'cpp', got {self.feedback!r}")
        if not (math.isfinite(self.stabilization) and self.stabilization >= 0):
            raise ValueError(f"stabilization must be >= 0, got {self.stabilization!r}")


#: Physics time step of the paper (s): 10 kHz.
DT = 1e-4
#: Control period of the paper's neural controllers (s): 100 Hz.
CONTROL_DT = 1e-2

#: Initial hip position (m) and limb angles (rad) of the paper (appendix, "Initial Conditions").
INITIAL_HIP = (0.0, 1.09)
INITIAL_ANGLES = (0.45 * math.pi, 0.57 * math.pi, 0.45 * math.pi, 0.57 * math.pi)

#: Names of the 14 maximal coordinates, in order.
X_NAMES = (
    "x1_hip_x", "x2_hip_y",
    "x3_rthigh_x", "x4_rthigh_y", "x5_theta1",
    "x6_lthigh_x", "x7_lthigh_y", "x8_theta2",
    "x9_rshank_x", "x10_rshank_y", "x11_theta3",
    "x12_lshank_x", "x13_lshank_y", "x14_theta4",
)  # fmt: skip
#: Indices of the four limb angles theta1..theta4 in the maximal coordinates.
ANGLE_IDX = (4, 7, 10, 13)
TORQUE_NAMES = ("Tr1", "Tr2", "Tr3", "Tr4", "Tr5", "Tr6")
GROUND_NAMES = ("Fg1", "Fg2", "Fg3", "Fg4")


def q_to_x(q: np.ndarray, qd: np.ndarray, body: BodyParams) -> tuple[np.ndarray, np.ndarray]:
    """Maximal coordinates from the paper's generalized ones.

    Args:
        q: (..., 6) = [x1, x2, theta1, theta2, theta3, theta4] (m, rad), absolute angles.
        qd: (..., 6) their time derivatives.
        body: lengths.

    Returns:
        x, xd: (..., 14) positions/angles and velocities of the maximal coordinates.
    """
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    h1, h2 = body.l1 / 2.0, body.l2 / 2.0
    x1, x2, t1, t2, t3, t4 = np.moveaxis(q, -1, 0)
    v1, v2, w1, w2, w3, w4 = np.moveaxis(qd, -1, 0)
    c1, s1, c2, s2 = np.cos(t1), np.sin(t1), np.cos(t2), np.sin(t2)
    c3, s3, c4, s4 = np.cos(t3), np.sin(t3), np.cos(t4), np.sin(t4)
    x3, x4 = x1 + h1 * c1, x2 - h1 * s1
    x6, x7 = x1 + h1 * c2, x2 - h1 * s2
    x9, x10 = x1 + 2 * h1 * c1 + h2 * c3, x2 - 2 * h1 * s1 - h2 * s3
    x12, x13 = x1 + 2 * h1 * c2 + h2 * c4, x2 - 2 * h1 * s2 - h2 * s4
    x = np.stack([x1, x2, x3, x4, t1, x6, x7, t2, x9, x10, t3, x12, x13, t4], axis=-1)
    xd3, xd4 = v1 - h1 * s1 * w1, v2 - h1 * c1 * w1
    xd6, xd7 = v1 - h1 * s2 * w2, v2 - h1 * c2 * w2
    xd9 = v1 - 2 * h1 * s1 * w1 - h2 * s3 * w3
    xd10 = v2 - 2 * h1 * c1 * w1 - h2 * c3 * w3
    xd12 = v1 - 2 * h1 * s2 * w2 - h2 * s4 * w4
    xd13 = v2 - 2 * h1 * c2 * w2 - h2 * c4 * w4
    xd = np.stack(
        [v1, v2, xd3, xd4, w1, xd6, xd7, w2, xd9, xd10, w3, xd12, xd13, w4], axis=-1
    )
    return x, xd


def initial_q() -> np.ndarray:
    """The paper's initial generalized coordinates [x1, x2, theta1..theta4], shape (6,)."""
    return np.array([*INITIAL_HIP, *INITIAL_ANGLES], dtype=float)


def feet_from_x(x: np.ndarray, xd: np.ndarray, body: BodyParams) -> tuple[np.ndarray, np.ndarray]:
    """Foot positions and velocities, (..., 2, 2) = [right, left] x [x, y], from maximal coords."""
    h2 = body.l2 / 2.0
    out_p, out_v = [], []
    for cx, cy, a in ((8, 9, 10), (11, 12, 13)):
        ca, sa = np.cos(x[..., a]), np.sin(x[..., a])
        w = xd[..., a]
        out_p.append(np.stack([x[..., cx] + h2 * ca, x[..., cy] - h2 * sa], axis=-1))
        out_v.append(np.stack([xd[..., cx] - h2 * sa * w, xd[..., cy] - h2 * ca * w], axis=-1))
    return np.stack(out_p, axis=-2), np.stack(out_v, axis=-2)


# --------------------------------------------------------------------------------------
# Overrides by name (``--set NAME=VALUE``)


@dataclass(frozen=True)
class Overrides:
    """Parsed ``NAME=VALUE`` overrides, split by the dataclass they belong to."""

    body: dict[str, float] = field(default_factory=dict)
    options: dict[str, Any] = field(default_factory=dict)
    other: dict[str, float] = field(default_factory=dict)


def body_field_names() -> tuple[str, ...]:
    return tuple(f.name for f in fields(BodyParams))


def apply_body_overrides(body: BodyParams, values: dict[str, float]) -> BodyParams:
    """Return ``body`` with the named fields replaced; an unknown name raises ValueError."""
    names = body_field_names()
    for k, v in values.items():
        if k not in names:
            raise ValueError(f"unknown model parameter {k!r} (known: {', '.join(names)})")
        if not math.isfinite(float(v)):
            raise ValueError(f"model parameter {k} must be finite, got {v!r}")
    return dataclasses.replace(body, **{k: float(v) for k, v in values.items()})
