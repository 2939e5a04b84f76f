"""Camera model: projection round trips and OpenCV ↔ OpenGL ↔ Blender conventions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gpnet.errors import InputError
from gpnet.grasp import invert_transform
from gpnet.render import Camera, Intrinsics, blender_to_opencv, look_at, opencv_to_blender, opencv_to_opengl, opengl_to_opencv


def random_camera(rng: np.random.Generator, width=320, height=240) -> Camera:
    intr = Intrinsics(rng.uniform(150, 600), rng.uniform(150, 600), rng.uniform(0, width), rng.uniform(0, height), width, height)
    eye = rng.uniform(-1, 1, 3) + np.array([0, 0, 1.5])
    return Camera(intr, look_at(eye[None], rng.uniform(-0.1, 0.1, (1, 3)))[0])


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_world_pixel_world_round_trip(seed):
    rng = np.random.default_rng(seed)
    cam = random_camera(rng)
    pts = rng.uniform(-0.2, 0.2, (50, 3))
    uv, z = cam.project(pts)
    assert np.all(z > 0)
    back = cam.unproject(uv, z)
    np.testing.assert_allclose(back, pts, atol=1e-9)


def test_projection_matches_calibration_matrix(rng):
    cam = random_camera(rng)
    pts = rng.uniform(-0.2, 0.2, (20, 3))
    pc = (pts - cam.position) @ cam.extrinsics[:3, :3]  # camera frame
    homo = pc @ cam.intrinsics.matrix.T
    uv, z = cam.project(pts)
    np.testing.assert_allclose(uv, homo[:, :2] / homo[:, 2:], atol=1e-9)
    np.testing.assert_allclose(z, pc[:, 2], atol=1e-12)


def test_look_at_axes_follow_opencv():
    ext = look_at(np.array([[1.0, 0.0, 0.0]]), np.zeros((1, 3)))[0]
    np.testing.assert_allclose(ext[:3, 2], [-1, 0, 0], atol=1e-12)  # +Z forward: towards target
    np.testing.assert_allclose(ext[:3, 1], [0, 0, -1], atol=1e-12)  # +Y down
    np.testing.assert_allclose(ext[:3, 0], [0, 1, 0], atol=1e-12)  # +X right (looking along −X, Z up)
    assert np.isclose(np.linalg.det(ext[:3, :3]), 1.0)
    with pytest.raises(InputError, match="parallel"):
        look_at(np.array([[0.0, 0.0, 1.0]]), np.zeros((1, 3)))


def test_target_projects_to_principal_point(rng):
    cam = random_camera(rng)
    target = cam.position + 0.7 * cam.forward
    uv, z = cam.project(target[None])
    np.testing.assert_allclose(uv[0], [cam.intrinsics.cx, cam.intrinsics.cy], atol=1e-9)
    assert math.isclose(z[0], 0.7, abs_tol=1e-12)


def test_opencv_opengl_blender_round_trips(rng):
    cam = random_camera(rng)
    gl = opencv_to_opengl(cam.extrinsics)
    np.testing.assert_allclose(opengl_to_opencv(gl), cam.extrinsics, atol=1e-15)
    np.testing.assert_allclose(blender_to_opencv(opencv_to_blender(cam.extrinsics)), cam.extrinsics, atol=1e-15)
    # OpenGL looks along its −Z and has +Y up: the camera's forward is −Z_gl, down is −Y_gl.
    np.testing.assert_allclose(-gl[:3, 2], cam.forward, atol=1e-15)
    np.testing.assert_allclose(-gl[:3, 1], cam.extrinsics[:3, 1], atol=1e-15)
    assert Camera.from_opengl(cam.intrinsics, gl) == cam
    with pytest.raises(InputError, match="unit scale"):
        blender_to_opencv(np.diag([2.0, 2.0, 2.0, 1.0]))


def test_opengl_projection_maps_pixel_centres_to_ndc(rng):
    cam = random_camera(rng, width=97, height=61)
    intr = cam.intrinsics
    near, far = 0.1, 4.0
    proj = intr.opengl_projection(near, far)
    pts = rng.uniform(-0.2, 0.2, (30, 3))
    uv, z = cam.project(pts)
    gl_points = (invert_transform(cam.opengl_extrinsics()) @ np.c_[pts, np.ones(30)].T).T
    clip = gl_points @ proj.T
    ndc = clip[:, :3] / clip[:, 3:]
    np.testing.assert_allclose(ndc[:, 0], 2 * (uv[:, 0] + 0.5) / intr.width - 1, atol=1e-9)
    np.testing.assert_allclose(ndc[:, 1], 1 - 2 * (uv[:, 1] + 0.5) / intr.height, atol=1e-9)
    # The depth buffer d = (z_ndc + 1) / 2 inverts exactly to the camera depth.
    from gpnet.render import depth_from_buffer

    np.testing.assert_allclose(depth_from_buffer((ndc[:, 2] + 1) / 2, near, far), z, rtol=1e-9)
    back = Intrinsics.from_opengl_projection(proj, intr.width, intr.height)
    np.testing.assert_allclose([back.fx, back.fy, back.cx, back.cy], [intr.fx, intr.fy, intr.cx, intr.cy], atol=1e-9)


def test_blender_intrinsics_round_trip():
    intr = Intrinsics(525.0, 525.0, 330.2, 231.7, 640, 480)
    settings_ = intr.to_blender(sensor_width_mm=36.0)
    assert settings_["sensor_fit"] == "HORIZONTAL"
    assert math.isclose(settings_["lens"], 525.0 * 36.0 / 640)
    back = Intrinsics.from_blender(settings_)
    np.testing.assert_allclose([back.fx, back.fy, back.cx, back.cy], [intr.fx, intr.fy, intr.cx, intr.cy], atol=1e-9)
    # A centred camera has no shift.
    centred = Intrinsics.from_fov(640, 480, 45.0).to_blender()
    assert centred["shift_x"] == 0 and centred["shift_y"] == 0
    with pytest.raises(InputError, match="square pixels"):
        Intrinsics(500.0, 520.0, 320, 240, 640, 480).to_blender()


def test_dict_round_trip_and_bad_input(rng):
    cam = random_camera(rng)
    back = Camera.from_dict(cam.to_dict())
    assert back == cam
    assert back.extrinsics.flags.writeable is False
    with pytest.raises(InputError, match="rotation"):
        Camera(cam.intrinsics, np.diag([1.0, 1.0, -1.0, 1.0]))
    with pytest.raises(InputError, match="NaN"):
        Camera(cam.intrinsics, np.full((4, 4), np.nan))
    with pytest.raises(InputError, match="fx"):
        Intrinsics(-1.0, 1.0, 0, 0, 10, 10)
    with pytest.raises(InputError, match="width"):
        Intrinsics(1.0, 1.0, 0, 0, 0, 10)
    with pytest.raises(InputError, match="unknown"):
        Intrinsics.from_dict({**cam.intrinsics.to_dict(), "skew": 0})


def test_fov_and_resize():
    intr = Intrinsics.from_fov(640, 480, 45.0)
    assert math.isclose(intr.fov_y_deg, 45.0)
    assert (intr.cx, intr.cy) == (319.5, 239.5)
    half = intr.resized(320, 240)
    assert (half.cx, half.cy) == (159.5, 119.5)
    assert math.isclose(half.fy, intr.fy / 2)
