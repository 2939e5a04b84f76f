"""Grasp planners behind one interface: ``plan(observation) -> (Grasps, timing)``.

* :class:`GpnetPlanner`: the Grasp Proposal Network (``gpnet.model.inference.predict``).
* ``graspnet6dof``: a 6-DOF-GraspNet-style planner (a conditional VAE samples grasps, an
  evaluator scores them, gradient steps refine them;
  :class:`gpnet.model.graspnet6dof.planner.GraspNet6DofPlanner`).
* :class:`AntipodalPlanner`: a sample-then-score baseline in the spirit of GPD — antipodal
  contact pairs on the *observed* point cloud (normals estimated from the cloud), each
  expanded over pitches, hand poses whose open gripper hits the table or the observed cloud
  dropped (GPD's collision check), the rest ranked by the Ferrari–Canny score; no learning.
* :class:`RandomPlanner`: random poses near observed points, random scores.

Every planner returns grasps in the observation's world frame (MIDPOINT centres), best
first, and a timing dict of wall-clock seconds (``total_s`` always; stage times where the
planner has stages).  Model, scorer and clock are injected, so tests use fakes.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Callable, Protocol

import numpy as np

from gpnet.errors import InputError
from gpnet.evaluate.config import AntipodalPlannerConfig, RandomPlannerConfig
from gpnet.grasp import Grasps
from gpnet.grasp.collision import gripper_boxes, gripper_hits_points, gripper_lowest_z  # noqa: F401 (re-exported)
from gpnet.gripper import as_gripper


@dataclasses.dataclass(frozen=True, eq=False)
class Observation:
    """What a planner sees of one object.

    Attributes:
        object_id: the object's id.
        points: ``(P, 3)`` float64 observed points (m, world frame, support plane z = 0).
        camera_position: ``(3,)`` float64 camera centre (m, world) or None; orients normals.
        view: index of the view among the object's views.
    """

    object_id: str
    points: np.ndarray
    camera_position: np.ndarray | None = None
    view: int = 0

    def __post_init__(self) -> None:
        points = np.asarray(self.points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3:
            raise InputError(f"observation {self.object_id!r}: points must be (P, 3), got {points.shape}")
        if not np.all(np.isfinite(points)):
            raise InputError(f"observation {self.object_id!r}: non-finite points")
        object.__setattr__(self, "points", points)
        if self.camera_position is not None:
            cam = np.asarray(self.camera_position, dtype=np.float64).reshape(-1)
            if cam.shape != (3,) or not np.all(np.isfinite(cam)):
                raise InputError(f"observation {self.object_id!r}: camera_position must be 3 finite numbers")
            object.__setattr__(self, "camera_position", cam)

    @property
    def label(self) -> str:
        return f"{self.object_id}/view{self.view}"


class Planner(Protocol):
    """A grasp planner (see the module docstring)."""

    name: str

    def plan(self, observation: Observation) -> tuple[Grasps, dict[str, float]]:
        """Ranked grasps (best first) and wall-clock timings in seconds."""


# ------------------------------------------------------------------ GPNet
class GpnetPlanner:
    """The network: ``predict(points, checkpoint=...) -> Grasps``, ranked by its scores.

    The default ``predict`` is :func:`gpnet.model.inference.predict` with ``predict_config``
    (a :class:`gpnet.model.inference.PredictConfig`; None: its defaults) and the
    observation's camera position (for its occlusion check); its per-stage timings are
    reported.  The model is loaded (and cached) by the first call, so a
    benchmark's first, warm-up call includes the loading.  ``device``: where the network
    runs (``cpu``, ``cuda``, ``cuda:N``).
    """

    name = "gpnet"

    def __init__(self, checkpoint: Any = None, predict: Callable[..., Grasps] | None = None,
                 predict_config: Any = None, clock: Callable[[], float] = time.perf_counter, device: str = "cpu"):
        self.checkpoint = checkpoint
        self.device = device
        self.predict_config = predict_config
        self._predict = predict
        self._clock = clock

    def plan(self, observation: Observation) -> tuple[Grasps, dict[str, float]]:
        stages: dict[str, float] = {}
        if self._predict is None:
            from gpnet.model.inference import predict  # torch: import on use

            def run(points):
                return predict(points, checkpoint=self.checkpoint, config=self.predict_config, timings=stages,
                               camera_position=observation.camera_position, device=self.device)
        else:
            def run(points):
                return self._predict(points, checkpoint=self.checkpoint)
        start = self._clock()
        grasps = run(observation.points)
        total = self._clock() - start
        timing = {f"{k}_s": float(v) for k, v in stages.items()}
        timing["total_s"] = total
        return grasps.sorted_by_score(), timing


# ------------------------------------------------------------------ GPD-like baseline
def observed_normals(points: np.ndarray, neighbours: int = 16, viewpoint: np.ndarray | None = None) -> np.ndarray:
    """Unit normals ``(P, 3)`` float64 of an observed cloud ``(P, 3)``: the PCA normals of
    :func:`gpnet.model.ops.estimate_normals` (the one implementation, which inference's
    friction-cone check uses too), facing ``viewpoint`` (the camera: a visible surface
    faces it) or, without one, away from the centroid.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 3:
        raise InputError(f"observed_normals: need (P >= 3, 3) points, got {pts.shape}")
    import torch

    from gpnet.model.ops.normals import estimate_normals  # torch: imported on use

    return estimate_normals(torch.from_numpy(np.ascontiguousarray(pts)), neighbours, viewpoint=viewpoint).numpy()


