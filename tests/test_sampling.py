"""Antipodal contact pairs and grasp candidates (gpnet.sampling)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from scipy import stats

from gpnet.errors import ConfigError, InputError, MeshError
from gpnet.gripper import load_gripper
from gpnet.quality import force_closure
from gpnet.sampling import (
    SamplingConfig,
    pad_ground_clearance,
    propose_contact_pairs,
    sample_candidates,
    sample_cone_directions,
    sample_contact_pairs,
    sample_pitches,
    sample_surface_points,
)

GAMMA = 0.5


def annulus() -> trimesh.Trimesh:
    """A thick ring (non-convex, watertight) standing on z = 0."""
    mesh = trimesh.creation.annulus(0.02, 0.04, 0.05)
    mesh.apply_translation([0, 0, 0.025])
    return mesh


def crossed_boxes() -> trimesh.Trimesh:
    return trimesh.util.concatenate([trimesh.creation.box([0.1, 0.04, 0.04]),
                                     trimesh.creation.box([0.04, 0.1, 0.04])])


def _angle(a, b):
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1.0, 1.0))


# ----------------------------------------------------------------------------- surface and cone
def test_surface_points_are_on_their_faces_and_area_uniform():
    box = trimesh.creation.box([0.1, 0.02, 0.02])  # the two 0.02 × 0.02 end faces hold 1/11 of the area
    points, faces, normals = sample_surface_points(box, 20000, np.random.default_rng(0))
    np.testing.assert_allclose(normals, box.face_normals[faces])
    np.testing.assert_allclose(np.einsum("ij,ij->i", points - box.triangles[faces, 0], normals), 0, atol=1e-15)
    side = np.abs(normals[:, 0]) > 0.5
    assert abs(side.mean() - 1 / 11) < 0.006  # 3 standard deviations


def test_cone_directions_are_uniform_by_solid_angle():
    rng = np.random.default_rng(42)
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    alpha = math.atan(GAMMA)
    d = sample_cone_directions(np.tile(axis, (20000, 1)), alpha, rng)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    cos_theta = d @ axis
    assert cos_theta.min() >= math.cos(alpha) - 1e-12
    # uniform by solid angle <=> cos θ ~ U[cos α, 1] and the azimuth ~ U[0, 2π)
    assert stats.kstest(cos_theta, "uniform", args=(math.cos(alpha), 1 - math.cos(alpha))).pvalue > 1e-3
    helper = np.cross(axis, [1.0, 0, 0])
    helper /= np.linalg.norm(helper)
    azimuth = np.arctan2(d @ np.cross(axis, helper), d @ helper) % (2 * math.pi)
    assert stats.kstest(azimuth, "uniform", args=(0, 2 * math.pi)).pvalue > 1e-3
    # the same test has the power to reject a sampler uniform in the polar angle instead
    theta = rng.random(20000) * alpha
    assert stats.kstest(np.cos(theta), "uniform", args=(math.cos(alpha), 1 - math.cos(alpha))).pvalue < 1e-6


def test_cone_directions_follow_each_axis():
    rng = np.random.default_rng(1)
    axes = rng.normal(size=(5000, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    axes[:10] = [1.0, 0, 0]  # the helper-axis switch
    d = sample_cone_directions(axes, 0.3, rng)
    assert _angle(d, axes).max() <= 0.3 + 1e-9
    # solid-angle fraction inside the half-angle cap: (1 − cos β) / (1 − cos α)
    inner = np.mean(_angle(d, axes) <= 0.15)
    expected = (1 - math.cos(0.15)) / (1 - math.cos(0.3))
    assert abs(inner - expected) < 4 * math.sqrt(expected * (1 - expected) / len(d))


# ----------------------------------------------------------------------------- contact pairs
@pytest.mark.parametrize("make", [annulus, lambda: trimesh.creation.icosphere(2, radius=0.03), crossed_boxes])
def test_contacts_lie_on_the_surface(make):
    mesh = make()
    pairs = sample_contact_pairs(mesh, 300, GAMMA, 0.085, np.random.default_rng(2))
    assert len(pairs) == 300 and pairs.n_tried >= 300
    for points in (pairs.c1, pairs.c2):
        _, distance, _ = trimesh.proximity.closest_point(mesh, points)
        assert distance.max() < 1e-5
    np.testing.assert_allclose(pairs.c2, pairs.c1 + pairs.width[:, None] * pairs.v, atol=1e-12)
    np.testing.assert_allclose(pairs.n1, mesh.face_normals[pairs.faces[:, 0]])
    np.testing.assert_allclose(pairs.n2, mesh.face_normals[pairs.faces[:, 1]])


def test_contacts_on_overlapping_shells_are_on_the_outer_surface():
    mesh = crossed_boxes()
    pairs = sample_contact_pairs(mesh, 400, GAMMA, 0.2, np.random.default_rng(3))
    boxes = [np.array([0.05, 0.02, 0.02]), np.array([0.02, 0.05, 0.02])]
    for points in (pairs.c1, pairs.c2):
        # not strictly inside either box (a point on an internal face is inside the other one)
        inside = [np.all(np.abs(points) < half - 1e-9, axis=1) for half in boxes]
        assert not np.any(inside[0] | inside[1])


def test_kept_pairs_pass_and_rejected_pairs_fail_the_antipodal_test():
    mesh = annulus()
    max_width, min_width = 0.05, 0.005
    pairs, keep = propose_contact_pairs(mesh, 4000, GAMMA, max_width, np.random.default_rng(4), min_width=min_width)
    assert 0.1 < keep.mean() < 0.9
    alpha = math.atan(GAMMA)
    a1 = _angle(pairs.v, -pairs.n1)
    a2 = _angle(pairs.v, pairs.n2)  # finger 2 pushes along −v, the inward normal is −n2
    expected = (a1 <= alpha) & (a2 <= alpha) & (pairs.width >= min_width) & (pairs.width <= max_width)
    boundary = (np.abs(a2 - alpha) < 1e-9) | (np.abs(pairs.width - max_width) < 1e-12)
    np.testing.assert_array_equal(keep[~boundary], expected[~boundary])
    assert np.all(a1 <= alpha + 1e-9)  # v is drawn inside the first cone
    kept = pairs[keep]
    assert np.all(force_closure(kept.contacts, kept.normals, GAMMA, strict=False))


def test_sampled_pairs_are_antipodal_and_fit_the_gripper():
    pairs = sample_contact_pairs(annulus(), 500, 0.3, 0.03, np.random.default_rng(5))
    assert len(pairs) == 500
    assert np.all(pairs.width <= 0.03)
    assert np.all(force_closure(pairs.contacts, pairs.normals, 0.3, strict=False))


def test_sampling_is_deterministic_in_the_generator():
    mesh = annulus()
    a = sample_contact_pairs(mesh, 200, GAMMA, 0.085, np.random.default_rng(9))
    b = sample_contact_pairs(mesh, 200, GAMMA, 0.085, np.random.default_rng(9))
    c = sample_contact_pairs(mesh, 200, GAMMA, 0.085, np.random.default_rng(10))
    for field in a.array_fields():
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert not np.allclose(a.c1, c.c1)


def test_round_cap_returns_fewer_pairs():
    # every chord of a 6 cm sphere within the cone is longer than 2 cm: no pair fits
    sphere = trimesh.creation.icosphere(2, radius=0.03)
    pairs = sample_contact_pairs(sphere, 100, GAMMA, 0.02, np.random.default_rng(0), max_rounds=2)
    assert len(pairs) == 0 and pairs.n_tried > 0 and pairs.c1.shape == (0, 3)
    # one round of the ring gives some but not all
    pairs = sample_contact_pairs(annulus(), 2000, GAMMA, 0.021, np.random.default_rng(0), min_width=0.0205,
                                 max_rounds=1)
    assert 0 < len(pairs) < 2000 and np.all((pairs.width >= 0.0205) & (pairs.width <= 0.021))


def test_bad_sampling_input():
    with pytest.raises(MeshError):
        sample_contact_pairs(trimesh.Trimesh(), 10, GAMMA, 0.085, np.random.default_rng(0))
    with pytest.raises(InputError, match="friction"):
        sample_contact_pairs(annulus(), 10, -1.0, 0.085, np.random.default_rng(0))
    with pytest.raises(InputError, match="min_width"):
        sample_contact_pairs(annulus(), 10, GAMMA, 0.0, np.random.default_rng(0))


# ----------------------------------------------------------------------------- candidates
def test_candidates_form_groups_of_k_pitches():
    config = SamplingConfig(n_pairs=100, pitches=6, ground_margin=0.0)
    grasps = sample_candidates(annulus(), config, np.random.default_rng(6))
    assert len(grasps) == 600
    groups = grasps.groups.reshape(100, 6)
    np.testing.assert_array_equal(groups, np.repeat(np.arange(100)[:, None], 6, axis=1))
    contacts = grasps.contacts.reshape(100, 6, 2, 3)
    assert np.all(contacts == contacts[:, :1])
    np.testing.assert_allclose(grasps.centres, grasps.contacts.mean(axis=1), atol=1e-15)
    np.testing.assert_allclose(grasps.widths, np.linalg.norm(grasps.contacts[:, 1] - grasps.contacts[:, 0], axis=1))
    x = grasps.rotations[:, :, 0]
    axis = grasps.contacts[:, 1] - grasps.contacts[:, 0]
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", x, axis)), grasps.widths, rtol=1e-9)
    # stratified pitches: one per stratum of [0, π), in order
    pitch = grasps.pitches().reshape(100, 6)
    stratum = np.floor(pitch / (math.pi / 6)).astype(int)
    np.testing.assert_array_equal(stratum, np.tile(np.arange(6), (100, 1)))


def test_uniform_pitch_mode():
    pitches = sample_pitches(2000, 3, "uniform", np.random.default_rng(0))
    assert pitches.shape == (2000, 3) and pitches.min() >= 0 and pitches.max() <= math.pi
    assert stats.kstest(pitches.ravel(), "uniform", args=(0, math.pi)).pvalue > 1e-3


def test_object_pose_moves_the_candidates_rigidly():
    mesh = annulus()
    rotation = trimesh.transformations.rotation_matrix(0.7, [0.2, 0.4, 1.0])
    pose = rotation.copy()
    pose[:3, 3] = [0.3, -0.1, 0.5]  # lifted well above the plane: the ground filter keeps all
    config = SamplingConfig(n_pairs=50, pitches=2)
    posed = sample_candidates(mesh, config, np.random.default_rng(7), object_pose=pose)
    pairs = sample_contact_pairs(mesh, 50, 0.5, 0.085, np.random.default_rng(7)).transformed(pose)
    np.testing.assert_allclose(posed.contacts[::2], pairs.contacts, atol=1e-12)
    np.testing.assert_allclose(posed.normals[1::2], pairs.normals, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(posed.normals, axis=-1), 1.0, atol=1e-12)
    # the world frame is where the candidates live: contacts are on the moved mesh
    moved = mesh.copy()
    moved.apply_transform(pose)
    _, distance, _ = trimesh.proximity.closest_point(moved, posed.contacts.reshape(-1, 3))
    assert distance.max() < 1e-5


def _pad_corners(grasps, gripper, opening):
    """World coordinates ``(N, 16, 3)`` of both open finger pads' box corners."""
    px, py, pz = gripper.pad_size
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    corners = []
    for side in (-1.0, 1.0):
        centre = np.array([side * (opening / 2 + px / 2), 0.0, gripper.centre_offset])
        corners.append(centre + signs * np.array([px, py, pz]) / 2)
    local = np.concatenate(corners)
    return grasps.centres[:, None, :] + np.einsum("nij,kj->nki", grasps.rotations, local)


