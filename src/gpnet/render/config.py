"""The render stage's config: renderer settings plus the (off by default) depth noise."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from gpnet.config import StageConfig, require, require_non_negative, require_positive
from gpnet.errors import ConfigError
from gpnet.render.noise import DepthNoise

#: ``RenderConfig.backend`` values (the registry :data:`gpnet.render.backends.RENDERERS`
#: holds the renderers; ``"tiny"`` is pybullet's TinyRenderer, also accepted as ``"pybullet"``).
BACKENDS = ("tiny", "blender")
BACKEND_ALIASES = {"pybullet": "tiny"}
TABLE_MODES = ("analytic", "mesh")


def _rgba(value: Any) -> bool:
    return isinstance(value, (tuple, list)) and len(value) == 4 and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and 0 <= v <= 1 for v in value
    )


@dataclasses.dataclass(frozen=True)
class BlenderConfig(StageConfig):
    """Settings of the Blender backend (:mod:`gpnet.render.blender_renderer`; used only when
    ``RenderConfig.backend == "blender"``): Cycles on the CPU, path tracing with ``samples``
    samples per pixel, all through the pixel centre (so depth, mask and RGB agree, without
    anti-aliasing, as the pybullet backend), no denoising, ``seed`` the Cycles seed of every
    view.  Light: a sun along ``RenderConfig.light_direction`` (``sun_strength`` W/m²,
    ``sun_angle_deg`` angular diameter, soft shadows when ``shadows``) plus a uniform white
    sky of strength ``ambient``; ``max_bounces`` of indirect light.  Materials: Principled
    BSDFs of the config's colours with the given roughness.
    """

    samples: int = 8
    seed: int = 0
    max_bounces: int = 1
    sun_strength: float = 3.0
    sun_angle_deg: float = 5.0
    ambient: float = 0.35
    shadows: bool = True
    object_roughness: float = 0.5
    table_roughness: float = 0.8

    def validate(self) -> None:
        owner = "BlenderConfig"
        for name, low in (("samples", 1), ("seed", 0), ("max_bounces", 0)):
            value = getattr(self, name)
            require(isinstance(value, int) and not isinstance(value, bool) and value >= low, owner,
                    f"{name} must be an integer >= {low}, got {value!r}")
        require(self.samples <= 4096, owner, f"samples must be <= 4096, got {self.samples!r}")
        require(self.seed < 2**31, owner, f"seed must be < 2**31, got {self.seed!r}")
        require_non_negative(owner, sun_strength=self.sun_strength, ambient=self.ambient, sun_angle_deg=self.sun_angle_deg)
        require(self.sun_angle_deg <= 180, owner, f"sun_angle_deg must be <= 180, got {self.sun_angle_deg!r}")
        require(isinstance(self.shadows, bool), owner, "shadows must be true or false")
        for name in ("object_roughness", "table_roughness"):
            value = getattr(self, name)
            require(isinstance(value, (int, float)) and not isinstance(value, bool) and 0 <= value <= 1, owner,
                    f"{name} must be in [0, 1], got {value!r}")


@dataclasses.dataclass(frozen=True)
class RenderConfig(StageConfig):
    """How views are rendered.

    ``near``/``far`` are the clip distances (m) of the depth buffer; surfaces outside
    ``[near, far]`` are not seen.  The table is a ``2·table_half_extent`` square whose top
    face is the plane ``z = 0``.  ``table_mode="analytic"`` (default) ray-casts it per
    pixel and z-composites it with the rasterised bodies (exact depth, and ~5× faster: the
    TinyRenderer's cost grows with the pixels it fills, and the table fills most of them);
    ``"mesh"`` rasterises it as a thin box like any body.  ``light_direction`` points
    *towards* the light (world).

    ``backend`` names the renderer (:mod:`gpnet.render.backends`): ``"tiny"`` (pybullet's
    TinyRenderer, the default; ``"pybullet"`` is accepted and stored as ``"tiny"``) or
    ``"blender"`` (settings in ``blender``; ``table_mode``, ``shadow`` and
    ``max_cached_bodies`` are the pybullet backend's).  ``blender`` is left out of
    :meth:`to_dict` (and so of a dataset's config hash) while it is at its defaults and
    the backend is not Blender.
    """

    backend: str = "tiny"
    near: float = 0.05
    far: float = 3.0
    table: bool = True
    table_mode: str = "analytic"
    table_half_extent: float = 1.0
    table_rgba: tuple[float, float, float, float] = (0.55, 0.55, 0.55, 1.0)
    object_rgba: tuple[float, float, float, float] = (0.85, 0.55, 0.25, 1.0)
    light_direction: tuple[float, float, float] = (0.4, 0.3, 1.0)
    shadow: bool = False
    max_cached_bodies: int = 32
    noise: DepthNoise = dataclasses.field(default_factory=DepthNoise)
    blender: BlenderConfig = BlenderConfig()

    def validate(self) -> None:
        owner = "RenderConfig"
        if isinstance(self.backend, str) and self.backend in BACKEND_ALIASES:
            object.__setattr__(self, "backend", BACKEND_ALIASES[self.backend])
        require(isinstance(self.backend, str) and self.backend in BACKENDS, owner,
                f"backend must be one of {', '.join(BACKENDS)} (or pybullet = tiny), got {self.backend!r}")
        require_positive(owner, near=self.near, far=self.far, table_half_extent=self.table_half_extent)
        require(self.near < self.far, owner, f"near must be < far, got near={self.near}, far={self.far}")
        require(isinstance(self.table, bool) and isinstance(self.shadow, bool), owner, "table and shadow must be true or false")
        require(self.table_mode in TABLE_MODES, owner, f"table_mode must be one of {', '.join(TABLE_MODES)}, got {self.table_mode!r}")
        require(_rgba(self.table_rgba), owner, f"table_rgba must be 4 numbers in [0, 1], got {self.table_rgba!r}")
        require(_rgba(self.object_rgba), owner, f"object_rgba must be 4 numbers in [0, 1], got {self.object_rgba!r}")
        ld = self.light_direction
        require(isinstance(ld, (tuple, list)) and len(ld) == 3 and all(isinstance(v, (int, float)) for v in ld)
                and np.linalg.norm(ld) > 0, owner, f"light_direction must be a non-zero 3-vector, got {ld!r}")
        require(isinstance(self.max_cached_bodies, int) and self.max_cached_bodies >= 1, owner,
                f"max_cached_bodies must be a positive integer, got {self.max_cached_bodies!r}")
        require(isinstance(self.noise, DepthNoise), owner, f"noise must be a DepthNoise, got {type(self.noise).__name__}")

    @property
    def renderer(self) -> str:
        """The renderer's registry name (``"pybullet"`` or ``"blender"``)."""
        from gpnet.render.backends import renderer_spec

        return renderer_spec(self.backend).name

    def _omitted_fields(self) -> tuple[str, ...]:
        """``blender`` at its defaults changes nothing for the pybullet backend: keep it out of
        the dict (configs and dataset hashes from before the Blender backend stay the same)."""
        return ("blender",) if self.backend != "blender" and self.blender == BlenderConfig() else ()

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "RenderConfig":
        if isinstance(data, dict) and isinstance(data.get("noise"), dict):
            data = {**data, "noise": DepthNoise.from_dict(data["noise"])}
        elif isinstance(data, dict) and "noise" in data and not isinstance(data["noise"], DepthNoise):
            raise ConfigError(f"RenderConfig: noise must be a mapping, got {type(data['noise']).__name__}")
        if isinstance(data, dict) and isinstance(data.get("blender"), dict):
            data = {**data, "blender": BlenderConfig.from_dict(data["blender"])}
        return super().from_dict(data)
