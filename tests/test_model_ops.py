"""PointNet++ ops against their naive twins, and their shapes."""

import numpy as np
import pytest
import torch
from hypothesis import given, settings, strategies as st

from gpnet.model.ops import (ball_query, ball_query_naive, estimate_normals, estimate_normals_naive,
                             farthest_point_sample, farthest_point_sample_naive,
                             group_points, group_points_naive, three_nn_interpolate, three_nn_interpolate_naive)


def _cloud(seed, b, n):
    return torch.tensor(np.random.default_rng(seed).uniform(-1, 1, (b, n, 3)), dtype=torch.float64)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), b=st.integers(1, 3), n=st.integers(1, 40), frac=st.floats(0.05, 1.0))
def test_fps_matches_naive(seed, b, n, frac):
    xyz = _cloud(seed, b, n)
    m = max(1, int(frac * n))
    out = farthest_point_sample(xyz, m)
    assert out.shape == (b, m) and out.dtype == torch.long
    np.testing.assert_array_equal(out.numpy(), farthest_point_sample_naive(xyz.numpy(), m))


def test_fps_picks_distinct_points_and_rejects_bad_npoint():
    xyz = _cloud(1, 2, 50).float()
    idx = farthest_point_sample(xyz, 50)
    assert all(len(set(row.tolist())) == 50 for row in idx)
    with pytest.raises(ValueError):
        farthest_point_sample(xyz, 51)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), b=st.integers(1, 2), n=st.integers(1, 40), m=st.integers(1, 10),
       radius=st.floats(0.05, 1.5), k=st.integers(1, 12))
def test_ball_query_matches_naive(seed, b, n, m, radius, k):
    xyz = _cloud(seed, b, n)
    centres = _cloud(seed + 1, b, m) * 0.5
    out = ball_query(xyz, centres, radius, k)
    assert out.shape == (b, m, k)
    np.testing.assert_array_equal(out.numpy(), ball_query_naive(xyz.numpy(), centres.numpy(), radius, k))


def test_group_points_matches_naive():
    f = torch.randn(2, 30, 5)
    idx = torch.randint(0, 30, (2, 7, 4))
    out = group_points(f, idx)
    assert out.shape == (2, 7, 4, 5)
    np.testing.assert_array_equal(out.numpy(), group_points_naive(f.numpy(), idx.numpy()))


@pytest.mark.parametrize("m", [1, 2, 3, 17])
def test_three_nn_interpolate_matches_naive(m):
    unknown, known = _cloud(3, 2, 25), _cloud(4, 2, m)
    feats = torch.randn(2, m, 6, dtype=torch.float64)
    out = three_nn_interpolate(unknown, known, feats)
    assert out.shape == (2, 25, 6)
    np.testing.assert_allclose(out.numpy(), three_nn_interpolate_naive(unknown.numpy(), known.numpy(), feats.numpy()),
                               rtol=1e-9, atol=1e-12)


def test_three_nn_interpolate_reproduces_known_points():
    known = _cloud(5, 1, 10)
    feats = torch.randn(1, 10, 3, dtype=torch.float64)
    np.testing.assert_allclose(three_nn_interpolate(known, known, feats).numpy(), feats.numpy(), atol=1e-6)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(4, 60), k=st.integers(3, 20))
def test_normals_match_naive(seed, n, k):
    pts = np.random.default_rng(seed).uniform(-1, 1, (n, 3))
    fast = estimate_normals(torch.tensor(pts), k, chunk=7).numpy()
    naive = estimate_normals_naive(pts, k)
    assert np.allclose(np.linalg.norm(fast, axis=1), 1.0)
    # eigenvectors of (nearly) repeated eigenvalues are not unique: compare where the patch is clearly flat
    c = []
    for p in pts:
        nb = pts[np.argsort(np.linalg.norm(pts - p, axis=1), kind="stable")[:min(k, n)]]
        w = np.linalg.eigvalsh(np.cov((nb - nb.mean(0)).T, bias=True))
        c.append(w[1] - w[0] > 1e-3 * max(w[2], 1e-12))
    c = np.array(c)
    np.testing.assert_allclose(fast[c], naive[c], atol=1e-6)


