"""One object through the whole factory: prepare → stable poses → candidates → analytic
scores → physics trials → clean-up → views → :class:`ObjectRecord`.

Pure orchestration: every stage is a library call; the only files touched are the prepared
object's folder (through :func:`gpnet.objects.prepare_object`, cached by content hash).
Randomness comes from one :class:`numpy.random.SeedSequence` per object, derived from the
master seed and the object id alone, so an object's content does not depend on which other
objects are in the run, on their order, on the worker that ran it, or on interruptions.

:func:`generate_object` reads as its steps: :func:`_prepare` and :func:`_stable_poses` once
per object, then per scene :func:`_scene_candidates` (sampling, analytic scores, physics
trials, clean-up) and :func:`_scene_views` (rendering), and finally :func:`_object_record`
(the columns of every scene stacked into the record's arrays).
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import time
from pathlib import Path

import numpy as np

from gpnet.data.cleanup import annotation_priority, remove_near_duplicates
from gpnet.data.config import GenerateConfig
from gpnet.data.records import ObjectRecord, library_versions
from gpnet.grasp import Grasps

STAGES = ("prepare", "stable_poses", "candidates", "analytic", "physics", "cleanup", "views")
#: The stages that draw random numbers.  Each has its own generator, seeded by child
#: ``STAGES.index(stage)`` of the object's seed sequence, so that a change in how many
#: numbers one stage draws leaves the others' streams (and so their content) as they were.
RANDOM_STAGES = ("stable_poses", "candidates", "physics", "views")


def object_seed(master_seed: int, object_id: str) -> np.random.SeedSequence:
    """The object's seed sequence: a function of the master seed and the object id only."""
    digest = int.from_bytes(hashlib.sha256(object_id.encode()).digest()[:8], "little")
    return np.random.SeedSequence([int(master_seed), digest])


def _stage_generators(master_seed: int, object_id: str) -> dict[str, np.random.Generator]:
    """One generator per stage of :data:`RANDOM_STAGES`, keyed by the stage's name."""
    seeds = object_seed(master_seed, object_id).spawn(len(STAGES))
    return {stage: np.random.default_rng(seeds[STAGES.index(stage)]) for stage in RANDOM_STAGES}


class StageTimer:
    """Wall-clock seconds per stage (reported, never stored in the content)."""

    def __init__(self) -> None:
        self.seconds = {stage: 0.0 for stage in STAGES}

    @contextlib.contextmanager
    def __call__(self, stage: str):
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[stage] += time.perf_counter() - start


@dataclasses.dataclass(frozen=True)
class _SceneCandidates:
    """One scene's candidates that survived clean-up, ``M`` of them, with their labels."""

    scene: np.ndarray  # (M,) int32 index of the scene (its row in the record's scene poses)
    grasps: Grasps  # (M,) world frame of the scene
    epsilon: np.ndarray  # (M,) float64 Ferrari–Canny score (−1: not force closure)
    outcome: np.ndarray  # (M,) int8 physics outcome code of the protocol
    success: np.ndarray  # (M,) bool: the outcome is the protocol's success
    outcome_names: dict[int, str]  # the protocol's {code: name}


def _trial_outcomes(prepared, pose: np.ndarray, grasps: Grasps, config: GenerateConfig, gripper, seed: int):
    """Outcome codes ``(M,)`` int8, success ``(M,)`` bool and the protocol's code names."""
    from gpnet.sim import SimTarget, simulate

    result = simulate(SimTarget.scene(prepared, pose), grasps, config.protocol, config.engine,
                      config.trial_config(), gripper, seed, engine_config=config.engine_config())
    return np.asarray(result.outcome, dtype=np.int8), result.success, result.names


def _prepare(mesh_path: str | Path, object_id: str, prepared_root: str | Path, config: GenerateConfig,
             timer: StageTimer):
    """The prepared object (:class:`gpnet.objects.PreparedObject`), its mesh loaded."""
    from gpnet.objects import prepare_object

    with timer("prepare"):
        prepared = prepare_object(mesh_path, prepared_root, config.object, object_id=object_id)
        prepared.mesh  # loaded here (it is cached) so that its read counts as preparation
    return prepared


def _stable_poses(prepared, config: GenerateConfig, rng: np.random.Generator, timer: StageTimer) -> np.ndarray:
    """``(S, 4, 4)`` float64 world ← object poses, one per scene, at rest on z = 0."""
    from gpnet.sim import find_stable_poses

    with timer("stable_poses"):
        # at rest on z = 0; StablePoseConfig.recentre_xy centres the bbox on x = y = 0 (the crop)
        return np.asarray(find_stable_poses(prepared, config.scenes_per_object, rng, config.stable))


