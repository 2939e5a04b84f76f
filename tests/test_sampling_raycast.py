"""Ray casting (gpnet.sampling.raycast): embree and numpy engines, exits through internal faces."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from gpnet.errors import InputError
from gpnet.sampling import depth_behind, exit_points, first_hits, has_embree, sample_cone_directions, sample_surface_points

needs_embree = pytest.mark.skipif(not has_embree(), reason="embreex is not installed")


def _inward_rays(mesh, n, rng, half_angle=0.6):
    points, _, normals = sample_surface_points(mesh, n, rng)
    return points, sample_cone_directions(-normals, half_angle, rng)


def crossed_boxes() -> trimesh.Trimesh:
    """Two overlapping closed boxes (a plus sign): watertight shells with internal faces."""
    return trimesh.util.concatenate([trimesh.creation.box([0.1, 0.04, 0.04]),
                                     trimesh.creation.box([0.04, 0.1, 0.04])])


def test_numpy_engine_finds_the_nearest_face_of_a_box():
    box = trimesh.creation.box([0.1, 0.2, 0.3])
    origins = np.array([[0.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 5.0, 5.0]])
    directions = np.array([[1.0, 0, 0], [1.0, 0, 0], [0, 0, -1.0], [1.0, 0, 0]])
    faces, t = first_hits(box, origins, directions, engine="numpy")
    np.testing.assert_allclose(t[:3], [0.05, 0.95, 0.15], atol=1e-12)
    np.testing.assert_allclose(box.face_normals[faces[:3]], [[1, 0, 0], [-1, 0, 0], [0, 0, -1]], atol=1e-12)
    assert faces[3] == -1 and np.isinf(t[3])


@needs_embree
@pytest.mark.parametrize("make", [lambda: trimesh.creation.icosphere(2, radius=0.05),
                                  lambda: trimesh.creation.annulus(0.02, 0.04, 0.05),
                                  crossed_boxes])
def test_embree_and_numpy_engines_give_the_same_exits(make):
    mesh = make()
    origins, directions = _inward_rays(mesh, 400, np.random.default_rng(5))
    f_e, p_e, t_e = exit_points(mesh, origins, directions, engine="embree")
    f_n, p_n, t_n = exit_points(mesh, origins, directions, engine="numpy")
    np.testing.assert_array_equal(f_e >= 0, f_n >= 0)
    if mesh.body_count == 1:  # (crossed boxes have coplanar twin faces: either may be reported)
        assert np.mean(f_e == f_n) > 0.99  # only rays through a shared edge may pick the other face
    ok = f_e >= 0
    np.testing.assert_allclose(p_e[ok], p_n[ok], atol=1e-9)
    np.testing.assert_allclose(t_e[ok], t_n[ok], atol=1e-9)
    f1, t1 = first_hits(mesh, origins - 1e-3 * directions, directions, engine="embree")
    f2, t2 = first_hits(mesh, origins - 1e-3 * directions, directions, engine="numpy")
    np.testing.assert_allclose(t1, t2, atol=1e-9)


@pytest.mark.parametrize("engine", ["numpy"] + (["embree"] if has_embree() else []))
def test_exit_passes_through_internal_faces_of_overlapping_shells(engine):
    mesh = crossed_boxes()
    origins = np.array([[-0.05, 0.0, 0.0], [0.0, -0.05, 0.01], [0.0, 0.0, -0.02]])
    directions = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])
    faces, points, t = exit_points(mesh, origins, directions, engine=engine)
    np.testing.assert_allclose(points, [[0.05, 0, 0], [0, 0.05, 0.01], [0, 0, 0.02]], atol=1e-12)
    np.testing.assert_allclose(t, [0.1, 0.1, 0.04], atol=1e-12)
    # without the crossing count the first exit face (internal: the other box's wall) is taken
    _, first_exit, _ = exit_points(mesh, origins[:1], directions[:1], engine=engine, winding=False)
    np.testing.assert_allclose(first_exit, [[0.02, 0, 0]], atol=1e-12)


@pytest.mark.parametrize("engine", ["numpy"] + (["embree"] if has_embree() else []))
def test_exit_points_lie_on_the_surface_along_the_ray(engine):
    mesh = trimesh.creation.annulus(0.02, 0.04, 0.05)
    origins, directions = _inward_rays(mesh, 300, np.random.default_rng(8))
    faces, points, t = exit_points(mesh, origins, directions, engine=engine)
    assert np.all(faces >= 0)
    np.testing.assert_allclose(points, origins + t[:, None] * directions, atol=1e-12)
    _, distance, _ = trimesh.proximity.closest_point(mesh, points)
    assert distance.max() < 1e-9
    # the ray leaves the object there: its exit face looks along the ray
    assert np.all(np.einsum("ij,ij->i", mesh.face_normals[faces], directions) > 0)


@pytest.mark.parametrize("engine", ["numpy"] + (["embree"] if has_embree() else []))
def test_depth_behind_tells_internal_faces_from_the_exterior(engine):
    mesh = crossed_boxes()
    points = np.array([[-0.05, 0.0, 0.0],    # exterior end face of the long box
                       [-0.02, 0.0, 0.0],    # the cross box's wall, inside the long box
                       [-0.02, 0.04, 0.0]])  # the same wall where it is exterior
    normals = np.array([[-1.0, 0, 0], [-1.0, 0, 0], [-1.0, 0, 0]])
    np.testing.assert_array_equal(depth_behind(mesh, points, normals, engine), [0, 1, 0])


def test_open_mesh_uses_the_first_exit_face():
    box = trimesh.creation.box([0.1, 0.1, 0.1])
    top = np.flatnonzero(box.face_normals[:, 2] > 0.5)
    open_box = trimesh.Trimesh(box.vertices, np.delete(box.faces, top, axis=0), process=False)
    assert not open_box.is_watertight
    faces, points, _ = exit_points(open_box, np.array([[0.0, 0, -0.05], [0.0, -0.05, 0]]),
                                   np.array([[0, 0, 1.0], [0, 1.0, 0]]), engine="numpy")
    assert faces[0] == -1 and np.all(np.isnan(points[0]))  # through the missing lid: a miss
    np.testing.assert_allclose(points[1], [0, 0.05, 0], atol=1e-12)


def test_bad_rays_raise_input_error():
    box = trimesh.creation.box()
    with pytest.raises(InputError):
        first_hits(box, np.zeros((2, 3)), np.zeros((3, 3)))
    with pytest.raises(InputError):
        exit_points(box, np.zeros((2, 2)), np.zeros((2, 2)))
    with pytest.raises(InputError, match="engine"):
        first_hits(box, np.zeros((1, 3)), np.ones((1, 3)), engine="optix")


@needs_embree
def test_sampler_gives_the_same_pairs_with_either_engine():
    from gpnet.sampling import propose_contact_pairs

    mesh = trimesh.creation.annulus(0.02, 0.04, 0.05)
    a, keep_a = propose_contact_pairs(mesh, 2000, 0.5, 0.085, np.random.default_rng(3), engine="embree")
    b, keep_b = propose_contact_pairs(mesh, 2000, 0.5, 0.085, np.random.default_rng(3), engine="numpy")
    np.testing.assert_array_equal(a.c1, b.c1)
    np.testing.assert_allclose(a.c2, b.c2, atol=1e-9)
    assert np.mean(keep_a == keep_b) > 0.995  # a ray exactly through an edge may see the other face
