"""The pinhole camera model of gpnet: intrinsics and extrinsics as data, one convention.

Convention (OpenCV)
-------------------
* Camera frame: **+X right, +Y down, +Z forward** (along the optical axis).
* Extrinsics: the rigid transform **world ← camera** as a ``(4, 4)`` float64 matrix
  ``T_wc``: a point ``p_c`` in the camera frame is ``T_wc @ [p_c, 1]`` in the world frame
  (world: +Z up, the table is ``z = 0``; metres).
* Pixels: ``u`` is the column, ``v`` the row (row 0 at the top).  Integer pixel
  coordinates are pixel **centres** (OpenCV), so the image spans ``[-0.5, W - 0.5]`` ×
  ``[-0.5, H - 0.5]`` and a centred principal point is ``((W - 1) / 2, (H - 1) / 2)``.
  Projection: ``u = fx · X / Z + cx``, ``v = fy · Y / Z + cy``.
* Depth: the camera-frame ``Z`` of the surface point seen by a pixel (not the ray length).

Other conventions are reached only through the explicit conversions here:

* OpenGL camera frame: +X right, **+Y up, −Z forward**; ``T_wc_gl = T_wc_cv @ diag(1, −1, −1, 1)``.
  :meth:`Intrinsics.opengl_projection` builds the matching clip-space projection.
* Blender camera objects use the OpenGL axes (look along local −Z, +Y up), so the pose
  conversion is the same flip; Blender's lens model (focal length in mm, sensor width,
  ``sensor_fit='HORIZONTAL'``, ``shift_x``/``shift_y`` in units of the image width) is
  converted by :meth:`Intrinsics.to_blender` / :meth:`Intrinsics.from_blender`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from gpnet.errors import InputError
from gpnet.grasp.frames import invert_transform

#: OpenCV camera axes → OpenGL/Blender camera axes (and back: it is its own inverse).
CV_TO_GL = np.diag([1.0, -1.0, -1.0, 1.0])


def _finite_positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise InputError(f"Intrinsics: {name} must be a number, got {value!r}")
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"Intrinsics: {name} must be finite and > 0, got {value!r}")
    return value


def as_transform(matrix, name: str = "extrinsics") -> np.ndarray:
    """Validate a rigid transform: ``(4, 4)`` finite float64, orthonormal rotation, det +1,
    last row ``[0, 0, 0, 1]``; returns a read-only copy."""
    arr = np.array(matrix, dtype=np.float64)
    if arr.shape != (4, 4):
        raise InputError(f"{name}: expected a (4, 4) matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: contains NaN or infinite values")
    rot = arr[:3, :3]
    if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0:
        raise InputError(f"{name}: the rotation block is not a proper rotation")
    if not np.allclose(arr[3], [0.0, 0.0, 0.0, 1.0]):
        raise InputError(f"{name}: the last row must be [0, 0, 0, 1]")
    arr.setflags(write=False)
    return arr


@dataclasses.dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels (OpenCV convention, see the module docstring).

    ``fx, fy`` focal lengths (px); ``cx, cy`` principal point (px, pixel-centre
    coordinates); ``width, height`` image size (px).
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        for name in ("fx", "fy"):
            object.__setattr__(self, name, _finite_positive(name, getattr(self, name)))
        for name in ("cx", "cy"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) or not math.isfinite(value):
                raise InputError(f"Intrinsics: {name} must be a finite number, got {value!r}")
            object.__setattr__(self, name, float(value))
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise InputError(f"Intrinsics: {name} must be a positive integer, got {value!r}")
            object.__setattr__(self, name, int(value))

    # -- constructors ------------------------------------------------------------------
    @classmethod
    def from_fov(cls, width: int, height: int, fov_y_deg: float) -> "Intrinsics":
        """Square pixels, centred principal point, vertical field of view ``fov_y_deg``."""
        if not (0.0 < float(fov_y_deg) < 180.0):
            raise InputError(f"Intrinsics: fov_y_deg must be in (0, 180), got {fov_y_deg!r}")
        f = 0.5 * height / math.tan(math.radians(fov_y_deg) / 2.0)
        return cls(f, f, (width - 1) / 2.0, (height - 1) / 2.0, width, height)

    @classmethod
    def from_matrix(cls, k, width: int, height: int) -> "Intrinsics":
        """From a ``(3, 3)`` calibration matrix ``K`` (zero skew)."""
        k = np.asarray(k, dtype=np.float64)
        if k.shape != (3, 3):
            raise InputError(f"Intrinsics: K must be (3, 3), got shape {k.shape}")
        if abs(k[0, 1]) > 1e-9 or not np.allclose(k[2], [0, 0, 1]) or abs(k[1, 0]) > 1e-9:
            raise InputError("Intrinsics: K must have zero skew and last row [0, 0, 1]")
        return cls(k[0, 0], k[1, 1], k[0, 2], k[1, 2], width, height)

    # -- views -------------------------------------------------------------------------
    @property
    def matrix(self) -> np.ndarray:
        """The ``(3, 3)`` float64 calibration matrix ``K``."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def shape(self) -> tuple[int, int]:
        """Image shape ``(height, width)``."""
        return (self.height, self.width)

    @property
    def fov_y_deg(self) -> float:
        return math.degrees(2.0 * math.atan(0.5 * self.height / self.fy))

    def resized(self, width: int, height: int) -> "Intrinsics":
        """The same camera at another resolution (pixel edges scale, centres shift)."""
        sx, sy = width / self.width, height / self.height
        return Intrinsics(self.fx * sx, self.fy * sy, (self.cx + 0.5) * sx - 0.5, (self.cy + 0.5) * sy - 0.5, width, height)

    # -- OpenGL ------------------------------------------------------------------------
    def opengl_projection(self, near: float, far: float) -> np.ndarray:
        """The ``(4, 4)`` OpenGL projection (row-major math form) for OpenGL camera
        coordinates, with NDC y = +1 at image row 0's top edge and the pixel ``(u, v)``
        centred at NDC ``(2 (u + 0.5) / W − 1, 1 − 2 (v + 0.5) / H)``.

        pybullet wants ``P.T.ravel()`` (column-major).  The depth buffer value ``d`` of a
        point at camera depth ``z`` is ``(f + n) / (f − n) / 2 − f n / ((f − n) z) + 1/2``;
        :func:`depth_from_buffer` inverts it exactly.
        """
        near, far = float(near), float(far)
        if not (0 < near < far and math.isfinite(far)):
            raise InputError(f"opengl_projection: need 0 < near < far, got near={near}, far={far}")
        w, h = self.width, self.height
        p = np.zeros((4, 4))
        p[0, 0] = 2.0 * self.fx / w
        p[0, 2] = 1.0 - 2.0 * (self.cx + 0.5) / w
        p[1, 1] = 2.0 * self.fy / h
        p[1, 2] = 2.0 * (self.cy + 0.5) / h - 1.0
        p[2, 2] = -(far + near) / (far - near)
        p[2, 3] = -2.0 * far * near / (far - near)
        p[3, 2] = -1.0
        return p

    @classmethod
    def from_opengl_projection(cls, projection, width: int, height: int) -> "Intrinsics":
        """Invert :meth:`opengl_projection` (near/far are not part of the intrinsics)."""
        p = np.asarray(projection, dtype=np.float64)
        if p.shape != (4, 4):
            raise InputError(f"from_opengl_projection: expected (4, 4), got shape {p.shape}")
        fx = p[0, 0] * width / 2.0
        fy = p[1, 1] * height / 2.0
        cx = (1.0 - p[0, 2]) * width / 2.0 - 0.5
        cy = (p[1, 2] + 1.0) * height / 2.0 - 0.5
        return cls(fx, fy, cx, cy, width, height)

    # -- Blender -----------------------------------------------------------------------
    def to_blender(self, sensor_width_mm: float = 36.0) -> dict[str, Any]:
        """Blender camera-data settings reproducing these intrinsics.

        Assumes ``sensor_fit='HORIZONTAL'`` and square pixels (``pixel_aspect = 1``), so
        ``fx`` must equal ``fy``.  Blender's unshifted optical centre is the image centre
        ``((W − 1) / 2, (H − 1) / 2)`` in pixel-centre coordinates; shifts are in units of W.
        """
        sensor_width_mm = _finite_positive("sensor_width_mm", sensor_width_mm)
        if not math.isclose(self.fx, self.fy, rel_tol=1e-9):
            raise InputError(f"to_blender: needs square pixels (fx == fy), got fx={self.fx}, fy={self.fy}")
        return {
            "lens": self.fx * sensor_width_mm / self.width,
            "sensor_width": sensor_width_mm,
            "sensor_fit": "HORIZONTAL",
            "shift_x": -(self.cx - (self.width - 1) / 2.0) / self.width,
            "shift_y": (self.cy - (self.height - 1) / 2.0) / self.width,
            "resolution_x": self.width,
            "resolution_y": self.height,
        }

    @classmethod
    def from_blender(cls, settings: dict[str, Any]) -> "Intrinsics":
        """Invert :meth:`to_blender` (``sensor_fit`` must be ``'HORIZONTAL'``)."""
        try:
            if settings.get("sensor_fit", "HORIZONTAL") != "HORIZONTAL":
                raise InputError("from_blender: only sensor_fit='HORIZONTAL' is supported")
            w, h = int(settings["resolution_x"]), int(settings["resolution_y"])
            f = float(settings["lens"]) * w / float(settings["sensor_width"])
            cx = (w - 1) / 2.0 - float(settings.get("shift_x", 0.0)) * w
            cy = (h - 1) / 2.0 + float(settings.get("shift_y", 0.0)) * w
        except KeyError as exc:
            raise InputError(f"from_blender: missing setting {exc}") from None
        return cls(f, f, cx, cy, w, h)

    # -- dicts -------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Intrinsics":
        return cls(**_checked_keys(cls, data))


