"""pybullet's CPU TinyRenderer as the default renderer (no display, no GPU).

One renderer world (a DIRECT :class:`pybullet_utils.bullet_client.BulletClient`) lives per
process and is reused across views: each mesh file is loaded once and its body is moved to
the requested pose; bodies a view does not use are parked far outside every frustum (the
least recently used beyond ``max_cached_bodies`` are removed).  The table (plane ``z = 0``)
is by default ray-cast per pixel and z-composited with the rasterised bodies
(``RenderConfig.table_mode``).

Outputs of :func:`render_view` (a frozen :class:`View`):

* ``depth`` ``(H, W)`` float32: camera-frame Z (m, OpenCV), converted exactly from the
  non-linear depth buffer ``d`` with ``z = f n / (f − d (f − n))``; **0 where nothing was
  hit** (background), as real sensors report no return.
* ``rgb`` ``(H, W, 3)`` uint8.
* ``mask`` ``(H, W)`` int32: ``i >= 0`` is ``scene.bodies[i]``, :data:`MASK_TABLE` (−2) the
  table, :data:`MASK_BACKGROUND` (−1) nothing.
* ``camera``: the :class:`~gpnet.render.Camera` used.

Pixel ``(u, v)`` samples the ray through its centre (OpenCV pixel-centre coordinates, see
:mod:`gpnet.render.camera`).
"""

from __future__ import annotations

import collections
import dataclasses
import os
from typing import Any

import numpy as np

from gpnet.errors import InputError, MeshError
from gpnet.parallel import PerProcess
from gpnet.render.camera import Camera
from gpnet.render.config import RenderConfig
from gpnet.render.noise import apply_depth_noise
from gpnet.render.scene import RenderScene, SceneBody, read_mesh_arrays

MASK_BACKGROUND = -1
MASK_TABLE = -2
#: TinyRenderer samples output pixel (u, v) at OpenGL window coordinates (u, H - 1 - v)
#: (integer positions, not pixel centres); the projection it gets is built for intrinsics
#: whose principal point is moved by this (du, dv) so that pixel (u, v) sees the ray
#: through the OpenCV pixel centre (u, v).  Measured against ray casting (tests).
TINY_PRINCIPAL_POINT_SHIFT = (-0.5, 0.5)
#: Where unused cached bodies wait (m): far outside any frustum with far <= 1000 m.
_PARKED = (1.0e4, 1.0e4, -1.0e4)


