"""A thin façade over one pybullet physics client: the plane, objects, state save/restore.

Every :class:`World` owns its own ``pybullet_utils.bullet_client.BulletClient`` (DIRECT
mode unless ``gui=True``), so several worlds live side by side in one process and nothing
touches pybullet's global default client.  One world per worker is meant to be reused
across trials: build it once (plane, object, gripper), :meth:`World.save` the start state,
and :meth:`World.restore` it before each trial instead of rebuilding.

Determinism: the world enables ``deterministicOverlappingPairs=1`` (pybullet's broad phase
otherwise orders contact pairs by memory address, which breaks bit-identical replays) and
uses a fixed time step; the same calls on the same start state give the same numbers.

Loading: URDFs load with their own inertia (``URDF_USE_INERTIA_FROM_FILE``; pybullet
otherwise substitutes a bounding-box inertia) and, by default, pybullet's SAT features
(``URDF_INITIALIZE_SAT_FEATURES``): convex–convex contacts then clip whole faces, so a flat
pad on a flat face gets a contact manifold across the overlap instead of one or two points
near an edge (and, measured on the seed protocol, steps faster).

Friction: Bullet combines two bodies' coefficients as ``f_a · f_b`` (lateral) and
``s_a · f_b + f_a · s_b`` (spinning and rolling).  The plane (and the bundled grippers'
links) therefore have lateral friction 1 and no spinning or rolling friction, so that an
object's own coefficients, set from its prepared values, are the effective ones.

Frames: poses are ``(4, 4)`` float64 world ← body transforms of the body's *URDF base link
frame* (for a prepared object: the object frame; for a gripper: the gripper frame of
:mod:`gpnet.grasp`).  pybullet itself reports the base's *inertial* frame; the conversion is
done here, once, per body.  The support plane is ``z = 0``, gravity along −Z.  Metres,
seconds, kilograms.

Quiet: pybullet's native code prints ``pybullet build time: ...`` (stderr) when the module
is first imported and ``argv[0]=`` (stdout) on every ``BulletClient`` connect; that flood
would drown ``gpnet generate``'s progress bars.  :func:`quiet_native_output` silences the
process's C-level stdout and stderr around such calls, and :func:`import_pybullet` and
:func:`direct_client` are the one place every gpnet module imports pybullet and opens a
DIRECT client through.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import math
import os
import sys
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from gpnet.errors import InputError, MeshError
from gpnet.grasp.frames import invert_transform, matrix_to_quaternion


@functools.lru_cache(maxsize=1)
def _native_fflush():
    """libc's ``fflush`` (None where the process's C symbols cannot be reached)."""
    try:
        return ctypes.CDLL(None).fflush
    except (OSError, AttributeError):  # unusual platforms: nothing to flush through
        return None


def _flush_native_stdio() -> None:
    """Flush every C stdio output buffer (text printed natively into a pipe waits there
    otherwise, and would come out after the file descriptors are restored)."""
    fflush = _native_fflush()
    if fflush is not None:
        fflush(None)


@contextlib.contextmanager
def quiet_native_output() -> Iterator[None]:
    """Send file descriptors 1 and 2 (C-level stdout and stderr) to ``/dev/null`` inside the
    block, for native libraries that print unasked (pybullet).

    Python exceptions raised inside still propagate (only their text written to the fds
    *inside* the block would be lost, and exceptions are printed after it unwinds); the
    descriptors are restored on every exit path.  Process-wide: other threads' output
    during the block is silenced too, so keep blocks short.  Where the descriptors cannot
    be duplicated (no fd 1/2), the block runs unsilenced.
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, ValueError, OSError):
            pass
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
    except OSError:
        yield
        return
    saved: list[tuple[int, int]] = []
    try:
        for fd in (1, 2):
            try:
                saved.append((fd, os.dup(fd)))
            except OSError:  # this descriptor is not open: nothing to silence
                continue
            os.dup2(devnull, fd)
        yield
    finally:
        _flush_native_stdio()
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)


def import_pybullet():
    """The ``pybullet`` module, imported without its native ``build time`` banner."""
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    with quiet_native_output():
        import pybullet
    return pybullet


def direct_client():
    """A new ``pybullet_utils.bullet_client.BulletClient`` in DIRECT mode, connected without
    pybullet's native ``argv[0]=`` line."""
    pybullet = import_pybullet()
    from pybullet_utils.bullet_client import BulletClient

    with quiet_native_output():
        return BulletClient(connection_mode=pybullet.DIRECT)


