"""One object through the whole factory: prepare → stable poses → candidates → analytic
scores → physics trials → clean-up → views → :class:`ObjectRecord`.

Pure orchestration: every stage is a library call; the only files touched are the prepared
object's folder (through :func:`gpnet.objects.prepare_object`, cached by content hash).
Randomness comes from one :class:`numpy.random.SeedSequence` per object, derived from the
master seed and the object id alone, so an object's content does not depend on which other
objects are in the run, on their order, on the worker that ran it, or on interruptions.
"""

from __future__ import annotations

import contextlib
import hashlib
import time
from pathlib import Path

import numpy as np

from gpnet.data.cleanup import annotation_priority, remove_near_duplicates
from gpnet.data.config import GenerateConfig
from gpnet.data.records import ObjectRecord, library_versions
from gpnet.grasp import Grasps

STAGES = ("prepare", "stable_poses", "candidates", "analytic", "physics", "cleanup", "views")


def object_seed(master_seed: int, object_id: str) -> np.random.SeedSequence:
    """The object's seed sequence: a function of the master seed and the object id only."""
    digest = int.from_bytes(hashlib.sha256(object_id.encode()).digest()[:8], "little")
    return np.random.SeedSequence([int(master_seed), digest])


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


def _trial_outcomes(prepared, pose: np.ndarray, grasps: Grasps, config: GenerateConfig, gripper, seed: int):
    """Outcome codes ``(M,)`` int8, success ``(M,)`` bool and the protocol's code names."""
    from gpnet.sim import SimTarget, simulate

    result = simulate(SimTarget.scene(prepared, pose), grasps, config.protocol, config.engine,
                      config.trial_config(), gripper, seed, engine_config=config.engine_config())
    return np.asarray(result.outcome, dtype=np.int8), result.success, result.names


