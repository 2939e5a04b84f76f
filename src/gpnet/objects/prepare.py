"""Façade of the objects stage: mesh file -> simulation-ready object folder.

``prepare_object(mesh_path, out_root, config)`` writes ``out_root/<object_id>/``
atomically (built under a temporary name, renamed when complete)::

    mesh.obj       normalised, closed visual mesh (object frame, metres)
    collision.obj  convex collision parts, one ``o part_<k>`` group each
    object.urdf    link "base": visual, collision, inertial, <contact> friction
    object.json    metadata: source path + sha256, scale, source->object transform,
                   volume, mass, COM, inertia, friction, parts, decomposition method and
                   time, the mesh repair and its fidelity, warnings, the resolved config,
                   gpnet version

**Object frame**: the normalised mesh with the centre of its axis-aligned bounding box
at the origin, axes those of the source file (``p_object = scale * p_source +
translation``; both are in object.json).  Upright sources (z up) therefore stay upright.

**Convex-group inputs** (the GPNet training meshes): an OBJ with several ``o``/``g``
groups that are each closed and convex (within ``convex_tolerance``) is taken to be a
convex decomposition already: its groups become the collision parts as they are, and
the visual mesh is their boolean union (manifold3d; their concatenation when the union
fails).  A non-convex group is decomposed on its own; when the whole mesh is convex it
stays one part.  A file of several bodies that touch or overlap (non-manifold once
merged), or whose bodies are open one by one, is read as those bodies (each closed alone)
and handled the same way.  An in-memory mesh can bring its own convex parts the same way
(``parts=``; the synthetic objects of :mod:`gpnet.objects.synth` do).

**Repair** (:mod:`gpnet.objects.repair`): a mesh the strict clean-up refuses (non-manifold,
open, unwelded soup) or that holds overlapping closed bodies is repaired -- weld, hole
filling, duplicate-face removal, boolean union, or a voxel remesh -- and refused only when
no repair is faithful (volume IoU >= ``repair_min_iou`` and no input surface farther than
``repair_max_hausdorff`` x the bounding-box diagonal from the result).  object.json's
``repair`` block names the method, the clean-up's reason, and the fidelity (Hausdorff
distances in metres, object frame; IoU); ``{"method": "none"}`` when the clean-up sufficed.

An object folder whose object.json has the same source sha256, config and layout
version is not rebuilt (:func:`prepare` reports it as skipped).
"""

from __future__ import annotations

import functools
import json
import re
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from gpnet.config import StageConfig, require, require_non_negative, require_positive
from gpnet.errors import FileFormatError, GpnetError, MeshError
from gpnet.io import atomic_directory, bytes_sha256, file_sha256, write_json
from gpnet.objects.decompose import DECOMPOSITION_METHODS, decompose, is_convex
from gpnet.objects.loading import MESH_SUFFIXES, load_obj_groups, read_raw_mesh, repair_mesh
from gpnet.objects.normalise import SCALE_POLICIES, NormalisationWarning, apply_similarity, normalise_mesh, transform_matrix
from gpnet.objects.physics import mass_properties
from gpnet.objects.repair import MAX_HAUSDORFF, MIN_IOU, VOXELS, RepairResult, repair_solid, union_meshes
from gpnet.objects.urdf import obj_text, urdf_text
from gpnet.parallel import parallel_map

LAYOUT_VERSION = 1
MESH_FILE, COLLISION_FILE, URDF_FILE, METADATA_FILE = "mesh.obj", "collision.obj", "object.urdf", "object.json"


