"""Taga's central pattern generator: 12 Matsuoka neurons, their feedback and the joint torques.

Equations (docs/model.md, "The CPG"), for neurons i = 1..12::

    tau_i  u_i' = -u_i + sum_j w_ij y_j - beta v_i + u0 + Feed_i
    tau'_i v_i' = -v_i + y_i,        y_i = max(0, u_i)

Neurons 1-4 drive the hips (1, 2 right flexor/extensor; 3, 4 left), 5-8 the knees (5, 6 right;
7, 8 left), 9-12 the ankles (9, 10 right; 11, 12 left). Arrays here use 0-based indices, so
neuron i is column i - 1. Torques (N m)::

    Tr1 = p_he y2 - p_hf y1      Tr2 = p_he y4 - p_hf y3
    Tr3 = p_ke y6 - p_kf y5      Tr4 = p_ke y8 - p_kf y7
    Tr5 = (p_ae y10 - p_af y9) gate(Fg2)      Tr6 = (p_ae y12 - p_af y11) gate(Fg4)

The CPG is a plain controller over batched arrays (leading dimension B = simulations): its
state is ``(u, v)``, ``reset`` starts it at 0 (the paper's initial condition) and ``step``
advances it over one physics step. The pure functions ``feedback``, ``torques`` and
``derivative`` let the NumPy reference integrate it inside its own Runge-Kutta stages.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from biped_mj.errors import BipedError
from biped_mj.physics.kernels.cpg import BLOCK, cpg_scratch, kernel_params, step_block
from biped_mj.physics.params import HALF_PI, Options


@dataclass(frozen=True)
class CPGParams:
    """Every parameter of the CPG (docs/model.md defaults: Taga's own values).

    Time constants in s, torque multipliers in N m per unit neuron output, feedback gains a1..a8
    in 1/rad (a8 in s/rad), ``u0`` the speed excitation (dimensionless tonic input).
    """

    u0: float = 4.5  #: speed excitation (the paper sweeps 1..12); 4.5 walks on the level
    tau_hip: float = 0.05  #: tau of hip neurons 1-4 (s)
    tau_hip_adapt: float = 0.6  #: tau' of hip neurons 1-4 (s)
    tau: float = 0.025  #: tau of knee and ankle neurons 5-12 (s)
    tau_adapt: float = 0.3  #: tau' of knee and ankle neurons 5-12 (s)
    beta: float = 2.5  #: self-inhibition (adaptation) gain
    w_fe: float = -2.0  #: flexor <-> extensor of every joint
    w_rl: float = -1.0  #: right hip <-> left hip
    w_hka: float = -1.0  #: hip neurons -> knee and ankle extensors of the same leg
    p_hf: float = 15.0  #: hip flexor torque multiplier
    p_he: float = 85.0  #: hip extensor
    p_kf: float = 15.0  #: knee flexor
    p_ke: float = 15.0  #: knee extensor
    p_af: float = 100.0  #: ankle flexor
    p_ae: float = 75.0  #: ankle extensor
    a1: float = 1.5
    a2: float = 1.0
    a3: float = 1.5
    a4: float = 1.5
    a5: float = 3.0
    a6: float = 1.5
    a7: float = 3.0
    a8: float = 1.5

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise BipedError(f"CPG parameter {f.name} must be a finite number, got {v!r}")
        for name in ("tau_hip", "tau_hip_adapt", "tau", "tau_adapt"):
            if getattr(self, name) <= 0:
                raise BipedError(f"CPG time constant {name} must be > 0, got {getattr(self, name)}")

    # ----------------------------------------------------------------- derived arrays
    def weights(self) -> np.ndarray:
        """The 12 x 12 matrix W with W[i, j] = w from neuron j+1 to neuron i+1."""
        w = np.zeros((12, 12))
        for a in range(0, 12, 2):  # flexor/extensor pairs (1,2), (3,4), ..., (11,12)
            w[a, a + 1] = w[a + 1, a] = self.w_fe
        for i, j in ((0, 2), (2, 0), (1, 3), (3, 1)):  # w13 = w31 = w24 = w42
            w[i, j] = self.w_rl
        for hips, targets in (((0, 1), (5, 9)), ((2, 3), (7, 11))):
            for i in targets:  # knee and ankle extensors 6, 10 (right) / 8, 12 (left)
                for j in hips:
                    w[i, j] = self.w_hka
        return w

    def time_constants(self) -> tuple[np.ndarray, np.ndarray]:
        """(tau, tau') per neuron, shape (12,) each (s)."""
        tau = np.array([self.tau_hip] * 4 + [self.tau] * 8)
        tau_a = np.array([self.tau_hip_adapt] * 4 + [self.tau_adapt] * 8)
        return tau, tau_a

    # ----------------------------------------------------------------- persistence
    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CPGParams:
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise BipedError(f"unknown CPG parameter(s) {unknown} (known: {sorted(names)})")
        return cls(**{k: float(v) for k, v in d.items()})

    def with_overrides(self, values: dict[str, float]) -> CPGParams:
        return CPGParams.from_dict({**self.to_dict(), **values})

    def save(self, path: str | Path, provenance: dict[str, Any] | None = None) -> None:
        """Write ``{"cpg": {...}, "provenance": {...}}`` atomically, as JSON or (.toml) TOML.

        In TOML the provenance is kept as one JSON string, ``provenance_json``.
        """
        from biped_mj.files import atomic_write_text

        path = Path(path)
        if path.suffix == ".toml":
            lines = ["[cpg]"] + [f"{k} = {v!r}" for k, v in self.to_dict().items()]
            if provenance:
                lines += ["", "[provenance]", f"json = {json.dumps(json.dumps(provenance))}"]
            atomic_write_text(path, "\n".join(lines) + "\n")
        elif path.suffix == ".json":
            doc = {"cpg": self.to_dict(), "provenance": provenance or {}}
            atomic_write_text(path, json.dumps(doc, indent=2, sort_keys=True) + "\n")
        else:
            raise BipedError(f"CPG parameter files are .json or .toml, got {path.name!r}")

    @classmethod
    def load(cls, path: str | Path) -> CPGParams:
        """Read a JSON or TOML file holding the parameters (top level or under ``cpg``)."""
        path = Path(path)
        try:
            text = path.read_text()
            doc = tomllib.loads(text) if path.suffix == ".toml" else json.loads(text)
        except (json.JSONDecodeError, tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
            raise BipedError(f"{path}: not a valid {path.suffix[1:] or 'json'} file: {e}") from e
        params = doc.get("cpg", doc) if isinstance(doc, dict) else None
        if not isinstance(params, dict):
            raise BipedError(f"{path}: holds no CPG parameters (a table of them, at top level "
                             "or under 'cpg')")
        try:
            return cls.from_dict(params)
        except (TypeError, ValueError) as e:  # unknown names, values that are not numbers
            raise BipedError(f"{path}: {e}") from None


PRESET_DIR = Path(__file__).parent / "presets"


#: the suffixes of a preset file (:meth:`CPGParams.save` / :meth:`CPGParams.load`)
PRESET_SUFFIXES = (".json", ".toml")


def preset_names() -> list[str]:
    """The shipped presets' names: ``taga`` and those of the files in presets/."""
    return ["taga"] + sorted(p.stem for p in PRESET_DIR.glob("*.json"))


def is_preset_file(name: str | Path) -> bool:
    """Whether ``name`` means a preset file (a .json or .toml path, e.g. a ``tune-cpg``
    output) rather than a shipped preset's name."""
    text = str(name)
    return Path(text).suffix.lower() in PRESET_SUFFIXES or "/" in text or "\\" in text


def preset(name: str | Path) -> CPGParams:
    """A parameter set by name or file: ``taga`` (the default, Taga's values), the name of a
    file in presets/ (``wide``), or a preset file (.json or .toml, the parameters at top level
    or under ``cpg``: what ``biped-mj tune-cpg --out`` writes)."""
    text = str(name)
    if text in ("taga", "default"):
        return CPGParams()
    if is_preset_file(text):
        path = Path(text)
        if not path.is_file():
            raise BipedError(f"CPG preset file {text!r}: no such file (a shipped preset is "
                             f"named without a suffix: {', '.join(preset_names())})")
        try:
            return CPGParams.load(path)
        except BipedError as e:
            msg = str(e)
            raise BipedError(msg if text in msg else f"CPG preset file {text}: {msg}") from None
    path = PRESET_DIR / f"{text}.json"
    if not path.exists():
        raise BipedError(f"unknown CPG preset {text!r} (known: {', '.join(preset_names())}; "
                         "or a preset file, .json or .toml, e.g. a tune-cpg output)")
    return CPGParams.load(path)


# ----------------------------------------------------------------------- equations


def feedback(
    theta: np.ndarray, omega_shank: np.ndarray, stance: np.ndarray, p: CPGParams, options: Options
) -> np.ndarray:
    """Feed1..Feed12, shape (B, 12).

    Args:
        theta: (B, 4) limb angles theta1..theta4 = x5, x8, x11, x14 (rad).
        omega_shank: (B, 2) shank angular velocities x11', x14' (rad/s).
        stance: (B, 2) h(Fg2), h(Fg4) as floats (1 = the foot pushes on the ground).
        p: CPG parameters.
        options: the model's Decisions (``feedback`` = "symmetric" or "cpp").
    """
    d1 = theta[:, 0] - HALF_PI  # x5 - pi/2
    d2 = theta[:, 1] - HALF_PI  # x8 - pi/2
    d3 = theta[:, 2] - HALF_PI  # x11 - pi/2
    d4 = theta[:, 3] - HALF_PI  # x14 - pi/2
    hr, hl = stance[:, 0], stance[:, 1]
    f = np.empty((theta.shape[0], 12))
    hip_r = p.a1 * d1 - p.a2 * d2 + p.a3 * d3 * hr
    hip_l = p.a1 * d2 - p.a2 * d1 + p.a3 * d4 * hl
    f[:, 0] = hip_r + p.a4 * hl
    f[:, 2] = hip_l + p.a4 * hr
    if options.feedback == "symmetric":
        f[:, 1] = -f[:, 0]
        f[:, 3] = -f[:, 2]
    else:  # the public C++ reimplementation keeps +a4 h() in Feed2 and Feed4
        f[:, 1] = -hip_r + p.a4 * hl
        f[:, 3] = -hip_l + p.a4 * hr
    f[:, 4] = -p.a5 * d4 * hl  # a5 (pi/2 - x14) h(Fg4)
    f[:, 6] = -p.a5 * d3 * hr  # a5 (pi/2 - x11) h(Fg2)
    f[:, 8] = (-p.a6 * d3 - p.a8 * omega_shank[:, 0]) * hr - p.a7 * d4 * hl
    f[:, 10] = (-p.a6 * d4 - p.a8 * omega_shank[:, 1]) * hl - p.a7 * d3 * hr
    f[:, 5] = -f[:, 4]
    f[:, 7] = -f[:, 6]
    f[:, 9] = -f[:, 8]
    f[:, 11] = -f[:, 10]
    return f


def torques(u: np.ndarray, gate: np.ndarray, p: CPGParams) -> np.ndarray:
    """Tr1..Tr6 (B, 6) in N m from neuron states u (B, 12) and the ankle gates (B, 2)."""
    y = np.maximum(u, 0.0)
    tr = np.empty((u.shape[0], 6))
    tr[:, 0] = p.p_he * y[:, 1] - p.p_hf * y[:, 0]
    tr[:, 1] = p.p_he * y[:, 3] - p.p_hf * y[:, 2]
    tr[:, 2] = p.p_ke * y[:, 5] - p.p_kf * y[:, 4]
    tr[:, 3] = p.p_ke * y[:, 7] - p.p_kf * y[:, 6]
    tr[:, 4] = (p.p_ae * y[:, 9] - p.p_af * y[:, 8]) * gate[:, 0]
    tr[:, 5] = (p.p_ae * y[:, 11] - p.p_af * y[:, 10]) * gate[:, 1]
    return tr


def ankle_gate(fg_vertical: np.ndarray, options: Options) -> np.ndarray:
    """Gate of the ankle torques from Fg2, Fg4 (B, 2): h() by default, max(0, .) as printed."""
    if options.ankle_gate == "step":
        return (fg_vertical > 0.0).astype(float)
    return np.maximum(fg_vertical, 0.0)


def feedback_matrix(p: CPGParams, options: Options) -> np.ndarray:
    """K (20, 12) with Feed = Z @ K, Z = [z, hr z, hl z, hr, hl], z = (theta - pi/2, x11', x14').

    The feedback is linear in z with coefficients switched by the stance flags; this form is the
    fast path of :class:`CPG` (one matrix product), checked against :func:`feedback` in tests.
    """
    eye = np.eye(6)
    k = np.empty((20, 12))
    for col in range(6):  # unit inputs z = e_col, both feet in the air / right / left stance
        for block, st in ((0, (0.0, 0.0)), (1, (1.0, 0.0)), (2, (0.0, 1.0))):
            theta = eye[col : col + 1, :4] + HALF_PI
            om = eye[col : col + 1, 4:]
            stance = np.array([st])
            base = feedback(np.full((1, 4), HALF_PI), np.zeros((1, 2)), stance, p, options)
            k[6 * block + col] = (feedback(theta, om, stance, p, options) - base)[0]
    zero = np.zeros((1, 4)) + HALF_PI
    k[6:12] -= k[0:6]  # stance blocks hold only the extra terms
    k[12:18] -= k[0:6]
    for row, st in ((18, (1.0, 0.0)), (19, (0.0, 1.0))):
        k[row] = feedback(zero, np.zeros((1, 2)), np.array([st]), p, options)[0]
    return k


@njit(cache=True)
def _step_kernel(u, v, u0, theta, omega_shank, fg_vertical, dt, prm, un, vn, tr):
    """:meth:`CPG.step` for rows (k, 12) into un, vn (k, 12) and tr (k, 6), block by block."""
    z, drive, scratch = cpg_scratch()
    status = np.zeros(u.shape[0], dtype=np.int8)
    for b0 in range(0, u.shape[0], BLOCK):
        m = min(BLOCK, u.shape[0] - b0)
        step_block(b0, m, status, u, v, u0, theta, omega_shank, fg_vertical, dt, prm, z, drive,
                   scratch, un, vn, tr)  # fmt: skip


@functools.lru_cache(maxsize=64)
def _constants(params: CPGParams, options: Options, hold: str) -> tuple:
    """The derived matrices of a :class:`CPG` (shared by every CPG of the same parameters,
    options and hold; not to be written): W, K, P, W^T, 1/tau, 1/tau' and the compiled
    step's ``prm``. A sweep makes a CPG for every refill of its slots (about 1 ms each, the
    feedback matrix most of it, when made anew)."""
    w = params.weights()
    k = feedback_matrix(params, options)
    p = params
    pm = np.zeros((12, 6))  # Tr = y @ P (before the ankle gate)
    for col, (e, f, pe, pf) in enumerate(((1, 0, p.p_he, p.p_hf), (3, 2, p.p_he, p.p_hf),
                                          (5, 4, p.p_ke, p.p_kf), (7, 6, p.p_ke, p.p_kf),
                                          (9, 8, p.p_ae, p.p_af), (11, 10, p.p_ae, p.p_af))):
        pm[e, col], pm[f, col] = pe, -pf  # fmt: skip
    wt = np.ascontiguousarray(w.T)
    tau, tau_a = params.time_constants()
    inv_tau, inv_tau_a = 1.0 / tau, 1.0 / tau_a
    # the constants of the compiled step (sparse W^T, K, P: most entries are zero)
    prm = kernel_params(wt, k, pm, params.beta, inv_tau, inv_tau_a, hold == "midpoint",
                        options.ankle_gate == "force")  # fmt: skip
    return w, k, pm, wt, inv_tau, inv_tau_a, prm


class CPG:
    """The CPG as a batched controller: state (u, v), ``reset`` and ``step``.

    Args:
        params: the CPG parameters; ``params.u0`` is used unless ``u0`` is given.
        n: number of simulations.
        u0: per-simulation speed excitation, shape (n,) or scalar.
        options: the model Decisions (feedback symmetry, ankle gate).
        hold: how the MuJoCo engine holds the torque over a physics step: ``"midpoint"``
            (default) applies the torque of the neuron state averaged over the step, which is
            what the reference's Runge-Kutta stages see; ``"start"`` applies the torque of the
            state at the start of the step (a zero-order hold, one half-step late).
    """

    def __init__(
        self,
        params: CPGParams | None = None,
        n: int = 1,
        u0: float | np.ndarray | None = None,
        options: Options | None = None,
        hold: str = "midpoint",
    ) -> None:
        self.params = params or CPGParams()
        self.options = options or Options()
        if hold not in ("midpoint", "start"):
            raise BipedError(f"hold must be 'midpoint' or 'start', got {hold!r}")
        self.hold = hold
        (self.W, self.K, self.P, self.WT, self.inv_tau, self.inv_tau_a,
         self._prm) = _constants(self.params, self.options, hold)  # fmt: skip
        u0 = self.params.u0 if u0 is None else u0
        self.u0 = np.broadcast_to(np.asarray(u0, dtype=float), (n,)).copy()
        if not np.all(np.isfinite(self.u0)):
            raise BipedError(f"u0 must be finite, got {self.u0}")
        self.n = n
        self.u = np.zeros((n, 12))
        self.v = np.zeros((n, 12))

    # pure pieces, used by the reference's RK stages too
    def derivative(
        self, u: np.ndarray, v: np.ndarray, feed: np.ndarray, u0: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(u', v') for states (k, 12), feedback (k, 12) and excitation (k,)."""
        y = np.maximum(u, 0.0)
        du = (-u + y @ self.WT - self.params.beta * v + u0[:, None] + feed) * self.inv_tau
        dv = (-v + y) * self.inv_tau_a
        return du, dv

    def feedback(self, theta: np.ndarray, omega_shank: np.ndarray, fg_vertical: np.ndarray):
        """Feed1..12 (k, 12) from limb angles (k, 4), shank rates (k, 2) and Fg2, Fg4 (k, 2)."""
        k = theta.shape[0]
        z = np.empty((k, 20))
        z[:, :4] = theta - HALF_PI
        z[:, 4:6] = omega_shank
        st = fg_vertical > 0.0
        np.multiply(z[:, :6], st[:, :1], out=z[:, 6:12])
        np.multiply(z[:, :6], st[:, 1:], out=z[:, 12:18])
        z[:, 18:20] = st
        return z @ self.K

    def torques(self, u: np.ndarray, fg_vertical: np.ndarray) -> np.ndarray:
        """Tr1..Tr6 (k, 6) (N m); same values as :func:`torques`."""
        tr = np.maximum(u, 0.0) @ self.P
        tr[:, 4:6] *= ankle_gate(fg_vertical, self.options)
        return tr

    def _rate(self, u: np.ndarray, v: np.ndarray, drive: np.ndarray):
        """(u', v') given drive = u0 + Feed (the fast path of :meth:`derivative`)."""
        y = np.maximum(u, 0.0)
        du = y @ self.WT
        du -= u
        du -= self.params.beta * v
        du += drive
        du *= self.inv_tau
        dv = y - v
        dv *= self.inv_tau_a
        return du, dv

    def kernel_params(self) -> tuple:
        """The constants of the compiled step (``prm`` of
        :func:`biped_mj.physics.kernels.cpg.step_block`): the sparse W^T, K and P, beta, 1/tau,
        1/tau' (1/s), the torque hold and the ankle-gate form."""
        return self._prm

    # controller protocol
    def reset(self, n: int | None = None) -> None:
        """Neuron states back to 0 (the paper's initial condition)."""
        if n is not None and n != self.n:
            self.n = n
            self.u0 = np.resize(self.u0, n)
        self.u = np.zeros((self.n, 12))
        self.v = np.zeros((self.n, 12))

    def select(self, ids: np.ndarray) -> None:
        """Keep only simulations ``ids`` (drop the others' state)."""
        self.u, self.v, self.u0 = self.u[ids], self.v[ids], self.u0[ids]
        self.n = len(self.u0)

    def snapshot(self, rows: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Copies of the neuron states u, v (k, 12) and excitations u0 (k,) of simulations
        ``rows`` (may repeat; default all). :meth:`restore` continues bit for bit."""
        idx = slice(None) if rows is None else np.asarray(rows, dtype=np.intp)
        return {"u": self.u[idx].copy(), "v": self.v[idx].copy(), "u0": self.u0[idx].copy()}

    def restore(self, state: dict[str, np.ndarray]) -> None:
        """Take the rows of a :meth:`snapshot` as this CPG's simulations."""
        self.u, self.v = np.array(state["u"], dtype=float), np.array(state["v"], dtype=float)
        self.u0 = np.array(state["u0"], dtype=float)
        self.n = len(self.u0)

    def extend(self, other: CPG) -> None:
        """Append ``other``'s simulations (same parameters, options and hold) after these."""
        if (other.params, other.options, other.hold) != (self.params, self.options, self.hold):
            raise BipedError("only a CPG with the same parameters, options and hold can be "
                             "appended")  # fmt: skip
        self.u = np.concatenate([self.u, other.u])
        self.v = np.concatenate([self.v, other.v])
        self.u0 = np.concatenate([self.u0, other.u0])
        self.n = len(self.u0)

    def step(
        self,
        theta: np.ndarray,
        omega_shank: np.ndarray,
        fg_vertical: np.ndarray,
        dt: float,
        ids: np.ndarray | None = None,
    ) -> np.ndarray:
        """Advance the neurons by ``dt`` with the robot's feedback held, return torques (k, 6).

        The robot state is held over the step (the physics runs after this call), so the
        neurons are integrated alone with RK4. ``ids`` selects which simulations advance.
        """
        u = self.u if ids is None else self.u[ids]
        v = self.v if ids is None else self.v[ids]
        u0 = self.u0 if ids is None else self.u0[ids]
        k = u.shape[0]
        un, vn, tr = np.empty((k, 12)), np.empty((k, 12)), np.empty((k, 6))
        f64 = np.float64
        _step_kernel(u, v, u0, np.asarray(theta, f64), np.asarray(omega_shank, f64),
                     np.asarray(fg_vertical, f64), float(dt), self.kernel_params(), un, vn, tr)
        if ids is None:
            self.u, self.v = un, vn
        else:
            self.u[ids], self.v[ids] = un, vn
        return tr

    #: the step that the compiled step loop (:mod:`biped_mj.physics.fused_step`) runs itself,
    #: in place of calls of :meth:`step`, while an object's ``step`` is this method
    compiled_step = step
