"""Training of the torque-control networks (eq. 15 loss, Adam, full-sequence BPTT).

Loss
----
For one pattern (a 10 s episode, ``T = 1000`` steps at ``dt = 0.01`` s) eq. 15 is

    E_p = (dt / 2) * sum_t ||o[t] - d[t]||^2

with ``o`` the network outputs and ``d`` the desired (scaled) outputs. A mini-batch's data
loss is the mean of ``E_p`` over its patterns (:func:`sequence_loss`). Patterns of different
lengths (the closed-loop rollouts of :mod:`biped_mj.experiments.aggregation`, kept up to a
fall) are padded to ``T`` and carry a per-sample mask ``m[t]`` in {0, 1}; then
``E_p = (dt / 2) * sum_t m[t] ||o[t] - d[t]||^2``, eq. 15 over the valid samples only (the
LSTM is causal, so padding after a pattern's end never changes its valid outputs).

When the L2 constant is non-zero the objective adds

    L2 * W^T W / (2 n)

where ``W`` are all weight matrices of the network (LSTM input and recurrent weights, tanh
layers, the regression layer) but **not the biases** (MATLAB's ``BiasL2Factor`` defaults to
0), and ``n`` is the **number of training patterns** ``P`` (the whole training set, the same
for every mini-batch), the classic ``lambda / (2 n) * sum w^2`` weight decay of a loss
averaged over the ``n`` training examples (:func:`l2_penalty`). Gradients flow back through
the whole 1000-step sequence (no truncation).

Optimiser: Adam with MATLAB ``trainingOptions("adam")`` defaults: learning rate ``1e-3``,
``beta = (0.9, 0.999)``, ``eps = 1e-8``, no gradient clipping, no learning-rate schedule.

Mini-batches: the patterns are shuffled every epoch with a dedicated, seeded
:class:`torch.Generator`; each update uses ``batch_size`` patterns, the last partial batch is
kept (a ``batch_size`` larger than ``P`` gives one full batch per epoch).

Checkpoints
-----------
Every ``save_every`` epochs, and at the last epoch, ``out_dir/ckpt_epoch{E:06d}.pt`` is
written (:func:`save_checkpoint`), together with ``out_dir/log.csv`` (columns ``epoch, loss,
val_loss, seconds, elapsed_s, epochs_per_s``; ``seconds`` is that epoch's wall time and
``epochs_per_s = 1 / seconds``); the log is rewritten every epoch. Both are written
atomically (temporary file in the same folder, then :func:`os.replace`). A checkpoint holds
everything needed to resume bit for bit (model, optimiser and all RNG states, the epoch
counter, the loss history) and everything needed to use the network (net config, channel
names and scaling in ``metadata``): see :func:`save_checkpoint`.

:func:`train` resumes from the latest checkpoint in ``out_dir`` when there is one; on the
CPU an interrupted and resumed run ends with the same weights as an uninterrupted one.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import random
import re
import time
import warnings
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

import biped_mj
from biped_mj.errors import BipedError
from biped_mj.files import atomic_write_bytes, plain, provenance, sha256_file, shown_path
from biped_mj.learning.nets import NetConfig, SequenceNet, build, weight_parameters

CHECKPOINT_FORMAT = "biped-mj-checkpoint"
CHECKPOINT_FORMAT_VERSION = 1
CHECKPOINT_RE = re.compile(r"^ckpt_epoch(\d{6,})\.pt$")
LOG_COLUMNS = ("epoch", "loss", "val_loss", "seconds", "elapsed_s", "epochs_per_s", "horizon")

#: Train-config fields that may differ between a run and the checkpoint it resumes from.
RESUMABLE_CHANGES = frozenset({"epochs", "save_every", "device"})


@dataclass
class TrainConfig:
    """Hyper-parameters of one training run (stored in every checkpoint).

    Attributes:
        scenario: label of the training scenario / data set (e.g. ``"flat"``).
        l2: L2 regularisation constant (paper grid: 0, 0.0005, 0.005, 0.05, 0.5); >= 0.
        batch_size: patterns per update ``M`` (paper grid: 1, 40, 199); >= 1.
        epochs: total number of epochs of the run (a resumed run continues up to it); >= 1.
        lr: Adam learning rate; ``1e-3`` is MATLAB's Adam default ``InitialLearnRate``.
        save_every: checkpoint period in epochs (the last epoch is always saved); >= 1.
        seed: seed of the weight initialisation, dropout and the shuffling.
        device: ``"auto"`` (CUDA when available, else CPU), ``"cpu"``, ``"cuda"`` or
            ``"cuda:N"``.
        dt: time step of the patterns in seconds (eq. 15's ``dt``; 100 Hz data).
        horizon_start, horizon_epochs: an optional curriculum on the sequence length. With
            ``horizon_epochs > 0``, epoch ``e`` (1-based) of the first ``horizon_epochs`` trains
            on the first ``horizon(e)`` time steps of every pattern only, growing linearly from
            ``horizon_start`` to the full length (:meth:`horizon`); later epochs use whole
            sequences, as the paper. Off by default (0, 0). The validation loss always covers
            the whole sequence.
    """

    scenario: str
    l2: float = 0.0
    batch_size: int = 1
    epochs: int = 1
    lr: float = 1e-3
    save_every: int = 1
    seed: int = 0
    device: str = "auto"
    dt: float = 0.01
    horizon_start: int = 0
    horizon_epochs: int = 0

    def horizon(self, epoch: int, length: int) -> int:
        """Time steps of the loss in (1-based) ``epoch`` for sequences of ``length`` steps."""
        if self.horizon_epochs <= 0 or epoch > self.horizon_epochs:
            return length
        start = min(max(self.horizon_start, 1), length)
        frac = (epoch - 1) / self.horizon_epochs
        return int(round(start + (length - start) * frac))

    def __post_init__(self) -> None:
        if not isinstance(self.scenario, str):
            raise BipedError(f"scenario must be a string, got {self.scenario!r}")
        if not (isinstance(self.l2, int | float) and math.isfinite(self.l2) and self.l2 >= 0):
            raise BipedError(f"l2 must be a finite number >= 0, got {self.l2!r}")
        for name in ("batch_size", "epochs", "save_every"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise BipedError(f"{name} must be a positive integer, got {value!r}")
            setattr(self, name, int(value))
        for name in ("horizon_start", "horizon_epochs"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
                raise BipedError(f"{name} must be an integer >= 0, got {value!r}")
            setattr(self, name, int(value))
        if not (isinstance(self.lr, int | float) and math.isfinite(self.lr) and self.lr > 0):
            raise BipedError(f"lr must be a finite number > 0, got {self.lr!r}")
        if not (isinstance(self.dt, int | float) and math.isfinite(self.dt) and self.dt > 0):
            raise BipedError(f"dt must be a finite number > 0, got {self.dt!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer):
            raise BipedError(f"seed must be an integer, got {self.seed!r}")
        self.seed = int(self.seed)
        if not re.fullmatch(r"auto|cpu|cuda(:\d+)?", str(self.device)):
            raise BipedError(
                f"device must be 'auto', 'cpu', 'cuda' or 'cuda:N', got {self.device!r}"
            )
        self.l2, self.lr, self.dt = float(self.l2), float(self.lr), float(self.dt)

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python form for checkpoints and JSON."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainConfig:
        """Inverse of :meth:`to_dict` (unknown keys are ignored)."""
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})


# ----------------------------------------------------------------------------- loss


def sequence_loss(outputs: torch.Tensor, targets: torch.Tensor, dt: float,
                  mask: torch.Tensor | None = None) -> torch.Tensor:  # fmt: skip
    """Eq. 15 averaged over the batch: ``mean_p (dt/2) sum_t m_p[t] ||o_p[t] - d_p[t]||^2``.

    Args:
        outputs: network outputs ``(B, T, C)``.
        targets: desired outputs ``(B, T, C)``.
        dt: time step (s).
        mask: ``(B, T)`` sample weights (1 valid, 0 padding); None: every sample counts.
    """
    if outputs.shape != targets.shape:
        raise BipedError(
            f"outputs {tuple(outputs.shape)} and targets {tuple(targets.shape)} differ in shape"
        )
    err = (outputs - targets).pow(2).sum(dim=2)
    if mask is not None:
        if mask.shape != err.shape:
            raise BipedError(f"mask {tuple(mask.shape)} does not match (B, T) {tuple(err.shape)}")
        err = err * mask  # padding must be finite (the rollouts pad with zeros)
    return 0.5 * dt * err.sum(dim=1).mean()


def l2_penalty(model: nn.Module, l2: float, n_patterns: int) -> torch.Tensor:
    """``l2 * W^T W / (2 n)`` over the weight matrices (no biases), ``n`` = training patterns.

    Returns a zero tensor when ``l2 == 0``.
    """
    weights = weight_parameters(model)
    if l2 == 0 or not weights:
        return torch.zeros((), device=weights[0].device if weights else None)
    return l2 * sum(w.pow(2).sum() for w in weights) / (2 * n_patterns)


def objective(
    model: nn.Module,
    inputs: torch.Tensor,
    targets: torch.Tensor,
    dt: float,
    l2: float,
    n_patterns: int,
    mask: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """``(total, data)`` loss of one mini-batch: eq. 15 (over ``mask``'s valid samples) plus
    the L2 term."""
    outputs, _ = model(inputs)
    data = sequence_loss(outputs, targets, dt, mask)
    return data + l2_penalty(model, l2, n_patterns), data


# ----------------------------------------------------------------------------- files


def to_plain(obj: Any) -> Any:
    """Plain Python containers (lists, dicts, str, int, float, bool, None) of ``obj``, so that
    metadata loads with ``weights_only=True`` and serialises to JSON; NaN and inf are kept
    (:func:`biped_mj.files.plain`)."""
    return plain(obj, nonfinite="keep")


def _rng_state(shuffle_gen: torch.Generator | None) -> dict[str, Any]:
    np_state = np.random.get_state()  # noqa: NPY002 - the global state is what is saved
    return {
        "torch": torch.get_rng_state(),
        "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
        "numpy": [np_state[0], np_state[1].tolist(), *[to_plain(v) for v in np_state[2:]]],
        "python": random.getstate(),
        "shuffle": None if shuffle_gen is None else shuffle_gen.get_state(),
    }


def _set_rng_state(state: dict[str, Any], shuffle_gen: torch.Generator | None) -> None:
    torch.set_rng_state(state["torch"])
    if state.get("cuda") and torch.cuda.is_available():
        cuda = list(state["cuda"])[: torch.cuda.device_count()]
        torch.cuda.set_rng_state_all(cuda)
    np_state = state["numpy"]
    legacy = (np_state[0], np.asarray(np_state[1], dtype=np.uint32), *np_state[2:])
    np.random.set_state(legacy)  # noqa: NPY002 - restores the global state saved above
    python = state["python"]
    random.setstate((python[0], tuple(python[1]), python[2]))
    if shuffle_gen is not None and state.get("shuffle") is not None:
        shuffle_gen.set_state(state["shuffle"])


def save_checkpoint(
    path: str | os.PathLike[str],
    model: nn.Module,
    net_config: NetConfig,
    train_config: TrainConfig | None = None,
    metadata: dict[str, Any] | None = None,
    *,
    epoch: int = 0,
    loss: float | None = None,
    optimizer: torch.optim.Optimizer | None = None,
    shuffle_gen: torch.Generator | None = None,
    history: list[dict[str, Any]] | None = None,
) -> Path:
    """Write a self-describing checkpoint atomically and return its path.

    The file is a :func:`torch.save` dict::

        format            "biped-mj-checkpoint"
        format_version    1
        package_version   biped_mj.__version__
        torch_version     torch.__version__
        net_config        NetConfig.to_dict()
        train_config      TrainConfig.to_dict() or None
        metadata          plain dict: channel names, "scaling_in"/"scaling_out"
                          ({"min", "max", "names"}), dataset path/attrs, ...
        epoch             completed epochs
        loss              training loss of that epoch (eq. 15 + L2), or None
        model_state       state_dict on the CPU
        optimizer_state   Adam state_dict or None
        rng               torch/cuda/numpy/python global states and the shuffling generator
        history           rows of log.csv up to this epoch
        created           UNIX time of writing
    """
    state = {k: v.detach().cpu() for k, v in model.state_dict().items()}
    ckpt = {
        "format": CHECKPOINT_FORMAT,
        "format_version": CHECKPOINT_FORMAT_VERSION,
        "package_version": biped_mj.__version__,
        "torch_version": str(torch.__version__),
        "net_config": net_config.to_dict(),
        "train_config": None if train_config is None else train_config.to_dict(),
        "metadata": to_plain(metadata or {}),
        "epoch": int(epoch),
        "loss": None if loss is None else float(loss),
        "model_state": state,
        "optimizer_state": None if optimizer is None else optimizer.state_dict(),
        "rng": _rng_state(shuffle_gen),
        "history": to_plain(history or []),
        "created": time.time(),
    }
    buf = io.BytesIO()
    torch.save(ckpt, buf)
    path = Path(path)
    atomic_write_bytes(path, buf.getvalue())
    return path


def load_checkpoint(
    path: str | os.PathLike[str], map_location: str | torch.device = "cpu"
) -> dict[str, Any]:
    """Read a checkpoint written by :func:`save_checkpoint` (tensors on the CPU by default).

    Loads with ``weights_only=True`` (no arbitrary code runs). A path that does not exist
    may name a shipped network (``"position"``: :mod:`biped_mj.learning.shipped`).

    Raises:
        FileNotFoundError: when the file does not exist (nor a shipped network of its name).
        ValueError: when the file is not a biped-mj checkpoint or has a newer format.
    """
    from biped_mj.learning.shipped import resolve_shipped

    path = resolve_shipped(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {path}")
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # any unpickling failure means "not ours"
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise BipedError(
            f"{path} is not a biped-mj checkpoint (torch.load failed: "
            f"{exc.__class__.__name__}: {first[:200]})"
        ) from exc
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        raise BipedError(f"{path} is not a biped-mj checkpoint (no format {CHECKPOINT_FORMAT!r})")
    version = ckpt.get("format_version")
    if not isinstance(version, int) or version > CHECKPOINT_FORMAT_VERSION:
        raise BipedError(
            f"{path} has checkpoint format_version {version!r}; this "
            f"biped_mj reads up to {CHECKPOINT_FORMAT_VERSION}"
        )
    return ckpt


def load_model(path: str | os.PathLike[str]) -> tuple[SequenceNet, dict[str, Any]]:
    """Rebuild the network of a checkpoint (CPU, eval mode); returns ``(net, checkpoint)``."""
    ckpt = load_checkpoint(path)
    net = build(NetConfig.from_dict(ckpt["net_config"]))
    net.load_state_dict(ckpt["model_state"])
    net.eval()
    return net, ckpt


def checkpoint_path(out_dir: str | os.PathLike[str], epoch: int) -> Path:
    """``out_dir/ckpt_epoch{epoch:06d}.pt``."""
    return Path(out_dir) / f"ckpt_epoch{epoch:06d}.pt"


def list_checkpoints(out_dir: str | os.PathLike[str]) -> list[tuple[int, Path]]:
    """``(epoch, path)`` of the checkpoints in ``out_dir``, oldest first."""
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        return []
    found = []
    for p in out_dir.iterdir():
        m = CHECKPOINT_RE.match(p.name)
        if m and p.is_file():
            found.append((int(m.group(1)), p))
    return sorted(found)


def dataset_metadata(ds, arch: str) -> dict[str, Any]:
    """The metadata every checkpoint trained on the data set ``ds`` (a
    :class:`biped_mj.learning.dataset_files.Dataset`) with the architecture ``arch`` carries:
    what a controller needs (:class:`biped_mj.control.network.NetworkController` reads
    ``scaling_in`` and ``scaling_out``, :mod:`biped_mj.control.pipelines` the channel names
    and the data set's CPG parameters and options) and where it came from::

        scenario, input_names, output_names, input_units, output_units,
        scaling_in, scaling_out     MinMaxScaling.to_dict() of the data set
        dataset: {path (relative to the repository root, files.shown_path), sha256, scenario,
                  splits: {split: patterns}, attrs: {provenance + every meta key of the file,
                  e.g. cpg_params, options, body, filter, pid}}
        arch, provenance, command   the network's name; biped_mj.files.provenance() and its
                                    command line
    """
    meta = {
        "scenario": ds.scenario,
        "input_names": list(ds.input_names),
        "output_names": list(ds.output_names),
        "input_units": list(ds.input_units),
        "output_units": list(ds.output_units),
        "scaling_in": ds.scaling_in.to_dict(),
        "scaling_out": ds.scaling_out.to_dict(),
        "dataset": {
            "path": shown_path(ds.path),
            "sha256": sha256_file(ds.path),
            "scenario": ds.scenario,
            "splits": {s: ds.n_patterns(s) for s in ds.splits},
            "attrs": {**{k: v for k, v in ds.provenance.items()}, **ds.meta},
        },
        "arch": arch,
        "provenance": provenance(),
    }
    meta["command"] = meta["provenance"]["command"]
    return meta


#: the metadata that must agree between a run's checkpoints and the data set it resumes on
RESUME_DATA_KEYS = ("scenario", "input_names", "output_names", "scaling_in", "scaling_out")


def check_resume_data(out_dir: str | os.PathLike[str], metadata: dict[str, Any]) -> int | None:
    """The epoch of the latest checkpoint in ``out_dir`` (None when there is none), which
    :func:`train` will resume from; a BipedError when it was trained on another data set
    than the one ``metadata`` (:func:`dataset_metadata`) describes: other channels or
    scalings, or the same file built again (another ``created`` time)."""
    found = list_checkpoints(out_dir)
    if not found:
        return None
    epoch, path = found[-1]
    try:
        old = load_checkpoint(path).get("metadata") or {}
    except ValueError:
        return epoch  # train() skips unreadable checkpoints itself
    new = json.loads(json.dumps(to_plain(metadata)))
    old = json.loads(json.dumps(old))
    bad = [k for k in RESUME_DATA_KEYS if k in old and old[k] != new[k]]
    created_old = (old.get("dataset") or {}).get("attrs", {}).get("created")
    created_new = new["dataset"]["attrs"].get("created")
    if created_old and created_new and created_old != created_new:
        bad.append(f"dataset created ({created_old} -> {created_new})")
    if bad:
        raise BipedError(
            f"{out_dir} holds checkpoints trained on another data set (differs in "
            f"{', '.join(bad)}); use a new --out"
        )
    return epoch


def _write_log(path: Path, history: list[dict[str, Any]]) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=LOG_COLUMNS, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in history:
        writer.writerow({k: ("" if row.get(k) is None else row[k]) for k in LOG_COLUMNS})
    atomic_write_bytes(path, buf.getvalue().encode())


# ----------------------------------------------------------------------------- training


def resolve_device(device: str) -> torch.device:
    """``"auto"`` -> CUDA when available, else CPU; anything else as given."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(device)


def _as_tensor(a: Any, name: str) -> torch.Tensor:
    t = (
        torch.as_tensor(np.asarray(a, dtype=np.float32))
        if not isinstance(a, torch.Tensor)
        else a.detach().to(torch.float32)
    )
    if t.dim() != 3:
        raise BipedError(f"{name} must have shape (P, T, C), got {tuple(t.shape)}")
    return t


def _split(
    data: dict[str, Any], key: str, net_config: NetConfig
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
    pair = data[key]
    if not isinstance(pair, list | tuple) or len(pair) not in (2, 3):
        raise BipedError(f"data[{key!r}] must be (inputs, outputs) or (inputs, outputs, mask)")
    mask = None
    if len(pair) == 3 and pair[2] is not None:
        mask = torch.as_tensor(np.asarray(pair[2], dtype=np.float32))
        if mask.dim() != 2 or not bool(((mask == 0) | (mask == 1)).all()):
            raise BipedError(f"data[{key!r}] mask must be (P, T) of 0 and 1")
    x, y = (
        _as_tensor(pair[0], f"data[{key!r}] inputs"),
        _as_tensor(pair[1], f"data[{key!r}] outputs"),
    )
    if x.shape[:2] != y.shape[:2]:
        raise BipedError(
            f"data[{key!r}] inputs {tuple(x.shape)} and outputs {tuple(y.shape)} differ in (P, T)"
        )
    if x.shape[0] < 1:
        raise BipedError(f"data[{key!r}] has no patterns")
    if x.shape[2] != net_config.n_in or y.shape[2] != net_config.n_out:
        raise BipedError(
            f"data[{key!r}] has {x.shape[2]} inputs / {y.shape[2]} outputs, "
            f"the network {net_config.n_in} / {net_config.n_out}"
        )
    if mask is not None and tuple(mask.shape) != tuple(x.shape[:2]):
        raise BipedError(f"data[{key!r}] mask {tuple(mask.shape)} differs from (P, T) "
                         f"{tuple(x.shape[:2])}")  # fmt: skip
    return x, y, mask


def _check_resume(
    ckpt: dict[str, Any], path: Path, config: TrainConfig, net_config: NetConfig
) -> None:
    # (older checkpoints lack fields added since: compare with the defaults filled in)
    if NetConfig.from_dict(ckpt["net_config"]).to_dict() != net_config.to_dict():
        raise BipedError(
            f"cannot resume from {path}: its net_config {ckpt['net_config']} "
            f"differs from {net_config.to_dict()}"
        )
    old = ckpt.get("train_config") or {}
    if old:
        old = TrainConfig.from_dict(old).to_dict()
    new = config.to_dict()
    changed = sorted(k for k in new if k not in RESUMABLE_CHANGES and old.get(k) != new[k])
    if changed:
        raise BipedError(
            f"cannot resume from {path}: train_config differs in "
            + ", ".join(f"{k} ({old.get(k)!r} -> {new[k]!r})" for k in changed)
        )


def _latest_checkpoint(out_dir: Path) -> tuple[Path, dict[str, Any]] | None:
    for _, path in reversed(list_checkpoints(out_dir)):
        try:
            return path, load_checkpoint(path)
        except ValueError as exc:
            warnings.warn(f"skipping unreadable checkpoint {path}: {exc}", stacklevel=3)
    return None


@torch.no_grad()
def evaluate(
    model: nn.Module, inputs: torch.Tensor, targets: torch.Tensor, dt: float, batch_size: int = 256,
    mask: torch.Tensor | None = None,
) -> float:
    """Mean eq. 15 loss of ``model`` (eval mode) over patterns, without the L2 term."""
    was_training = model.training
    model.eval()
    device = next(model.parameters()).device
    total = 0.0
    for i in range(0, inputs.shape[0], batch_size):
        x = inputs[i : i + batch_size].to(device)
        y = targets[i : i + batch_size].to(device)
        m = None if mask is None else mask[i : i + batch_size].to(device)
        out, _ = model(x)
        total += float(sequence_loss(out, y, dt, m)) * x.shape[0]
    model.train(was_training)
    return total / inputs.shape[0]


def train(
    config: TrainConfig,
    net_config: NetConfig,
    data: dict[str, Any],
    metadata: dict[str, Any] | None,
    out_dir: str | os.PathLike[str],
    progress: bool = True,
    init_from: str | os.PathLike[str] | None = None,
) -> Path:
    """Train a network and return the path of the final checkpoint.

    Args:
        config: training hyper-parameters.
        net_config: the network to build (seeded with ``config.seed``).
        data: ``{"train": (inputs (P, T, Cin), outputs (P, T, Cout)), "val": (...)}``,
            already scaled, numpy arrays or tensors (converted to float32); ``"val"`` is
            optional and, when given, is evaluated after every epoch (``val_loss``).
        metadata: plain data stored in every checkpoint (channel names, ``scaling_in`` /
            ``scaling_out`` dicts, dataset path and attributes).
        out_dir: folder for checkpoints and ``log.csv`` (created). When it already holds
            checkpoints, training continues from the latest one (model, optimiser, RNG
            states, epoch counter and history restored); its configs must match except for
            ``epochs``, ``save_every`` and ``device``.
            An entry may be ``(inputs, outputs, mask)`` with a ``(P, T)`` 0/1 mask of the
            valid samples (variable-length patterns, see :func:`sequence_loss`).
        progress: show a tqdm bar with the loss.
        init_from: a warm start: a checkpoint of the same ``net_config`` whose weights (and
            Adam state, when it has one) a fresh run starts from, at epoch 0. Ignored when
            ``out_dir`` already holds checkpoints (the run resumes from them).

    Returns:
        The path of the checkpoint of epoch ``config.epochs`` (or of the latest checkpoint
        when that is already past ``config.epochs``).
    """
    if "train" not in data:
        raise BipedError("data needs a 'train' entry (inputs, outputs)")
    x_train, y_train, m_train = _split(data, "train", net_config)
    val = _split(data, "val", net_config) if data.get("val") is not None else None
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    device = resolve_device(config.device)
    n_patterns = x_train.shape[0]
    metadata = to_plain(metadata or {})

    random.seed(config.seed)
    np.random.seed(config.seed % 2**32)  # noqa: NPY002 - seeds numpy users in the process
    torch.manual_seed(config.seed)
    model = build(net_config).to(device)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr, betas=(0.9, 0.999), eps=1e-8)
    shuffle_gen = torch.Generator().manual_seed(config.seed)
    start_epoch = 0
    history: list[dict[str, Any]] = []
    last_path: Path | None = None
    last_loss: float | None = None

    latest = _latest_checkpoint(out_dir)
    if latest is not None:
        last_path, ckpt = latest
        _check_resume(ckpt, last_path, config, net_config)
        model.load_state_dict(ckpt["model_state"])
        if ckpt.get("optimizer_state") is not None:
            optimizer.load_state_dict(ckpt["optimizer_state"])
        _set_rng_state(ckpt["rng"], shuffle_gen)
        start_epoch = int(ckpt["epoch"])
        history = [dict(r) for r in ckpt.get("history", []) if r["epoch"] <= start_epoch]
        last_loss = ckpt.get("loss")
        if start_epoch >= config.epochs:
            return last_path
    elif init_from is not None:
        warm = load_checkpoint(init_from)
        if NetConfig.from_dict(warm["net_config"]).to_dict() != net_config.to_dict():
            raise BipedError(f"cannot warm-start from {init_from}: its net_config "
                             f"{warm['net_config']} differs from "
                             f"{net_config.to_dict()}")  # fmt: skip
        model.load_state_dict(warm["model_state"])
        if warm.get("optimizer_state") is not None:
            # Adam's moment estimates belong to these weights: a fresh Adam would take
            # lr-sized first steps on every weight and throw a converged network off
            optimizer.load_state_dict(warm["optimizer_state"])
            for group in optimizer.param_groups:  # the state is loaded, the settings are ours
                group.update(lr=config.lr, betas=(0.9, 0.999), eps=1e-8)

    x_dev, y_dev = x_train.to(device), y_train.to(device)
    m_dev = None if m_train is None else m_train.to(device)
    elapsed = float(history[-1]["elapsed_s"]) if history else 0.0
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(
            total=config.epochs,
            initial=start_epoch,
            unit="epoch",
            desc=f"train {config.scenario}",
            dynamic_ncols=True,
        )
    try:
        for epoch in range(start_epoch + 1, config.epochs + 1):
            t0 = time.perf_counter()
            model.train()
            perm = torch.randperm(n_patterns, generator=shuffle_gen)
            total = 0.0
            steps = config.horizon(epoch, x_dev.shape[1])
            for i in range(0, n_patterns, config.batch_size):
                idx = perm[i : i + config.batch_size].to(device)
                m = None if m_dev is None else m_dev[idx, :steps]
                loss, _ = objective(model, x_dev[idx, :steps], y_dev[idx, :steps], config.dt,
                                    config.l2, n_patterns, m)  # fmt: skip
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                optimizer.step()
                total += float(loss.detach()) * idx.numel()
            last_loss = total / n_patterns
            if not math.isfinite(last_loss):
                raise FloatingPointError(f"training loss became {last_loss} at epoch {epoch}")
            val_loss = (evaluate(model, val[0], val[1], config.dt, mask=val[2])
                        if val is not None else None)  # fmt: skip
            seconds = time.perf_counter() - t0
            elapsed += seconds
            history.append(
                {
                    "epoch": epoch,
                    "loss": last_loss,
                    "val_loss": val_loss,
                    "seconds": seconds,
                    "elapsed_s": elapsed,
                    "epochs_per_s": 1.0 / seconds if seconds > 0 else None,
                    "horizon": steps,
                }
            )
            if epoch % config.save_every == 0 or epoch == config.epochs:
                last_path = save_checkpoint(
                    checkpoint_path(out_dir, epoch),
                    model,
                    net_config,
                    config,
                    metadata,
                    epoch=epoch,
                    loss=last_loss,
                    optimizer=optimizer,
                    shuffle_gen=shuffle_gen,
                    history=history,
                )
            _write_log(out_dir / "log.csv", history)
            if bar is not None:
                postfix = {"loss": f"{last_loss:.4g}"}
                if val_loss is not None:
                    postfix["val"] = f"{val_loss:.4g}"
                bar.set_postfix(postfix, refresh=False)
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    assert last_path is not None
    return last_path


#: the shipped imitation networks (checkpoints/ of the repository) and the data sets they
#: were trained on
IMITATION_NETWORKS = {
    "torque": ("checkpoints/torque.pt", "torque.h5 + position.h5"),
    "position (NN + PID)": ("checkpoints/position.pt", "torque.h5 + position.h5"),
    "PID replacement (NN + NN)": ("checkpoints/pid_replacement.pt", "pid.h5"),
}


def imitation_cost(results: str | os.PathLike[str]) -> dict:
    """What the shipped imitation networks cost, for comparison with an RL run's: each
    network's training time to its selected epoch (``training_s``, wall s, the last entry of
    its checkpoint's history) and the data sets' simulation cost (``cpu_s`` of the exact CPG
    on the training grid, the results folder's ``grid_speed_exact_train.json``, when there).
    The checkpoints are read from ``checkpoints/`` of the working folder (the repository's
    root)."""
    from biped_mj.files import read_json, shown_path

    out: dict = {"networks": {}}
    speed = Path(results) / "grid_speed_exact_train.json"
    if speed.is_file():
        row = read_json(speed, "grid speed")["rows"][0]
        out["cpg_rollouts_train_exact"] = {"configs": row["configs"], "cpu_s": row["cpu_s"],
                                           "source": shown_path(speed)}  # fmt: skip
    for name, (ckpt, data) in IMITATION_NETWORKS.items():
        doc = load_checkpoint(ckpt)
        last = doc["history"][-1]
        out["networks"][name] = {"checkpoint": ckpt, "epoch": int(doc["epoch"]),
                                 "training_s": float(last["elapsed_s"]), "data": data}
    return out
