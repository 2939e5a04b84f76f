"""Ferrari–Canny ε and force closure (gpnet.quality)."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gpnet.errors import InputError
from gpnet.quality import (
    contact_wrenches,
    default_torque_scale,
    ferrari_canny,
    ferrari_canny_naive,
    force_closure,
    inside_friction_cone,
    pyramid_tangents,
)


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _rotation(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def _rotation_about_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def random_grasps(rng, n: int, spread: float = 0.25):
    """Roughly antipodal two-contact grasps around an object of ~5 cm (both FC and not)."""
    axis = _unit(rng.normal(size=(n, 3)))
    half = rng.uniform(0.01, 0.04, size=(n, 1))
    centre = rng.normal(size=(n, 3)) * 0.01
    c1 = centre - half * axis + rng.normal(size=(n, 3)) * 0.003
    c2 = centre + half * axis + rng.normal(size=(n, 3)) * 0.003
    n1 = _unit(-axis + rng.normal(size=(n, 3)) * spread)
    n2 = _unit(axis + rng.normal(size=(n, 3)) * spread)
    return np.stack([c1, c2], 1), np.stack([n1, n2], 1), rng.normal(size=3) * 0.005


def cube_grasp(axis: int = 0, half: float = 0.025):
    """Opposite face centres of a cube of side 2·half centred at the origin."""
    e = np.eye(3)[axis]
    return np.array([[-half * e, half * e]]), np.array([[-e, e]]), np.zeros(3)


# ----------------------------------------------------------------------------- known cases
def test_cube_opposite_faces_are_force_closure():
    for axis in range(3):
        contacts, normals, com = cube_grasp(axis)
        eps = ferrari_canny(contacts, normals, 0.5, com)
        assert eps[0] > 0
        assert force_closure(contacts, normals, 0.5)[0]


def test_cube_epsilon_matches_naive_on_symmetric_input():
    # a highly symmetric (degenerate for Qhull's fast path) configuration
    for axis in range(3):
        contacts, normals, com = cube_grasp(axis)
        for gamma in (0.1, 0.5, 1.0):
            fast = ferrari_canny(contacts, normals, gamma, com)
            slow = ferrari_canny_naive(contacts, normals, gamma, com)
            np.testing.assert_allclose(fast, slow, rtol=1e-9, atol=1e-12)


def test_normals_outside_the_cone_give_minus_one():
    gamma = 0.5
    alpha = math.atan(gamma)
    contacts, _, com = cube_grasp(0)
    for tilt, expect_closure in ((alpha + 0.05, False), (alpha + 0.3, False), (alpha - 0.05, True)):
        # antiparallel normals tilted about z: the contact line leaves both cones when tilt > α
        n1 = np.array([-math.cos(tilt), math.sin(tilt), 0.0])
        normals = np.array([[n1, -n1]])
        eps = ferrari_canny(contacts, normals, gamma, com)[0]
        assert (eps > 0) == expect_closure, (tilt, eps)
    # both normals facing the same way: never force closure
    same = np.array([[[1.0, 0, 0], [1.0, 0, 0]]])
    assert ferrari_canny(contacts, same, gamma, com)[0] == -1.0
    assert not force_closure(contacts, same, gamma)[0]


def test_zero_friction_and_hard_fingers_are_not_force_closure():
    contacts, normals, com = cube_grasp(1)
    assert ferrari_canny(contacts, normals, 0.0, com)[0] == -1.0  # flat wrench set
    assert ferrari_canny(contacts, normals, 0.8, com, soft_finger=False)[0] == -1.0
    assert contact_wrenches(contacts, normals, 0.5, com).shape == (1, 18, 6)
    assert contact_wrenches(contacts, normals, 0.5, com, num_facets=6, soft_finger=False).shape == (1, 12, 6)


def test_epsilon_never_decreases_with_friction():
    contacts, normals, com = random_grasps(np.random.default_rng(3), 60)
    scale = default_torque_scale(contacts, com)
    previous = np.full(len(contacts), -1.0)
    for gamma in np.linspace(0.05, 1.2, 9):
        eps = ferrari_canny(contacts, normals, gamma, com, torque_scale=scale)
        assert np.all(eps >= previous - 1e-12)
        previous = eps
    assert np.any(previous > 0)


# ----------------------------------------------------------------------------- invariances
def test_translation_and_rotation_about_x_leave_epsilon_unchanged(rng):
    contacts, normals, com = random_grasps(rng, 120)
    # the tangent convention (a = e_x where |n_x| < 0.9) is covariant under rotations about x,
    # so ε is exactly invariant there
    keep = np.all(np.abs(normals[:, :, 0]) < 0.9, axis=1)
    contacts, normals = contacts[keep], normals[keep]
    eps = ferrari_canny(contacts, normals, 0.5, com)
    assert 0 < np.mean(eps > 0) < 1
    shift = rng.normal(size=3)
    r = _rotation_about_x(rng.uniform(0, 2 * math.pi))
    moved = ferrari_canny(contacts @ r.T + shift, normals @ r.T, 0.5, com @ r.T + shift)
    np.testing.assert_allclose(moved, eps, rtol=1e-7, atol=1e-9)


def test_general_rotation_changes_epsilon_only_by_the_pyramid_orientation(rng):
    # A rotation turns each pyramid about its normal.  Any turned 8-edge pyramid of friction γ
    # contains the pyramid of γ·cos(π/8) (its inscribed cone), so ε is bracketed both ways.
    contacts, normals, com = random_grasps(rng, 80, spread=0.15)
    gamma, shrink = 0.5, math.cos(math.pi / 8)
    r, shift = _rotation(rng), rng.normal(size=3)
    moved_args = (contacts @ r.T + shift, normals @ r.T)
    moved_com = com @ r.T + shift
    eps, eps_small = (ferrari_canny(contacts, normals, g, com) for g in (gamma, gamma * shrink))
    moved, moved_small = (ferrari_canny(*moved_args, g, moved_com) for g in (gamma, gamma * shrink))
    assert np.mean(eps > 0) > 0.5
    assert np.all(moved >= eps_small - 1e-12)
    assert np.all(eps >= moved_small - 1e-12)
    assert not np.allclose(moved, eps)  # the convention really is frame-dependent


@settings(max_examples=25, deadline=None)
@given(st.floats(0.01, 100.0), st.integers(0, 2**31 - 1))
def test_uniform_scaling_leaves_epsilon_unchanged(scale, seed):
    contacts, normals, com = random_grasps(np.random.default_rng(seed), 4)
    eps = ferrari_canny(contacts, normals, 0.6, com)
    scaled = ferrari_canny(contacts * scale, normals, 0.6, com * scale)
    np.testing.assert_allclose(scaled, eps, rtol=1e-7, atol=1e-9)


def test_swapping_contacts_leaves_epsilon_unchanged(rng):
    contacts, normals, com = random_grasps(rng, 100)
    eps = ferrari_canny(contacts, normals, 0.4, com)
    swapped = ferrari_canny(contacts[:, ::-1], normals[:, ::-1], 0.4, com)
    np.testing.assert_allclose(swapped, eps, rtol=1e-7, atol=1e-9)


def test_given_torque_scale_is_used_as_is(rng):
    contacts, normals, com = random_grasps(rng, 30, spread=0.1)
    default = ferrari_canny(contacts, normals, 0.5, com)
    explicit = ferrari_canny(contacts, normals, 0.5, com, torque_scale=default_torque_scale(contacts, com))
    np.testing.assert_array_equal(default, explicit)
    other = ferrari_canny(contacts, normals, 0.5, com, torque_scale=3.0)
    assert not np.allclose(other, default)


# ----------------------------------------------------------------------------- fast == naive
def test_vectorised_equals_naive_on_1000_random_grasps():
    rng = np.random.default_rng(2020)
    contacts, normals, com = random_grasps(rng, 1000)
    friction = rng.choice([0.2, 0.3, 0.5, 0.8, 1.0], size=1000)
    fast = ferrari_canny(contacts, normals, friction, com)
    slow = ferrari_canny_naive(contacts, normals, friction, com)
    assert 0.2 < np.mean(fast > 0) < 0.95
    np.testing.assert_array_equal(fast > 0, slow > 0)
    np.testing.assert_allclose(fast, slow, rtol=1e-8, atol=1e-11)


def test_wrenches_follow_the_documented_layout():
    contacts, normals, com = random_grasps(np.random.default_rng(1), 3)
    w = contact_wrenches(contacts, normals, 0.5, com, torque_scale=2.0)
    t1, t2 = pyramid_tangents(normals)
    np.testing.assert_allclose(np.einsum("nci,nci->nc", t1, normals), 0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("nci,nci->nc", t2, t1), 0, atol=1e-12)
    f = w[:, :8, :3]
    np.testing.assert_allclose(f.mean(axis=1), -normals[:, 0], atol=1e-12)  # regular octagon
    np.testing.assert_allclose(w[:, :8, 3:], 2.0 * np.cross(contacts[:, None, 0] - com, f), atol=1e-12)
    np.testing.assert_allclose(w[:, 16:, :3], 0)
    np.testing.assert_allclose(w[:, 16:, 3:], -normals)


# ----------------------------------------------------------------------------- reference cases
def _reference_cases(shared_dir):
    path = shared_dir / "reference" / "ferrari-canny-cases.csv"
    if not path.is_file():
        pytest.skip("reference/ferrari-canny-cases.csv is absent")
    rows = list(csv.DictReader(path.open()))

    def column(prefix):
        return np.array([[float(r[f"{prefix}_{a}"]) for a in "xyz"] for r in rows])

    scalar = lambda name: np.array([float(r[name]) for r in rows])  # noqa: E731
    return (np.stack([column("c1"), column("c2")], 1), np.stack([column("n1"), column("n2")], 1), column("com"),
            scalar("friction"), scalar("torque_scale"), scalar("epsilon"),
            scalar("epsilon_min_over_pyramid_rotation"), scalar("epsilon_max_over_pyramid_rotation"))


def test_reference_cases(shared_dir):
    contacts, normals, com, friction, scale, ref, lo, hi = _reference_cases(shared_dir)
    assert len(ref) == 300
    ours = np.array([ferrari_canny(contacts[i:i + 1], normals[i:i + 1], friction[i], com[i], scale[i])[0]
                     for i in range(len(ref))])
    # the -1 (no force closure) cases match exactly
    np.testing.assert_array_equal(ours < 0, ref < 0)
    closure = ref > 0
    # inside the range over pyramid rotations (2 % slack), and the same tangent convention gives ε itself
    assert np.all(ours[closure] >= lo[closure] * 0.98) and np.all(ours[closure] <= hi[closure] * 1.02)
    np.testing.assert_allclose(ours, ref, rtol=1e-9, atol=1e-12)
    # the default torque scale is the reference's c = 1 / max |ρ|
    np.testing.assert_allclose([default_torque_scale(contacts[i:i + 1], com[i])[0] for i in range(len(ref))],
                               scale, rtol=1e-12)


# ----------------------------------------------------------------------------- force closure
def test_force_closure_matches_the_cone_angles(rng):
    contacts, normals, _ = random_grasps(rng, 500)
    gamma = 0.5
    axis = _unit(contacts[:, 1] - contacts[:, 0])
    a1 = np.arccos(np.clip(np.einsum("ni,ni->n", axis, -normals[:, 0]), -1, 1))
    a2 = np.arccos(np.clip(np.einsum("ni,ni->n", -axis, -normals[:, 1]), -1, 1))
    expected = (a1 < math.atan(gamma)) & (a2 < math.atan(gamma))
    assert 0 < expected.mean() < 1
    np.testing.assert_array_equal(force_closure(contacts, normals, gamma), expected)
    np.testing.assert_array_equal(inside_friction_cone(axis, normals[:, 0], gamma), a1 <= math.atan(gamma))


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("change, message", [
    (lambda c, n, f, z: (c[:, :1], n, f, z), "contacts"),
    (lambda c, n, f, z: (c, n[:, :, :2], f, z), "normals"),
    (lambda c, n, f, z: (np.where(c == c[0, 0, 0], np.nan, c), n, f, z), "finite"),
    (lambda c, n, f, z: (c, n * 0, f, z), "zero-length"),
    (lambda c, n, f, z: (c, n, -0.1, z), "friction"),
    (lambda c, n, f, z: (c, n, np.ones(7), z), "friction"),
    (lambda c, n, f, z: (c, n, f, z[:2]), "mass_center"),
])
def test_bad_input_raises_input_error(change, message):
    c, n, z = cube_grasp()
    args = change(c, n, 0.5, z)
    with pytest.raises(InputError, match=message):
        ferrari_canny(*args)
    with pytest.raises(InputError, match=message):
        ferrari_canny_naive(*args)


def test_bad_options_raise_input_error():
    c, n, z = cube_grasp()
    with pytest.raises(InputError, match="torque_scale"):
        ferrari_canny(c, n, 0.5, z, torque_scale=0.0)
    with pytest.raises(InputError, match="num_facets"):
        ferrari_canny(c, n, 0.5, z, num_facets=2)
    with pytest.raises(InputError):
        force_closure(c[:, :1], n, 0.5)


def test_empty_batch():
    out = ferrari_canny(np.zeros((0, 2, 3)), np.ones((0, 2, 3)), 0.5, np.zeros(3))
    assert out.shape == (0,) and out.dtype == np.float64


# ----------------------------------------------------------------------------- Qhull paths
def test_robust_and_public_qhull_paths_agree_with_the_fast_path(monkeypatch):
    import importlib

    module = importlib.import_module("gpnet.quality.ferrari_canny")
    contacts, normals, com = random_grasps(np.random.default_rng(11), 150)
    contacts = np.concatenate([contacts, cube_grasp(0)[0], cube_grasp(2)[0]])
    normals = np.concatenate([normals, cube_grasp(0)[1], cube_grasp(2)[1]])
    fast = ferrari_canny(contacts, normals, 0.5, com)
    monkeypatch.setattr(module, "_Qhull", None)  # scipy's public ConvexHull
    np.testing.assert_allclose(ferrari_canny(contacts, normals, 0.5, com), fast, rtol=1e-9, atol=1e-12)
    monkeypatch.setattr(module, "_FACET_CHECK_TOLERANCE", -1.0)  # every fast hull rejected
    np.testing.assert_allclose(ferrari_canny(contacts, normals, 0.5, com), fast, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("num_facets, soft_finger", [(4, True), (6, True), (12, True), (8, False)])
def test_vectorised_equals_naive_for_other_pyramids(num_facets, soft_finger):
    rng = np.random.default_rng(num_facets)
    contacts, normals, com = random_grasps(rng, 60)
    scale = rng.uniform(5, 50, size=60)
    kwargs = dict(torque_scale=scale, num_facets=num_facets, soft_finger=soft_finger)
    fast = ferrari_canny(contacts, normals, 0.6, com, **kwargs)
    np.testing.assert_allclose(fast, ferrari_canny_naive(contacts, normals, 0.6, com, **kwargs), rtol=1e-8, atol=1e-11)
    if not soft_finger:
        assert np.all(fast == -1.0)  # two hard contacts cannot resist torque about their axis


def test_repeated_grasps_are_evaluated_once_with_the_same_result(rng):
    """The pitches of one contact pair share contacts and normals: ε is computed once per
    distinct grasp, bit for bit what a one-by-one evaluation gives."""
    import importlib
    from unittest import mock

    fc = importlib.import_module("gpnet.quality.ferrari_canny")  # the module (the package exports the function)

    c1 = rng.normal(size=(6, 3)) * 0.02
    contacts = np.stack([c1, -c1], axis=1)
    normals = contacts / np.linalg.norm(contacts, axis=2, keepdims=True)
    repeat = np.repeat(np.arange(6), 4)  # 4 "pitches" per pair
    with mock.patch.object(fc, "_epsilon_of_points", wraps=fc._epsilon_of_points) as hull:
        together = fc.ferrari_canny(contacts[repeat], normals[repeat], 0.5, np.zeros(3))
    assert hull.call_count == 6
    one_by_one = np.array([fc.ferrari_canny(contacts[[i]], normals[[i]], 0.5, np.zeros(3))[0] for i in repeat])
    np.testing.assert_array_equal(together, one_by_one)
    assert (together > 0).any()
    assert fc.ferrari_canny(np.zeros((0, 2, 3)), np.zeros((0, 2, 3)), 0.5, np.zeros(3)).shape == (0,)
