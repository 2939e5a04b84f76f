"""The seed protocol: annotate grasp candidates by physics (seed, appendix B).

One trial per candidate, all in one reused :class:`~gpnet.sim.world.World` (plane + the
object at its scene pose + the gripper), restored to the same start state before each
trial, so every trial sees exactly the same world and a batch replays bit-identically
(:class:`SeedTrialRunner` keeps that world for several batches; :func:`simulate_seed`
builds one per call).
Times in seconds, lengths in metres, everything in the world (scene) frame.  Physics:
``time_step``, ``solver_iterations`` and ``erp`` (joint/contact/friction error reduction,
0.8 so that squeezed pads do not creep into the object) configure the world.

Steps of one trial (the first that fails decides the :class:`~gpnet.sim.outcomes.Outcome`):

1. **Place.**  The grasp (MIDPOINT centre ``m``, rotation ``R``) becomes the gripper pose
   ``[R | m + centre_offset · Z]`` (the gripper's frame origin sits ``centre_offset`` along
   +Z from the contact midpoint).  The pre-grasp is ``approach_distance`` further along +Z.
2. **Approach check (kinematic, no stepping).**  The fully open gripper is swept from the
   pre-grasp to the grasp along −Z in steps of at most ``approach_resolution``.  If it
   penetrates the plane by more than ``ground_tolerance`` at any of these poses →
   ``COLLIDED_GROUND``; else if it penetrates the object by more than
   ``object_tolerance`` at any of them → ``COLLIDED_OBJECT``.  (The swept approach is
   collision-free, so the gripper is then put straight at the grasp pose: no dynamic
   approach that could nudge the object.)
3. **Close.**  Both fingers are driven closed with the gripper's ``closing_speed`` and
   ``closing_force`` (identical commands, and the joints are projected onto
   ``q_left = q_right`` after every step: the fingers stay symmetric and centre the object;
   see :mod:`gpnet.sim.gripper_body`; ``gear_force > 0`` adds a gear constraint).
   Stepping stops once both fingers have touched the object for ``settle_time`` and the
   opening changed by at most ``settle_speed · settle_time`` over that time, or when
   ``close_time`` runs out.  If by then both fingers do not touch the object, or a finger reached its
   closed limit without both touching → ``UNTOUCHED``.
4. **Compare.**  The candidate's contacts ``(c1, c2)`` are carried along with the object's
   motion since the spawn (it may have been pushed while closing) into the gripper frame;
   each must lie on a closed pad's inner face (``x = ±opening/2``, inside the pad's Y–Z
   rectangle of the gripper's ``pad_size``) within ``contact_tolerance`` (best of the two
   finger assignments, :func:`pad_distances`) — i.e. the fingers touch the object where
   the candidate says.  A larger distance, or an opening farther than ``width_tolerance``
   from the candidate's width → ``CONTACT_MISMATCH`` (NaN contacts or width skip their
   test).  (pybullet's own contact points are reported, not compared: a flat pad touching
   a face gives at most 4 manifold points anywhere on the overlap.)
5. **Lift and shake** (the gripper keeps squeezing; its carrying constraint follows a
   precomputed trajectory, see :func:`shake_trajectory`):
   lift by ``lift_height`` over ``lift_time`` (smooth ``(1 − cos)/2`` profile, peak speed
   ``π · lift_height / (2 · lift_time)``, 0.31 m/s by default); one sine period
   (``shake_period``, amplitude ``shake_angle``) of rotation about the world X axis through
   the gripper origin, then one about the world Y axis; one sine period of horizontal
   translation of amplitude ``shake_amplitude`` along a direction drawn once per call from
   ``seed`` (peak acceleration ``shake_amplitude · (2π / shake_period)²``, 3.2 m/s² by
   default, with ±20° turns); then hold still for ``hold_time``.  If neither finger touches the object for ``drop_time`` in a row →
   ``DROPPED`` at once.
6. **Judge.**  At the end: both fingers touch the object and its centre of mass moved by
   at most ``slip_tolerance`` in the gripper frame since step 4 → ``SUCCESS``; both touch
   but it moved more → ``SLIPPED``; otherwise → ``DROPPED``.

At every step, a non-finite or exploding velocity (above ``max_linear_velocity`` /
``max_angular_velocity``) of the object or the gripper ends the trial as ``UNSTABLE``.

Cost: pybullet's ``stepSimulation`` takes most of a trial (``benchmarks/sim.py --protocol
seed`` measures it), almost all of it in the 50 solver iterations; the per-step Python work
is kept small without changing a single number (queries bound to the client once, one
contact query for both fingers, the opening taken from the symmetrised joint position, the
approach sweep moving only the gripper's base).  Fewer iterations or no SAT contact
features would be faster but change some outcomes, so they are not used.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from gpnet.config import StageConfig, require, require_non_negative, require_positive
from gpnet.errors import InputError
from gpnet.grasp import Grasps, invert_transform
from gpnet.gripper import GripperSpec
from gpnet.sim.gripper_body import GripperBody, contact_arrays, mean_contact_points
from gpnet.sim.outcomes import Outcome, TrialResults
from gpnet.sim.world import World, pose_tuples, raw_call


@dataclasses.dataclass(frozen=True)
class SeedTrialConfig(StageConfig):
    """Parameters of the seed protocol (see the module docstring for each step)."""

    time_step: float = 1.0 / 240.0
    solver_iterations: int = 50
    erp: float = 0.8
    approach_distance: float = 0.05
    approach_resolution: float = 0.005
    ground_tolerance: float = 0.0005
    object_tolerance: float = 0.002
    close_time: float = 1.0
    settle_time: float = 0.1
    settle_speed: float = 0.002
    contact_tolerance: float = 0.01
    width_tolerance: float = 0.01
    lift_height: float = 0.10
    lift_time: float = 0.5
    shake_angle: float = 0.35
    shake_period: float = 0.5
    shake_amplitude: float = 0.02
    hold_time: float = 0.25
    drop_time: float = 0.05
    slip_tolerance: float = 0.01
    max_linear_velocity: float = 10.0
    max_angular_velocity: float = 200.0
    hold_force: float = 2000.0
    gear_force: float = 0.0

    def validate(self) -> None:
        owner = "SeedTrialConfig"
        require_positive(owner, time_step=self.time_step, approach_resolution=self.approach_resolution,
                         close_time=self.close_time, settle_speed=self.settle_speed,
                         contact_tolerance=self.contact_tolerance, width_tolerance=self.width_tolerance,
                         lift_time=self.lift_time, shake_period=self.shake_period,
                         drop_time=self.drop_time, slip_tolerance=self.slip_tolerance,
                         max_linear_velocity=self.max_linear_velocity,
                         max_angular_velocity=self.max_angular_velocity,
                         hold_force=self.hold_force)
        require_non_negative(owner, approach_distance=self.approach_distance,
                             ground_tolerance=self.ground_tolerance, object_tolerance=self.object_tolerance,
                             settle_time=self.settle_time, lift_height=self.lift_height,
                             shake_angle=self.shake_angle, shake_amplitude=self.shake_amplitude,
                             hold_time=self.hold_time, gear_force=self.gear_force)
        require(isinstance(self.solver_iterations, int) and self.solver_iterations > 0, owner,
                f"solver_iterations must be a positive integer, got {self.solver_iterations!r}")
        require(0 < self.erp <= 1, owner, f"erp must be in (0, 1], got {self.erp!r}")
        require(self.time_step <= 0.02, owner, f"time_step must be <= 0.02 s, got {self.time_step!r}")

    def steps(self, seconds: float) -> int:
        """Number of physics steps covering ``seconds`` (at least 1)."""
        return max(1, int(round(seconds / self.time_step)))


# --------------------------------------------------------------------- pure geometry
def gripper_poses(grasps: Grasps, centre_offset: float) -> np.ndarray:
    """``(N, 4, 4)`` world ← gripper-frame poses of MIDPOINT grasps for a gripper whose frame
    origin is ``centre_offset`` (m) along +Z from the contact midpoint."""
    poses = np.tile(np.eye(4), (len(grasps), 1, 1))
    poses[:, :3, :3] = grasps.rotations
    poses[:, :3, 3] = grasps.centres + centre_offset * grasps.rotations[:, :, 2]
    return poses


def approach_offsets(config: SeedTrialConfig) -> np.ndarray:
    """``(K,)`` distances (m) along +Z from the grasp pose swept by the approach check,
    the grasp pose (0) first, the pre-grasp last."""
    count = int(math.ceil(config.approach_distance / config.approach_resolution)) if config.approach_distance else 0
    return np.linspace(0.0, config.approach_distance, count + 1)


def _axis_rotation(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """``(S, 3, 3)`` rotations by ``angles`` (S,) about a unit ``axis`` (Rodrigues)."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    s, c = np.sin(angles)[:, None, None], np.cos(angles)[:, None, None]
    return np.eye(3) + s * k + (1 - c) * (k @ k)