@dataclass(frozen=True)
class ObjectConfig(StageConfig):
    """Config of the objects stage (units: metres, kg/m^3).

    density: kg/m^3 of the solid; friction / spinning_friction / rolling_friction:
    pybullet contact coefficients written to the URDF; min_side / max_side: the seed's
    size rule; scale_policy: "clamp" | "fit" | "none" (see :mod:`gpnet.objects.normalise`);
    side_margin: relative safety margin inside the size limits; decomposition:
    "auto" | "vhacd" | "coacd" | "none"; convex_tolerance: metres a part may deviate
    from its hull and still count as convex; vhacd_resolution / coacd_threshold: method
    parameters; max_parts: most CoACD hulls per mesh; keep_convex_groups: use an OBJ's convex groups as the parts;
    max_hole_fraction: largest hole perimeter the strict clean-up fills, as a fraction of the bbox
    diagonal; repair: repair what the clean-up refuses (false: refuse it);
    repair_max_hausdorff: largest input-to-repair Hausdorff distance, as a fraction of the bbox
    diagonal; repair_min_iou: smallest volume IoU of a repair with its input; repair_voxels:
    voxel-remesh cells along the longest side (see :mod:`gpnet.objects.repair`).
    """

    density: float = 2000.0
    friction: float = 0.5
    spinning_friction: float = 0.1
    rolling_friction: float = 0.1
    max_side: float = 0.150
    min_side: float = 0.060
    scale_policy: str = "clamp"
    side_margin: float = 1e-3
    decomposition: str = "auto"
    convex_tolerance: float = 1e-3
    vhacd_resolution: int = 100_000
    coacd_threshold: float = 0.05
    max_parts: int = 32
    keep_convex_groups: bool = True
    max_hole_fraction: float = 0.5
    repair: bool = True
    repair_max_hausdorff: float = MAX_HAUSDORFF
    repair_min_iou: float = MIN_IOU
    repair_voxels: int = VOXELS

    def validate(self) -> None:
        owner = "ObjectConfig"
        require_positive(owner, density=self.density, max_side=self.max_side, min_side=self.min_side,
                         convex_tolerance=self.convex_tolerance, coacd_threshold=self.coacd_threshold)
        require_non_negative(owner, friction=self.friction, spinning_friction=self.spinning_friction,
                             rolling_friction=self.rolling_friction, side_margin=self.side_margin,
                             max_hole_fraction=self.max_hole_fraction)
        require(self.min_side < self.max_side, owner, f"min_side ({self.min_side}) must be < max_side ({self.max_side})")
        require(self.side_margin < 0.5, owner, f"side_margin must be < 0.5, got {self.side_margin}")
        require(self.scale_policy in SCALE_POLICIES, owner, f"scale_policy must be one of {', '.join(SCALE_POLICIES)}, got {self.scale_policy!r}")
        require(self.decomposition in DECOMPOSITION_METHODS, owner,
                f"decomposition must be one of {', '.join(DECOMPOSITION_METHODS)}, got {self.decomposition!r}")
        require(isinstance(self.vhacd_resolution, int) and not isinstance(self.vhacd_resolution, bool)
                and 10_000 <= self.vhacd_resolution <= 64_000_000, owner,
                f"vhacd_resolution must be an integer in [10000, 64000000], got {self.vhacd_resolution!r}")
        require(isinstance(self.max_parts, int) and not isinstance(self.max_parts, bool) and self.max_parts >= 1, owner,
                f"max_parts must be an integer >= 1, got {self.max_parts!r}")
        require(isinstance(self.keep_convex_groups, bool), owner, "keep_convex_groups must be true or false")
        require(isinstance(self.repair, bool), owner, "repair must be true or false")
        require_positive(owner, repair_max_hausdorff=self.repair_max_hausdorff)
        require(0.0 <= self.repair_min_iou <= 1.0, owner, f"repair_min_iou must be in [0, 1], got {self.repair_min_iou!r}")
        require(isinstance(self.repair_voxels, int) and not isinstance(self.repair_voxels, bool)
                and 8 <= self.repair_voxels <= 512, owner,
                f"repair_voxels must be an integer in [8, 512], got {self.repair_voxels!r}")


@dataclass(frozen=True, eq=False)
class PreparedObject:
    """A prepared object folder (see the module docstring). Arrays: ``com`` (3,) m and
    ``inertia`` (3, 3) kg m^2 about the COM, both in the object frame; ``mass`` kg;
    ``scale``: factor applied to the source; the meshes load lazily."""

    object_id: str
    root: Path
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    friction: float
    spinning_friction: float
    rolling_friction: float
    density: float
    scale: float
    source_sha256: str
    config: ObjectConfig

    @property
    def mesh_path(self) -> Path:
        return self.root / MESH_FILE

    @property
    def collision_path(self) -> Path:
        return self.root / COLLISION_FILE

    @property
    def urdf_path(self) -> Path:
        return self.root / URDF_FILE

    @property
    def metadata_path(self) -> Path:
        return self.root / METADATA_FILE

    @functools.cached_property
    def metadata(self) -> dict[str, Any]:
        return json.loads(self.metadata_path.read_text())

    @functools.cached_property
    def mesh(self) -> trimesh.Trimesh:
        """Normalised visual mesh, object frame, metres."""
        groups = load_obj_groups(self.mesh_path)
        return groups[0] if len(groups) == 1 else trimesh.util.concatenate(groups)

    @functools.cached_property
    def collision_parts(self) -> list[trimesh.Trimesh]:
        """Convex collision parts, object frame, metres."""
        return load_obj_groups(self.collision_path)


