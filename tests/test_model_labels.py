"""gpnet.data.labels: GT grasps → per-view training targets."""

import math

import numpy as np
import pytest

from gpnet.data.labels import LabelConfig, map_grasps_to_points, view_targets
from gpnet.errors import InputError
from gpnet.grasp import Grasps

R = 0.022 * math.sqrt(3)


def _gt(c1, c2, pitch, success):
    g = Grasps.from_contacts(np.asarray(c1, float), np.asarray(c2, float), np.asarray(pitch, float))
    return g.contacts, g.centres, np.cos(g.pitches()), np.asarray(success, bool)


def test_mapping_uses_the_closer_contact_within_tolerance():
    points = np.array([[0.0, 0.0, 0.05], [0.04, 0.0, 0.05], [0.2, 0.2, 0.2]])
    contacts = np.array([
        [[0.001, 0.0, 0.05], [0.0399, 0.0, 0.05]],   # both near: c2 is closer -> point 1
        [[0.0, 0.003, 0.05], [0.1, 0.1, 0.1]],        # c1 within 3.5 mm -> point 0
        [[0.0, 0.004, 0.05], [0.1, 0.1, 0.1]],        # 4 mm: unmapped
    ])
    point, dist, which = map_grasps_to_points(points, contacts, 0.0035)
    assert point.tolist() == [1, 0, -1] and which[:2].tolist() == [1, 0]
    assert dist[2] == pytest.approx(0.004)


def test_targets_of_a_simple_view():
    points = np.array([[0.0, 0.0, 0.05], [0.04, 0.0, 0.05], [0.0, 0.03, 0.05]])
    # one contact pair (c1 on point 0) with 12 pitches: 10 successes, 2 failures
    pitches = np.linspace(0.1, 3.0, 12)
    success = np.array([True] * 10 + [False] * 2)
    contacts, centres, cos, succ = _gt(np.repeat([[0.0, 0.0, 0.05]], 12, 0), np.repeat([[0.04, 0.0, 0.05]], 12, 0),
                                       pitches, success)
    anchors = np.array([[0.02, 0.0, 0.05], [0.02, 0.03, 0.05], [0.2, 0.0, 0.05]])
    t = view_targets(points, contacts, centres, cos, succ, anchors)
    assert len(t.grasp_point) == 12 and set(t.grasp_point.tolist()) == {0}  # c1 is exactly on point 0
    assert t.grasp_success.sum() == 10
    # anchors 0 (at the centre) and 1 (0.03 m away < r = 0.038) are positive for point 0; anchor 2 is not
    assert list(zip(t.pos_point.tolist(), t.pos_anchor.tolist())) == [(0, 0), (0, 1)]
    np.testing.assert_allclose(t.pos_centre, [[0.02, 0.0, 0.05]] * 2)
    np.testing.assert_allclose(t.pos_offset, (anchors[:2] - [0.02, 0.0, 0.05]) / R)
    assert np.abs(t.pos_offset).max() < 1
    # up to 9 successful cos, in GT order
    assert t.pos_cos_mask.sum(1).tolist() == [9, 9]
    np.testing.assert_allclose(t.pos_cos[0], cos[:9])


def test_nearest_group_is_the_target_and_failures_have_no_cos():
    points = np.array([[0.0, 0.0, 0.05]])
    c1 = np.zeros((2, 3)) + [0.0, 0.0, 0.05]
    c2 = np.array([[0.04, 0.0, 0.05], [0.0, 0.06, 0.05]])
    contacts, centres, cos, succ = _gt(c1, c2, [1.0, 2.0], [False, True])
    anchors = np.array([[0.021, 0.0, 0.05], [0.0, 0.029, 0.05]])
    t = view_targets(points, contacts, centres, cos, succ, anchors)
    np.testing.assert_allclose(t.pos_centre, [[0.02, 0.0, 0.05], [0.0, 0.03, 0.05]])
    assert t.pos_cos_mask.sum(1).tolist() == [0, 1]
    assert t.pos_cos[1, 0] == pytest.approx(cos[1])