def generate_object(mesh_path: str | Path, object_id: str, prepared_root: str | Path,
                    config: GenerateConfig) -> tuple[ObjectRecord, dict[str, float]]:
    """Run every stage for one object; returns its record and the seconds per stage."""
    from gpnet.gripper import load_gripper
    from gpnet.objects import prepare_object
    from gpnet.quality import ferrari_canny
    from gpnet.render import render_views, sample_cameras
    from gpnet.render import scene_from_prepared
    from gpnet.sampling import sample_candidates
    from gpnet.sim import find_stable_poses

    timer = StageTimer()
    seeds = object_seed(config.seed, object_id).spawn(len(STAGES))
    rng_stable, rng_sample, rng_physics, rng_views = (np.random.default_rng(seeds[i]) for i in (1, 2, 4, 6))
    gripper = load_gripper(config.gripper)

    with timer("prepare"):
        prepared = prepare_object(mesh_path, prepared_root, config.object, object_id=object_id)
        mesh = prepared.mesh
    with timer("stable_poses"):
        # at rest on z = 0; StablePoseConfig.recentre_xy centres the bbox on x = y = 0 (the crop)
        poses = np.asarray(find_stable_poses(prepared, config.scenes_per_object, rng_stable, config.stable))

    columns: dict[str, list[np.ndarray]] = {k: [] for k in
                                            ("scene", "grasps", "epsilon", "outcome", "success")}
    outcome_names: dict[int, str] = {}
    view_columns: dict[str, list[np.ndarray]] = {k: [] for k in ("scene", "intrinsics", "extrinsics", "depth", "rgb", "mask")}
    image_size = (config.views.width, config.views.height)
    for s, pose in enumerate(poses):
        with timer("candidates"):
            grasps = sample_candidates(mesh, config.sampling, rng_sample, object_pose=pose, gripper=gripper)
        with timer("analytic"):
            com_world = pose[:3, :3] @ np.asarray(prepared.com) + pose[:3, 3]
            epsilon = ferrari_canny(grasps.contacts, grasps.normals, prepared.friction, com_world)
        with timer("physics"):
            trial_seed = int(rng_physics.integers(2**31 - 1))
            outcome, success, outcome_names = _trial_outcomes(prepared, pose, grasps, config, gripper, trial_seed)
        with timer("cleanup"):
            keep = remove_near_duplicates(grasps.centres, grasps.rotations, annotation_priority(success, epsilon),
                                          config.dedup_distance, config.dedup_angle)
        columns["scene"].append(np.full(int(keep.sum()), s, dtype=np.int32))
        columns["grasps"].append(grasps[keep])
        columns["epsilon"].append(epsilon[keep])
        columns["outcome"].append(outcome[keep])
        columns["success"].append(success[keep])
        with timer("views"):
            scene = scene_from_prepared(prepared, pose)
            cameras = sample_cameras(config.views_per_scene, rng_views, config.views)
            for camera, view in zip(cameras, render_views(scene, cameras, config.render)):
                view_columns["scene"].append(np.int32(s))
                view_columns["intrinsics"].append(np.array([camera.intrinsics.fx, camera.intrinsics.fy,
                                                            camera.intrinsics.cx, camera.intrinsics.cy]))
                view_columns["extrinsics"].append(np.asarray(camera.extrinsics, dtype=np.float64))
                view_columns["depth"].append(np.nan_to_num(np.asarray(view.depth, np.float32), nan=0.0, posinf=0.0))
                view_columns["rgb"].append(np.asarray(view.rgb, np.uint8))
                view_columns["mask"].append(np.asarray(view.mask, dtype=np.int16))

    all_grasps = Grasps.concatenate(columns["grasps"])
    candidates = {
        "scene": _cat(columns["scene"], np.int32, ()),
        "centres": all_grasps.centres,
        "quaternions": all_grasps.quaternions,
        "widths": all_grasps.widths,
        "pitches": all_grasps.pitches(),
        "contacts": all_grasps.contacts,
        "normals": all_grasps.normals,
        "pair": all_grasps.groups,
        "epsilon": _cat(columns["epsilon"], np.float64, ()),
        "outcome": _cat(columns["outcome"], np.int8, ()),
        "success": _cat(columns["success"], bool, ()),
    }
    views = {
        "scene": np.asarray(view_columns["scene"], dtype=np.int32),
        "intrinsics": np.asarray(view_columns["intrinsics"], dtype=np.float64).reshape(-1, 4),
        "extrinsics": np.asarray(view_columns["extrinsics"], dtype=np.float64).reshape(-1, 4, 4),
        "depth": np.asarray(view_columns["depth"], dtype=np.float32).reshape(-1, image_size[1], image_size[0]),
        "rgb": np.asarray(view_columns["rgb"], dtype=np.uint8).reshape(-1, image_size[1], image_size[0], 3),
        "mask": np.asarray(view_columns["mask"], dtype=np.int16).reshape(-1, image_size[1], image_size[0]),
    }
    record = ObjectRecord(
        object_id=object_id,
        seed=int(config.seed),
        config=config.to_dict(),
        config_sha256=config.sha256(),
        protocol=config.protocol,
        engine=config.engine,
        outcome_names=outcome_names,
        object_attrs={
            "mass": float(prepared.mass), "com": np.asarray(prepared.com, dtype=np.float64),
            "inertia": np.asarray(prepared.inertia, dtype=np.float64), "friction": float(prepared.friction),
            "spinning_friction": float(prepared.spinning_friction), "rolling_friction": float(prepared.rolling_friction),
            "density": float(prepared.density), "scale": float(prepared.scale),
            "source": Path(mesh_path).name, "source_sha256": prepared.source_sha256,
        },
        vertices=np.asarray(mesh.vertices, dtype=np.float64),
        faces=np.asarray(mesh.faces, dtype=np.int64),
        scene_poses=poses,
        candidates=candidates,
        views=views,
        image_size=image_size,
        versions=library_versions(),
    )
    return record, timer.seconds


def _cat(parts: list[np.ndarray], dtype, shape: tuple[int, ...]) -> np.ndarray:
    return np.concatenate(parts).astype(dtype) if parts else np.zeros((0,) + shape, dtype=dtype)
