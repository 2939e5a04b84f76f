"""The MuJoCo engine of the seed protocol: MJCF from gripper data, outcomes on constructed
cases (the same physical scenarios as the PyBullet trial's), determinism, agreement."""

from __future__ import annotations

import numpy as np
import pytest

from gpnet.errors import ConfigError, InputError
from gpnet.grasp import Grasps
from gpnet.gripper import available_grippers, load_gripper
from gpnet.sim import Outcome, SeedTrialConfig, simulate_seed
from gpnet.sim.mjcf import MujocoModelConfig, parse_gripper_urdf, seed_scene_xml
from gpnet.sim.mujoco_seed import MujocoSeedRunner, simulate_seed_mujoco
from sim_objects import make_box_object, standing_pose
from test_sim_seed import BOX, CASES, GPNET_BOX, top_grasp

import mujoco  # noqa: E402  (a core dependency: a broken install must fail, not skip)


def run_case(tmp_path, outcome: Outcome, gripper=GPNET_BOX):
    box_kwargs, grasps, overrides = CASES[outcome]
    box = make_box_object(tmp_path, **box_kwargs)
    return simulate_seed_mujoco(box, standing_pose(box), grasps, gripper, SeedTrialConfig(**overrides), seed=3)


# ------------------------------------------------------------------ MJCF from the gripper's data
@pytest.mark.parametrize("name", available_grippers())
def test_mjcf_gripper_matches_its_description(tmp_path, name):
    """Every bundled gripper converts; with the fingers open the pads' inner faces are at
    x = ±max_opening/2 and closing to the joint limit brings them together."""
    spec = load_gripper(name)
    box = make_box_object(tmp_path)
    model = mujoco.MjModel.from_xml_string(seed_scene_xml(box, standing_pose(box), spec, 1 / 120))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    parsed = parse_gripper_urdf(spec)
    assert len(parsed.fingers) == 2
    gripper = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "gripper")
    inner = []
    for k in range(2):
        geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"finger_{k}_0")  # the pad: first box
        local = data.geom_xpos[geom] - data.xpos[gripper]  # gripper parked unrotated
        inner.append(local[0] + (1 if k == 0 else -1) * model.geom_size[geom][0])
    assert inner[1] - inner[0] == pytest.approx(spec.max_opening, abs=1e-9)
    travel = sum(slide.limits[1] for slide, _ in parsed.fingers)
    assert travel == pytest.approx(spec.max_opening, abs=1e-9)
    # the object's inertial is the prepared one; its friction wins every contact (priority)
    obj = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "object")
    assert model.body_mass[obj] == pytest.approx(box.mass)
    object_geoms = np.flatnonzero(model.geom_bodyid == obj)
    assert len(object_geoms) == len(box.collision_parts) > 0
    assert np.all(model.geom_priority[object_geoms] == 1)
    np.testing.assert_allclose(model.geom_friction[object_geoms[0]],
                               [box.friction, box.spinning_friction, box.rolling_friction])


def test_mjcf_rejects_a_gripper_it_cannot_convert(tmp_path):
    spec = load_gripper("gpnet_box")
    urdf = (tmp_path / "g.urdf")
    urdf.write_text(spec.urdf_path.read_text().replace('<geometry><box size="0.030 0.022 0.048"/></geometry>',
                                                       '<geometry><sphere radius="0.01"/></geometry>'))
    odd = spec.replace(urdf="g.urdf", root=str(tmp_path))
    with pytest.raises(ConfigError, match="box"):
        parse_gripper_urdf(odd)
    with pytest.raises(ConfigError, match="no joint"):
        parse_gripper_urdf(spec.replace(finger_joints=("left_finger_joint", "nope")))


def test_model_config_validation():
    with pytest.raises(ConfigError, match="condim"):
        MujocoModelConfig(condim=5)
    with pytest.raises(ConfigError, match="time_step"):
        MujocoModelConfig(time_step=0.5)


