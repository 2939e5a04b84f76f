"""Seed-protocol grasp trials: every outcome, replays, pure helpers, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from gpnet.errors import ConfigError, InputError
from gpnet.grasp import Grasps
from gpnet.gripper import load_gripper
from gpnet.sim import Outcome, SeedTrialConfig, SeedTrialRunner, TrialResults, simulate_seed
from gpnet.sim.seed_protocol import (
    approach_offsets,
    contact_mismatch,
    gripper_poses,
    pad_distances,
    shake_trajectory,
)
from sim_objects import make_box_object, standing_pose

GPNET_BOX = load_gripper("gpnet_box")
BOX = (0.05, 0.05, 0.08)  # a 50 mm x 50 mm x 80 mm box standing on z = 0
BAR = (0.20, 0.04, 0.04)  # a 200 mm bar lying along world X


def top_grasp(x1, x2, height, y=0.0, widths=None) -> Grasps:
    """A grasp closing along world X between (x1, y, height) and (x2, y, height), from above."""
    grasps = Grasps.from_contacts(np.array([[x1, y, height]]), np.array([[x2, y, height]]), np.array([np.pi / 2]))
    return grasps if widths is None else grasps.replace(widths=np.array([widths]))


def bar_end_grasp() -> Grasps:
    """From above, closing along world Y, 80 mm from the bar's centre (its mass centre)."""
    return Grasps.from_contacts(np.array([[0.08, -0.02, 0.03]]), np.array([[0.08, 0.02, 0.03]]),
                                np.array([np.pi / 2]))


# Each outcome code, produced by a physical scenario: (object, grasp, config overrides).
CASES = {
    Outcome.SUCCESS: (dict(extents=BOX), top_grasp(-0.025, 0.025, 0.05), {}),
    # pads reach 4 mm below the table (centre 5 mm up, pads 9 mm below the midpoint)
    Outcome.COLLIDED_GROUND: (dict(extents=BOX), top_grasp(-0.025, 0.025, 0.005), {}),
    # the palm would sit inside the box's top (grasp 20 mm above the table on an 80 mm box)
    Outcome.COLLIDED_OBJECT: (dict(extents=BOX), top_grasp(-0.025, 0.025, 0.02), {}),
    # the fingers close on the 50 mm box, the candidate claims 70 mm
    Outcome.CONTACT_MISMATCH: (dict(extents=BOX), top_grasp(-0.035, 0.035, 0.05), {}),
    # 300 mm away from the object: closes on nothing
    Outcome.UNTOUCHED: (dict(extents=BOX), top_grasp(0.275, 0.325, 0.05), {}),
    # held 80 mm from the mass centre with little friction: the bar pivots ~9 mm in the pads
    Outcome.SLIPPED: (dict(extents=BAR, density=600.0, friction=0.018), bar_end_grasp(), dict(slip_tolerance=0.004)),
    # friction 0.01 cannot carry the box's weight: it stays on the table as the gripper lifts
    Outcome.DROPPED: (dict(extents=BOX, density=1000.0, friction=0.01), top_grasp(-0.025, 0.025, 0.05), {}),
    # the lift moves at up to 0.31 m/s: a 0.05 m/s "explosion" limit declares it unstable
    Outcome.UNSTABLE: (dict(extents=BOX), top_grasp(-0.025, 0.025, 0.05), dict(max_linear_velocity=0.05)),
}


def run_case(tmp_path, outcome: Outcome, gripper=GPNET_BOX) -> TrialResults:
    box_kwargs, grasps, overrides = CASES[outcome]
    box = make_box_object(tmp_path, **box_kwargs)
    return simulate_seed(box, standing_pose(box), grasps, gripper, SeedTrialConfig(**overrides), seed=3)


def test_every_outcome_has_a_case():
    assert set(CASES) == set(Outcome)


@pytest.mark.parametrize("outcome", list(Outcome), ids=lambda o: o.label)
def test_each_case_produces_its_outcome(tmp_path, outcome):
    results = run_case(tmp_path, outcome)
    assert results.labels == [outcome.label]
    if outcome in (Outcome.COLLIDED_GROUND, Outcome.COLLIDED_OBJECT):
        assert results.steps[0] == 0  # kinematic pre-checks: no stepping at all
        assert np.isnan(results.opening[0])
    else:
        assert results.steps[0] > 0


def test_centred_top_grasp_measures_contacts_opening_and_slip(tmp_path):
    results = run_case(tmp_path, Outcome.SUCCESS)
    grasp = CASES[Outcome.SUCCESS][1]
    assert results.success.tolist() == [True]
    assert results.opening[0] == pytest.approx(0.05, abs=2e-3)
    assert results.slip[0] < 0.005
    # the fingers touch the box's side faces x = -/+0.025, within the pads' reach
    np.testing.assert_allclose(results.contacts[0, :, 0], [-0.025, 0.025], atol=2e-3)
    assert np.all(np.abs(results.contacts[0, :, 2] - grasp.centres[0, 2] - 0.015) <= 0.024 + 1e-3)


