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
from gpnet.sim.engines import DEFAULT_ENGINE, choice_problem, protocol_spec
from gpnet.sim.mjcf import MujocoModelConfig

BACKENDS = ("local", "ray")


@dataclasses.dataclass(frozen=True)
class GenerateConfig(StageConfig):
    """Content-defining settings of ``gpnet generate`` (defaults: ~10 min for 20 objects on 2 cores).

    Attributes:
        seed: master seed; each object's seed is derived from it and the object id alone.
        scenes_per_object: stable poses per object (scene configurations).
        views_per_scene: rendered views per scene.
        protocol: physics annotation protocol, ``seed`` (shake test) or ``gpnet``
            (:data:`gpnet.sim.PROTOCOLS`).
        engine: the physics engine that runs it (:data:`gpnet.sim.ENGINES`; ``mujoco``
            runs the seed protocol only).
        dedup_distance: clean-up centre threshold (m); dedup_angle_deg: orientation threshold (°).
        mujoco: the MuJoCo engine's modelling choices (used when ``engine == "mujoco"``).
    """

    seed: int = 0
    scenes_per_object: int = 2
    views_per_scene: int = 4
    protocol: str = "seed"
    engine: str = DEFAULT_ENGINE
    dedup_distance: float = 0.004
    dedup_angle_deg: float = 10.0
    gripper: str = "gpnet_box"
    object: ObjectConfig = ObjectConfig()
    stable: StablePoseConfig = StablePoseConfig()
    sampling: SamplingConfig = SamplingConfig(n_pairs=60, pitches=4)  # sized for a laptop
    seed_trial: SeedTrialConfig = SeedTrialConfig()
    gpnet_trial: GpnetProtocolConfig = GpnetProtocolConfig()
    mujoco: MujocoModelConfig = MujocoModelConfig()
    views: ViewConfig = ViewConfig(width=320, height=240)
    render: RenderConfig = RenderConfig()

    def validate(self) -> None:
        owner = "GenerateConfig"
        require(isinstance(self.seed, int) and self.seed >= 0, owner, f"seed must be an integer >= 0, got {self.seed!r}")
        for name in ("scenes_per_object", "views_per_scene"):
            value = getattr(self, name)
            require(isinstance(value, int) and value >= 1, owner, f"{name} must be an integer >= 1, got {value!r}")
        problem = choice_problem(self.engine, self.protocol)
        require(problem is None, owner, str(problem))
        require_positive(owner, dedup_distance=self.dedup_distance, dedup_angle_deg=self.dedup_angle_deg)
        require(self.dedup_angle_deg <= 180, owner, "dedup_angle_deg must be <= 180")

    @property
    def dedup_angle(self) -> float:
        return math.radians(self.dedup_angle_deg)

    def engine_config(self) -> StageConfig | None:
        """The chosen engine's own config (None for an engine without one)."""
        return self.mujoco if self.engine == "mujoco" else None

    def trial_config(self) -> StageConfig:
        """The chosen protocol's trial config (the field of that protocol's config type)."""
        wanted = protocol_spec(self.protocol).config_type
        return next(getattr(self, f.name) for f in dataclasses.fields(self) if isinstance(getattr(self, f.name), wanted))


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