def _scene_candidates(prepared, scene: int, pose: np.ndarray, config: GenerateConfig, gripper,
                      sample_rng: np.random.Generator, physics_rng: np.random.Generator,
                      timer: StageTimer) -> _SceneCandidates:
    """Sample scene ``scene``'s candidates at ``pose`` ``(4, 4)`` world ← object, score them
    (Ferrari–Canny about the posed centre of mass), try them in physics and drop the
    near-duplicates (the better annotated of two is kept)."""
    from gpnet.quality import ferrari_canny
    from gpnet.sampling import sample_candidates

    with timer("candidates"):
        grasps = sample_candidates(prepared.mesh, config.sampling, sample_rng, object_pose=pose,
                                   gripper=gripper)
    with timer("analytic"):
        com_world = pose[:3, :3] @ np.asarray(prepared.com) + pose[:3, 3]
        epsilon = ferrari_canny(grasps.contacts, grasps.normals, prepared.friction, com_world)
    with timer("physics"):
        # one draw per scene from the physics stream alone: a scene's trial seed can be
        # recomputed from the object seed, and its trials replayed (gpnet simulate --scene-seed)
        trial_seed = int(physics_rng.integers(2**31 - 1))
        outcome, success, outcome_names = _trial_outcomes(prepared, pose, grasps, config, gripper, trial_seed)
    with timer("cleanup"):
        keep = remove_near_duplicates(grasps.centres, grasps.rotations, annotation_priority(success, epsilon),
                                      config.dedup_distance, config.dedup_angle)
    return _SceneCandidates(scene=np.full(int(keep.sum()), scene, dtype=np.int32), grasps=grasps[keep],
                            epsilon=epsilon[keep], outcome=outcome[keep], success=success[keep],
                            outcome_names=outcome_names)


def _scene_views(prepared, scene: int, pose: np.ndarray, config: GenerateConfig, rng: np.random.Generator,
                 timer: StageTimer) -> list[dict[str, np.ndarray]]:
    """Render ``config.views_per_scene`` seeded views of scene ``scene`` (the object at
    ``pose`` ``(4, 4)`` world ← object); one dict of :data:`gpnet.data.schema.VIEW_KEYS`
    per view, each array in its stored dtype (see :func:`_stack_views`)."""
    from gpnet.render import render_views, sample_cameras, scene_from_prepared

    with timer("views"):
        cameras = sample_cameras(config.views_per_scene, rng, config.views)
        views = render_views(scene_from_prepared(prepared, pose), cameras, config.render)
        return [{
            "scene": np.int32(scene),
            "intrinsics": np.array([camera.intrinsics.fx, camera.intrinsics.fy, camera.intrinsics.cx,
                                    camera.intrinsics.cy]),
            "extrinsics": np.asarray(camera.extrinsics, dtype=np.float64),
            # no hit is stored as 0 (the schema's), not as the renderer's nan/inf
            "depth": np.nan_to_num(np.asarray(view.depth, np.float32), nan=0.0, posinf=0.0),
            "rgb": np.asarray(view.rgb, np.uint8),
            "mask": np.asarray(view.mask, dtype=np.int16),
        } for camera, view in zip(cameras, views)]


def _stack_candidates(scenes: list[_SceneCandidates]) -> dict[str, np.ndarray]:
    """Every scene's candidates as the record's columns (:data:`gpnet.data.schema.CANDIDATE_KEYS`,
    ``(M, ...)`` with ``M`` the total; shapes and dtypes as in :mod:`gpnet.data.schema`)."""
    grasps = Grasps.concatenate([s.grasps for s in scenes])
    return {
        "scene": _cat([s.scene for s in scenes], np.int32, ()),
        "centres": grasps.centres,
        "quaternions": grasps.quaternions,
        "widths": grasps.widths,
        "pitches": grasps.pitches(),
        "contacts": grasps.contacts,
        "normals": grasps.normals,
        "pair": grasps.groups,
        "epsilon": _cat([s.epsilon for s in scenes], np.float64, ()),
        "outcome": _cat([s.outcome for s in scenes], np.int8, ()),
        "success": _cat([s.success for s in scenes], bool, ()),
    }


