"""The grasp convention (gpnet.grasp): frames, conversions, canonical form, distances, formats."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gpnet.errors import FileFormatError, InputError
from gpnet.grasp import (
    SIMULATOR_CENTRE_OFFSET,
    CentreConvention,
    Grasps,
    canonical_rotations,
    closing_axes,
    convert_centres,
    matrix_to_quaternion,
    pairwise_centre_distance,
    pairwise_rotation_distance,
    parse_gpnet_text,
    pitch_from_rotations,
    quaternion_to_matrix,
    read_acronym_h5,
    read_gpnet_text,
    read_grasp_sets,
    rotation_distance,
    write_acronym_h5,
    write_gpnet_text,
    write_grasp_sets,
    read_grasp_set_attrs,
)

finite = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
points = arrays(np.float64, (8, 3), elements=finite)
pitches = arrays(np.float64, (8,), elements=st.floats(0.0, np.pi))


def random_rotations(rng, n):
    q = rng.normal(size=(n, 4))
    return quaternion_to_matrix(q)


def random_grasps(rng, n=20) -> Grasps:
    c1 = rng.uniform(-0.05, 0.05, (n, 3))
    c2 = c1 + rng.normal(size=(n, 3)) * 0.03
    return Grasps.from_contacts(c1, c2, rng.uniform(0, np.pi, n), scores=rng.random(n))


# ------------------------------------------------------------------ the frame itself
def test_frame_axes_follow_the_documented_convention(rng):
    c1 = rng.normal(size=(100, 3))
    c2 = rng.normal(size=(100, 3))
    theta = rng.uniform(0, np.pi, 100)
    g = Grasps.from_contacts(c1, c2, theta)
    x, y, z = g.rotations[:, :, 0], g.rotations[:, :, 1], g.rotations[:, :, 2]
    # X is the (canonical) closing axis, Y = Z x X, right-handed, approach from above
    axis = (c2 - c1) / np.linalg.norm(c2 - c1, axis=1, keepdims=True)
    assert np.allclose(np.abs(np.sum(x * axis, axis=1)), 1.0)
    assert np.all(x[:, 2] >= 0)
    assert np.allclose(y, np.cross(z, x))
    assert np.allclose(np.linalg.det(g.rotations), 1.0)
    assert np.all(z[:, 2] >= -1e-12)  # sin(theta) >= 0: from the upper half-space
    assert np.allclose(g.approach, -z)
    assert np.allclose(g.centres, 0.5 * (c1 + c2))
    assert np.allclose(g.widths, np.linalg.norm(c2 - c1, axis=1))


def test_pitch_zero_is_horizontal_and_half_pi_is_top_down():
    c1 = np.array([[-0.02, 0.0, 0.05]] * 2)
    c2 = np.array([[0.02, 0.0, 0.05]] * 2)
    g = Grasps.from_contacts(c1, c2, [0.0, np.pi / 2])
    # X = +x; T_y = up x X = +y; T_z = X x T_y = +z
    assert np.allclose(g.rotations[0, :, 2], [0, 1, 0])
    assert np.allclose(g.rotations[1, :, 2], [0, 0, 1])
    assert np.allclose(g.approach[1], [0, 0, -1])


def test_vertical_closing_axis_uses_the_documented_fallback():
    g = Grasps.from_contacts([[0, 0, 0.0]], [[0, 0, 0.05]], [0.3])
    assert np.allclose(g.rotations[0, :, 0], [0, 0, 1])
    assert np.isclose(g.pitches()[0], 0.3)


@settings(max_examples=60, deadline=None)
@given(points, points, pitches)
def test_contacts_pitch_round_trip(c1, c2, theta):
    keep = np.linalg.norm(c2 - c1, axis=1) > 1e-3
    g = Grasps.from_contacts(c1[keep], c2[keep], theta[keep])
    assert np.allclose(g.pitches(), theta[keep], atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, (10, 4), elements=finite))
def test_quaternion_matrix_round_trip(q):
    q = q[np.linalg.norm(q, axis=1) > 1e-2]
    r = quaternion_to_matrix(q)
    q2 = matrix_to_quaternion(r)
    assert np.all(q2[:, 0] >= 0)
    assert np.allclose(np.abs(np.sum(q2 * (q / np.linalg.norm(q, axis=1, keepdims=True)), axis=1)), 1.0, atol=1e-9)
    assert np.allclose(quaternion_to_matrix(q2), r, atol=1e-9)


def test_quaternion_of_half_turns_is_stable():
    # trace = -1: w = 0, the branch Shepperd's method exists for
    r = np.array([np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])])
    assert np.allclose(quaternion_to_matrix(matrix_to_quaternion(r)), r, atol=1e-12)


def test_matrix_and_centre_quaternion_round_trip(rng):
    g = random_grasps(rng, 50)
    for convention in CentreConvention:
        back = Grasps.from_matrices(g.matrices(convention), g.widths, convention=convention)
        assert np.allclose(back.centres, g.centres, atol=1e-12)
        assert np.allclose(back.rotations, g.rotations, atol=1e-12)
        back = Grasps.from_centre_quaternion(g.centres_in(convention), g.quaternions, convention=convention)
        assert np.allclose(back.centres, g.centres, atol=1e-9)
        assert np.allclose(back.rotations, g.rotations, atol=1e-9)


def test_simulator_centre_is_15mm_towards_the_palm(rng):
    g = random_grasps(rng, 10)
    sim = g.centres_in(CentreConvention.SIMULATOR)
    assert np.allclose(sim - g.centres, SIMULATOR_CENTRE_OFFSET * g.rotations[:, :, 2])
    back = convert_centres(sim, g.rotations, "simulator", "midpoint")
    assert np.allclose(back, g.centres)


# ------------------------------------------------------------------ canonical form and distances
def test_canonicalisation_is_idempotent_and_respects_symmetry(rng):
    r = random_rotations(rng, 200)
    c = canonical_rotations(r)
    assert np.all(c[:, 2, 0] >= 0)
    assert np.array_equal(canonical_rotations(c), c)
    assert np.allclose(rotation_distance(r, c), 0.0, atol=1e-7)
    assert np.allclose(c[:, :, 2], r[:, :, 2])  # the twin keeps the approach axis


def test_symmetric_distance_is_zero_for_the_180_degree_twin(rng):
    r = random_rotations(rng, 100)
    twin = r.copy()
    twin[:, :, :2] *= -1
    assert np.allclose(rotation_distance(r, twin), 0.0, atol=1e-7)
    assert np.allclose(rotation_distance(r, twin, symmetric=False), np.pi, atol=1e-6)


def test_twin_pitch_maps_to_pi_minus_theta():
    g = Grasps.from_contacts([[0, 0, 0.0]], [[0.05, 0.01, 0.02]], [0.4])
    twin = g.rotations.copy()
    twin[:, :, :2] *= -1
    # pitch of a non-canonical frame, measured in its own (flipped) basis
    assert np.isclose(pitch_from_rotations(twin)[0], np.pi - 0.4)


def test_rotation_distance_matches_the_angle_of_a_known_turn():
    c, s = np.cos(0.3), np.sin(0.3)
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    rx = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    assert np.isclose(rotation_distance(np.eye(3)[None], rx[None])[0], 0.3)
    assert np.isclose(rotation_distance(np.eye(3)[None], rz[None])[0], 0.3)


def test_pairwise_distances_match_elementwise(rng):
    a, b = random_grasps(rng, 7), random_grasps(rng, 5)
    rot = pairwise_rotation_distance(a.rotations, b.rotations)
    cen = pairwise_centre_distance(a.centres, b.centres)
    for i in range(7):
        assert np.allclose(rot[i], rotation_distance(np.repeat(a.rotations[i:i + 1], 5, 0), b.rotations), atol=1e-6)
        assert np.allclose(cen[i], np.linalg.norm(a.centres[i] - b.centres, axis=1), atol=1e-9)


def test_closing_axes_tie_break_is_unique():
    x, w = closing_axes([[0, 0, 0.0], [0, 0, 0.0]], [[0.0, -0.03, 0.0], [-0.03, 0.0, 0.0]])
    assert np.allclose(x, [[0, 1, 0], [1, 0, 0]])
    assert np.allclose(w, 0.03)


# ------------------------------------------------------------------ the container
def test_container_validates_shapes_and_values():
    with pytest.raises(InputError, match="rotations"):
        Grasps(np.zeros((2, 3)), np.zeros((3, 3, 3)))
    with pytest.raises(InputError, match="finite"):
        Grasps(np.full((1, 3), np.nan), np.eye(3)[None])
    with pytest.raises(InputError, match="proper rotations"):
        Grasps(np.zeros((1, 3)), np.diag([1.0, 1.0, -1.0])[None])
    with pytest.raises(InputError, match="widths"):
        Grasps(np.zeros((1, 3)), np.eye(3)[None], widths=[0.1, 0.2])


def test_container_indexing_concatenation_and_sorting(rng):
    g = random_grasps(rng, 10)
    assert len(g[2:5]) == 3 and len(g[g.scores > 2]) == 0 and len(g[3]) == 1
    both = Grasps.concatenate([g, g[:4], Grasps.empty()])
    assert len(both) == 14 and np.array_equal(both.centres[10:], g.centres[:4])
    s = g.sorted_by_score()
    assert np.all(np.diff(s.scores) <= 0)
    with pytest.raises(ValueError):
        g.centres[0, 0] = 1.0  # arrays are read-only


def test_rigid_transform_moves_every_array(rng):
    g = random_grasps(rng, 10)
    t = np.eye(4)
    t[:3, :3] = random_rotations(rng, 1)[0]
    t[:3, 3] = [0.1, -0.2, 0.3]
    moved = g.transformed(t)
    assert np.allclose(moved.matrices(), t @ g.matrices())
    assert np.allclose(moved.contacts, g.contacts @ t[:3, :3].T + t[:3, 3])
    assert np.allclose(moved.widths, g.widths)


# ------------------------------------------------------------------ file formats
def test_gpnet_text_round_trip_is_exact(tmp_path, rng):
    g = random_grasps(rng, 30)
    write_gpnet_text(tmp_path / "g.txt", ("obj_a", g))
    back = read_gpnet_text(tmp_path / "g.txt")["obj_a"]
    assert np.allclose(back.centres, g.centres, atol=1e-12)
    assert np.allclose(rotation_distance(back.rotations, g.rotations, symmetric=False), 0, atol=1e-7)
    first = (tmp_path / "g.txt").read_text().splitlines()[1].split(",")
    sim = g.centres_in("simulator")[0]
    assert np.allclose([float(v) for v in first[:3]], sim)  # the file holds the simulator centre


def test_gpnet_text_with_several_objects_keeps_order(tmp_path, rng):
    a, b = random_grasps(rng, 3), random_grasps(rng, 4)
    write_grasp_sets(tmp_path / "p.txt", {"b": b, "a": a})
    back = read_grasp_sets(tmp_path / "p.txt")
    assert list(back) == ["b", "a"] and len(back["a"]) == 3


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "no object id"),
        ("0.1,0.2,0.3,1,0,0,0\n", ":1: a grasp line before"),
        ("obj\n0.1,0.2,0.3,1,0,0\n", ":2: expected 7"),
        ("obj\n0.1,0.2,0.3,1,0,0,0\n0.1,x,0.3,1,0,0,0\n", ":3: not a number"),
        ("obj\n0.1,0.2,nan,1,0,0,0\n", ":2: non-finite"),
        ("obj\n0.1,0.2,0.3,0,0,0,0\n", ":2: zero quaternion"),
        ("obj\nobj\n", ":2: object id 'obj' appears twice"),
    ],
)
def test_gpnet_text_bad_input_names_the_line(text, message):
    with pytest.raises(FileFormatError, match=message):
        parse_gpnet_text(text, "f.txt")


def test_missing_and_binary_files_give_clear_errors(tmp_path):
    with pytest.raises(FileFormatError, match="no such file"):
        read_gpnet_text(tmp_path / "none.txt")
    (tmp_path / "bin.txt").write_bytes(b"\xff\xfe\x00\x81garbage")
    with pytest.raises(FileFormatError, match="not a text file"):
        read_gpnet_text(tmp_path / "bin.txt")
    (tmp_path / "bad.h5").write_bytes(b"not hdf5")
    with pytest.raises(FileFormatError, match="not a readable HDF5"):
        read_grasp_sets(tmp_path / "bad.h5")
    with pytest.raises(FileFormatError, match="extension"):
        read_grasp_sets(tmp_path / "x.csv")


def test_acronym_h5_round_trip(tmp_path, rng):
    g = random_grasps(rng, 25)
    success = rng.random(25) > 0.5
    write_acronym_h5(tmp_path / "g.h5", g, "mug_0", {"success": success})
    object_id, back, qualities = read_acronym_h5(tmp_path / "g.h5")
    assert object_id == "mug_0"
    for field in Grasps.field_names():
        assert np.allclose(getattr(back, field), getattr(g, field), equal_nan=True, atol=1e-12)
    assert np.array_equal(qualities["success"], success)


def test_grasp_sets_h5_round_trip(tmp_path, rng):
    sets = {"a": random_grasps(rng, 5), "b": random_grasps(rng, 2)}
    write_grasp_sets(tmp_path / "s.h5", sets)
    back = read_grasp_sets(tmp_path / "s.h5")
    assert list(back) == ["a", "b"]
    assert np.allclose(back["b"].scores, sets["b"].scores)
    assert read_grasp_set_attrs(tmp_path / "s.h5") == {}
    write_grasp_sets(tmp_path / "t.h5", sets, attrs={"outcome_names": '{"0": "success"}'})
    assert read_grasp_set_attrs(tmp_path / "t.h5") == {"outcome_names": '{"0": "success"}'}
    assert list(read_grasp_sets(tmp_path / "t.h5")) == ["a", "b"]
    assert read_grasp_set_attrs(tmp_path / "p.txt") == {}
    with pytest.raises(FileFormatError, match="reserved"):
        write_grasp_sets(tmp_path / "u.h5", sets, attrs={"gpnet_format_version": "9"})
    assert not (tmp_path / "u.h5").exists()


def test_failed_write_leaves_no_file(tmp_path, rng):
    g = random_grasps(rng, 3)
    with pytest.raises(FileFormatError):
        write_acronym_h5(tmp_path / "g.h5", g, "x", {"bad": np.zeros(2)})
    assert list(tmp_path.iterdir()) == []