def shake_trajectory(grasp_pose, config: SeedTrialConfig, direction_angle: float) -> np.ndarray:
    """``(S, 4, 4)`` gripper targets, one per physics step, for lift, shake and hold.

    Args:
        grasp_pose: ``(4, 4)`` world ← gripper pose at the end of closing.
        config: lift/shake parameters.
        direction_angle: azimuth (rad) of the horizontal shake direction.
    """
    start = np.asarray(grasp_pose, dtype=np.float64)
    dt = config.time_step
    n_lift = config.steps(config.lift_time)
    t = np.arange(1, n_lift + 1) * dt / config.lift_time
    lift = np.tile(start, (n_lift, 1, 1))
    lift[:, 2, 3] += config.lift_height * 0.5 * (1 - np.cos(np.pi * t))
    top = lift[-1]
    n_shake = config.steps(config.shake_period)
    phase = np.sin(2 * np.pi * np.arange(1, n_shake + 1) / n_shake)
    pieces = [lift]
    for axis in (np.array([1.0, 0, 0]), np.array([0, 1.0, 0])):
        rot = _axis_rotation(axis, config.shake_angle * phase)
        turned = np.tile(top, (n_shake, 1, 1))
        turned[:, :3, :3] = rot @ top[:3, :3]  # rotation about the gripper origin: position unchanged
        pieces.append(turned)
    direction = np.array([math.cos(direction_angle), math.sin(direction_angle), 0.0])
    moved = np.tile(top, (n_shake, 1, 1))
    moved[:, :3, 3] += config.shake_amplitude * phase[:, None] * direction
    pieces.append(moved)
    pieces.append(np.tile(top, (config.steps(config.hold_time) if config.hold_time else 0, 1, 1)))
    return np.concatenate(pieces)


