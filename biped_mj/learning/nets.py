"""Recurrent (LSTM) and feed-forward torque-control networks of Catalbas & Morgul.

The paper's *hybrid network* is one or more LSTM layers followed by a linear regression
layer on ``[y; 1]`` (eq. 14, ``o[t] = W_fnn [y[t]; 1]``, i.e. a :class:`torch.nn.Linear`
with bias). Table 3 compares five torque-control architectures and Table 4 an ablation with
fully feed-forward ``tanh`` networks; :func:`architecture` builds all of them by name:

======  ==========================================  =========================
name    layers                                      weights (n_in=32, n_out=6)
======  ==========================================  =========================
c1      LSTM(50) + regression (the paper's choice)  17,106
c2      LSTM(50) - LSTM(50) + regression            37,506
c3      LSTM(50) - tanh(10) - LSTM(50) + regression 30,016
c4      LSTM(50) - tanh(100) - LSTM(50) + regr.     52,606
c5      LSTM(150) + regression                      111,306
ffn3    tanh(83) x 3 + linear output                17,187
ffn5    tanh(60) x 5 + linear output                16,986
======  ==========================================  =========================

"Weights" are all trainable parameters of the PyTorch module (:func:`count_parameters`).
PyTorch's LSTM has two bias vectors per layer (``b_ih`` and ``b_hh``, ``8 H`` numbers),
where MATLAB's ``lstmLayer`` has one (``4 H``); the duplicated bias is redundant
(only the sum matters) and is counted here. The ``ffn*`` networks use equal hidden widths
chosen so that their count is as close as possible to ``c1``'s for the same ``n_in``,
``n_out`` (:func:`ffn_width`), so the widths depend on the channel counts.

Dropout (Remark 1 of the paper: 0.1 or 0.2) is applied to the output of every LSTM layer,
only in training mode.

Every network's ``forward`` takes batch-first inputs ``(B, T, n_in)`` and an optional
recurrent state and returns ``(outputs (B, T, n_out), new_state)``. The state is a tuple
with one ``(h, c)`` pair per LSTM layer, each of shape ``(1, B, H)``; feed-forward networks
have the empty state ``()``. :meth:`SequenceNet.step` advances one control step
``(B, n_in) -> (B, n_out)``; on the CPU, running it step by step gives bit-for-bit the same
numbers as one sequence forward (the LSTM carries its state through a whole episode and is
never reset mid-rollout).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import torch
from torch import nn

NetKind = Literal["lstm", "ffn"]
LayerSpec = tuple[str, int]
State = tuple[tuple[torch.Tensor, torch.Tensor], ...]

from biped_mj.learning.names import (  # noqa: E402
    ARCHITECTURE_NAMES,
    INITIAL_STATES,
    INITS,
    LAYER_TYPES,
)


@dataclass
class NetConfig:
    """Description of a network, enough to rebuild it (stored in every checkpoint).

    Attributes:
        kind: ``"lstm"`` (recurrent, at least one LSTM layer) or ``"ffn"`` (tanh layers only).
        n_in: number of input channels.
        n_out: number of output channels (the regression layer's size).
        layers: hidden layers in order, each ``(type, size)`` with type ``"lstm"`` or
            ``"tanh"`` (a fully connected layer with tanh activation), e.g.
            ``[("lstm", 50)]`` or ``[("lstm", 50), ("tanh", 10), ("lstm", 50)]``.
        dropout: dropout probability applied to every LSTM layer's output in training mode.
        init: weight initialisation. ``"pytorch"``: PyTorch's defaults (uniform +-1/sqrt(fan)
            everywhere). ``"matlab"``: the defaults of MATLAB's Deep Learning Toolbox, which the
            paper used: Glorot-uniform input and fully connected weights, orthogonal recurrent
            weights, the LSTM forget-gate bias at 1 and every other bias at 0 (see
            :func:`init_matlab`).
        initial: the recurrent state every sequence starts from. ``"zero"`` (the paper's and
            MATLAB's): h = c = 0. ``"learned"``: one trainable (h0, c0) per LSTM layer, shared
            by all sequences, trained with the weights (not L2-penalised) and used at run time
            too. Every pattern starts from the same robot state, so one learned state can
            match the first samples, which a zero state fits badly (the start-up transient of
            the torque network, docs/results.md).
    """

    kind: NetKind
    n_in: int
    n_out: int
    layers: list[LayerSpec] = field(default_factory=list)
    dropout: float = 0.0
    init: str = "pytorch"
    initial: str = "zero"

    def __post_init__(self) -> None:
        self.layers = [(str(t), int(n)) for t, n in self.layers]
        if self.kind not in ("lstm", "ffn"):
            raise ValueError(f"unknown network kind {self.kind!r} (expected 'lstm' or 'ffn')")
        for name in ("n_in", "n_out"):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
            setattr(self, name, int(value))
        if not self.layers:
            raise ValueError("layers must name at least one hidden layer, got []")
        for layer_type, size in self.layers:
            if layer_type not in LAYER_TYPES:
                raise ValueError(
                    f"unknown layer type {layer_type!r} (expected one of {LAYER_TYPES})"
                )
            if size < 1:
                raise ValueError(f"layer size must be positive, got {size!r} for {layer_type!r}")
        types = {t for t, _ in self.layers}
        if self.kind == "lstm" and "lstm" not in types:
            raise ValueError(f"kind 'lstm' needs at least one LSTM layer, got {self.layers!r}")
        if self.kind == "ffn" and "lstm" in types:
            raise ValueError(f"kind 'ffn' cannot have LSTM layers, got {self.layers!r}")
        if not 0.0 <= float(self.dropout) < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {self.dropout!r}")
        self.dropout = float(self.dropout)
        if self.init not in INITS:
            raise ValueError(f"unknown init {self.init!r} (expected one of {INITS})")
        if self.initial not in INITIAL_STATES:
            raise ValueError(
                f"unknown initial state {self.initial!r} (expected one of {INITIAL_STATES})"
            )
        if self.initial == "learned" and self.kind != "lstm":
            raise ValueError("a learned initial state needs an LSTM layer")

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python form (lists, str, int, float) for checkpoints and JSON."""
        return {
            "kind": self.kind,
            "n_in": self.n_in,
            "n_out": self.n_out,
            "layers": [[t, n] for t, n in self.layers],
            "dropout": self.dropout,
            "init": self.init,
            "initial": self.initial,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> NetConfig:
        """Inverse of :meth:`to_dict`."""
        return cls(
            kind=d["kind"],
            n_in=d["n_in"],
            n_out=d["n_out"],
            layers=[(t, n) for t, n in d["layers"]],
            dropout=d.get("dropout", 0.0),
            init=d.get("init", "pytorch"),
            initial=d.get("initial", "zero"),
        )


def _lstm_params(n_in: int, hidden: int) -> int:
    """Trainable parameters of one PyTorch LSTM layer (two bias vectors)."""
    return 4 * hidden * (n_in + hidden) + 8 * hidden


def _linear_params(n_in: int, n_out: int) -> int:
    return n_in * n_out + n_out


def count_weights(config: NetConfig) -> int:
    """Number of trainable parameters of ``build(config)``, computed from the config."""
    total = 0
    width = config.n_in
    for layer_type, size in config.layers:
        total += _lstm_params(width, size) if layer_type == "lstm" else _linear_params(width, size)
        width = size
    return total + _linear_params(width, config.n_out)


def count_parameters(module: nn.Module) -> int:
    """Number of trainable parameters of a module."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)


def ffn_width(n_hidden_layers: int, target: int, n_in: int, n_out: int) -> int:
    """Hidden width h of a ``tanh(h) x n_hidden_layers`` network whose weight count is nearest
    ``target`` (ties go to the smaller width)."""
    if n_hidden_layers < 1:
        raise ValueError(f"n_hidden_layers must be positive, got {n_hidden_layers!r}")

    def count(h: int) -> int:
        return count_weights(NetConfig("ffn", n_in, n_out, [("tanh", h)] * n_hidden_layers))

    # count(h) is increasing in h: solve the quadratic roughly, then check the neighbours.
    k = n_hidden_layers - 1
    a, b = k, n_in + n_out + 1 + k
    c = n_out - target
    guess = (-b + math.sqrt(b * b - 4 * a * c)) / (2 * a) if a else -c / b
    candidates = range(max(1, int(guess) - 2), max(1, int(guess)) + 3)
    return min(candidates, key=lambda h: (abs(count(h) - target), h))


def architecture(name: str, n_in: int, n_out: int, dropout: float = 0.0) -> NetConfig:
    """The paper's networks by name (see the module docstring's table).

    Args:
        name: one of ``c1`` ... ``c5`` (Table 3) or ``ffn3``, ``ffn5`` (Table 4).
        n_in: input channels.
        n_out: output channels.
        dropout: LSTM-output dropout (ignored by ``ffn*``, which have no LSTM layer).

    Raises:
        ValueError: for an unknown name.
    """
    if name not in ARCHITECTURES:
        raise ValueError(f"unknown architecture {name!r} (expected one of {ARCHITECTURE_NAMES})")
    return ARCHITECTURES[name](n_in, n_out, dropout)


def _ffn(n_hidden_layers: int, n_in: int, n_out: int) -> NetConfig:
    target = count_weights(NetConfig("lstm", n_in, n_out, [("lstm", 50)]))
    h = ffn_width(n_hidden_layers, target, n_in, n_out)
    return NetConfig("ffn", n_in, n_out, [("tanh", h)] * n_hidden_layers)


#: Builders ``(n_in, n_out, dropout) -> NetConfig`` of the paper's networks.
ARCHITECTURES: dict[str, Any] = {
    "c1": lambda i, o, d=0.0: NetConfig("lstm", i, o, [("lstm", 50)], d),
    "c2": lambda i, o, d=0.0: NetConfig("lstm", i, o, [("lstm", 50), ("lstm", 50)], d),
    "c3": lambda i, o, d=0.0: NetConfig(
        "lstm", i, o, [("lstm", 50), ("tanh", 10), ("lstm", 50)], d
    ),
    "c4": lambda i, o, d=0.0: NetConfig(
        "lstm", i, o, [("lstm", 50), ("tanh", 100), ("lstm", 50)], d
    ),
    "c5": lambda i, o, d=0.0: NetConfig("lstm", i, o, [("lstm", 150)], d),
    "ffn3": lambda i, o, d=0.0: _ffn(3, i, o),
    "ffn5": lambda i, o, d=0.0: _ffn(5, i, o),
}


class TimeLinear(nn.Linear):
    """:class:`torch.nn.Linear` applied at every time step of ``(B, T, n_in)`` inputs.

    It computes one ``(B, n_in) x (n_in, n_out)`` product per time step (a batched matmul
    over ``T``) instead of one ``(B T, n_in)`` product: the matrix-multiply kernel then
    depends on ``B`` only, not on ``T``, so a one-step call gives the same bits as the
    corresponding step of a whole sequence (a flattened ``F.linear`` does not: MKL picks
    kernels by the row count, and the last bits differ). Parameters and initialisation are
    those of :class:`torch.nn.Linear`.
    """

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(B, T, n_in) -> (B, T, n_out)``."""
        t = x.shape[1]
        y = torch.bmm(x.transpose(0, 1), self.weight.t().expand(t, -1, -1))
        return y.transpose(0, 1) + self.bias


class _TanhLayer(nn.Module):
    """Fully connected layer with tanh activation, applied at every time step."""

    def __init__(self, n_in: int, n_out: int) -> None:
        super().__init__()
        self.linear = TimeLinear(n_in, n_out)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.linear(x))


