"""Anti-alias filtering and 100:1 decimation of CPG rollouts (10 kHz -> 100 Hz).

The paper (Catalbas & Morgul) simulates the CPG biped at 10 kHz and trains its networks on
100 Hz data after an "equiripple low-pass filter with a 100 Hz passband edge". A 100 Hz
passband is above the 50 Hz Nyquist frequency of the 100 Hz output and would alias, so this
module designs the filter so that it does not:

* passband 0 .. ``passband_hz`` (default 40 Hz), peak-to-peak ripple <= ``ripple_db``;
* stopband ``stopband_hz`` (default 50 Hz, the output Nyquist) .. ``fs_in / 2``, attenuation
  >= ``attenuation_db`` (default 60 dB);
* Parks-McClellan (:func:`scipy.signal.remez`) equiripple FIR stages.

**Multi-stage.** One 10 kHz stage with a 10 Hz transition band would need ~3600 taps, so the
decimation is a cascade (default 10 x 5 x 2). Each stage ``i`` runs at its own input rate
``fs_i`` and keeps 0 .. ``passband_hz``; a non-final stage has its stopband from
``fs_i / D_i - stopband_hz`` (so nothing that would fold into 0 .. ``stopband_hz`` at the
next stage's rate survives) and the final stage from ``stopband_hz``. By the noble identity
the cascade equals one filter at 10 kHz, ``H(f) = H_1(f) H_2(f) H_3(f)`` with each ``H_i``
periodic in its own rate, followed by 100:1 downsampling; :func:`design` measures the
spec on that OVERALL response on a dense frequency grid (spacing < 0.01 Hz) and refuses a
design that misses it.

**Zero phase.** Every stage is an odd-length symmetric (type I) FIR applied *centred*: the
output at sample n is ``sum_j h[M + j] x[n - j]`` for ``j = -M .. M``. The response is then
the real amplitude ``A(f)`` (no delay, no phase), applied in a single pass (not filtfilt,
so the measured ``|A|`` is the response that acts on the data, not ``|H|^2``). After
decimation output sample ``k`` belongs to time ``k / fs_out`` exactly (input sample
``k * factor``), so a torque at output sample ``t`` still belongs to the state at sample
``t``. Each stage's taps are normalised to unit DC gain, so constants pass exactly.

**Edges.** Before filtering the signal is extended at both ends by odd reflection about the
end samples (``2 x[0] - x[j]``, the extension :func:`scipy.signal.filtfilt` uses by
default), long enough (``pad`` = 2400 samples, 0.24 s, for the default design) that every
kept output is a full, valid convolution of the extended signal. Odd extension keeps the
value and slope continuous at the ends, so constants and straight lines are reproduced
exactly up to the ends; other signals have an edge transient (the end sample's value is
held, its curvature is not), in practice confined to the first and last ~0.2 s (20 output
samples). Discard those samples if the ends matter.

**Speed.** Stages are applied with :func:`scipy.signal.upfirdn` (polyphase: only the kept
outputs are computed) on contiguous float64 blocks (time as the last axis, a few MB each):
about 50 ms for one 100000 x 32 pattern on one CPU core, about 20 s for 400.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.signal as sps

#: Frequency-grid spacing target (Hz) for the measured overall response.
_GRID_SPACING_HZ = 0.01
#: Largest number of taps one stage may have before the design gives up.
_MAX_TAPS = 4001


@dataclass(frozen=True)
class FilterSpec:
    """What the anti-alias decimator must achieve (frequencies in Hz, levels in dB).

    Attributes:
        fs_in: input sample rate (Hz), the simulation rate.
        factor: total decimation factor; ``fs_out = fs_in / factor`` (Hz).
        passband_hz: passband edge (Hz); 0 .. passband_hz is kept.
        stopband_hz: stopband edge (Hz); stopband_hz .. fs_in/2 is removed. At most
            ``fs_out / 2`` so that nothing aliases into the output band.
        ripple_db: largest allowed peak-to-peak passband ripple of the overall response
            (dB). As the DC gain is exactly 1, every passband gain is then within 0.02 dB
            of 1, i.e. amplitudes are kept within 0.25 %.
        attenuation_db: smallest allowed stopband attenuation of the overall response (dB).
        stages: decimation factor of each stage, applied in order; their product must be
            ``factor`` and each must be >= 2.
    """

    fs_in: float = 10000.0
    factor: int = 100
    passband_hz: float = 40.0
    stopband_hz: float = 50.0
    ripple_db: float = 0.02
    attenuation_db: float = 60.0
    stages: tuple[int, ...] = (10, 5, 2)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.fs_in) and self.fs_in > 0):
            raise ValueError(f"fs_in must be a positive sample rate in Hz, got {self.fs_in!r}")
        if not isinstance(self.factor, int | np.integer) or self.factor < 1:
            raise ValueError(f"factor must be a positive integer, got {self.factor!r}")
        object.__setattr__(self, "factor", int(self.factor))
        object.__setattr__(self, "stages", tuple(int(d) for d in self.stages))
        fs_out = self.fs_in / self.factor
        if not (math.isfinite(self.passband_hz) and self.passband_hz > 0):
            raise ValueError(f"passband_hz must be > 0 Hz, got {self.passband_hz!r}")
        if not self.stopband_hz > self.passband_hz:
            raise ValueError(
                f"stopband_hz={self.stopband_hz!r} must be above passband_hz={self.passband_hz!r}"
            )
        if self.stopband_hz > fs_out / 2:
            raise ValueError(
                f"stopband_hz={self.stopband_hz!r} is above the output Nyquist frequency "
                f"fs_out/2 = {fs_out / 2!r} Hz; the output would alias"
            )
        if not (math.isfinite(self.ripple_db) and self.ripple_db > 0):
            raise ValueError(f"ripple_db must be > 0 dB, got {self.ripple_db!r}")
        if not (math.isfinite(self.attenuation_db) and self.attenuation_db > 0):
            raise ValueError(f"attenuation_db must be > 0 dB, got {self.attenuation_db!r}")
        if not self.stages or any(d < 2 for d in self.stages):
            raise ValueError(f"stages must be a non-empty tuple of factors >= 2, got {self.stages}")
        if math.prod(self.stages) != self.factor:
            raise ValueError(
                f"stages={self.stages} multiply to {math.prod(self.stages)}, not factor="
                f"{self.factor}; give stages whose product is the decimation factor"
            )
        fs = self.fs_in
        for i, d in enumerate(self.stages[:-1]):
            fs /= d
            if fs - self.stopband_hz <= self.passband_hz:
                raise ValueError(
                    f"stages={self.stages}: after stage {i} the rate {fs!r} Hz leaves no "
                    f"transition band ({fs!r} - stopband_hz <= passband_hz); use fewer, "
                    "larger early stages"
                )

    @property
    def fs_out(self) -> float:
        """Output sample rate (Hz)."""
        return self.fs_in / self.factor


@dataclass(frozen=True)
class StageDesign:
    """One FIR stage: runs at ``fs_hz``, keeps one sample in ``factor``.

    Attributes:
        fs_hz: the stage's input rate (Hz).
        factor: the stage's decimation factor.
        passband_hz, stopband_hz: the stage's band edges (Hz) at its own rate.
        taps: symmetric, odd-length, unit-DC-gain FIR taps (read-only array).
        ripple_db: measured peak-to-peak passband ripple of this stage alone (dB).
        attenuation_db: measured minimum attenuation over stopband_hz .. fs_hz/2 (dB).
    """

    fs_hz: float
    factor: int
    passband_hz: float
    stopband_hz: float
    taps: np.ndarray = field(repr=False)
    ripple_db: float
    attenuation_db: float

    @property
    def numtaps(self) -> int:
        return int(self.taps.size)

    @property
    def half_length(self) -> int:
        """M, the centre index of the taps (samples at this stage's rate)."""
        return (self.taps.size - 1) // 2


@dataclass(frozen=True)
class FilterDesign:
    """The designed cascade and its measured overall response.

    Attributes:
        spec: the :class:`FilterSpec` it meets.
        stages: the stages in application order.
        ripple_db: MEASURED peak-to-peak ripple of the overall zero-phase response over
            0 .. passband_hz (dB).
        attenuation_db: MEASURED minimum attenuation of the overall response over
            stopband_hz .. fs_in/2 (dB).
        passband_gain_db: (min, max) overall passband gain (dB).
        grid_spacing_hz: spacing of the frequency grid the numbers were measured on (Hz).
        pad: odd-reflection padding added at each end of the input (input samples).
    """

    spec: FilterSpec
    stages: tuple[StageDesign, ...]
    ripple_db: float
    attenuation_db: float
    passband_gain_db: tuple[float, float]
    grid_spacing_hz: float
    pad: int

    @property
    def taps(self) -> tuple[np.ndarray, ...]:
        """The taps of each stage, in application order."""
        return tuple(s.taps for s in self.stages)

    @property
    def fs_out(self) -> float:
        return self.spec.fs_out

    def equivalent_taps(self) -> np.ndarray:
        """The single 10 kHz FIR equal to the cascade (noble identity), centred, odd length."""
        h = np.ones(1)
        step = 1
        for s in self.stages:
            up = np.zeros((s.taps.size - 1) * step + 1)
            up[::step] = s.taps
            h = np.convolve(h, up)
            step *= s.factor
        return h

    def response(self, freqs_hz: np.ndarray) -> np.ndarray:
        """Overall zero-phase amplitude ``A(f)`` (real, dimensionless) at ``freqs_hz`` (Hz).

        This is the response of the centred cascade before the final downsampling, i.e.
        the factor by which a sinusoid of that frequency is scaled (with zero delay).
        """
        f = np.asarray(freqs_hz, dtype=float)
        a = np.ones_like(f)
        for s in self.stages:
            m = s.half_length
            w = 2 * np.pi * f / s.fs_hz
            k = np.arange(1, m + 1)
            a = a * (s.taps[m] + 2.0 * np.cos(np.multiply.outer(w, k)) @ s.taps[m + 1 :])
        return a

    def to_attrs(self) -> dict[str, Any]:
        """A JSON/HDF5-attribute friendly description (plain floats, ints, strings, lists)."""
        sp = self.spec
        return {
            "method": (
                "multi-stage Parks-McClellan (scipy.signal.remez) equiripple FIR decimator; "
                "odd-length symmetric stages normalised to unit DC gain, applied centred "
                "(single pass, zero phase, output sample k at t = k / fs_out); input "
                "extended by odd reflection at both ends; polyphase scipy.signal.upfirdn"
            ),
            "fs_in_hz": float(sp.fs_in),
            "fs_out_hz": float(sp.fs_out),
            "factor": int(sp.factor),
            "passband_hz": float(sp.passband_hz),
            "stopband_hz": float(sp.stopband_hz),
            "spec_ripple_db": float(sp.ripple_db),
            "spec_attenuation_db": float(sp.attenuation_db),
            "stage_factors": [s.factor for s in self.stages],
            "stage_rates_hz": [float(s.fs_hz) for s in self.stages],
            "stage_stopband_hz": [float(s.stopband_hz) for s in self.stages],
            "stage_numtaps": [s.numtaps for s in self.stages],
            "stage_ripple_db": [float(s.ripple_db) for s in self.stages],
            "stage_attenuation_db": [float(s.attenuation_db) for s in self.stages],
            "stage_taps": [[float(v) for v in s.taps] for s in self.stages],
            "measured_ripple_db": float(self.ripple_db),
            "measured_attenuation_db": float(self.attenuation_db),
            "measured_passband_gain_db": [float(v) for v in self.passband_gain_db],
            "measured_grid_spacing_hz": float(self.grid_spacing_hz),
            "zero_phase": True,
            "group_delay_s": 0.0,
            "edge_padding": "odd",
            "pad_samples": int(self.pad),
        }


def _ripple_pp_db(a: np.ndarray) -> float:
    a = np.abs(a)
    return float(20.0 * np.log10(a.max() / a.min()))


def _atten_db(a: np.ndarray) -> float:
    return float(-20.0 * np.log10(max(np.abs(a).max(), 1e-300)))


def _design_stage(
    fs: float, factor: int, fp: float, fst: float, ripple_db: float, atten_db: float
) -> StageDesign:
    """Smallest odd-length remez filter meeting (ripple_db p-p, atten_db) at rate fs (Hz)."""
    g = 10.0 ** (ripple_db / 20.0)
    dp = (g - 1.0) / (g + 1.0)  # p-p ripple ratio g = (1 + dp) / (1 - dp)
    ds = 10.0 ** (-atten_db / 20.0)
    # Kaiser's estimate of the length, started a little short and grown until it meets.
    est = (-20.0 * math.log10(math.sqrt(dp * ds)) - 13.0) / (14.6 * (fst - fp) / fs) + 1.0
    n = max(3, int(0.9 * est))
    n += 1 - n % 2
    n_grid = 1 << 15
    w = np.arange(n_grid) * (fs / 2.0 / n_grid)  # the grid freqz(worN=n_grid) evaluates on
    pb, sb = w <= fp, w >= fst
    while n <= _MAX_TAPS:
        h = sps.remez(n, [0.0, fp, fst, fs / 2.0], [1.0, 0.0], weight=[1.0, dp / ds], fs=fs)
        h = (h + h[::-1]) / 2.0  # exactly symmetric
        h /= h.sum()  # unit DC gain
        _, resp = sps.freqz(h, worN=n_grid, fs=fs)
        rip, att = _ripple_pp_db(resp[pb]), _atten_db(resp[sb])
        if rip <= ripple_db and att >= atten_db:
            h.flags.writeable = False
            return StageDesign(fs, factor, fp, fst, h, rip, att)
        n += 2
    raise RuntimeError(
        f"no remez stage of <= {_MAX_TAPS} taps meets {ripple_db} dB / {atten_db} dB at "
        f"fs={fs} Hz, band {fp}..{fst} Hz; choose other stages"
    )


def _measure(stages: tuple[StageDesign, ...], spec: FilterSpec) -> tuple[float, float, tuple]:
    """Overall ripple (dB p-p), attenuation (dB), passband gain range and grid spacing."""
    h = FilterDesign(spec, stages, 0.0, 0.0, (0.0, 0.0), 0.0, 0).equivalent_taps()
    m = (h.size - 1) // 2
    nfft = 1 << max(16, math.ceil(math.log2(spec.fs_in / _GRID_SPACING_HZ)))
    f = np.fft.rfftfreq(nfft, d=1.0 / spec.fs_in)
    # Zero-phase amplitude: undo the centre delay of the causal FFT; imaginary part ~ 0.
    a = (np.fft.rfft(h, nfft) * np.exp(2j * np.pi * f * m / spec.fs_in)).real
    pb = a[f <= spec.passband_hz]
    sb = a[f >= spec.stopband_hz]
    gains = (float(20 * np.log10(np.abs(pb).min())), float(20 * np.log10(np.abs(pb).max())))
    return _ripple_pp_db(pb), _atten_db(sb), gains, float(f[1] - f[0])


def _pad_length(stages: tuple[StageDesign, ...], factor: int) -> int:
    """Input samples of odd extension needed at each end, a multiple of ``factor``."""
    reach, step = 0, 1
    for s in stages:
        # A stage loses up to M + 2 (D - 1) of its input samples at an end (grid alignment).
        reach += step * (s.half_length + 2 * s.factor)
        step *= s.factor
    return -(-reach // factor) * factor


@functools.lru_cache(maxsize=16)
def _design_cached(spec: FilterSpec) -> FilterDesign:
    n = len(spec.stages)
    stage_ripple = spec.ripple_db / n  # p-p ripples in dB add at worst
    margin = 1.0
    for _ in range(10):
        stages = []
        fs = spec.fs_in
        for i, d in enumerate(spec.stages):
            fst = spec.stopband_hz if i == n - 1 else fs / d - spec.stopband_hz
            stages.append(
                _design_stage(
                    fs, d, spec.passband_hz, fst, stage_ripple, spec.attenuation_db + margin
                )
            )
            fs /= d
        stages_t = tuple(stages)
        rip, att, gains, df = _measure(stages_t, spec)
        if rip <= spec.ripple_db and att >= spec.attenuation_db:
            return FilterDesign(
                spec, stages_t, rip, att, gains, df, _pad_length(stages_t, spec.factor)
            )
        margin += 1.0
    raise RuntimeError(
        f"could not meet {spec} (last: ripple {rip:.4f} dB, attenuation {att:.2f} dB)"
    )


def design(spec: FilterSpec | None = None) -> FilterDesign:
    """Design (once; the result is cached) the decimator for ``spec`` (default FilterSpec()).

    Each stage gets ``ripple_db / n_stages`` of peak-to-peak ripple and
    ``attenuation_db + margin`` of attenuation (margin 1 dB, raised until the overall
    response meets the spec); the shortest odd length whose measured response meets them is
    taken. Raises RuntimeError if no design meets the spec.
    """
    return _design_cached(FilterSpec() if spec is None else spec)


#: Most float64 elements (time x columns) processed in one block (~32 MB).
_BLOCK_ELEMENTS = 4_000_000


def _extended_block(block: np.ndarray, pad: int) -> np.ndarray:
    """(T, n) block -> contiguous float64 (n, T + 2 pad), odd-reflected about both ends."""
    t = block.shape[0]
    buf = np.empty((block.shape[1], t + 2 * pad))
    buf[:, pad : pad + t] = block.T
    mid = buf[:, pad : pad + t]
    buf[:, :pad] = 2.0 * mid[:, :1] - mid[:, pad:0:-1]
    buf[:, pad + t :] = 2.0 * mid[:, -1:] - mid[:, t - 2 : t - 2 - pad : -1]
    return buf


def _decimate_rows(y: np.ndarray, design: FilterDesign, t: int) -> np.ndarray:
    """Run the cascade along the last axis of an odd-extended (n, T + 2 pad) block."""
    f = design.spec.factor
    start = -design.pad  # input-sample position (at fs_in) of y[:, 0]
    step = 1  # input samples between consecutive samples of y
    for s in design.stages:
        m, d, length = s.half_length, s.factor, y.shape[-1]
        # Outputs are centred on samples n of y with n >= m, n + m < length, and position
        # start + step*n on the output grid (a multiple of step*d), i.e. n = r (mod d).
        # upfirdn gives the full convolution c at indices that are multiples of d, and the
        # centred output at n is c[n + m]; feeding y[a:] puts it at c'[n - a + m], so a is
        # chosen to make n0 - a + m = 2m + t_off a multiple of d (and a >= 0).
        r = (-start // step) % d
        t_off = (-2 * m) % d
        n0 = m + t_off + (r - m - t_off) % d
        a = n0 - m - t_off
        nout = (length - 1 - m - n0) // d + 1
        c = sps.upfirdn(s.taps, y[:, a:], up=1, down=d, axis=-1)
        first = (2 * m + t_off) // d
        y = c[:, first : first + nout]
        start += step * n0
        step *= d
    k0 = -start // f
    k = t // f
    if start % f or k0 < 0 or k0 + k > y.shape[-1]:  # pragma: no cover - by construction
        raise AssertionError("decimate: padding did not cover the output range")
    return y[:, k0 : k0 + k]


def decimate(x: np.ndarray, design: FilterDesign, axis: int = -2) -> np.ndarray:
    """Zero-phase anti-alias filter ``x`` along ``axis`` and keep samples 0, factor, 2 factor...

    Args:
        x: samples at ``design.spec.fs_in`` (any units), shape (..., T, C) with time on
            ``axis`` (default -2). T must be a multiple of ``factor`` and longer than
            ``design.pad`` (about 0.24 s at 10 kHz).
        design: from :func:`design`.
        axis: the time axis.

    Returns:
        float64 array of the shape of ``x`` with the time axis shortened to ``T / factor``;
        output sample k is the filtered signal at input sample ``k * factor``
        (t = k / fs_out s), no delay. Computed in float64 whatever the input dtype, in
        blocks of a few MB (so a (400, 100000, 32) input needs little memory beyond its
        own). NaN/inf in a channel spreads over that channel.
    """
    x = np.asarray(x)
    if x.ndim == 0:
        raise ValueError("x must have a time axis")
    axis = axis % x.ndim
    t = x.shape[axis]
    f = design.spec.factor
    if t % f:
        raise ValueError(f"time length T={t} (axis {axis}) is not a multiple of factor={f}")
    pad = design.pad
    if t <= pad:
        raise ValueError(
            f"time length T={t} is too short: need more than {pad} samples "
            f"({pad / design.spec.fs_in:.3f} s) for the edge extension"
        )
    lead = math.prod(x.shape[:axis])
    trail = math.prod(x.shape[axis + 1 :])
    x3 = x.reshape(lead, t, trail)  # a view when x is contiguous
    out = np.empty((lead, t // f, trail))
    cols = max(1, _BLOCK_ELEMENTS // (t + 2 * pad))
    for i in range(lead):
        for j in range(0, trail, cols):
            y = _extended_block(x3[i, :, j : j + cols], pad)
            out[i, :, j : j + cols] = _decimate_rows(y, design, t).T
    return out.reshape(x.shape[:axis] + (t // f,) + x.shape[axis + 1 :])
