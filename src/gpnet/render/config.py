"""The render stage's config: renderer settings plus the (off by default) depth noise."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from gpnet.config import StageConfig, require, require_positive
from gpnet.errors import ConfigError
from gpnet.render.noise import DepthNoise

BACKENDS = ("tiny",)
TABLE_MODES = ("analytic", "mesh")


def _rgba(value: Any) -> bool:
    return isinstance(value, (tuple, list)) and len(value) == 4 and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and 0 <= v <= 1 for v in value
    )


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

    def validate(self) -> None:
        owner = "RenderConfig"
        require(self.backend in BACKENDS, owner, f"backend must be one of {', '.join(BACKENDS)}, got {self.backend!r}")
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

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "RenderConfig":
        if isinstance(data, dict) and isinstance(data.get("noise"), dict):
            data = {**data, "noise": DepthNoise.from_dict(data["noise"])}
        elif isinstance(data, dict) and "noise" in data and not isinstance(data["noise"], DepthNoise):
            raise ConfigError(f"RenderConfig: noise must be a mapping, got {type(data['noise']).__name__}")
        return super().from_dict(data)
