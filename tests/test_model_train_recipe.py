"""The training recipe's speed-ups and departures: the geometry cache gives the same loss,
yaw augmentation keeps labels valid, repeat weighting equals repetition, the cosine
schedule, and the inference-distribution validation on views with a known answer."""

import math
from unittest import mock

import numpy as np
import pytest
import torch

from gpnet.data.labels import LabelConfig, view_targets
from gpnet.grasp import Grasps
from gpnet.model.augment import rotate_view, yaw_matrix
from gpnet.model.batch import as_view
from gpnet.model.inference import PredictConfig, decode_grasps
from gpnet.model.losses import StepTargets, gpnet_loss, sample_step_targets
from gpnet.model.network import GPNet, GPNetConfig, prepare_cloud
from gpnet.model.synthetic import synthetic_views
from gpnet.model.train import (
    GeometryCache,
    TrainConfig,
    _step_loss,
    _view_step_inputs,
    evaluate_inference,
    inference_metrics,
    learning_rate,
)

TINY = GPNetConfig.tiny()
pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def views():
    return [as_view(v) for v in synthetic_views(2, 2, seed=0, num_points=600)]


@pytest.fixture(scope="module")
def model():
    torch.manual_seed(0)
    return GPNet(TINY).eval()


def _loss(model, view, config, cache, yaw=0.0, seed=3):
    x, st, plan, candidates = _view_step_inputs(model, view, config, np.random.default_rng(seed), "cpu", 0, cache, (0, -1), yaw)
    terms, _ = _step_loss(model, model, x, st, config, plan, candidates)
    return {k: float(v.detach()) for k, v in terms.items()}, plan


def test_cached_and_uncached_steps_give_the_same_loss(model, views):
    config = TrainConfig(proposals_per_view=256, grasps_per_view=128, decoded_grasps_per_view=16)
    cache = GeometryCache()
    plain, _ = _loss(model, views[0], config, None)
    first, _ = _loss(model, views[0], config, cache)
    again, plan = _loss(model, views[0], config, cache)  # from the cache now
    assert len(cache.entries) == 1 and plan is not None and plain["total"] > 0
    x0 = prepare_cloud(views[0].points, TINY, seed=0)
    fresh_lists = model.candidates(x0)
    cached_lists = cache.entries[(0, -1)][2].expand(x0)   # the step used these, not a fresh k-d tree
    assert torch.equal(fresh_lists.index, cached_lists.index) and torch.equal(fresh_lists.distance, cached_lists.distance)
    assert plain == first == again
    # a yawed step reuses the cache: same plan as computed afresh on the rotated cloud
    x = prepare_cloud(views[0].points, TINY, seed=0)
    r = torch.tensor(yaw_matrix(0.7), dtype=torch.float32)
    fresh = model.plan(x @ r.T)
    cached = cache.entries[(0, -1)][1].to("cpu")
    same = [torch.equal(a, b) for a, b in zip(fresh.centres, cached.centres)]
    same += [torch.equal(a, b) for la, lb in zip(fresh.groups, cached.groups) for a, b in zip(la, lb)]
    same += [torch.equal(a, b) for a, b in zip(fresh.interp_index, cached.interp_index)]
    assert all(same) and len(same) == 4 + 8 + 4
    # ... and the cached mapping of the annotations onto the points, its centres turned
    import gpnet.model.train as train_module

    with mock.patch.object(train_module, "map_view_grasps", wraps=train_module.map_view_grasps) as mapping:
        yawed_cached, _ = _loss(model, views[0], config, cache, yaw=0.7)
        assert mapping.call_count == 0
        yawed_plain, _ = _loss(model, views[0], config, None, yaw=0.7)
        assert mapping.call_count == 1
    assert yawed_cached["total"] == pytest.approx(yawed_plain["total"], rel=1e-5)
    assert yawed_cached["total"] != pytest.approx(plain["total"], rel=1e-3)   # the yaw changed the step


