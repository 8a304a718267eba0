"""The paper's configuration grids and a batched, resumable runner with the success test.

Grids (paper sec. 3.1, Table 2): ``train`` 40 u0 in [3, 10] x 31 ramps in [-7, 7] deg (1240);
``val`` 30 x 30 over [2, 11] x [-8, 8] and ``test`` 31 x 30 over [1, 12] x [-9, 9], each with
the (u0, ramp) combinations that coincide with an earlier grid's removed (none coincide for
these spacings: 900 and 930 remain, as in the paper). Values are ``numpy.linspace`` points,
endpoints included.

The runner, :func:`run_grid`, takes how to sweep (:class:`SweepSettings`) and the physics
(:class:`~biped_mj.physics.config.PhysicsMode`) whole. With the MuJoCo engine it is a
:func:`~biped_mj.experiments.sweep.sweep`: ``chunk`` simulations in lockstep (one
``mujoco.batch.Batch``, all cores), each slot taking the next configuration as soon as its
simulation falls or ends, so the batch stays full; diverging simulations are isolated.
Finished configurations are saved beside the output (``<out>.parts/done_*.json``) as they
come, so an interrupted sweep resumes where it stopped; the final file is written atomically.
With ``backend="ray"`` the configurations go out as tasks of the same sweep. The reference
engine runs lockstep chunks with early exit.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from biped_mj.errors import BipedError
from biped_mj.experiments.simulate import simulate
from biped_mj.experiments.success import SuccessCriteria
from biped_mj.files import atomic_path, atomic_write_text, differences, plain, read_json
from biped_mj.physics.config import CONFIG_COLUMNS, PhysicsMode, RunConfig, make_engine
from biped_mj.physics.params import DT, BodyParams, Options


@dataclass(frozen=True)
class GridSpec:
    """A rectangular u0 x ramp grid (inclusive linspace ranges)."""

    name: str
    u0_range: tuple[float, float]
    n_u0: int
    ramp_range: tuple[float, float]
    n_ramp: int
    exclude: tuple[str, ...] = ()  #: earlier grids whose coincident points are removed

    def values(self) -> tuple[np.ndarray, np.ndarray]:
        return (np.linspace(*self.u0_range, self.n_u0), np.linspace(*self.ramp_range, self.n_ramp))


PAPER_GRIDS = {
    "train": GridSpec("train", (3.0, 10.0), 40, (-7.0, 7.0), 31),
    "val": GridSpec("val", (2.0, 11.0), 30, (-8.0, 8.0), 30, exclude=("train",)),
    "test": GridSpec("test", (1.0, 12.0), 31, (-9.0, 9.0), 30, exclude=("train", "val")),
}


#: ``sub<K>_<grid>``: every K-th u0 and every K-th ramp of a paper grid (from the first point);
#: ``sub2_val`` is the 225-configuration quarter of the validation grid
SUBGRID = re.compile(r"^sub([1-9][0-9]*)_(train|val|test)$")


def is_grid_name(name: str) -> bool:
    """A paper grid (``train``, ``val``, ``test``) or a sub-grid of one (``sub2_val``)."""
    return name in PAPER_GRIDS or SUBGRID.match(name) is not None


def grid_points(name: str, tol: float = 1e-9) -> np.ndarray:
    """(N, 2) [u0, ramp_deg] of a paper grid, u0-major, coincidences with earlier grids removed.

    ``sub<K>_<grid>`` takes every K-th u0 and ramp value of the grid (a quarter for K = 2):
    the cheap stand-in for a full grid when evaluating many checkpoints.
    """
    stride = 1
    m = SUBGRID.match(name)
    if m:
        stride, name = int(m.group(1)), m.group(2)
    if name not in PAPER_GRIDS:
        raise BipedError(f"unknown grid {name!r} (known: {', '.join(PAPER_GRIDS)}, or "
                         "sub<K>_<grid> such as sub2_val)")  # fmt: skip
    spec = PAPER_GRIDS[name]
    u, r = spec.values()
    u, r = u[::stride], r[::stride]
    pts = np.stack(np.meshgrid(u, r, indexing="ij"), axis=-1).reshape(-1, 2)
    for other in spec.exclude:
        ou, orr = PAPER_GRIDS[other].values()
        hit_u = np.isclose(pts[:, :1], ou[None], rtol=0.0, atol=tol).any(axis=1)
        hit_r = np.isclose(pts[:, 1:], orr[None], rtol=0.0, atol=tol).any(axis=1)
        # a coincidence needs an earlier grid point with both the same u0 and the same ramp
        pts = pts[~(hit_u & hit_r)]
    return pts


def grid_configs(name: str, **fixed: Any) -> list[RunConfig]:
    """RunConfigs of a paper grid; ``fixed`` sets the other fields (roughness, mass_scale...)."""
    return [RunConfig(u0=float(u), ramp_deg=float(r), **fixed) for u, r in grid_points(name)]


# ----------------------------------------------------------------------------- runner

RESULT_COLUMNS = CONFIG_COLUMNS + ("success", "reason", "mean_speed", "min_height", "max_jump",
                                   "t_fail")  # fmt: skip


@dataclass
class GridResult:
    configs: list[RunConfig]
    rows: list[dict[str, Any]]
    wall_seconds: float
    sim_steps: int

    @property
    def success(self) -> np.ndarray:
        return np.array([bool(r["success"]) for r in self.rows])

    @property
    def rate(self) -> float:
        return float(self.success.mean()) if self.rows else math.nan


ControllerFactory = Callable[[list[RunConfig]], Any]


def cpg_factory(params=None, options: Options | None = None) -> ControllerFactory:
    """Controllers for a chunk: the CPG with each configuration's u0."""
    from biped_mj.control.cpg import CPG, CPGParams

    def make(configs: list[RunConfig]):
        cpg = CPG(params or CPGParams(), n=len(configs), u0=np.array([c.u0 for c in configs]),
                  options=options)  # fmt: skip
        cpg.physics_rate = True
        return cpg

    make.description = {"controller": "cpg", **(params or CPGParams()).to_dict(),
                        "options": dataclasses.asdict(options or Options())}  # fmt: skip
    return make


