"""Configs of the evaluation stage: rule-based matching, simulation, planners, benchmark.

All lengths in metres, angles in degrees (as a user types them), k in percent.
"""

from __future__ import annotations

import dataclasses
import math

from gpnet.config import StageConfig, require, require_non_negative, require_positive
from gpnet.evaluate.topk import RULE_TOP_K_RULE, SIM_TOP_K_RULE, TOP_K_RULES
from gpnet.sim.engines import DEFAULT_ENGINE, choice_problem

#: The seed's (and GPNet's public code's) top-k% levels.
DEFAULT_TOP_K = (10, 30, 50, 100)


def _check_top_k(owner: str, top_k: tuple) -> None:
    require(len(top_k) > 0, owner, "top_k_percent must not be empty")
    for k in top_k:
        ok = isinstance(k, (int, float)) and not isinstance(k, bool) and math.isfinite(k)
        require(ok and 0 < k <= 100, owner, f"top_k_percent values must lie in (0, 100], got {k!r}")
    require(list(top_k) == sorted(set(top_k)), owner, f"top_k_percent must be strictly increasing, got {top_k!r}")


def _check_top_k_rule(owner: str, rule: str) -> None:
    require(rule in TOP_K_RULES, owner, f"top_k_rule must be one of {', '.join(TOP_K_RULES)}, got {rule!r}")


@dataclasses.dataclass(frozen=True)
class RuleConfig(StageConfig):
    """Rule-based matching of predictions to ground-truth positives.

    A prediction matches a positive if their MIDPOINT centres are within
    ``centre_threshold`` (m) and their orientations within ``angle_threshold_deg``
    (symmetry-aware: the gripper's 180° twin about Z counts as the same grasp unless
    ``symmetric`` is false).  ``top_k_rule`` says how many predictions the top k % is
    (:mod:`gpnet.evaluate.topk`; default GPNet's rule-based evaluation's).
    ``chunk_elements`` bounds the size of one block of the prediction × positive distance
    matrices (memory, not results).
    """

    centre_threshold: float = 0.025
    angle_threshold_deg: float = 30.0
    symmetric: bool = True
    top_k_percent: tuple[float, ...] = DEFAULT_TOP_K
    chunk_elements: int = 4_000_000
    top_k_rule: str = RULE_TOP_K_RULE

    def validate(self) -> None:
        require_positive("RuleConfig", centre_threshold=self.centre_threshold,
                         angle_threshold_deg=self.angle_threshold_deg, chunk_elements=self.chunk_elements)
        require(self.angle_threshold_deg <= 180, "RuleConfig", "angle_threshold_deg must be <= 180")
        require(isinstance(self.symmetric, bool), "RuleConfig", "symmetric must be true or false")
        _check_top_k("RuleConfig", tuple(self.top_k_percent))
        _check_top_k_rule("RuleConfig", self.top_k_rule)


@dataclasses.dataclass(frozen=True)
class SimEvalConfig(StageConfig):
    """Simulation-based success@k%.

    ``protocol``: ``gpnet`` (GPNet's public simulator test, meshes used as they are) or
    ``seed`` (the seed's annotation protocol), run by ``engine`` (:data:`gpnet.sim.ENGINES`).
    ``max_grasps_per_object`` keeps only that many top-ranked predictions per object
    *before* the top-k% sets are formed (0 = all); the report states it, since it changes
    what "100 %" means.  ``top_k_rule`` says how many predictions the top k % is
    (:mod:`gpnet.evaluate.topk`; default the original GPNet simulator's).
    """

    protocol: str = "gpnet"
    top_k_percent: tuple[float, ...] = DEFAULT_TOP_K
    max_grasps_per_object: int = 0
    engine: str = DEFAULT_ENGINE
    top_k_rule: str = SIM_TOP_K_RULE

    def validate(self) -> None:
        problem = choice_problem(self.engine, self.protocol)
        require(problem is None, "SimEvalConfig", str(problem))
        _check_top_k_rule("SimEvalConfig", self.top_k_rule)
        require(isinstance(self.max_grasps_per_object, int), "SimEvalConfig", "max_grasps_per_object must be an integer")
        require_non_negative("SimEvalConfig", max_grasps_per_object=self.max_grasps_per_object)
        _check_top_k("SimEvalConfig", tuple(self.top_k_percent))