def test_slipped_case_is_held_but_moved_beyond_tolerance(tmp_path):
    results = run_case(tmp_path, Outcome.SLIPPED)
    assert results.slip[0] > 2 * CASES[Outcome.SLIPPED][2]["slip_tolerance"]
    assert results.opening[0] == pytest.approx(0.04, abs=3e-3)  # still closed on the bar


def test_untouched_fingers_close_fully(tmp_path):
    results = run_case(tmp_path, Outcome.UNTOUCHED)
    assert results.opening[0] < 1e-3
    assert np.all(np.isnan(results.contacts))


def test_a_new_gripper_is_a_file_not_code(tmp_path):
    """The Robotiq-2F-85-like jaw (another folder under grippers/) runs the same trial."""
    results = run_case(tmp_path, Outcome.SUCCESS, gripper=load_gripper("robotiq_2f85_box"))
    assert results.labels == ["success"]
    assert results.opening[0] == pytest.approx(0.05, abs=2e-3)


def test_replays_are_bit_identical_and_trials_do_not_leak(tmp_path):
    box = make_box_object(tmp_path)
    c1 = np.array([[-0.025, 0.004, 0.05], [-0.025, 0.0, 0.058], [-0.025, 0.004, 0.05]])
    grasps = Grasps.from_contacts(c1, c1 + [0.05, 0.0, 0.0], np.array([np.pi / 2, 1.2, np.pi / 2]))
    first = simulate_seed(box, standing_pose(box), grasps, GPNET_BOX, seed=5)
    second = simulate_seed(box, standing_pose(box), grasps, GPNET_BOX, seed=5)
    for name in TrialResults.field_names():
        np.testing.assert_array_equal(getattr(first, name), getattr(second, name))
        # trial 2 repeats trial 0 after a different trial 1: restore() leaves nothing behind
        np.testing.assert_array_equal(getattr(first, name)[0], getattr(first, name)[2])
    assert first.labels == ["success"] * 3


def test_runner_reuses_one_world_across_batches(tmp_path):
    box = make_box_object(tmp_path)
    grasps = Grasps.concatenate([CASES[o][1] for o in (Outcome.COLLIDED_GROUND, Outcome.UNTOUCHED)])
    runner = SeedTrialRunner(box, standing_pose(box), GPNET_BOX, seed=0)
    try:
        a, b = runner.run(grasps), runner.run(grasps[::-1])
    finally:
        runner.close()
    assert a.labels == ["collided_ground", "untouched"]
    assert b.labels == a.labels[::-1]
    np.testing.assert_array_equal(a.steps, b.steps[::-1])


def test_empty_grasps_give_empty_results(tmp_path):
    box = make_box_object(tmp_path)
    results = simulate_seed(box, standing_pose(box), Grasps.empty(), GPNET_BOX)
    assert len(results) == 0 and results.counts() == {o.label: 0 for o in Outcome}


def test_bad_input_is_a_clear_error(tmp_path):
    box = make_box_object(tmp_path)
    grasp = CASES[Outcome.SUCCESS][1]
    with pytest.raises(InputError, match="scene_pose"):
        simulate_seed(box, np.eye(3), grasp, GPNET_BOX)
    with pytest.raises(InputError, match="Grasps"):
        simulate_seed(box, standing_pose(box), grasp.centres, GPNET_BOX)
    with pytest.raises(ConfigError, match="slip_tolerance"):
        SeedTrialConfig(slip_tolerance=-1.0)
    with pytest.raises(ConfigError, match="erp"):
        SeedTrialConfig(erp=1.5)


# --------------------------------------------------------------------- pure helpers
def test_gripper_poses_put_the_frame_origin_above_the_midpoint():
    grasp = top_grasp(-0.025, 0.025, 0.05)
    pose = gripper_poses(grasp, 0.015)[0]
    np.testing.assert_allclose(pose[:3, 3], [0.0, 0.0, 0.065], atol=1e-15)
    np.testing.assert_allclose(pose[:3, :3], grasp.rotations[0])


def test_approach_offsets_cover_the_path_in_small_steps():
    config = SeedTrialConfig(approach_distance=0.05, approach_resolution=0.004)
    offsets = approach_offsets(config)
    assert offsets[0] == 0.0 and offsets[-1] == pytest.approx(0.05)
    assert np.diff(offsets).max() <= 0.004 + 1e-12
    assert approach_offsets(SeedTrialConfig(approach_distance=0.0)).tolist() == [0.0]


