"""The renderer registry: one interface, one entry per backend.

Every renderer is a function ``render(scene, cameras, config) -> [(depth, rgb, mask), ...]``
(one tuple per camera, in order) that draws a :class:`~gpnet.render.RenderScene` on the
table ``z = 0`` from :class:`~gpnet.render.Camera` s (OpenCV convention) with the outputs
of :class:`~gpnet.render.View`: ``depth`` ``(H, W)`` float32 camera-frame Z in metres with 0
where nothing was hit, ``rgb`` ``(H, W, 3)`` uint8 and ``mask`` ``(H, W)`` int32 (body index,
−2 table, −1 background); pixel ``(u, v)`` samples the ray through its centre.  Depth
noise (:class:`~gpnet.render.DepthNoise`) is applied here, after any backend.

A new backend is one module with such a function and one line in :data:`RENDERERS`.

=========== ================= =========================================================
name        ``config.backend`` what it is
=========== ================= =========================================================
``pybullet`` ``"tiny"``        pybullet's CPU TinyRenderer (default; in-process)
``blender``  ``"blender"``     Blender Cycles on the CPU in a separate Blender Python
                               (:mod:`gpnet.render.blender_renderer`; set-up there)
=========== ================= =========================================================

``RenderConfig.backend`` stores the second column (``"tiny"`` is the name it has always
stored for pybullet's renderer, so existing configs and dataset hashes are unchanged);
either column is accepted wherever a renderer is named.
"""

from __future__ import annotations

import dataclasses
import importlib
from typing import Callable, Sequence

import numpy as np

from gpnet.errors import InputError
from gpnet.render.camera import Camera
from gpnet.render.config import RenderConfig
from gpnet.render.noise import apply_depth_noise
from gpnet.render.pybullet_renderer import View
from gpnet.render.scene import RenderScene


@dataclasses.dataclass(frozen=True)
class RendererSpec:
    """A renderer backend: its user-facing ``name``, the ``config_name`` stored in
    ``RenderConfig.backend``, and ``module:function`` of its render function."""

    name: str
    config_name: str
    target: str
    description: str

    def load(self) -> Callable:
        module, function = self.target.split(":")
        return getattr(importlib.import_module(module), function)


RENDERERS: dict[str, RendererSpec] = {
    "pybullet": RendererSpec("pybullet", "tiny", "gpnet.render.pybullet_renderer:render_images",
                             "pybullet's CPU TinyRenderer, in process (default)"),
    "blender": RendererSpec("blender", "blender", "gpnet.render.blender_renderer:render_images",
                            "Blender Cycles on the CPU, in a Blender Python worker process"),
}
DEFAULT_RENDERER = "pybullet"


def renderer_names() -> tuple[str, ...]:
    return tuple(RENDERERS)


def renderer_spec(name: str) -> RendererSpec:
    """The spec named ``name`` (a registry name or a ``RenderConfig.backend`` value)."""
    for spec in RENDERERS.values():
        if name in (spec.name, spec.config_name):
            return spec
    raise InputError(f"unknown renderer {name!r} (choose from {', '.join(RENDERERS)})")


def check_renderer(name: str) -> None:
    """Fail now, with one :class:`~gpnet.errors.SetupError` line saying how to set it up, if
    the renderer ``name`` cannot run here (a backend module may define ``check_setup()``)."""
    module = importlib.import_module(renderer_spec(name).target.split(":")[0])
    check = getattr(module, "check_setup", None)
    if check is not None:
        check()


def render_views(scene: RenderScene, cameras: Sequence[Camera], config: RenderConfig | None = None,
                 rng: np.random.Generator | None = None) -> list[View]:
    """Render ``scene`` from each of ``cameras`` with ``config.backend`` (batched: the Blender
    backend renders them all in one worker call).

    ``rng`` drives the depth noise (applied view by view, in order) and is required only
    when ``config.noise.enabled``.
    """
    config = config or RenderConfig()
    if not isinstance(scene, RenderScene):
        raise InputError(f"render_views: scene must be a RenderScene, got {type(scene).__name__}")
    cameras = list(cameras)
    for camera in cameras:
        if not isinstance(camera, Camera):
            raise InputError(f"render_views: cameras must be Camera records, got {type(camera).__name__}")
    if config.noise.enabled and rng is None:
        raise InputError("render_views: depth noise is enabled but no rng was given")
    if not cameras:
        return []
    images = renderer_spec(config.backend).load()(scene, cameras, config)
    views = []
    for camera, (depth, rgb, mask) in zip(cameras, images):
        if config.noise.enabled:
            depth = apply_depth_noise(depth, config.noise, rng)
        views.append(View(depth=depth, rgb=rgb, mask=mask, camera=camera))
    return views


def render_view(scene: RenderScene, camera: Camera, config: RenderConfig | None = None,
                rng: np.random.Generator | None = None) -> View:
    """Render one view of ``scene`` from ``camera`` with ``config.backend`` (see :func:`render_views`)."""
    if not isinstance(camera, Camera):
        raise InputError(f"render_view: camera must be a Camera, got {type(camera).__name__}")
    return render_views(scene, [camera], config, rng)[0]
