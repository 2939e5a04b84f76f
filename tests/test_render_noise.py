"""Depth noise: off = identity, seeded = reproducible, and each effect does what it says."""

from __future__ import annotations

import numpy as np
import pytest

from gpnet.errors import ConfigError
from gpnet.render import DepthNoise, RenderConfig, apply_depth_noise
from gpnet.render.noise import depth_edges


def _step_image():
    depth = np.full((60, 80), 0.6, dtype=np.float32)
    depth[:, 40:] = 0.5
    depth[:5] = 0.0  # no return
    return depth


def test_off_is_identity():
    depth = _step_image()
    out = apply_depth_noise(depth, DepthNoise(), np.random.default_rng(0))
    assert out.dtype == np.float32 and np.array_equal(out, depth) and out is not depth
    assert RenderConfig().noise.enabled is False


def test_seeded_noise_reproducible():
    noise = DepthNoise(enabled=True)
    depth = _step_image()
    a = apply_depth_noise(depth, noise, np.random.default_rng(5))
    b = apply_depth_noise(depth, noise, np.random.default_rng(5))
    c = apply_depth_noise(depth, noise, np.random.default_rng(6))
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_sigma_grows_with_distance():
    noise = DepthNoise(enabled=True, edge_dropout=0.0, quantisation=0.0, sigma_base=0.001, sigma_quadratic=0.004)
    rng = np.random.default_rng(0)
    for z in (0.5, 1.5):
        depth = np.full((200, 200), z, dtype=np.float32)
        err = apply_depth_noise(depth, noise, rng).astype(np.float64) - z
        expected = 0.001 + 0.004 * z**2
        assert abs(err.std() / expected - 1) < 0.05 and abs(err.mean()) < 0.1 * expected


def test_edge_dropout_and_quantisation():
    depth = _step_image()
    edges = depth_edges(depth, 0.01)
    assert edges[10:, 39].all() and edges[10:, 40].all() and edges[5].all()
    assert not edges[10:, 10:30].any() and not edges[:5].any()
    noise = DepthNoise(enabled=True, sigma_base=0.0, sigma_quadratic=0.0, edge_dropout=1.0, quantisation=0.004)
    out = apply_depth_noise(depth, noise, np.random.default_rng(0))
    assert np.all(out[edges] == 0) and np.all(out[:5] == 0)
    inner = out[~edges & (depth > 0)]
    np.testing.assert_allclose(inner / 0.004, np.round(inner / 0.004), atol=1e-3)
    np.testing.assert_allclose(inner, np.round(depth[~edges & (depth > 0)] / 0.004) * 0.004, atol=1e-6)


def test_bad_config():
    with pytest.raises(ConfigError, match="edge_dropout"):
        DepthNoise(edge_dropout=1.5)
    with pytest.raises(ConfigError, match="sigma_base"):
        DepthNoise(sigma_base=-1.0)
    cfg = RenderConfig(noise=DepthNoise(enabled=True))
    assert RenderConfig.from_dict(cfg.to_dict()) == cfg