def _readonly(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


@dataclasses.dataclass(frozen=True, eq=False)
class View:
    """One rendered view (arrays are read-only); see the module docstring for units.

    With depth noise enabled, ``mask`` stays the noise-free ground truth: pixels dropped
    by the noise model have ``depth == 0`` inside the mask (use :attr:`valid`).
    """

    depth: np.ndarray
    rgb: np.ndarray
    mask: np.ndarray
    camera: Camera

    def __post_init__(self) -> None:
        h, w = self.camera.intrinsics.shape
        checks = ((self.depth, (h, w), np.float32, "depth"), (self.rgb, (h, w, 3), np.uint8, "rgb"), (self.mask, (h, w), np.int32, "mask"))
        for arr, shape, dtype, name in checks:
            if not isinstance(arr, np.ndarray) or arr.shape != shape or arr.dtype != dtype:
                got = (getattr(arr, "shape", None), getattr(arr, "dtype", None))
                raise InputError(f"View: {name} must be {dtype.__name__} of shape {shape}, got {got}")
            arr.setflags(write=False)

    @property
    def valid(self) -> np.ndarray:
        """``(H, W)`` bool: pixels with a depth return."""
        return self.depth > 0


def depth_from_buffer(buffer, near: float, far: float) -> np.ndarray:
    """Exact inverse of the OpenGL depth mapping: buffer ``d ∈ [0, 1]`` → camera depth (m),
    float64 (computed in float64 to keep the float32 buffer's full precision)."""
    d = np.asarray(buffer, dtype=np.float64)
    return far * near / (far - (far - near) * d)


def plane_depth(camera: Camera, half_extent: float, near: float, far: float) -> np.ndarray:
    """``(H, W)`` float64 camera depth (m) of the table square ``|x|, |y| <= half_extent``
    on ``z = 0`` through each pixel centre; ``inf`` where the ray misses it or the hit lies
    outside ``[near, far]``."""
    intr = camera.intrinsics
    rot, centre = camera.extrinsics[:3, :3], camera.extrinsics[:3, 3]
    xn = (np.arange(intr.width) - intr.cx) / intr.fx
    yn = (np.arange(intr.height) - intr.cy) / intr.fy
    # World direction of pixel (u, v) with camera-z 1, split into column and row terms.
    cols = xn[:, None] * rot[:, 0]
    rows = yn[:, None] * rot[:, 1] + rot[:, 2]
    dz = rows[:, None, 2] + cols[None, :, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -centre[2] / dz  # the camera depth, as the direction's camera-z is 1
    x = centre[0] + t * (rows[:, None, 0] + cols[None, :, 0])
    y = centre[1] + t * (rows[:, None, 1] + cols[None, :, 1])
    ok = (t >= near) & (t <= far) & (np.abs(x) <= half_extent) & (np.abs(y) <= half_extent)
    return np.where(ok, t, np.inf)


def table_colour(config: RenderConfig) -> np.ndarray:
    """``(3,)`` uint8 Lambert-shaded table colour (the TinyRenderer's default ambient 0.6
    and diffuse 0.35 coefficients; the table normal is +Z)."""
    light = np.asarray(config.light_direction, dtype=np.float64)
    cos = max(light[2] / np.linalg.norm(light), 0.0)
    shade = 0.6 + 0.35 * cos
    return np.clip(np.round(np.asarray(config.table_rgba[:3]) * shade * 255), 0, 255).astype(np.uint8)


def _quaternion_xyzw(rotation: np.ndarray) -> list[float]:
    """Rotation matrix → pybullet's (x, y, z, w) quaternion."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(rotation).as_quat().tolist()


def _pose_matrix(position, quat_xyzw) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    t = np.eye(4)
    t[:3, :3] = Rotation.from_quat(quat_xyzw).as_matrix()
    t[:3, 3] = position
    return t


class TinyRendererWorld:
    """A DIRECT pybullet world that draws :class:`RenderScene` s with the TinyRenderer."""

    def __init__(self) -> None:
        from gpnet.sim.world import direct_client, import_pybullet

        self._pb = import_pybullet()
        self.client = direct_client()
        self._bodies: collections.OrderedDict[tuple, dict[str, Any]] = collections.OrderedDict()
        self._table: tuple[float, tuple, int] | None = None  # (half extent, rgba, uid)

    # -- bodies --------------------------------------------------------------------------
    def _table_uid(self, config: RenderConfig) -> int | None:
        """The rasterised table body (``table_mode="mesh"``), else ``None`` (removed)."""
        key = (config.table_half_extent, tuple(config.table_rgba))
        wanted = config.table and config.table_mode == "mesh"
        if wanted and self._table is not None and self._table[:2] == key:
            return self._table[2]
        if self._table is not None:
            self.client.removeBody(self._table[2])
            self._table = None
        if not wanted:
            return None
        thickness = 0.01
        half = config.table_half_extent
        vis = self.client.createVisualShape(self._pb.GEOM_BOX, halfExtents=[half, half, thickness / 2], rgbaColor=list(config.table_rgba))
        uid = self.client.createMultiBody(baseMass=0, baseVisualShapeIndex=vis, basePosition=[0, 0, -thickness / 2])
        self._table = (half, tuple(config.table_rgba), uid)
        return uid

    def _load(self, body: SceneBody, rgba) -> dict[str, Any]:
        path = str(body.path)
        try:
            if body.is_urdf:
                uid = self.client.loadURDF(path, useFixedBase=True)
                # pybullet poses a URDF base by its inertial frame; keep link ← inertial.
                info = self.client.getDynamicsInfo(uid, -1)
                link_from_inertial = _pose_matrix(info[3], info[4])
                if rgba is not None:
                    for link in range(-1, self.client.getNumJoints(uid)):
                        self.client.changeVisualShape(uid, link, rgbaColor=list(rgba))
            else:
                read_mesh_arrays(body.path)  # pybullet silently draws nothing for an unreadable mesh
                vis = self.client.createVisualShape(self._pb.GEOM_MESH, fileName=path, rgbaColor=list(rgba))
                if vis < 0:
                    raise MeshError(f"pybullet could not load the mesh {path}")
                uid = self.client.createMultiBody(baseMass=0, baseVisualShapeIndex=vis, basePosition=list(_PARKED))
                link_from_inertial = np.eye(4)
        except self._pb.error as exc:
            raise MeshError(f"pybullet could not load {path}: {exc}") from None
        return {"uid": uid, "link_from_inertial": link_from_inertial}

    def _place(self, scene: RenderScene, config: RenderConfig) -> dict[int, int]:
        """Pose every scene body; return pybullet uid → mask value."""
        labels: dict[int, int] = {}
        table = self._table_uid(config)
        if table is not None:
            labels[table] = MASK_TABLE
        used: set[tuple] = set()
        counts: collections.Counter = collections.Counter()
        for index, body in enumerate(scene.bodies):
            rgba = body.rgba if body.rgba is not None else (None if body.is_urdf else tuple(config.object_rgba))
            stat = os.stat(body.path)
            base = (str(body.path), stat.st_mtime_ns, stat.st_size, rgba)
            key = base + (counts[base],)  # the k-th copy of the same file in one scene
            counts[base] += 1
            entry = self._bodies.get(key)
            if entry is None:
                entry = self._load(body, rgba)
                self._bodies[key] = entry
            self._bodies.move_to_end(key)
            world_from_inertial = body.pose @ entry["link_from_inertial"]
            self.client.resetBasePositionAndOrientation(entry["uid"], world_from_inertial[:3, 3].tolist(), _quaternion_xyzw(world_from_inertial[:3, :3]))
            labels[entry["uid"]] = index
            used.add(key)
        for key, entry in list(self._bodies.items()):
            if key in used:
                continue
            if len(self._bodies) > config.max_cached_bodies:
                self.client.removeBody(entry["uid"])
                del self._bodies[key]
            else:
                self.client.resetBasePositionAndOrientation(entry["uid"], list(_PARKED), [0, 0, 0, 1])
        return labels

    # -- rendering -----------------------------------------------------------------------
    def render(self, scene: RenderScene, camera: Camera, config: RenderConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(depth float32 (m, 0 = no hit), rgb uint8, mask int32)`` of one view."""
        labels = self._place(scene, config)
        intr = camera.intrinsics
        view = camera.opengl_view_matrix().T.ravel().tolist()
        du, dv = TINY_PRINCIPAL_POINT_SHIFT
        sampled = dataclasses.replace(intr, cx=intr.cx + du, cy=intr.cy + dv)
        proj = sampled.opengl_projection(config.near, config.far).T.ravel().tolist()
        _, _, rgba, buffer, seg = self.client.getCameraImage(
            intr.width, intr.height, view, proj,
            lightDirection=list(config.light_direction), shadow=int(config.shadow),
            renderer=self._pb.ER_TINY_RENDERER,
        )
        seg = np.asarray(seg, dtype=np.int64).reshape(intr.height, intr.width)
        buffer = np.asarray(buffer, dtype=np.float32).reshape(intr.height, intr.width)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(intr.height, intr.width, 4)[..., :3].copy()
        lut_keys = np.array([-1] + list(labels), dtype=np.int64)
        lut_vals = np.array([MASK_BACKGROUND] + list(labels.values()), dtype=np.int32)
        # pybullet uid (−1 = nothing) → mask label, as a lookup table indexed by uid + 1.
        lut = np.full(int(max(lut_keys.max(), seg.max())) + 2, MASK_BACKGROUND, dtype=np.int32)
        lut[lut_keys + 1] = lut_vals
        mask = lut[seg + 1]
        hit = mask != MASK_BACKGROUND
        depth = np.where(hit, depth_from_buffer(buffer, config.near, config.far), 0.0)
        if config.table and config.table_mode == "analytic":
            table_depth = plane_depth(camera, config.table_half_extent, config.near, config.far)
            table_shows = np.isfinite(table_depth) & (~hit | (table_depth < depth))
            depth = np.where(table_shows, table_depth, depth)
            mask[table_shows] = MASK_TABLE
            rgb[table_shows] = table_colour(config)
        return depth.astype(np.float32), rgb, mask

    def close(self) -> None:
        self.client.disconnect()


# closed at exit, before interpreter teardown: BulletClient.__del__ fails once pybullet is gone
_WORLDS: PerProcess[TinyRendererWorld] = PerProcess(TinyRendererWorld)


def renderer_world() -> TinyRendererWorld:
    """This process's renderer world (created on first use; forked children get their own)."""
    return _WORLDS.get()


def render_view(scene: RenderScene, camera: Camera, config: RenderConfig | None = None, rng: np.random.Generator | None = None) -> View:
    """Render ``scene`` (bodies on the table ``z = 0``) from ``camera``.

    ``rng`` drives the depth noise and is required only when ``config.noise.enabled``.
    """
    config = config or RenderConfig()
    if not isinstance(scene, RenderScene):
        raise InputError(f"render_view: scene must be a RenderScene, got {type(scene).__name__}")
    if not isinstance(camera, Camera):
        raise InputError(f"render_view: camera must be a Camera, got {type(camera).__name__}")
    depth, rgb, mask = renderer_world().render(scene, camera, config)
    if config.noise.enabled:
        if rng is None:
            raise InputError("render_view: depth noise is enabled but no rng was given")
        depth = apply_depth_noise(depth, config.noise, rng)
    return View(depth=depth, rgb=rgb, mask=mask, camera=camera)


def render_images(scene: RenderScene, cameras, config: RenderConfig) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The renderer-registry entry (:mod:`gpnet.render.backends`): ``(depth, rgb, mask)`` per camera."""
    world = renderer_world()
    return [world.render(scene, camera, config) for camera in cameras]