def test_shake_trajectory_lifts_shakes_and_returns():
    config = SeedTrialConfig()
    start = gripper_poses(top_grasp(-0.025, 0.025, 0.05), 0.015)[0]
    path = shake_trajectory(start, config, direction_angle=0.3)
    steps = lambda seconds: config.steps(seconds)  # noqa: E731
    assert len(path) == steps(config.lift_time) + 3 * steps(config.shake_period) + steps(config.hold_time)
    np.testing.assert_allclose(path[-1][:3, 3], start[:3, 3] + [0, 0, config.lift_height], atol=1e-12)
    np.testing.assert_allclose(path[-1][:3, :3], start[:3, :3], atol=1e-12)
    # rotations up to shake_angle, translation up to shake_amplitude along the drawn direction
    relative = np.einsum("ij,njk->nik", start[:3, :3].T, path[:, :3, :3])
    angles = np.arccos(np.clip((np.trace(relative, axis1=1, axis2=2) - 1) / 2, -1, 1))
    assert angles.max() == pytest.approx(config.shake_angle, abs=1e-3)
    horizontal = path[:, :2, 3] - start[:2, 3]
    assert np.linalg.norm(horizontal, axis=1).max() == pytest.approx(config.shake_amplitude, abs=1e-4)
    direction = horizontal[np.argmax(np.linalg.norm(horizontal, axis=1))]
    assert abs(direction[0] * np.sin(0.3) - direction[1] * np.cos(0.3)) < 1e-9  # parallel
    assert np.all(np.diff(path[: steps(config.lift_time), 2, 3]) >= 0)  # lift only goes up


def test_pad_distances_and_contact_mismatch():
    pad = (0.030, 0.022, 0.048)
    on_faces = np.array([[-0.02, 0.0, -0.015], [0.02, 0.0, -0.015]])
    np.testing.assert_allclose(pad_distances(on_faces, 0.04, pad), [[0.0, 0.04], [0.04, 0.0]], atol=1e-12)
    beside = np.array([[-0.02, 0.011 + 0.003, 0.0]])  # 3 mm past the pad's side edge
    assert pad_distances(beside, 0.04, pad)[0, 0] == pytest.approx(0.003)
    tol = dict(contact_tolerance=0.005, width_tolerance=0.005)
    assert not contact_mismatch(on_faces, 0.04, 0.04, pad, **tol)
    assert not contact_mismatch(on_faces[::-1], 0.04, 0.04, pad, **tol)  # either finger order
    assert contact_mismatch(on_faces + [0.0, 0.0, 0.045], 0.04, 0.04, pad, **tol)  # 6 mm above the pads
    assert contact_mismatch(on_faces, 0.04, 0.05, pad, **tol)  # width differs
    assert not contact_mismatch(np.full((2, 3), np.nan), 0.04, np.nan, pad, **tol)  # unknown: skipped


def test_the_slip_case_holds_with_enough_friction(tmp_path):
    """The SLIPPED and DROPPED scenarios fail because of their friction, not their geometry."""
    box_kwargs, grasps, _ = CASES[Outcome.SLIPPED]
    bar = make_box_object(tmp_path, **{**box_kwargs, "friction": 0.5})
    results = simulate_seed(bar, standing_pose(bar), grasps, GPNET_BOX, seed=3)
    assert results.labels == ["success"] and results.slip[0] < 0.005


def test_trial_results_container():
    n = 3
    results = TrialResults([0, 5, 6], np.zeros((n, 2, 3)), np.ones(n), np.full(n, np.nan), [10, 20, 30])
    assert results.outcome.dtype == np.int8 and results.steps.dtype == np.int64
    assert results.success.tolist() == [True, False, False]
    assert results.labels == ["success", "slipped", "dropped"]
    assert results.counts()["slipped"] == 1 and sum(results.counts().values()) == n
    both = TrialResults.concatenate([results, results[1:]])
    assert both.labels == results.labels + results.labels[1:]
    assert len(TrialResults.concatenate([])) == 0
    with pytest.raises(ValueError):
        results.outcome[0] = 1  # read-only
    with pytest.raises(InputError, match="contacts"):
        TrialResults([0], np.zeros((1, 3)), [0.0], [0.0], [0])
    with pytest.raises(InputError, match="codes"):
        TrialResults([9], np.zeros((1, 2, 3)), [0.0], [0.0], [0])


