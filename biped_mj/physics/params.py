"""Physical parameters, modelling decisions and the initial state of the Taga biped.

Everything here follows ``docs/model.md`` (the complete model). Units are
SI: kg, m, s, N, N m, rad. Angles are measured from the +x axis turning clockwise in the
walking plane (x forward, y up), so a segment hanging straight down has angle pi/2.

The model document's **Decisions** are the fields of :class:`Options`, each defaulting to the model
document's
choice; the alternative reading of the seed is kept so that it can be switched and compared.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from typing import Any, Literal

import numpy as np

from biped_mj.errors import BipedError

KneeStop = Literal["spring", "printed"]
AnkleGate = Literal["step", "force"]
AnkleFlight = Literal["removed", "applied"]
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

    def __post_init__(self) -> None:
        # a physically impossible robot must be refused, not simulated into NaNs
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, int | float) and math.isfinite(v)):
                raise BipedError(f"model parameter {f.name} must be a finite number, got {v!r}")
        for name in ("M", "m1", "m2", "l1", "l2"):
            if getattr(self, name) <= 0:
                raise BipedError(f"model parameter {name} must be > 0 (a mass in kg or a length "
                                 f"in m), got {getattr(self, name)!r}")  # fmt: skip
        for name in ("g", "b1", "b2", "bk", "kk", "kg", "bg"):
            if getattr(self, name) < 0:
                raise BipedError(f"model parameter {name} must be >= 0 (gravity, damping or "
                                 f"stiffness), got {getattr(self, name)!r}")  # fmt: skip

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
            raise BipedError(f"mass_scale must be a positive finite number, got {mass_scale!r}")
        return dataclasses.replace(
            self, M=self.M * mass_scale, m1=self.m1 * mass_scale, m2=self.m2 * mass_scale
        )


@dataclass(frozen=True)
class Options:
    """The model's Decisions (docs/model.md), each a named option, its default the document's.

    * ``ground_moment``: the ground force's moment on the shank (Fg1, Fg2 terms of the shank
      equation). ``True`` is physics; ``False`` reproduces a public C++ reimplementation's bug.
    * ``knee``: knee stopper form. ``"spring"`` is ``-kk f(x5-x11) - (b2 + bk h(x5-x11))(...)``,
      a stiff one-sided spring-damper; ``"printed"`` is the appendix as printed, ``-kk h(...)``
      and ``bk f(...)``: a constant 10 kN m torque switching at the limit (ill-posed).
    * ``ankle_gate``: ankle torque gate. ``"step"`` is h(Fg2) (ankle acts in stance only);
      ``"force"`` is the seed's eq. 8, max(0, Fg2), which scales the torque by the force.
    * ``ankle_flight``: the plant's ankle gate (D4). ``"removed"``: the ankle torque Tr5 (Tr6)
      of any controller acts only while Fg2 (Fg4) > 0, a point foot in the air having nothing to
      push against; ``"applied"``: the ungated plant, every commanded torque acts.
    * ``feedback``: ``"symmetric"`` is the model document's mirror-symmetric feedback with
      Feed2 = -Feed1 in full; ``"cpp"`` keeps ``+a4 h()`` in Feed2 (and Feed4) as the public
      C++ reimplementation does.
    * ``terrain``: how the rough terrain's numbers make a surface
      (:mod:`biped_mj.physics.terrain`): ``"linear"`` (default) straight lines between samples
      at the cell centres; ``"step"`` piecewise-constant 0.1 m cells (walls at the edges).
    * ``terrain_contact``: under which x the terrain height of the contact test ``y < yg(.)``
      is read: ``"anchor"`` (default) under the foot's ground anchor, i.e. its touchdown point
      while it is on the ground (a stance foot that slides onto a lower cell keeps its contact)
      and its position at the last step start while it is in the air; ``"foot"`` under the
      foot itself. docs/results/terrain_readings.md has the evidence for the defaults.
    * ``stabilization``: Baumgarte gain alpha = beta (1/s) for the reference's joint
      constraints; 0 switches stabilisation off (the constraint error then grows to ~1 mm in
      10 s; see benchmarks/constraint_drift.py).
    """

    ground_moment: bool = True
    knee: KneeStop = "spring"
    ankle_gate: AnkleGate = "step"
    ankle_flight: AnkleFlight = "removed"
    feedback: Feedback = "symmetric"
    stabilization: float = 500.0
    terrain: str = "linear"
    terrain_contact: str = "anchor"

    def __post_init__(self) -> None:
        from biped_mj.physics.terrain import READINGS

        if self.terrain not in READINGS:
            raise BipedError(f"terrain must be one of {READINGS}, got {self.terrain!r}")
        if self.terrain_contact not in ("foot", "anchor"):
            raise BipedError(f"terrain_contact must be 'foot' or 'anchor', got "
                             f"{self.terrain_contact!r}")  # fmt: skip
        if self.knee not in ("spring", "printed"):
            raise BipedError(f"knee must be 'spring' or 'printed', got {self.knee!r}")
        if self.ankle_gate not in ("step", "force"):
            raise BipedError(f"ankle_gate must be 'step' or 'force', got {self.ankle_gate!r}")
        if self.ankle_flight not in ("removed", "applied"):
            raise BipedError(
                f"ankle_flight must be 'removed' or 'applied', got {self.ankle_flight!r}"
            )
        if self.feedback not in ("symmetric", "cpp"):
            raise BipedError(f"feedback must be 'symmetric' or 'cpp', got {self.feedback!r}")
        if not (math.isfinite(self.stabilization) and self.stabilization >= 0):
            raise BipedError(f"stabilization must be >= 0, got {self.stabilization!r}")


#: pi/2 (rad): the angle of a segment hanging straight down (the hip damping and the CPG
#: feedback measure limb angles from it).
HALF_PI = 0.5 * math.pi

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


def initial_q() -> np.ndarray:
    """The paper's initial generalized coordinates [x1, x2, theta1..theta4], shape (6,)."""
    return np.array([*INITIAL_HIP, *INITIAL_ANGLES], dtype=float)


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
    """Return ``body`` with the named fields replaced; an unknown name or an impossible value
    (a mass or length <= 0, a negative gain) raises :class:`~biped_mj.errors.BipedError`."""
    names = body_field_names()
    for k, v in values.items():
        if k not in names:
            raise BipedError(f"unknown model parameter {k!r} (known: {', '.join(names)})")
        if not math.isfinite(float(v)):
            raise BipedError(f"model parameter {k} must be finite, got {v!r}")
    return dataclasses.replace(body, **{k: float(v) for k, v in values.items()})


def torque_limits(limit: float | np.ndarray, n: int) -> np.ndarray:
    """Motor torque limits (n, 6) (N m, inf = none) of n simulations, from a scalar, one limit
    per simulation (n,), or one per joint Tr1..Tr6, (n, 6) or (1, 6). A 1-D array is always
    one limit per simulation."""
    a = np.asarray(limit, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    return np.broadcast_to(a, (n, 6)).copy()