@dataclass(frozen=True)
class PrepareResult:
    """Outcome of :func:`prepare`: the object, whether it was already there, and times (s)."""

    object: PreparedObject
    skipped: bool
    seconds: float
    decomposition_seconds: float


def sanitise_object_id(name: str) -> str:
    """A folder-safe id: characters outside ``[A-Za-z0-9._-]`` become ``_``."""
    cleaned = re.sub(r"[^A-Za-z0-9._-]", "_", name).strip("._")
    return cleaned or "object"


def load_prepared(folder: str | Path) -> PreparedObject:
    """Read a prepared object folder; raises :class:`FileFormatError` if it is incomplete."""
    folder = Path(folder)
    meta_path = folder / METADATA_FILE
    for name in (METADATA_FILE, MESH_FILE, COLLISION_FILE, URDF_FILE):
        if not (folder / name).is_file():
            raise FileFormatError(f"{folder}: not a prepared object (missing {name})")
    try:
        meta = json.loads(meta_path.read_text())
        return PreparedObject(
            object_id=str(meta["object_id"]),
            root=folder,
            mass=float(meta["mass"]),
            com=np.asarray(meta["com"], dtype=np.float64).reshape(3),
            inertia=np.asarray(meta["inertia"], dtype=np.float64).reshape(3, 3),
            friction=float(meta["friction"]["lateral"]),
            spinning_friction=float(meta["friction"]["spinning"]),
            rolling_friction=float(meta["friction"]["rolling"]),
            density=float(meta["density"]),
            scale=float(meta["scale"]),
            source_sha256=str(meta["source"]["sha256"]),
            config=ObjectConfig.from_dict(meta["config"]),
        )
    except (KeyError, TypeError, ValueError, json.JSONDecodeError) as exc:
        raise FileFormatError(f"{meta_path}: invalid prepared-object metadata ({type(exc).__name__}: {exc})") from None


def _already_prepared(folder: Path, sha256: str, config: ObjectConfig) -> bool:
    try:
        meta = json.loads((folder / METADATA_FILE).read_text())
    except (OSError, json.JSONDecodeError):
        return False
    return (
        meta.get("layout_version") == LAYOUT_VERSION
        and meta.get("source", {}).get("sha256") == sha256
        and meta.get("config") == config.to_dict()
        and all((folder / n).is_file() for n in (MESH_FILE, COLLISION_FILE, URDF_FILE))
    )


def _union(parts: list[trimesh.Trimesh]) -> tuple[trimesh.Trimesh, str]:
    """Boolean union (closed, no double-counted overlaps), else the concatenation."""
    return union_meshes(parts)


def _repair(mesh: trimesh.Trimesh, name, config: ObjectConfig) -> RepairResult:
    return repair_solid(mesh, name, max_hole_fraction=config.max_hole_fraction, max_hausdorff=config.repair_max_hausdorff,
                        min_iou=config.repair_min_iou, voxels=config.repair_voxels, enabled=config.repair)


def _source_geometry(source: Path | trimesh.Trimesh, name: str, config: ObjectConfig, parts=None):
    """(visual mesh in source units, convex-group parts or None, input kind, RepairResult)."""
    if isinstance(source, trimesh.Trimesh):
        repaired = _repair(source, name, config)
        if parts and config.keep_convex_groups:
            groups = [repair_mesh(p, f"{name} (part {k})", config.max_hole_fraction) for k, p in enumerate(parts)]
            return repaired.mesh, groups, "mesh+parts", repaired
        return repaired.mesh, None, "mesh", repaired
    if config.keep_convex_groups and source.suffix.lower() == ".obj":
        groups = load_obj_groups(source)
        if len(groups) > 1:
            try:
                repaired = [repair_mesh(g, f"{source} (group {k})", config.max_hole_fraction) for k, g in enumerate(groups)]
            except MeshError:  # groups that are not closed solids: treat the file as one mesh
                repaired = None
            if repaired is not None:
                visual, how = _union(repaired)
                return visual, repaired, f"obj-groups ({how})", RepairResult(visual, "none")
    result = _repair(read_raw_mesh(source), source, config)
    if result.method == "bodies":
        # The bodies as stored (e.g. closed parts that touch, non-manifold once merged),
        # each made closed alone and then united; they are the parts' starting point.
        return result.mesh, (result.bodies if config.keep_convex_groups else None), f"bodies ({result.united})", result
    return result.mesh, None, "mesh", result