def _checked_keys(cls, data: dict[str, Any]) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise InputError(f"{cls.__name__}: expected a mapping, got {type(data).__name__}")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown, missing = sorted(set(data) - names), sorted(names - set(data))
    if unknown or missing:
        raise InputError(f"{cls.__name__}: unknown key(s) {unknown}, missing key(s) {missing}")
    return dict(data)


@dataclasses.dataclass(frozen=True, eq=False)
class Camera:
    """A camera: :class:`Intrinsics` plus ``extrinsics`` = world ← camera ``(4, 4)``
    float64 (OpenCV axes; read-only array)."""

    intrinsics: Intrinsics
    extrinsics: np.ndarray

    def __post_init__(self) -> None:
        if not isinstance(self.intrinsics, Intrinsics):
            raise InputError(f"Camera: intrinsics must be Intrinsics, got {type(self.intrinsics).__name__}")
        object.__setattr__(self, "extrinsics", as_transform(self.extrinsics, "Camera.extrinsics"))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Camera):
            return NotImplemented
        return self.intrinsics == other.intrinsics and np.array_equal(self.extrinsics, other.extrinsics)

    __hash__ = None  # type: ignore[assignment]  # holds an array

    # -- frames ------------------------------------------------------------------------
    @property
    def position(self) -> np.ndarray:
        """Optical centre ``(3,)`` in the world frame (m)."""
        return self.extrinsics[:3, 3].copy()

    @property
    def forward(self) -> np.ndarray:
        """Viewing direction (camera +Z) ``(3,)`` in the world frame."""
        return self.extrinsics[:3, 2].copy()

    @property
    def world_to_camera(self) -> np.ndarray:
        """camera ← world ``(4, 4)`` (the inverse of :attr:`extrinsics`)."""
        return invert_transform(self.extrinsics)

    def opengl_extrinsics(self) -> np.ndarray:
        """world ← camera with OpenGL axes (+Y up, −Z forward)."""
        return opencv_to_opengl(self.extrinsics)

    def opengl_view_matrix(self) -> np.ndarray:
        """The OpenGL view matrix (OpenGL camera ← world), row-major math form;
        pybullet wants ``V.T.ravel()``."""
        return invert_transform(self.opengl_extrinsics())

    def blender_matrix_world(self) -> np.ndarray:
        """Blender ``camera.matrix_world`` (world ← camera, OpenGL axes, unit scale)."""
        return opencv_to_blender(self.extrinsics)

    @classmethod
    def from_opengl(cls, intrinsics: Intrinsics, extrinsics_gl) -> "Camera":
        return cls(intrinsics, opengl_to_opencv(extrinsics_gl))

    @classmethod
    def from_blender(cls, settings: dict[str, Any], matrix_world) -> "Camera":
        return cls(Intrinsics.from_blender(settings), blender_to_opencv(matrix_world))

    # -- projection --------------------------------------------------------------------
    def project(self, points_world) -> tuple[np.ndarray, np.ndarray]:
        """Project world points ``(N, 3)`` (m) to pixels.

        Returns ``uv`` ``(N, 2)`` float64 (column, row; pixel-centre coordinates) and the
        camera depth ``z`` ``(N,)`` (m); points behind the camera get ``z <= 0`` and
        meaningless ``uv``.
        """
        pts = _points(points_world, "project")
        cam = transform_points(self.world_to_camera, pts)
        return project_camera_points(cam, self.intrinsics), cam[:, 2]

    def unproject(self, uv, depth) -> np.ndarray:
        """Pixels ``(N, 2)`` (u, v) at camera depths ``(N,)`` (m) → world points ``(N, 3)``."""
        cam = unproject_pixels(uv, depth, self.intrinsics)
        return transform_points(self.extrinsics, cam)

    # -- dicts -------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: intrinsics, extrinsics (world ← camera, OpenCV axes) as nested lists."""
        return {
            "convention": "opencv",
            "intrinsics": self.intrinsics.to_dict(),
            "extrinsics_world_from_camera": self.extrinsics.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Camera":
        if not isinstance(data, dict):
            raise InputError(f"Camera: expected a mapping, got {type(data).__name__}")
        if data.get("convention", "opencv") != "opencv":
            raise InputError(f"Camera: unsupported convention {data.get('convention')!r} (expected 'opencv')")
        try:
            return cls(Intrinsics.from_dict(data["intrinsics"]), np.asarray(data["extrinsics_world_from_camera"], dtype=np.float64))
        except KeyError as exc:
            raise InputError(f"Camera: missing key {exc}") from None


# -- pure array functions ------------------------------------------------------------------
def _points(points, name: str) -> np.ndarray:
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"{name}: expected points of shape (N, 3), got {arr.shape}")
    return arr