class NaiveSeedTrialRunner(SeedTrialRunner):
    """The trial written plainly on :class:`GripperBody`'s public, one-query-per-question
    API (a full teleport per approach pose, per-finger contact queries, joint states read
    back for every opening): the reference the fused per-step fast path must match."""

    def _trial_steps(self, pose, candidate, width, record):
        from gpnet.sim.gripper_body import mean_contact_points
        from gpnet.sim.seed_protocol import _Unstable
        from gpnet.grasp import invert_transform
        from gpnet.sim.world import pose_tuples

        cfg, world, gripper, obj = self.config, self.world, self.gripper, self.object

        def step():
            world.step()
            gripper.symmetrise()
            record["steps"] += 1
            for body in (obj, gripper.body):
                linear, angular = world.velocity(body)
                if not (linear @ linear <= cfg.max_linear_velocity ** 2
                        and angular @ angular <= cfg.max_angular_velocity ** 2):
                    raise _Unstable

        depths = []
        for offset in approach_offsets(cfg):
            target = pose.copy()
            target[:3, 3] += offset * pose[:3, 2]
            gripper.teleport(target)
            depths.append((world.penetration(gripper.body, world.plane), world.penetration(gripper.body, obj)))
        depths = np.array(depths)
        if depths[:, 0].max() > cfg.ground_tolerance:
            return Outcome.COLLIDED_GROUND
        if depths[:, 1].max() > cfg.object_tolerance:
            return Outcome.COLLIDED_OBJECT
        gripper.teleport(pose)
        gripper.close()
        settle = cfg.steps(cfg.settle_time) if cfg.settle_time else 0
        touched, openings, found = False, [], None
        for _ in range(cfg.steps(cfg.close_time)):
            step()
            found = gripper.contacts(obj)
            if not (len(found[0][0]) and len(found[1][0])):
                touched, openings = False, []
                if gripper.fully_closed():
                    record["opening"] = gripper.opening()
                    return Outcome.UNTOUCHED
                continue
            touched = True
            openings.append(gripper.opening())
            if len(openings) > settle and abs(openings[-1] - openings[-1 - settle]) <= \
                    cfg.settle_speed * max(cfg.settle_time, cfg.time_step):
                break
        record["opening"] = gripper.opening()
        if not touched:
            return Outcome.UNTOUCHED
        record["contacts"][...] = mean_contact_points(found)
        to_gripper = invert_transform(gripper.pose()) @ world.pose(obj) @ self.object_start_inverse
        if contact_mismatch(candidate @ to_gripper[:3, :3].T + to_gripper[:3, 3], record["opening"], width,
                            self.spec.pad_size, cfg.contact_tolerance, cfg.width_tolerance):
            return Outcome.CONTACT_MISMATCH
        held_at = self._object_in_gripper()
        untouched = 0
        positions, orientations = pose_tuples(shake_trajectory(pose, cfg, self.shake_direction))
        for position, orientation in zip(positions, orientations):
            gripper.move_to_raw(position.tolist(), orientation.tolist())
            step()
            untouched = 0 if gripper.touching(obj).any() else untouched + 1
            if untouched >= cfg.steps(cfg.drop_time):
                record["opening"] = gripper.opening()
                return Outcome.DROPPED
        record["opening"] = gripper.opening()
        record["slip"] = float(np.linalg.norm(self._object_in_gripper() - held_at))
        if not gripper.touching(obj).all():
            return Outcome.DROPPED
        return Outcome.SUCCESS if record["slip"] <= cfg.slip_tolerance else Outcome.SLIPPED


@pytest.mark.parametrize("outcome", [Outcome.SUCCESS, Outcome.COLLIDED_OBJECT, Outcome.CONTACT_MISMATCH,
                                     Outcome.UNTOUCHED, Outcome.SLIPPED, Outcome.DROPPED, Outcome.UNSTABLE])
def test_fast_trial_matches_the_plain_one_bit_for_bit(tmp_path, outcome):
    box_kwargs, grasps, overrides = CASES[outcome]
    box = make_box_object(tmp_path, **box_kwargs)
    # the case's grasp plus a tilted, off-centre one, so that more than the axis-aligned path runs
    tilted = Grasps.from_contacts(grasps.contacts[:, 0] + [0.0, 0.004, 0.0], grasps.contacts[:, 1] + [0.0, 0.004, 0.0],
                                  np.array([1.25]))
    grasps = Grasps.concatenate([grasps, tilted])
    results = []
    for runner_type in (SeedTrialRunner, NaiveSeedTrialRunner):
        runner = runner_type(box, standing_pose(box), GPNET_BOX, SeedTrialConfig(**overrides), seed=3)
        try:
            results.append(runner.run(grasps))
        finally:
            runner.close()
    fast, naive = results
    assert fast.labels[0] == outcome.label
    for name in TrialResults.field_names():
        np.testing.assert_array_equal(getattr(fast, name), getattr(naive, name), err_msg=name)
