"""The dataset factory's config: what defines a dataset's content (hashed, saved with it).

Execution choices that do not change content (jobs, backend, Ray address) live in
:class:`ExecutionOptions`, so a dataset made with 1 worker equals one made with 8 or on Ray.
"""

from __future__ import annotations

import dataclasses
import math

from gpnet.config import StageConfig, duration_text, require, require_positive
from gpnet.gripper import DEFAULT_GRIPPER
from gpnet.objects import ObjectConfig
from gpnet.render import RenderConfig, ViewConfig
from gpnet.sampling import SamplingConfig
from gpnet.sim import GpnetProtocolConfig, SeedTrialConfig, StablePoseConfig
from gpnet.sim.engines import DEFAULT_ENGINE, choice_problem, protocol_spec
from gpnet.sim.mjcf import MujocoModelConfig

BACKENDS = ("local", "ray")

# Upper bounds per object (the reference machine: 2 CPU cores, ~23 GB): every candidate is
# tried in physics (~0.02 s each there) and every view is held in memory until the object's
# file is written (gpnet.render.views.check_view_count).
MAX_SCENES = 100
MAX_CANDIDATES_PER_OBJECT = 1_000_000
TRIAL_SECONDS = 0.02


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
    gripper: str = DEFAULT_GRIPPER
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
        require(self.scenes_per_object <= MAX_SCENES, owner,
                f"scenes_per_object must be <= {MAX_SCENES}, got {self.scenes_per_object:,}")
        candidates = self.scenes_per_object * self.sampling.n_pairs * self.sampling.pitches
        if candidates > MAX_CANDIDATES_PER_OBJECT:
            from gpnet.sampling.config import sampling_estimate

            trials = duration_text(candidates * TRIAL_SECONDS)
            require(False, owner, f"{self.scenes_per_object} scenes x {self.sampling.n_pairs:,} pairs x "
                    f"{self.sampling.pitches} pitches = {candidates:,} candidates per object would need "
                    f"{sampling_estimate(self.sampling.n_pairs, self.sampling.pitches)} per scene and ~{trials} "
                    f"of physics trials (~{TRIAL_SECONDS} s each) per object; the limit is "
                    f"{MAX_CANDIDATES_PER_OBJECT:,} candidates per object")
        from gpnet.render.views import check_view_count

        check_view_count(self.scenes_per_object * self.views_per_scene, self.views,
                         f"{owner}: scenes_per_object x views_per_scene")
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
