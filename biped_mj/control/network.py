"""Closed-loop use of a trained network: one call per control step for a batch of simulations.

:class:`NetworkController` takes inputs in **physical units**, scales them with the
checkpoint's input scaling, runs one step of the network (recurrent state kept between
calls, never reset mid-episode) and returns outputs in physical units.

Scaling dicts (``metadata["scaling_in"]``, ``metadata["scaling_out"]``) are those of
:meth:`biped_mj.learning.scaling.MinMaxScaling.to_dict`, at least ``{"min": [...], "max": [...],
"names": [...]}`` with one entry per channel; a channel is mapped linearly from
``[min, max]`` to ``[-0.5, 0.5]`` (:func:`apply_scaling`), except zero-range channels
(``max == min``), which pass through unchanged. :func:`invert_scaling` is the inverse map.
The arithmetic is :class:`~biped_mj.learning.scaling.MinMaxScaling`'s, so the controller scales
bit for bit like the data sets the network was trained on.

**Threads.** A control step is one tiny batched step (an LSTM of 50 on at most a few thousand
rows), which torch's intra-op thread pool makes slower, not faster: its workers spin between
calls and take the cores from MuJoCo's step loop. Measured here (2 cores with another job
running; the three shipped networks; batches of 1-1240): one thread is 1.5-90x faster per call
than two, and the outputs are the same bits. So a controller runs its steps on
:data:`INFERENCE_THREADS` intra-op threads (``threads=`` to change it), setting torch's
process-wide count only for the call and restoring it after, so that training in the same
process keeps its own.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import torch

from biped_mj.errors import BipedError
from biped_mj.learning.nets import NetConfig, SequenceNet, State, build
from biped_mj.learning.scaling import MinMaxScaling
from biped_mj.learning.training import load_checkpoint

#: torch intra-op threads of a control step (see the module docstring)
INFERENCE_THREADS = 1


@contextmanager
def intra_op_threads(n: int | None) -> Iterator[None]:
    """Run the body on ``n`` torch intra-op threads (None: as they are), then restore the
    process's count."""
    before = torch.get_num_threads()
    if n is None or n == before:
        yield
        return
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _scaling(scaling: dict[str, Any], n: int, what: str) -> MinMaxScaling:
    """The :class:`~biped_mj.learning.scaling.MinMaxScaling` of a scaling dict, checked for ``n``
    channels."""
    s = MinMaxScaling.from_dict(scaling)
    if s.n_channels != n:
        raise BipedError(f"{what} scaling has {s.n_channels} channels, the network {n}")
    return s


def apply_scaling(x: np.ndarray, scaling: dict[str, Any]) -> np.ndarray:
    """Map each channel (last axis) from ``[min, max]`` to ``[-0.5, 0.5]``; zero-range
    channels pass through unchanged (:meth:`biped_mj.learning.scaling.MinMaxScaling.transform`)."""
    x = np.asarray(x, dtype=np.float64)
    return MinMaxScaling.from_dict(scaling).transform(x)


def invert_scaling(y: np.ndarray, scaling: dict[str, Any]) -> np.ndarray:
    """Inverse of :func:`apply_scaling`: ``[-0.5, 0.5] -> [min, max]`` per channel."""
    y = np.asarray(y, dtype=np.float64)
    return MinMaxScaling.from_dict(scaling).inverse(y)