def antipodal_pair_mask(c1, c2, n1, n2, friction: float, min_width: float, max_width: float) -> np.ndarray:
    """``(B,)`` bool: the width ``|c2 − c1|`` fits and the pair is antipodal.

    ``n1, n2`` are outward unit normals; antipodal is :func:`gpnet.quality.force_closure`
    with closed cones (the sampler's test): the line c1→c2 lies in both friction cones.
    """
    from gpnet.quality import force_closure

    width = np.linalg.norm(c2 - c1, axis=1)
    fits = (width >= min_width) & (width <= max_width)
    closed = force_closure(np.stack([c1, c2], axis=1), np.stack([n1, n2], axis=1), friction, strict=False)
    return fits & closed


class AntipodalPlanner:
    """GPD-like baseline (see the module docstring and :class:`AntipodalPlannerConfig`).

    ``scorer(contacts (B, 2, 3), normals (B, 2, 3), friction, mass_center (3,)) -> (B,)``
    defaults to ``gpnet.quality.ferrari_canny``.  ``gripper`` (a
    :class:`~gpnet.gripper.GripperSpec`, a bundled name or a folder; None: the default
    gripper): its ``max_opening`` bounds the pairs' width unless ``config.max_width`` does,
    and its pads and palm are the collision check's.
    """

    name = "antipodal"

    def __init__(self, config: AntipodalPlannerConfig = AntipodalPlannerConfig(), seed: int = 0,
                 scorer: Callable[..., np.ndarray] | None = None, clock: Callable[[], float] = time.perf_counter,
                 gripper=None):
        self.config = config
        self.seed = seed
        self._scorer = scorer
        self._clock = clock
        self._gripper = gripper

    def _rng(self, observation: Observation) -> np.random.Generator:
        # one independent stream per (seed, view): repeatable whatever the planning order
        return np.random.default_rng([self.seed, observation.view, _stable_hash(observation.object_id)])

    def plan(self, observation: Observation) -> tuple[Grasps, dict[str, float]]:
        scorer = self._scorer
        if scorer is None:
            from gpnet.quality import ferrari_canny as scorer
        cfg = self.config
        gripper = as_gripper(self._gripper)
        spec = gripper if cfg.collision_check else None
        max_width = gripper.max_opening if cfg.max_width is None else cfg.max_width
        rng = self._rng(observation)
        pts = observation.points
        clock = self._clock
        times = dict.fromkeys(("normals_s", "sampling_s", "collision_s", "scoring_s"), 0.0)
        t0 = clock()
        if len(pts) < 3:  # nothing to estimate normals from: no grasps, not an error
            return Grasps.empty(), {**times, "total_s": clock() - t0, "n_pairs": 0.0}
        normals = observed_normals(pts, cfg.normal_neighbours, observation.camera_position)
        times["normals_s"] = clock() - t0
        kept: list[Grasps] = []
        total = pairs_drawn = 0
        oversample = cfg.oversample if spec is not None else 1.0
        budget = [cfg.max_pair_trials]
        # rounds: draw pairs, expand pitches, drop colliding hands, score the surviving pairs
        # (Ferrari–Canny is the expensive step, so it runs last, on survivors only); the
        # number of pairs per round follows the survival rate seen so far
        for _ in range(cfg.max_rounds):
            request = min(math.ceil((cfg.n_grasps - total) * oversample / cfg.pitches_per_pair),
                          cfg.max_pairs - pairs_drawn)
            if request <= 0:
                break
            t = clock()
            first, second = self._sample_pairs(pts, normals, request, rng, budget, max_width)
            times["sampling_s"] += clock() - t
            if len(first) == 0:
                break
            t = clock()
            contacts = np.stack([pts[first], pts[second]], axis=1)
            pair_normals = np.stack([normals[first], normals[second]], axis=1)
            candidates = self._expand_pitches(contacts, pair_normals, rng, pairs_drawn)
            if spec is not None:
                clear = gripper_lowest_z(candidates, spec, approach=cfg.approach_distance) >= cfg.table_clearance
                clear[clear] = ~gripper_hits_points(candidates[clear], spec, pts, approach=cfg.approach_distance)
                candidates = candidates[clear]
            times["collision_s"] += clock() - t
            t = clock()
            pairs, inverse = np.unique(candidates.groups - pairs_drawn, return_inverse=True)
            pair_scores = np.asarray(scorer(contacts[pairs], pair_normals[pairs], cfg.friction, pts.mean(axis=0)),
                                     dtype=np.float64)
            if pair_scores.shape != (len(pairs),):
                raise InputError(f"scorer returned shape {pair_scores.shape} for {len(pairs)} pairs")
            kept.append(candidates.replace(scores=pair_scores[inverse.reshape(-1)]))
            times["scoring_s"] += clock() - t
            survival = len(candidates) / (len(first) * cfg.pitches_per_pair)
            pairs_drawn += len(first)
            total += len(candidates)
            if total >= cfg.n_grasps or spec is None:
                break
            oversample = min(1.2 / max(survival, 1e-3), 100.0)
        grasps = Grasps.concatenate(kept).sorted_by_score()[: cfg.n_grasps]
        times["total_s"] = clock() - t0
        times["n_pairs"] = float(pairs_drawn)
        return grasps, times

    def _sample_pairs(self, pts: np.ndarray, normals: np.ndarray, n_pairs: int, rng: np.random.Generator,
                      budget: list[int], max_width: float) -> tuple[np.ndarray, np.ndarray]:
        """Indices ``(first, second)`` of up to ``n_pairs`` antipodal pairs of observed points
        no wider than ``max_width``, testing random point pairs ``pair_batch`` at a time while
        ``budget[0]`` (random pairs left to test, shared by all rounds of one plan) lasts."""
        cfg = self.config
        found_first, found_second, total = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)], 0
        while total < n_pairs and budget[0] > 0:
            batch = min(cfg.pair_batch, budget[0])
            budget[0] -= batch
            i = rng.integers(0, len(pts), batch)
            j = rng.integers(0, len(pts), batch)
            keep = antipodal_pair_mask(pts[i], pts[j], normals[i], normals[j], cfg.friction, cfg.min_width, max_width)
            keep &= (pts[i, 2] + pts[j, 2]) / 2.0 >= cfg.min_centre_height
            found_first.append(i[keep])
            found_second.append(j[keep])
            total += int(keep.sum())
        first = np.concatenate(found_first)[:n_pairs]
        second = np.concatenate(found_second)[:n_pairs]
        return first, second

    def _expand_pitches(self, contacts, normals, rng, first_group: int = 0) -> Grasps:
        """``pitches_per_pair`` grasps per pair, pitch uniform in [0, π]; group =
        ``first_group`` + pair index (unique over rounds); scores unset."""
        p = self.config.pitches_per_pair
        n = contacts.shape[0]
        if n == 0:
            return Grasps.empty()
        pitch = rng.uniform(0.0, math.pi, size=n * p)
        rep = np.repeat(np.arange(n), p)
        return Grasps.from_contacts(contacts[rep, 0], contacts[rep, 1], pitch, normals=normals[rep],
                                    groups=rep + first_group)