def test_a_rotated_views_targets_decode_to_the_rotated_grasps(model, views):
    """Targets of the yawed view = the yawed targets of the original view: the same positive
    (point, anchor-relative) structure, and each target decodes to the rotated grasp."""
    view = views[1]
    angle = 1.1
    r = yaw_matrix(angle)
    turned = rotate_view(view, r)
    x = prepare_cloud(view.points, TINY, seed=0).double().numpy()
    xr = prepare_cloud(turned.points, TINY, seed=0).double().numpy()
    assert np.allclose(xr, x @ r.T, atol=1e-6)
    cfg = LabelConfig(anchor_radius=TINY.anchor_radius)
    # anchors rotated with the cloud: the targets must rotate with it
    anchors = model.anchors(torch.from_numpy(x).float()).double().numpy()
    t0 = view_targets(x, view.gt_contacts, view.gt_centres, view.gt_cos, view.gt_success, anchors, cfg)
    t1 = view_targets(xr, turned.gt_contacts, turned.gt_centres, turned.gt_cos, turned.gt_success, anchors @ r.T, cfg)
    assert t0.num_positive_pairs > 10 and t0.grasp_success.sum() > 0
    assert np.array_equal(t0.pos_point, t1.pos_point) and np.array_equal(t0.pos_anchor, t1.pos_anchor)
    assert np.allclose(t1.pos_offset, t0.pos_offset @ r.T, atol=1e-9)
    assert np.allclose(t1.grasp_cos, t0.grasp_cos, atol=1e-9)  # contact-relative: no flips
    flipped = ~np.isclose(turned.gt_cos, view.gt_cos)
    assert flipped.any() and np.allclose(turned.gt_cos[flipped], -view.gt_cos[flipped])  # horizontal axes
    # decoded targets (contact, centre, contact-relative cos) are the rotated annotated grasps
    ok = t1.grasp_success
    g0 = decode_grasps(x[t0.grasp_point[ok]], t0.grasp_centre[ok], t0.grasp_cos[ok], np.ones(ok.sum()))
    g1 = decode_grasps(xr[t1.grasp_point[ok]], t1.grasp_centre[ok], t1.grasp_cos[ok], np.ones(ok.sum()))
    assert np.allclose(g1.centres, g0.centres @ r.T, atol=1e-9)
    assert np.allclose(g1.rotations, np.einsum("ij,njk->nik", r, g0.rotations), atol=1e-6)
    # and those are the annotated grasps (rotated), up to the contact tolerance
    src = turned.gt_centres[t1.grasp_index[ok]]
    assert np.allclose(g1.centres, src, atol=1e-9)


def _st(n_pos, label_rows, weights=None):
    q = len(label_rows)
    st = StepTargets(
        prop_point=torch.zeros(q, dtype=torch.long), prop_anchor=torch.zeros(q, 3),
        prop_label=torch.tensor(label_rows, dtype=torch.float32),
        prop_offset=torch.linspace(-0.5, 0.5, 3 * q).reshape(q, 3),
        prop_cos=torch.full((q, 9), 0.3), prop_cos_mask=torch.tensor([[v > 0.5] + [False] * 8 for v in label_rows]),
        grasp_point=torch.zeros(2, dtype=torch.long), grasp_centre=torch.zeros(2, 3), grasp_cos=torch.zeros(2),
        grasp_label=torch.tensor([1.0, 0.0]), grasp_weight=torch.ones(2),
        prop_weight=None if weights is None else torch.tensor(weights, dtype=torch.float32))
    return st


