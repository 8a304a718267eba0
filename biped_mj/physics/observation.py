"""What a controller reads from either engine at one instant, for the k active simulations."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from biped_mj.physics.geometry import q_to_x
from biped_mj.physics.params import BodyParams


@dataclass
class Observation:
    """The robot's state and ground interaction at time ``t`` (robot = slope frame, SI units).

    Attributes:
        t: simulation time (s).
        q, qd: (k, 6) generalized coordinates [x1, x2, theta1..theta4] (absolute angles, m and
            rad) and their rates.
        feet, feet_vel: (k, 2, 2) [right, left] x [x, y] foot positions (m) and velocities (m/s).
        ground_force: (k, 4) Fg1..Fg4 (N): right foot x, y; left foot x, y.
        contact: (k, 2) bool, foot below the terrain (the spring-damper acts).
        body: the lengths used to compute the maximal coordinates on demand.
    """

    t: float
    q: np.ndarray
    qd: np.ndarray
    feet: np.ndarray
    feet_vel: np.ndarray
    ground_force: np.ndarray
    contact: np.ndarray
    body: BodyParams
    _x: np.ndarray | None = field(default=None, repr=False)
    _xd: np.ndarray | None = field(default=None, repr=False)

    def rows(self, sl: slice, t: float | None = None) -> Observation:
        """The observation of rows ``sl`` (a slice), at time ``t`` (default: the same)."""
        return Observation(self.t if t is None else t, self.q[sl], self.qd[sl], self.feet[sl],
                           self.feet_vel[sl], self.ground_force[sl], self.contact[sl],
                           self.body)  # fmt: skip

    def _max(self) -> None:
        if self._x is None or self._xd is None:
            self._x, self._xd = q_to_x(self.q, self.qd, self.body)

    @property
    def x(self) -> np.ndarray:
        """(k, 14) maximal coordinates x1..x14."""
        self._max()
        return self._x

    @property
    def xd(self) -> np.ndarray:
        """(k, 14) maximal velocities x1'..x14'."""
        self._max()
        return self._xd

    @property
    def theta(self) -> np.ndarray:
        """(k, 4) limb angles theta1..theta4 (rad)."""
        return self.q[:, 2:6]

    @property
    def omega(self) -> np.ndarray:
        """(k, 4) limb angular velocities (rad/s)."""
        return self.qd[:, 2:6]

    @property
    def hip(self) -> np.ndarray:
        """(k, 2) hip position (m)."""
        return self.q[:, :2]

    @property
    def fg_vertical(self) -> np.ndarray:
        """(k, 2) Fg2, Fg4 (N)."""
        return self.ground_force[:, 1::2]
