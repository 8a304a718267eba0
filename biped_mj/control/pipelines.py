"""Closed-loop controllers built from trained networks (the paper's three control pipelines).

Each class is a *discrete* controller for :func:`biped_mj.experiments.simulate.simulate` (attribute
``control_dt``, ``__call__(obs) -> torques (k, 6)`` in N m, held by the runner over the control
step, and ``select(keep)`` to drop failed simulations together with their network state):

* :class:`TorqueNN` (pipeline ``"torque"``): at every 0.01 s control step it builds the 32
  inputs exactly as ``torque.h5`` defines them
  (:data:`biped_mj.experiments.datasets.TORQUE_INPUTS`):
  Feed1..Feed12 from the observation with the CPG's feedback function
  (``CPG.feedback(obs.theta, obs.omega[:, 2:], obs.fg_vertical)``, with the CPG parameters and
  model options of the checkpoint's data set when it records them, else the defaults),
  theta1..theta4, the 14 maximal velocities ``obs.xd``, the configuration's u0 and the bias 1;
  one batched network step for all active simulations gives Tr1..Tr6.
* :class:`PositionNNPID` (``"nn+pid"``): the position network reads only (u0, ramp_deg, bias)
  and produces the 4 reference limb angles at 100 Hz, open loop; the PID of
  :mod:`biped_mj.control.pid` tracks them at its own rate (``control_dt = 1 / rate_hz``).
* :class:`PositionNNNN` (``"nn+nn"``): the same position network, and the PID-replacement
  network reading [theta1..4 reference, theta1..4 actual] and giving Tr1..Tr6 at 100 Hz.

**The reference between network samples** (``nn+pid``). Network sample ``k`` (its ``k+1``-th
step, 0-based ``k``) is the reference at ``t = k * 0.01`` s, as in the data sets. The PID reads
it with the semantics of :class:`biped_mj.control.pid.ReferenceTrack`, i.e. exactly how ``pid.h5``
was
generated from the recorded patterns:

* ``reference="hold"``: ``theta_ref(t) = s_k`` on ``[k dt, (k+1) dt)`` and the derivative the
  backward difference ``(s_k - s_{k-1}) / dt`` (0 for ``k = 0``);
* ``reference="linear"`` (the default of :data:`biped_mj.control.pid.DEFAULT_PID`): linear
  interpolation between ``s_k`` and ``s_{k+1}``, derivative the segment slope. This needs
  sample ``k+1`` at time ``k dt``: the position network's inputs do not depend on the robot's
  state (it is open loop), so it is simply stepped one 100 Hz sample ahead; its outputs are
  the same numbers a whole-sequence forward gives, and nothing reads the future of the robot.

Networks are loaded once (:class:`LoadedNet`) and shared by the controllers of all chunks;
each controller has its own recurrent state (:class:`biped_mj.control.network.NetworkController`),
zero at the start of an episode and never reset mid-episode. Channel order is by name: the
inputs are assembled in the order of the checkpoint's ``input_names`` and the outputs read by
their names, so a checkpoint whose channels are a permutation of the expected ones works.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from biped_mj.control.pid import TrackingPID, resolve_pid_settings
from biped_mj.errors import BipedError
from biped_mj.learning.names import (
    ANGLES,
    PID_INPUTS,
    POSITION_INPUTS,
    TORQUE_INPUTS,
    TORQUES,
)
from biped_mj.physics.params import CONTROL_DT, BodyParams, Options

PIPELINES = ("torque", "nn+pid", "nn+nn")
#: tolerance (in 100 Hz periods) for deciding that a time lies on a network sample
_SAMPLE_TOL = 1e-6


# ----------------------------------------------------------------------------- checkpoints


def resolve_checkpoint(path: str | os.PathLike[str]) -> Path:
    """A checkpoint file, or for a run directory its ``selected.pt`` if there is one, else its
    latest ``ckpt_epoch*.pt``; a path that does not exist may name a shipped network
    (``position`` is the shipped ``position.pt``: :mod:`biped_mj.learning.shipped`).

    Raises:
        FileNotFoundError: no such file nor shipped network (the message lists the shipped
            names), or a directory without checkpoints.
    """
    from biped_mj.learning.shipped import resolve_shipped
    from biped_mj.learning.training import list_checkpoints

    p = resolve_shipped(path)
    if p.is_dir():
        if (p / "selected.pt").is_file():
            return p / "selected.pt"
        found = list_checkpoints(p)
        if not found:
            raise FileNotFoundError(f"{p}: a directory without checkpoints (ckpt_epoch*.pt)")
        return found[-1][1]
    if not p.is_file():
        raise FileNotFoundError(f"no checkpoint at {p}")
    return p


def selection_record(checkpoint: str | os.PathLike[str]) -> tuple[Path, dict[str, Any]] | None:
    """The selection record of a checkpoint, when there is one: ``NAME.json`` beside
    ``NAME.pt`` (as in ``checkpoints/``; a shipped network may be given by its name), or
    ``selected.json`` of a run directory (or beside its ``selected.pt``). Returns ``(path,
    record)``; None when no record exists. A record that exists but cannot be read is an
    error (:class:`~biped_mj.errors.BipedError`)."""
    from biped_mj.files import read_json
    from biped_mj.learning.shipped import shipped_file

    path = Path(checkpoint)
    if not path.exists():  # a shipped network's name
        path = shipped_file(checkpoint) or path
    candidates = [path / "selected.json"] if path.is_dir() else [path.with_suffix(".json")]
    if path.name == "selected.pt":
        candidates.append(path.with_name("selected.json"))
    for c in candidates:
        if c.is_file():
            doc = read_json(c, "selection record")
            if isinstance(doc, dict) and "epoch" in doc:
                return c, doc
    return None


def recorded_pid(checkpoint: str | os.PathLike[str]) -> tuple[Path, dict[str, Any]] | None:
    """The PID settings a position network was selected with (its selection record's
    ``pid``), as ``(record path, settings)``; None when the checkpoint has no such record."""
    rec = selection_record(checkpoint)
    if rec is None or not isinstance(rec[1].get("pid"), dict):
        return None
    return rec[0], resolve_pid_settings(rec[1]["pid"])


@dataclass
class LoadedNet:
    """A network read from a checkpoint (CPU, eval mode), shared by many controllers.

    Attributes:
        path: the checkpoint file.
        net: the :class:`biped_mj.learning.nets.SequenceNet`.
        metadata: the checkpoint's metadata (channel names, scalings, data set attributes).
        epoch: completed training epochs of the checkpoint.
        input_names, output_names: channel names, in the network's order.
        info: ``created`` (UNIX time the checkpoint was written), ``loss`` and ``val_loss``
            of its last epoch (when loaded from a file).
    """

    path: Path
    net: Any
    metadata: dict[str, Any]
    epoch: int
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    info: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> LoadedNet:
        from biped_mj.learning.training import load_model

        p = resolve_checkpoint(path)
        net, ckpt = load_model(p)
        md = ckpt.get("metadata") or {}
        absent = [k for k in ("scaling_in", "scaling_out") if not md.get(k)]
        if absent:  # refused here, before any simulation (the controller would refuse too)
            raise BipedError(f"checkpoint {p} has no {' or '.join(absent)} in its metadata: "
                             "not a network trained by `biped-mj train`")  # fmt: skip
        out = cls.from_net(net, md, path=p, epoch=ckpt.get("epoch", 0))
        last = (ckpt.get("history") or [{}])[-1]
        out.info = {"created": ckpt.get("created"), "loss": ckpt.get("loss"),
                    "val_loss": last.get("val_loss")}  # fmt: skip
        return out

    @classmethod
    def from_net(cls, net, metadata: dict[str, Any], path: str | os.PathLike[str] = "",
                 epoch: int = 0) -> LoadedNet:  # fmt: skip
        """Wrap an in-memory network and its metadata (``input_names``/``output_names`` or the
        names of ``scaling_in``/``scaling_out``)."""
        md = dict(metadata or {})
        names = []
        for key, skey, n in (("input_names", "scaling_in", net.config.n_in),
                             ("output_names", "scaling_out", net.config.n_out)):  # fmt: skip
            v = md.get(key) or (md.get(skey) or {}).get("names")
            if v is None:
                raise BipedError(f"checkpoint {path or '(in memory)'}: metadata names no {key}")
            v = tuple(str(s) for s in v)
            if len(v) != n:
                raise BipedError(f"checkpoint {path}: {len(v)} {key} for a network with {n}")
            names.append(v)
        net.eval()
        return cls(Path(path), net, md, int(epoch), names[0], names[1])

    def controller(self, n: int):
        """A fresh :class:`~biped_mj.control.network.NetworkController` (zero state, n rows)."""
        from biped_mj.control.network import NetworkController

        try:
            ctrl = NetworkController(self.net, self.metadata)
        except BipedError as e:
            where = self.path if self.path != Path() else "(in memory)"
            raise BipedError(f"checkpoint {where}: {e}") from None
        ctrl.reset(n)
        return ctrl

    def dataset_value(self, key: str, default: Any = None) -> Any:
        """A data set attribute recorded in the metadata (``metadata[key]``, or under
        ``metadata["dataset"]["attrs"]`` / ``["meta"]``), else ``default``."""
        md = self.metadata
        if key in md:
            return md[key]
        ds = md.get("dataset") or {}
        for sub in ("attrs", "meta"):
            if isinstance(ds.get(sub), dict) and key in ds[sub]:
                return ds[sub][key]
        return default

    def require(self, what: str, inputs: Sequence[str], outputs: Sequence[str],
                scenario: str) -> None:  # fmt: skip
        """BipedError unless the network reads only ``inputs`` channels and writes exactly
        the ``outputs`` channels (any order); ``scenario`` is the data set such a network is
        trained on. The message says where the checkpoint belongs, not every channel."""
        extra = [c for c in self.input_names if c not in inputs]
        reads = not extra and len(set(self.input_names)) == len(self.input_names)
        if reads and sorted(self.output_names) == sorted(outputs):
            return
        have = self.metadata.get("scenario")
        if have in BELONGS and have != scenario:
            raise BipedError(f"checkpoint {self.path} is {BELONGS[have]}, trained on the "
                             f"{have!r} data set, not {BELONGS[scenario]}")  # fmt: skip
        if not reads:
            raise BipedError(f"checkpoint {self.path} reads {_channels(self.input_names)}; "
                             f"{what} provides {_channels(inputs)} (it needs "
                             f"{BELONGS[scenario]}, trained on the {scenario!r} data set)")
        raise BipedError(f"checkpoint {self.path} writes {_channels(self.output_names)}; "
                         f"{what} needs {_channels(outputs)} ({BELONGS[scenario]}, trained on "
                         f"the {scenario!r} data set)")  # fmt: skip

    def output_index(self, names: Sequence[str]) -> np.ndarray:
        """Columns of the network's outputs holding ``names``, in that order."""
        return np.array([self.output_names.index(c) for c in names], dtype=np.intp)

    def describe(self) -> dict[str, Any]:
        return {"path": str(self.path), "epoch": self.epoch,
                "scenario": self.metadata.get("scenario"),
                "created": self.info.get("created")}  # fmt: skip


