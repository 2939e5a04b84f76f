"""GPNet network pieces: shapes, anchors, disc neighbourhoods vs naive, pooling, input checks."""

import math
from unittest import mock

import numpy as np
import pytest
import torch

from gpnet.errors import ConfigError, GpnetError
from gpnet.model.anchors import anchor_radius, anchors_in_bbox, grid_anchors
from gpnet.model.network import GPNet, GPNetConfig, prepare_cloud, unique_rows
from gpnet.model.proposals import (
    disc_neighbourhood,
    disc_neighbourhood_naive,
    point_candidates,
    point_candidates_dense,
    pool_neighbourhood,
    proposal_pairs,
)
from gpnet.model.synthetic import synthetic_view


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def tiny():
    torch.manual_seed(0)
    return GPNet(GPNetConfig.tiny()).eval()


@pytest.fixture(scope="module")
def cloud():
    return prepare_cloud(synthetic_view(1, num_points=700)["points"], GPNetConfig.tiny())


def test_grid_anchors_geometry():
    g = grid_anchors().double()
    assert g.shape == (1000, 3)
    assert torch.allclose(g[:, :2].min(0).values, torch.tensor([-0.099, -0.099], dtype=torch.float64))
    assert torch.allclose(g[:, 2].max(), torch.tensor(0.209, dtype=torch.float64))
    assert math.isclose(anchor_radius(), 0.022 * math.sqrt(3))
    d = torch.cdist(g, g)
    assert torch.allclose(d[d > 0].min(), torch.tensor(0.022, dtype=torch.float64))


def test_anchors_inside_bbox_and_capped():
    g = grid_anchors()
    pts = torch.tensor([[-0.03, -0.02, 0.0], [0.05, 0.04, 0.1]])
    a = anchors_in_bbox(pts, g, margin=0.0, max_anchors=400)
    assert len(a) > 0 and ((a >= pts.min(0).values) & (a <= pts.max(0).values)).all()
    big = torch.tensor([[-0.11, -0.11, 0.0], [0.11, 0.11, 0.22]])
    assert anchors_in_bbox(big, g, 0.0, 400).shape == (400, 3)
    thin = torch.tensor([[0.001, -0.05, 0.01], [0.002, 0.05, 0.1]])  # between two cell centres in x
    assert len(anchors_in_bbox(thin, g, 0.0, 400)) == 0
    assert len(anchors_in_bbox(thin, g, 0.011, 400)) > 0


def test_disc_neighbourhood_matches_naive():
    rng = np.random.default_rng(0)
    pts = torch.tensor(rng.uniform(0, 0.03, (400, 3)), dtype=torch.float64)
    ci = torch.tensor(rng.integers(0, 400, 60))
    towards = torch.tensor(rng.uniform(-0.05, 0.08, (60, 3)), dtype=torch.float64)
    for k in (5, 40):
        hood = disc_neighbourhood(pts, ci, towards, 0.011, k, cap=400)
        idx, ok = hood.dense(k)
        n_idx, n_ok = disc_neighbourhood_naive(pts.numpy(), ci.numpy(), towards.numpy(), 0.011, k)
        np.testing.assert_array_equal(ok.numpy(), n_ok)
        np.testing.assert_array_equal(idx.numpy(), n_idx)
        assert (hood.count >= 1).all() and (hood.count <= k).all()
        # the contact itself is always in its neighbourhood
        assert all(int(c) in set(idx[q][ok[q]].tolist()) for q, c in enumerate(ci))


@pytest.mark.parametrize("cap", [400, 12])
def test_point_candidates_kdtree_matches_dense_twin(cap):
    """The CPU k-d tree path and the dense path give the same neighbour sets (and, with a
    small cap, the same nearest ``cap``), except for pairs within float error of the radius."""
    rng = np.random.default_rng(4)
    pts = torch.tensor(rng.uniform(-0.03, 0.03, (1500, 3)), dtype=torch.float32)
    fast, slow = point_candidates(pts, 0.011, cap), point_candidates_dense(pts, 0.011, cap)
    assert fast.valid.sum() > 5 * len(pts) and fast.index.shape[1] <= cap
    differ = 0
    for i in range(len(pts)):
        a = set(fast.index[i][fast.valid[i]].tolist())
        b = set(slow.index[i][slow.valid[i]].tolist())
        for j in a ^ b:  # only boundary pairs (or the cap's tie) may differ
            d = float((pts[i] - pts[j]).norm())
            sorted_d = np.sort((pts[i] - pts[list(a | b)]).norm(dim=-1).numpy())
            assert abs(d - 0.011) < 1e-6 or abs(d - sorted_d[min(cap, len(sorted_d)) - 1]) < 1e-6
            differ += 1
    assert differ <= 4
    row = fast.index[0][fast.valid[0]]
    assert torch.all(row[1:] > row[:-1])  # increasing point index within a row
    assert torch.allclose(fast.distance[fast.valid], (pts[:, None] - pts[fast.index]).norm(dim=-1)[fast.valid])