def raw_call(client, name: str):
    """``pybullet.<name>`` bound to ``client``'s physics server, without
    :class:`BulletClient`'s per-call attribute lookup (for calls made every step)."""
    return functools.partial(getattr(sys.modules["pybullet"], name), physicsClientId=client._client)


def pose_matrix(position, quaternion_xyzw) -> np.ndarray:
    """``(4, 4)`` transform from a position ``(3,)`` and a pybullet quaternion ``(x, y, z, w)``.

    The same numbers as :func:`gpnet.grasp.frames.quaternion_to_matrix` (normalise, then
    the same products in the same order), in plain float arithmetic: this runs after
    every physics step, where numpy's per-call overhead would cost more than the step.
    """
    x, y, z, w = (float(v) for v in quaternion_xyzw)
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if not (math.isfinite(norm) and norm >= 1e-9):
        raise InputError("quaternions: zero or non-finite quaternion")
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    px, py, pz = (float(v) for v in position)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w), px],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w), py],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y), pz],
        [0.0, 0.0, 0.0, 1.0],
    ])


def pose_tuple(matrix) -> tuple[list[float], list[float]]:
    """(position ``[3]``, pybullet quaternion ``[x, y, z, w]``) of a ``(4, 4)`` transform."""
    m = np.asarray(matrix, dtype=np.float64)
    w, x, y, z = matrix_to_quaternion(m[None, :3, :3])[0]
    return m[:3, 3].tolist(), [float(x), float(y), float(z), float(w)]


def pose_tuples(matrices) -> tuple[np.ndarray, np.ndarray]:
    """Batched :func:`pose_tuple`: positions ``(S, 3)`` and quaternions ``(S, 4)`` ``(x, y, z, w)``."""
    m = np.asarray(matrices, dtype=np.float64).reshape(-1, 4, 4)
    quaternions = matrix_to_quaternion(m[:, :3, :3]) if len(m) else np.zeros((0, 4))
    return m[:, :3, 3].copy(), quaternions[:, [1, 2, 3, 0]]


