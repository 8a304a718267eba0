"""One rollout, recorded and exported as a self-describing ``traj.npz``.

The file holds named arrays: ``t`` (T,) s; ``x``, ``xd`` (T, 14) maximal coordinates x1..x14
and velocities (from q for the MuJoCo engine); ``q``, ``qd`` (T, 6) generalized coordinates with
absolute angles; ``torque`` (T, 6) Tr1..Tr6 (N m) applied over the following step;
``ground_force`` (T, 4) Fg1..Fg4 (N); ``contact`` (T, 2); ``cpg_u``, ``cpg_v`` (T, 12) when the
CPG drives; and ``meta``: a JSON string with every parameter and option used, the engine, the
verdict of the success test and the package version. When a trained network pipeline drives
(``torque``, ``nn+pid``, ``nn+nn``), ``meta["pipeline"]`` is its description: the checkpoint
file(s) actually loaded with their epochs, and the PID settings for ``nn+pid``.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from biped_mj import __version__
from biped_mj.control.cpg import CPG, CPGParams
from biped_mj.control.pipelines import PIPELINES
from biped_mj.errors import BipedError
from biped_mj.experiments.simulate import ConstantController, SimResult, ZeroController, simulate
from biped_mj.files import atomic_write_bytes, plain, provenance
from biped_mj.physics.config import PhysicsMode, RunConfig, make_engine
from biped_mj.physics.geometry import q_to_x
from biped_mj.physics.params import BodyParams, Options

CONTROLLERS = ("cpg", "zero", "constant", *PIPELINES)


def _limit_meta(lim) -> Any:
    """A torque limit for a header: None (no limit), a number or six numbers."""
    if isinstance(lim, tuple):
        return list(lim)
    return None if math.isinf(lim) else lim


@dataclass
class RolloutSpec:
    """Everything that defines a rollout (defaults: the paper's model, Taga's CPG).

    For a network pipeline (``controller`` in :data:`PIPELINES`), ``checkpoint`` is the torque
    network (``torque``) or the position network (``nn+pid``, ``nn+nn``): a checkpoint file,
    a run directory or a shipped network's name (``position``); ``replacement`` the
    PID-replacement network (``nn+nn`` only); ``pid`` the PID settings (``nn+pid`` only;
    default :data:`biped_mj.experiments.pid_data.DEFAULT_PID`). The networks are loaded once
    per spec (:meth:`pipeline_factory`).
    """

    engine: str = "mujoco"
    controller: str = "cpg"
    config: RunConfig = field(default_factory=RunConfig)
    seconds: float = 3.0
    every: int = 10
    body: BodyParams = field(default_factory=BodyParams)
    options: Options = field(default_factory=Options)
    cpg: CPGParams = field(default_factory=CPGParams)
    torques: tuple[float, ...] = (0.0,) * 6
    physics: PhysicsMode = field(default_factory=PhysicsMode)
    checkpoint: str | Path | None = None
    replacement: str | Path | None = None
    pid: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise BipedError(f"controller must be one of {CONTROLLERS}, got {self.controller!r}")
        self._check_pipeline()
        if self.engine == "reference" and not self.physics.is_exact:
            raise BipedError("the reference engine integrates the exact mode (RK4 at 1e-4 s) "
                             "only")  # fmt: skip
        if not (math.isfinite(self.seconds) and 0 < self.seconds <= 600):
            raise BipedError(f"seconds must be in (0, 600], got {self.seconds!r}")
        if int(self.every) != self.every or self.every < 1:
            raise BipedError(f"every must be a positive integer, got {self.every!r}")
        if len(self.torques) != 6 or not all(math.isfinite(t) for t in self.torques):
            raise BipedError(f"torques must be 6 finite numbers, got {self.torques!r}")
        self._factory = None

    def _check_pipeline(self) -> None:
        c = self.controller
        if c not in PIPELINES:
            for name in ("checkpoint", "replacement", "pid"):
                if getattr(self, name) is not None:
                    raise BipedError(f"{name} only applies to a network pipeline "
                                     f"{PIPELINES}, not to controller {c!r}")  # fmt: skip
            return
        if self.checkpoint is None:
            raise BipedError(f"controller {c!r} needs a checkpoint (the "
                             f"{'torque' if c == 'torque' else 'position'} network)")
        if c == "nn+nn" and self.replacement is None:
            raise BipedError("controller 'nn+nn' needs a replacement (the PID-replacement "
                             "network)")  # fmt: skip
        if c != "nn+nn" and self.replacement is not None:
            raise BipedError(f"controller {c!r} takes no replacement network (nn+nn does), got "
                             f"{str(self.replacement)!r}")  # fmt: skip
        if c != "nn+pid" and self.pid is not None:
            raise BipedError(f"PID settings only apply to controller 'nn+pid', not {c!r}")
        from biped_mj.learning.shipped import resolve_shipped

        for name in ("checkpoint", "replacement"):
            path = getattr(self, name)
            if path is not None:
                try:  # a checkpoint file, a run directory or a shipped network's name
                    resolve_shipped(path, flag=name)
                except FileNotFoundError as e:
                    raise BipedError(str(e)) from None

    @property
    def dt(self) -> float:
        """The physics step (s) of :attr:`physics`."""
        return self.physics.dt

    @property
    def integrator(self) -> str:
        return self.physics.integrator

    def replace(self, **changes: Any) -> RolloutSpec:
        """:func:`dataclasses.replace`, keeping the loaded networks when neither the pipeline
        nor the body changes."""
        new = dataclasses.replace(self, **changes)
        if not set(changes) & {"controller", "checkpoint", "replacement", "pid", "body"}:
            new._factory = self._factory
        return new

    def pipeline_factory(self):
        """The network pipeline's ``configs -> controller`` factory (networks loaded on the
        first call, then kept); None for the CPG, zero and constant controllers."""
        if self.controller not in PIPELINES:
            return None
        if self._factory is None:
            from biped_mj.control.pipelines import make_factory

            self._factory = make_factory(self.controller, self.checkpoint, self.replacement,
                                         self.pid, self.body)  # fmt: skip
        return self._factory

    def meta(self) -> dict[str, Any]:
        return {
            "engine": self.engine,
            "controller": self.controller,
            **self.config.to_dict(),
            "torque_limit": _limit_meta(self.config.torque_limit),
            "seconds": self.seconds,
            "every": self.every,
            "dt": self.dt,
            "integrator": self.integrator if self.engine == "mujoco" else "RK4 (reference)",
            "physics": self.physics.to_dict(),
            "body": dataclasses.asdict(self.body),
            "options": dataclasses.asdict(self.options),
            "cpg": self.cpg.to_dict() if self.controller == "cpg" else None,
            "torques": list(self.torques) if self.controller == "constant" else None,
            "pipeline": (self.pipeline_factory().description
                         if self.controller in PIPELINES else None),  # fmt: skip
            "package": "biped-mj",
            "version": __version__,
            "provenance": provenance(),
        }


def make_controller(spec: RolloutSpec, n: int = 1):
    if spec.controller == "cpg":
        cpg = CPG(spec.cpg, n=n, u0=spec.config.u0, options=spec.options)
        cpg.physics_rate = True
        return cpg
    if spec.controller in PIPELINES:
        return spec.pipeline_factory()([spec.config] * n)
    if spec.controller == "zero":
        return ZeroController()
    return ConstantController(np.array(spec.torques))


def run(spec: RolloutSpec, progress=None) -> tuple[dict[str, np.ndarray], SimResult]:
    """Simulate the spec and return (trajectory arrays, result)."""
    kwargs = {"integrator": spec.integrator, "nthread": 1} if spec.engine == "mujoco" else {}
    engine = make_engine(spec.engine, [spec.config], spec.body, spec.options, spec.dt, **kwargs)
    controller = make_controller(spec)
    res = simulate(engine, controller, spec.seconds, record_every=spec.every, progress=progress,
                   stop_failed=False)  # fmt: skip
    arr = res.recording.arrays()
    traj: dict[str, np.ndarray] = {"t": arr["t"]}
    q, qd = arr["q"][:, 0], arr["qd"][:, 0]
    x, xd = q_to_x(q, qd, spec.body)
    traj.update(x=x, xd=xd, q=q, qd=qd, torque=arr["torque"][:, 0],
                ground_force=arr["ground_force"][:, 0], contact=arr["contact"][:, 0])  # fmt: skip
    if "cpg_u" in arr:
        traj["cpg_u"], traj["cpg_v"] = arr["cpg_u"][:, 0], arr["cpg_v"][:, 0]
    meta = spec.meta()
    meta["success"] = res.success.to_records()[0]
    traj["meta"] = np.array(json.dumps(plain(meta)))
    return traj, res


def save_npz(path: str | Path, traj: dict[str, np.ndarray]) -> None:
    """Write the trajectory atomically (no half-written file on failure)."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **traj)
    atomic_write_bytes(path, buf.getvalue())