@pytest.mark.parametrize("cap", [400, 12])
def test_compact_candidates_round_trip(cap):
    """compact → expand gives the same candidates exactly; on a rotated copy of the cloud the
    lists are kept and the distances are those of the rotated points."""
    from gpnet.model.augment import yaw_matrix

    rng = np.random.default_rng(5)
    pts = torch.tensor(rng.uniform(-0.03, 0.03, (1200, 3)), dtype=torch.float32)
    full = point_candidates(pts, 0.011, cap)
    small = full.compact()
    assert small.cols.dtype == torch.int16 and small.cols.numel() == int(full.valid.sum()) > 5 * len(pts)
    back = small.expand(pts)
    assert torch.equal(back.index, full.index) and torch.equal(back.valid, full.valid)
    assert torch.equal(back.distance, full.distance)
    turned = pts @ torch.tensor(yaw_matrix(0.9), dtype=torch.float32).T
    moved = small.expand(turned)
    assert torch.equal(moved.index, full.index)
    assert torch.allclose(moved.distance[moved.valid], full.distance[full.valid], atol=1e-7)
    assert not torch.equal(moved.distance, full.distance)  # measured in the rotated points
    with pytest.raises(ValueError, match="1200 points"):
        small.expand(pts[:10])


def test_disc_is_flattened_along_the_axis():
    # p at the origin, anchor along +z: a point 0.008 m across the axis is in, 0.008 m along it is not
    pts = torch.tensor([[0.0, 0.0, 0.0], [0.008, 0.0, 0.0], [0.0, 0.0, 0.008], [0.0, 0.0, 0.005]])
    hood = disc_neighbourhood(pts, torch.tensor([0]), torch.tensor([[0.0, 0.0, 0.05]]), 0.011, 10)
    assert sorted(hood.cols.tolist()) == [0, 1, 3]


def test_pooling_matches_reference_with_gradients():
    rng = np.random.default_rng(2)
    pts = torch.tensor(rng.uniform(0, 0.02, (200, 3)))
    ci = torch.tensor(rng.integers(0, 200, 30))
    hood = disc_neighbourhood(pts, ci, torch.tensor(rng.uniform(-0.05, 0.05, (30, 3))), 0.011, 16)
    f = torch.randn(200, 4, dtype=torch.float64, requires_grad=True)
    out = pool_neighbourhood(f, hood, 0.011)
    ref = []
    for q in range(30):
        sel = hood.rows == q
        w = 1 - hood.dprime[sel] / 0.011
        ref.append(torch.cat([f[hood.cols[sel]].mean(0), (f[hood.cols[sel]] * (w / w.sum())[:, None]).sum(0)]))
    ref = torch.stack(ref)
    torch.testing.assert_close(out, ref)
    g = torch.randn_like(out)
    torch.testing.assert_close(torch.autograd.grad((out * g).sum(), f)[0], torch.autograd.grad((ref * g).sum(), f)[0])


def test_network_output_shapes(tiny, cloud):
    f = tiny.point_features(cloud)
    assert f.shape == (cloud.shape[0], tiny.config.local_dim)
    a = tiny.anchors(cloud)
    assert 0 < len(a) <= tiny.config.max_anchors
    pi, ai = proposal_pairs(cloud, a, torch.arange(0, cloud.shape[0], 7), tiny.config.pair_radius)
    assert ((cloud[pi] - a[ai]).norm(dim=-1) < tiny.config.pair_radius).all()
    logits, offsets, cos = tiny.score_proposals(cloud, f, pi, a[ai], chunk=100)
    assert logits.shape == (len(pi),) and offsets.shape == (len(pi), 3) and cos.shape == (len(pi),)
    assert offsets.abs().max() < 1 and cos.abs().max() < 1
    centres = tiny.decode_centres(a[ai], offsets)
    assert ((centres - a[ai]).norm(dim=-1) <= tiny.config.anchor_radius * math.sqrt(3) + 1e-6).all()
    g = tiny.score_grasps(cloud, f, pi, centres, cos)
    assert g.shape == (len(pi),)
    # chunking does not change results
    torch.testing.assert_close(tiny.score_proposals(cloud, f, pi, a[ai], chunk=10 ** 6)[0], logits)
    assert f.shape[0] == tiny.point_features(cloud[None])[0].shape[0]