#: where a network of each training scenario goes on the command line
BELONGS = {
    "torque": "the torque pipeline's network (the --checkpoint of torque)",
    "position": "the position network of nn+pid and nn+nn (their --checkpoint)",
    "pid": "the PID replacement of nn+nn (its --replacement)",
}


def _channels(names: Sequence[str]) -> str:
    """A channel list in short: ``4 channels (theta1, theta2, theta3, theta4)``, or the first
    and last three of a longer one."""
    names = list(names)
    shown = names if len(names) <= 6 else [*names[:3], "...", *names[-3:]]
    return f"{len(names)} channels ({', '.join(shown)})"


def as_loaded(net: LoadedNet | str | os.PathLike[str]) -> LoadedNet:
    return net if isinstance(net, LoadedNet) else LoadedNet.load(net)


def _keep_ids(keep: Any, n: int) -> np.ndarray:
    keep = np.asarray(keep)
    if keep.dtype == bool:
        if keep.shape != (n,):
            raise BipedError(f"boolean keep must have shape ({n},), got {keep.shape}")
        return np.flatnonzero(keep)
    return keep.astype(np.intp).reshape(-1)


def options_from(d: Any) -> Options:
    """The model Decisions of a recorded dict (a data set's ``options``); unknown keys are
    ignored, anything but a dict gives the defaults."""
    if not isinstance(d, dict):
        return Options()
    names = {f.name for f in fields(Options)}
    return Options(**{k: v for k, v in d.items() if k in names})