@dataclass(frozen=True)
class SweepSettings:
    """How a set of configurations is swept (what is simulated is the configurations, the
    model, the controller and the :class:`~biped_mj.physics.config.PhysicsMode`, passed beside).

    Attributes:
        engine: ``"mujoco"`` or ``"reference"`` (the exact mode only, locally).
        seconds: simulated time per configuration (s; the paper: 10).
        chunk: simulations stepped in lockstep (the batch's slots).
        nthread: MuJoCo threads (0 = all cores); the results are the same on any number.
        resume: keep finished configurations beside the output (``<out>.parts``) and reuse
            them, and the finished results of the same job.
        backend: ``"local"`` (this process) or ``"ray"`` (tasks of ``task_size``
            configurations sent to the Ray cluster at ``ray_address``; None starts a local
            Ray).
        task_size: configurations per task (default: all in one task locally, ``4 * chunk``
            with Ray). Each task is one :func:`~biped_mj.experiments.sweep.sweep`; the same
            task size gives the same results on either backend.
    """

    engine: str = "mujoco"
    seconds: float = 10.0
    chunk: int = 640
    nthread: int = 0
    resume: bool = True
    backend: str = "local"
    ray_address: str | None = None
    task_size: int | None = None

    def __post_init__(self) -> None:
        if self.engine not in ("mujoco", "reference"):
            raise BipedError(f"engine must be mujoco or reference, got {self.engine!r}")
        if not (math.isfinite(self.seconds) and self.seconds > 0):
            raise BipedError(f"seconds must be > 0, got {self.seconds!r}")
        if int(self.chunk) != self.chunk or self.chunk < 1:
            raise BipedError(f"chunk must be an integer >= 1, got {self.chunk!r}")
        if int(self.nthread) != self.nthread or self.nthread < 0:
            raise BipedError(f"threads must be an integer >= 0, got {self.nthread!r}")
        if self.backend not in ("local", "ray"):
            raise BipedError(f"backend must be local or ray, got {self.backend!r}")
        if self.task_size is not None and (int(self.task_size) != self.task_size
                                           or self.task_size < 1):  # fmt: skip
            raise BipedError(f"task size must be an integer >= 1, got {self.task_size!r}")
        if self.engine == "reference" and self.backend != "local":
            raise BipedError("the reference engine runs locally only")

    def parts_dir(self, out: str | Path) -> Path | None:
        """Where a sweep writing ``out`` keeps its finished configurations (None: no resume)."""
        out = Path(out)
        return out.with_name(out.name + ".parts") if self.resume else None