@pytest.mark.parametrize("chunk", [7, 4096])
def test_scoring_several_pitches_pools_once_and_equals_one_row_each(tiny, cloud, chunk):
    """``score_grasps`` with ``(Q, K)`` pitches gives the logits of the ``Q·K`` rows scored one
    pitch each (pair after pair), whatever the chunking."""
    f = tiny.point_features(cloud)
    a = tiny.anchors(cloud)
    pi, ai = proposal_pairs(cloud, a, torch.arange(0, cloud.shape[0], 11), tiny.config.pair_radius)
    centres = tiny.decode_centres(a[ai], tiny.score_proposals(cloud, f, pi, a[ai])[1])
    pitches = torch.stack([torch.rand(len(pi)) * 2 - 1, torch.full((len(pi),), -0.5), torch.full((len(pi),), 0.5)], 1)
    together = tiny.score_grasps(cloud, f, pi, centres, pitches, chunk=chunk)
    one_each = tiny.score_grasps(cloud, f, pi.repeat_interleave(3), centres.repeat_interleave(3, 0), pitches.reshape(-1))
    assert len(pi) > 20 and together.shape == (3 * len(pi),)
    torch.testing.assert_close(together, one_each, rtol=1e-5, atol=1e-6)
    assert not torch.allclose(together[0::3], together[1::3])     # the pitch does change the score



