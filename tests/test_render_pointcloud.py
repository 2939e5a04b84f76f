"""Point clouds: back-projection, GPNet preprocessing, FPS vs a naive twin."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gpnet.errors import ConfigError, InputError
from gpnet.render import (
    Camera,
    CloudConfig,
    Intrinsics,
    backproject,
    backproject_image,
    farthest_point_sampling,
    look_at,
    normalise_cloud,
    denormalise_cloud,
    preprocess_cloud,
    preprocess_indices,
    random_sampling,
    workspace_mask,
)


def naive_fps(points, k, start):
    """Farthest-point sampling written the slow, obvious way."""
    chosen = [start]
    while len(chosen) < k:
        best, best_d = None, -1.0
        for i, p in enumerate(points):
            d = min(float(np.sum((p - points[j]) ** 2)) for j in chosen)
            if d > best_d:
                best, best_d = i, d
        chosen.append(best)
    return np.array(chosen)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 60), k=st.integers(1, 20))
def test_fps_matches_naive(seed, n, k):
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(n, 3))
    k = min(k, n)
    start = int(np.random.default_rng(seed).integers(n))
    fast = farthest_point_sampling(pts, k, np.random.default_rng(seed))
    np.testing.assert_array_equal(fast, naive_fps(pts, k, start))


def test_fps_spreads_and_pads():
    rng = np.random.default_rng(0)
    # Two tight clusters: two FPS samples must hit both.
    pts = np.vstack([rng.normal(0, 0.001, (100, 3)), rng.normal(1, 0.001, (100, 3))])
    idx = farthest_point_sampling(pts, 2, np.random.default_rng(1))
    assert {int(i >= 100) for i in idx} == {0, 1}
    padded = farthest_point_sampling(pts[:5], 8, np.random.default_rng(1))
    assert padded.shape == (8,) and set(padded[:5]) == set(range(5))
    assert np.array_equal(padded, farthest_point_sampling(pts[:5], 8, np.random.default_rng(1)))
    with pytest.raises(InputError, match="empty"):
        farthest_point_sampling(np.zeros((0, 3)), 3)


def test_random_sampling_seeded_without_replacement():
    a = random_sampling(100, 30, np.random.default_rng(3))
    assert len(set(a)) == 30 and np.array_equal(a, random_sampling(100, 30, np.random.default_rng(3)))
    b = random_sampling(10, 25, np.random.default_rng(3))
    assert set(b) == set(range(10)) and b.shape == (25,)


def test_backproject_inverts_projection(rng):
    intr = Intrinsics(200.0, 210.0, 40.3, 29.8, 80, 60)
    cam = Camera(intr, look_at(np.array([[0.3, -0.2, 0.5]]), np.zeros((1, 3)))[0])
    depth = rng.uniform(0.3, 0.9, intr.shape).astype(np.float32)
    depth[0, :10] = 0
    depth[1, :3] = np.nan
    pts_w = backproject(depth, cam, "world")
    pts_c = backproject(depth, intr, "camera")
    assert pts_w.shape == (80 * 60 - 13, 3)
    uv, z = cam.project(pts_w)
    valid = np.isfinite(depth) & (depth > 0)
    v, u = np.nonzero(valid)
    np.testing.assert_allclose(uv, np.c_[u, v], atol=1e-6)
    np.testing.assert_allclose(z, depth[valid], rtol=1e-6)
    organised = backproject_image(depth, intr)
    np.testing.assert_allclose(organised[valid], pts_c, atol=1e-12)
    assert np.all(np.isnan(organised[~valid]))
    with pytest.raises(InputError, match="does not match"):
        backproject(depth[:10], cam)
    with pytest.raises(InputError, match="needs a Camera"):
        backproject(depth, intr, "world")


def test_workspace_crop_and_normalisation():
    pts = np.array([
        [0.0, 0.0, 0.05],     # kept
        [0.11, -0.11, 0.22],  # kept: bounds inclusive
        [0.0, 0.0, 0.002],    # table: z must be > 0.002
        [0.0, 0.0, 0.0021],   # kept
        [0.111, 0.0, 0.1],    # outside x
        [0.0, -0.12, 0.1],    # outside y
        [0.0, 0.0, 0.221],    # too high
    ])
    assert workspace_mask(pts).tolist() == [True, True, False, True, False, False, False]
    out = preprocess_cloud(pts)
    assert out.dtype == np.float32 and out.shape == (3, 3)
    np.testing.assert_allclose(out, pts[[0, 1, 3]] / np.array([0.11, 0.11, 0.22]), rtol=1e-6)
    np.testing.assert_allclose(denormalise_cloud(normalise_cloud(pts)), pts, atol=1e-15)
    assert np.abs(out).max() <= 1.0


def test_preprocess_sampling(rng):
    pts = np.c_[rng.uniform(-0.2, 0.2, (3000, 2)), rng.uniform(-0.05, 0.3, 3000)]
    cfg = CloudConfig(n_points=256)
    a = preprocess_indices(pts, cfg, np.random.default_rng(1))
    assert a.shape == (256,) and workspace_mask(pts[a]).all() and len(set(a)) == 256
    np.testing.assert_array_equal(a, preprocess_indices(pts, cfg, np.random.default_rng(1)))
    r = preprocess_indices(pts, cfg.replace(sampling="random"), np.random.default_rng(1))
    assert r.shape == (256,) and workspace_mask(pts[r]).all()
    # FPS covers the cropped cloud better than random sampling (smaller covering radius).
    from scipy.spatial import cKDTree

    kept = pts[workspace_mask(pts)]
    cover = [cKDTree(pts[i]).query(kept)[0].max() for i in (a, r)]
    assert cover[0] < cover[1]
    with pytest.raises(InputError, match="no point"):
        preprocess_cloud(pts[:1] * 0 + 5, cfg)
    with pytest.raises(InputError, match="NaN"):
        preprocess_cloud(np.full((3, 3), np.nan))
    with pytest.raises(ConfigError, match="n_points"):
        CloudConfig(n_points=0)
