"""The anti-alias decimator: spec met (measured and independently checked), no lag, no alias."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.signal as sps

from biped_mj.learning.decimate import FilterSpec, decimate, design

FS = 10000.0
T = 100000  # 10 s at 10 kHz
EDGE = 25  # output samples (0.25 s) treated as edge at each end


@pytest.fixture(scope="module")
def d():
    return design()


def _cascade_amplitude(d, f: np.ndarray) -> np.ndarray:
    """|H(f)| of the cascade from scipy.signal.freqz on each stage's taps (own rate)."""
    mag = np.ones_like(f)
    for s in d.stages:
        _, h = sps.freqz(s.taps, worN=f, fs=s.fs_hz)
        mag = mag * np.abs(h)
    return mag


def test_measured_response_meets_spec(d):
    sp = d.spec
    assert sp.fs_in == FS and sp.factor == 100 and sp.fs_out == 100.0
    assert sp.passband_hz <= 40.0 and sp.stopband_hz == 50.0
    assert d.ripple_db <= sp.ripple_db
    assert d.attenuation_db >= sp.attenuation_db >= 60.0
    assert d.grid_spacing_hz < 0.02
    assert np.prod([s.factor for s in d.stages]) == 100


def test_independent_freqz_check(d):
    sp = d.spec
    f = np.arange(0.0, FS / 2 + 1e-9, 0.05)
    mag = _cascade_amplitude(d, f)
    pb = mag[f <= sp.passband_hz]
    sb = mag[f >= sp.stopband_hz]
    assert 20 * np.log10(pb.max() / pb.min()) <= sp.ripple_db
    assert -20 * np.log10(sb.max()) >= sp.attenuation_db
    # The design's own zero-phase amplitude agrees with freqz's magnitude.
    np.testing.assert_allclose(np.abs(d.response(f)), mag, rtol=1e-9, atol=1e-12)


def test_stages_are_zero_phase_type1(d):
    for s in d.stages:
        assert s.taps.size % 2 == 1
        np.testing.assert_array_equal(s.taps, s.taps[::-1])
        assert s.taps.sum() == pytest.approx(1.0, abs=1e-12)
        assert not s.taps.flags.writeable
    # Centred equivalent filter: H(f) e^{j w M} is real (no phase).
    h = d.equivalent_taps()
    m = (h.size - 1) // 2
    f = np.linspace(0, 200, 401)
    _, resp = sps.freqz(h, worN=f, fs=FS)
    zp = resp * np.exp(2j * np.pi * f * m / FS)
    assert np.abs(zp.imag).max() < 1e-9


def test_design_is_cached_and_attrs_are_json(d):
    assert design() is d
    assert design(FilterSpec()) is d
    attrs = d.to_attrs()
    back = json.loads(json.dumps(attrs))
    assert back["stage_numtaps"] == [s.numtaps for s in d.stages]
    assert back["measured_ripple_db"] == d.ripple_db
    assert back["measured_attenuation_db"] == d.attenuation_db
    assert back["zero_phase"] is True and back["fs_out_hz"] == 100.0