@dataclasses.dataclass(frozen=True)
class AntipodalPlannerConfig(StageConfig):
    """The GPD-like sample-then-score baseline on an observed point cloud.

    Normals: PCA over ``normal_neighbours`` nearest points, oriented towards the camera.
    Pairs: random point pairs ``(c1, c2)`` with width in ``[min_width, max_width]`` (None: the
    planner's gripper's ``max_opening``) whose connecting line lies inside both friction
    cones (half-angle ``arctan(friction)``) and
    whose midpoint is at least ``min_centre_height`` above the support plane; each pair gives
    ``pitches_per_pair`` grasps (pitch uniform in ``[0, π]``).  With ``collision_check``, a
    grasp is dropped when its open gripper (fingers at the maximum opening, and the palm),
    swept over the last ``approach_distance`` of the approach along −Z (the same check as
    ``gpnet predict``'s), reaches below ``table_clearance`` or contains an observed point; the first round draws
    ``oversample`` × the pairs ``n_grasps`` needs, later rounds follow the survival rate,
    for at most ``max_rounds`` rounds and ``max_pairs`` pairs in all (a view with no room for
    the hand gives few or no grasps, never an endless search).  Score: Ferrari–Canny of the pair (scored only for
    pairs with a surviving grasp), mass centre = the cloud's centroid.  Antipodal pairs are
    found among random point pairs, ``pair_batch`` at a time, ``max_pair_trials`` in all.
    """

    n_grasps: int = 10_000
    friction: float = 0.5
    min_width: float = 0.002
    max_width: float | None = None
    min_centre_height: float = 0.005
    pitches_per_pair: int = 10
    normal_neighbours: int = 16
    pair_batch: int = 200_000
    max_rounds: int = 20
    collision_check: bool = True
    table_clearance: float = 0.0
    approach_distance: float = 0.05
    oversample: float = 3.0
    max_pairs: int = 30_000
    max_pair_trials: int = 4_000_000

    def validate(self) -> None:
        require(isinstance(self.collision_check, bool), "AntipodalPlannerConfig", "collision_check must be true or false")
        require(isinstance(self.table_clearance, (int, float)) and math.isfinite(self.table_clearance),
                "AntipodalPlannerConfig", "table_clearance must be a finite number")
        require(isinstance(self.oversample, (int, float)) and self.oversample >= 1, "AntipodalPlannerConfig",
                f"oversample must be >= 1, got {self.oversample!r}")
        require_positive("AntipodalPlannerConfig", n_grasps=self.n_grasps, friction=self.friction,
                         pitches_per_pair=self.pitches_per_pair,
                         pair_batch=self.pair_batch, max_rounds=self.max_rounds, max_pairs=self.max_pairs,
                         max_pair_trials=self.max_pair_trials)
        require_non_negative("AntipodalPlannerConfig", min_width=self.min_width, min_centre_height=self.min_centre_height,
                             approach_distance=self.approach_distance)
        if self.max_width is not None:
            require_positive("AntipodalPlannerConfig", max_width=self.max_width)
            require(self.min_width < self.max_width, "AntipodalPlannerConfig", "min_width must be < max_width")
        require(isinstance(self.normal_neighbours, int) and self.normal_neighbours >= 3,
                "AntipodalPlannerConfig", f"normal_neighbours must be an integer >= 3, got {self.normal_neighbours!r}")


@dataclasses.dataclass(frozen=True)
class RandomPlannerConfig(StageConfig):
    """Random grasps: centres at observed points plus N(0, ``centre_noise``) per axis,
    rotations uniform on SO(3) turned to approach from the upper half-space, scores U(0, 1)."""

    n_grasps: int = 10_000
    centre_noise: float = 0.01

    def validate(self) -> None:
        require_positive("RandomPlannerConfig", n_grasps=self.n_grasps)
        require_non_negative("RandomPlannerConfig", centre_noise=self.centre_noise)


#: Most grasps a planner is asked for per observation (the seed's table 1 uses 10k).
MAX_BENCHMARK_GRASPS = 200_000
#: The planners :func:`gpnet.evaluate.planners.make_planner` makes, by name.
PLANNERS = ("gpnet", "graspnet6dof", "antipodal", "random")
#: The planners of the seed's table 1 (``gpnet benchmark-planners --table1``), in its order:
#: GPD-like, 6-DOF-GraspNet-style, GPNet.
TABLE1_PLANNERS = ("antipodal", "graspnet6dof", "gpnet")


@dataclasses.dataclass(frozen=True)
class BenchmarkConfig(StageConfig):
    """``gpnet benchmark-planners``: every planner on the same objects and views.

    ``n_grasps``: grasps each planner is asked for per observation (the seed's table 1
    uses 10k); ``seed``: the root seed of every planner's RNG (one child per observation).
    """

    planners: tuple[str, ...] = ("gpnet", "antipodal", "random")
    n_grasps: int = 10_000
    seed: int = 0
    rule: RuleConfig = dataclasses.field(default_factory=RuleConfig)

    def validate(self) -> None:
        require(len(self.planners) > 0, "BenchmarkConfig", "planners must not be empty")
        for name in self.planners:
            require(name in PLANNERS, "BenchmarkConfig", f"unknown planner {name!r} ({', '.join(PLANNERS)})")
        require(isinstance(self.n_grasps, int) and 0 < self.n_grasps <= MAX_BENCHMARK_GRASPS, "BenchmarkConfig",
                f"n_grasps must be an integer in 1..{MAX_BENCHMARK_GRASPS:,} (each planner's grasps are matched "
                f"against every ground-truth grasp), got {self.n_grasps!r}")
        require(isinstance(self.seed, int) and self.seed >= 0, "BenchmarkConfig", f"seed must be an integer >= 0, got {self.seed!r}")

    @classmethod
    def from_dict(cls, data):
        data = dict(data)
        if isinstance(data.get("rule"), dict):
            data["rule"] = RuleConfig.from_dict(data["rule"])
        return super().from_dict(data)
