"""Learning from the states the network visits: shadow-CPG rollouts and aggregation rounds.

Behaviour cloning (``torque.h5``) only shows the torque network the states the CPG visits; in
closed loop the network drifts off them and falls. The CPG is a feedback controller, so it can
label any state. This module runs the torque network in closed loop on a set of configurations
while a CPG with the data set's parameters and model options runs beside it in **shadow
mode**: at every physics step (1e-4 s) it is fed the feedback it would get if it drove the
robot (the engine's midpoint feedback, exactly what :meth:`MujocoEngine.step_cpg` passes) and
its torques Tr1..Tr6 (N m) are recorded as the targets, but not applied. Two variants:

* **beta-mixing** (classic DAgger): the applied torque is ``beta * CPG + (1 - beta) * network``
  (beta = 0: the network alone; beta = 1: the CPG drives, the network is not run);
* **noise injection** (DART): ``noise`` (N m) > 0 adds seeded Gaussian noise, one draw per
  joint and 0.01 s control period, held over the period, to the applied torque; the clean
  CPG torques are recorded. With beta = 1 that is DART: the CPG drives, perturbed.

What is recorded is the data set's 36 physics-rate channels (Feed1..12 from the step-start
observation, theta1..4 (rad), x1'..x14' (m/s, rad/s), Tr1..6 of the shadow CPG (N m)), with
the recorder of :mod:`biped_mj.experiments.datasets`, decimated to 100 Hz with the data set's
filter (:mod:`biped_mj.learning.decimate`). The network's inputs are then u0 and the bias
appended, as in :func:`biped_mj.experiments.datasets.torque_split`.

**Falls.** A run that falls still holds the states that matter most (those the network drifted
into), so it is kept up to ``margin`` (s, default 0.2) before its failure time ``t_fail``:
the physics-rate record up to the fall (whole 0.01 s periods) is decimated on its own (the
filter's edge transient, about 0.2 s, then falls in the dropped margin, and so do the states
from which no controller recovers), and the kept samples ``k * 0.01 <= t_fail - margin`` are
padded with zeros to the data set's length ``T`` with a per-sample mask (1 valid, 0 padding)
that the loss honours (:func:`biped_mj.learning.training.sequence_loss`: eq. 15 summed over
the valid samples). A fall before ``min_seconds`` (default 0.3 s; the filter needs more than
0.24 s) leaves no pattern. ``slow`` runs did not fall and are kept whole.

**Rounds** (:func:`run_rounds`, ``biped-mj train --scenario torque --aggregate N``): round 0
is the plain data set and training (or a given checkpoint); round r rolls out round r-1's
network with the shadow CPG, writes the patterns to ``round_<r>/data.h5`` (self-describing:
which checkpoint and its SHA-256, beta, noise, seed, margin, the configurations and their
verdicts), and retrains on the original training patterns plus the rollouts of rounds 1..r
(DAgger's aggregation), warm-started from round r-1's network by default. Every round's
network is ``round_<r>/selected.pt`` (selected by walking success when selection sets are
given, else the last checkpoint); ``aggregate.json`` records the settings and the rounds done.
All data are scaled with round 0's network's scaling, so every round's network reads the
robot the same way. An interrupted run resumes round by round (and inside a round's training,
from its checkpoints); settings other than the number of rounds must not change.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from biped_mj.errors import BipedError
from biped_mj.files import sha256_file
from biped_mj.learning.names import TORQUE_INPUT_UNITS, TORQUE_INPUTS, TORQUES
from biped_mj.physics.params import CONTROL_DT, DT

FORMAT = "biped-mj-aggregation"
FORMAT_VERSION = 1
MANIFEST = "aggregate.json"


@dataclass(frozen=True)
class CollectSpec:
    """How the shadow-CPG rollouts of one round are collected.

    Attributes:
        beta: weight of the CPG's torque in the applied torque, [0, 1] (0: the network drives).
        noise: standard deviation (N m) of the Gaussian noise added to the applied torques,
            one draw per joint and 0.01 s control period; >= 0.
        seed: seed of the noise (with the round and the configuration's index: the noise of a
            configuration does not depend on the chunking).
        seconds: simulated time per configuration (s); at most the data set's pattern length.
        margin: how long before a fall a fallen run's samples end (s), >= 0.
        min_seconds: shortest kept pattern (s); > 0.24 (the decimation filter's edge).
        chunk: configurations simulated in lockstep (memory: 14.4 MB per configuration for
            10 s).
    """

    beta: float = 0.0
    noise: float = 0.0
    seed: int = 0
    seconds: float = 10.0
    margin: float = 0.2
    min_seconds: float = 0.3
    chunk: int = 32

    def __post_init__(self) -> None:
        def num(name: str, lo: float, hi: float = math.inf, lo_open: bool = False) -> None:
            v = getattr(self, name)
            ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            if not ok or v < lo or v > hi or (lo_open and v == lo):
                rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"
                raise BipedError(f"{name} must be a number in {rng}, got {v!r}")

        num("beta", 0.0, 1.0)
        num("noise", 0.0)
        num("seconds", 0.0, lo_open=True)
        num("margin", 0.0)
        num("min_seconds", 0.25)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer):
            raise BipedError(f"seed must be an integer, got {self.seed!r}")
        if isinstance(self.chunk, bool) or not isinstance(self.chunk, int) or self.chunk < 1:
            raise BipedError(f"chunk must be an integer >= 1, got {self.chunk!r}")
        if abs(self.seconds / CONTROL_DT - round(self.seconds / CONTROL_DT)) > 1e-6:
            raise BipedError(f"seconds must be a multiple of {CONTROL_DT:g} s, got "
                             f"{self.seconds!r}")  # fmt: skip
        if self.seconds < self.min_seconds:
            raise BipedError(f"seconds ({self.seconds:g}) must be >= min_seconds "
                             f"({self.min_seconds:g})")  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class ShadowCPG:
    """A physics-rate controller (``physics_rate = True``) for
    :func:`~biped_mj.experiments.simulate.simulate` on a MuJoCo engine: the shadow CPG plus the
    torque network and the noise, mixed as :class:`CollectSpec` says.

    ``engine.step_cpg`` calls :meth:`step` with the step's midpoint feedback; the shadow CPG
    always advances on it (so its state is what it would be if it drove), the network is
    stepped every ``CONTROL_DT`` on the step-start observation (``engine.observe()``, the
    observation :func:`simulate` built for this step, as a discrete controller gets it) and its
    torque held, exactly as :class:`~biped_mj.control.pipelines.TorqueNN` is driven on its own.
    ``last_target`` (k, 6) holds the CPG's torques of the last step (the targets).

    Args:
        engine: the MuJoCo engine (its ``dt`` sets the control period in steps).
        cpg: the shadow :class:`~biped_mj.control.cpg.CPG` (one row per simulation).
        network: a :class:`~biped_mj.control.pipelines.TorqueNN`, or None when ``beta == 1``.
        beta, noise: see :class:`CollectSpec`.
        rngs: one numpy Generator per simulation (used when ``noise > 0``).
    """

    physics_rate = True

    def __init__(self, engine: Any, cpg: Any, network: Any, beta: float, noise: float,
                 rngs: Sequence[np.random.Generator] = ()) -> None:  # fmt: skip
        if network is None and beta < 1.0:
            raise BipedError("a shadow rollout with beta < 1 needs the torque network")
        self.engine, self.cpg, self.network = engine, cpg, network
        self.beta, self.noise = float(beta), float(noise)
        self.rngs = list(rngs)
        if self.noise > 0 and len(self.rngs) != cpg.n:
            raise BipedError(f"{len(self.rngs)} noise generators for {cpg.n} simulations")
        self.rows = np.arange(cpg.n)  # the simulations' original indices (for the noise)
        self.every = max(1, int(round(CONTROL_DT / engine.dt)))
        self.k = 0
        self.held_net = np.zeros((cpg.n, 6))
        self.held_noise = np.zeros((cpg.n, 6))
        self.last_target = np.zeros((cpg.n, 6))

    # simulate() records the CPG's neuron states of a physics-rate controller
    @property
    def u(self) -> np.ndarray:
        return self.cpg.u

    @property
    def v(self) -> np.ndarray:
        return self.cpg.v

    def step(self, theta: np.ndarray, omega_shank: np.ndarray, fg_vertical: np.ndarray,
             dt: float) -> np.ndarray:  # fmt: skip
        target = self.cpg.step(theta, omega_shank, fg_vertical, dt)
        if self.k % self.every == 0:
            if self.beta < 1.0:
                self.held_net = np.asarray(self.network(self.engine.observe()), dtype=float)
            if self.noise > 0:
                draws = np.zeros((len(self.rows), 6))
                for j, r in enumerate(self.rows):  # one stream per simulation: chunk-free
                    draws[j] = self.rngs[r].standard_normal(6)
                self.held_noise = self.noise * draws
        self.k += 1
        self.last_target = target
        # the pure cases return the driver's own array, bit for bit (tests compare runs)
        if self.beta == 1.0:
            applied = target
        elif self.beta == 0.0:
            applied = self.held_net
        else:
            applied = self.beta * target + (1.0 - self.beta) * self.held_net
        if self.noise > 0:
            applied = applied + self.held_noise
        return applied

    def select(self, keep: np.ndarray) -> None:
        keep = np.asarray(keep)
        ids = np.flatnonzero(keep) if keep.dtype == bool else keep.astype(np.intp)
        self.cpg.select(ids)
        if self.network is not None:
            self.network.select(ids)
        self.rows = self.rows[ids]
        self.held_net, self.held_noise = self.held_net[ids], self.held_noise[ids]
        self.last_target = self.last_target[ids]


def kept_samples(success: bool, reason: str, t_fail: float, spec: CollectSpec) -> int:
    """How many 100 Hz samples (t = 0, 0.01, ...) of a rollout are kept (0: none)."""
    full = int(round(spec.seconds / CONTROL_DT))
    if success or reason == "slow":
        return full
    if not math.isfinite(t_fail) or t_fail < spec.min_seconds:
        return 0
    k = int(math.floor((t_fail - spec.margin) / CONTROL_DT + 1e-9)) + 1
    k = min(k, full, int(math.floor(t_fail / CONTROL_DT + 1e-9)))
    return k if k * CONTROL_DT >= spec.min_seconds - 1e-9 else 0


def record_shadow_patterns(
    network: Any,
    configs: Sequence[Any],
    spec: CollectSpec,
    cpg_params: Any,
    body: Any,
    options: Any,
    samples: int,
    round_index: int = 0,
    first_index: int = 0,
    progress: Callable[[int], None] | None = None,
    nthread: int = 0,
) -> dict[str, Any]:
    """Roll out ``network`` (a LoadedNet / checkpoint, None when ``spec.beta == 1``) on
    ``configs`` with a shadow CPG; return the kept patterns, padded to ``samples``.

    Returns a dict: ``inputs`` (P, samples, 32) and ``targets`` (P, samples, 6) float32 in
    PHYSICAL units (the channels of ``torque.h5``), ``mask`` (P, samples) uint8, ``kept``
    (index into ``configs`` of each pattern) and ``table`` (one row per configuration: its
    fields, the verdict of the success test, ``t_fail`` (s), ``n_valid`` samples kept).
    ``first_index`` is the first configuration's index in the whole set (noise streams).
    """
    from biped_mj.control.cpg import CPG
    from biped_mj.control.pipelines import TorqueNN
    from biped_mj.experiments.datasets import Recorder
    from biped_mj.experiments.simulate import simulate
    from biped_mj.learning.decimate import decimate, design
    from biped_mj.physics.config import make_engine

    if samples < int(round(spec.seconds / CONTROL_DT)):
        raise BipedError(f"rollouts of {spec.seconds:g} s do not fit patterns of {samples} "
                         "samples")  # fmt: skip
    n = len(configs)
    nsteps = int(round(spec.seconds / DT))
    u0 = np.array([float(c.u0) for c in configs])
    cpg = CPG(cpg_params, n=n, u0=u0, options=options)
    eng = make_engine("mujoco", list(configs), body, options, nthread=nthread)
    net = None if spec.beta == 1.0 else TorqueNN(network, configs)
    rngs = [np.random.default_rng([int(spec.seed) % 2**32, round_index, first_index + i])
            for i in range(n)] if spec.noise > 0 else []  # fmt: skip
    shadow = ShadowCPG(eng, cpg, net, spec.beta, spec.noise, rngs)
    rec = Recorder(n, nsteps, cpg.feedback)

    def observer(step: int, obs: Any, applied: np.ndarray, engine: Any) -> None:
        # the targets are the shadow CPG's torques, not what was applied
        rec(step, obs, shadow.last_target, engine)

    res = simulate(eng, shadow, spec.seconds, progress=progress, count_sim_steps=True,
                   observer=observer)  # fmt: skip
    verdicts = res.success.to_records()
    filt = design()
    factor = filt.spec.factor
    xs, ys, ms, kept, table = [], [], [], [], []
    for i, (c, v) in enumerate(zip(configs, verdicts, strict=True)):
        whole = bool(v["success"]) or v["reason"] == "slow"
        k = kept_samples(bool(v["success"]), str(v["reason"]), float(v["t_fail"]), spec)
        if k:
            # the record up to the fall only (whole control periods), decimated on its own
            steps = nsteps if whole else min(
                nsteps, int(math.floor(v["t_fail"] / DT + 1e-6)) // factor * factor)
            dec = decimate(rec.buf[i : i + 1, :steps], filt, axis=1)[0, :k]
            if not np.all(np.isfinite(dec)):
                k = 0
        if k:
            x = np.zeros((samples, 32), np.float32)
            y = np.zeros((samples, 6), np.float32)
            m = np.zeros(samples, np.uint8)
            x[:k, :30] = dec[:, :30]
            x[:k, 30] = c.u0
            x[:k, 31] = 1.0
            y[:k] = dec[:, 30:36]
            m[:k] = 1
            xs.append(x)
            ys.append(y)
            ms.append(m)
            kept.append(i)
        table.append({**c.to_dict(), **{key: v[key] for key in ("success", "reason",
                      "mean_speed", "min_height", "max_jump", "t_fail")},
                      "n_valid": int(k)})  # fmt: skip
    shape = (0, samples)
    return {
        "inputs": np.stack(xs) if xs else np.zeros(shape + (32,), np.float32),
        "targets": np.stack(ys) if ys else np.zeros(shape + (6,), np.float32),
        "mask": np.stack(ms) if ms else np.zeros(shape, np.uint8),
        "kept": np.array(kept, dtype=np.intp),
        "table": table,
    }


def collect(network: Any, configs: Sequence[Any], spec: CollectSpec, cpg_params: Any, body: Any,
            options: Any, samples: int, round_index: int = 0, progress: bool = True,
            desc: str = "shadow rollouts", nthread: int = 0) -> dict[str, Any]:  # fmt: skip
    """:func:`record_shadow_patterns` over ``configs`` in chunks of ``spec.chunk`` (bounded
    memory), with a progress bar in simulation-steps."""
    from tqdm import tqdm

    nsteps = int(round(spec.seconds / DT))
    parts = []
    with tqdm(total=len(configs) * nsteps, desc=desc, unit="sim-step", unit_scale=True,
              disable=not progress) as bar:  # fmt: skip
        for start in range(0, len(configs), spec.chunk):
            cfgs = list(configs[start : start + spec.chunk])
            done = [0]

            def prog(k: int, done: list[int] = done) -> None:
                done[0] += k
                bar.update(k)

            part = record_shadow_patterns(network, cfgs, spec, cpg_params, body, options,
                                          samples, round_index, start, prog, nthread)  # fmt: skip
            bar.update(len(cfgs) * nsteps - done[0])  # the steps early exits skipped
            part["kept"] = part["kept"] + start
            parts.append(part)
    return {
        "inputs": np.concatenate([p["inputs"] for p in parts]),
        "targets": np.concatenate([p["targets"] for p in parts]),
        "mask": np.concatenate([p["mask"] for p in parts]),
        "kept": np.concatenate([p["kept"] for p in parts]),
        "table": [r for p in parts for r in p["table"]],
    }


# ----------------------------------------------------------------------------- round files


def write_round_data(path: Path, data: dict[str, Any], attrs: dict[str, Any]) -> Path:
    """One round's rollouts as HDF5 (atomically)::

        /                 attrs: format="biped-mj-aggregation", format_version, and one JSON
                          attribute per key of ``attrs`` (round, checkpoint, checkpoint_sha256,
                          collect = CollectSpec, cpg_params, options, body, provenance, ...)
        /inputs           (P, T, 32) float32, PHYSICAL (Feed1..12, theta1..4, x1'..x14', u0, 1)
        /targets          (P, T, 6) float32, the shadow CPG's Tr1..Tr6 (N m)
        /mask             (P, T) uint8, 1 = valid sample, 0 = padding after a fall
        /patterns/<col>   (P,) u0, ramp_deg, success, t_fail, n_valid, config (index)
        /configs          attr "json": every configuration with its verdict and n_valid
    """
    import h5py

    from biped_mj.files import atomic_path, plain

    kept = data["kept"]
    table = data["table"]
    cols = {"config": kept.astype(np.int64),
            "u0": np.array([table[i]["u0"] for i in kept], float),
            "ramp_deg": np.array([table[i]["ramp_deg"] for i in kept], float),
            "success": np.array([bool(table[i]["success"]) for i in kept], np.uint8),
            "t_fail": np.array([table[i]["t_fail"] for i in kept], float),
            "n_valid": np.array([table[i]["n_valid"] for i in kept], np.int64)}  # fmt: skip
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        f.attrs["format"] = FORMAT
        f.attrs["format_version"] = FORMAT_VERSION
        for k, v in attrs.items():
            f.attrs[k] = json.dumps(plain(v, nonfinite="keep", default=str), allow_nan=True)
        f.attrs["attr_keys"] = json.dumps(list(attrs))
        f.attrs["channels_inputs"] = json.dumps(list(TORQUE_INPUTS))
        f.attrs["channels_input_units"] = json.dumps(list(TORQUE_INPUT_UNITS))
        f.attrs["channels_outputs"] = json.dumps(list(TORQUES))
        p = len(kept)
        opts = {"compression": "gzip", "compression_opts": 4} if p else {}
        f.create_dataset("inputs", data=data["inputs"], **opts)
        f.create_dataset("targets", data=data["targets"], **opts)
        f.create_dataset("mask", data=data["mask"], **opts)
        pg = f.create_group("patterns")
        for c, a in cols.items():
            pg.create_dataset(c, data=a)
        f.create_group("configs").attrs["json"] = json.dumps(plain(table, nonfinite="keep"),
                                                             allow_nan=True)  # fmt: skip
    return path


def read_round_data(path: str | Path) -> dict[str, Any]:
    """Read :func:`write_round_data`'s file: inputs, targets, mask, patterns, table, attrs."""
    import h5py

    path = Path(path)
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise BipedError(f"{path}: not an HDF5 file ({' '.join(str(e).split())[:200]})") from None
    with f:
        if f.attrs.get("format") != FORMAT:
            raise BipedError(f"{path}: not a {FORMAT} file")
        if int(f.attrs.get("format_version", -1)) != FORMAT_VERSION:
            raise BipedError(f"{path}: format_version {f.attrs.get('format_version')} is not "
                             f"{FORMAT_VERSION}")  # fmt: skip
        keys = json.loads(f.attrs["attr_keys"])
        return {
            "inputs": f["inputs"][()],
            "targets": f["targets"][()],
            "mask": f["mask"][()],
            "patterns": {c: f["patterns"][c][()] for c in f["patterns"]},
            "table": json.loads(f["configs"].attrs["json"]),
            "attrs": {k: json.loads(f.attrs[k]) for k in keys},
        }


# ----------------------------------------------------------------------------- rounds


@dataclass
class AggregationPlan:
    """Everything :func:`run_rounds` needs.

    Attributes:
        rounds: aggregation rounds after round 0 (>= 1).
        out: the run directory.
        data_path: the torque data set (round 0's patterns; its val split gives val_loss).
        configs: the configurations the rollouts run on; ``configs_label`` names the set.
        collect: the rollout settings; round r uses ``beta * beta_decay ** (r - 1)``.
        beta_decay: the DAgger schedule's factor, (0, 1].
        train_config: round 0's training (when ``round0`` is None); rounds >= 1 use it with
            ``epochs = round_epochs``.
        round_epochs: epochs of each retraining.
        net_config: round 0's network (None when ``round0`` is given: the checkpoint's).
        metadata: the checkpoint metadata of round 0's training (channel names, scalings,
            data set attributes), None when ``round0`` is given.
        round0: an existing torque checkpoint used as round 0 (copied into ``round_00``).
        warm_start: retrain from the previous round's network (else from scratch, seeded).
        select_sets: ``(label, configs)`` to select each round's checkpoint on (walking
            success, :func:`~biped_mj.experiments.evaluation.select_checkpoint`); none: the
            last checkpoint.
        select_physics: the physics of the selection runs (default: the fast mode).
        use_val: evaluate the data set's val split every epoch.
        nthread: MuJoCo threads for the rollouts.
    """

    rounds: int
    out: Path
    data_path: Path
    configs: list
    configs_label: str
    collect: CollectSpec
    train_config: Any
    round_epochs: int
    beta_decay: float = 1.0
    net_config: Any = None
    metadata: dict[str, Any] | None = None
    round0: Path | None = None
    warm_start: bool = True
    select_sets: list = field(default_factory=list)
    select_physics: Any = None
    use_val: bool = True
    nthread: int = 0

    def beta(self, r: int) -> float:
        """beta of round r >= 1."""
        return float(self.collect.beta * self.beta_decay ** (r - 1))

    def settings(self, data_created: Any) -> dict[str, Any]:
        """What must not change when a run resumes (everything but ``rounds``); the data set
        and round 0's network named as committed files name them (``files.shown_path``)."""
        from biped_mj.files import plain, shown_path

        digest = hashlib.sha1(json.dumps([c.to_dict() for c in self.configs], default=str,
                                         sort_keys=True).encode()).hexdigest()[:16]  # fmt: skip
        return plain({
            "data": shown_path(self.data_path), "data_created": data_created,
            "configs": self.configs_label, "n_configs": len(self.configs),
            "configs_sha1": digest, "collect": self.collect.to_dict(),
            "beta_decay": self.beta_decay, "train_config": self.train_config.to_dict(),
            "round_epochs": self.round_epochs,
            "net_config": None if self.net_config is None else self.net_config.to_dict(),
            "round0": None if self.round0 is None else shown_path(self.round0),
            "round0_sha256": None if self.round0 is None else sha256_file(self.round0),
            "warm_start": self.warm_start,
            "select_sets": [lb for lb, _ in self.select_sets],
            "select_physics": None if self.select_physics is None
            else self.select_physics.to_dict(), "use_val": self.use_val,
        }, default=str)  # fmt: skip


def round_dir(out: Path, r: int) -> Path:
    return Path(out) / f"round_{r:02d}"


def _load_manifest(plan: AggregationPlan, settings: dict[str, Any]) -> dict[str, Any]:
    from biped_mj.files import differences, read_json, shown_path

    path = Path(plan.out) / MANIFEST
    if not path.exists():
        return {"format": FORMAT, "settings": settings, "rounds": []}
    doc = read_json(path, "aggregation manifest")
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise BipedError(f"{path} is not an aggregation manifest; use a new --out")
    old = json.loads(json.dumps(doc.get("settings")))
    new = json.loads(json.dumps(settings))
    if isinstance(old, dict):  # a manifest written before the paths were shown: absolute ones
        for key in ("data", "round0"):
            if isinstance(old.get(key), str):
                old[key] = shown_path(old[key])
    if old != new:
        raise BipedError(f"{plan.out} holds an aggregation run with other settings "
                         f"({differences(old, new)}); rerun with those or use a new "
                         "--out")  # fmt: skip
    return doc


def _save_manifest(out: Path, doc: dict[str, Any]) -> None:
    from biped_mj.files import atomic_write_text, plain

    atomic_write_text(Path(out) / MANIFEST, json.dumps(plain(doc), indent=1) + "\n")


def _rescale(x: np.ndarray, src: Any, dst: Any) -> np.ndarray:
    """Scaled data of scaling ``src`` in scaling ``dst`` (unchanged when they are equal)."""
    if src.equals(dst):
        return x
    return dst.transform(src.inverse(x)).astype(np.float32)


def run_rounds(plan: AggregationPlan, progress: bool = True, log: Callable[[str], None] = print
               ) -> dict[str, Any]:  # fmt: skip
    """Round 0, then ``plan.rounds`` aggregation rounds (see the module docstring); returns
    the manifest (settings and one record per round)."""
    from biped_mj.control.cpg import CPGParams
    from biped_mj.control.pipelines import LoadedNet, body_from, options_from
    from biped_mj.files import atomic_write_bytes, provenance, shown_path
    from biped_mj.learning.dataset_files import read_dataset
    from biped_mj.learning.nets import NetConfig
    from biped_mj.learning.scaling import MinMaxScaling
    from biped_mj.learning.training import (
        TrainConfig,
        list_checkpoints,
        load_checkpoint,
        train,
    )

    out = Path(plan.out)
    out.mkdir(parents=True, exist_ok=True)
    ds = read_dataset(plan.data_path)
    if ds.scenario != "torque":
        raise BipedError(f"{plan.data_path} is the {ds.scenario!r} data set; aggregation "
                         "needs the torque data set")  # fmt: skip
    settings = plan.settings(ds.provenance.get("created"))
    doc = _load_manifest(plan, settings)
    done = {int(r["round"]): r for r in doc["rounds"]}
    samples = ds.shapes["train"][0][1]
    if int(round(plan.collect.seconds / CONTROL_DT)) > samples:
        raise BipedError(f"rollouts of {plan.collect.seconds:g} s are longer than the data set's "
                         f"patterns ({samples} samples)")  # fmt: skip

    def finish(r: int, rdir: Path) -> Path:
        """The round's network: selected on the selection sets, else its last checkpoint."""
        if plan.select_sets:
            from biped_mj.experiments.evaluation import SelectionSpec, select_checkpoint
            from biped_mj.experiments.grid import SweepSettings
            from biped_mj.physics.config import PhysicsMode

            spec = SelectionSpec(pipeline="torque", run_dir=rdir, body=body, options=options,
                                 sweep=SweepSettings(seconds=10.0, nthread=plan.nthread),
                                 physics=plan.select_physics or PhysicsMode.named("fast"),
                                 selection_sets=plan.select_sets, final_sets=[], mse=False)
            select_checkpoint(spec, log=log)
            return rdir / "selected.pt"
        found = list_checkpoints(rdir)
        if not found:
            raise BipedError(f"{rdir}: no checkpoint")
        atomic_write_bytes(rdir / "selected.pt", found[-1][1].read_bytes())
        return rdir / "selected.pt"

    # ---- round 0
    r0 = round_dir(out, 0)
    r0.mkdir(exist_ok=True)
    x0, y0, _ = ds.split("train")
    val = None
    if plan.use_val and "val" in ds.splits and ds.n_patterns("val") > 0:
        xv, yv, _ = ds.split("val")
        val = (xv, yv)
    if plan.round0 is not None:
        ck = load_checkpoint(plan.round0)
        md = ck.get("metadata") or {}
        if md.get("scenario") != "torque" or list(md.get("output_names") or []) != list(TORQUES):
            raise BipedError(f"{plan.round0} is not a torque network")
        net_config = NetConfig.from_dict(ck["net_config"])
        metadata = md
        if 0 not in done:
            atomic_write_bytes(r0 / "selected.pt", Path(plan.round0).read_bytes())
    else:
        net_config, metadata = plan.net_config, dict(plan.metadata or {})
        if 0 not in done:
            log(f"round 0: training on {ds.n_patterns('train')} patterns of {plan.data_path} "
                f"into {r0}")  # fmt: skip
            data0 = {"train": (x0, y0), "val": val}
            train(plan.train_config, net_config, data0, metadata, r0, progress=progress)
    s_in = MinMaxScaling.from_dict(metadata["scaling_in"])
    s_out = MinMaxScaling.from_dict(metadata["scaling_out"])
    # every round's data are scaled as round 0's network reads them (checkpoint round 0 may
    # come from another build of the data set)
    x0 = _rescale(x0, ds.scaling_in, s_in)
    y0 = _rescale(y0, ds.scaling_out, s_out)
    if val is not None:
        val = (_rescale(val[0], ds.scaling_in, s_in), _rescale(val[1], ds.scaling_out, s_out))
    attrs = ds.meta
    body = body_from(attrs.get("body"))
    options = options_from(attrs.get("options"))
    cpg_params = CPGParams.from_dict(attrs["cpg_params"]) if isinstance(
        attrs.get("cpg_params"), dict) else CPGParams()  # fmt: skip
    if 0 not in done:
        path0 = r0 / "selected.pt" if plan.round0 is not None else finish(0, r0)
        # paths in the manifest are relative to the run directory (it may move)
        done[0] = {"round": 0, "checkpoint": str(path0.relative_to(out)),
                   "sha256": sha256_file(path0),
                   "source": shown_path(plan.round0) if plan.round0 else "trained",
                   "patterns": int(x0.shape[0]), "added": 0}  # fmt: skip
        doc["rounds"] = [done[k] for k in sorted(done)]
        _save_manifest(out, doc)

    # ---- rounds 1..N
    extra_x, extra_y, extra_m = [], [], []
    for r in range(1, plan.rounds + 1):
        rdir = round_dir(out, r)
        rdir.mkdir(exist_ok=True)
        prev = out / done[r - 1]["checkpoint"]
        data_file = rdir / "data.h5"
        spec = CollectSpec(**{**plan.collect.to_dict(), "beta": plan.beta(r)})
        t0 = time.time()
        if data_file.exists():
            got = read_round_data(data_file)
            if got["attrs"].get("checkpoint_sha256") != sha256_file(prev):
                raise BipedError(f"{data_file} was collected with another network than {prev}; "
                                 "delete it or use a new --out")  # fmt: skip
            log(f"round {r}: reusing {data_file} ({len(got['mask'])} patterns)")
        else:
            net = None if spec.beta == 1.0 else LoadedNet.load(prev)
            log(f"round {r}: rollouts of {prev} on {len(plan.configs)} configurations "
                f"({plan.configs_label}), beta {spec.beta:g}, noise {spec.noise:g} N m, "
                f"{spec.seconds:g} s")  # fmt: skip
            got = collect(net, plan.configs, spec, cpg_params, body, options, samples,
                          round_index=r, progress=progress, desc=f"round {r} rollouts",
                          nthread=plan.nthread)  # fmt: skip
            rattrs = {"round": r, "checkpoint": shown_path(prev),
                      "checkpoint_sha256": sha256_file(prev),
                      "collect": spec.to_dict(), "configs": plan.configs_label,
                      "cpg_params": cpg_params.to_dict(), "options": options.__dict__,
                      "body": body.__dict__, "data": shown_path(plan.data_path),
                      "seconds_per_sample": CONTROL_DT, "samples": samples,
                      "filter": "biped_mj.learning.decimate.design() (as torque.h5)",
                      "wall_seconds": round(time.time() - t0, 1),
                      "provenance": provenance()}  # fmt: skip
            write_round_data(data_file, got, rattrs)
            got = read_round_data(data_file)  # what is trained on is what the file holds
        tab = got["table"]
        walked = sum(bool(t["success"]) for t in tab)
        n_pat = len(got["mask"])
        who = (f"round {r - 1}'s network" if spec.beta == 0 and spec.noise == 0
               else f"the rollouts (beta {spec.beta:g}, noise {spec.noise:g} N m)")
        log(f"round {r}: {who} walk(s) on {walked} of {len(tab)}; "
            f"{n_pat} patterns added ({int(got['mask'].sum())} valid samples)")  # fmt: skip
        if n_pat:
            extra_x.append(s_in.transform(got["inputs"]).astype(np.float32))
            extra_y.append(s_out.transform(got["targets"]).astype(np.float32))
            extra_m.append(got["mask"].astype(np.float32))
        if r in done:
            continue
        x = np.concatenate([x0, *extra_x])
        y = np.concatenate([y0, *extra_y])
        m = np.concatenate([np.ones(x0.shape[:2], np.float32), *extra_m])
        cfg = TrainConfig.from_dict({**plan.train_config.to_dict(), "epochs": plan.round_epochs})
        md = {**metadata, "aggregation": {"round": r, "from": shown_path(prev),
                                          "data": [shown_path(round_dir(out, k) / "data.h5")
                                                   for k in range(1, r + 1)],
                                          "beta": spec.beta, "noise": spec.noise,
                                          "warm_start": plan.warm_start},
              "provenance": provenance()}  # fmt: skip
        md["command"] = md["provenance"]["command"]
        log(f"round {r}: training on {x.shape[0]} patterns ({x0.shape[0]} of the data set + "
            f"{x.shape[0] - x0.shape[0]} aggregated), {cfg.epochs} epochs, "
            f"{'warm-started from ' + str(prev) if plan.warm_start else 'from scratch'}")
        train(cfg, net_config, {"train": (x, y, m), "val": val}, md, rdir, progress=progress,
              init_from=prev if plan.warm_start else None)  # fmt: skip
        path = finish(r, rdir)
        done[r] = {"round": r, "checkpoint": str(path.relative_to(out)),
                   "sha256": sha256_file(path),
                   "data": str(data_file.relative_to(out)), "data_sha256": sha256_file(data_file),
                   "rollouts": len(tab), "walked": walked, "added": n_pat,
                   "patterns": int(x.shape[0]), "beta": spec.beta, "noise": spec.noise}
        doc["rounds"] = [done[k] for k in sorted(done)]
        _save_manifest(out, doc)
    return doc
