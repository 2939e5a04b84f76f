"""Rendering: depth, RGB and instance masks under random views, and the point clouds the
network sees (seed: "rendering of depth (and RGB) images under random views"; method §3).

* :mod:`~gpnet.render.camera` — :class:`Intrinsics`, :class:`Camera` (OpenCV: +X right,
  +Y down, +Z forward; extrinsics world ← camera), conversions to/from OpenGL and Blender.
* :mod:`~gpnet.render.views` — :class:`ViewConfig`, :func:`sample_cameras` (seeded
  spherical cap around the object).
* :mod:`~gpnet.render.scene` — :class:`RenderScene` / :class:`SceneBody` (what to draw).
* :mod:`~gpnet.render.backends` — :func:`render_view` / :func:`render_views` → :class:`View`
  (depth in metres with 0 = no hit, RGB, mask with body index / −2 table / −1 background)
  with the renderer ``RenderConfig.backend`` names: :data:`RENDERERS` holds
  ``pybullet`` (:mod:`~gpnet.render.pybullet_renderer`, the default) and ``blender``
  (:mod:`~gpnet.render.blender_renderer`, Cycles in a separate Blender Python).
* :mod:`~gpnet.render.noise` — :class:`DepthNoise` (off by default).
* :mod:`~gpnet.render.pointcloud` — :func:`backproject`, :func:`object_points`,
  :func:`preprocess_cloud` (GPNet's crop, normalisation and FPS / random sampling).

pybullet is imported only when a view is rendered; Blender never loads into this process.
"""

from gpnet.render.camera import (
    Camera,
    Intrinsics,
    blender_to_opencv,
    look_at,
    opencv_to_blender,
    opencv_to_opengl,
    opengl_to_opencv,
)
from gpnet.render.backends import DEFAULT_RENDERER, RENDERERS, render_view, render_views, renderer_spec
from gpnet.render.config import BlenderConfig, RenderConfig
from gpnet.render.noise import DepthNoise, apply_depth_noise
from gpnet.render.pointcloud import (
    CloudConfig,
    backproject,
    backproject_image,
    denormalise_cloud,
    farthest_point_sampling,
    normalise_cloud,
    object_points,
    preprocess_cloud,
    preprocess_indices,
    random_sampling,
    workspace_mask,
)
from gpnet.render.pybullet_renderer import MASK_BACKGROUND, MASK_TABLE, View, depth_from_buffer
from gpnet.render.scene import RenderScene, SceneBody, scene_from_prepared
from gpnet.render.views import ViewConfig, sample_cameras

__all__ = [
    "Camera",
    "Intrinsics",
    "ViewConfig",
    "sample_cameras",
    "look_at",
    "opencv_to_opengl",
    "opengl_to_opencv",
    "opencv_to_blender",
    "blender_to_opencv",
    "RenderConfig",
    "BlenderConfig",
    "RENDERERS",
    "DEFAULT_RENDERER",
    "renderer_spec",
    "render_views",
    "RenderScene",
    "SceneBody",
    "scene_from_prepared",
    "render_view",
    "View",
    "MASK_BACKGROUND",
    "MASK_TABLE",
    "depth_from_buffer",
    "DepthNoise",
    "apply_depth_noise",
    "CloudConfig",
    "backproject",
    "backproject_image",
    "object_points",
    "workspace_mask",
    "normalise_cloud",
    "denormalise_cloud",
    "farthest_point_sampling",
    "random_sampling",
    "preprocess_indices",
    "preprocess_cloud",
]

# ``gpnet.render(object_dir, out, ...)`` is the library call of ``gpnet render``
# (:func:`gpnet.render.run.render_folder`): this package is callable (gpnet._callable).
from gpnet._callable import make_callable  # noqa: E402

make_callable(__name__, "gpnet.render.run:render_folder")