class World:
    """One pybullet world: a static plane at ``z = 0`` plus the bodies added to it.

    Args:
        seed: seeds :attr:`rng`, the world's own ``numpy.random.Generator`` for stochastic
            routines run in this world without a generator of their own (pybullet itself is
            deterministic).
        gui: open pybullet's GUI instead of DIRECT mode (for looking, not for workers).
        time_step: fixed physics step (s).
        solver_iterations: constraint-solver iterations per step.
        gravity: magnitude (m/s²) of gravity along −Z.
        plane_friction: lateral friction of the plane (1: the object's coefficient rules).
        erp: error-reduction parameter of joints, contacts and friction (the fraction of a
            position error corrected per step); ``None`` keeps pybullet's defaults.  A high
            value (0.8) keeps squeezed contacts from creeping into each other.
    """

    def __init__(self, seed: int = 0, gui: bool = False, time_step: float = 1.0 / 240.0,
                 solver_iterations: int = 50, gravity: float = 9.81, plane_friction: float = 1.0,
                 erp: float | None = None) -> None:
        pybullet = import_pybullet()

        if not (np.isfinite(time_step) and time_step > 0):
            raise InputError(f"World: time_step must be > 0, got {time_step!r}")
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.time_step = float(time_step)
        self.pb = pybullet
        if gui:
            from pybullet_utils.bullet_client import BulletClient

            self.client = BulletClient(connection_mode=pybullet.GUI)
        else:
            self.client = direct_client()
        self._step_simulation = raw_call(self.client, "stepSimulation")
        self._base_pose = raw_call(self.client, "getBasePositionAndOrientation")
        self.client.setPhysicsEngineParameter(
            fixedTimeStep=self.time_step, numSolverIterations=int(solver_iterations),
            deterministicOverlappingPairs=1)
        if erp is not None:
            self.client.setPhysicsEngineParameter(erp=float(erp), contactERP=float(erp), frictionERP=float(erp))
        self.client.setGravity(0.0, 0.0, -float(gravity))
        plane_shape = self.client.createCollisionShape(pybullet.GEOM_PLANE)
        self.plane = self.client.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=plane_shape)
        self.client.changeDynamics(self.plane, -1, lateralFriction=float(plane_friction),
                                   spinningFriction=0.0, rollingFriction=0.0)
        # base link <- inertial frame per body (pybullet reports the inertial frame)
        self._inertial: dict[int, np.ndarray] = {}
        self._inertial_inverse: dict[int, np.ndarray] = {}  # computed once: pose() runs every step
        self._states: list[int] = []
        self.steps_taken = 0

    # ----------------------------------------------------------------- bodies
    def add_object(self, prepared: Any, pose=None) -> int:
        """Load a prepared object (its ``urdf_path``) at ``pose`` (world ← object, default
        identity) with its inertia from the URDF and its friction coefficients; returns the
        pybullet body id."""
        path = Path(prepared.urdf_path)
        if not path.is_file():
            raise MeshError(f"object {getattr(prepared, 'object_id', path)}: URDF {path} not found")
        body = self.load_urdf(path, pose, use_fixed_base=False)
        self.client.changeDynamics(
            body, -1,
            lateralFriction=float(prepared.friction),
            spinningFriction=float(prepared.spinning_friction),
            rollingFriction=float(prepared.rolling_friction))
        return body

    def load_urdf(self, path: str | Path, pose=None, use_fixed_base: bool = False, sat_features: bool = True) -> int:
        """Load any URDF (inertia from the file; SAT contact features unless ``sat_features``
        is False) at ``pose`` of its base link frame; returns the body id."""
        flags = self.pb.URDF_USE_INERTIA_FROM_FILE | (self.pb.URDF_INITIALIZE_SAT_FEATURES if sat_features else 0)
        try:
            body = self.client.loadURDF(str(path), useFixedBase=use_fixed_base, flags=flags)
        except self.pb.error as exc:
            raise MeshError(f"{path}: pybullet cannot load this URDF ({exc})") from None
        info = self.client.getDynamicsInfo(body, -1)
        self._inertial[body] = pose_matrix(info[3], info[4])
        self._inertial_inverse[body] = invert_transform(self._inertial[body])
        if pose is not None:
            self.set_pose(body, pose)
        return body

    def inertial_offset(self, body: int) -> np.ndarray:
        """``(4, 4)`` base link ← inertial frame of ``body`` (identity for unknown bodies)."""
        return self._inertial.get(body, np.eye(4))

    def set_pose(self, body: int, pose, zero_velocity: bool = True) -> None:
        """Teleport ``body`` so that its base link frame is at ``pose`` (world ← link)."""
        pose = np.asarray(pose, dtype=np.float64)
        if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
            raise InputError(f"World.set_pose: expected a finite (4, 4) pose, got shape {pose.shape}")
        position, orientation = pose_tuple(pose @ self.inertial_offset(body))
        self.client.resetBasePositionAndOrientation(body, position, orientation)
        if zero_velocity:
            self.client.resetBaseVelocity(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])

    def pose(self, body: int) -> np.ndarray:
        """``(4, 4)`` world ← base link frame of ``body``."""
        position, orientation = self._base_pose(body)
        inverse = self._inertial_inverse.get(body)
        return pose_matrix(position, orientation) @ (invert_transform(np.eye(4)) if inverse is None else inverse)

    def velocity(self, body: int) -> tuple[np.ndarray, np.ndarray]:
        """Linear ``(3,)`` (m/s, of the centre of mass) and angular ``(3,)`` (rad/s) velocity."""
        linear, angular = self.client.getBaseVelocity(body)
        return np.asarray(linear), np.asarray(angular)

    # ----------------------------------------------------------------- queries
    def penetration(self, body_a: int, body_b: int, link_a: int | None = None) -> float:
        """Deepest penetration (m, >= 0) between two bodies now (no stepping): 0 when apart."""
        kwargs = {} if link_a is None else {"linkIndexA": link_a}
        points = self.client.getClosestPoints(body_a, body_b, distance=0.0, **kwargs)
        if not points:
            return 0.0
        return max(0.0, -min(p[8] for p in points))

    # ----------------------------------------------------------------- time and state
    def step(self, n: int = 1) -> None:
        """Advance the simulation by ``n`` fixed steps."""
        step = self._step_simulation
        for _ in range(int(n)):
            step()
        self.steps_taken += int(n)

    def save(self) -> int:
        """Snapshot positions, velocities and contact caches in memory; returns a state id."""
        state = self.client.saveState()
        self._states.append(state)
        return state

    def restore(self, state: int) -> None:
        """Return to a state from :meth:`save` (the same bodies must still exist). Motor
        commands and constraint targets are not part of a state: callers reset them."""
        self.client.restoreState(stateId=state)

    def close(self) -> None:
        """Disconnect the client (idempotent)."""
        if getattr(self, "client", None) is not None:
            try:
                for state in self._states:
                    self.client.removeState(state)
                self.client.disconnect()
            except self.pb.error:
                pass
            self.client = None  # type: ignore[assignment]

    def __enter__(self) -> "World":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:  # a worker's world dies with it; free the native client
        try:
            self.close()
        except Exception:
            pass