def test_no_gt_and_bad_input():
    pts = np.zeros((5, 3))
    t = view_targets(pts, np.zeros((0, 2, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0, bool), np.zeros((4, 3)))
    assert t.num_positive_pairs == 0 and len(t.grasp_point) == 0
    with pytest.raises(InputError):
        view_targets(np.full((5, 3), np.nan), np.zeros((0, 2, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0, bool),
                     np.zeros((4, 3)))
    with pytest.raises(InputError):
        view_targets(pts, np.zeros((2, 2, 3)), np.zeros((1, 3)), np.zeros(2), np.zeros(2, bool), np.zeros((4, 3)))
    assert LabelConfig().max_pitches == 9


def test_targets_are_translation_invariant_and_consistent():
    from gpnet.model.synthetic import synthetic_view

    v = synthetic_view(3, num_points=800)
    pts = v["points"].astype(np.float64)
    anchors = np.stack(np.meshgrid(*[np.arange(-0.099, 0.1, 0.022)] * 2, np.arange(0.011, 0.2, 0.022),
                                   indexing="ij"), -1).reshape(-1, 3)
    t = view_targets(pts, v["gt_contacts"], v["gt_centres"], v["gt_cos"], v["gt_success"], anchors)
    assert t.num_positive_pairs > 0 and len(t.grasp_point) > 0
    # every mapped grasp has a contact within the tolerance of its observed point
    c = v["gt_contacts"][t.grasp_index]
    d = np.linalg.norm(c - pts[t.grasp_point][:, None, :], axis=-1).min(1)
    assert d.max() <= 0.0035
    # positives: the target centre is within r of the anchor and belongs to a grasp mapped to that point
    assert np.all(np.linalg.norm(anchors[t.pos_anchor] - t.pos_centre, axis=1) < R)
    np.testing.assert_allclose(anchors[t.pos_anchor] - R * t.pos_offset, t.pos_centre, atol=1e-12)
    shift = np.array([0.013, -0.021, 0.007])
    moved = view_targets(pts + shift, v["gt_contacts"] + shift, v["gt_centres"] + shift, v["gt_cos"],
                         v["gt_success"], anchors + shift)
    np.testing.assert_array_equal(moved.pos_point, t.pos_point)
    np.testing.assert_array_equal(moved.pos_anchor, t.pos_anchor)
    np.testing.assert_allclose(moved.pos_offset, t.pos_offset, atol=1e-9)
    np.testing.assert_array_equal(moved.pos_cos_mask, t.pos_cos_mask)


def test_contact_relative_cos_decodes_back_to_the_gt_frames():
    """cos θ about the contact→centre axis, decoded by inference, gives back each GT frame,
    also for horizontal closing axes whose canonical X flips under tiny perturbations."""
    from gpnet.model.inference import decode_grasps
    from gpnet.model.synthetic import synthetic_view

    seen_c2 = changed = False
    for view in range(4):  # different cameras see different faces: both contacts get mapped
        v = synthetic_view(1, view=view, num_points=1500)
        pts = v["points"].astype(np.float64)
        t = view_targets(pts, v["gt_contacts"], v["gt_centres"], v["gt_cos"], v["gt_success"], np.zeros((0, 3)))
        contacts = v["gt_contacts"][t.grasp_index]
        _, _, which = map_grasps_to_points(pts, contacts, 0.0035)
        p = contacts[np.arange(len(contacts)), which]
        gt = Grasps.from_contacts(contacts[:, 0], contacts[:, 1], np.arccos(v["gt_cos"][t.grasp_index]))
        decoded = decode_grasps(p, t.grasp_centre, t.grasp_cos, np.ones(len(p)))
        np.testing.assert_allclose(decoded.rotations, gt.canonical().rotations, atol=1e-9)
        seen_c2 |= bool(np.any(which == 1))
        changed |= bool(np.any(t.grasp_cos != v["gt_cos"][t.grasp_index]))
    assert seen_c2 and changed


def test_mapping_then_anchors_is_view_targets_and_a_rotation_only_turns_the_centres():
    """view_targets = anchor_targets(map_view_grasps): the split a training cache relies on.
    The mapping of a view rotated about Z equals the mapping of the view, rotated
    (``MappedGrasps.rotated``): the same points, groups and contact-relative cos θ."""
    from gpnet.data.labels import anchor_targets, map_view_grasps
    from gpnet.model.augment import rotate_view, yaw_matrix
    from gpnet.model.batch import TrainingView
    from gpnet.model.synthetic import synthetic_view

    view = TrainingView.from_mapping(synthetic_view(3, num_points=900))
    pts = view.points.astype(np.float64)
    anchors = np.stack(np.meshgrid(*[np.arange(-0.099, 0.1, 0.022)] * 2, np.arange(0.011, 0.2, 0.022),
                                   indexing="ij"), -1).reshape(-1, 3)
    args = (view.gt_contacts, view.gt_centres, view.gt_cos, view.gt_success)
    whole = view_targets(pts, *args, anchors)
    split = anchor_targets(map_view_grasps(pts, *args), anchors)
    for field in whole.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(split, field), getattr(whole, field), err_msg=field)
    assert whole.num_positive_pairs > 0 and len(whole.grasp_point) > 0

    r = yaw_matrix(2.3)
    turned = rotate_view(view, r)
    fresh = map_view_grasps(turned.points.astype(np.float64), turned.gt_contacts, turned.gt_centres, turned.gt_cos,
                            turned.gt_success)
    cached = map_view_grasps(pts, *args).rotated(r)
    assert len(cached.group_point) == len(fresh.group_point) > 0   # (groups are numbered by frame-dependent keys)
    # the targets at the turned view's anchors are the same, whichever frame the mapping came from
    turned_anchors = anchors @ r.T
    a, b = anchor_targets(cached, turned_anchors), anchor_targets(fresh, turned_anchors)
    assert a.num_positive_pairs > 0
    for field in whole.__dataclass_fields__:
        x, y = getattr(a, field), getattr(b, field)
        if x.dtype.kind == "f":
            np.testing.assert_allclose(x, y, atol=1e-6, err_msg=field)
        else:
            np.testing.assert_array_equal(x, y, err_msg=field)
    assert not np.allclose(cached.group_centre, map_view_grasps(pts, *args).group_centre)  # it did turn
