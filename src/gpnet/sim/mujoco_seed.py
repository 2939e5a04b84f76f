"""The seed protocol in MuJoCo: the same trial as :mod:`gpnet.sim.seed_protocol`, batched in C.

Same protocol, same parameters (:class:`~gpnet.sim.seed_protocol.SeedTrialConfig`), same
outcome codes (:class:`~gpnet.sim.outcomes.Outcome`), another engine.  The scene is
generated from the prepared object and the gripper folder (:mod:`gpnet.sim.mjcf`).  A trial,
for a grasp pose ``[R | m + centre_offset · Z]`` (MIDPOINT centre ``m``):

1. **Approach check (kinematic, no physics step).**  The open gripper is swept from the
   pre-grasp ``approach_distance`` above down to the grasp along −Z at the protocol's
   resolution.  Its penetration of the plane is exact box geometry (the deepest box corner
   below ``z = 0``, all grasps and poses in one array operation); its penetration of the
   object is MuJoCo's narrow phase (``mj_collision`` on the posed gripper, convex parts
   through their hulls), checked from the grasp pose upwards and stopped at the first pose
   deeper than ``object_tolerance``.  Beyond the tolerances → ``COLLIDED_GROUND``, then
   ``COLLIDED_OBJECT``, exactly the order and thresholds of the PyBullet trial.
2. **Close.**  Every remaining grasp starts from the same settled world (the object at
   rest at its scene pose), the gripper placed at the grasp; both fingers are driven closed
   by integrated-velocity servos (targets moving at the gripper's ``closing_speed``),
   force-limited to its ``closing_force``, coupled ``q_left = q_right``.  All grasps of a batch run as one
   :func:`mujoco.rollout.rollout` call on a fixed schedule: the time the fingers need to
   close fully plus ``settle_time`` (capped by ``close_time``), so every trial has settled.
   Not both fingers on the object → ``UNTOUCHED``; the candidate's contacts compared with
   the closed pads as in the PyBullet trial → ``CONTACT_MISMATCH``.
3. **Lift and shake.**  The trials that hold the object follow the protocol's trajectory
   (:func:`~gpnet.sim.seed_protocol.shake_trajectory`, the shake direction drawn from
   ``seed`` exactly as the PyBullet trial draws it), one batched rollout per phase (lift,
   the three shakes, hold) driving the gripper's mocap target.  A trial whose object no
   finger touches after a phase → ``DROPPED`` there.
4. **Judge** on the final state: not both fingers on the object → ``DROPPED``; else the
   object's centre of mass moved by at most ``slip_tolerance`` in the gripper frame since
   the end of closing → ``SUCCESS``, otherwise ``SLIPPED``.  A non-finite state, or a
   velocity above the protocol's limits at any step → ``UNSTABLE``.

The approach check sees the object exactly at its scene pose (as the PyBullet trial does);
the physics starts from the object settled on the plane for :data:`SETTLE_SECONDS` (soft
contacts sink it by a fraction of a millimetre).  The other differences from the PyBullet
trial are the engine's (soft contacts, MuJoCo's friction model set up to give Bullet's
effective coefficients, see :mod:`gpnet.sim.mjcf`) and the fixed schedules: closing does
not stop at the step the fingers settle, and a drop is found at the end of a phase rather
than at the step contact is lost.  Step counts are those simulated: 0 for approach
failures, the closing steps, plus the steps of every phase a lifted trial ran.

Determinism: one ``MjData`` and one thread; every trial starts from the same saved state,
so a grasp's outcome does not depend on the other grasps of its batch, on the batch size,
on worker processes or on thread counts.
"""

from __future__ import annotations

import contextlib
from typing import Any

import numpy as np

from gpnet.errors import InputError
from gpnet.grasp import Grasps
from gpnet.grasp.frames import invert_transform, matrix_to_quaternion
from gpnet.gripper import GripperSpec
from gpnet.sim.gripper_body import mean_contact_points
from gpnet.sim.mjcf import (FINGER_BODIES, GRIPPER_BODY, OBJECT_BODY, TARGET_BODY, MujocoModelConfig,
                            parse_gripper_urdf, seed_scene_xml)
from gpnet.sim.outcomes import Outcome, TrialResults
from gpnet.sim.seed_protocol import (SeedTrialConfig, approach_offsets, contact_mismatch, gripper_poses,
                                     shake_trajectory)