def test_shared_pairs_pool_each_pair_once_with_the_same_logits_and_gradients(tiny, cloud):
    """Rows repeating a (contact, centre) pair at other pitches (a training step's annotated
    grasps): ``shared_pairs=True`` pools each distinct pair once; logits and the gradients
    into the features equal scoring every row on its own."""
    a = tiny.anchors(cloud)
    pi, ai = proposal_pairs(cloud, a, torch.arange(0, cloud.shape[0], 13), tiny.config.pair_radius)
    f0 = tiny.point_features(cloud).detach()
    centres = tiny.decode_centres(a[ai], tiny.score_proposals(cloud, f0, pi, a[ai])[1]).detach()
    rng = torch.Generator().manual_seed(0)
    rows = torch.randint(0, len(pi), (3 * len(pi),), generator=rng)          # pairs repeated, in any order
    cos = torch.rand(len(rows), generator=rng) * 2 - 1
    outs, grads = [], []
    for shared in (False, True):
        f = f0.clone().requires_grad_(True)
        logits = tiny.score_grasps(cloud, f, pi[rows], centres[rows], cos, shared_pairs=shared)
        (logits * torch.linspace(-1, 1, len(rows))).sum().backward()
        outs.append(logits.detach())
        grads.append(f.grad)
    assert len(torch.unique(rows)) < len(rows) and grads[0].abs().sum() > 0
    torch.testing.assert_close(outs[1], outs[0], rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(grads[1], grads[0], rtol=1e-4, atol=1e-6)


def test_default_backbone_shapes():
    torch.manual_seed(0)
    net = GPNet(GPNetConfig()).eval()
    x = prepare_cloud(synthetic_view(2, num_points=1500)["points"], net.config)
    with torch.no_grad():
        assert net.point_features(x).shape == (x.shape[0], 128)
    assert [m.npoint for m in net.backbone.sa] == [1024, 256, 64, 16]


def test_config_round_trip_and_validation():
    for c in (GPNetConfig(), GPNetConfig.compact(), GPNetConfig.tiny()):
        assert GPNetConfig.from_json(c.to_json()) == c
    with pytest.raises(ConfigError):
        GPNetConfig(sa_npoints=(16, 64, 256, 1024))
    with pytest.raises(ConfigError):
        GPNetConfig(norm="batch")
    with pytest.raises(ConfigError):
        GPNetConfig.from_dict({"bogus": 1})
    net = GPNet(GPNetConfig.tiny(norm="layer"))
    assert any(isinstance(m, torch.nn.LayerNorm) for m in net.modules())


@pytest.mark.parametrize("points, match", [
    (np.zeros((0, 3)), "empty"),
    (np.full((600, 3), np.nan), "non-finite"),
    (np.zeros((600, 2)), "shape"),
    (np.random.default_rng(0).uniform([-0.05, -0.05, 0.01], [0.05, 0.05, 0.1], (40, 3)), "at least 64"),
    (np.random.default_rng(0).uniform([-0.05, -0.05, -0.01], [0.05, 0.05, 0.0], (600, 3)), "at least 64"),
])
def test_bad_clouds_raise_clear_errors(points, match):
    with pytest.raises(GpnetError, match=match):
        prepare_cloud(points, GPNetConfig.tiny())


def test_small_clouds_are_padded_by_repetition_and_predict():
    cfg = GPNetConfig.tiny()
    pts = np.random.default_rng(0).uniform([-0.05, -0.05, 0.01], [0.05, 0.05, 0.1], (100, 3))
    x = prepare_cloud(pts, cfg)
    assert x.shape == (cfg.backbone_points, 3)
    assert torch.equal(x[:100], torch.from_numpy(pts.astype(np.float32)))
    assert torch.equal(torch.unique(x, dim=0), torch.unique(x[:100], dim=0))  # copies only


def test_prepare_cloud_crops_and_subsamples():
    cfg = GPNetConfig.tiny()
    pts = np.random.default_rng(0).uniform([-0.2, -0.2, -0.01], [0.2, 0.2, 0.3], (20000, 3))
    x = prepare_cloud(pts, cfg, seed=1)
    assert x.shape == (cfg.max_points, 3) and x.dtype == torch.float32
    assert (x[:, 2] > cfg.table_height).all() and (x[:, :2].abs() <= 0.11).all() and (x[:, 2] <= 0.22).all()
    torch.testing.assert_close(prepare_cloud(pts, cfg, seed=1), x)


def test_group_max_matches_amax_with_padding_repeats_and_relu_zeros():
    """group_max (max with indices) gives amax's values and, through a gather with the ball
    query's repeated padding slots and a ReLU, the same gradient to the point features."""
    from gpnet.model.backbone import group_max
    from gpnet.model.ops.group_points import group_points

    gen = torch.Generator().manual_seed(0)
    feats = torch.randn(1, 40, 8, generator=gen)
    index = torch.randint(0, 40, (1, 12, 6), generator=gen)
    index[0, :, 4:] = index[0, :, :1]            # padding: the first neighbour repeated
    weight = torch.randn(8, 8, generator=gen)
    grads = []
    for pool in (group_max, lambda t: t.amax(dim=2)):
        f = feats.clone().requires_grad_()
        out = pool(torch.relu(group_points(f, index) @ weight))
        (out * torch.arange(out.numel(), dtype=out.dtype).reshape(out.shape)).sum().backward()
        grads.append((out.detach(), f.grad))
    assert torch.equal(grads[0][0], grads[1][0])
    assert grads[0][1].abs().sum() > 0 and torch.allclose(grads[0][1], grads[1][1], atol=1e-6)


@pytest.mark.parametrize("norm", ["none", "layer"])
def test_backbone_first_layers_per_point_equal_the_methods_grouped_form(norm):
    """SetAbstractionMSG / FeaturePropagation apply their first (affine) layer per point
    before gathering or interpolating: the same values and gradients as ``forward_reference``
    (group [xyz − centre, features] or interpolate-and-concatenate, then the whole MLP)."""
    from gpnet.model import backbone

    torch.manual_seed(1)
    cfg = GPNetConfig.tiny(norm=norm)
    net = GPNet(cfg).double()
    x = prepare_cloud(synthetic_view(2, num_points=900)["points"], cfg).double()
    outputs = []
    for reference in (False, True):
        sa = backbone.SetAbstractionMSG.forward_reference if reference else backbone.SetAbstractionMSG.forward
        fp = backbone.FeaturePropagation.forward_reference if reference else backbone.FeaturePropagation.forward
        net.zero_grad()
        with mock.patch.object(backbone.SetAbstractionMSG, "forward", sa), \
                mock.patch.object(backbone.FeaturePropagation, "forward", fp):
            f = net.point_features(x)
        (f * torch.linspace(-1, 1, f.numel(), dtype=f.dtype).reshape(f.shape)).sum().backward()
        outputs.append((f.detach(), [p.grad.clone() for p in net.backbone.parameters()]))
    (f_new, g_new), (f_ref, g_ref) = outputs
    assert f_new.abs().max() > 0 and len(g_new) == len(list(net.backbone.parameters()))
    torch.testing.assert_close(f_new, f_ref, rtol=1e-9, atol=1e-12)
    for a, b in zip(g_new, g_ref):
        torch.testing.assert_close(a, b, rtol=1e-9, atol=1e-12)
    assert sum(float(g.abs().sum()) for g in g_new) > 0


def test_unique_rows_is_torch_unique_with_first_occurrences():
    gen = torch.Generator().manual_seed(0)
    for n in (0, 1, 7, 500):
        key = torch.randint(0, 3, (n, 4), generator=gen).double()   # many repeated rows
        inverse, first = unique_rows(key)
        distinct, expected = torch.unique(key, dim=0, return_inverse=True)
        assert torch.equal(inverse, expected.reshape(-1)) and torch.equal(key[first], distinct)
        # the first row holding each distinct one
        lowest = [int(torch.nonzero((key == row).all(1))[0]) for row in distinct]
        assert first.tolist() == lowest
    assert len(unique_rows(key)[1]) < 500