def test_normals_of_a_sphere_point_outward_and_of_a_plane_along_z():
    rng = np.random.default_rng(0)
    d = rng.normal(size=(800, 3))
    sphere = d / np.linalg.norm(d, axis=1, keepdims=True) * 0.05 + [0.1, 0.0, 0.1]
    n = estimate_normals(torch.tensor(sphere, dtype=torch.float32), 16).numpy()
    radial = (sphere - [0.1, 0.0, 0.1]) / 0.05
    assert np.einsum("ij,ij->i", n, radial).min() > 0.95
    plane = np.c_[rng.uniform(-0.1, 0.1, (300, 2)), np.zeros(300)]
    npl = estimate_normals(torch.tensor(plane[None]), 12)[0].numpy()   # batched input
    assert np.abs(npl[:, 2]).min() > 0.999
    sub = torch.tensor([3, 0, 3, 799])
    full = estimate_normals(torch.tensor(sphere), 16)
    torch.testing.assert_close(estimate_normals(torch.tensor(sphere), 16, query_index=sub), full[sub])
    with pytest.raises(ValueError):
        estimate_normals(torch.tensor(sphere)[None], 16, query_index=sub)


def test_normals_face_the_camera_on_a_bowls_inner_wall():
    """A hemispherical bowl seen from above: the visible inner wall's normals point up into
    the bowl (towards the camera), where orienting away from the centroid flips them."""
    rng = np.random.default_rng(3)
    theta = rng.uniform(0, 2 * np.pi, 3000)
    phi = rng.uniform(np.pi / 2 + 0.2, np.pi, 3000)   # the lower half of a sphere of radius 5 cm: the inside
    inner = 0.05 * np.stack([np.sin(phi) * np.cos(theta), np.sin(phi) * np.sin(theta), np.cos(phi)], 1)
    camera = np.array([0.0, 0.0, 0.4])
    towards = estimate_normals(torch.tensor(inner), 16, viewpoint=camera).numpy()
    centre_facing = -inner / np.linalg.norm(inner, axis=1, keepdims=True)  # the true normal of the inner wall
    assert np.mean(np.sum(towards * centre_facing, 1) > 0.9) > 0.99
    assert np.all(np.sum(towards * (camera - inner), 1) >= 0)
    away = estimate_normals(torch.tensor(inner), 16).numpy()  # no camera: away from the centroid
    assert np.mean(np.sum(away * centre_facing, 1) < 0) > 0.5  # wrong on most of the concave wall
    naive = estimate_normals_naive(inner[:200], 16, viewpoint=camera)
    fast = estimate_normals(torch.tensor(inner[:200]), 16, viewpoint=camera).numpy()
    np.testing.assert_allclose(np.abs(np.sum(naive * fast, 1)), 1.0, atol=1e-6)
    np.testing.assert_array_equal(np.sign(np.sum(naive * (camera - inner[:200]), 1)),
                                  np.sign(np.sum(fast * (camera - inner[:200]), 1)))
    # batched with one viewpoint per cloud, and the query_index path
    batch = estimate_normals(torch.tensor(np.stack([inner[:300], inner[300:600]])), 16,
                             viewpoint=np.stack([camera, camera])).numpy()
    np.testing.assert_allclose(batch[0], estimate_normals(torch.tensor(inner[:300]), 16, viewpoint=camera).numpy())
    sub = torch.tensor([0, 5, 17])
    np.testing.assert_allclose(estimate_normals(torch.tensor(inner), 16, query_index=sub, viewpoint=camera).numpy(),
                               towards[[0, 5, 17]])


def test_normals_nearest_neighbours_by_tree_equal_the_dense_scan():
    """The k-d tree (CPU) and the dense scan (other devices) find the same neighbours in the same order."""
    from gpnet.model.ops.normals import nearest_indices

    rng = np.random.default_rng(3)
    cloud = torch.tensor(rng.uniform(0, 0.1, (700, 3)))
    queries = cloud[torch.tensor(rng.integers(0, 700, 90))]
    tree, dense = nearest_indices(cloud, queries, 16, 32, tree=True), nearest_indices(cloud, queries, 16, 32, tree=False)
    assert tree.shape == (90, 16) and torch.equal(tree, dense)
    assert nearest_indices(cloud, queries[:0], 16, 32, tree=False).shape == (0, 16)