@pytest.mark.parametrize("f0, phase", [(7.0, 0.3), (31.0, 1.1), (31.0, 2.9), (39.0, 0.7)])
def test_passband_sine_survives_without_lag(d, f0, phase):
    t = np.arange(T) / FS
    y = decimate(np.sin(2 * np.pi * f0 * t + phase)[:, None], d)[:, 0]
    assert y.shape == (T // 100,)
    k = np.arange(T // 100) * 0.01
    ref = np.sin(2 * np.pi * f0 * k + phase)  # sample k at t = k * 0.01 s exactly
    err = np.abs(y - ref)[EDGE:-EDGE]
    assert err.max() < 5e-3
    # Amplitude and phase by least squares on the interior.
    basis = np.stack([np.sin(2 * np.pi * f0 * k), np.cos(2 * np.pi * f0 * k)], -1)[EDGE:-EDGE]
    (a, b), *_ = np.linalg.lstsq(basis, y[EDGE:-EDGE], rcond=None)
    assert np.hypot(a, b) == pytest.approx(1.0, rel=5e-3)
    assert np.angle(complex(a, b)) == pytest.approx(phase, abs=1e-3)


@pytest.mark.parametrize("f0", [50.0, 63.0, 149.0, 1000.0, 4321.0])
def test_stopband_sine_is_removed(d, f0):
    t = np.arange(T) / FS
    x = np.stack([np.sin(2 * np.pi * f0 * t + p) for p in (0.0, 0.8, 2.0)], -1)
    y = decimate(x, d)
    assert np.abs(y[EDGE:-EDGE]).max() < 1e-3


def test_constants_and_ramps_pass_exactly_to_the_edges(d):
    t = np.arange(T) / FS
    x = np.stack([np.full(T, 1.0), 3.0 * t - 2.0, -0.25 + 0.0 * t], -1)
    y = decimate(x, d)
    k = np.arange(T // 100) * 0.01
    ref = np.stack([np.ones_like(k), 3.0 * k - 2.0, -0.25 + 0.0 * k], -1)
    np.testing.assert_allclose(y, ref, atol=1e-12)


def test_shapes_axes_and_dtypes(d):
    rng = np.random.default_rng(0)
    x = rng.standard_normal((3, 20000, 4))
    y = decimate(x, d)
    assert y.shape == (3, 200, 4) and y.dtype == np.float64
    # Same numbers with time on axis 0, on a 1-D signal, and from float32 input.
    y0 = decimate(np.moveaxis(x, 1, 0), d, axis=0)
    np.testing.assert_allclose(np.moveaxis(y0, 0, 1), y, atol=1e-13)
    np.testing.assert_allclose(decimate(x[1, :, 2], d, axis=0), y[1, :, 2], atol=1e-13)
    np.testing.assert_allclose(decimate(x.astype(np.float32), d), y, atol=1e-5)
    # Equals the single equivalent 10 kHz filter applied centred to the odd extension.
    h = d.equivalent_taps()
    m = (h.size - 1) // 2
    s = x[0, :, 0]
    ext = np.concatenate([2 * s[0] - s[d.pad : 0 : -1], s, 2 * s[-1] - s[-2 : -d.pad - 2 : -1]])
    full = np.convolve(ext, h, mode="valid")  # full[j] is centred on ext[j + m]
    ref = full[np.arange(0, s.size, 100) + d.pad - m]
    np.testing.assert_allclose(y[0, :, 0], ref, atol=1e-12)


def test_bad_inputs(d):
    with pytest.raises(ValueError, match="multiple of factor"):
        decimate(np.zeros((10050, 2)), d)
    with pytest.raises(ValueError, match="too short"):
        decimate(np.zeros((d.pad, 2)), d)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"passband_hz": 50.0}, "passband_hz"),
        ({"stopband_hz": 60.0}, "stopband_hz"),
        ({"stages": (10, 5)}, "stages"),
        ({"stages": (100, 1)}, "stages"),
        ({"ripple_db": 0.0}, "ripple_db"),
        ({"attenuation_db": -3.0}, "attenuation_db"),
        ({"fs_in": -1.0}, "fs_in"),
        ({"factor": 0}, "factor"),
    ],
)
def test_spec_validation(kwargs, word):
    with pytest.raises(ValueError, match=word):
        FilterSpec(**kwargs)


def test_other_spec_designs_meet_it():
    sp = FilterSpec(stages=(10, 10), ripple_db=0.05, attenuation_db=70.0)
    dd = design(sp)
    assert [s.numtaps > 0 for s in dd.stages] == [True, True]
    assert dd.ripple_db <= 0.05 and dd.attenuation_db >= 70.0
    f = np.arange(0.0, FS / 2, 0.1)
    sb = _cascade_amplitude(dd, f)[f >= 50.0]
    assert -20 * np.log10(sb.max()) >= 70.0
