"""View sampler: seeded, inside its ranges, looking at the (jittered) target."""

from __future__ import annotations

import numpy as np
import pytest

from gpnet.errors import ConfigError, InputError
from gpnet.render import ViewConfig, sample_cameras


def _spherical(cameras, target):
    """Distance, elevation, azimuth (deg) of each camera around ``target``, plus the
    distance from the viewing ray to ``target`` (the look-at jitter)."""
    pos = np.array([c.position for c in cameras])
    fwd = np.array([c.forward for c in cameras])
    rel = pos - target
    r = np.linalg.norm(rel, axis=1)
    elev = np.degrees(np.arcsin(rel[:, 2] / r))
    azim = np.degrees(np.arctan2(rel[:, 1], rel[:, 0])) % 360
    to_target = target - pos
    miss = np.linalg.norm(to_target - (to_target * fwd).sum(1, keepdims=True) * fwd, axis=1)
    return r, elev, azim, miss


def test_seeded_and_reproducible():
    a = sample_cameras(20, np.random.default_rng(7))
    b = sample_cameras(20, np.random.default_rng(7))
    c = sample_cameras(20, np.random.default_rng(8))
    assert all(x == y for x, y in zip(a, b))
    assert not all(x == y for x, y in zip(a, c))


def test_views_within_ranges_without_jitter():
    cfg = ViewConfig(distance=(0.4, 0.5), elevation_deg=(30.0, 60.0), azimuth_deg=(10.0, 100.0), look_at_jitter=0.0)
    target = np.array([0.0, 0.0, 0.05])
    cams = sample_cameras(300, np.random.default_rng(1), cfg, target=target)
    r, elev, azim, miss = _spherical(cams, target)
    assert np.all((r >= 0.4 - 1e-12) & (r <= 0.5 + 1e-12))
    assert np.all((elev >= 30 - 1e-9) & (elev <= 60 + 1e-9))
    assert np.all((azim >= 10 - 1e-9) & (azim <= 100 + 1e-9))
    np.testing.assert_allclose(miss, 0.0, atol=1e-12)
    # The ranges are actually covered, not just respected.
    assert r.max() - r.min() > 0.08 and elev.max() - elev.min() > 25 and azim.max() - azim.min() > 80
    # No roll: the image x axis stays horizontal.
    assert np.allclose([c.extrinsics[2, 0] for c in cams], 0.0, atol=1e-12)


def test_solid_angle_uniformity():
    cfg = ViewConfig(elevation_deg=(0.0, 80.0), look_at_jitter=0.0)
    target = np.zeros(3)
    _, elev, _, _ = _spherical(sample_cameras(4000, np.random.default_rng(3), cfg, target=target), target)
    s = np.sin(np.radians(elev))
    # sin(elevation) is uniform on [0, sin 80°] when sampling by solid angle.
    hist, _ = np.histogram(s, bins=4, range=(0, np.sin(np.radians(80))))
    assert hist.min() > 0.85 * hist.max()


def test_jitter_bounded():
    cfg = ViewConfig(look_at_jitter=0.02)
    target = np.array([0.0, 0.0, 0.05])
    cams = sample_cameras(200, np.random.default_rng(2), cfg, target=target)
    _, _, _, miss = _spherical(cams, target)
    assert miss.max() <= 0.02 * np.sqrt(3) + 1e-12 and miss.max() > 0.005


def test_default_views_see_any_gpnet_object():
    """The largest object volume (a cylinder of radius 0.106 m = half the diagonal of a
    0.15 m square, 0.15 m tall, on the table at the origin) stays inside every image."""
    angle = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = np.c_[0.106 * np.cos(angle), 0.106 * np.sin(angle)]
    volume = np.vstack([np.c_[ring, np.zeros(24)], np.c_[ring, np.full(24, 0.15)]])
    for cam in sample_cameras(200, np.random.default_rng(4)):
        uv, z = cam.project(volume)
        assert np.all(z > 0)
        assert np.all((uv >= 0) & (uv <= np.array([cam.intrinsics.width, cam.intrinsics.height]) - 1))


def test_bad_config_and_input():
    with pytest.raises(ConfigError, match="elevation_deg"):
        ViewConfig(elevation_deg=(10.0, 90.0))
    with pytest.raises(ConfigError, match="distance"):
        ViewConfig(distance=(0.5, 0.4))
    with pytest.raises(ConfigError, match="unknown"):
        ViewConfig.from_dict({"fov": 3})
    assert ViewConfig.from_dict(ViewConfig().to_dict()) == ViewConfig()
    with pytest.raises(InputError, match="Generator"):
        sample_cameras(3, 5)
    assert sample_cameras(0, np.random.default_rng(0)) == []
