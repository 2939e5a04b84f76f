"""World façade and the gripper body: frames, state save/restore, finger coupling."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gpnet.errors import ConfigError, InputError, MeshError
from gpnet.grasp import invert_transform, quaternion_to_matrix
from gpnet.gripper import available_grippers, load_gripper
from gpnet.sim import GripperBody, World
from gpnet.sim.world import pose_matrix, pose_tuple, pose_tuples
from sim_objects import make_box_object, standing_pose


def random_pose(rng) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = quaternion_to_matrix(rng.standard_normal((1, 4)))[0]
    pose[:3, 3] = rng.uniform(-1, 1, 3)
    return pose


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_pose_conversions_round_trip(seed):
    pose = random_pose(np.random.default_rng(seed))
    np.testing.assert_allclose(pose_matrix(*pose_tuple(pose)), pose, atol=1e-12)
    np.testing.assert_allclose(invert_transform(pose) @ pose, np.eye(4), atol=1e-12)
    positions, quaternions = pose_tuples(pose[None])
    np.testing.assert_allclose(pose_matrix(positions[0], quaternions[0]), pose, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-2.0, 2.0, allow_nan=False), min_size=7, max_size=7))
def test_pose_matrix_gives_exactly_the_numbers_of_quaternion_to_matrix(values):
    """The plain-float fast path is bit-identical to the batched numpy conversion (so
    switching between them changes no simulated number), unnormalised input included."""
    position, quaternion_xyzw = values[:3], values[3:]
    x, y, z, w = quaternion_xyzw
    if np.linalg.norm(quaternion_xyzw) < 1e-9:
        with pytest.raises(InputError):
            pose_matrix(position, quaternion_xyzw)
        return
    expected = np.eye(4)
    expected[:3, :3] = quaternion_to_matrix(np.array([[w, x, y, z]], dtype=np.float64))[0]
    expected[:3, 3] = position
    np.testing.assert_array_equal(pose_matrix(position, quaternion_xyzw), expected)
    np.testing.assert_array_equal(pose_matrix(np.array(position), np.array(quaternion_xyzw)), expected)


def test_pose_is_the_link_frame_not_the_inertial_frame(rng):
    spec = load_gripper("gpnet_box")
    with World() as world:
        body = world.load_urdf(spec.urdf_path)
        assert world.inertial_offset(body)[2, 3] == pytest.approx(0.0691)  # palm mass centre
        pose = random_pose(rng)
        world.set_pose(body, pose)
        np.testing.assert_allclose(world.pose(body), pose, atol=1e-9)


def test_worlds_are_independent(tmp_path):
    box = make_box_object(tmp_path)
    with World() as first, World() as second:
        up = standing_pose(box)
        up[2, 3] += 0.1
        a, b = first.add_object(box, up), second.add_object(box, up)
        first.step(60)
        assert first.pose(a)[2, 3] < up[2, 3] - 0.01  # fell
        np.testing.assert_array_equal(second.pose(b), up)  # untouched by the other world's steps


def test_add_object_applies_its_friction_and_rejects_missing_files(tmp_path):
    box = make_box_object(tmp_path, friction=0.37, spinning_friction=0.02, rolling_friction=0.003)
    with World() as world:
        body = world.add_object(box, standing_pose(box))
        info = world.client.getDynamicsInfo(body, -1)
        assert info[0] == pytest.approx(box.mass)
        assert (info[1], info[6], info[7]) == pytest.approx((0.37, 0.003, 0.02))
        missing = dataclasses.replace(box, root=tmp_path / "nope")
        with pytest.raises(MeshError, match="not found"):
            world.add_object(missing)
        with pytest.raises(InputError):
            world.set_pose(body, np.full((4, 4), np.nan))


def test_save_restore_replays_bit_identically(tmp_path):
    box = make_box_object(tmp_path)
    with World() as world:
        body = world.add_object(box)
        start = np.eye(4)
        start[:3, :3] = quaternion_to_matrix(np.array([[0.9, 0.3, 0.2, 0.1]]))[0]
        start[2, 3] = 0.12
        world.set_pose(body, start)
        state = world.save()
        trajectories = []
        for _ in range(2):
            world.restore(state)
            poses = []
            for _ in range(40):
                world.step(3)
                poses.append(world.pose(body))
            trajectories.append(np.array(poses))
        np.testing.assert_array_equal(trajectories[0], trajectories[1])
        assert np.abs(trajectories[0][-1] - start).max() > 0.01  # it did move


def test_penetration_measures_depth_without_stepping(tmp_path):
    box = make_box_object(tmp_path)
    with World() as world:
        body = world.add_object(box, standing_pose(box))
        assert world.penetration(body, world.plane) < 1e-3
        sunk = standing_pose(box)
        sunk[2, 3] -= 0.01
        world.set_pose(body, sunk)
        assert world.penetration(body, world.plane) == pytest.approx(0.01, abs=2e-3)
        assert world.steps_taken == 0


@pytest.mark.parametrize("name", available_grippers())
def test_every_bundled_gripper_loads_open_and_closes_fully(name):
    spec = load_gripper(name)
    with World() as world:
        gripper = GripperBody(world, spec)
        assert gripper.opening() == pytest.approx(spec.max_opening)
        gripper.close()
        world.step(int(1.5 * 0.0425 / spec.closing_speed / world.time_step))
        assert gripper.fully_closed()
        # pybullet's joint limits are soft: the fingers may overshoot "closed" by a few mm
        assert abs(gripper.opening() - (spec.max_opening - sum(gripper.finger_travel))) < 8e-3
        # the carrying constraint holds the gripper where it was put despite gravity
        np.testing.assert_allclose(gripper.pose()[:3, 3], [0.0, 0.0, 10.0], atol=2e-3)


@pytest.mark.parametrize("gear_force", [0.0, 2000.0])
@pytest.mark.parametrize("name", available_grippers())
def test_fingers_stay_symmetric_and_centre_an_off_centre_object(tmp_path, name, gear_force):
    """One finger meets the box 15 mm before the other; coupled fingers push it to the
    centre instead of being pushed open (as the seed protocol runs them: equal commands and
    the projection after every step, with or without a gear constraint)."""
    spec = load_gripper(name)
    box = make_box_object(tmp_path, extents=(0.04, 0.04, 0.08), friction=0.3)
    with World(erp=0.8) as world:
        body = world.add_object(box, standing_pose(box, x=0.015))
        gripper = GripperBody(world, spec, gear_force=gear_force)
        assert (gripper.gear is not None) == (gear_force > 0)
        pose = np.eye(4)
        pose[2, 3] = 0.06
        gripper.teleport(pose)
        gripper.close()
        drift = 0.0
        for _ in range(150):
            world.step()
            q = gripper.finger_positions()
            drift = max(drift, abs(q[0] - q[1]))  # what one step does before the projection
            gripper.symmetrise()
            q = gripper.finger_positions()
            assert q[0] == q[1]
        assert gripper.touching(body).all()
        # one step of the closing travel is 0.42 mm: after the first touch, one step lets the
        # free finger run ahead of the blocked one by less than 2.5 of those
        assert drift < 1e-3
        assert abs(world.pose(body)[0, 3]) < 1e-3  # centred between the pads
        assert gripper.opening() == pytest.approx(0.04, abs=1.5e-3)


@pytest.mark.parametrize("name", available_grippers())
def test_squeezed_box_feels_the_commanded_closing_force(tmp_path, name):
    spec = load_gripper(name)
    box = make_box_object(tmp_path, extents=(0.05, 0.05, 0.08))
    with World(erp=0.8) as world:
        body = world.add_object(box, standing_pose(box))
        gripper = GripperBody(world, spec)
        pose = np.eye(4)
        pose[2, 3] = 0.065
        gripper.teleport(pose)
        gripper.close()
        for _ in range(100):
            world.step()
            gripper.symmetrise()
        normal_forces = [forces.sum() for _, forces in gripper.contacts(body)]
        np.testing.assert_allclose(normal_forces, spec.closing_force, rtol=0.2)
        np.testing.assert_allclose(gripper.contact_points(body)[:, 0], [-0.025, 0.025], atol=1.5e-3)


def test_gripper_without_its_finger_joints_is_a_config_error(tmp_path):
    folder = tmp_path / "broken"
    folder.mkdir()
    source = load_gripper("gpnet_box")
    (folder / "gripper.urdf").write_text(source.urdf_path.read_text())
    data = {**json.loads((source.urdf_path.parent / "gripper.json").read_text()),
            "finger_joints": ["left_finger_joint", "thumb_joint"]}
    (folder / "gripper.json").write_text(json.dumps(data))
    with World() as world, pytest.raises(ConfigError, match="thumb_joint"):
        GripperBody(world, load_gripper(folder))


def test_one_contact_query_matches_the_per_finger_queries(tmp_path):
    """The fused per-step queries give what per-link ``getContactPoints`` calls give, and
    :meth:`GripperBody.symmetrise` returns the joint position both fingers are left at."""
    spec = load_gripper("gpnet_box")
    box = make_box_object(tmp_path, extents=(0.04, 0.04, 0.08))
    with World(erp=0.8) as world:
        body = world.add_object(box, standing_pose(box, x=0.01))
        gripper = GripperBody(world, spec)
        pose = np.eye(4)
        pose[2, 3] = 0.06
        gripper.teleport(pose)
        gripper.close()
        seen = set()
        for _ in range(120):
            world.step()
            q = gripper.symmetrise()
            np.testing.assert_array_equal(gripper.finger_positions(), [q, q])
            assert spec.max_opening - (q + q) == gripper.opening()
            per_link = [world.client.getContactPoints(gripper.body, body, link, -1) for link in gripper.fingers]
            fused = gripper.finger_contact_points(body)
            assert [list(f) for f in fused] == [list(p) for p in per_link]
            assert gripper.any_finger_touches(body) == any(per_link)
            np.testing.assert_array_equal(gripper.touching(body), [bool(p) for p in per_link])
            seen.add(tuple(bool(p) for p in per_link))
        assert (True, True) in seen and (False, False) in seen  # both cases were compared
        # the palm pressed onto the box top (fingers open, clear of it): not a finger contact
        pose[2, 3] = 0.05
        gripper.release()
        gripper.teleport(pose)
        world.step()
        assert any(p[3] == -1 for p in world.client.getContactPoints(gripper.body, body))
        assert gripper.finger_contact_points(body) == ([], [])
        assert not gripper.any_finger_touches(body)


def test_quiet_native_output_silences_and_restores_the_descriptors(capfd):
    from gpnet.sim.world import quiet_native_output

    before = [os.fstat(fd) for fd in (1, 2)]
    with quiet_native_output():
        os.write(1, b"hidden-out\n")
        os.write(2, b"hidden-err\n")
    with pytest.raises(ZeroDivisionError):  # Python exceptions still surface ...
        with quiet_native_output():
            1 / 0
    after = [os.fstat(fd) for fd in (1, 2)]  # ... and the descriptors come back anyway
    assert all(os.path.samestat(a, b) for a, b in zip(before, after))
    os.write(1, b"shown-out\n")
    out, err = capfd.readouterr()
    assert "hidden" not in out + err and "shown-out" in out


def test_worlds_and_native_prints_stay_quiet_in_a_fresh_process():
    """pybullet's ``build time`` banner and ``argv[0]=`` line, and C-buffered text printed
    inside the block into a pipe, do not reach the process's output."""
    code = ("import ctypes, sys\n"
            "from gpnet.sim import World\n"
            "from gpnet.sim.world import quiet_native_output\n"
            "World().close(); World().close()\n"
            "with quiet_native_output():\n"
            "    ctypes.CDLL(None).printf(b'native-buffered')\n"
            "print('python-ok')\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "python-ok" in done.stdout
    for text in ("argv[0]=", "build time", "native-buffered"):
        assert text not in done.stdout + done.stderr
