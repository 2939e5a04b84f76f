"""From depth images to the point clouds the network sees (method §3).

* :func:`backproject`: depth ``(H, W)`` → points of the valid pixels (depth > 0 and
  finite) in the camera or world frame, in row-major pixel order.
* :func:`object_points`: the object's cloud of a :class:`~gpnet.render.View`, by instance
  mask or, as GPNet does, by removing the table (world ``z > 0.002``).
* :func:`preprocess_cloud`: GPNet's network input — table removed (``z > 0.002``),
  cropped to ``x, y ∈ [−0.11, 0.11]``, ``z ≤ 0.22`` (bounds inclusive, as in the original
  code), optionally sampled to N points (farthest-point or random, seeded), and divided
  per axis by ``(0.11, 0.11, 0.22)``.  The workspace is centred on the object at the
  origin of the world (scene) frame.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from gpnet.config import StageConfig, require
from gpnet.errors import InputError
from gpnet.render.camera import Camera, Intrinsics

#: GPNet's table-removal threshold on world z (m).
TABLE_Z = 0.002
#: GPNet's workspace box (m, world frame) and per-axis normalisation.
WORKSPACE_MIN = (-0.11, -0.11, 0.0)
WORKSPACE_MAX = (0.11, 0.11, 0.22)
WORKSPACE_SCALE = (0.11, 0.11, 0.22)


# -- back-projection -----------------------------------------------------------------------
def _depth_image(depth, intrinsics: Intrinsics) -> np.ndarray:
    z = np.asarray(depth)
    if z.shape != intrinsics.shape:
        raise InputError(f"backproject: depth shape {z.shape} does not match the camera's {intrinsics.shape}")
    return z


def valid_depth(depth) -> np.ndarray:
    """``(H, W)`` bool: pixels with a return (finite depth > 0)."""
    z = np.asarray(depth)
    return np.isfinite(z) & (z > 0)


def backproject(depth, camera: Camera | Intrinsics, frame: str = "world", select=None) -> np.ndarray:
    """Back-project the valid pixels of a depth image.

    Args:
        depth: ``(H, W)`` camera-frame depth (m); 0, NaN or inf mean no return.
        camera: a :class:`Camera` (``frame`` ``"world"`` or ``"camera"``) or
            :class:`Intrinsics` (``frame="camera"`` only).
        frame: ``"world"`` or ``"camera"`` (OpenCV axes).
        select: optional ``(H, W)`` bool; only selected valid pixels are returned.
    Returns:
        ``(N, 3)`` float64 points (m) in row-major pixel order.
    """
    intr = camera.intrinsics if isinstance(camera, Camera) else camera
    if not isinstance(intr, Intrinsics):
        raise InputError(f"backproject: expected a Camera or Intrinsics, got {type(camera).__name__}")
    if frame not in ("world", "camera"):
        raise InputError(f"backproject: frame must be 'world' or 'camera', got {frame!r}")
    if frame == "world" and not isinstance(camera, Camera):
        raise InputError("backproject: frame='world' needs a Camera (extrinsics), not bare Intrinsics")
    z = _depth_image(depth, intr)
    keep = valid_depth(z)
    if select is not None:
        select = np.asarray(select, dtype=bool)
        if select.shape != z.shape:
            raise InputError(f"backproject: select shape {select.shape} does not match depth {z.shape}")
        keep &= select
    v, u = np.nonzero(keep)
    zk = z[v, u].astype(np.float64)[:, None]
    xn = (np.arange(intr.width) - intr.cx) / intr.fx
    yn = (np.arange(intr.height) - intr.cy) / intr.fy
    if frame == "camera":
        return np.concatenate([xn[u, None] * zk, yn[v, None] * zk, zk], axis=1)
    # World ray of pixel (u, v) with camera-z 1: R [xn_u, yn_v, 1] = col_u + row_v.
    rot, centre = camera.extrinsics[:3, :3], camera.extrinsics[:3, 3]
    cols = xn[:, None] * rot[:, 0]
    rows = yn[:, None] * rot[:, 1] + rot[:, 2]
    return centre + zk * (cols[u] + rows[v])


def backproject_image(depth, intrinsics: Intrinsics) -> np.ndarray:
    """Organised back-projection: ``(H, W, 3)`` camera-frame points (m); pixels with no
    return are NaN."""
    z = _depth_image(depth, intrinsics).astype(np.float64)
    z = np.where(valid_depth(z), z, np.nan)
    v, u = np.indices(z.shape, dtype=np.float64)
    return np.stack([(u - intrinsics.cx) * z / intrinsics.fx, (v - intrinsics.cy) * z / intrinsics.fy, z], axis=-1)


def object_points(view, body: int = 0, method: str = "mask", table_z: float = TABLE_Z) -> np.ndarray:
    """The object's points ``(N, 3)`` (m, world frame) seen in ``view``.

    ``method="mask"``: pixels whose instance mask is ``body`` (an index into the rendered
    scene's bodies).  ``method="table"``: every valid pixel whose world ``z > table_z`` (GPNet's
    table removal; the mask is not used).
    """
    if method == "mask":
        return backproject(view.depth, view.camera, "world", select=view.mask == body)
    if method == "table":
        pts = backproject(view.depth, view.camera, "world")
        return pts[pts[:, 2] > table_z]
    raise InputError(f"object_points: method must be 'mask' or 'table', got {method!r}")


# -- network preprocessing -----------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class CloudConfig(StageConfig):
    """Network-input preprocessing (metres, world frame)."""

    table_z: float = TABLE_Z
    workspace_min: tuple[float, float, float] = WORKSPACE_MIN
    workspace_max: tuple[float, float, float] = WORKSPACE_MAX
    scale: tuple[float, float, float] = WORKSPACE_SCALE
    n_points: int | None = None
    sampling: str = "fps"

    def validate(self) -> None:
        owner = "CloudConfig"
        for name in ("workspace_min", "workspace_max", "scale"):
            value = getattr(self, name)
            require(isinstance(value, (tuple, list)) and len(value) == 3 and all(isinstance(v, (int, float)) and np.isfinite(v) for v in value),
                    owner, f"{name} must be 3 finite numbers, got {value!r}")
        require(all(lo < hi for lo, hi in zip(self.workspace_min, self.workspace_max)), owner, "workspace_min must be < workspace_max on every axis")
        require(all(s > 0 for s in self.scale), owner, f"scale must be > 0 on every axis, got {self.scale!r}")
        require(isinstance(self.table_z, (int, float)) and np.isfinite(self.table_z), owner, f"table_z must be a finite number, got {self.table_z!r}")
        if self.n_points is not None:
            require(isinstance(self.n_points, int) and not isinstance(self.n_points, bool) and self.n_points >= 1, owner,
                    f"n_points must be a positive integer or null, got {self.n_points!r}")
        require(self.sampling in ("fps", "random"), owner, f"sampling must be 'fps' or 'random', got {self.sampling!r}")


def _cloud(points, name: str) -> np.ndarray:
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"{name}: expected points of shape (N, 3), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise InputError(f"{name}: points contain NaN or infinite values")
    return pts


def workspace_mask(points, config: CloudConfig | None = None) -> np.ndarray:
    """``(N,)`` bool: above the table (``z > table_z``) and inside the workspace box
    (bounds inclusive)."""
    config = config or CloudConfig()
    pts = _cloud(points, "workspace_mask")
    lo, hi = np.asarray(config.workspace_min), np.asarray(config.workspace_max)
    return (pts[:, 2] > config.table_z) & np.all((pts >= lo) & (pts <= hi), axis=1)


def normalise_cloud(points, scale=WORKSPACE_SCALE) -> np.ndarray:
    """Divide per axis by ``scale`` (GPNet: (0.11, 0.11, 0.22)); ``(N, 3)`` float64."""
    return _cloud(points, "normalise_cloud") / np.asarray(scale, dtype=np.float64)


def denormalise_cloud(points, scale=WORKSPACE_SCALE) -> np.ndarray:
    """Inverse of :func:`normalise_cloud`: back to metres."""
    return _cloud(points, "denormalise_cloud") * np.asarray(scale, dtype=np.float64)


def farthest_point_sampling(points, k: int, rng: np.random.Generator | None = None) -> np.ndarray:
    """Indices ``(k,)`` int64 of ``k`` farthest-point samples of ``points`` ``(N, 3)``.

    Starts at a point drawn from ``rng`` (index 0 without one); each next point maximises
    the Euclidean distance to the chosen set (first index on ties).  ``k > N`` returns all
    N in FPS order, then duplicates drawn from ``rng`` (with replacement).
    """
    pts = _cloud(points, "farthest_point_sampling")
    n = pts.shape[0]
    _check_count(k, n, "farthest_point_sampling")
    start = 0 if rng is None else int(rng.integers(n))
    import torch

    from gpnet.model.ops.farthest_point_sample import farthest_point_sample  # the one FPS (torch: on use)

    cloud = torch.from_numpy(np.ascontiguousarray(pts))[None]                 # float64, (1, N, 3)
    chosen = farthest_point_sample(cloud, min(k, n), torch.tensor([start]))[0].numpy()
    return _pad(chosen, k, n, rng)


def random_sampling(n: int, k: int, rng: np.random.Generator) -> np.ndarray:
    """Indices ``(k,)`` int64: a random subset of ``range(n)`` without replacement; for
    ``k > n`` all points (shuffled) then duplicates with replacement."""
    _check_count(k, n, "random_sampling")
    if not isinstance(rng, np.random.Generator):
        raise InputError("random_sampling: needs a numpy Generator")
    chosen = rng.permutation(n)[: min(k, n)].astype(np.int64)
    return _pad(chosen, k, n, rng)


def _check_count(k: int, n: int, name: str) -> None:
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise InputError(f"{name}: k must be a positive integer, got {k!r}")
    if n == 0:
        raise InputError(f"{name}: cannot sample from an empty cloud")


def _pad(chosen: np.ndarray, k: int, n: int, rng: np.random.Generator | None) -> np.ndarray:
    if k <= n:
        return chosen
    rng = rng if rng is not None else np.random.default_rng(0)
    return np.concatenate([chosen, rng.integers(n, size=k - n)])


def preprocess_indices(points, config: CloudConfig | None = None, rng: np.random.Generator | None = None) -> np.ndarray:
    """Indices into ``points`` ``(N, 3)`` (m, world) of the network input, in input order
    when no sampling is asked for (``config.n_points is None``), else in sampling order.

    Raises :class:`InputError` if no point survives the crop and sampling is asked for.
    """
    config = config or CloudConfig()
    pts = _cloud(points, "preprocess_cloud")
    kept = np.nonzero(workspace_mask(pts, config))[0]
    if config.n_points is None:
        return kept
    if kept.size == 0:
        raise InputError("preprocess_cloud: no point left inside the workspace to sample from")
    if config.sampling == "fps":
        local = farthest_point_sampling(pts[kept], config.n_points, rng)
    else:
        if rng is None:
            raise InputError("preprocess_cloud: random sampling needs a numpy Generator (rng)")
        local = random_sampling(kept.size, config.n_points, rng)
    return kept[local]


def preprocess_cloud(points, config: CloudConfig | None = None, rng: np.random.Generator | None = None) -> np.ndarray:
    """GPNet's network input from a world-frame cloud ``(N, 3)`` (m).

    Returns ``(M, 3)`` float32 in normalised workspace units (x/0.11, y/0.11, z/0.22 by
    default), ``M = config.n_points`` when set, else the number of points kept by the crop.
    """
    config = config or CloudConfig()
    pts = _cloud(points, "preprocess_cloud")
    idx = preprocess_indices(pts, config, rng)
    return normalise_cloud(pts[idx], config.scale).astype(np.float32)
