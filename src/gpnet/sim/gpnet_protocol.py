"""The GPNet-compatible grasp test: a faithful replica of GPNet's public simulator.

What a trial does (method §4, ``shared/reference/README.md``), in a pybullet DIRECT world
with gravity −9.8 m/s², a 1/240 s step and 50 solver iterations:

1. **World**: pybullet_data's ``plane.urdf`` (lateral friction 1), the object as GPNet
   loads it (:mod:`gpnet.sim.gpnet_object`: mesh as is, mass 2 × volume, centre of mass
   at the surface centroid), friction 0.5 / spinning 0.1 / rolling 0.1 on the object.
2. **Gripper**: the original's floating box gripper (``grippers/gpnet_original``) is
   spawned with its base at the grasp pose (SIMULATOR centre, world ← gripper quaternion).
   Its base is static; six virtual joints (x, y, z, yaw, pitch, roll) carry the grasp
   frame, and the two finger pads slide on prismatic joints.  The pads get the object's
   friction coefficients.
3. **Collision test**: one physics step; if any gripper–plane contact penetrates deeper
   than 2 mm the status is ``COLLIDE_GROUND``, else if any gripper–object contact does,
   ``COLLIDE_OBJECT``.
4. **Closing**: for each opening 84, 83, … 1 mm (the original's ``0.085 − k · 0.001``),
   drive both finger joints to ``0.0415 − opening / 2`` and the virtual joints to the
   inverse-kinematics solution that keeps the grasp frame at the pose (position control
   with the URDF's effort and velocity limits, re-issued before every step); step until
   both pads' link poses (position and quaternion) change by less than 1e-4 between two
   steps.  Stop closing as soon as both pads touch the object and one of their contacts
   penetrates deeper than 3 mm; if that never happens the status is ``UNTOUCHED``.
5. **Lift**: keep the opening, drive the grasp frame to the pose raised by 0.05 m along
   world +Z (again through inverse kinematics, every step) until its height is within
   1e-4 of the target.
6. **Result**: ``SUCCESS`` if both pads still touch the object, else ``FALLEN``.  A
   closing sub-phase or the lift running past 15,000 steps gives ``TIMEOUT``.
   (``INCORRECT_CONTACT`` exists in the original's list but it never returns it.)

These mechanics follow the public GPNet simulator's code (re-implemented here) and were
checked on
``shared/reference/gpnet-sim-outcomes.csv`` (2,400 grasps, its statuses): the replica
reproduces them on 99.9 % of the grasps with fresh worlds, 99.8 % with reused worlds
(see ``tests/test_sim_gpnet_protocol.py`` and ``benchmarks/sim.py``).

World reuse and determinism
---------------------------
The original opens a new world and loads the plane, object and gripper for every grasp
(``reuse_world=False`` does exactly that).  By default a :class:`GpnetWorld` loads the
plane and object once for a run of ``trials_per_world`` (32) consecutive grasps and keeps
a saved state; each later trial of the run removes the previous
gripper, restores the state, re-registers the object's broad-phase proxy
(``restoreState`` keeps the last trial's contact manifolds, whose cached impulses would
change the next step; re-registering drops them) and loads a fresh gripper.  Motor
commands go out in one ``setJointMotorControlArray`` call per step.

pybullet is deterministic for identical call sequences, but its sequential-impulse solver
depends on the order of contact pairs, and that order depends on the broad phase's
history:

* ``deterministic_pairs=False`` (default, like the original): a fresh world per grasp
  reproduces the original's statuses on 2398 of the 2400 reference grasps; a reused world
  is not bit-identical to a fresh one (the broad phase keeps some history), and its
  statuses agree with the original's on 2396 of 2400 (99.83 %; every collision,
  untouched and timeout matches; 3 successes become fallen, 1 fallen becomes a success).
  Results stay deterministic, and independent of ``gpnet simulate --jobs``: worlds serve
  fixed runs of ``trials_per_world`` grasps, and the process pool splits at run boundaries.
* ``deterministic_pairs=True`` (pybullet's ``deterministicOverlappingPairs``, sorted
  pairs): reused and fresh worlds agree bit for bit, but the sorted order is not the
  original's: 3 % of the reference statuses change (97.4 % same success/failure).

Where the time goes (and why ≥ 100 trials/s per core is out of reach)
-------------------------------------------------------------------
On the 2-core CPU box a trial on the reference mix costs ~30 ms of CPU, 86 % of it inside
``stepSimulation``.  A trial that closes takes ~165 steps (49 closing in free space, 52
closing in contact, 64 lifting), a count the protocol fixes: 1/240 s steps, 1 mm closing
sub-phases that run until the pads settle, a lift at the z joint's velocity limit.
``perf`` puts 53 % of all CPU samples in Bullet's multibody constraint solver at the
original's 50 iterations and 12 % in collision detection.  The per-step loop calls
pybullet through bound functions and compares the pads' poses in plain floats (statuses,
steps and openings stay bit-identical on the 2,400 reference grasps; 32.0 → 33.2 trials/s
per core).  Even with a constraint solver that took no time at all a trial would cost
more than 14 ms (≤ ~72 trials/s per core), so the target needs fewer or cheaper steps, and
each way to get them changes statuses: 30 solver iterations give 1.25x at 95 %
agreement; a solver residual threshold saves < 10 % and flips 1–2 %.  World reuse gains
~1.14x over the original's fresh-world procedure on the reference mix (a collision trial
costs ~1.3 ms instead of ~6 ms); several trials side by side in one world would only
share the step call's own overhead (1.5 µs in an empty world, < 1 % of a loaded step),
because each trial keeps its own contacts and solver rows.  See ``benchmarks/sim.py``.

Units: metres, seconds, kilograms; poses in the object/world frame (plane ``z = 0``).
"""

