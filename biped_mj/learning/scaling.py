"""Per-channel min/max rescaling to [-0.5, 0.5] (Catalbas & Morgul's data normalisation).

The paper rescales every input and output channel of the networks to [-0.5, 0.5]. The
minimum and maximum of each channel come from the TRAINING split only (over all its
patterns and time samples); validation and test data are mapped with the same numbers and
may fall slightly outside [-0.5, 0.5].

The map is ``y = (x - offset) * scale`` with ``offset = (min + max) / 2`` and
``scale = 1 / (max - min)``, so ``min -> -0.5`` and ``max -> +0.5``; the inverse is
``x = y / scale + offset``. A channel whose range is zero (``max - min <= 1e-12 *
max(1, |min|, |max|)``, e.g. a constant bias input of 1) cannot be rescaled and is passed
through unchanged (``offset = 0``, ``scale = 1``, ``passthrough = True``). Values keep the
channel's physical units on the ``x`` side; the ``y`` side is dimensionless.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

#: Relative tolerance under which a channel's range counts as zero.
ZERO_RANGE_RTOL = 1e-12
#: The interval [min, max] is mapped onto.
TARGET = (-0.5, 0.5)


@dataclass(eq=False)
class MinMaxScaling:
    """Per-channel affine map of [min, max] onto [-0.5, 0.5]; arrays have the channel last.

    Attributes:
        names: channel names, in channel order.
        data_min, data_max: per-channel minimum and maximum (physical units), shape (C,).
        passthrough: per-channel flag, True where the range is zero and the channel is left
            unchanged by :meth:`transform` and :meth:`inverse`.
    """

    names: tuple[str, ...]
    data_min: np.ndarray
    data_max: np.ndarray
    passthrough: np.ndarray

    def __post_init__(self) -> None:
        self.names = tuple(str(n) for n in self.names)
        self.data_min = np.asarray(self.data_min, dtype=np.float64).reshape(-1)
        self.data_max = np.asarray(self.data_max, dtype=np.float64).reshape(-1)
        self.passthrough = np.asarray(self.passthrough, dtype=bool).reshape(-1)
        c = len(self.names)
        for label, arr in (
            ("data_min", self.data_min),
            ("data_max", self.data_max),
            ("passthrough", self.passthrough),
        ):
            if arr.shape != (c,):
                raise ValueError(f"{label} has {arr.size} entries for {c} channel names")
        if len(set(self.names)) != c:
            raise ValueError(f"channel names are not unique: {list(self.names)}")
        if not (np.all(np.isfinite(self.data_min)) and np.all(np.isfinite(self.data_max))):
            raise ValueError("data_min/data_max must be finite")
        bad = [
            n for n, lo, hi in zip(self.names, self.data_min, self.data_max, strict=True) if hi < lo
        ]
        if bad:
            raise ValueError(f"data_max < data_min for channels {bad}")
        zero = self.data_max - self.data_min <= _zero_tol(self.data_min, self.data_max)
        wrong = [
            n for n, p, z in zip(self.names, self.passthrough, zero, strict=True) if z and not p
        ]
        if wrong:
            raise ValueError(f"channels {wrong} have zero range and must be passthrough")

    @classmethod
    def fit(cls, data: np.ndarray | Sequence[np.ndarray], names: Sequence[str]) -> MinMaxScaling:
        """Fit to ``data``: min and max per channel over all patterns and time samples.

        Args:
            data: an array (P, T, C) (any shape with the channel last), or a list of such
                arrays with the same C (e.g. patterns of different lengths).
            names: the C channel names.

        Raises:
            ValueError: on a channel-count mismatch, empty data, or non-finite values.
        """
        arrays = (
            [np.asarray(data)] if isinstance(data, np.ndarray) else [np.asarray(a) for a in data]
        )
        names = tuple(names)
        c = len(names)
        if not arrays:
            raise ValueError("no data to fit")
        lo = np.full(c, np.inf)
        hi = np.full(c, -np.inf)
        n = 0
        for i, a in enumerate(arrays):
            if a.ndim == 0 or a.shape[-1] != c:
                raise ValueError(
                    f"data[{i}] has shape {a.shape}; expected (..., {c}) for {c} names"
                )
            a2 = a.reshape(-1, c).astype(np.float64, copy=False)
            if a2.shape[0] == 0:
                continue
            finite = np.isfinite(a2).all(axis=0)
            if not finite.all():
                bad = [names[j] for j in np.nonzero(~finite)[0]]
                raise ValueError(f"data[{i}] has non-finite values in channels {bad}")
            lo = np.minimum(lo, a2.min(axis=0))
            hi = np.maximum(hi, a2.max(axis=0))
            n += a2.shape[0]
        if n == 0:
            raise ValueError("no samples to fit")
        passthrough = hi - lo <= _zero_tol(lo, hi)
        return cls(names, lo, hi, passthrough)

    @property
    def n_channels(self) -> int:
        return len(self.names)

    @property
    def offset(self) -> np.ndarray:
        """Per-channel offset (physical units): (min + max) / 2, 0 for passthrough."""
        return np.where(self.passthrough, 0.0, 0.5 * (self.data_min + self.data_max))

    @property
    def scale(self) -> np.ndarray:
        """Per-channel scale (1 / physical unit): 1 / (max - min), 1 for passthrough."""
        rng = np.where(self.passthrough, 1.0, self.data_max - self.data_min)
        return 1.0 / rng

    def _check(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x)
        if x.ndim == 0 or x.shape[-1] != self.n_channels:
            raise ValueError(
                f"array of shape {x.shape} does not end in the {self.n_channels} channels "
                f"{list(self.names)}"
            )
        return x

    def transform(self, x: np.ndarray) -> np.ndarray:
        """Physical (..., C) -> scaled (..., C) float64; [min, max] -> [-0.5, 0.5]."""
        x = self._check(x)
        return (x - self.offset) * self.scale

    def inverse(self, y: np.ndarray) -> np.ndarray:
        """Scaled (..., C) -> physical (..., C) float64; the inverse of :meth:`transform`."""
        y = self._check(y)
        return y / self.scale + self.offset

    def torch_params(self, dtype: Any = np.float32) -> tuple[np.ndarray, np.ndarray]:
        """(offset, scale), each shape (C,), for ``y = (x - offset) * scale`` in a model.

        Wrap with ``torch.as_tensor`` (e.g. as buffers); inverse ``x = y / scale + offset``.
        """
        return self.offset.astype(dtype), self.scale.astype(dtype)

    def subset(self, names: Sequence[str]) -> MinMaxScaling:
        """The scaling of the channels ``names`` (in that order)."""
        idx = [self.index(n) for n in names]
        return MinMaxScaling(
            tuple(names), self.data_min[idx], self.data_max[idx], self.passthrough[idx]
        )

    def index(self, name: str) -> int:
        """Channel index of ``name``; KeyError naming the known channels if absent."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no channel {name!r}; channels are {list(self.names)}") from None

    def to_dict(self) -> dict[str, Any]:
        """Plain lists and floats (for JSON, HDF5 attributes, torch checkpoints)."""
        return {
            "kind": "minmax",
            "target": list(TARGET),
            "names": list(self.names),
            "min": [float(v) for v in self.data_min],
            "max": [float(v) for v in self.data_max],
            "passthrough": [bool(v) for v in self.passthrough],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> MinMaxScaling:
        """Inverse of :meth:`to_dict`; ValueError naming a missing or bad key."""
        missing = [k for k in ("names", "min", "max") if k not in d]
        if missing:
            raise ValueError(f"scaling dict lacks keys {missing}")
        if d.get("kind", "minmax") != "minmax":
            raise ValueError(f"scaling kind {d['kind']!r} is not 'minmax'")
        if "target" in d and [float(v) for v in d["target"]] != list(TARGET):
            raise ValueError(f"scaling target {d['target']} is not {list(TARGET)}")
        lo = np.asarray(d["min"], dtype=np.float64)
        hi = np.asarray(d["max"], dtype=np.float64)
        if "passthrough" in d:
            pt = np.asarray(d["passthrough"], dtype=bool)
        else:
            pt = hi - lo <= _zero_tol(lo, hi)
        return cls(tuple(d["names"]), lo, hi, pt)

    def equals(self, other: MinMaxScaling) -> bool:
        """Same names, bounds and passthrough flags (exactly)."""
        return (
            self.names == other.names
            and np.array_equal(self.data_min, other.data_min)
            and np.array_equal(self.data_max, other.data_max)
            and np.array_equal(self.passthrough, other.passthrough)
        )

    def describe(self) -> list[str]:
        """One line per channel: name, [min, max] or 'passthrough'."""
        out = []
        for n, lo, hi, p in zip(
            self.names, self.data_min, self.data_max, self.passthrough, strict=True
        ):
            out.append(
                f"{n}: " + (f"constant {lo:.6g} (passthrough)" if p else f"[{lo:.6g}, {hi:.6g}]")
            )
        return out


def _zero_tol(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return ZERO_RANGE_RTOL * np.maximum(1.0, np.maximum(np.abs(lo), np.abs(hi)))
