"""Seeded sampling of camera views on a spherical cap around the object.

A view is parametrised by its distance ``r`` from the look-at point, its elevation
``φ`` above the table plane and its azimuth ``ψ`` about world +Z::

    eye = target' + r · (cos φ cos ψ, cos φ sin ψ, sin φ),   target' = target + jitter

``jitter`` is uniform in the cube ``[−j, j]³`` (``look_at_jitter``); the camera looks at
``target'`` with no roll (image up as close to world +Z as possible).  Distances are
uniform in ``[r_min, r_max]``; directions are uniform in *solid angle* over the cap
(``sin φ`` uniform) unless ``uniform_in="angle"``.

The defaults suit the GPNet workspace (objects of 0.06–0.15 m standing at the origin):
at 0.5–0.7 m from ``(0, 0, 0.05)`` a 640×480 camera with a 45° vertical field of view sees
all of any such object (every point of the cylinder of radius 0.106 m, the half-diagonal
of a 0.15 m square, and height 0.15 m) with a margin of >= 30 px, and elevations 25°–75°
keep the table visible and avoid grazing views.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from gpnet.config import StageConfig, duration_text, require, require_non_negative, require_positive, size_text
from gpnet.errors import InputError
from gpnet.render.camera import Camera, Intrinsics, look_at

# Upper bounds of what one render may ask (the reference machine: 2 CPU cores, ~23 GB).
# Measured there with pybullet's TinyRenderer: a view costs ~100 bytes per pixel while it
# is rendered (the renderer's buffers and the float conversions), ~11 bytes per pixel kept
# (depth, mask, RGB) and ~0.02 s + 0.35 us per pixel (0.11 s at 640 x 480).
MAX_SIDE = 8192
MAX_PIXELS = 4096 * 4096
MAX_VIEWS = 10_000
MAX_KEPT_BYTES = 4e9
RENDER_BYTES_PER_PIXEL = 100
KEPT_BYTES_PER_PIXEL = 11


def render_seconds(pixels: int) -> float:
    """Seconds one view of ``pixels`` pixels takes on the reference machine (estimate)."""
    return 0.02 + 0.35e-6 * pixels


def check_view_count(views: int, config: "ViewConfig | None" = None, owner: str = "views") -> None:
    """Refuse more than :data:`MAX_VIEWS` views, or views whose images (all held in memory
    until written) would take more than :data:`MAX_KEPT_BYTES`, with the estimate."""
    from gpnet.errors import ConfigError

    config = config or ViewConfig()
    if not isinstance(views, int) or isinstance(views, bool) or views < 1:
        raise ConfigError(f"{owner}: the number of views must be an integer >= 1, got {views!r}")
    pixels = config.width * config.height
    kept = views * pixels * KEPT_BYTES_PER_PIXEL
    if views > MAX_VIEWS or kept > MAX_KEPT_BYTES:
        raise ConfigError(f"{owner}: {views:,} views of {config.width} x {config.height} would need ~{size_text(kept)} of "
                          f"memory and ~{duration_text(views * render_seconds(pixels))}; the limit is {MAX_VIEWS:,} views "
                          f"and {size_text(MAX_KEPT_BYTES)} of images")


@dataclasses.dataclass(frozen=True)
class ViewConfig(StageConfig):
    """Camera intrinsics and the view distribution (metres, degrees)."""

    width: int = 640
    height: int = 480
    fov_y_deg: float = 45.0
    distance: tuple[float, float] = (0.5, 0.7)
    elevation_deg: tuple[float, float] = (25.0, 75.0)
    azimuth_deg: tuple[float, float] = (0.0, 360.0)
    look_at_jitter: float = 0.02
    uniform_in: str = "solid_angle"

    def validate(self) -> None:
        owner = "ViewConfig"
        for name in ("width", "height"):
            value = getattr(self, name)
            require(isinstance(value, int) and not isinstance(value, bool) and value >= 1, owner, f"{name} must be a positive integer, got {value!r}")
        pixels = self.width * self.height
        if max(self.width, self.height) > MAX_SIDE or pixels > MAX_PIXELS:
            require(False, owner, f"width x height = {self.width:,} x {self.height:,} = {pixels:,} pixels would need "
                    f"~{size_text(pixels * RENDER_BYTES_PER_PIXEL)} of memory and ~{duration_text(render_seconds(pixels))} per "
                    f"view; the limit is {MAX_PIXELS:,} pixels (e.g. 4096 x 4096) and {MAX_SIDE:,} per side")
        require_positive(owner, fov_y_deg=self.fov_y_deg)
        require(self.fov_y_deg < 180, owner, f"fov_y_deg must be < 180, got {self.fov_y_deg}")
        for name in ("distance", "elevation_deg", "azimuth_deg"):
            lo_hi = getattr(self, name)
            require(isinstance(lo_hi, (tuple, list)) and len(lo_hi) == 2, owner, f"{name} must be a (min, max) pair, got {lo_hi!r}")
            require(all(isinstance(v, (int, float)) and np.isfinite(v) for v in lo_hi), owner, f"{name} must be finite numbers, got {lo_hi!r}")
            require(lo_hi[0] <= lo_hi[1], owner, f"{name} min must be <= max, got {lo_hi!r}")
        require_positive(owner, distance_min=self.distance[0])
        lo, hi = self.elevation_deg
        # 90° exactly makes the no-roll look-at degenerate (view parallel to world up).
        require(-90 < lo and hi < 90, owner, f"elevation_deg must lie in (-90, 90), got {self.elevation_deg!r}")
        require(self.azimuth_deg[1] - self.azimuth_deg[0] <= 360, owner, "azimuth_deg must span at most 360 degrees")
        require_non_negative(owner, look_at_jitter=self.look_at_jitter)
        require(self.uniform_in in ("solid_angle", "angle"), owner, f"uniform_in must be 'solid_angle' or 'angle', got {self.uniform_in!r}")

    @property
    def intrinsics(self) -> Intrinsics:
        return Intrinsics.from_fov(self.width, self.height, self.fov_y_deg)


def sample_view_parameters(n: int, rng: np.random.Generator, config: ViewConfig) -> dict[str, np.ndarray]:
    """Draw ``n`` views: ``distance`` (m), ``elevation``/``azimuth`` (rad) ``(n,)`` and the
    look-at ``jitter`` ``(n, 3)`` (m).  Draw order is fixed, so a seed fixes the views."""
    r = rng.uniform(*config.distance, size=n)
    lo, hi = np.radians(config.elevation_deg)
    if config.uniform_in == "solid_angle":
        elev = np.arcsin(rng.uniform(np.sin(lo), np.sin(hi), size=n))
    else:
        elev = rng.uniform(lo, hi, size=n)
    azim = rng.uniform(*np.radians(config.azimuth_deg), size=n)
    jitter = rng.uniform(-config.look_at_jitter, config.look_at_jitter, size=(n, 3))
    return {"distance": r, "elevation": elev, "azimuth": azim, "jitter": jitter}


def eyes_from_parameters(targets: np.ndarray, distance, elevation, azimuth) -> np.ndarray:
    """Camera positions ``(n, 3)`` (m, world) on spheres around ``targets`` ``(n, 3)``."""
    dirs = np.stack([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.sin(elevation)], axis=1)
    return targets + np.asarray(distance)[:, None] * dirs


def sample_cameras(n: int, rng: np.random.Generator, config: ViewConfig | None = None, target=(0.0, 0.0, 0.05)) -> list[Camera]:
    """``n`` seeded cameras looking at ``target`` (m, world) from the cap of ``config``.

    Args:
        n: number of views (>= 0).
        rng: the only source of randomness.
        config: view distribution and intrinsics (default :class:`ViewConfig`).
        target: ``(3,)`` look-at point before jitter.
    """
    config = config or ViewConfig()
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise InputError(f"sample_cameras: n must be a non-negative integer, got {n!r}")
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"sample_cameras: rng must be a numpy Generator, got {type(rng).__name__}")
    target = np.asarray(target, dtype=np.float64)
    if target.shape != (3,) or not np.all(np.isfinite(target)):
        raise InputError(f"sample_cameras: target must be 3 finite numbers, got {target!r}")
    if n == 0:
        return []
    params = sample_view_parameters(int(n), rng, config)
    targets = target + params["jitter"]
    eyes = eyes_from_parameters(targets, params["distance"], params["elevation"], params["azimuth"])
    extrinsics = look_at(eyes, targets)
    intr = config.intrinsics
    return [Camera(intr, t) for t in extrinsics]