def _collision_parts(visual: trimesh.Trimesh, groups: list[trimesh.Trimesh] | None, config: ObjectConfig, cache_dir):
    """(parts, method label, decomposition seconds, cached)."""
    kwargs = dict(convex_tolerance=config.convex_tolerance, vhacd_resolution=config.vhacd_resolution,
                  coacd_threshold=config.coacd_threshold, max_parts=config.max_parts, cache_dir=cache_dir)
    if groups is None or is_convex(visual, config.convex_tolerance):  # convex inputs stay one part
        result = decompose(visual, config.decomposition, **kwargs)
        return result.parts, result.method, result.seconds, result.cached
    parts, methods, seconds, cached = [], set(), 0.0, True
    for group in groups:
        if is_convex(group, config.convex_tolerance):
            parts.append(group)
            methods.add("convex-groups")
            continue
        result = decompose(group, config.decomposition, **kwargs)
        parts.extend(result.parts)
        methods.add(result.method)
        seconds += result.seconds
        cached &= result.cached
    return parts, "+".join(sorted(methods)), seconds, cached and seconds > 0


def prepare(
    source: str | Path | trimesh.Trimesh,
    out_root: str | Path,
    config: ObjectConfig | None = None,
    object_id: str | None = None,
    *,
    cache_dir: str | Path | None = None,
    force: bool = False,
    parts: list[trimesh.Trimesh] | None = None,
) -> PrepareResult:
    """Prepare one object (see the module docstring); returns a :class:`PrepareResult`.

    ``source`` is a mesh file or an in-memory mesh (then ``object_id`` is required and
    the hash is over its vertex and face arrays). An in-memory mesh may come with its
    own convex ``parts`` (same frame; e.g. from :func:`gpnet.objects.synth.synthesize_objects`),
    treated like the convex groups of an OBJ file. Raises :class:`MeshError` (naming the
    file and the reason) for input that cannot be made into an object; nothing is
    written then.
    """
    start = time.perf_counter()
    config = config or ObjectConfig()
    if isinstance(source, trimesh.Trimesh):
        if object_id is None:
            raise MeshError("prepare: an in-memory mesh needs an object_id")
        source_name = f"<mesh {object_id}>"
        arrays = [source] + list(parts or [])
        sha256 = bytes_sha256(b"".join(
            np.ascontiguousarray(m.vertices, "<f8").tobytes() + np.ascontiguousarray(m.faces, "<i8").tobytes() for m in arrays
        ))
    else:
        if parts is not None:
            raise MeshError("prepare: parts can only accompany an in-memory mesh")
        source = Path(source)
        if not source.is_file():
            raise MeshError(f"{source}: file not found")
        source_name = str(source)
        sha256 = file_sha256(source)
    object_id = sanitise_object_id(object_id if object_id is not None else source.stem)
    folder = Path(out_root) / object_id
    if not force and _already_prepared(folder, sha256, config):
        return PrepareResult(load_prepared(folder), skipped=True, seconds=time.perf_counter() - start, decomposition_seconds=0.0)

    visual_src, groups_src, input_kind, repair = _source_geometry(source, source_name, config, parts)
    visual, scale, translation, warning = normalise_mesh(
        visual_src, config.min_side, config.max_side, config.scale_policy, config.side_margin
    )
    groups = [apply_similarity(g, scale, translation) for g in groups_src] if groups_src is not None else None
    parts, method, decomposition_seconds, cached = _collision_parts(visual, groups, config, cache_dir)
    props = mass_properties(visual, config.density)
    warning_list = [warning] if warning else []
    if warning:
        warnings.warn(f"{source_name}: {warning}", NormalisationWarning, stacklevel=2)

    from gpnet import __version__

    metadata = {
        "layout_version": LAYOUT_VERSION,
        "gpnet_version": __version__,
        "object_id": object_id,
        "source": {"path": source_name, "sha256": sha256, "input": input_kind},
        "frame": "object frame: normalised mesh, axis-aligned bounding-box centre at the origin, source axes",
        "scale": scale,
        "translation": translation.tolist(),
        "source_to_object": transform_matrix(scale, translation).tolist(),
        "extents": visual.extents.tolist(),
        "volume": props.volume,
        "density": config.density,
        "mass": props.mass,
        "com": props.com.tolist(),
        "inertia": props.inertia.tolist(),
        "friction": {"lateral": config.friction, "spinning": config.spinning_friction, "rolling": config.rolling_friction},
        "visual": {"vertices": int(len(visual.vertices)), "faces": int(len(visual.faces)), "watertight": bool(visual.is_watertight)},
        "collision": {"parts": len(parts), "method": method, "seconds": decomposition_seconds, "cached": bool(cached)},
        "repair": repair.as_dict(scale, config.repair_max_hausdorff, config.repair_min_iou),
        "warnings": warning_list,
        "config": config.to_dict(),
    }
    with atomic_directory(folder) as tmp:
        (tmp / MESH_FILE).write_text(obj_text([visual], "mesh"))
        (tmp / COLLISION_FILE).write_text(obj_text(parts, "part"))
        (tmp / URDF_FILE).write_text(
            urdf_text(object_id, props.mass, props.com, props.inertia, config.friction,
                      config.spinning_friction, config.rolling_friction, MESH_FILE, COLLISION_FILE)
        )
        metadata["timing"] = {"total_seconds": time.perf_counter() - start, "decomposition_seconds": decomposition_seconds}
        write_json(tmp / METADATA_FILE, metadata)
    return PrepareResult(load_prepared(folder), skipped=False, seconds=time.perf_counter() - start,
                         decomposition_seconds=0.0 if cached else decomposition_seconds)