class NetworkController:
    """A trained network stepping a batch of simulations, in physical units.

    Build it from a checkpoint path, ``NetworkController("run/ckpt_epoch000100.pt")`` (or
    :meth:`from_checkpoint`), or from a network and its metadata,
    ``NetworkController(net, metadata)``. ``metadata`` must hold ``"scaling_in"`` and
    ``"scaling_out"`` (see the module docstring): a network trained by biped-mj works in scaled
    units, so a missing scaling is a :class:`~biped_mj.errors.BipedError` naming the checkpoint,
    unless ``unscaled=True`` says the network takes and gives physical units (then a missing
    scaling means none on that side).

    Use::

        ctrl.reset(n)            # zero state for n simulations
        u = ctrl(obs)            # obs (n, Cin) physical -> u (n, Cout) physical, per step
        ctrl.select(alive_ids)   # drop failed simulations, keep the others' state

    ``ctrl(obs, ids=...)`` steps only the rows ``ids`` of the batch (``obs`` then has
    ``len(ids)`` rows) and leaves the other rows' state as it was. ``threads``: torch
    intra-op threads of a step (None: the process's count; see the module docstring).
    """

    def __init__(
        self,
        net: SequenceNet | str | os.PathLike[str],
        metadata: dict[str, Any] | None = None,
        device: str | torch.device = "cpu",
        *,
        unscaled: bool = False,
        threads: int | None = INFERENCE_THREADS,
    ) -> None:
        if threads is not None and (not isinstance(threads, int) or threads < 1):
            raise BipedError(f"threads must be a positive integer or None, got {threads!r}")
        self.threads = threads
        if isinstance(net, str | os.PathLike):
            ckpt = load_checkpoint(net)
            model = build(NetConfig.from_dict(ckpt["net_config"]))
            model.load_state_dict(ckpt["model_state"])
            if metadata is None:
                metadata = ckpt.get("metadata") or {}
            self.checkpoint_path: str | None = os.fspath(net)
        else:
            model = net
            self.checkpoint_path = None
        self.device = torch.device(device)
        self.net: SequenceNet = model.to(self.device).eval()
        self.net_config: NetConfig = model.config
        self.metadata: dict[str, Any] = dict(metadata or {})
        self.n_in, self.n_out = self.net_config.n_in, self.net_config.n_out
        s_in, s_out = self.metadata.get("scaling_in"), self.metadata.get("scaling_out")
        absent = [k for k, v in (("scaling_in", s_in), ("scaling_out", s_out)) if v is None]
        if absent and not unscaled:
            where = f"checkpoint {self.checkpoint_path}" if self.checkpoint_path else (
                "the network's metadata")  # fmt: skip
            raise BipedError(f"{where} has no {' or '.join(absent)}: the network would run on "
                             "unscaled inputs and outputs (pass unscaled=True if it works in "
                             "physical units)")  # fmt: skip
        self.scaling_in: MinMaxScaling | None = (
            None if s_in is None else _scaling(s_in, self.n_in, "input")
        )
        self.scaling_out: MinMaxScaling | None = (
            None if s_out is None else _scaling(s_out, self.n_out, "output")
        )
        self.state: State | None = None
        self.n = 0

    @classmethod
    def from_checkpoint(
        cls, path: str | os.PathLike[str], device: str | torch.device = "cpu"
    ) -> NetworkController:
        """Controller of a checkpoint written by
        :func:`biped_mj.learning.training.save_checkpoint`."""
        return cls(path, None, device)

    @property
    def input_names(self) -> list[str] | None:
        """Input channel names from the input scaling, when known."""
        return None if self.scaling_in is None else list(self.scaling_in.names)

    @property
    def output_names(self) -> list[str] | None:
        """Output channel names from the output scaling, when known."""
        return None if self.scaling_out is None else list(self.scaling_out.names)

    def reset(self, n: int) -> None:
        """Zero the recurrent state for ``n`` simulations."""
        if n < 1:
            raise BipedError(f"n must be positive, got {n!r}")
        self.n = int(n)
        self.state = self.net.initial_state(self.n, device=self.device)

    def select(self, ids: Any) -> None:
        """Keep only the simulations ``ids`` (indices into the current batch, in the order
        given), with their recurrent state; e.g. to drop those that fell."""
        idx = self._index(ids)
        if self.state is None:
            raise RuntimeError("select() before reset()")
        self.state = tuple((h[:, idx], c[:, idx]) for h, c in self.state)
        self.n = int(idx.numel())

    def snapshot(self, rows: Any = None) -> dict[str, Any]:
        """Copies of the recurrent state (per layer: LSTM hidden h and cell c, each
        (layers, k, hidden)) of simulations ``rows`` (indices, may repeat; default all)."""
        if self.state is None:
            raise RuntimeError("snapshot() before reset()")
        if rows is None:
            state = tuple((h.clone(), c.clone()) for h, c in self.state)
            return {"state": state, "n": self.n}
        idx = torch.as_tensor(np.asarray(rows, dtype=np.int64).reshape(-1)).to(self.device)
        state = tuple((h[:, idx].clone(), c[:, idx].clone()) for h, c in self.state)
        return {"state": state, "n": int(idx.numel())}

    def restore(self, state: dict[str, Any]) -> None:
        """Take a :meth:`snapshot`'s rows as this controller's simulations."""
        self.state = tuple((h.clone(), c.clone()) for h, c in state["state"])
        self.n = int(state["n"])

    def _index(self, ids: Any) -> torch.Tensor:
        ids = np.asarray(ids)
        if ids.dtype == bool:  # a keep-mask, as simulate() passes
            if ids.shape != (self.n,):
                raise BipedError(f"a boolean mask must have shape ({self.n},), got {ids.shape}")
            ids = np.flatnonzero(ids)
        idx = torch.as_tensor(ids.astype(np.int64).reshape(-1))
        if idx.numel() and (int(idx.min()) < 0 or int(idx.max()) >= self.n):
            raise BipedError(f"ids {np.asarray(ids).tolist()} out of range for a batch of {self.n}")
        return idx.to(self.device)

    @torch.no_grad()
    def __call__(self, inputs: np.ndarray, ids: Any = None) -> np.ndarray:
        """One control step.

        Args:
            inputs: ``(n, Cin)`` in physical units (``(Cin,)`` is taken as ``n = 1``).
            ids: optional indices of the batch rows these inputs belong to; only those rows'
                state advances.

        Returns:
            ``(n, Cout)`` outputs in physical units (float64).
        """
        x = np.asarray(inputs, dtype=np.float64)
        squeeze = x.ndim == 1
        x = self._checked(x[None] if squeeze else x)
        with intra_op_threads(self.threads):
            y = self._step(self._tensor(x), ids, x.shape[0])
        out = self._physical(y)
        return out[0] if squeeze else out

    def _checked(self, x: np.ndarray) -> np.ndarray:
        """``x`` (k, Cin) checked against the network, the state reset to k rows if none."""
        if x.ndim != 2 or x.shape[1] != self.n_in:
            raise BipedError(f"expected inputs of shape (n, {self.n_in}), got {x.shape}")
        if self.state is None:
            self.reset(x.shape[0])
        return x

    def _tensor(self, x: np.ndarray) -> torch.Tensor:
        """Physical inputs (k, Cin) as the network's scaled float32 tensor."""
        if self.scaling_in is not None:
            x = self.scaling_in.transform(x)
        return torch.as_tensor(x, dtype=torch.float32, device=self.device)

    def _physical(self, y: torch.Tensor) -> np.ndarray:
        """The network's outputs (k, Cout) in physical units (float64)."""
        out = y.double().cpu().numpy()
        return out if self.scaling_out is None else self.scaling_out.inverse(out)

    def _step(self, xt: torch.Tensor, ids: Any, rows: int) -> torch.Tensor:
        """The network's step for the rows ``ids`` (None: all), advancing their state."""
        assert self.state is not None
        if ids is None:
            if rows != self.n:
                raise BipedError(f"got {rows} input rows for {self.n} simulations")
            y, self.state = self.net.step(xt, self.state)
        else:
            idx = self._index(ids)
            if rows != idx.numel():
                raise BipedError(f"got {rows} input rows for {idx.numel()} ids")
            sub = tuple((h[:, idx], c[:, idx]) for h, c in self.state)
            y, new = self.net.step(xt, sub)
            state = []
            for (h, c), (hn, cn) in zip(self.state, new, strict=True):
                h, c = h.clone(), c.clone()
                h[:, idx], c[:, idx] = hn, cn
                state.append((h, c))
            self.state = tuple(state)
        return y