def _stack_views(views: list[dict[str, np.ndarray]], image_size: tuple[int, int]) -> dict[str, np.ndarray]:
    """Every scene's views as the record's arrays, ``V`` rows each: scene ``(V,)`` int32,
    intrinsics ``(V, 4)`` float64 (px), extrinsics ``(V, 4, 4)`` float64, depth ``(V, H, W)``
    float32 (m), rgb ``(V, H, W, 3)`` uint8, mask ``(V, H, W)`` int16; ``image_size`` is
    ``(W, H)`` in pixels (it gives the shapes when there are no views)."""
    width, height = image_size
    layout = {"scene": (np.int32, ()), "intrinsics": (np.float64, (4,)), "extrinsics": (np.float64, (4, 4)),
              "depth": (np.float32, (height, width)), "rgb": (np.uint8, (height, width, 3)),
              "mask": (np.int16, (height, width))}
    return {key: np.asarray([v[key] for v in views], dtype=dtype).reshape((-1,) + shape)
            for key, (dtype, shape) in layout.items()}


def _object_attrs(prepared, mesh_path: str | Path) -> dict:
    """The record's ``object/`` attributes (:data:`gpnet.data.schema.OBJECT_ATTRS`): mass (kg),
    com ``(3,)`` float64 (m, object frame), inertia ``(3, 3)`` float64 (kg m², about com), the
    frictions, density (kg/m³), scale, and the source's file name and content hash."""
    return {
        "mass": float(prepared.mass), "com": np.asarray(prepared.com, dtype=np.float64),
        "inertia": np.asarray(prepared.inertia, dtype=np.float64), "friction": float(prepared.friction),
        "spinning_friction": float(prepared.spinning_friction), "rolling_friction": float(prepared.rolling_friction),
        "density": float(prepared.density), "scale": float(prepared.scale),
        "source": Path(mesh_path).name, "source_sha256": prepared.source_sha256,
    }


def _object_record(object_id: str, mesh_path: str | Path, config: GenerateConfig, prepared, poses: np.ndarray,
                   scenes: list[_SceneCandidates], views: list[dict[str, np.ndarray]]) -> ObjectRecord:
    """The object's record from its scenes' candidates and views (``poses``: ``(S, 4, 4)``)."""
    image_size = (config.views.width, config.views.height)
    return ObjectRecord(
        object_id=object_id,
        seed=int(config.seed),
        config=config.to_dict(),
        config_sha256=config.sha256(),
        protocol=config.protocol,
        engine=config.engine,
        # the protocol's names (the same for every scene); none without a scene
        outcome_names=scenes[-1].outcome_names if scenes else {},
        object_attrs=_object_attrs(prepared, mesh_path),
        vertices=np.asarray(prepared.mesh.vertices, dtype=np.float64),
        faces=np.asarray(prepared.mesh.faces, dtype=np.int64),
        scene_poses=poses,
        candidates=_stack_candidates(scenes),
        views=_stack_views(views, image_size),
        image_size=image_size,
        versions=library_versions(),
    )


def generate_object(mesh_path: str | Path, object_id: str, prepared_root: str | Path,
                    config: GenerateConfig) -> tuple[ObjectRecord, dict[str, float]]:
    """Run every stage for one object; returns its record and the seconds per stage
    (``{stage: s}`` for each of :data:`STAGES`)."""
    from gpnet.gripper import load_gripper

    timer = StageTimer()
    rngs = _stage_generators(config.seed, object_id)
    gripper = load_gripper(config.gripper)
    prepared = _prepare(mesh_path, object_id, prepared_root, config, timer)
    poses = _stable_poses(prepared, config, rngs["stable_poses"], timer)
    scenes: list[_SceneCandidates] = []
    views: list[dict[str, np.ndarray]] = []
    for s, pose in enumerate(poses):
        scenes.append(_scene_candidates(prepared, s, pose, config, gripper, rngs["candidates"], rngs["physics"],
                                        timer))
        views.extend(_scene_views(prepared, s, pose, config, rngs["views"], timer))
    return _object_record(object_id, mesh_path, config, prepared, poses, scenes, views), timer.seconds


def _cat(parts: list[np.ndarray], dtype, shape: tuple[int, ...]) -> np.ndarray:
    """``parts`` concatenated as ``dtype``; ``(0, *shape)`` when there are none."""
    return np.concatenate(parts).astype(dtype) if parts else np.zeros((0,) + shape, dtype=dtype)