def run_grid(
    configs: Sequence[RunConfig],
    controller_factory: ControllerFactory,
    sweep: SweepSettings,
    physics: PhysicsMode,
    *,
    body: BodyParams | None = None,
    options: Options | None = None,
    criteria: SuccessCriteria | None = None,
    parts_dir: str | Path | None = None,
    progress: bool = True,
    desc: str = "grid",
) -> GridResult:
    """Simulate every configuration and judge it; see the module docstring.

    Args:
        sweep: how (engine, seconds, slots, threads, backend, task size).
        physics: the integrator and physics step (the reference engine: the exact mode).
        body, options, criteria: the model and the success test (default: the paper's).
        parts_dir: where finished configurations are kept for resuming (None: no resume;
            ``sweep.parts_dir(out)`` gives the usual place).
        progress, desc: a progress bar on stderr, and its label.
    """
    configs = list(configs)
    if not configs:
        raise BipedError("no configurations to run")
    if sweep.engine != "mujoco":
        if not physics.is_exact:
            raise BipedError("the reference engine integrates the exact mode only")
        return _run_grid_chunks(configs, controller_factory, sweep, body, options, criteria,
                                parts_dir, progress, desc)  # fmt: skip
    from tqdm import tqdm

    from biped_mj.experiments.backends import run_chunks_local, run_chunks_ray

    seconds, chunk, nthread, backend = sweep.seconds, sweep.chunk, sweep.nthread, sweep.backend
    parts = Path(parts_dir) if parts_dir else None
    finished: dict[int, dict[str, Any]] = {}
    manifest: dict[str, Any] | None = None
    if parts:  # refuse another job's or unreadable parts before writing anything
        manifest = _check_parts_manifest(parts, configs, seconds, sweep.engine, chunk,
                                         controller_factory,
                                         {"body": body or BodyParams(),
                                          "options": options or Options(),
                                          "criteria": criteria or SuccessCriteria(),
                                          "dt": physics.dt, "integrator": physics.integrator,
                                          "layout": "queue"})  # fmt: skip
        for part in sorted(parts.glob("done_*.json")):
            finished.update(_read_done(part, len(configs)))
    todo = [i for i in range(len(configs)) if i not in finished]
    size = sweep.task_size or (4 * chunk if backend == "ray" else max(1, len(todo)))
    tasks = [(k, todo[i : i + size]) for k, i in enumerate(range(0, len(todo), size))]
    t0 = time.time()
    bar = tqdm(total=len(configs), initial=len(configs) - len(todo), desc=desc, unit="config",
               disable=not progress, smoothing=0.05)  # fmt: skip
    steps = [0]
    seq = [len(list(parts.glob("done_*.json"))) if parts and parts.exists() else 0]

    def save(indices: list[int], records: list[dict[str, Any]]) -> None:
        rows = {i: _row(configs[i], r) for i, r in zip(indices, records, strict=True)}
        finished.update(rows)
        if parts is not None:  # the folder and its manifest appear with the first result
            if not (parts / "manifest.json").exists():
                parts.mkdir(parents=True, exist_ok=True)
                atomic_write_text(parts / "manifest.json", json.dumps(manifest, indent=1))
            atomic_write_text(parts / f"done_{seq[0]:05d}.json",
                              json.dumps({"indices": list(rows), "rows": list(rows.values())}))
            seq[0] += 1
        bar.update(len(rows))

    payload = {"seconds": seconds, "slots": chunk, "body": body, "options": options,
               "criteria": criteria, "physics": physics, "nthread": nthread}  # fmt: skip
    if backend == "local":
        def run_task(idx: list[int]) -> tuple[list[dict[str, Any]], int]:
            recs, n_steps = _sweep_configs([configs[i] for i in idx], controller_factory,
                                           payload, lambda loc, r: save([idx[j] for j in loc],
                                                                        r))  # fmt: skip
            return recs, n_steps

        def on_done(_: int, result) -> None:
            steps[0] += result[1]

        run_chunks_local([(k, idx) for k, idx in tasks], run_task, on_done)
    else:
        jobs = [(k, {"configs": [configs[i] for i in idx], "factory": controller_factory,
                     **payload}) for k, idx in tasks]  # fmt: skip
        by_task = dict(tasks)

        def on_done(k: int, result) -> None:
            recs, n_steps = result
            steps[0] += n_steps
            save(by_task[k], recs)

        run_chunks_ray(jobs, sweep_task, on_done, address=sweep.ray_address,
                       num_cpus_per_task=float(nthread or 1))  # fmt: skip
    bar.close()
    rows = [finished[i] for i in range(len(configs))]
    return GridResult(configs, rows, time.time() - t0, steps[0])


