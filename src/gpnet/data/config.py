"""The dataset factory's config: what defines a dataset's content (hashed, saved with it).

Execution choices that do not change content (jobs, backend, Ray address) live in
:class:`ExecutionOptions`, so a dataset made with 1 worker equals one made with 8 or on Ray.
"""

from __future__ import annotations

import dataclasses
import math

from gpnet.config import StageConfig, require, require_positive
from gpnet.objects import ObjectConfig
from gpnet.render import RenderConfig, ViewConfig
from gpnet.sampling import SamplingConfig
from gpnet.sim import GpnetProtocolConfig, SeedTrialConfig, StablePoseConfig

PROTOCOLS = ("seed", "gpnet")
BACKENDS = ("local", "ray")


@dataclasses.dataclass(frozen=True)
class GenerateConfig(StageConfig):
    """Content-defining settings of ``gpnet generate`` (defaults: ~10 min for 20 objects on 2 cores).

    Attributes:
        seed: master seed; each object's seed is derived from it and the object id alone.
        scenes_per_object: stable poses per object (scene configurations).
        views_per_scene: rendered views per scene.
        protocol: physics annotation protocol, ``seed`` (shake test) or ``gpnet``.
        dedup_distance: clean-up centre threshold (m); dedup_angle_deg: orientation threshold (°).
    """

    seed: int = 0
    scenes_per_object: int = 2
    views_per_scene: int = 4
    protocol: str = "seed"
    dedup_distance: float = 0.004
    dedup_angle_deg: float = 10.0
    gripper: str = "gpnet_box"
    object: ObjectConfig = ObjectConfig()
    stable: StablePoseConfig = StablePoseConfig()
    sampling: SamplingConfig = SamplingConfig(n_pairs=60, pitches=4)  # sized for a laptop
    seed_trial: SeedTrialConfig = SeedTrialConfig()
    gpnet_trial: GpnetProtocolConfig = GpnetProtocolConfig()
    views: ViewConfig = ViewConfig(width=320, height=240)
    render: RenderConfig = RenderConfig()

    def validate(self) -> None:
        owner = "GenerateConfig"
        require(isinstance(self.seed, int) and self.seed >= 0, owner, f"seed must be an integer >= 0, got {self.seed!r}")
        for name in ("scenes_per_object", "views_per_scene"):
            value = getattr(self, name)
            require(isinstance(value, int) and value >= 1, owner, f"{name} must be an integer >= 1, got {value!r}")
        require(self.protocol in PROTOCOLS, owner, f"protocol must be one of {PROTOCOLS}, got {self.protocol!r}")
        require_positive(owner, dedup_distance=self.dedup_distance, dedup_angle_deg=self.dedup_angle_deg)
        require(self.dedup_angle_deg <= 180, owner, "dedup_angle_deg must be <= 180")

    @property
    def dedup_angle(self) -> float:
        return math.radians(self.dedup_angle_deg)


def preset(name: str) -> GenerateConfig:
    """Named presets: ``default`` (laptop) and ``paper`` (GPNet scale, ~100k candidates/object)."""
    base = GenerateConfig()
    if name == "default":
        return base
    if name == "paper":
        # GPNet: 22.6M grasps over 226 objects, i.e. ~100k candidates per object
        return base.replace(
            scenes_per_object=1,
            views_per_scene=25,
            sampling=base.sampling.replace(n_pairs=25_000, pitches=4),
        )
    raise ValueError(f"unknown preset {name!r} (default, paper)")


@dataclasses.dataclass(frozen=True)
class ExecutionOptions(StageConfig):
    """How to run (never changes the content): worker count and backend."""

    jobs: int = 1
    backend: str = "local"
    ray_address: str | None = None

    def validate(self) -> None:
        require(isinstance(self.jobs, int) and self.jobs >= 1, "ExecutionOptions", f"jobs must be >= 1, got {self.jobs!r}")
        require(self.backend in BACKENDS, "ExecutionOptions", f"backend must be one of {BACKENDS}, got {self.backend!r}")
