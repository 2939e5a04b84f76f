"""A :class:`~gpnet.gripper.GripperSpec` loaded into a :class:`~gpnet.sim.world.World`.

What the simulator needs from a gripper's URDF (the contract every bundled gripper keeps,
so that a new gripper is a new folder, not new code):

* the base link frame is the gripper frame of :mod:`gpnet.grasp` with its origin at the
  spec's frame origin (the pads' mid-height; ``centre_offset`` along +Z from the contact
  midpoint);
* the two joints named in ``finger_joints`` are prismatic, ``q = 0`` is fully open and
  ``q`` grows as the finger closes, so the opening between the pads' inner faces is
  ``max_opening − q_left − q_right``; the first joint's finger is the one on the −X side;
* each finger is the child link of its joint (all of its collision boxes count as "finger");
* the pads' inner faces sit at ``x = ∓opening/2``, centred on ``y = 0, z = 0`` with the
  spec's ``pad_size`` (the seed protocol compares candidate contacts with these faces).

The body is moved kinematically: a fixed constraint between its base and the world, whose
target :meth:`GripperBody.move_to` changes (``changeConstraint``), holds it with
``hold_force``.  The fingers are coupled symmetrically, like the rigid gear train of a
real parallel jaw: identical closing commands (same speed, same force) on both joints, and,
because pybullet's iterative solver lets a squeezed finger drift, :meth:`GripperBody.symmetrise`
after each step sets both joints to their mean position and velocity (a position-level
projection onto ``q_left = q_right``).  So an object touched by one finger first is pushed
to the centre instead of pushing that finger open.  A gear constraint between the two
prismatic joints (ratio −1) can be added with ``gear_force > 0``; it is off by default
because, measured with the projection on (a 40 mm box met 15 mm off-centre, 100 N command,
50 solver iterations), it does not reduce the per-step drift (0.5–0.8 mm at first touch
either way) but slows the solver's convergence so that the fingers push unequally (56 N
and 10 N instead of 87 N and 98 N).

Grip force: pybullet's iterative solver passes the commanded ``closing_force`` on to the
object only if the fingers are not too light for it: at 50 iterations 0.05 kg fingers
deliver about 40 % of the box gripper's 100 N, its 0.5 kg fingers about 95 % (the
bundled grippers' finger masses are chosen for this, see their URDFs).
"""

from __future__ import annotations

import numpy as np

from gpnet.errors import ConfigError
from gpnet.grasp.frames import invert_transform
from gpnet.gripper import GripperSpec
from gpnet.sim.world import World, pose_tuple, raw_call

#: gear-constraint correction (fraction of the position error fixed per step)
_GEAR_ERP = 0.8


