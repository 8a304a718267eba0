"""The ground: a spring-damper at each point foot with a touchdown anchor (docs/model.md, "Ground").

While a foot is below the terrain (``y < yg(x)``)::

    Fx = -kg (x - x0) - bg x'
    Fy = -kg (y - y0) + bg f(-y')        (f = max(0, .): the damper only resists sinking)

else ``Fx = Fy = 0``. ``(x0, y0)`` is the *anchor*: the foot position at the start of the step
during which it went below the terrain. It is refreshed at the start of every step while the
foot is above the terrain, and frozen while the foot is below. Both engines use these functions,
so the contact law exists once.

Arrays are batched: feet ``(B, 2, 2)`` = [right, left] x [x, y] in the robot (slope) frame, m.
The MuJoCo engine's compiled step evaluates the same law per simulation
(:func:`biped_mj.physics.step_kernel.observe_row`, ``prepare_row``; held to these functions by
``tests/test_step_kernel.py``).
"""

from __future__ import annotations

import numpy as np

from biped_mj.physics import terrain as _terrain


def below(feet: np.ndarray, table: np.ndarray | None, reading: str = "linear",
          anchor: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """(B, 2) bool: which feet are below the terrain, ``y < yg(x)``. ``table`` None means flat
    (yg = 0); ``reading`` is the terrain reading (:func:`biped_mj.physics.terrain.height`).
    With ``anchor`` (B, 2, 2) the height is read under the anchors' x instead of the feet's
    (``terrain_contact = anchor``: a stance foot keeps reading its touchdown point)."""
    if table is None:
        return feet[..., 1] < 0.0
    x = feet[..., 0] if anchor is None else anchor[..., 0]
    return feet[..., 1] < _terrain.height(table, x, reading)


def refresh_anchors(anchor: np.ndarray, feet: np.ndarray, is_below: np.ndarray) -> None:
    """In place: anchors of the feet that are above the terrain move to the feet (step start)."""
    np.copyto(anchor, feet, where=~is_below[..., None])


def forces(
    feet: np.ndarray,
    feet_vel: np.ndarray,
    anchor: np.ndarray,
    is_below: np.ndarray,
    kg: float,
    bg: float,
) -> np.ndarray:
    """Ground forces (B, 2, 2) = [right, left] x [Fx, Fy] (N): Fg1, Fg2 and Fg3, Fg4."""
    f = -kg * (feet - anchor)
    f[..., 0] -= bg * feet_vel[..., 0]
    f[..., 1] += bg * np.maximum(0.0, -feet_vel[..., 1])
    f *= is_below[..., None]
    return f
