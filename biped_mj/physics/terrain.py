"""Terrain height yg(x) along the walking surface, shared by both engines and the visuals.

The paper's rough terrain (sec. 4.1): heights added to the walking surface in cells 0.1 m
wide, ``multiplier * N(0, 1)``, with *one fixed set* of random numbers for every multiplier.
Heights are in the robot's (slope) frame: y is the normal to the walking plane, so on a ramp
the bumps stand on the slope.

Two *readings* of "heights added at 0.1 m intervals" (the Options Decision ``terrain``;
:data:`READINGS`), both pure functions ``height(table, x, reading)`` of the per-simulation
table and the position:

* ``"step"``: piecewise constant, cell k (``X_START + k CELL <= x < X_START + (k+1) CELL``)
  has height ``h_k``: 1-4 cm step edges (vertical walls) at every cell boundary at 0.01-0.02 m;
* ``"linear"``: the numbers are samples at the cell centres ``X_START + (k + 0.5) CELL`` and
  the surface is the straight line between neighbouring samples (slopes, no walls); it goes
  linearly to 0 over the half cell outside each end of the span.

The random numbers are drawn once from ``numpy.random.default_rng(seed)`` over a fixed span of
cells starting at ``X_START``; outside the span the surface is flat (height 0). The span covers
far more than any 10 s walk (< 20 m).

:func:`height` is the vectorised form; the MuJoCo engine's compiled step (and the suite's
Physics) read one position with the same rule in
:func:`biped_mj.physics.step_kernel.height_at` (held to :func:`height` by
``tests/test_step_kernel.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from biped_mj.errors import BipedError

CELL = 0.1  #: cell width (m)
X_START = -5.0  #: left edge of the first rough cell (m)
N_CELLS = 600  #: number of cells: the rough span is [-5 m, 55 m)
DEFAULT_SEED = 0  #: the fixed terrain seed used for every roughness multiplier
MAX_ROUGHNESS = 0.5  #: largest roughness multiplier accepted (m)
#: The readings of the cell heights (see the module docstring); the first is the default of
#: ``Options.terrain``.
READINGS = ("linear", "step")
#: The paper's roughness multipliers (Tables 6 and 8).
PAPER_ROUGHNESS = (0.0, 0.001, 0.002, 0.005, 0.01, 0.015, 0.02, 0.03, 0.04)


@lru_cache(maxsize=64)
def unit_heights(seed: int = DEFAULT_SEED) -> np.ndarray:
    """The fixed N(0, 1) numbers of the terrain with this seed, shape (N_CELLS,), read-only."""
    h = np.random.default_rng(int(seed)).standard_normal(N_CELLS)
    h.flags.writeable = False
    return h


@dataclass(frozen=True)
class Terrain:
    """One rough surface: ``roughness`` (m, the paper's multiplier) times the seed's numbers."""

    roughness: float = 0.0
    seed: int = DEFAULT_SEED

    def __post_init__(self) -> None:
        if not (math.isfinite(self.roughness) and 0.0 <= self.roughness <= MAX_ROUGHNESS):
            raise BipedError(
                f"roughness must be in [0, {MAX_ROUGHNESS}] m, got {self.roughness!r}"
            )
        if int(self.seed) != self.seed or self.seed < 0:
            raise BipedError(f"terrain seed must be a non-negative integer, got {self.seed!r}")

    @property
    def flat(self) -> bool:
        return self.roughness == 0.0

    def heights(self) -> np.ndarray:
        """Cell heights (m), shape (N_CELLS,)."""
        return self.roughness * unit_heights(self.seed)

    def cell_edges(self) -> np.ndarray:
        """Cell boundaries (m), shape (N_CELLS + 1,)."""
        return X_START + CELL * np.arange(N_CELLS + 1)


def terrain_table(terrains: list[Terrain] | tuple[Terrain, ...]) -> np.ndarray:
    """Stack the cell heights of several terrains, (B, N_CELLS + 2), padded with 0 at both ends.

    The padding makes :func:`height` return 0 outside the rough span without branching.
    """
    table = np.zeros((len(terrains), N_CELLS + 2))
    for i, t in enumerate(terrains):
        if not t.flat:
            table[i, 1:-1] = t.heights()
    return table


def height(table: np.ndarray, x: np.ndarray, reading: str = "linear") -> np.ndarray:
    """yg(x) for each simulation: ``table`` (B, N_CELLS + 2) from :func:`terrain_table`.

    Args:
        table: padded cell heights, one row per simulation (row[0] = row[-1] = 0).
        x: positions along the surface (m), shape (B,) or (B, k).
        reading: ``"step"`` or ``"linear"`` (module docstring).

    Returns:
        Heights (m), the shape of ``x``. Non-finite x gives height 0.

    Exactly (v = (x - X_START) / CELL, row = table[b], N = N_CELLS):

    * step: ``row[clip(floor(v) + 1, 0, N + 1)]``;
    * linear: ``u = v + 0.5``, ``i = clip(floor(u), 0, N)``, ``f = clip(u - i, 0, 1)``,
      ``row[i] (1 - f) + row[i + 1] f``.
    """
    x = np.asarray(x, dtype=float)
    rows = np.arange(table.shape[0]).reshape((-1,) + (1,) * (x.ndim - 1))
    v = (x - X_START) / CELL
    finite = np.isfinite(v)
    if reading == "step":
        idx = np.where(finite, np.floor(np.where(finite, v, 0.0)), -1.0)
        idx = np.clip(idx + 1, 0, N_CELLS + 1).astype(np.intp)
        return table[rows, idx]
    if reading != "linear":
        raise BipedError(f"terrain reading must be one of {READINGS}, got {reading!r}")
    u = np.where(finite, v + 0.5, -1.0)
    i = np.clip(np.floor(u), 0, N_CELLS)
    f = np.clip(u - i, 0.0, 1.0)
    i = i.astype(np.intp)
    return table[rows, i] * (1.0 - f) + table[rows, i + 1] * f