def test_ground_clearance_is_the_lowest_pad_point_at_the_best_pitch():
    gripper = load_gripper()
    pairs = sample_contact_pairs(annulus(), 60, GAMMA, 0.085, np.random.default_rng(8))
    clearance = pad_ground_clearance(pairs.c1, pairs.c2, gripper)
    theta = np.linspace(0, math.pi, 361)
    from gpnet.grasp import Grasps

    grasps = Grasps.from_contacts(np.repeat(pairs.c1, len(theta), 0), np.repeat(pairs.c2, len(theta), 0),
                                  np.tile(theta, len(pairs)))
    lowest = _pad_corners(grasps, gripper, gripper.max_opening)[:, :, 2].min(axis=1).reshape(len(pairs), -1)
    np.testing.assert_allclose(clearance, lowest.max(axis=1), atol=1e-6)


def test_pairs_too_close_to_the_ground_are_dropped():
    mesh = annulus()
    config = SamplingConfig(n_pairs=300, pitches=1, ground_margin=0.004)
    grasps = sample_candidates(mesh, config, np.random.default_rng(9))
    assert len(grasps) == 300
    clearance = pad_ground_clearance(grasps.contacts[:, 0], grasps.contacts[:, 1], load_gripper())
    assert clearance.min() >= 0.004
    # without the filter some pairs would have been that low
    free = sample_contact_pairs(mesh, 300, GAMMA, 0.085, np.random.default_rng(9))
    assert np.any(pad_ground_clearance(free.c1, free.c2, load_gripper()) < 0.004)


def test_sampling_config_validation_and_round_trip():
    config = SamplingConfig(n_pairs=10, pitches=3, friction=0.4, max_width=0.05)
    assert SamplingConfig.from_json(config.to_json()) == config
    for bad in ({"pitches": 0}, {"n_pairs": 1.5}, {"pitch_mode": "random"}, {"ray_engine": "gpu"},
                {"friction": -0.1}, {"max_width": 0.0}, {"min_width": 0.1, "max_width": 0.05}):
        with pytest.raises(ConfigError):
            SamplingConfig(**bad)
    with pytest.raises(InputError, match="object_pose"):
        sample_candidates(annulus(), config, np.random.default_rng(0), object_pose=np.eye(3))
