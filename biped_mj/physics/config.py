"""Simulation configurations (what each experiment of the paper varies) and engine factories."""

from __future__ import annotations

import csv
import math
import numbers
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from biped_mj.errors import BipedError
from biped_mj.physics.params import DT, BodyParams, Options
from biped_mj.physics.terrain import DEFAULT_SEED, Terrain

MAX_RAMP_DEG = 30.0
ENGINES = ("mujoco", "reference")

#: the named physics modes: (integrator, physics step in s). ``exact`` is the paper's model
#: (RK4 at 1e-4 s, the reference engine's method); ``fast`` is the cheaper step that measures
#: best against it (``benchmarks/fast_mode.py``: verdict agreement and success rates per grid)
PHYSICS_MODES: dict[str, tuple[str, float]] = {"exact": ("RK4", DT), "fast": ("implicitfast", 5e-4)}
INTEGRATOR_NAMES = ("RK4", "implicitfast", "Euler")


@dataclass(frozen=True)
class PhysicsMode:
    """How the MuJoCo engine integrates the model: a named mode, the integrator and the step.

    ``PhysicsMode()`` is the exact mode. :meth:`named` builds a mode with optional overrides; a
    mode whose integrator or step differs from its name's is recorded as ``"custom"``.
    Controllers keep their own rates whatever the step (networks and PID at their
    ``control_dt``; the CPG is integrated at the physics step).
    """

    mode: str = "exact"
    integrator: str = "RK4"
    dt: float = DT

    def __post_init__(self) -> None:
        if self.mode not in (*PHYSICS_MODES, "custom"):
            raise BipedError(f"physics mode must be one of {(*PHYSICS_MODES,)}, got {self.mode!r}")
        if self.integrator not in INTEGRATOR_NAMES:
            raise BipedError(f"integrator must be one of {INTEGRATOR_NAMES}, got "
                             f"{self.integrator!r}")  # fmt: skip
        dt = self.dt
        if not (isinstance(dt, int | float) and math.isfinite(dt) and 1e-6 <= dt <= 1e-2):
            raise BipedError(f"physics step dt must be in [1e-6, 1e-2] s, got {dt!r}")
        if abs(1e-3 / dt - round(1e-3 / dt)) > 1e-6 and abs(dt / 1e-3 - round(dt / 1e-3)) > 1e-6:
            # the success test runs every 1 ms and the controllers every 10 ms
            raise BipedError(f"physics step dt must divide 1 ms (or be a multiple of it), "
                             f"got {dt!r}")  # fmt: skip

    @classmethod
    def named(cls, mode: str = "exact", integrator: str | None = None,
              dt: float | None = None) -> PhysicsMode:  # fmt: skip
        """The mode ``mode`` (``exact``/``fast``), with the integrator or step overridden."""
        if mode not in PHYSICS_MODES:
            raise BipedError(f"physics mode must be one of {(*PHYSICS_MODES,)}, got {mode!r}")
        base_int, base_dt = PHYSICS_MODES[mode]
        integ = base_int if integrator is None else integrator
        step = base_dt if dt is None else float(dt)
        same = integ == base_int and step == base_dt
        return cls(mode if same else "custom", integ, step)

    @classmethod
    def of(cls, integrator: str = "RK4", dt: float = DT) -> PhysicsMode:
        """The mode of an integrator and step: its name when it is a named mode, else custom."""
        for name, (integ, step) in PHYSICS_MODES.items():
            if (integ, step) == (integrator, dt):
                return cls(name, integ, step)
        return cls("custom", integrator, dt)

    @property
    def is_exact(self) -> bool:
        return (self.integrator, self.dt) == PHYSICS_MODES["exact"]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)



def _real(v: Any) -> bool:
    """A real number (Python's or NumPy's), not a bool."""
    return isinstance(v, numbers.Real) and not isinstance(v, bool | np.bool_)