def transform_points(transform: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a ``(4, 4)`` rigid transform to ``(N, 3)`` points."""
    return points @ transform[:3, :3].T + transform[:3, 3]


def project_camera_points(points_cam: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """Camera-frame points ``(N, 3)`` → pixel coordinates ``(N, 2)`` (u, v)."""
    z = points_cam[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = intrinsics.fx * points_cam[:, 0] / z + intrinsics.cx
        v = intrinsics.fy * points_cam[:, 1] / z + intrinsics.cy
    return np.stack([u, v], axis=1)


def unproject_pixels(uv, depth, intrinsics: Intrinsics) -> np.ndarray:
    """Pixels ``(N, 2)`` (u, v) with camera depths ``(N,)`` (m) → camera-frame points ``(N, 3)``."""
    uv = np.asarray(uv, dtype=np.float64)
    z = np.asarray(depth, dtype=np.float64)
    if uv.ndim != 2 or uv.shape[1] != 2 or z.shape != (uv.shape[0],):
        raise InputError(f"unproject: expected uv (N, 2) and depth (N,), got {uv.shape} and {z.shape}")
    x = (uv[:, 0] - intrinsics.cx) / intrinsics.fx * z
    y = (uv[:, 1] - intrinsics.cy) / intrinsics.fy * z
    return np.stack([x, y, z], axis=1)


def opencv_to_opengl(extrinsics) -> np.ndarray:
    """world ← camera(OpenCV) → world ← camera(OpenGL): flip the camera's Y and Z axes."""
    return np.asarray(extrinsics, dtype=np.float64) @ CV_TO_GL


def opengl_to_opencv(extrinsics_gl) -> np.ndarray:
    """world ← camera(OpenGL) → world ← camera(OpenCV)."""
    return np.asarray(extrinsics_gl, dtype=np.float64) @ CV_TO_GL


def opencv_to_blender(extrinsics) -> np.ndarray:
    """Blender's camera ``matrix_world`` uses the OpenGL camera axes."""
    return opencv_to_opengl(extrinsics)


def blender_to_opencv(matrix_world) -> np.ndarray:
    """Blender camera ``matrix_world`` (unit scale assumed) → OpenCV extrinsics."""
    m = np.asarray(matrix_world, dtype=np.float64)
    if m.shape != (4, 4):
        raise InputError(f"blender_to_opencv: expected (4, 4), got shape {m.shape}")
    scale = np.linalg.norm(m[:3, :3], axis=0)
    if not np.allclose(scale, 1.0, atol=1e-6):
        raise InputError(f"blender_to_opencv: the camera matrix_world must have unit scale, got {scale}")
    return opengl_to_opencv(m)


def look_at(eyes, targets, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Batched OpenCV extrinsics (world ← camera) of cameras at ``eyes`` ``(N, 3)`` looking
    at ``targets`` ``(N, 3)``; image "up" (−Y) is as close to ``up`` as possible (no roll).

    Returns ``(N, 4, 4)`` float64.  Raises :class:`InputError` if a viewing direction is
    parallel to ``up`` or an eye coincides with its target.
    """
    eyes = np.atleast_2d(np.asarray(eyes, dtype=np.float64))
    targets = np.broadcast_to(np.asarray(targets, dtype=np.float64), eyes.shape)
    up = np.broadcast_to(np.asarray(up, dtype=np.float64), eyes.shape)
    z = targets - eyes
    zn = np.linalg.norm(z, axis=1, keepdims=True)
    if np.any(zn < 1e-12):
        raise InputError("look_at: an eye coincides with its target")
    z = z / zn
    x = np.cross(z, up)  # camera +X (right) = forward × up
    xn = np.linalg.norm(x, axis=1, keepdims=True)
    if np.any(xn < 1e-9):
        raise InputError("look_at: the viewing direction is parallel to the up vector")
    x = x / xn
    y = np.cross(z, x)  # +Y down
    out = np.zeros((eyes.shape[0], 4, 4))
    out[:, :3, 0], out[:, :3, 1], out[:, :3, 2], out[:, :3, 3] = x, y, z, eyes
    out[:, 3, 3] = 1.0
    return out