def body_from(d: Any) -> BodyParams:
    """The body of a recorded dict (a data set's ``body``); unknown keys are ignored, anything
    but a dict gives the defaults."""
    if not isinstance(d, dict):
        return BodyParams()
    names = {f.name for f in fields(BodyParams)}
    return BodyParams(**{k: float(v) for k, v in d.items() if k in names})


def feedback_function(net: LoadedNet) -> Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """``CPG.feedback`` with the data set's CPG parameters and options (defaults if absent)."""
    from biped_mj.control.cpg import CPG, CPGParams

    p = net.dataset_value("cpg_params")
    params = CPGParams.from_dict(p) if isinstance(p, dict) else CPGParams()
    return CPG(params, n=1, options=options_from(net.dataset_value("options"))).feedback


# ----------------------------------------------------------------------------- torque


class TorqueNN:
    """The torque network in closed loop at 100 Hz (pipeline ``"torque"``).

    Args:
        checkpoint: a checkpoint path / run directory or a :class:`LoadedNet` of a network
            trained on ``torque.h5``.
        configs: the configurations of the batch (their ``u0`` is an input).
    """

    control_dt = CONTROL_DT

    def __init__(self, checkpoint, configs: Sequence[Any]) -> None:
        self.net = as_loaded(checkpoint)
        self.net.require("the torque pipeline", TORQUE_INPUTS, TORQUES, "torque")
        self.n = len(configs)
        self.u0 = np.array([float(c.u0) for c in configs])
        self.ctrl = self.net.controller(self.n)
        self.feedback = feedback_function(self.net)
        self._in_idx = np.array([TORQUE_INPUTS.index(c) for c in self.net.input_names])
        self._out_idx = self.net.output_index(TORQUES)
        self.last_inputs: np.ndarray | None = None

    def inputs(self, obs) -> np.ndarray:
        """(k, Cin) physical inputs in the network's channel order, for the active rows."""
        return self._assemble(obs, self.u0)

    def _assemble(self, obs, u0: np.ndarray) -> np.ndarray:
        """The inputs of the rows of ``obs``, whose configurations have excitation ``u0``."""
        k = obs.q.shape[0]
        if u0.shape[0] != k:
            raise BipedError(f"got {k} observation rows for {u0.shape[0]} simulations")
        x = np.empty((k, len(TORQUE_INPUTS)))
        x[:, :12] = self.feedback(obs.theta, obs.omega[:, 2:], obs.fg_vertical)
        x[:, 12:16] = obs.theta
        x[:, 16:30] = obs.xd
        x[:, 30] = u0
        x[:, 31] = 1.0
        return x[:, self._in_idx]

    def __call__(self, obs) -> np.ndarray:
        x = self.inputs(obs)
        self.last_inputs = x
        return self.ctrl(x)[:, self._out_idx]

    def joins(self, other: Any) -> bool:
        """Whether ``other`` can share this controller's network steps
        (:meth:`call_together`): a torque pipeline of the same loaded network."""
        return type(other) is TorqueNN and other.net is self.net

    @staticmethod
    def call_together(ctrls: Sequence[TorqueNN], obs) -> np.ndarray:
        """``__call__`` of controllers that :meth:`joins` each other, on consecutive row blocks
        of ``obs`` (ctrls[0]'s rows first), as one batched network step (what a sweep's
        refills, each with its own controller, would otherwise pay once each;
        :func:`biped_mj.control.network.step_together` says which bits can move)."""
        from biped_mj.control.network import step_together

        first = ctrls[0]
        x = first._assemble(obs, np.concatenate([c.u0 for c in ctrls]))
        parts, r = [], 0
        for c in ctrls:
            c.last_inputs = x[r : r + c.n]
            parts.append(c.last_inputs)
            r += c.n
        outs = step_together([c.ctrl for c in ctrls], parts)
        return np.concatenate([o[:, first._out_idx] for o in outs])

    def select(self, keep) -> None:
        ids = _keep_ids(keep, self.n)
        self.ctrl.select(ids)
        self.u0 = self.u0[ids]
        self.n = len(ids)

    def snapshot(self, rows=None) -> dict[str, Any]:
        """The LSTM state and u0 of simulations ``rows`` (may repeat; default all)."""
        idx = slice(None) if rows is None else np.asarray(rows, dtype=np.intp)
        return {"ctrl": self.ctrl.snapshot(rows), "u0": self.u0[idx].copy()}

    def restore(self, state: dict[str, Any]) -> None:
        """Take a :meth:`snapshot`'s rows as this controller's simulations."""
        self.ctrl.restore(state["ctrl"])
        self.u0 = np.array(state["u0"], dtype=float)
        self.n = len(self.u0)