from __future__ import annotations

import dataclasses
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Callable

import numpy as np

from gpnet.config import StageConfig, require, require_positive
from gpnet.errors import InputError
from gpnet.grasp import CentreConvention, Grasps
from gpnet.sim.gpnet_object import GPNET_MASS_PER_VOLUME, GpnetObject, load_gpnet_object, write_gpnet_object_urdf
from gpnet.sim.outcomes import OutcomeCodes, TrialResults
from gpnet.sim.world import direct_client, import_pybullet, raw_call

#: The original simulator's gripper body (URDF), shipped as package data.
GPNET_GRIPPER_URDF = Path(__file__).resolve().parents[1] / "grippers" / "gpnet_original" / "gripper.urdf"

# Joint (= link) indices of GPNET_GRIPPER_URDF.
_VIRTUAL_JOINTS = (0, 1, 2, 3, 4, 5)  # x, y, z, yaw, pitch, roll
_GRASP_FRAME_LINK = 5                   # the link the inverse kinematics places at the pose
_FINGER_LINKS = (7, 8)                  # pad on +X, pad on −X
_DRIVEN_JOINTS = _VIRTUAL_JOINTS + _FINGER_LINKS
#: Finger joint position for an opening ``w`` is ``_FINGER_JOINT_OFFSET − w / 2`` (the original's).
_FINGER_JOINT_OFFSET = 0.0415


def _open_width(urdf: Path) -> float:
    """The distance (m) between the pads' inner faces with the finger joints at 0, read from
    the gripper's URDF (the +X finger joint's origin less half its pad's box), rounded to the
    micrometre the URDF's lengths are written in."""
    import xml.etree.ElementTree as ElementTree

    robot = ElementTree.parse(urdf).getroot()
    joint = robot.find("joint[@name='finger_pos_x_joint']")
    pad = robot.find(f"link[@name='{joint.find('child').get('link')}']/collision/geometry/box")
    return round(2.0 * (float(joint.find("origin").get("xyz").split()[0]) - float(pad.get("size").split()[0]) / 2.0), 6)


#: The original gripper's full opening (m), from ``grippers/gpnet_original/gripper.urdf``.
GPNET_GRIPPER_OPENING = _open_width(GPNET_GRIPPER_URDF)


class GpnetStatus(OutcomeCodes):
    """GPNet's simulator status codes (its own numbering)."""

    SUCCESS = 0
    COLLIDE_GROUND = 1
    COLLIDE_OBJECT = 2
    UNTOUCHED = 3
    INCORRECT_CONTACT = 4  # defined by the original, never returned by it (nor here)
    FALLEN = 5
    TIMEOUT = 6


