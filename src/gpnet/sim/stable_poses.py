"""Stable poses: drop a prepared object on the plane and keep the pose it comes to rest in.

For each of ``n`` scenes (seed, appendix B: "drop the model from a random position and
orientation above a plane, save the scene configuration once it stands still"):

1. draw a uniformly random orientation (a normalised 4-D Gaussian quaternion), a horizontal
   position uniform in ``[−xy_range, xy_range]²`` and a drop height uniform in
   ``[drop_height_min, drop_height_max]`` for the object's lowest vertex above ``z = 0``;
2. restore the world's start state, teleport the object there at rest, and step;
3. the object is at rest once it touches the plane and its mean linear and angular
   velocities over the last ``rest_window`` seconds (and over the last half of it) are
   below ``linear_threshold`` (m/s) and ``angular_threshold`` (rad/s); if that does not
   happen within ``max_time`` seconds, :class:`StablePoseError` names the object;
4. ``rolling_friction`` (default 0.001) replaces the object's rolling friction during the
   drop: pybullet's rolling friction is a torque opposing any rolling; GPNet's 0.1 (and
   even 0.01) lets a box come to rest balanced on a corner or an edge, while 0 lets a
   cylinder on its side roll past the time cap; ``None`` keeps the object's value;
5. with ``recentre_xy`` the rest pose is shifted horizontally so that the object's
   axis-aligned bounding box is centred on ``x = y = 0`` (a horizontal shift does not
   change a rest pose on a plane; it keeps the object in the camera's crop).

All draws come from the one generator, in scene order, before any physics, so the same seed
gives the same poses (the physics itself is deterministic, see :mod:`gpnet.sim.world`).

Scene file (:func:`write_stable_poses` / :func:`read_stable_poses`): JSON with ``format``
(``"gpnet-scenes/1"``), ``object_id``, ``seed`` (an int, or null for a passed generator),
the ``config`` and ``poses``, an ``(n, 4, 4)`` list of world ← object matrices (float64
written in shortest round-trip form, so they read back bit-identically).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from gpnet.config import StageConfig, require, require_non_negative, require_positive
from gpnet.errors import FileFormatError, GpnetError, InputError
from gpnet.grasp.frames import quaternion_to_matrix
from gpnet.io import write_json
from gpnet.sim.world import World

SCENES_FORMAT = "gpnet-scenes/1"


class StablePoseError(GpnetError):
    """An object did not come to rest on the plane within the time cap."""


@dataclasses.dataclass(frozen=True)
class StablePoseConfig(StageConfig):
    """Parameters of the drop test (see the module docstring)."""

    drop_height_min: float = 0.02
    drop_height_max: float = 0.10
    xy_range: float = 0.03
    linear_threshold: float = 0.002
    angular_threshold: float = 0.02
    rest_window: float = 0.2
    max_time: float = 10.0
    time_step: float = 1.0 / 240.0
    solver_iterations: int = 50
    recentre_xy: bool = True
    rolling_friction: float | None = 0.001

    def validate(self) -> None:
        owner = "StablePoseConfig"
        require_non_negative(owner, drop_height_min=self.drop_height_min, xy_range=self.xy_range)
        require_positive(owner, linear_threshold=self.linear_threshold, angular_threshold=self.angular_threshold,
                         rest_window=self.rest_window, max_time=self.max_time, time_step=self.time_step)
        require(self.drop_height_max >= self.drop_height_min, owner,
                f"drop_height_max ({self.drop_height_max!r}) must be >= drop_height_min ({self.drop_height_min!r})")
        require(self.rest_window < self.max_time, owner, "rest_window must be shorter than max_time")
        if self.rolling_friction is not None:
            require_non_negative(owner, rolling_friction=self.rolling_friction)
        require(isinstance(self.solver_iterations, int) and self.solver_iterations > 0, owner,
                f"solver_iterations must be a positive integer, got {self.solver_iterations!r}")


def random_drop_poses(vertices: np.ndarray, n: int, rng: np.random.Generator,
                      config: StablePoseConfig) -> np.ndarray:
    """``(n, 4, 4)`` world ← object start poses: random orientation, horizontal position and
    the lowest of ``vertices`` ``(V, 3)`` (object frame, m) at a random height above ``z = 0``."""
    quaternions = rng.standard_normal((n, 4))
    rotations = quaternion_to_matrix(quaternions)
    xy = rng.uniform(-config.xy_range, config.xy_range, (n, 2))
    heights = rng.uniform(config.drop_height_min, config.drop_height_max, n)
    lowest = np.einsum("nij,vj->nvi", rotations, vertices)[:, :, 2].min(axis=1)
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = rotations
    poses[:, :2, 3] = xy
    poses[:, 2, 3] = heights - lowest
    return poses


def find_stable_poses(prepared: Any, n: int, seed: int | np.random.Generator = 0,
                      config: StablePoseConfig | None = None) -> np.ndarray:
    """``(n, 4, 4)`` float64 world ← object poses at rest on the plane ``z = 0``.

    Args:
        prepared: a prepared object (``object_id``, ``urdf_path``, frictions, ``mesh`` in the
            object frame; see :mod:`gpnet.objects`).
        n: number of scenes.
        seed: an int or a ``numpy.random.Generator``; the same seed gives the same poses.
        config: drop-test parameters.
    Raises:
        StablePoseError: an object still moves after ``config.max_time`` (names it).
    """
    config = config or StablePoseConfig()
    if not isinstance(n, (int, np.integer)) or n < 0:
        raise InputError(f"find_stable_poses: n must be a non-negative integer, got {n!r}")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    vertices = np.asarray(prepared.mesh.vertices, dtype=np.float64)
    starts = random_drop_poses(vertices, int(n), rng, config)
    out = np.empty((int(n), 4, 4))
    with World(seed=0, time_step=config.time_step, solver_iterations=config.solver_iterations) as world:
        body = world.add_object(prepared)
        if config.rolling_friction is not None:
            world.client.changeDynamics(body, -1, rollingFriction=float(config.rolling_friction))
        start_state = world.save()
        for i, start in enumerate(starts):
            world.restore(start_state)
            world.set_pose(body, start)
            out[i] = _settle(world, body, config, getattr(prepared, "object_id", "?"), i)
    if config.recentre_xy and n:
        out[:, :2, 3] -= _bbox_centres_xy(vertices, out)
    return out


def window_speeds(history: np.ndarray, seconds: float) -> tuple[float, float]:
    """Net linear (m/s) and angular (rad/s) speed between the first and last of ``history``
    ``(k, 4, 4)`` poses, ``seconds`` apart (the mean velocity over that window)."""
    return pose_change_speeds(history[0], history[-1], seconds)


def pose_change_speeds(first: np.ndarray, last: np.ndarray, seconds: float) -> tuple[float, float]:
    """:func:`window_speeds` between two ``(4, 4)`` poses ``seconds`` apart."""
    moved = float(np.linalg.norm(last[:3, 3] - first[:3, 3]))
    relative = last[:3, :3] @ first[:3, :3].T
    turned = float(np.arccos(np.clip((np.trace(relative) - 1.0) / 2.0, -1.0, 1.0)))
    return moved / seconds, turned / seconds


def _settle(world: World, body: int, config: StablePoseConfig, object_id: str, index: int) -> np.ndarray:
    """Step until ``body`` rests on the plane; its pose then (world ← object).

    Rest is judged on mean velocities over the window (net motion divided by time, over the
    whole window and over its second half), not on instantaneous ones: an object resting on
    several contacts chatters (the angular velocity of a resting 15 cm bar jitters up to
    ~0.08 rad/s while its pose changes by < 0.1 mm), and a mean over two spans also catches
    slow rocking.
    """
    window = max(2, int(round(config.rest_window / config.time_step)))
    half = window // 2
    history = np.empty((window + 1, 4, 4))
    for step in range(int(round(config.max_time / config.time_step))):
        world.step()
        pose = world.pose(body)
        if not np.all(np.isfinite(pose)):
            raise StablePoseError(f"object {object_id}: physics blew up while dropping scene {index}")
        history[step % (window + 1)] = pose
        if step < window:
            continue
        oldest = history[(step + 1) % (window + 1)]
        middle = history[(step - half) % (window + 1)]
        resting = True
        for start, span in ((oldest, window), (middle, half)):
            linear, angular = pose_change_speeds(start, pose, span * config.time_step)
            resting = linear < config.linear_threshold and angular < config.angular_threshold
            if not resting:  # the second span cannot change the verdict
                break
        if resting and world.client.getContactPoints(body, world.plane):
            return pose
    raise StablePoseError(
        f"object {object_id}: scene {index} not at rest after {config.max_time:g} s "
        f"(thresholds {config.linear_threshold:g} m/s, {config.angular_threshold:g} rad/s)")


def _bbox_centres_xy(vertices: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """``(n, 2)`` horizontal centres of the world-frame bounding boxes of posed vertices."""
    world = np.einsum("nij,vj->nvi", poses[:, :3, :3], vertices)[:, :, :2] + poses[:, None, :2, 3]
    return 0.5 * (world.min(axis=1) + world.max(axis=1))


def write_stable_poses(path: str | Path, object_id: str, poses: np.ndarray, config: StablePoseConfig,
                       seed: int | np.random.Generator | None) -> None:
    """Save an object's scene configurations (see the module docstring), atomically."""
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4) or not np.all(np.isfinite(poses)):
        raise InputError(f"write_stable_poses: poses must be a finite (n, 4, 4) array, got shape {poses.shape}")
    write_json(path, {"format": SCENES_FORMAT, "object_id": str(object_id),
                      "seed": int(seed) if isinstance(seed, (int, np.integer)) else None,
                      "config": config.to_dict(), "poses": poses.tolist()})


def read_stable_poses(path: str | Path) -> tuple[str, np.ndarray]:
    """``(object_id, poses (n, 4, 4) float64)`` from a scene file."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise FileFormatError(f"{path}: no such scene file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise FileFormatError(f"{path}: not a JSON scene file ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != SCENES_FORMAT:
        raise FileFormatError(f"{path}: not a {SCENES_FORMAT} scene file")
    try:
        poses = np.asarray(data["poses"], dtype=np.float64).reshape(-1, 4, 4)
        object_id = str(data["object_id"])
    except (KeyError, TypeError, ValueError) as exc:
        raise FileFormatError(f"{path}: invalid scene file ({type(exc).__name__}: {exc})") from None
    if not np.all(np.isfinite(poses)):
        raise FileFormatError(f"{path}: non-finite pose values")
    return object_id, poses