def test_repeat_weighting_equals_repetition():
    rng = np.random.default_rng(0)
    logits, offsets, cos = torch.tensor(rng.normal(size=3)), torch.tensor(rng.normal(size=(3, 3))) * 0.1, \
        torch.tensor(rng.uniform(-1, 1, 3))
    logits, offsets, cos = logits.float(), offsets.float(), cos.float()
    rep = [0, 0, 0, 1, 2]  # positive 0 three times, negatives once
    weighted = _st(1, [1, 0, 0], [3.0, 1.0, 1.0])
    repeated = _st(1, [1, 1, 1, 0, 0])
    for name in ("prop_offset", "prop_cos"):
        setattr(repeated, name, getattr(weighted, name)[rep])
    for mode in ("mean", "original"):
        a = gpnet_loss(logits, offsets, cos, torch.zeros(2), weighted, 1.0, 1.0, offset_loss=mode)
        b = gpnet_loss(logits[rep], offsets[rep], cos[rep], torch.zeros(2), repeated, 1.0, 1.0, offset_loss=mode)
        for k in ("antipodal", "offset", "angle", "total"):
            assert float(a[k]) == pytest.approx(float(b[k]), rel=1e-6), (mode, k)
    # the original offset loss sums the components: 3x the mean on the same rows
    a = gpnet_loss(logits, offsets, cos, torch.zeros(2), weighted, 1.0, 1.0, offset_loss="mean")
    b = gpnet_loss(logits, offsets, cos, torch.zeros(2), weighted, 1.0, 1.0, offset_loss="original")
    assert float(b["offset"]) == pytest.approx(3 * float(a["offset"]), rel=1e-6)


def test_sampling_weights_scarce_examples_instead_of_repeating(model, views):
    x = prepare_cloud(views[0].points, TINY, seed=0)
    anchors = model.anchors(x)
    t = view_targets(x.numpy(), views[0].gt_contacts, views[0].gt_centres, views[0].gt_cos, views[0].gt_success,
                     anchors.numpy(), LabelConfig(anchor_radius=TINY.anchor_radius))
    n = 4 * t.num_positive_pairs  # more positives wanted than there are
    st = sample_step_targets(x, anchors, t, np.random.default_rng(0), 2 * n, 0.5, 200, 0.5, 0.25, TINY.pair_radius,
                             weight_repeats=True)
    pos = st.prop_label > 0.5
    assert int(pos.sum()) == t.num_positive_pairs
    assert torch.allclose(st.prop_weight[pos], torch.full((int(pos.sum()),), 4.0))
    assert float(st.prop_weight[pos].sum()) == pytest.approx(n)
    plain = sample_step_targets(x, anchors, t, np.random.default_rng(0), 2 * n, 0.5, 200, 0.5, 0.25, TINY.pair_radius)
    assert int((plain.prop_label > 0.5).sum()) == n and torch.all(plain.prop_weight == 1)
    assert float(st.grasp_weight.sum()) == pytest.approx(200)


def test_cosine_schedule():
    c = TrainConfig(lr=1e-3, lr_schedule="cosine", lr_min_fraction=0.1)
    lrs = [learning_rate(c, s, 11) for s in range(11)]
    assert lrs[0] == pytest.approx(1e-3) and lrs[-1] == pytest.approx(1e-4) and lrs[5] == pytest.approx(5.5e-4)
    assert all(a >= b for a, b in zip(lrs, lrs[1:]))
    assert learning_rate(TrainConfig(lr=1e-3), 7, 11) == 1e-3