# ----------------------------------------------------------------------------- position


class PositionReference:
    """The position network run open loop: sample k = reference limb angles at k * 0.01 s.

    Keeps only the last three samples (k-1, k, k+1); :meth:`sample` steps the network as far
    as needed (one batched call per 100 Hz sample).
    """

    dt = CONTROL_DT

    def __init__(self, checkpoint, configs: Sequence[Any], mode: str = "linear") -> None:
        self.net = as_loaded(checkpoint)
        self.net.require("the position network", POSITION_INPUTS, ANGLES, "position")
        self.mode = mode
        self.n = len(configs)
        full = np.array([[float(c.u0), float(c.ramp_deg), 1.0] for c in configs]).reshape(-1, 3)
        self.x = full[:, [POSITION_INPUTS.index(c) for c in self.net.input_names]]
        self.ctrl = self.net.controller(self.n)
        self._out_idx = self.net.output_index(ANGLES)
        self._buf: dict[int, np.ndarray] = {}
        self.k_done = -1

    def sample(self, k: int) -> np.ndarray:
        """(n, 4) reference angles (rad) of sample ``k`` (k >= k_done - 2)."""
        if k < 0:
            raise BipedError(f"sample index must be >= 0, got {k}")
        while self.k_done < k:
            self.k_done += 1
            self._buf[self.k_done] = self.ctrl(self.x)[:, self._out_idx]
            self._buf.pop(self.k_done - 3, None)
        if k not in self._buf:
            raise BipedError(f"sample {k} is gone (the latest is {self.k_done})")
        return self._buf[k]

    def index(self, t: float) -> tuple[int, float]:
        """(k, frac) with t = (k + frac) dt, 0 <= frac < 1."""
        s = float(t) / self.dt
        k = max(0, math.floor(s + _SAMPLE_TOL))
        return k, min(max(s - k, 0.0), 1.0)

    def at(self, t: float, mode: str | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(theta_ref, theta_ref_dot), (n, 4) each, at time t (semantics of
        :class:`biped_mj.control.pid.ReferenceTrack`, read ``mode`` or the reference's own
        ``hold``/``linear``; see the module docstring)."""
        mode = mode or self.mode
        k, frac = self.index(t)
        if mode == "hold":
            cur = self.sample(k)
            if k == 0:
                return cur.copy(), np.zeros_like(cur)
            return cur.copy(), (cur - self._buf[k - 1]) / self.dt
        if mode != "linear":
            raise BipedError(f"reference mode must be 'hold' or 'linear', got {mode!r}")
        nxt = self.sample(k + 1)
        cur = self._buf[k]
        slope = (nxt - cur) / self.dt
        return cur + frac * self.dt * slope, slope

    def snapshot(self, rows=None) -> dict[str, Any]:
        """The network's LSTM state, inputs, kept samples and sample count of simulations
        ``rows`` (may repeat; default all)."""
        idx = slice(None) if rows is None else np.asarray(rows, dtype=np.intp)
        return {"ctrl": self.ctrl.snapshot(rows), "x": self.x[idx].copy(),
                "buf": {k: v[idx].copy() for k, v in self._buf.items()},
                "k_done": self.k_done}  # fmt: skip

    def restore(self, state: dict[str, Any]) -> None:
        """Take a :meth:`snapshot`'s rows as this reference's simulations."""
        self.ctrl.restore(state["ctrl"])
        self.x = np.array(state["x"], dtype=float)
        self._buf = {k: np.array(v) for k, v in state["buf"].items()}
        self.k_done = int(state["k_done"])
        self.n = len(self.x)

    def select(self, ids: np.ndarray) -> None:
        self.ctrl.select(ids)
        self.x = self.x[ids]
        self._buf = {k: v[ids] for k, v in self._buf.items()}
        self.n = len(ids)


class PositionNNPID(TrackingPID):
    """Position network (100 Hz, open loop) + PID at ``pid_settings["rate_hz"]`` (``"nn+pid"``).

    Args:
        checkpoint: the position network (path, run directory or :class:`LoadedNet`).
        configs: the batch's configurations (u0 and ramp_deg are the network's inputs).
        pid_settings: like :data:`biped_mj.control.pid.DEFAULT_PID` (kp, ki, kd, rate_hz,
            reference "hold"/"linear", sign_convention, torque_limit); missing keys default.
        body: the body whose thigh and shank inertias I1, I2 the PID uses (nominal masses, as
            in the PID data set); default: the data set's body recorded in the checkpoint,
            else :class:`~biped_mj.physics.params.BodyParams`.
    """

    def __init__(self, checkpoint, configs: Sequence[Any], pid_settings: dict | None = None,
                 body: BodyParams | None = None) -> None:  # fmt: skip
        settings = resolve_pid_settings(pid_settings)
        reference = PositionReference(checkpoint, configs, settings["reference"])
        body = body or body_from(reference.net.dataset_value("body"))
        super().__init__(reference, len(configs), body, settings)
        self.mode = settings["reference"]


class PositionNNNN:
    """Position network + PID-replacement network, both at 100 Hz (``"nn+nn"``).

    At control step k (t = k * 0.01 s) the replacement network reads [theta1..4 reference =
    position sample k, theta1..4 actual] and returns Tr1..Tr6.
    """

    control_dt = CONTROL_DT

    def __init__(self, position_checkpoint, replacement_checkpoint, configs: Sequence[Any]) -> None:
        self.reference = PositionReference(position_checkpoint, configs)
        self.net = as_loaded(replacement_checkpoint)
        self.net.require("the PID replacement", PID_INPUTS, TORQUES, "pid")
        self.n = len(configs)
        self.ctrl = self.net.controller(self.n)
        self._in_idx = np.array([PID_INPUTS.index(c) for c in self.net.input_names])
        self._out_idx = self.net.output_index(TORQUES)
        self.last_ref = np.zeros((self.n, 4))

    def __call__(self, obs) -> np.ndarray:
        k, _ = self.reference.index(obs.t)
        ref = self.reference.sample(k)
        self.last_ref = ref
        x = np.concatenate([ref, obs.theta], axis=1)[:, self._in_idx]
        return self.ctrl(x)[:, self._out_idx]

    def snapshot(self, rows=None) -> dict[str, Any]:
        """Both networks' state and the last reference of simulations ``rows`` (may repeat)."""
        idx = slice(None) if rows is None else np.asarray(rows, dtype=np.intp)
        return {"reference": self.reference.snapshot(rows), "ctrl": self.ctrl.snapshot(rows),
                "last_ref": self.last_ref[idx].copy()}  # fmt: skip

    def restore(self, state: dict[str, Any]) -> None:
        """Take a :meth:`snapshot`'s rows as this controller's simulations."""
        self.reference.restore(state["reference"])
        self.ctrl.restore(state["ctrl"])
        self.last_ref = np.array(state["last_ref"], dtype=float)
        self.n = len(self.last_ref)

    def select(self, keep) -> None:
        ids = _keep_ids(keep, self.n)
        self.reference.select(ids)
        self.ctrl.select(ids)
        self.last_ref = self.last_ref[ids]
        self.n = len(ids)