def pad_distances(points, opening: float, pad_size) -> np.ndarray:
    """Distance (m) of points to each closed pad's inner face, ``(2, P)`` for points ``(P, 3)``.

    Points are in the gripper frame; finger 0's inner face is the rectangle
    ``x = −opening/2, |y| <= pad_y/2, |z| <= pad_z/2``, finger 1's is at ``x = +opening/2``
    (the gripper contract of :mod:`gpnet.sim.gripper_body`).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    half = 0.5 * np.asarray(pad_size, dtype=np.float64)[1:]
    in_plane = np.linalg.norm(np.maximum(np.abs(points[:, 1:]) - half, 0.0), axis=1)
    faces = np.array([-0.5 * opening, 0.5 * opening])
    depth = np.abs(points[None, :, 0] - faces[:, None])
    return np.hypot(depth, in_plane[None, :])


def contact_mismatch(candidate_local, opening: float, width: float, pad_size,
                     contact_tolerance: float, width_tolerance: float) -> bool:
    """True when the candidate's contacts (``(2, 3)``, gripper frame, carried along with the
    object) do not lie on the two closed pads' inner faces within ``contact_tolerance`` (best
    of the two finger assignments, :func:`pad_distances`), or ``opening`` is farther than
    ``width_tolerance`` from ``width``; NaN candidate values skip their test."""
    candidate_local = np.asarray(candidate_local, dtype=np.float64)
    if np.all(np.isfinite(candidate_local)):
        d = pad_distances(candidate_local, opening, pad_size)
        if not min(max(d[0, 0], d[1, 1]), max(d[0, 1], d[1, 0])) <= contact_tolerance:
            return True
    if np.isfinite(width) and not abs(opening - width) <= width_tolerance:
        return True
    return False


# --------------------------------------------------------------------- the runner
class _Unstable(Exception):
    """Raised inside a trial when the physics blew up (caught: outcome UNSTABLE)."""


class SeedTrialRunner:
    """A world holding one object scene and one gripper, reused for any number of trials.

    Args:
        prepared: a prepared object (``urdf_path``, frictions; see :mod:`gpnet.objects`).
        scene_pose: ``(4, 4)`` world ← object pose (a stable pose on ``z = 0``).
        gripper: the gripper description.
        config: protocol parameters.
        seed: draws the horizontal shake direction (once per runner).
    """

    def __init__(self, prepared: Any, scene_pose, gripper: GripperSpec, config: SeedTrialConfig | None = None,
                 seed: int | np.random.Generator = 0) -> None:
        self.config = config or SeedTrialConfig()
        scene_pose = np.asarray(scene_pose, dtype=np.float64)
        if scene_pose.shape != (4, 4) or not np.all(np.isfinite(scene_pose)):
            raise InputError(f"simulate_seed: scene_pose must be a finite (4, 4) matrix, got shape {scene_pose.shape}")
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self.shake_direction = float(rng.uniform(0.0, 2.0 * np.pi))
        self.spec = gripper
        self.world = World(seed=int(rng.integers(2**31)), time_step=self.config.time_step,
                           solver_iterations=self.config.solver_iterations, erp=self.config.erp)
        self.object = self.world.add_object(prepared, scene_pose)
        self.object_start_inverse = invert_transform(self.world.pose(self.object))
        self.gripper = GripperBody(self.world, gripper, hold_force=self.config.hold_force,
                                   gear_force=self.config.gear_force)
        self.start = self.world.save()
        self.offsets = approach_offsets(self.config)
        self._max_linear_sq = self.config.max_linear_velocity ** 2
        self._max_angular_sq = self.config.max_angular_velocity ** 2
        # per-step queries bound once (BulletClient looks every call up and wraps it anew)
        self._base_velocity = raw_call(self.world.client, "getBaseVelocity")
        self._reset_base_pose = raw_call(self.world.client, "resetBasePositionAndOrientation")
        self._settle_steps = self.config.steps(self.config.settle_time) if self.config.settle_time else 0
        self._close_steps = self.config.steps(self.config.close_time)
        self._drop_steps = self.config.steps(self.config.drop_time)
        travel = np.asarray(self.gripper.finger_travel, dtype=np.float64)
        self._closed_at = float(np.min(travel - 1e-4))  # GripperBody.fully_closed's margin

    def close(self) -> None:
        self.world.close()

    def run(self, grasps: Grasps) -> TrialResults:
        """Run one trial per grasp (world frame, MIDPOINT centres); see the module docstring."""
        if not isinstance(grasps, Grasps):
            raise InputError(f"simulate_seed: grasps must be a gpnet.grasp.Grasps, got {type(grasps).__name__}")
        n = len(grasps)
        poses = gripper_poses(grasps, self.spec.centre_offset)
        outcome = np.zeros(n, np.int8)
        contacts = np.full((n, 2, 3), np.nan)
        opening = np.full(n, np.nan)
        slip = np.full(n, np.nan)
        steps = np.zeros(n, np.int64)
        for i in range(n):
            record = {"contacts": contacts[i], "opening": np.nan, "slip": np.nan, "steps": 0}
            outcome[i] = self._trial(poses[i], grasps.contacts[i], float(grasps.widths[i]), record)
            opening[i], slip[i], steps[i] = record["opening"], record["slip"], record["steps"]
        return TrialResults(outcome, contacts, opening, slip, steps, protocol="seed")

    # ----------------------------------------------------------------- one trial
    def _trial(self, pose: np.ndarray, candidate: np.ndarray, width: float, record: dict) -> Outcome:
        self.world.restore(self.start)
        self.gripper.release()
        try:
            return self._trial_steps(pose, candidate, width, record)
        except _Unstable:
            return Outcome.UNSTABLE

    def _trial_steps(self, pose, candidate, width, record) -> Outcome:
        cfg, world, gripper, obj = self.config, self.world, self.gripper, self.object
        # 2. kinematic approach check, gripper fully open: only the base moves along the path
        # (fingers open, velocities and constraint target do not matter to closest points;
        # the teleport to the grasp pose below resets all of them)
        path = np.tile(pose, (len(self.offsets), 1, 1))
        path[:, :3, 3] += self.offsets[:, None] * pose[:3, 2]
        positions, orientations = pose_tuples(path @ world.inertial_offset(gripper.body))
        gripper.teleport(path[0])
        depth_ground = depth_object = 0.0
        for position, orientation in zip(positions.tolist(), orientations.tolist()):
            self._reset_base_pose(gripper.body, position, orientation)
            depth_ground = max(depth_ground, world.penetration(gripper.body, world.plane))
            depth_object = max(depth_object, world.penetration(gripper.body, obj))
        if depth_ground > cfg.ground_tolerance:
            return Outcome.COLLIDED_GROUND
        if depth_object > cfg.object_tolerance:
            return Outcome.COLLIDED_OBJECT
        # 3. close
        gripper.teleport(pose)
        gripper.close()
        settle_steps, closed_at, max_opening = self._settle_steps, self._closed_at, self.spec.max_opening
        settle_change = cfg.settle_speed * max(cfg.settle_time, cfg.time_step)
        touched_since = None
        found: tuple[list, list] = ([], [])
        openings: list[float] = []  # since both fingers touch
        q = 0.0
        for step in range(self._close_steps):
            q = self._step(record)  # both fingers at joint position q after the step
            found = gripper.finger_contact_points(obj)
            if not (found[0] and found[1]):
                touched_since = None
                openings.clear()
                if q >= closed_at:
                    record["opening"] = max_opening - (q + q)
                    return Outcome.UNTOUCHED
                continue
            if touched_since is None:
                touched_since = step
            openings.append(max_opening - (q + q))
            # settled: the opening's mean speed over the settle window (not the joints'
            # reported velocities, which carry the solver's penetration correction)
            if len(openings) > settle_steps and abs(openings[-1] - openings[-1 - settle_steps]) <= settle_change:
                break
        record["opening"] = max_opening - (q + q)
        if touched_since is None:
            return Outcome.UNTOUCHED
        # 4. compare with the candidate, carried along with the object since the spawn
        record["contacts"][...] = mean_contact_points(contact_arrays(found))
        moved = world.pose(obj) @ self.object_start_inverse
        to_gripper = invert_transform(gripper.pose()) @ moved
        candidate_local = candidate @ to_gripper[:3, :3].T + to_gripper[:3, 3]
        if contact_mismatch(candidate_local, record["opening"], width, self.spec.pad_size,
                            cfg.contact_tolerance, cfg.width_tolerance):
            return Outcome.CONTACT_MISMATCH
        held_at = self._object_in_gripper()
        # 5. lift and shake
        drop_steps = self._drop_steps
        untouched = 0
        touches, move = gripper.any_finger_touches, gripper.move_to_raw
        positions, orientations = pose_tuples(shake_trajectory(pose, cfg, self.shake_direction))
        for position, orientation in zip(positions.tolist(), orientations.tolist()):
            move(position, orientation)
            q = self._step(record)
            untouched = 0 if touches(obj) else untouched + 1
            if untouched >= drop_steps:
                record["opening"] = max_opening - (q + q)
                return Outcome.DROPPED
        # 6. judge
        record["opening"] = max_opening - (q + q)
        record["slip"] = float(np.linalg.norm(self._object_in_gripper() - held_at))
        if not all(gripper.finger_contact_points(obj)):
            return Outcome.DROPPED
        return Outcome.SUCCESS if record["slip"] <= cfg.slip_tolerance else Outcome.SLIPPED

    def _step(self, record: dict) -> float:
        """One physics step, the finger projection, then the blow-up check (plain floats:
        this runs every step); returns both fingers' joint position after the projection."""
        self.world.step()
        q = self.gripper.symmetrise()
        record["steps"] += 1
        velocity = self._base_velocity
        for body in (self.object, self.gripper.body):
            (vx, vy, vz), (wx, wy, wz) = velocity(body)
            # written as "not <=" so that NaN fails too
            if not (vx * vx + vy * vy + vz * vz <= self._max_linear_sq
                    and wx * wx + wy * wy + wz * wz <= self._max_angular_sq):
                raise _Unstable
        return q

    def _object_in_gripper(self) -> np.ndarray:
        """``(3,)`` the object's centre of mass in the gripper frame (m)."""
        com, _ = self.world.client.getBasePositionAndOrientation(self.object)
        return (invert_transform(self.gripper.pose()) @ np.append(com, 1.0))[:3]


def simulate_seed(prepared: Any, scene_pose, grasps: Grasps, gripper: GripperSpec,
                  config: SeedTrialConfig | None = None, seed: int | np.random.Generator = 0) -> TrialResults:
    """Annotate ``grasps`` by the seed protocol (module docstring) in one reused world.

    Args:
        prepared: a prepared object (``urdf_path``, frictions).
        scene_pose: ``(4, 4)`` world ← object pose on the plane ``z = 0``.
        grasps: ``N`` candidates in the world frame (MIDPOINT centres); their ``contacts``
            and ``widths`` (NaN where unknown) are what the measured grasp is compared to.
        gripper: the gripper description.
        config: protocol parameters (defaults: :class:`SeedTrialConfig`).
        seed: seeds the (once per call) horizontal shake direction.
    Returns:
        :class:`~gpnet.sim.outcomes.TrialResults` with ``N`` rows in grasp order.
    """
    runner = SeedTrialRunner(prepared, scene_pose, gripper, config, seed)
    try:
        return runner.run(grasps)
    finally:
        runner.close()
