"""``gpnet.sample(...)``: antipodal grasp candidates of one object and their Ferrari–Canny ε
(``gpnet sample``).

The object is put in a scene (:func:`scene_pose`): a prepared object at its first stable
pose seeded by ``seed`` (the pose ``gpnet.simulate(..., protocol="seed")`` puts it at, and
the factory's scene frame), a bare ``mesh.obj`` folder standing on its lowest vertex
(:func:`resting_pose`).  Candidates, contacts and normals are in that world frame (m,
MIDPOINT centres); the pose (world ← object) is stored with them in the grasp file.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np

from gpnet.errors import ConfigError, FileFormatError, GpnetError, MeshError
from gpnet.gripper import DEFAULT_GRIPPER, load_gripper

#: How the solid is sampled: ``auto`` (the union of convex groups when ``mesh.obj`` is a
#: convex decomposition, else the mesh), ``mesh`` or ``parts``.
SOLIDS = ("auto", "mesh", "parts")
#: Friction γ when neither the config nor the object gives one.
DEFAULT_FRICTION = 0.5


def load_sampling_object(object_dir: str | os.PathLike):
    """``(mesh, friction or None, mass centre (3,) m in the object frame, object id)`` of an object folder.

    A prepared object (:func:`gpnet.objects.load_prepared`) is used when the folder is one;
    otherwise the folder must hold ``mesh.obj`` (object frame = world frame, standing on
    z = 0), whose mass centre is its volume centroid when watertight.
    """
    object_dir = Path(object_dir)
    if not object_dir.is_dir():
        raise MeshError(f"{object_dir}: not a folder")
    from gpnet.objects import load_prepared

    try:
        prepared = load_prepared(object_dir)
    except GpnetError:
        if not (object_dir / "mesh.obj").is_file():
            raise
    else:
        mesh = prepared.mesh
        com = getattr(prepared, "com", None)
        com = np.asarray(com if com is not None else _mass_centre(mesh), dtype=np.float64)
        return mesh, getattr(prepared, "friction", None), com, getattr(prepared, "object_id", object_dir.name)
    mesh_path = object_dir / "mesh.obj"
    if not mesh_path.is_file():
        raise MeshError(f"{object_dir}: no mesh.obj (and not a prepared object)")
    from gpnet.objects.loading import read_raw_mesh

    mesh = read_raw_mesh(mesh_path)
    return mesh, None, _mass_centre(mesh), object_dir.name


def convex_groups(mesh_path: str | os.PathLike, tolerance: float = 1e-4):
    """The OBJ's groups when there are several and each is closed and convex (within
    ``tolerance`` m): a convex decomposition, sampled as the union of its parts; else None."""
    from gpnet.objects.decompose import is_convex
    from gpnet.objects.loading import load_obj_groups

    if Path(mesh_path).suffix.lower() != ".obj":
        return None
    groups = load_obj_groups(mesh_path)
    if len(groups) < 2:
        return None
    import trimesh

    closed = [trimesh.Trimesh(g.vertices, g.faces, process=True) for g in groups]
    if all(c.is_watertight and is_convex(c, tolerance) for c in closed):
        return closed
    return None


def _mass_centre(mesh) -> np.ndarray:
    if mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0:
        return np.asarray(mesh.center_mass, dtype=np.float64)
    return np.asarray(mesh.centroid, dtype=np.float64)


def scene_pose(object_dir: str | os.PathLike, mesh, seed: int) -> np.ndarray:
    """``(4, 4)`` world ← object of the scene the candidates are made in: a prepared object's
    first stable pose seeded by ``seed`` (:func:`gpnet.render.run.table_scene_pose`), else (a
    bare ``mesh.obj`` folder, which cannot be dropped) :func:`resting_pose`."""
    from gpnet.objects import load_prepared

    try:
        prepared = load_prepared(object_dir)
    except GpnetError:
        return resting_pose(mesh)
    from gpnet.render.run import table_scene_pose

    return table_scene_pose(prepared, seed)


def resting_pose(mesh) -> np.ndarray:
    """``(4, 4)`` world ← object: the object frame lifted so its lowest vertex is at z = 0."""
    pose = np.eye(4)
    pose[2, 3] = -float(mesh.bounds[0, 2])
    return pose


@dataclasses.dataclass(frozen=True, eq=False)
class SampleResult:
    """The candidates of one object in its scene.

    Attributes:
        object_id: the object's id.
        grasps: :class:`gpnet.grasp.Grasps`, N candidates in the scene's world frame (m,
            MIDPOINT centres), ``pitches`` per contact pair (``groups`` numbers the pairs).
        epsilon: ``(N,)`` float64 Ferrari–Canny ε of each candidate (0: no force closure).
        pose: ``(4, 4)`` world ← object scene pose.
        mass_centre: ``(3,)`` the object's mass centre in the world frame (m), the torque origin of ε.
        friction: the friction coefficient γ used.
        config: the :class:`gpnet.sampling.SamplingConfig` used.
        solid: what was sampled: ``"mesh"`` or ``"union of K convex parts"``.
        n_pairs: contact pairs found.
        path: the grasp file written (None when none was asked for).
    """

    object_id: str
    grasps: Any
    epsilon: np.ndarray
    pose: np.ndarray
    mass_centre: np.ndarray
    friction: float
    config: Any
    solid: str
    n_pairs: int
    path: Path | None = None

    @property
    def force_closure(self) -> float:
        """Share of contact pairs in force closure (ε > 0 at the pair's first pitch)."""
        first = self.first_of_pairs()
        return float(np.mean(self.epsilon[first] > 0)) if len(first) else 0.0

    def first_of_pairs(self) -> np.ndarray:
        """``(n_pairs,)`` index of each pair's first candidate."""
        g = self.grasps.groups
        return np.flatnonzero(np.r_[True, g[1:] != g[:-1]]) if len(g) else np.zeros(0, np.int64)


def sidecar_path(out: str | os.PathLike) -> Path:
    """``<out>.config.json``: the settings, seed, pose and mass centre of a grasp file."""
    out = Path(out)
    return out.with_name(out.name + ".config.json")


def check_sample_output(out: str | os.PathLike) -> None:
    """A grasp file (``.h5``/``.hdf5``) and its sidecar can be written there (nothing written)."""
    from gpnet.io.outputs import check_output_file

    if Path(out).suffix.lower() not in (".h5", ".hdf5"):
        raise FileFormatError(f"{out}: output must be .h5 or .hdf5")
    check_output_file(out)
    check_output_file(sidecar_path(out))


def sample(object_dir: str | os.PathLike, out: str | os.PathLike | None = None, config=None, *, seed: int = 0,
           gripper: str = DEFAULT_GRIPPER, solid: str = "auto",
           progress: Callable[[int, int], None] | None = None) -> SampleResult:
    """Sample antipodal grasp candidates of one object and score them with Ferrari–Canny ε.

    Args:
        object_dir: a prepared object folder (``gpnet.objects.prepare``), or a folder holding
            ``mesh.obj`` (its frame the world frame, standing on z = 0).
        out: grasp file to write (``.h5``, ACRONYM-style: the candidates, quality
            ``epsilon`` and the scene pose), plus ``<out>.config.json`` (settings, seed,
            pose, mass centre); None: write nothing.
        config: :class:`gpnet.sampling.SamplingConfig` (default: its defaults, 1000 pairs
            x 8 pitches); its ``friction`` None means the object's own (else 0.5).
        seed: seeds the scene's stable pose and the sampling.
        gripper: bundled gripper name or gripper folder.
        solid: one of :data:`SOLIDS`.
        progress: called as ``progress(done, total)`` while ε is computed.
    Returns:
        :class:`SampleResult`.
    """
    from gpnet.quality import ferrari_canny
    from gpnet.sampling import SamplingConfig, sample_candidates

    config = config if config is not None else SamplingConfig()
    if not isinstance(config, SamplingConfig):
        raise ConfigError(f"sample: config must be a SamplingConfig, got {type(config).__name__}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"sample: seed must be an integer >= 0, got {seed!r}")
    spec = load_gripper(gripper)
    if solid not in SOLIDS:
        raise ConfigError(f"sample: solid must be {', '.join(SOLIDS[:-1])} or {SOLIDS[-1]}, got {solid!r}")
    if out is not None:
        check_sample_output(out)  # after every setting is checked, before any work
    object_dir = Path(object_dir)
    mesh, object_friction, com, object_id = load_sampling_object(object_dir)
    parts = convex_groups(object_dir / "mesh.obj") if solid != "mesh" and (object_dir / "mesh.obj").is_file() else None
    if solid == "parts" and parts is None:
        raise MeshError(f"{object_dir / 'mesh.obj'}: not several closed convex groups (solid 'parts')")
    gamma = config.friction if config.friction is not None else (
        object_friction if object_friction is not None else DEFAULT_FRICTION)
    rng = np.random.default_rng(seed)
    pose = scene_pose(object_dir, mesh, seed)
    com = pose[:3, :3] @ com + pose[:3, 3]  # the torque origin in the same (world) frame
    grasps = sample_candidates(mesh, config, rng, object_pose=pose, gripper=spec, friction=gamma, parts=parts)
    epsilon = np.zeros(len(grasps))
    chunk = 2000
    for start in range(0, len(grasps), chunk):
        part = slice(start, start + chunk)
        epsilon[part] = ferrari_canny(grasps.contacts[part], grasps.normals[part], gamma, com)
        if progress is not None:
            progress(min(start + chunk, len(grasps)), len(grasps))
    result = SampleResult(object_id=str(object_id), grasps=grasps, epsilon=epsilon, pose=pose, mass_centre=com,
                          friction=float(gamma), config=config,
                          solid="mesh" if parts is None else f"union of {len(parts)} convex parts", n_pairs=0)
    result = dataclasses.replace(result, n_pairs=len(result.first_of_pairs()))
    if out is not None:
        write_sample(out, result, seed=seed, gripper=spec.name, object_dir=object_dir)
        result = dataclasses.replace(result, path=Path(out))
    return result


def write_sample(out: str | os.PathLike, result: SampleResult, *, seed: int, gripper: str,
                 object_dir: str | os.PathLike) -> None:
    """Write ``result`` to ``out`` (ACRONYM-style ``.h5`` with quality ``epsilon`` and the
    scene pose) and ``<out>.config.json``, each atomically."""
    from gpnet.grasp import write_acronym_h5
    from gpnet.io import write_json

    write_acronym_h5(out, result.grasps, object_id=result.object_id, qualities={"epsilon": result.epsilon},
                     scene_pose=result.pose)
    write_json(sidecar_path(out),
               {"sampling": result.config.to_dict(), "seed": seed, "friction": result.friction, "gripper": gripper,
                "object_pose": result.pose.tolist(), "mass_center": [float(v) for v in result.mass_centre],
                "object_dir": str(object_dir), "object_id": result.object_id, "n_grasps": len(result.grasps),
                "n_pairs": result.n_pairs, "solid": result.solid})