# ------------------------------------------------------------------ random
def random_rotations(n: int, rng: np.random.Generator) -> np.ndarray:
    """``(n, 3, 3)`` rotations uniform on SO(3), each turned about X (if needed) so that
    Z_z >= 0, i.e. the gripper approaches from the upper half-space."""
    from gpnet.grasp import quaternion_to_matrix

    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    r = quaternion_to_matrix(q)
    # a half turn about X negates Y and Z and keeps the closing axis
    flip = r[:, 2, 2] < 0
    r[flip, :, 1:] *= -1.0
    return r


class RandomPlanner:
    """Random grasps near observed points (see :class:`RandomPlannerConfig`)."""

    name = "random"

    def __init__(self, config: RandomPlannerConfig = RandomPlannerConfig(), seed: int = 0,
                 clock: Callable[[], float] = time.perf_counter):
        self.config = config
        self.seed = seed
        self._clock = clock

    def plan(self, observation: Observation) -> tuple[Grasps, dict[str, float]]:
        rng = np.random.default_rng([self.seed, observation.view, _stable_hash(observation.object_id)])
        start = self._clock()
        n = self.config.n_grasps
        pts = observation.points
        if len(pts) == 0:
            return Grasps.empty(), {"total_s": self._clock() - start}
        centres = pts[rng.integers(0, len(pts), n)] + rng.normal(0.0, self.config.centre_noise, (n, 3))
        grasps = Grasps(centres, random_rotations(n, rng), scores=rng.uniform(0.0, 1.0, n))
        grasps = grasps.sorted_by_score()
        return grasps, {"total_s": self._clock() - start}