def _row(cfg: RunConfig, rec: dict[str, Any]) -> dict[str, Any]:
    row = {**cfg.to_dict(), **{k: rec[k] for k in RESULT_COLUMNS if k in rec}}
    row["success"] = int(bool(rec["success"]))
    return plain(row, nonfinite="keep")


def _sweep_configs(cfgs, factory, payload, done=None):
    from biped_mj.experiments.sweep import sweep

    return sweep(cfgs, factory, payload["seconds"], slots=payload["slots"], body=payload["body"],
                 options=payload["options"], criteria=payload["criteria"],
                 physics=payload["physics"], nthread=payload["nthread"],
                 done=done, flush_every=payload["slots"])  # fmt: skip


def sweep_task(job: dict[str, Any]) -> tuple[list[dict[str, Any]], int]:
    """One Ray task: a :func:`~biped_mj.experiments.sweep.sweep` of ``job["configs"]``."""
    return _sweep_configs(job["configs"], job["factory"], job)


def _read_done(part: Path, n: int) -> dict[int, dict[str, Any]]:
    """The rows of finished configurations saved by a sweep, by configuration index."""
    hint = f"delete it (or the folder {part.parent}) or pass --no-resume"
    try:
        doc = read_json(part, "partial result")
    except BipedError as e:
        raise BipedError(f"{e}; {hint}") from None
    idx = doc.get("indices") if isinstance(doc, dict) else None
    rows = doc.get("rows") if isinstance(doc, dict) else None
    if (not isinstance(rows, list) or not isinstance(idx, list) or len(idx) != len(rows)
            or not all(isinstance(r, dict) for r in rows)
            or not all(isinstance(i, int) and 0 <= i < n for i in idx)):  # fmt: skip
        raise BipedError(f"partial result {part} holds no valid result rows; {hint}")
    return dict(zip(idx, rows, strict=True))