class GripperBody:
    """A floating, kinematically held, symmetric parallel-jaw gripper in a world.

    Args:
        world: the world to load into.
        spec: the gripper description.
        pose: initial world ← gripper ``(4, 4)`` pose (default: parked 10 m up).
        hold_force: maximum force (N) of the fixed constraint that carries the gripper.
        gear_force: maximum force (N) of an additional gear constraint coupling the finger
            joints; 0 (default) adds none (see the module docstring).
    """

    def __init__(self, world: World, spec: GripperSpec, pose=None, hold_force: float = 2000.0,
                 gear_force: float = 0.0) -> None:
        self.world = world
        self.spec = spec
        self.hold_force = float(hold_force)
        c = world.client
        if pose is None:
            pose = parking_pose()
        self.body = world.load_urdf(spec.urdf_path, pose)
        names = {c.getJointInfo(self.body, j)[1].decode(): j for j in range(c.getNumJoints(self.body))}
        missing = [n for n in spec.finger_joints if n not in names]
        if missing:
            raise ConfigError(f"gripper {spec.name!r}: URDF has no joint(s) {', '.join(missing)}")
        self.joints = [names[n] for n in spec.finger_joints]
        for j in self.joints:
            if c.getJointInfo(self.body, j)[2] != world.pb.JOINT_PRISMATIC:
                raise ConfigError(f"gripper {spec.name!r}: finger joint {j} is not prismatic")
        self.finger_travel = [float(c.getJointInfo(self.body, j)[9]) for j in self.joints]
        # pybullet's link index of a joint's child is the joint index
        self.fingers = list(self.joints)
        # the constraint acts on the inertial frame; express the gripper frame in it
        to_link = invert_transform(world.inertial_offset(self.body))
        parent_position, parent_orientation = pose_tuple(to_link)
        target_position, target_orientation = pose_tuple(pose)
        self.constraint = c.createConstraint(
            self.body, -1, -1, -1, world.pb.JOINT_FIXED, [0, 0, 0],
            parentFramePosition=parent_position, childFramePosition=target_position,
            parentFrameOrientation=parent_orientation, childFrameOrientation=target_orientation)
        c.changeConstraint(self.constraint, target_position, target_orientation, maxForce=self.hold_force)
        self.gear = None
        if gear_force > 0:
            self.gear = c.createConstraint(
                self.body, self.joints[0], self.body, self.joints[1], world.pb.JOINT_GEAR, [1, 0, 0],
                parentFramePosition=[0, 0, 0], childFramePosition=[0, 0, 0])
            c.changeConstraint(self.gear, gearRatio=-1.0, maxForce=float(gear_force), erp=_GEAR_ERP)
        # per-step calls bound once (BulletClient looks every call up and wraps it anew)
        self._get_joint_states = raw_call(c, "getJointStates")
        self._reset_joint_state = raw_call(c, "resetJointState")
        self._get_contact_points = raw_call(c, "getContactPoints")
        self._change_constraint = raw_call(c, "changeConstraint")
        self._finger_links = frozenset(self.fingers)
        self.release()

    # ----------------------------------------------------------------- placement
    def teleport(self, pose, opening_q: float = 0.0) -> None:
        """Put the gripper at ``pose`` at once (no stepping), fingers at joint position
        ``opening_q`` (0 = fully open), at rest, and retarget the carrying constraint."""
        c = self.world.client
        self.world.set_pose(self.body, pose)
        for j in self.joints:
            c.resetJointState(self.body, j, opening_q, 0.0)
        self.move_to(pose)

    def move_to(self, pose) -> None:
        """Set the carrying constraint's target (reached over the next steps)."""
        position, orientation = pose_tuple(pose)
        self.move_to_raw(position, orientation)

    def move_to_raw(self, position, orientation_xyzw) -> None:
        """:meth:`move_to` with a position ``[3]`` and a pybullet quaternion ``[x, y, z, w]``
        (for trajectories converted in one batch)."""
        self._change_constraint(self.constraint, position, orientation_xyzw, maxForce=self.hold_force)

    def pose(self) -> np.ndarray:
        return self.world.pose(self.body)

    # ----------------------------------------------------------------- fingers
    def close(self, speed: float | None = None, force: float | None = None) -> None:
        """Drive both fingers closed at ``speed`` (m/s per finger) with ``force`` (N) each.

        Identical commands on both joints: a position target at the closed limit with the
        velocity capped at ``speed`` and the force at ``force`` — pybullet runs this as a
        velocity motor (``speed`` until the target is near, then slowing down, which keeps
        the fingers from overshooting pybullet's soft joint limits), pushing with at most
        ``force``, the same on both fingers.  Call :meth:`symmetrise` after each step.
        """
        speed = self.spec.closing_speed if speed is None else speed
        force = self.spec.closing_force if force is None else force
        c, pb = self.world.client, self.world.pb
        for joint, travel in zip(self.joints, self.finger_travel):
            c.setJointMotorControl2(self.body, joint, pb.POSITION_CONTROL, targetPosition=travel,
                                    maxVelocity=float(speed), force=float(force))

    def release(self) -> None:
        """Stop driving the fingers (motors off; a gear constraint, if any, stays)."""
        self.world.client.setJointMotorControlArray(
            self.body, self.joints, self.world.pb.VELOCITY_CONTROL, targetVelocities=[0.0, 0.0], forces=[0.0, 0.0])

    def symmetrise(self) -> float:
        """Set both finger joints to their mean position and velocity (exact symmetry);
        returns that common joint position ``q`` (m), so that right after it the opening is
        ``max_opening − 2q`` without another query."""
        (q0, v0, *_), (q1, v1, *_) = self._get_joint_states(self.body, self.joints)
        q, v = 0.5 * (q0 + q1), 0.5 * (v0 + v1)
        self._reset_joint_state(self.body, self.joints[0], q, v)
        self._reset_joint_state(self.body, self.joints[1], q, v)
        return q

    def finger_positions(self) -> np.ndarray:
        """``(2,)`` joint positions (m; 0 = open, growing while closing)."""
        states = self._get_joint_states(self.body, self.joints)
        return np.array([s[0] for s in states])

    def finger_velocities(self) -> np.ndarray:
        """``(2,)`` joint velocities (m/s; positive = closing)."""
        states = self.world.client.getJointStates(self.body, self.joints)
        return np.array([s[1] for s in states])

    def opening(self) -> float:
        """Distance between the pads' inner faces (m)."""
        return float(self.spec.max_opening - self.finger_positions().sum())

    def fully_closed(self, margin: float = 1e-4) -> bool:
        """True once either finger is within ``margin`` of its joint's closed limit."""
        return bool(np.any(self.finger_positions() >= np.asarray(self.finger_travel) - margin))

    # ----------------------------------------------------------------- contacts
    def finger_contact_points(self, body: int) -> tuple[list, list]:
        """Per finger, pybullet's raw contact-point tuples with ``body``'s base link from the
        last step (one query for both fingers, in pybullet's order; tuples as
        ``getContactPoints`` returns them, the gripper as body A)."""
        left, right = self.fingers
        first, second = [], []
        for point in self._get_contact_points(self.body, body):
            if point[4] == -1:
                if point[3] == left:
                    first.append(point)
                elif point[3] == right:
                    second.append(point)
        return first, second

    def any_finger_touches(self, body: int) -> bool:
        """Does either finger touch ``body``'s base link (contacts of the last step)?"""
        links = self._finger_links
        return any(point[3] in links and point[4] == -1 for point in self._get_contact_points(self.body, body))

    def touching(self, body: int) -> np.ndarray:
        """``(2,)`` bool: does each finger touch ``body`` (contacts of the last step)?"""
        return np.array([bool(points) for points in self.finger_contact_points(body)])

    def contacts(self, body: int) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per finger, its contact points on ``body`` ``(k, 3)`` (m, world) and their normal
        forces ``(k,)`` (N) from the last step; ``k = 0`` for a finger without contact."""
        return contact_arrays(self.finger_contact_points(body))

    def contact_points(self, body: int) -> np.ndarray:
        """``(2, 3)`` normal-force-weighted mean contact point on ``body`` per finger (m,
        world); NaN rows for a finger without contact."""
        return mean_contact_points(self.contacts(body))

    def penetration(self, body: int) -> float:
        """Deepest penetration (m) of any gripper link into ``body`` now (no stepping)."""
        return self.world.penetration(self.body, body)


def parking_pose() -> np.ndarray:
    """A pose far above everything, where an idle gripper waits between trials."""
    pose = np.eye(4)
    pose[2, 3] = 10.0
    return pose


def contact_arrays(per_finger) -> list[tuple[np.ndarray, np.ndarray]]:
    """Raw pybullet contact tuples per finger → (points on body B ``(k, 3)`` (m, world),
    normal forces ``(k,)`` (N)) per finger."""
    return [(np.array([p[6] for p in points], dtype=np.float64).reshape(-1, 3),  # on B = the object
             np.array([p[9] for p in points], dtype=np.float64)) for points in per_finger]


def mean_contact_points(contacts: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """``(2, 3)`` normal-force-weighted mean of each finger's contact points (plain mean when
    all forces are 0; NaN rows where a finger has none)."""
    out = np.full((2, 3), np.nan)
    for row, (points, forces) in enumerate(contacts):
        if len(points):
            weights = np.maximum(forces, 0.0)
            weights = weights if weights.sum() > 0 else np.ones(len(points))
            out[row] = weights @ points / weights.sum()
    return out
