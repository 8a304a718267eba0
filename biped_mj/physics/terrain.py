"""Terrain height yg(x) along the walking surface, shared by both engines and the visuals.

The paper's rough terrain (sec. 4.1): heights added to the walking surface in cells 0.1 m
wide, ``multiplier * N(0, 1)``, with *one fixed set* of random numbers for every multiplier.
``yg(x)`` is piecewise constant per cell. Heights are in the robot's (slope) frame: y is the
normal to the walking plane, so on a ramp the bumps stand on the slope.

The random numbers are drawn once from ``numpy.random.default_rng(seed)`` over a fixed span of
cells starting at ``X_START``; outside the span the surface is flat (height 0). The span covers
far more than any 10 s walk (< 20 m).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from biped_mj.errors import BipedError

CELL = 0.1  #: cell width (m)
X_START = -5.0  #: left edge of the first rough cell (m)
N_CELLS = 600  #: number of cells: the rough span is [-5 m, 55 m)
DEFAULT_SEED = 0  #: the fixed terrain seed used for every roughness multiplier
MAX_ROUGHNESS = 0.5  #: largest roughness multiplier accepted (m)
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


def height(table: np.ndarray, x: np.ndarray) -> np.ndarray:
    """yg(x) for each simulation: ``table`` (B, N_CELLS + 2) from :func:`terrain_table`.

    Args:
        table: padded cell heights, one row per simulation.
        x: positions along the surface (m), shape (B,) or (B, k).

    Returns:
        Heights (m), the shape of ``x``. Non-finite x gives height 0.
    """
    x = np.asarray(x, dtype=float)
    idx = np.floor((x - X_START) / CELL)
    idx = np.where(np.isfinite(idx), idx, -1.0)
    idx = np.clip(idx + 1, 0, N_CELLS + 1).astype(np.intp)
    rows = np.arange(table.shape[0]).reshape((-1,) + (1,) * (x.ndim - 1))
    return table[rows, idx]


def height_scalar(row: Sequence[float], x: float) -> float:
    """:func:`height` for one simulation and one position, in float arithmetic (no NumPy).

    Args:
        row: that simulation's padded cell heights, ``terrain_table([terrain])[0].tolist()``.
        x: position along the surface (m).

    Returns:
        yg(x) (m), the value :func:`height` gives (0 outside the rough span and for non-finite x).
    """
    v = (x - X_START) / CELL
    if not math.isfinite(v):
        return row[0]
    i = math.floor(v) + 1
    return row[0 if i < 0 else (N_CELLS + 1 if i > N_CELLS + 1 else i)]