@dataclasses.dataclass(frozen=True)
class GpnetProtocolConfig(StageConfig):
    """Settings of the GPNet-compatible test; the defaults are the original's.

    Attributes:
        gravity: m/s², along −Z.
        time_step: s per physics step.
        solver_iterations: pybullet constraint-solver iterations.
        lateral_friction, spinning_friction, rolling_friction: object and finger pads.
        mass_per_volume: kg per m³ of mesh volume (the object's mass).
        collision_depth: m; a contact deeper than this after one step is a collision.
        reach_depth: m; closing stops once a pad contact is deeper than this.
        max_opening: m; openings tried are ``max_opening − k · opening_step`` in (0, max_opening)
            (default: the gripper's full opening, :data:`GPNET_GRIPPER_OPENING`).
        opening_step: m.
        settle_tolerance: pad pose change (m and quaternion units) below which a closing
            sub-phase has settled.
        lift_height: m, along world +Z.
        lift_tolerance: m; the lift ends when the grasp frame is this close to its target height.
        max_phase_steps: steps a closing sub-phase or the lift may take before TIMEOUT.
        deterministic_pairs: pybullet's ``deterministicOverlappingPairs`` (sorted contact
            pairs; makes reused worlds bit-identical to fresh ones, but departs from the
            original's pair order: see the module docstring).
        reuse_world: load plane and object once per run of ``trials_per_world`` grasps
            (True) or build a fresh world per grasp exactly as the original does (False).
        trials_per_world: with ``reuse_world``, a world serves this many consecutive grasps
            of an object, then a new one is built.  A reused world's broad phase keeps some
            history, so fixing the runs keeps every result independent of how grasps are
            split over calls or worker processes (``gpnet simulate --jobs``).
    """

    gravity: float = 9.8
    time_step: float = 1.0 / 240.0
    solver_iterations: int = 50
    lateral_friction: float = 0.5
    spinning_friction: float = 0.1
    rolling_friction: float = 0.1
    mass_per_volume: float = GPNET_MASS_PER_VOLUME
    collision_depth: float = 0.002
    reach_depth: float = 0.003
    max_opening: float = GPNET_GRIPPER_OPENING
    opening_step: float = 0.001
    settle_tolerance: float = 1e-4
    lift_height: float = 0.05
    lift_tolerance: float = 1e-4
    max_phase_steps: int = 15000
    deterministic_pairs: bool = False
    reuse_world: bool = True
    trials_per_world: int = 32

    def validate(self) -> None:
        owner = "GpnetProtocolConfig"
        require_positive(owner, gravity=self.gravity, time_step=self.time_step, mass_per_volume=self.mass_per_volume,
                         collision_depth=self.collision_depth, reach_depth=self.reach_depth,
                         max_opening=self.max_opening, opening_step=self.opening_step,
                         settle_tolerance=self.settle_tolerance, lift_height=self.lift_height,
                         lift_tolerance=self.lift_tolerance)
        for name in ("lateral_friction", "spinning_friction", "rolling_friction"):
            value = getattr(self, name)
            require(isinstance(value, (int, float)) and math.isfinite(value) and value >= 0, owner,
                    f"{name} must be >= 0, got {value!r}")
        for name in ("solver_iterations", "max_phase_steps", "trials_per_world"):
            value = getattr(self, name)
            require(isinstance(value, int) and not isinstance(value, bool) and value >= 1, owner,
                    f"{name} must be an integer >= 1, got {value!r}")
        require(self.opening_step < self.max_opening, owner, "opening_step must be smaller than max_opening")
        require(self.max_opening <= GPNET_GRIPPER_OPENING + 1e-12, owner,
                f"max_opening must be <= {GPNET_GRIPPER_OPENING} m (the gripper's)")
        for name in ("deterministic_pairs", "reuse_world"):
            require(isinstance(getattr(self, name), bool), owner, f"{name} must be true or false")

    def openings(self) -> list[float]:
        """The openings (m) closing steps through, largest first, computed as the original does."""
        count = int(round(self.max_opening / self.opening_step))
        values = [self.max_opening - k * self.opening_step for k in range(count + 1)]
        return [v for v in values if 0 < v < self.max_opening]


