"""MinMaxScaling: train min/max -> -0.5/0.5, round trips, constant channels pass through."""

from __future__ import annotations

import json

import numpy as np
import pytest

from biped_mj.learning.scaling import MinMaxScaling

NAMES = ("theta1", "torque", "bias")


def _data(rng: np.random.Generator, p: int = 5, t: int = 100) -> np.ndarray:
    x = np.empty((p, t, 3))
    x[..., 0] = 1.5 + 0.3 * rng.standard_normal((p, t))
    x[..., 1] = 80.0 * rng.standard_normal((p, t))
    x[..., 2] = 1.0  # a constant bias input
    return x


def test_fit_maps_train_min_max_to_half():
    rng = np.random.default_rng(1)
    x = _data(rng)
    s = MinMaxScaling.fit(x, NAMES)
    assert s.names == NAMES
    np.testing.assert_array_equal(s.data_min[:2], x[..., :2].min(axis=(0, 1)))
    np.testing.assert_array_equal(s.data_max[:2], x[..., :2].max(axis=(0, 1)))
    y = s.transform(x)
    np.testing.assert_allclose(y[..., :2].min(axis=(0, 1)), [-0.5, -0.5], atol=1e-15)
    np.testing.assert_allclose(y[..., :2].max(axis=(0, 1)), [0.5, 0.5], atol=1e-15)
    assert y.shape == x.shape


def test_round_trip_and_new_data_outside_range():
    rng = np.random.default_rng(2)
    s = MinMaxScaling.fit(_data(rng), NAMES)
    z = _data(rng, p=3) * np.array([1.2, 1.5, 1.0])  # "test" data may exceed train's range
    np.testing.assert_allclose(s.inverse(s.transform(z)), z, rtol=1e-12, atol=1e-12)
    y = s.transform(z)
    assert np.abs(y[..., :2]).max() > 0.5  # not clipped


def test_constant_channel_passes_through():
    s = MinMaxScaling.fit(_data(np.random.default_rng(3)), NAMES)
    assert list(s.passthrough) == [False, False, True]
    x = np.array([[1.5, 0.0, 1.0], [2.0, 10.0, 3.0]])
    y = s.transform(x)
    np.testing.assert_array_equal(y[:, 2], x[:, 2])
    np.testing.assert_array_equal(s.inverse(y)[:, 2], x[:, 2])
    off, sc = s.torch_params()
    assert off[2] == 0.0 and sc[2] == 1.0


def test_fit_on_list_of_patterns():
    rng = np.random.default_rng(4)
    a, b = _data(rng, p=1, t=50)[0], _data(rng, p=2, t=70)
    s = MinMaxScaling.fit([a, b], NAMES)
    both = np.concatenate([a.reshape(-1, 3), b.reshape(-1, 3)])
    np.testing.assert_array_equal(s.data_min, both.min(axis=0))
    np.testing.assert_array_equal(s.data_max, both.max(axis=0))


def test_dict_round_trip_and_torch_params():
    s = MinMaxScaling.fit(_data(np.random.default_rng(5)), NAMES)
    d = json.loads(json.dumps(s.to_dict()))
    assert d["names"] == list(NAMES) and d["target"] == [-0.5, 0.5]
    s2 = MinMaxScaling.from_dict(d)
    assert s2.equals(s)
    off, sc = s.torch_params(np.float64)
    x = _data(np.random.default_rng(6))
    np.testing.assert_allclose((x - off) * sc, s.transform(x), rtol=1e-14, atol=1e-14)
    import torch

    t_off, t_sc = (torch.as_tensor(v) for v in s.torch_params())
    yt = (torch.as_tensor(x, dtype=torch.float32) - t_off) * t_sc
    np.testing.assert_allclose(yt.numpy(), s.transform(x), atol=1e-5)


def test_subset_and_errors():
    s = MinMaxScaling.fit(_data(np.random.default_rng(7)), NAMES)
    sub = s.subset(["torque", "theta1"])
    assert sub.names == ("torque", "theta1")
    assert sub.data_max[0] == s.data_max[1]
    with pytest.raises(KeyError, match="nope"):
        s.subset(["nope"])
    with pytest.raises(ValueError, match="3 channels"):
        s.transform(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="expected"):
        MinMaxScaling.fit(np.zeros((2, 4, 2)), NAMES)
    bad = _data(np.random.default_rng(8))
    bad[0, 3, 1] = np.nan
    with pytest.raises(ValueError, match="torque"):
        MinMaxScaling.fit(bad, NAMES)
    with pytest.raises(ValueError, match="lacks keys"):
        MinMaxScaling.from_dict({"names": ["a"]})