# ----------------------------------------------------------------------------- factories


def make_factory(pipeline: str, checkpoint, replacement=None, pid: dict | None = None,
                 body: BodyParams | None = None) -> Callable[[list], Any]:  # fmt: skip
    """``configs -> controller`` for :func:`biped_mj.experiments.grid.run_grid`.

    Args:
        pipeline: ``"torque"``, ``"nn+pid"`` or ``"nn+nn"``.
        checkpoint: the torque network (``torque``) or the position network (``nn+*``): a
            checkpoint file, a run directory (:func:`resolve_checkpoint`), a shipped network's
            name (``position``) or a :class:`LoadedNet`.
        replacement: the PID-replacement network (``nn+nn`` only).
        pid: PID settings for ``nn+pid``; default: those of the position network's selection
            record (:func:`recorded_pid`), else :data:`biped_mj.control.pid.DEFAULT_PID`.
        body: body for the PID's inertias (``nn+pid``).

    The networks are loaded once, here; the factory carries a JSON-able ``description``
    (used by the grid runner's resume check).
    """
    if pipeline not in PIPELINES:
        raise BipedError(f"pipeline must be one of {PIPELINES}, got {pipeline!r}")
    net = as_loaded(checkpoint)
    desc: dict[str, Any] = {"controller": pipeline, "checkpoint": net.describe()}
    if pipeline == "torque":
        if replacement is not None:
            raise BipedError("the torque pipeline takes no replacement network")
        net.require("the torque pipeline", TORQUE_INPUTS, TORQUES, "torque")

        def make(configs):
            return TorqueNN(net, configs)

    elif pipeline == "nn+pid":
        if replacement is not None:
            raise BipedError("the nn+pid pipeline takes no replacement network (nn+nn does)")
        if pid is None and (rec := recorded_pid(net.path)) is not None:
            pid = rec[1]  # the PID this network was selected with
            desc["pid_source"] = str(rec[0])
        settings = resolve_pid_settings(pid)
        net.require("the position network", POSITION_INPUTS, ANGLES, "position")
        desc["pid"] = settings

        def make(configs):
            return PositionNNPID(net, configs, settings, body)

    else:
        if replacement is None:
            raise BipedError("the nn+nn pipeline needs a replacement network (--replacement)")
        net.require("the position network", POSITION_INPUTS, ANGLES, "position")
        rep = as_loaded(replacement)
        rep.require("the PID replacement", PID_INPUTS, TORQUES, "pid")
        desc["replacement"] = rep.describe()

        def make(configs):
            return PositionNNNN(net, rep, configs)

    make.description = desc  # type: ignore[attr-defined]
    return make


__all__ = [
    "recorded_pid",
    "selection_record",
    "PIPELINES",
    "LoadedNet",
    "PositionNNNN",
    "PositionNNPID",
    "PositionReference",
    "TorqueNN",
    "body_from",
    "feedback_function",
    "make_factory",
    "options_from",
    "resolve_checkpoint",
]