def _stable_hash(text: str) -> int:
    """A process-independent 32-bit hash of an id (Python's ``hash`` is salted per run)."""
    import zlib

    return zlib.crc32(text.encode("utf-8"))


def make_planner(name: str, n_grasps: int, seed: int = 0, checkpoint: Any = None, device: str = "cpu") -> Planner:
    """A planner by name (:data:`gpnet.evaluate.config.PLANNERS`: ``gpnet``, ``graspnet6dof``,
    ``antipodal``, ``random``) asked for ``n_grasps``.

    ``checkpoint``: the named network planner's checkpoint (``gpnet``: default the shipped
    one; ``graspnet6dof``: default :data:`gpnet.model.graspnet6dof.planner.DEFAULT_CHECKPOINT`,
    its shipped one; where an install lacks it, this fails in one line naming it); ``device``: where a
    network planner runs.
    """
    if name == "gpnet":
        from gpnet.model.inference import PredictConfig

        # the network scores n_grasps proposals (the seed's "10k grasps per object");
        # thresholds and NMS keep their defaults, so fewer grasps come out
        return GpnetPlanner(checkpoint, predict_config=PredictConfig(max_proposals=n_grasps, seed=seed), device=device)
    if name == "graspnet6dof":
        from gpnet.model.graspnet6dof.planner import GraspNet6DofPlanner, GraspNet6DofPlannerConfig

        # n_grasps latents decoded, scored and refined (the seed's "10k grasps per object")
        return GraspNet6DofPlanner(checkpoint, GraspNet6DofPlannerConfig(n_grasps=n_grasps, seed=seed), device=device)
    if name == "antipodal":
        return AntipodalPlanner(AntipodalPlannerConfig(n_grasps=n_grasps), seed)
    if name == "random":
        return RandomPlanner(RandomPlannerConfig(n_grasps=n_grasps), seed)
    from gpnet.evaluate.config import PLANNERS

    raise InputError(f"unknown planner {name!r} ({', '.join(PLANNERS)})")