def test_inference_validation_on_views_with_a_known_answer(model, views, monkeypatch):
    """Pair precision/recall against a brute-force count, and rule success@10 % of 100 when
    the pipeline returns the view's own successful grasps, 0 when it returns them 5 cm off."""
    import gpnet.model.inference as inference

    view = views[0]
    ok = view.gt_success
    gt = Grasps.from_contacts(view.gt_contacts[ok, 0], view.gt_contacts[ok, 1], np.arccos(view.gt_cos[ok]))
    monkeypatch.setattr(inference, "predict_cloud", lambda *a, **k: gt.replace(scores=np.ones(len(gt))))
    every_pair = PredictConfig(max_proposals=100_000)
    sums = evaluate_inference(model, [view], [0], "cpu", seed=0, predict_config=every_pair)
    m = inference_metrics(sums)
    assert m["val_inference_views"] == 1 and m["val_rule_success10"] == 100.0 and m["val_grasps_mean"] == len(gt)
    # brute force over every pair of this (small) view
    x = prepare_cloud(view.points, TINY, seed=0)
    anchors = model.anchors(x)
    t = view_targets(x.numpy(), view.gt_contacts, view.gt_centres, view.gt_cos, view.gt_success, anchors.numpy(),
                     LabelConfig(anchor_radius=TINY.anchor_radius))
    positive = {(int(p), int(a)) for p, a in zip(t.pos_point, t.pos_anchor)}
    with torch.no_grad():
        feats = model.point_features(x)
        d = np.linalg.norm(x.double().numpy()[:, None] - anchors.double().numpy()[None], axis=-1)
        pairs = list(zip(*np.nonzero(d < TINY.pair_radius)))
        assert len(pairs) > 10_000  # more than the default subset: every pair is scored here
        pi = torch.tensor([int(p) for p, _ in pairs])
        ai = torch.tensor([int(a) for _, a in pairs])
        logits, _, _ = model.score_proposals(x, feats, pi, anchors[ai])
    pred = (logits > 0).numpy()
    truth = np.array([(int(p), int(a)) in positive for p, a in pairs])
    tp, fp, fn = (pred & truth).sum(), (pred & ~truth).sum(), (~pred & truth).sum()
    assert truth.sum() > 0 and sums[1:4].tolist() == [tp, fp, fn]
    shifted = gt.replace(centres=gt.centres + [0.05, 0.0, 0.0], scores=np.ones(len(gt)))
    monkeypatch.setattr(inference, "predict_cloud", lambda *a, **k: shifted)
    assert inference_metrics(evaluate_inference(model, [view], [0], "cpu", seed=0))["val_rule_success10"] == 0.0
    assert math.isfinite(m["val_pairs_precision"]) or tp + fp == 0


@pytest.fixture(scope="module")
def small_dataset(tmp_path_factory, bundled_sources):
    """A two-object gpnet dataset (one scene, two 160x120 views each): depth images to add noise to."""
    import shutil

    from factory_configs import small_generate_config
    from gpnet.data.generate import generate

    sources = tmp_path_factory.mktemp("noise-sources")
    for name in ("box-s0-000", "can-s0-000"):
        shutil.copyfile(bundled_sources(0) / f"{name}.obj", sources / f"{name}.obj")
    out = tmp_path_factory.mktemp("noise-ds") / "ds"
    generate(out, sources, small_generate_config(views=2, pairs=40, pitches=2, size=(160, 120), seed=4,
                                                 engine="mujoco"))
    return out


def test_depth_noise_reads_every_view_through_the_noise_model(small_dataset, tmp_path):
    """``depth_noise``: the same annotations on noisy clouds, seeded per view (the same noise
    every epoch), refused where there is no depth image; a run records it."""
    import json

    from gpnet.data import GraspViewDataset
    from gpnet.errors import ConfigError
    from gpnet.model.batch import open_source
    from gpnet.model.train import train
    from gpnet.render import DepthNoise

    noise = DepthNoise(enabled=True)
    plain = open_source(str(small_dataset))
    noisy, again = (open_source(str(small_dataset), noise=noise, noise_seed=3) for _ in range(2))
    other = open_source(GraspViewDataset(small_dataset, split="train"), noise=noise, noise_seed=4)
    assert plain.noise is None and len(noisy) == len(plain) > 0
    for i in range(len(plain)):
        a, b = plain[i], noisy[i]
        np.testing.assert_array_equal(a["gt_contacts"], b["gt_contacts"])            # the labels are the view's
        assert len(b["points"]) > 50
        np.testing.assert_array_equal(b["points"], again[i]["points"])                # seeded per view
        moved = len(a["points"]) != len(b["points"]) or not np.array_equal(a["points"], b["points"])
        assert moved                                                                  # the noise acted
    assert other.noise is noise and not np.array_equal(other[0]["points"], noisy[0]["points"])   # another seed
    with pytest.raises(ConfigError, match="depth noise needs depth images"):
        open_source("synthetic:2", noise=noise)
    run = tmp_path / "run"
    row = train(str(small_dataset), run, TrainConfig(epochs=1, depth_noise=True, val_fraction=0.5, proposals_per_view=64,
                                                     grasps_per_view=32, inference_val_views=0), TINY)
    assert row["epoch"] == 1
    assert json.loads((run / "config.json").read_text())["train"]["depth_noise"] is True
