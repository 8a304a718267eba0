"""Human-readable names of the recorded signals (one home, for plots and viewers).

The paper's symbols (``theta1``, ``Tr3``, ``Fg2``, ``y9``) stay the channel names of the data
sets and networks (:mod:`biped_mj.learning.names`); these are the labels a person reads beside
them, with units. Angles are absolute limb angles (rad, clockwise from +x, see
:mod:`biped_mj.physics.params`), torques in N m, ground forces in N (slope frame: horizontal
= along the surface, vertical = normal to it). The CPG neurons are numbered as in
docs/model.md section 8.1: per joint a flexor/extensor pair, right leg first.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "ANGLE_LABELS",
    "CPG_JOINTS",
    "CPG_LABELS",
    "GROUND_LABELS",
    "SIDES",
    "Signal",
    "TORQUE_LABELS",
]

#: the legs, in the order of every per-leg array (right first)
SIDES = ("right", "left")


@dataclass(frozen=True)
class Signal:
    """One recorded channel: ``symbol`` (the paper's), ``label`` (what it is), ``unit``."""

    symbol: str
    label: str
    unit: str

    @property
    def title(self) -> str:
        """``"right thigh θ1 (rad)"``: the label, the symbol and the unit."""
        text = f"{self.label} {self.symbol}"
        return f"{text} ({self.unit})" if self.unit else text


#: theta1..theta4 (x5, x8, x11, x14)
ANGLE_LABELS = (
    Signal("θ1", "right thigh", "rad"),
    Signal("θ2", "left thigh", "rad"),
    Signal("θ3", "right shank", "rad"),
    Signal("θ4", "left shank", "rad"),
)
#: Tr1..Tr6 (docs/model.md: hips, knees, ankles, right before left)
TORQUE_LABELS = (
    Signal("Tr1", "right hip torque", "N m"),
    Signal("Tr2", "left hip torque", "N m"),
    Signal("Tr3", "right knee torque", "N m"),
    Signal("Tr4", "left knee torque", "N m"),
    Signal("Tr5", "right ankle torque", "N m"),
    Signal("Tr6", "left ankle torque", "N m"),
)
#: Fg1..Fg4
GROUND_LABELS = (
    Signal("Fg1", "right foot horizontal force", "N"),
    Signal("Fg2", "right foot vertical force", "N"),
    Signal("Fg3", "left foot horizontal force", "N"),
    Signal("Fg4", "left foot vertical force", "N"),
)
#: the CPG's joints and their neurons (1-based): joint -> ((side, flexor, extensor), ...)
CPG_JOINTS: dict[str, tuple[tuple[str, int, int], ...]] = {
    "hips": (("right", 1, 2), ("left", 3, 4)),
    "knees": (("right", 5, 6), ("left", 7, 8)),
    "ankles": (("right", 9, 10), ("left", 11, 12)),
}
#: y1..y12, the neuron outputs max(0, u) (dimensionless)
CPG_LABELS = tuple(
    Signal(f"y{i}", f"{side} {joint[:-1]} {role}", "")
    for joint, pairs in CPG_JOINTS.items()
    for side, flexor, extensor in pairs
    for i, role in ((flexor, "flexor"), (extensor, "extensor"))
)