# ------------------------------------------------------------------ outcomes
@pytest.mark.parametrize("outcome", [Outcome.SUCCESS, Outcome.COLLIDED_GROUND, Outcome.COLLIDED_OBJECT,
                                     Outcome.CONTACT_MISMATCH, Outcome.UNTOUCHED, Outcome.DROPPED,
                                     Outcome.UNSTABLE], ids=lambda o: o.label)
def test_constructed_cases_give_the_pybullet_outcome(tmp_path, outcome):
    """The PyBullet trial's physical scenarios give the same outcome in MuJoCo."""
    results = run_case(tmp_path, outcome)
    assert results.labels == [outcome.label]
    if outcome in (Outcome.COLLIDED_GROUND, Outcome.COLLIDED_OBJECT):
        assert results.steps[0] == 0  # kinematic pre-checks: no physics step
        assert np.isnan(results.opening[0])
    else:
        assert results.steps[0] > 0


def test_centred_box_grasp_measures_like_pybullet(tmp_path):
    box = make_box_object(tmp_path, extents=BOX)
    grasps = top_grasp(-0.025, 0.025, 0.05)
    mj = simulate_seed_mujoco(box, standing_pose(box), grasps, GPNET_BOX, seed=3)
    pb = simulate_seed(box, standing_pose(box), grasps, GPNET_BOX, seed=3)
    assert mj.labels == pb.labels == ["success"]
    assert mj.opening[0] == pytest.approx(0.05, abs=0.002)  # closed on the 50 mm box (soft contacts)
    np.testing.assert_allclose(mj.contacts[0][:, 0], [-0.025, 0.025], atol=0.002)
    assert mj.slip[0] < 0.002


def test_grasp_beside_the_object_is_untouched_and_too_wide_is_not_grasped(tmp_path):
    box = make_box_object(tmp_path / "box", extents=BOX)
    beside = simulate_seed_mujoco(box, standing_pose(box), top_grasp(0.075, 0.125, 0.05), GPNET_BOX)
    assert beside.labels == ["untouched"]
    wide = make_box_object(tmp_path / "wide", extents=(0.10, 0.05, 0.08), name="wide")  # wider than 85 mm
    result = simulate_seed_mujoco(wide, standing_pose(wide), top_grasp(-0.05, 0.05, 0.05), GPNET_BOX)
    assert result.labels == ["collided_object"]  # the pads come down on its top


def test_second_gripper_grasps_the_box(tmp_path):
    box = make_box_object(tmp_path, extents=BOX)
    result = simulate_seed_mujoco(box, standing_pose(box), top_grasp(-0.025, 0.025, 0.05),
                                  load_gripper("robotiq_2f85_box"), seed=3)
    assert result.labels == ["success"]


# ------------------------------------------------------------------ determinism
def _mixed_grasps() -> Grasps:
    """Grasps of every kind on the standing box: centred, off-centre, low, beside, tilted."""
    c1 = np.array([[-0.025, 0, 0.05], [-0.025, 0.01, 0.06], [-0.025, 0, 0.005], [0.275, 0, 0.05],
                   [-0.025, -0.012, 0.04], [-0.025, 0, 0.07]])
    c2 = c1 + np.array([0.05, 0, 0])
    c2[3] = c1[3] + [0.05, 0, 0]
    return Grasps.from_contacts(c1, c2, np.array([np.pi / 2, np.pi / 2, np.pi / 2, np.pi / 2, 1.2, 1.9]))