@torch.no_grad()
def step_together(ctrls: list[NetworkController], inputs: list[np.ndarray]) -> list[np.ndarray]:
    """One control step of several controllers of the same network (and scalings) as one
    batched step.

    ``inputs[i]`` (k_i, Cin) are controller i's physical inputs; returns each controller's
    (k_i, Cout) outputs, and each advances its own state, as ``[c(x) for c, x in zip(ctrls,
    inputs)]`` does. The rows are computed in one batch of sum(k_i) rows: with MKL's
    reproducible mode a row's bits are the same in every batch of two rows or more
    (docs/architecture.md, "Determinism"), so only a controller of one row can differ from
    its own call, in the last bits (a lone row takes MKL's matrix-vector path).
    """
    if len(ctrls) != len(inputs) or not ctrls:
        raise BipedError(f"got {len(ctrls)} controllers and {len(inputs)} inputs")
    first = ctrls[0]
    if any(c.net is not first.net for c in ctrls):
        raise BipedError("step_together: the controllers must share one network")
    xs = [c._checked(np.asarray(x, dtype=np.float64))
          for c, x in zip(ctrls, inputs, strict=True)]
    for c, x in zip(ctrls, xs, strict=True):
        if x.shape[0] != c.n:
            raise BipedError(f"got {x.shape[0]} input rows for {c.n} simulations")
    layers = len(first.state)
    state = tuple((torch.cat([c.state[i][0] for c in ctrls], 1),
                   torch.cat([c.state[i][1] for c in ctrls], 1)) for i in range(layers))
    with intra_op_threads(first.threads):
        y, new = first.net.step(first._tensor(np.concatenate(xs)), state)
    out = first._physical(y)
    res, r = [], 0
    for c in ctrls:
        a, b = r, r + c.n
        c.state = tuple((h[:, a:b], cc[:, a:b]) for h, cc in new)
        res.append(out[a:b])
        r = b
    return res