def _run_grid_chunks(configs, controller_factory, sweep: SweepSettings, body, options, criteria,
                     parts_dir, progress, desc) -> GridResult:  # fmt: skip
    """The reference engine's runner: lockstep chunks, early exit (the reference has no
    restart of a simulation), each finished chunk saved in ``parts_dir``."""
    from tqdm import tqdm

    engine, seconds, chunk = sweep.engine, sweep.seconds, sweep.chunk
    integrator, dt = "RK4", DT  # the exact mode, the reference engine's only one
    nsteps = int(round(seconds / dt))
    chunks = [configs[i : i + chunk] for i in range(0, len(configs), chunk)]
    parts = Path(parts_dir) if parts_dir else None
    finished: dict[int, list[dict[str, Any]]] = {}
    if parts:  # refuse another job's or unreadable parts before writing anything
        manifest = _check_parts_manifest(parts, configs, seconds, engine, chunk,
                                         controller_factory,
                                         {"body": body or BodyParams(),
                                          "options": options or Options(),
                                          "criteria": criteria or SuccessCriteria(), "dt": dt,
                                          "integrator": integrator})  # fmt: skip
        for ci, cfgs in enumerate(chunks):
            part = parts / f"chunk_{ci:04d}.json"
            if part.exists():
                finished[ci] = _read_part(part, len(cfgs))
    rows: list[dict[str, Any]] = []
    t0 = time.time()
    sim_steps = 0
    bar = tqdm(total=len(configs) * nsteps, desc=desc, unit="sim-step", unit_scale=True,
               disable=not progress, smoothing=0.05)  # fmt: skip
    for ci, cfgs in enumerate(chunks):
        part = parts / f"chunk_{ci:04d}.json" if parts else None
        if ci in finished:
            rows.extend(finished[ci])
            bar.update(len(cfgs) * nsteps)
            continue
        eng = make_engine(engine, cfgs, body, options, dt)
        ctrl = controller_factory(cfgs)
        done = [0]

        def on_progress(k: int, done=done) -> None:
            done[0] += k
            bar.update(k)

        res = simulate(eng, ctrl, seconds, criteria=criteria, progress=on_progress,
                       count_sim_steps=True)  # fmt: skip
        sim_steps += done[0]
        bar.update(len(cfgs) * nsteps - done[0])  # the steps that early exit saved
        chunk_rows = []
        for cfg, rec in zip(cfgs, res.success.to_records(), strict=True):
            row = {**cfg.to_dict(), **{k: rec[k] for k in RESULT_COLUMNS if k in rec}}
            row["success"] = int(bool(rec["success"]))
            chunk_rows.append(plain(row, nonfinite="keep"))
        rows.extend(chunk_rows)
        if part:  # the folder and its manifest appear with the first finished chunk
            if not (parts / "manifest.json").exists():
                parts.mkdir(parents=True, exist_ok=True)
                atomic_write_text(parts / "manifest.json", json.dumps(manifest, indent=1))
            atomic_write_text(part, json.dumps({"rows": chunk_rows}))
    bar.close()
    return GridResult(configs, rows, time.time() - t0, sim_steps)


def _read_part(part: Path, n: int) -> list[dict[str, Any]]:
    """The rows of a finished chunk; a file that is not one (n rows) is a BipedError naming it."""
    hint = f"delete it (or the folder {part.parent}) or pass --no-resume"
    try:
        doc = read_json(part, "partial result")
    except BipedError as e:
        raise BipedError(f"{e}; {hint}") from None
    rows = doc.get("rows") if isinstance(doc, dict) else None
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise BipedError(f"partial result {part} holds no result rows; {hint}")
    if len(rows) != n:
        raise BipedError(f"partial result {part} has {len(rows)} rows for a chunk of {n}; {hint}")
    return rows