def test_outcomes_do_not_depend_on_the_batch(tmp_path, monkeypatch):
    import gpnet.sim.mujoco_seed as engine

    box = make_box_object(tmp_path, extents=BOX)
    grasps = _mixed_grasps()
    runner = MujocoSeedRunner(box, standing_pose(box), GPNET_BOX, seed=5)
    whole = runner.run(grasps)
    assert (whole.outcome == int(Outcome.SUCCESS)).sum() >= 2
    reversed_ = runner.run(grasps[::-1])
    one_by_one = [runner.run(grasps[i:i + 1]) for i in range(len(grasps))]
    np.testing.assert_array_equal(whole.outcome, reversed_.outcome[::-1])
    np.testing.assert_array_equal(whole.outcome, np.concatenate([r.outcome for r in one_by_one]))
    np.testing.assert_array_equal(whole.opening, np.concatenate([r.opening for r in one_by_one]))
    np.testing.assert_array_equal(whole.slip, np.concatenate([r.slip for r in one_by_one]))
    monkeypatch.setattr(engine, "BATCH", 4)  # batches of 4 and 2
    batched = runner.run(grasps)
    np.testing.assert_array_equal(whole.outcome, batched.outcome)
    np.testing.assert_array_equal(whole.contacts, batched.contacts)
    fresh = simulate_seed_mujoco(box, standing_pose(box), grasps, GPNET_BOX, seed=5)
    np.testing.assert_array_equal(whole.outcome, fresh.outcome)
    np.testing.assert_array_equal(whole.steps, fresh.steps)


def test_bad_input(tmp_path):
    box = make_box_object(tmp_path)
    with pytest.raises(InputError, match="scene_pose"):
        MujocoSeedRunner(box, np.eye(3), GPNET_BOX)
    with pytest.raises(InputError, match="Grasps"):
        MujocoSeedRunner(box, standing_pose(box), GPNET_BOX).run(np.zeros((2, 7)))
    empty = simulate_seed_mujoco(box, standing_pose(box), Grasps.empty(), GPNET_BOX)
    assert len(empty) == 0


# ------------------------------------------------------------------ agreement with PyBullet
def test_agrees_with_pybullet_on_a_fixed_set(bundled_sources, prepared_bundled):
    """The factory's own candidates on the bundled objects of seed 7 (those with candidates:
    bottle, bowl, glass, mug; the others are wider than the gripper): success/failure agree
    on at least 85 % (benchmarks/sim_engines.py measures the real figure on 20+ objects)."""
    from gpnet.sampling import SamplingConfig, sample_candidates
    from gpnet.sim import find_stable_poses

    a, b = [], []
    for mesh in sorted(bundled_sources(7).glob("*.obj")):  # the first of each category
        prepared = prepared_bundled(mesh.stem)
        rng = np.random.default_rng(0)
        pose = find_stable_poses(prepared, 1, rng)[0]
        grasps = sample_candidates(prepared.mesh, SamplingConfig(n_pairs=12, pitches=3), rng, object_pose=pose,
                                   gripper=GPNET_BOX)
        a.append(simulate_seed(prepared, pose, grasps, GPNET_BOX, seed=1).outcome)
        b.append(simulate_seed_mujoco(prepared, pose, grasps, GPNET_BOX, seed=1).outcome)
    a, b = np.concatenate(a), np.concatenate(b)
    assert len(a) == 4 * 36 and (a == 0).sum() >= 5  # the set has successes to agree on
    agreement = np.mean((a == 0) == (b == 0))
    assert agreement >= 0.85, f"success/failure agreement {agreement:.3f}"


def test_urdf_origins_are_fixed_axis_roll_pitch_yaw():
    import xml.etree.ElementTree as ET

    from gpnet.sim.mjcf import _origin

    pose = _origin(ET.fromstring('<origin xyz="0.1 0 0" rpy="0 0 1.5707963267948966"/>'))
    np.testing.assert_allclose(pose[:3, :3] @ [1.0, 0, 0], [0, 1.0, 0], atol=1e-12)  # yaw turns X into Y
    pose = _origin(ET.fromstring('<origin rpy="1.5707963267948966 0 1.5707963267948966"/>'))
    # roll first about the fixed X (Y -> Z), then yaw about the fixed Z (X -> Y)
    np.testing.assert_allclose(pose[:3, :3] @ [0, 1.0, 0], [0, 0, 1.0], atol=1e-12)
    np.testing.assert_allclose(pose[:3, :3] @ [1.0, 0, 0], [0, 1.0, 0], atol=1e-12)
    np.testing.assert_array_equal(_origin(None), np.eye(4))