def _run_lstm(
    layer: nn.LSTM, x: torch.Tensor, hc: tuple[torch.Tensor, torch.Tensor] | None
) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
    """Run one LSTM layer on ``(B, T, I)``; see the single-sequence workaround below.

    On the CPU (PyTorch 2.13, MKL), a *single* sequence (``B == 1``) through an LSTM whose
    input size equals its hidden size (the second layer of ``c2``) comes out a few ulp
    different from the same sequence fed one step at a time, while every other shape
    tested (B in 1..199, input and hidden sizes 3..150) agrees bit for bit. Such a
    sequence is therefore run as a batch of two copies and the first is kept: the copy
    does not change the result (rows of a batch do not interact), nor the gradients.
    """
    if x.shape[0] == 1 and x.is_cpu and layer.input_size == layer.hidden_size:
        x2 = torch.cat([x, x])
        hc2 = None if hc is None else (torch.cat([hc[0], hc[0]], 1), torch.cat([hc[1], hc[1]], 1))
        y, (h, c) = layer(x2, hc2)
        return y[:1], (h[:, :1], c[:, :1])
    y, new_hc = layer(x, hc)
    return y, new_hc


class SequenceNet(nn.Module):
    """Hidden layers (LSTM and/or tanh) then a linear regression layer with bias (eq. 14).

    Build it with :func:`build`. ``forward(x, state)`` maps ``(B, T, n_in)`` to
    ``((B, T, n_out), new_state)``; ``state=None`` means zero initial state.
    """

    def __init__(self, config: NetConfig) -> None:
        super().__init__()
        self.config = config
        hidden: list[nn.Module] = []
        width = config.n_in
        for layer_type, size in config.layers:
            if layer_type == "lstm":
                hidden.append(nn.LSTM(width, size, batch_first=True))
            else:
                hidden.append(_TanhLayer(width, size))
            width = size
        self.hidden = nn.ModuleList(hidden)
        self.dropout = nn.Dropout(config.dropout) if config.dropout > 0 else nn.Identity()
        self.regression = TimeLinear(width, config.n_out)
        if config.initial == "learned":
            # named without "weight": the L2 term leaves them alone (weight_parameters)
            self.initial_h = nn.ParameterList(
                nn.Parameter(torch.zeros(1, 1, h)) for h in self.lstm_sizes
            )
            self.initial_c = nn.ParameterList(
                nn.Parameter(torch.zeros(1, 1, h)) for h in self.lstm_sizes
            )

    def _learned_state(self, batch_size: int) -> State:
        """The learned (h0, c0) per LSTM layer, expanded to ``(1, batch_size, H)`` (with
        gradients, for training)."""
        return tuple(
            (h.expand(1, batch_size, -1).contiguous(), c.expand(1, batch_size, -1).contiguous())
            for h, c in zip(self.initial_h, self.initial_c, strict=True)
        )

    @property
    def lstm_sizes(self) -> list[int]:
        """Hidden sizes of the LSTM layers, in order (empty for a feed-forward net)."""
        return [m.hidden_size for m in self.hidden if isinstance(m, nn.LSTM)]

    def initial_state(
        self,
        batch_size: int,
        device: torch.device | str | None = None,
        dtype: torch.dtype = torch.float32,
    ) -> State:
        """The recurrent state ``batch_size`` sequences start from (copies, no gradient):
        zeros, or the learned one (``NetConfig.initial``)."""
        if self.config.initial == "learned":
            return tuple(
                tuple(p.detach().to(device, dtype).expand(1, batch_size, -1).clone() for p in hc)
                for hc in zip(self.initial_h, self.initial_c, strict=True)
            )
        return tuple(
            (
                torch.zeros(1, batch_size, h, device=device, dtype=dtype),
                torch.zeros(1, batch_size, h, device=device, dtype=dtype),
            )
            for h in self.lstm_sizes
        )

    def forward(self, x: torch.Tensor, state: State | None = None) -> tuple[torch.Tensor, State]:
        """Run a batch of sequences.

        Args:
            x: inputs ``(B, T, n_in)``.
            state: per-LSTM-layer ``(h, c)`` pairs of shape ``(1, B, H)``, or None for the
                initial state (zeros, or the learned one).

        Returns:
            ``(outputs (B, T, n_out), new_state)``.
        """
        if x.dim() != 3 or x.shape[-1] != self.config.n_in:
            raise ValueError(
                f"expected inputs of shape (B, T, {self.config.n_in}), got {tuple(x.shape)}"
            )
        n_lstm = len(self.lstm_sizes)
        if state is not None and len(state) != n_lstm:
            raise ValueError(f"state has {len(state)} layer(s), the network has {n_lstm}")
        if state is None and self.config.initial == "learned":
            state = self._learned_state(x.shape[0])
        new_state: list[tuple[torch.Tensor, torch.Tensor]] = []
        k = 0
        for layer in self.hidden:
            if isinstance(layer, nn.LSTM):
                x, hc = _run_lstm(layer, x, None if state is None else state[k])
                x = self.dropout(x)
                new_state.append(hc)
                k += 1
            else:
                x = layer(x)
        return self.regression(x), tuple(new_state)

    def step(self, x: torch.Tensor, state: State | None = None) -> tuple[torch.Tensor, State]:
        """One control step: inputs ``(B, n_in)`` -> ``(outputs (B, n_out), new_state)``.

        Identical (bit for bit on the CPU) to the corresponding time step of :meth:`forward`
        on the whole sequence when the state is carried from call to call.
        """
        if x.dim() != 2:
            raise ValueError(
                f"expected inputs of shape (B, {self.config.n_in}), got {tuple(x.shape)}"
            )
        y, new_state = self.forward(x.unsqueeze(1), state)
        return y.squeeze(1), new_state