@dataclass(frozen=True)
class RunConfig:
    """One simulation: speed excitation, ramp (deg, + uphill), roughness (m), terrain seed,
    mass scale (x every mass) and torque limit (N m, inf = none, the default: the paper's
    model has none): one number for every joint or six, Tr1..Tr6 (hip R, hip L, knee R, knee
    L, ankle R, ankle L). The home of these settings and their checks, for the engines and
    the dm_control suite alike (:class:`biped_mj.suite.taga_biped.BipedConfig` holds one);
    a bad value raises :class:`~biped_mj.errors.BipedError` (a ``ValueError``).
    """

    u0: float = 4.5
    ramp_deg: float = 0.0
    roughness: float = 0.0
    terrain_seed: int = DEFAULT_SEED
    mass_scale: float = 1.0
    torque_limit: float | tuple[float, ...] = math.inf

    def __post_init__(self) -> None:
        for name in ("u0", "ramp_deg", "roughness", "mass_scale"):
            v = getattr(self, name)
            if not _real(v) or not math.isfinite(v):
                raise BipedError(f"{name} must be a finite number, got {v!r}")
        if abs(self.ramp_deg) > MAX_RAMP_DEG:
            raise BipedError(
                f"ramp_deg must be within +-{MAX_RAMP_DEG} degrees, got {self.ramp_deg}"
            )
        if self.mass_scale <= 0:
            raise BipedError(f"mass_scale must be > 0, got {self.mass_scale}")
        lim = self.torque_limit
        if isinstance(lim, list | tuple | np.ndarray):
            lim = tuple(float(v) for v in lim)
            if len(lim) != 6:
                raise BipedError(f"torque_limit needs one value or six (Tr1..Tr6), got {lim}")
            object.__setattr__(self, "torque_limit", lim)
        vals = lim if isinstance(lim, tuple) else (lim,)
        if not all(_real(v) for v in vals) or any(
                math.isnan(v) or v <= 0 for v in vals):  # fmt: skip
            raise BipedError(f"torque_limit must be > 0 (inf = none), got {self.torque_limit}")
        Terrain(self.roughness, self.terrain_seed)  # validates both

    @property
    def terrain(self) -> Terrain:
        return Terrain(self.roughness, self.terrain_seed)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


CONFIG_COLUMNS = tuple(f.name for f in fields(RunConfig))


def read_configs_csv(path: str | Path) -> list[RunConfig]:
    """Configurations from a CSV with columns u0, ramp_deg and optionally the other fields.

    Every row must have exactly one field per header column; u0 and ramp_deg must be given
    in every row (a blank optional field means its default). Anything else is a
    :class:`~biped_mj.errors.BipedError` naming the file and the line.
    """
    path = Path(path)
    if not path.exists():
        raise BipedError(f"configuration file {path} does not exist")
    if path.is_dir():
        raise BipedError(f"configuration file {path} is a directory, not a CSV file")
    out = []
    try:
        with open(path, newline="") as f:
            reader = csv.reader(f)
            cols = [c.strip() for c in next(reader, [])]
            if not any(cols):
                raise BipedError(f"{path}: empty file (need a header with columns u0, ramp_deg)")
            missing = {"u0", "ramp_deg"} - set(cols)
            if missing:
                raise BipedError(f"{path}: missing column(s) {sorted(missing)} (have {cols})")
            unknown = [c for c in cols if c not in CONFIG_COLUMNS]
            if unknown:
                raise BipedError(f"{path}: unknown column(s) {unknown} "
                                 f"(known: {list(CONFIG_COLUMNS)})")  # fmt: skip
            dup = sorted({c for c in cols if cols.count(c) > 1})
            if dup:
                raise BipedError(f"{path}: column(s) {dup} given twice")
            for row in reader:
                line = reader.line_num
                if not row or all(not v.strip() for v in row):
                    continue  # a blank line
                if len(row) != len(cols):
                    raise BipedError(
                        f"{path}, line {line}: {len(row)} field(s) {row} for the "
                        f"{len(cols)} columns {cols}"
                    )
                vals: dict[str, Any] = {}
                for k, v in zip(cols, row, strict=True):
                    v = v.strip()
                    if not v:
                        if k in ("u0", "ramp_deg"):
                            raise BipedError(f"{path}, line {line}: {k} is blank")
                        continue
                    try:
                        if k == "torque_limit" and ";" in v:
                            vals[k] = tuple(float(t) for t in v.split(";"))
                            continue
                        vals[k] = int(v) if k == "terrain_seed" else float(v)
                    except ValueError:
                        what = "an integer" if k == "terrain_seed" else "a number"
                        raise BipedError(
                            f"{path}, line {line}: {k} is not {what}: {v!r}"
                        ) from None
                try:
                    out.append(RunConfig(**vals))
                except BipedError as e:
                    raise BipedError(f"{path}, line {line}: {e}") from None
    except UnicodeDecodeError:
        raise BipedError(f"configuration file {path} is not a text (CSV) file") from None
    except csv.Error as e:
        raise BipedError(f"configuration file {path} is not a valid CSV file ({e})") from None
    if not out:
        raise BipedError(f"{path}: no configurations")
    return out


def config_torque_limits(configs: list[RunConfig]) -> np.ndarray:
    """(n, 6) per-joint torque limits (N m) of configurations (a single value fills its row)."""
    out = np.empty((len(configs), 6))
    for i, c in enumerate(configs):
        out[i] = c.torque_limit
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
        torque_limit=config_torque_limits(configs),
        dt=dt,
        **kwargs,
    )