def _squared_change(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    """Squared Euclidean distance of two equal-length float tuples."""
    return sum((x - y) * (x - y) for x, y in zip(a, b))


class _Timeout(Exception):
    """A closing sub-phase or the lift ran past ``max_phase_steps``."""


class GpnetWorld:
    """One pybullet world holding the plane and one object, reused across grasp trials.

    Args:
        mesh_path: the object's mesh, used as it is (see :mod:`gpnet.sim.gpnet_object`).
        config: the protocol settings.
        gpnet_object: the mesh's :class:`GpnetObject` when already computed (fresh worlds
            per grasp then skip re-reading the mesh, as the original reads its prepared URDF).
    """

    def __init__(self, mesh_path: str | os.PathLike, config: GpnetProtocolConfig | None = None,
                 gpnet_object: GpnetObject | None = None) -> None:
        pybullet = import_pybullet()  # quietly: it prints its build time on import
        import pybullet_data

        self.config = config = config or GpnetProtocolConfig()
        self.object = gpnet_object or load_gpnet_object(mesh_path, config.mass_per_volume)
        self._scratch = tempfile.mkdtemp(prefix="gpnet-sim-")
        self.client = None
        try:
            urdf = write_gpnet_object_urdf(self.object, self._scratch)
            self._pb = pybullet
            self.client = client = direct_client()
            client.setPhysicsEngineParameter(fixedTimeStep=config.time_step,
                                             numSolverIterations=config.solver_iterations,
                                             deterministicOverlappingPairs=int(config.deterministic_pairs))
            client.setGravity(0.0, 0.0, -config.gravity)
            self.plane = client.loadURDF(os.path.join(pybullet_data.getDataPath(), "plane.urdf"))
            try:
                self.body = client.loadURDF(str(urdf))
            except pybullet.error as exc:
                raise InputError(f"{self.object.mesh_path}: pybullet cannot load this mesh ({exc})") from None
            client.changeDynamics(self.body, -1, **self._friction())
            self._state = client.saveState()
            # calls made every physics step, bound once (BulletClient wraps on every access)
            self._step_simulation = raw_call(client, "stepSimulation")
            self._inverse_kinematics = raw_call(client, "calculateInverseKinematics")
            self._motor_array = raw_call(client, "setJointMotorControlArray")
            self._link_states = raw_call(client, "getLinkStates")
            self._link_state = raw_call(client, "getLinkState")
            self._contact_points = raw_call(client, "getContactPoints")
        except BaseException:
            self.close()
            raise
        self._gripper: int | None = None
        self._forces: list[float] | None = None
        self._openings = config.openings()

    def _friction(self) -> dict[str, float]:
        c = self.config
        return {"lateralFriction": c.lateral_friction, "spinningFriction": c.spinning_friction,
                "rollingFriction": c.rolling_friction}

    # ----------------------------------------------------------------- trials
    def run(self, grasps: Grasps, progress: Callable[[int], None] | None = None) -> TrialResults:
        """Test every grasp; ``progress(k)`` is called after each trial with ``k`` done.

        Returns ``TrialResults(protocol="gpnet")``: :class:`GpnetStatus` codes, steps, the
        opening at which closing stopped (NaN where it did not); contacts and slip NaN.
        """
        positions = grasps.centres_in(CentreConvention.SIMULATOR)
        quaternions = grasps.quaternions[:, [1, 2, 3, 0]]  # pybullet order (x, y, z, w)
        n = len(grasps)
        status = np.zeros(n, np.int8)
        steps = np.zeros(n, np.int64)
        opening = np.full(n, np.nan)
        for k in range(n):
            status[k], steps[k], opening[k] = self.trial(positions[k].tolist(), quaternions[k].tolist())
            if progress is not None:
                progress(k + 1)
        return TrialResults.unmeasured(status, steps, opening, protocol="gpnet")

    def trial(self, position: list[float], quaternion_xyzw: list[float]) -> tuple[int, int, float]:
        """One trial at a gripper pose: ``(status, steps, opening)`` (opening NaN if not closed)."""
        gripper = self._spawn_gripper(position, quaternion_xyzw)
        self._steps = 0
        try:
            return self._trial(gripper, position, quaternion_xyzw)
        except _Timeout:
            return int(GpnetStatus.TIMEOUT), self._steps, math.nan

    def _spawn_gripper(self, position, quaternion_xyzw) -> int:
        client = self.client
        if self._gripper is not None:  # not the world's first trial: undo the last one
            client.removeBody(self._gripper)
            self._gripper = None
            client.restoreState(self._state)
            # restoreState keeps the contact manifolds of the last trial; re-registering the
            # object's broad-phase proxy (same group and mask as loadURDF gives a dynamic
            # body) drops them, so the next step starts without stale contacts.
            client.setCollisionFilterGroupMask(self.body, -1, 1, -1)
        gripper = self._gripper = client.loadURDF(str(GPNET_GRIPPER_URDF), basePosition=position,
                                                  baseOrientation=quaternion_xyzw)
        for link in _FINGER_LINKS:
            client.changeDynamics(gripper, link, **self._friction())
        if self._forces is None:
            info = [client.getJointInfo(gripper, j) for j in _DRIVEN_JOINTS]
            self._forces = [float(i[10]) for i in info]
            self._max_velocities = [float(i[11]) for i in info]
        return gripper

    def _step(self) -> None:
        self._step_simulation()
        self._steps += 1

    def _deepest(self, gripper: int, other: int) -> float:
        points = self._contact_points(gripper, other)
        return min((p[8] for p in points), default=math.inf)

    def _trial(self, gripper: int, position, quaternion) -> tuple[int, int, float]:
        c = self.config
        contact_points = self._contact_points
        self._step()
        if self._deepest(gripper, self.plane) < -c.collision_depth:
            return int(GpnetStatus.COLLIDE_GROUND), self._steps, math.nan
        if self._deepest(gripper, self.body) < -c.collision_depth:
            return int(GpnetStatus.COLLIDE_OBJECT), self._steps, math.nan

        # The first command sets every motor's velocity limit; later ones only change targets.
        first = True
        reached = None
        for width in self._openings:
            joint = _FINGER_JOINT_OFFSET - width / 2
            self._close_to(gripper, position, quaternion, joint, first)
            first = False
            left = contact_points(bodyA=gripper, bodyB=self.body, linkIndexA=_FINGER_LINKS[0])
            right = contact_points(bodyA=gripper, bodyB=self.body, linkIndexA=_FINGER_LINKS[1])
            if left and right and any(p[8] < -c.reach_depth for p in left + right):
                reached = width
                break
        if reached is None:
            return int(GpnetStatus.UNTOUCHED), self._steps, math.nan

        self._lift(gripper, position, quaternion, _FINGER_JOINT_OFFSET - reached / 2)
        left = contact_points(bodyA=gripper, bodyB=self.body, linkIndexA=_FINGER_LINKS[0])
        right = contact_points(bodyA=gripper, bodyB=self.body, linkIndexA=_FINGER_LINKS[1])
        status = GpnetStatus.SUCCESS if (left and right) else GpnetStatus.FALLEN
        return int(status), self._steps, float(reached)

    def _drive(self, gripper: int, target_position, quaternion, finger_joint: float, first: bool) -> None:
        """Position targets: virtual joints from IK of the grasp frame, both fingers to ``finger_joint``."""
        solution = self._inverse_kinematics(gripper, _GRASP_FRAME_LINK, target_position, quaternion)
        targets = list(solution[:6]) + [finger_joint, finger_joint]
        if first:
            # setJointMotorControlArray cannot set velocity limits; the limit a motor gets
            # here persists through the later array commands.
            for joint, target, force, velocity in zip(_DRIVEN_JOINTS, targets, self._forces, self._max_velocities):
                self.client.setJointMotorControl2(gripper, joint, self._pb.POSITION_CONTROL, targetPosition=target,
                                                  force=force, maxVelocity=velocity)
        else:
            self._motor_array(gripper, _DRIVEN_JOINTS, self._pb.POSITION_CONTROL,
                              targetPositions=targets, forces=self._forces)

    def _finger_poses(self, gripper: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Both pads' link poses: two 7-tuples (position, quaternion x y z w)."""
        left, right = self._link_states(gripper, _FINGER_LINKS)
        return left[0] + left[1], right[0] + right[1]

    def _close_to(self, gripper: int, position, quaternion, finger_joint: float, first: bool) -> None:
        """Drive the fingers to ``finger_joint`` until both pads' poses settle."""
        c = self.config
        # Squared tolerance on the squared 7-D pose change: plain floats, because this runs
        # after every step and numpy's per-call overhead is a tenth of the step itself.
        tolerance = c.settle_tolerance ** 2
        before = self._finger_poses(gripper)
        for count in range(1, c.max_phase_steps + 2):
            if count > c.max_phase_steps:
                raise _Timeout
            self._drive(gripper, position, quaternion, finger_joint, first and count == 1)
            self._step()
            now = self._finger_poses(gripper)
            if (_squared_change(before[0], now[0]) < tolerance
                    and _squared_change(before[1], now[1]) < tolerance):
                return
            before = now

    def _lift(self, gripper: int, position, quaternion, finger_joint: float) -> None:
        """Raise the grasp frame by ``lift_height`` along world +Z, holding the opening."""
        c = self.config
        target = list(position)
        target[2] = target[2] + c.lift_height
        for count in range(1, c.max_phase_steps + 2):
            self._drive(gripper, target, quaternion, finger_joint, False)
            self._step()
            if count > c.max_phase_steps:  # the original counts the step, then gives up
                raise _Timeout
            height = self._link_state(gripper, _GRASP_FRAME_LINK)[0][2]
            if abs(height - target[2]) < c.lift_tolerance:
                return

    # ----------------------------------------------------------------- lifetime
    def close(self) -> None:
        """Disconnect and delete the scratch URDF (idempotent)."""
        client, self.client = self.client, None
        if client is not None:
            try:
                client.disconnect()
            except Exception:
                pass
        scratch, self._scratch = getattr(self, "_scratch", None), None
        if scratch:
            shutil.rmtree(scratch, ignore_errors=True)

    def __enter__(self) -> "GpnetWorld":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass


def simulate_gpnet(mesh_path: str | os.PathLike, grasps: Grasps, config: GpnetProtocolConfig | None = None,
                   progress: Callable[[int], None] | None = None,
                   gpnet_object: GpnetObject | None = None) -> TrialResults:
    """Run GPNet's simulator test for every grasp on one object.

    Grasps ``k · trials_per_world …`` share a world (or each gets a fresh one when
    ``reuse_world`` is off), so the result of a grasp depends only on its index within its
    run, never on how a caller splits the grasps at multiples of ``trials_per_world``.

    Args:
        mesh_path: the object's mesh (GPNet style: metres, standing on ``z = 0``, used as is).
        grasps: ``N`` grasps in the object/world frame (any centre convention internally;
            the gripper is placed at their SIMULATOR-convention centres).
        config: protocol settings (defaults: the original's).
        progress: called with the number of trials done after each one.
        gpnet_object: the mesh's :class:`GpnetObject` if already computed.
    Returns:
        ``TrialResults(protocol="gpnet")`` in the order of ``grasps``: :class:`GpnetStatus`
        codes, steps, the opening (m) at which closing stopped (NaN where it did not);
        contacts and slip NaN (the original measures neither).
    Raises:
        MeshError: the mesh is missing or unusable.
    """
    config = config or GpnetProtocolConfig()
    if not isinstance(grasps, Grasps):
        raise InputError(f"simulate_gpnet: grasps must be a Grasps, got {type(grasps).__name__}")
    obj = gpnet_object or load_gpnet_object(mesh_path, config.mass_per_volume)
    run = config.trials_per_world if config.reuse_world else 1
    results = []
    for start in range(0, len(grasps), run):
        with GpnetWorld(mesh_path, config, obj) as world:
            offset = start

            def tick(k: int, offset: int = offset) -> None:
                if progress is not None:
                    progress(offset + k)

            results.append(world.run(grasps[start:start + run], tick))
    return TrialResults.concatenate(results, protocol="gpnet")