def build(config: NetConfig) -> SequenceNet:
    """The network described by ``config``, initialised as ``config.init`` says (seed torch
    first for a reproducible one)."""
    net = SequenceNet(config)
    if config.init == "matlab":
        init_matlab(net)
    return net


def _glorot_(w: torch.Tensor, fan_in: int, fan_out: int) -> None:
    bound = math.sqrt(6.0 / (fan_in + fan_out))
    with torch.no_grad():
        w.uniform_(-bound, bound)


def init_matlab(net: nn.Module) -> None:
    """Re-initialise in place with MATLAB's defaults (``lstmLayer``, ``fullyConnectedLayer``).

    LSTM (gate rows i, f, g, o in PyTorch's order): input weights (4H x in) Glorot-uniform with
    fan-in = in and fan-out = 4H; recurrent weights (4H x H) orthogonal (Q of the QR of a normal
    matrix); ``unit-forget-gate`` bias: 1 for the forget gate, 0 elsewhere (PyTorch's two bias
    vectors sum, so the hidden-hidden one is 0). Fully connected (tanh and regression) layers:
    Glorot-uniform weights, zero biases. Draws from torch's global generator.
    """
    for m in net.modules():
        if isinstance(m, nn.LSTM):
            h = m.hidden_size
            for k in range(m.num_layers):
                w_ih = getattr(m, f"weight_ih_l{k}")
                _glorot_(w_ih, w_ih.shape[1], 4 * h)
                nn.init.orthogonal_(getattr(m, f"weight_hh_l{k}"))
                with torch.no_grad():
                    b = getattr(m, f"bias_ih_l{k}")
                    b.zero_()
                    b[h : 2 * h] = 1.0
                    getattr(m, f"bias_hh_l{k}").zero_()
        elif isinstance(m, nn.Linear):
            _glorot_(m.weight, m.in_features, m.out_features)
            with torch.no_grad():
                if m.bias is not None:
                    m.bias.zero_()


def weight_parameters(module: nn.Module) -> list[nn.Parameter]:
    """The weight matrices (not the biases) of a network: those the L2 term penalises."""
    return [
        p
        for name, p in module.named_parameters()
        if p.requires_grad and "weight" in name.rsplit(".", 1)[-1]
    ]