def _check_parts_manifest(parts: Path, configs, seconds, engine, chunk, factory,
                          model) -> dict[str, Any]:  # fmt: skip
    """Refuse to resume from parts made by a different job (configs, model, controller...);
    returns the job's manifest (for ``parts/manifest.json``)."""
    import hashlib

    cfg_text = json.dumps([c.to_dict() for c in configs], default=str)
    desc = {
        "n": len(configs),
        "configs_sha256": hashlib.sha256(cfg_text.encode()).hexdigest(),
        "seconds": seconds,
        "engine": engine,
        "chunk": chunk,
        "controller": getattr(factory, "description", repr(factory)),
        **{k: (dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v)
           for k, v in model.items()},
    }  # fmt: skip
    desc = json.loads(json.dumps(desc, default=str))
    manifest = parts / "manifest.json"
    if manifest.exists():
        old = read_json(manifest, "resume manifest")
        if old != desc:
            raise BipedError(
                f"{parts} holds partial results of another job ({differences(old, desc)}); "
                "rerun with the settings it was made with, pass --no-resume to start afresh, "
                "or use another --out"
            )
    return desc


# ----------------------------------------------------------------------------- files


def write_results(path: str | Path, result: GridResult, meta: dict[str, Any],
                  extra_columns: Sequence[str] = ()) -> None:  # fmt: skip
    """CSV (one row per configuration, ``# key: value`` header lines) or HDF5, atomically;
    ``extra_columns``: numeric columns after the standard ones (e.g. a gait's counts)."""
    path = Path(path)
    columns = list(RESULT_COLUMNS) + [c for c in extra_columns if c not in RESULT_COLUMNS]
    if path.suffix == ".csv":
        with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
            for k, v in meta.items():
                f.write(f"# {k}: {json.dumps(v, default=str)}\n")
            w = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
            w.writeheader()
            for r in result.rows:
                w.writerow({k: _fmt(r.get(k)) for k in columns})
    elif path.suffix in (".h5", ".hdf5"):
        import h5py

        with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
            for k, v in meta.items():
                f.attrs[k] = json.dumps(v, default=str)
            for col in columns:
                vals = [r.get(col) for r in result.rows]
                if col == "reason":
                    f[col] = np.array([str(v) for v in vals], dtype=h5py.string_dtype())
                else:
                    f[col] = np.array([np.nan if v is None else v for v in vals], dtype=float)
    else:
        raise BipedError(f"results file must end in .csv or .h5, got {path.name!r}")


def _fmt(v: Any) -> Any:
    if isinstance(v, tuple | list):  # six joint torque limits: "l1;l2;...;l6"
        return ";".join(str(_fmt(float(x))) for x in v)
    if isinstance(v, float):  # repr round-trips: grid u0 values are read back exactly
        return "" if math.isnan(v) else (repr(v) if math.isfinite(v) else str(v))
    return v


def read_header(path: str | Path) -> dict[str, Any]:
    """The ``# key: json`` header lines of a results CSV (unparsable values as text)."""
    out: dict[str, Any] = {}
    with open(path) as f:
        for line in f:
            if not line.startswith("# "):
                break
            k, _, v = line[2:].rstrip("\n").partition(": ")
            try:
                out[k] = json.loads(v)
            except json.JSONDecodeError:
                out[k] = v
    return out


def read_results(path: str | Path) -> list[dict[str, Any]]:
    """Rows of a results CSV written by :func:`write_results` (numbers parsed)."""
    rows = []
    with open(path, newline="") as f:
        lines = [ln for ln in f if not ln.startswith("#")]
    for r in csv.DictReader(lines):
        row: dict[str, Any] = {}
        for k, v in r.items():
            if k == "reason":
                row[k] = v
            elif k == "torque_limit" and v and ";" in v:
                row[k] = tuple(float(t) for t in v.split(";"))
            elif k in ("success", "terrain_seed"):
                row[k] = int(float(v))
            else:
                row[k] = float(v) if v not in ("", None) else math.nan
        rows.append(row)
    return rows


def describe(params: Any) -> dict[str, Any]:
    """Plain dict of a dataclass (for file headers)."""
    return dataclasses.asdict(params) if dataclasses.is_dataclass(params) else dict(params)