#: seconds the object rests on the plane before the start state is saved (soft contacts
#: sink it by a fraction of a millimetre)
SETTLE_SECONDS = 0.25

#: grasps per batched rollout (each keeps its states of every step: a few hundred kB per grasp)
BATCH = 256


def _mujoco():
    """The mujoco module (imported on first use), with its rollout extension."""
    import mujoco
    import mujoco.rollout  # noqa: F401

    return mujoco


@contextlib.contextmanager
def _collected_warnings(found: list[str]):
    """MuJoCo's warnings (e.g. an unstable step, which ends that rollout's trial as
    ``UNSTABLE`` anyway) go to ``found`` instead of the terminal inside the block."""
    mujoco = _mujoco()
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(found.append)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)


def _box_corners(model) -> np.ndarray:
    """``(C, 3)`` corners of every gripper box with the fingers open, in the gripper frame
    (m): the exact ground check's points."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
    corners = []
    links = [model.base] + [link for _, link in model.fingers]
    origins = [np.eye(4)] + [slide.origin for slide, _ in model.fingers]
    for link, origin in zip(links, origins):
        for box in link.boxes:
            local = (signs * (0.5 * np.asarray(box.size))) @ box.pose[:3, :3].T + box.pose[:3, 3]
            corners.append(local @ origin[:3, :3].T + origin[:3, 3])
    return np.concatenate(corners)


class MujocoSeedRunner:
    """One compiled MuJoCo scene (object at its scene pose + gripper) for any number of trials.

    Args:
        prepared: a prepared object (see :mod:`gpnet.objects`).
        scene_pose: ``(4, 4)`` world ← object pose (a stable pose on ``z = 0``).
        gripper: the gripper description (its folder's URDF is converted to MJCF).
        config: the protocol's parameters (shared with the PyBullet trial).
        seed: draws the horizontal shake direction, as :class:`~gpnet.sim.SeedTrialRunner`.
        model: MuJoCo modelling choices.
    """

    def __init__(self, prepared: Any, scene_pose, gripper: GripperSpec, config: SeedTrialConfig | None = None,
                 seed: int | np.random.Generator = 0, model: MujocoModelConfig | None = None) -> None:
        mujoco = _mujoco()
        self.model_config = model or MujocoModelConfig()
        self.config = config or SeedTrialConfig()
        if self.model_config.time_step:  # the protocol's phases keep their durations in seconds
            self.config = self.config.replace(time_step=self.model_config.time_step)
        scene_pose = np.asarray(scene_pose, dtype=np.float64)
        if scene_pose.shape != (4, 4) or not np.all(np.isfinite(scene_pose)):
            raise InputError(f"simulate_seed: scene_pose must be a finite (4, 4) matrix, got shape {scene_pose.shape}")
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self.shake_direction = float(rng.uniform(0.0, 2.0 * np.pi))  # the PyBullet trial's first draw
        self.spec = gripper
        xml = seed_scene_xml(prepared, scene_pose, gripper, self.config.time_step, self.model_config)
        self.xml = xml
        self.model = m = mujoco.MjModel.from_xml_string(xml)
        self.data = d = mujoco.MjData(m)
        self._mj = mujoco
        body = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)  # noqa: E731
        self.object_body, self.gripper_body = body(OBJECT_BODY), body(GRIPPER_BODY)
        self.finger_bodies = [body(name) for name in FINGER_BODIES]
        self.mocap = int(m.body_mocapid[body(TARGET_BODY)])
        geom_body = np.asarray(m.geom_bodyid)
        self.object_geom = geom_body == self.object_body
        self.gripper_geom = np.isin(geom_body, [self.gripper_body, *self.finger_bodies])
        self.finger_of_geom = np.full(m.ngeom, -1)
        for k, b in enumerate(self.finger_bodies):
            self.finger_of_geom[geom_body == b] = k
        self.gripper_qpos = int(m.jnt_qposadr[m.body_jntadr[self.gripper_body]])
        self.finger_qpos = [int(m.jnt_qposadr[m.body_jntadr[b]]) for b in self.finger_bodies]
        self.object_dof = int(m.jnt_dofadr[m.body_jntadr[self.object_body]])
        self.gripper_dof = int(m.jnt_dofadr[m.body_jntadr[self.gripper_body]])
        parsed = parse_gripper_urdf(gripper)
        self.finger_travel = np.array([slide.limits[1] for slide, _ in parsed.fingers])
        self.corners = _box_corners(parsed)
        # the approach check's state: the object exactly at its scene pose (as in PyBullet);
        # the trials' start state: the object settled on the plane, the gripper parked above
        mujoco.mj_resetData(m, d)
        mujoco.mj_forward(m, d)
        self.state_spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self.check_state = np.empty(mujoco.mj_stateSize(m, self.state_spec))
        mujoco.mj_getState(m, d, self.check_state, self.state_spec)
        for _ in range(max(1, int(round(SETTLE_SECONDS / m.opt.timestep)))):
            mujoco.mj_step(m, d)
        d.qvel[:] = 0.0
        d.time = 0.0
        mujoco.mj_forward(m, d)
        self.nstate = mujoco.mj_stateSize(m, self.state_spec)
        self.start_state = np.empty(self.nstate)
        mujoco.mj_getState(m, d, self.start_state, self.state_spec)
        self.object_start = self._body_pose(self.object_body)
        self.object_start_inverse = invert_transform(self.object_start)
        self._qpos_at = 1  # the state vector: time, qpos, qvel, act, ...
        self._qvel_at = 1 + m.nq
        self.control_spec = (mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_MOCAP_POS
                             | mujoco.mjtState.mjSTATE_MOCAP_QUAT)
        self.offsets = approach_offsets(self.config)
        self.warnings: list[str] = []  # MuJoCo's warnings during the trials (kept from the terminal)
        self._buffer = np.empty(0)  # rollout output, reused (see _rollout)
        self._closing_steps = self._close_schedule()

    # ----------------------------------------------------------------- schedules
    def _close_schedule(self) -> int:
        """Closing steps: full travel at the closing speed, then ``settle_time``, capped by
        ``close_time``."""
        cfg = self.config
        seconds = float(np.max(self.finger_travel)) / self.spec.closing_speed + cfg.settle_time
        return min(cfg.steps(cfg.close_time), cfg.steps(seconds))

    def _phase_ends(self, total: int) -> list[int]:
        """Step indices (exclusive) where the lift, each shake and the hold end, for a
        trajectory of ``total`` steps from :func:`shake_trajectory`."""
        cfg = self.config
        n_lift, n_shake = cfg.steps(cfg.lift_time), cfg.steps(cfg.shake_period)
        ends = [n_lift + k * n_shake for k in range(4)] + [total]
        return sorted({min(e, total) for e in ends})

    # ----------------------------------------------------------------- state helpers
    def _body_pose(self, body: int) -> np.ndarray:
        pose = np.eye(4)
        pose[:3, :3] = np.asarray(self.data.xmat[body]).reshape(3, 3)
        pose[:3, 3] = self.data.xpos[body]
        return pose

    def _place_state(self, position: np.ndarray, quaternion: np.ndarray) -> np.ndarray:
        """The start state with the gripper's free joint at ``position`` ``(3,)`` (m, world),
        ``quaternion`` ``(4,)`` (w, x, y, z), and the fingers open."""
        state = self.start_state.copy()
        q = self._qpos_at + self.gripper_qpos
        state[q:q + 3] = position
        state[q + 3:q + 7] = quaternion
        for f in self.finger_qpos:
            state[self._qpos_at + f] = 0.0
        return state

    def _load(self, state: np.ndarray, target: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        """Set the data to ``state`` and compute positions and contacts; with ``target``
        (position ``(3,)``, quaternion ``(4,)``: the gripper's carrying target at that moment,
        which is not part of the state) also the constraint forces, the fingers driven closed."""
        mj, m, d = self._mj, self.model, self.data
        mj.mj_setState(m, d, state, self.state_spec)
        d.qacc_warmstart[:] = 0.0  # not part of the state: the same start for every trial
        mj.mj_fwdPosition(m, d)
        if target is not None:
            d.mocap_pos[self.mocap], d.mocap_quat[self.mocap] = target
            d.ctrl[:] = self.spec.closing_speed
            mj.mj_fwdPosition(m, d)  # the weld's error depends on the target
            mj.mj_fwdVelocity(m, d)
            mj.mj_fwdActuation(m, d)
            mj.mj_fwdAcceleration(m, d)
            mj.mj_fwdConstraint(m, d)

    def _finger_contacts(self) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Per finger: contact points ``(k, 3)`` (m, world) with the object and their normal
        forces ``(k,)`` (N), after :meth:`_load` with a target (forces need the constraint solve)."""
        d, mj = self.data, self._mj
        points: list[list] = [[], []]
        forces: list[list] = [[], []]
        wrench = np.zeros(6)
        for i in range(d.ncon):
            contact = d.contact[i]
            g1, g2 = int(contact.geom1), int(contact.geom2)
            if self.object_geom[g1]:
                g1, g2 = g2, g1
            if not self.object_geom[g2]:
                continue
            finger = self.finger_of_geom[g1]
            if finger < 0:
                continue
            mj.mj_contactForce(self.model, d, i, wrench)
            points[finger].append(np.array(contact.pos))
            forces[finger].append(abs(wrench[0]))
        return ([np.array(p).reshape(-1, 3) for p in points], [np.array(f) for f in forces])

    def _touching(self) -> tuple[bool, bool]:
        d = self.data
        n = d.ncon
        if n == 0:
            return False, False
        geoms = np.asarray(d.contact.geom[:n])
        obj = self.object_geom[geoms]
        other = np.where(obj[:, 0], geoms[:, 1], geoms[:, 0])
        fingers = self.finger_of_geom[other[obj[:, 0] ^ obj[:, 1]]]
        return bool(np.any(fingers == 0)), bool(np.any(fingers == 1))

    # ----------------------------------------------------------------- approach check
    def _approach(self, poses: np.ndarray) -> np.ndarray:
        """``(N,)`` int8: ``COLLIDED_GROUND``, ``COLLIDED_OBJECT`` or ``SUCCESS`` (= passes)."""
        cfg, mj, m, d = self.config, self._mj, self.model, self.data
        n = len(poses)
        result = np.full(n, int(Outcome.SUCCESS), np.int8)
        # ground: the deepest open-gripper box corner below z = 0, over the whole sweep
        rot, pos = poses[:, :3, :3], poses[:, :3, 3]
        corner_z = np.einsum("nj,cj->nc", rot[:, 2, :], self.corners) + pos[:, 2, None]  # (N, C) at the grasp
        lowest = corner_z.min(axis=1) + self.offsets.min() * rot[:, 2, 2]
        lowest = np.minimum(lowest, corner_z.min(axis=1) + self.offsets.max() * rot[:, 2, 2])
        result[-lowest > cfg.ground_tolerance] = int(Outcome.COLLIDED_GROUND)
        # object: MuJoCo's narrow phase on the posed gripper, from the grasp pose upwards
        q = self.gripper_qpos
        quats = matrix_to_quaternion(rot) if n else np.zeros((0, 4))
        mj.mj_setState(m, d, self.check_state, self.state_spec)
        for i in np.flatnonzero(result == int(Outcome.SUCCESS)):
            quat = quats[i]
            for offset in self.offsets:
                d.qpos[q:q + 3] = pos[i] + offset * rot[i, :, 2]
                d.qpos[q + 3:q + 7] = quat
                mj.mj_kinematics(m, d)
                mj.mj_collision(m, d)
                if self._object_penetration() > cfg.object_tolerance:
                    result[i] = int(Outcome.COLLIDED_OBJECT)
                    break
        return result

    def _object_penetration(self) -> float:
        d = self.data
        n = d.ncon
        if n == 0:
            return 0.0
        geoms = np.asarray(d.contact.geom[:n])
        pair = (self.gripper_geom[geoms[:, 0]] & self.object_geom[geoms[:, 1]]) | (
            self.gripper_geom[geoms[:, 1]] & self.object_geom[geoms[:, 0]])
        if not pair.any():
            return 0.0
        return float(max(0.0, -np.asarray(d.contact.dist[:n])[pair].min()))

    # ----------------------------------------------------------------- rollouts
    def _rollout(self, states: np.ndarray, mocap_pos: np.ndarray, mocap_quat: np.ndarray) -> np.ndarray:
        """States after each step, ``(B, S, nstate)``, from ``states`` ``(B, nstate)`` with the
        fingers closing and the gripper target following ``mocap_pos`` ``(B, S, 3)`` /
        ``mocap_quat`` ``(B, S, 4)``; a view of the runner's buffer, valid until the next call."""
        mj = self._mj
        b, s = mocap_pos.shape[:2]
        control = np.empty((b, s, self.model.nu + 7))
        control[:, :, :self.model.nu] = self.spec.closing_speed
        control[:, :, self.model.nu:self.model.nu + 3] = mocap_pos
        control[:, :, self.model.nu + 3:] = mocap_quat
        # one output buffer per runner, reused (the trajectories are the largest arrays here:
        # allocating them anew per call leaves the process's heap fragmented); callers copy
        # what they keep before the next rollout
        need = b * s * self.nstate
        if self._buffer.size < need:
            self._buffer = np.empty(need)
        out = self._buffer[:need].reshape(b, s, self.nstate)
        with _collected_warnings(self.warnings):
            # the solver's warm start is not part of the state: zero, so no trial depends on another
            mj.rollout.rollout(self.model, self.data, states, control, control_spec=self.control_spec,
                               nstep=s, initial_warmstart=np.zeros((b, self.model.nv)), state=out)
        return out

    def _unstable(self, trajectory: np.ndarray) -> np.ndarray:
        """``(B,)`` bool: a non-finite state or a velocity above the protocol's limits."""
        cfg = self.config
        finite = np.isfinite(trajectory).all(axis=(1, 2))
        bad = ~finite
        for dof in (self.object_dof, self.gripper_dof):
            at = self._qvel_at + dof
            linear = np.nan_to_num(np.square(trajectory[:, :, at:at + 3]).sum(-1), nan=np.inf)
            angular = np.nan_to_num(np.square(trajectory[:, :, at + 3:at + 6]).sum(-1), nan=np.inf)
            bad |= (linear.max(axis=1) > cfg.max_linear_velocity ** 2) | (angular.max(axis=1) > cfg.max_angular_velocity ** 2)
        return bad

    def _opening(self, state: np.ndarray) -> float:
        q = [state[self._qpos_at + f] for f in self.finger_qpos]
        return float(self.spec.max_opening - q[0] - q[1])

    def _object_in_gripper(self) -> np.ndarray:
        """``(3,)`` the object's centre of mass in the gripper frame (m), after :meth:`_load`."""
        com = np.asarray(self.data.xipos[self.object_body])
        return (invert_transform(self._body_pose(self.gripper_body)) @ np.append(com, 1.0))[:3]

    # ----------------------------------------------------------------- trials
    def run(self, grasps: Grasps) -> TrialResults:
        """Run one trial per grasp (world frame, MIDPOINT centres); see the module docstring.

        Grasps go through the rollouts in batches of :data:`BATCH` (the rollouts keep every
        step's state, so this bounds memory); outcomes do not depend on the batching.
        """
        if not isinstance(grasps, Grasps):
            raise InputError(f"simulate_seed: grasps must be a gpnet.grasp.Grasps, got {type(grasps).__name__}")
        if len(grasps) <= BATCH:
            return self._run_batch(grasps)
        return TrialResults.concatenate([self._run_batch(grasps[k:k + BATCH]) for k in range(0, len(grasps), BATCH)])

    def _run_batch(self, grasps: Grasps) -> TrialResults:
        cfg = self.config
        n = len(grasps)
        poses = gripper_poses(grasps, self.spec.centre_offset)
        outcome = self._approach(poses) if n else np.zeros(0, np.int8)
        contacts = np.full((n, 2, 3), np.nan)
        opening = np.full(n, np.nan)
        slip = np.full(n, np.nan)
        steps = np.zeros(n, np.int64)
        placed = np.flatnonzero(outcome == int(Outcome.SUCCESS))
        if len(placed) == 0:
            return TrialResults(outcome=outcome, contacts=contacts, opening=opening, slip=slip, steps=steps)

        # close: one batched rollout, the gripper target at the grasp pose
        quats = matrix_to_quaternion(poses[placed, :3, :3])
        starts = np.stack([self._place_state(poses[i, :3, 3], quat) for i, quat in zip(placed, quats)])
        s_close = self._closing_steps
        closing = self._rollout(starts, np.repeat(poses[placed, None, :3, 3], s_close, axis=1),
                                np.repeat(quats[:, None], s_close, axis=1))
        steps[placed] = s_close
        unstable = self._unstable(closing)
        lift_rows, held_at = [], []
        for row, i in enumerate(placed):
            if unstable[row]:
                outcome[i] = Outcome.UNSTABLE
                continue
            end = closing[row, -1]
            opening[i] = self._opening(end)
            self._load(end, (poses[i, :3, 3], quats[row]))
            points, forces = self._finger_contacts()
            if not (len(points[0]) and len(points[1])):
                outcome[i] = Outcome.UNTOUCHED
                continue
            contacts[i] = mean_contact_points(list(zip(points, forces)))
            moved = self._body_pose(self.object_body) @ self.object_start_inverse
            to_gripper = invert_transform(self._body_pose(self.gripper_body)) @ moved
            candidate = grasps.contacts[i] @ to_gripper[:3, :3].T + to_gripper[:3, 3]
            if contact_mismatch(candidate, opening[i], float(grasps.widths[i]), self.spec.pad_size,
                                cfg.contact_tolerance, cfg.width_tolerance):
                outcome[i] = Outcome.CONTACT_MISMATCH
                continue
            lift_rows.append(row)
            held_at.append(self._object_in_gripper())
        if not lift_rows:
            return TrialResults(outcome=outcome, contacts=contacts, opening=opening, slip=slip, steps=steps)

        # lift, shake, hold: batched rollouts along the protocol's trajectory, one per phase;
        # a trial whose object no finger touches any more after a phase is DROPPED there
        lifted = placed[lift_rows]
        paths = np.stack([shake_trajectory(poses[i], cfg, self.shake_direction) for i in lifted])  # (L, S, 4, 4)
        path_quats = matrix_to_quaternion(paths[:, :, :3, :3].reshape(-1, 3, 3)).reshape(paths.shape[0], paths.shape[1], 4)
        states = closing[lift_rows, -1]
        active = np.arange(len(lifted))  # rows of `lifted` still carried
        first = 0
        for last in self._phase_ends(paths.shape[1]):
            trajectory = self._rollout(states[active], paths[active, first:last, :3, 3], path_quats[active, first:last])
            steps[lifted[active]] += last - first
            unstable = self._unstable(trajectory)
            keep = []
            for k, row in enumerate(active):
                i = lifted[row]
                if unstable[k]:
                    outcome[i] = Outcome.UNSTABLE
                    continue
                states[row] = trajectory[k, -1]
                opening[i] = self._opening(states[row])
                self._load(states[row])
                touching = self._touching()
                final = last == paths.shape[1]
                if not any(touching) or (final and not all(touching)):
                    outcome[i] = Outcome.DROPPED
                elif final:
                    slip[i] = float(np.linalg.norm(self._object_in_gripper() - held_at[row]))
                    outcome[i] = Outcome.SUCCESS if slip[i] <= cfg.slip_tolerance else Outcome.SLIPPED
                else:
                    keep.append(row)
            active = np.asarray(keep, dtype=np.int64)
            first = last
            if len(active) == 0:
                break
        return TrialResults(outcome=outcome, contacts=contacts, opening=opening, slip=slip, steps=steps)


def simulate_seed_mujoco(prepared: Any, scene_pose, grasps: Grasps, gripper: GripperSpec,
                         config: SeedTrialConfig | None = None, seed: int | np.random.Generator = 0,
                         engine_config: MujocoModelConfig | None = None) -> TrialResults:
    """Annotate ``grasps`` by the seed protocol in MuJoCo (module docstring).

    Args:
        prepared: a prepared object (convex parts, mass, COM, inertia, frictions).
        scene_pose: ``(4, 4)`` world ← object pose on the plane ``z = 0``.
        grasps: ``N`` candidates in the world frame (MIDPOINT centres); their ``contacts`` and
            ``widths`` (NaN where unknown) are compared with the closed gripper.
        gripper: the gripper description.
        config: protocol parameters (defaults: :class:`SeedTrialConfig`).
        seed: seeds the horizontal shake direction (once per call).
        engine_config: MuJoCo modelling choices (defaults: :class:`~gpnet.sim.mjcf.MujocoModelConfig`).
    Returns:
        :class:`~gpnet.sim.outcomes.TrialResults` with ``N`` rows in grasp order.
    """
    return MujocoSeedRunner(prepared, scene_pose, gripper, config, seed, engine_config).run(grasps)

