"""Simulation configurations (what each experiment of the paper varies) and engine factories."""

from __future__ import annotations

import csv
import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from biped_mj.errors import BipedError
from biped_mj.physics.params import DT, BodyParams, Options
from biped_mj.physics.terrain import DEFAULT_SEED, Terrain

MAX_RAMP_DEG = 30.0
ENGINES = ("mujoco", "reference")


@dataclass(frozen=True)
class RunConfig:
    """One simulation: speed excitation, ramp (deg, + uphill), roughness (m), terrain seed,
    mass scale (x every mass) and per-joint torque limit (N m, inf = none)."""

    u0: float = 4.5
    ramp_deg: float = 0.0
    roughness: float = 0.0
    terrain_seed: int = DEFAULT_SEED
    mass_scale: float = 1.0
    torque_limit: float = math.inf

    def __post_init__(self) -> None:
        for name in ("u0", "ramp_deg", "roughness", "mass_scale"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise BipedError(f"{name} must be a finite number, got {v!r}")
        if abs(self.ramp_deg) > MAX_RAMP_DEG:
            raise BipedError(
                f"ramp_deg must be within +-{MAX_RAMP_DEG} degrees, got {self.ramp_deg}"
            )
        if self.mass_scale <= 0:
            raise BipedError(f"mass_scale must be > 0, got {self.mass_scale}")
        if math.isnan(self.torque_limit) or self.torque_limit <= 0:
            raise BipedError(f"torque_limit must be > 0 (inf = none), got {self.torque_limit}")
        Terrain(self.roughness, self.terrain_seed)  # validates both

    @property
    def terrain(self) -> Terrain:
        return Terrain(self.roughness, self.terrain_seed)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


CONFIG_COLUMNS = tuple(f.name for f in fields(RunConfig))


def read_configs_csv(path: str | Path) -> list[RunConfig]:
    """Configurations from a CSV with columns u0, ramp_deg and optionally the other fields."""
    path = Path(path)
    if not path.exists():
        raise BipedError(f"configuration file {path} does not exist")
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        cols = reader.fieldnames or []
        missing = {"u0", "ramp_deg"} - set(cols)
        if missing:
            raise BipedError(f"{path}: missing column(s) {sorted(missing)} (have {cols})")
        unknown = [c for c in cols if c not in CONFIG_COLUMNS]
        if unknown:
            raise BipedError(f"{path}: unknown column(s) {unknown} (known: {list(CONFIG_COLUMNS)})")
        out = []
        for line, row in enumerate(reader, start=2):
            try:
                vals: dict[str, Any] = {}
                for k, v in row.items():
                    if v is None or v == "":
                        continue
                    vals[k] = int(v) if k == "terrain_seed" else float(v)
                out.append(RunConfig(**vals))
            except ValueError as e:
                raise BipedError(f"{path}, line {line}: {e}") from e
    if not out:
        raise BipedError(f"{path}: no configurations")
    return out


def make_engine(
    kind: str,
    configs: list[RunConfig],
    body: BodyParams | None = None,
    options: Options | None = None,
    dt: float = DT,
    **kwargs: Any,
):
    """An engine holding one simulation per configuration."""
    from biped_mj.physics.mujoco_engine import MujocoEngine
    from biped_mj.physics.reference import ReferenceEngine

    if kind not in ENGINES:
        raise BipedError(f"engine must be one of {ENGINES}, got {kind!r}")
    cls = MujocoEngine if kind == "mujoco" else ReferenceEngine
    return cls(
        n=len(configs),
        body=body,
        options=options,
        ramp_deg=np.array([c.ramp_deg for c in configs]),
        terrains=[c.terrain for c in configs],
        mass_scale=np.array([c.mass_scale for c in configs]),
        torque_limit=np.array([c.torque_limit for c in configs]),
        dt=dt,
        **kwargs,
    )