def record_video(
    spec,
    out_path: str | Path,
    fps: float = 30,
    width: int = 640,
    height: int = 360,
    shadows: bool = False,
    reflections: bool = False,
    progress: Callable[[int], Any] | None = None,
    **render_kwargs: Any,
) -> dict[str, Any]:
    """Run the rollout ``spec`` (a :class:`biped_mj.experiments.rollout.RolloutSpec`) and render it.

    The spec's ``every`` is replaced by :func:`frame_every` (fps, spec.dt). ``progress`` is
    the rollout's per-physics-step callback. Returns :func:`render_traj`'s dict plus
    ``simulate_seconds``, ``every`` and ``success`` (the rollout's success record); the
    trajectory itself is under ``traj``.
    """
    from biped_mj.viz.video import check_out, check_size, frame_every, render_traj

    out = check_out(out_path)  # fail before simulating
    check_size(width, height)
    if not (math.isfinite(fps) and fps > 0):
        raise BipedError(f"fps must be a positive number, got {fps!r}")
    spec = spec.replace(every=frame_every(fps, spec.dt))  # keeps loaded networks
    t0 = time.perf_counter()
    traj, res = run(spec, progress=progress)
    sim_s = time.perf_counter() - t0
    info = render_traj(traj, out, fps=fps, width=width, height=height, shadows=shadows,
                       reflections=reflections, **render_kwargs)  # fmt: skip
    info.update(simulate_seconds=sim_s, every=spec.every, success=res.success.to_records()[0],
                traj=traj)  # fmt: skip
    return info