def prepare_object(
    mesh_path: str | Path | trimesh.Trimesh,
    out_root: str | Path,
    config: ObjectConfig | None = None,
    object_id: str | None = None,
    *,
    cache_dir: str | Path | None = None,
    force: bool = False,
    parts: list[trimesh.Trimesh] | None = None,
) -> PreparedObject:
    """Prepare ``mesh_path`` into ``out_root/<object_id>/`` and return it (see :func:`prepare`)."""
    return prepare(mesh_path, out_root, config, object_id, cache_dir=cache_dir, force=force, parts=parts).object


def find_mesh_files(inputs: list[str | Path]) -> list[Path]:
    """Mesh files named directly, plus those (recursively, sorted) inside named folders."""
    found: list[Path] = []
    for item in inputs:
        item = Path(item)
        if item.is_dir():
            found.extend(sorted(p for p in item.rglob("*") if p.is_file() and p.suffix.lower() in MESH_SUFFIXES))
        else:
            found.append(item)
    return found


@dataclass(frozen=True)
class BatchItem:
    """One line of a batch: source, id, status ("prepared" | "skipped" | "failed"),
    message (the reason when failed), seconds, decomposition seconds, parts."""

    source: str
    object_id: str
    status: str
    message: str = ""
    seconds: float = 0.0
    decomposition_seconds: float = 0.0
    parts: int = 0


def prepare_one_item(source: str, out_root: str, config_dict: dict, object_id: str, cache_dir: str | None, force: bool) -> BatchItem:
    """Process-pool worker: never raises for bad input, reports it as "failed"."""
    config = ObjectConfig.from_dict(config_dict)
    start = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NormalisationWarning)
            result = prepare(source, out_root, config, object_id, cache_dir=cache_dir, force=force)
    except GpnetError as exc:
        return BatchItem(source, object_id, "failed", str(exc), time.perf_counter() - start)
    except Exception as exc:  # a library bug on odd input must not stop the batch
        return BatchItem(source, object_id, "failed", f"{source}: unexpected {type(exc).__name__}: {exc}", time.perf_counter() - start)
    return BatchItem(source, object_id, "skipped" if result.skipped else "prepared",
                     "; ".join(result.object.metadata.get("warnings", [])), result.seconds,
                     result.decomposition_seconds, int(result.object.metadata["collision"]["parts"]))


def prepare_batch(
    sources: list[str | Path],
    out_root: str | Path,
    config: ObjectConfig | None = None,
    *,
    jobs: int = 1,
    cache_dir: str | Path | None = None,
    force: bool = False,
    object_ids: list[str] | None = None,
):
    """Prepare many objects; yields one :class:`BatchItem` per source as each finishes.

    Failures are yielded (never raised) so the batch goes on. Two sources mapping to
    the same object id: the later one fails with a message naming both. ``jobs`` > 1
    uses a process pool (:func:`gpnet.parallel.parallel_map`).
    """
    config = config or ObjectConfig()
    ids = object_ids or [sanitise_object_id(Path(s).stem) for s in sources]
    seen: dict[str, str] = {}
    tasks = []
    for source, oid in zip(sources, ids):
        if oid in seen:
            yield BatchItem(str(source), oid, "failed", f"{source}: object id {oid!r} already used by {seen[oid]}")
            continue
        seen[oid] = str(source)
        tasks.append((str(source), str(out_root), config.to_dict(), oid, None if cache_dir is None else str(cache_dir), force))
    for _, item in parallel_map(prepare_one_item, tasks, jobs if len(tasks) > 1 else 1):
        yield item
