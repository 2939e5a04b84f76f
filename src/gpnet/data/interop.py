"""Export to / import from other grasp-dataset layouts.

ACRONYM-style HDF5 (one file per object)
    ``grasps/transforms`` (N, 4, 4) object ← gripper (the mesh frame, as ACRONYM stores
    them), ``grasps/qualities/flex/object_in_gripper`` (N,) success (0/1), plus ``epsilon``;
    ``object/file``, ``object/scale``, ``object/mass``, ``object/friction``.

    Gripper frames.  gpnet's export writes gpnet's gripper frame (X closing, Z from the
    fingertips to the palm, origin at the contact midpoint) and says so with
    ``grasps.attrs['centre_convention']``.  ACRONYM's own files carry no such attribute:
    their transforms are in ACRONYM's Franka gripper frame -- origin at the hand's base,
    **+Z the approach** (towards the fingertips, which reach z = 0.112 m), X the closing
    axis (fingers at x = ±0.041 m) -- and the centre between the finger pads lies
    ``ACRONYM_GRIPPER_DEPTH`` = 0.1034 m along +Z (the Franka hand's TCP; the depth
    Contact-GraspNet uses for ACRONYM).  :func:`import_acronym` maps such a pose to gpnet's
    by ``centre = t + 0.1034 z_a`` and ``R_gpnet = R_acronym diag(1, -1, -1)`` (X kept, Y and
    Z reversed: gpnet's approach is -Z).  Their poses are in the frame of the mesh file
    ``object/file`` scaled by ``object/scale`` (metres), not gpnet's prepared object frame;
    widths are not stored (NaN).

GPNet annotation layout (the released GPNet dataset's ``annotations/`` folder)
    ``candidate/<id>_c.npy`` (N, 3) centres (SIMULATOR convention, as released),
    ``candidate/<id>_q.npy`` (N, 4) quaternions (w, x, y, z), ``candidate/<id>_d.npy`` (N,)
    widths, ``candidate/<id>_contact.npy`` (N, 2, 3) contacts, ``candidate/<id>_cos.npy``
    (N,) cos θ, ``simulateResult/<id>.npy`` (N,) bool success — all in the scene's world
    frame (object at rest on z = 0, as GPNet's objects stand).  A dataset with several
    scenes per object exports one id per scene, ``<id>_scene<k>``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from gpnet.data.records import DatasetError, ObjectRecord, read_record
from gpnet.errors import FileFormatError
from gpnet.grasp import CentreConvention, Grasps, read_acronym_h5, write_acronym_h5

ACRONYM_SUCCESS = "flex/object_in_gripper"
ACRONYM_GRIPPER_DEPTH = 0.1034                  # m, hand base -> centre between the pads, along +Z
ACRONYM_TO_GPNET = np.diag([1.0, -1.0, -1.0])   # gpnet gripper axes in ACRONYM's gripper frame


def acronym_to_gpnet_poses(transforms: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """ACRONYM Franka poses ``(N, 4, 4)`` object ← gripper (m) -> gpnet MIDPOINT centres
    ``(N, 3)`` and rotations ``(N, 3, 3)`` in the same object frame (module docstring)."""
    t = np.asarray(transforms, dtype=np.float64).reshape(-1, 4, 4)
    rotations = t[:, :3, :3] @ ACRONYM_TO_GPNET
    centres = t[:, :3, 3] + ACRONYM_GRIPPER_DEPTH * t[:, :3, 2]
    return centres, rotations


def gpnet_to_acronym_poses(grasps: Grasps) -> np.ndarray:
    """Inverse of :func:`acronym_to_gpnet_poses`: ``(N, 4, 4)`` ACRONYM Franka poses."""
    out = np.tile(np.eye(4), (len(grasps), 1, 1))
    out[:, :3, :3] = grasps.rotations @ ACRONYM_TO_GPNET.T
    out[:, :3, 3] = grasps.centres - ACRONYM_GRIPPER_DEPTH * out[:, :3, 2]
    return out


def record_grasps(record: ObjectRecord, scene: int | None = None) -> tuple[Grasps, np.ndarray]:
    """Candidates of a record as world-frame :class:`Grasps` and success ``(M,)`` bool."""
    c = record.candidates
    sel = np.ones(len(c["scene"]), bool) if scene is None else c["scene"] == scene
    grasps = Grasps.from_centre_quaternion(c["centres"][sel], c["quaternions"][sel], widths=c["widths"][sel],
                                           contacts=c["contacts"][sel], normals=c["normals"][sel],
                                           scores=c["epsilon"][sel], groups=c["pair"][sel])
    return grasps, c["success"][sel]


def _object_files(dataset: Path) -> list[Path]:
    files = sorted((dataset / "objects").glob("*.h5"))
    if not files:
        raise DatasetError(f"{dataset}: no objects/*.h5 (not a gpnet dataset?)")
    return files


def export_acronym(dataset: str | os.PathLike, out: str | os.PathLike) -> list[Path]:
    """One ACRONYM-style file per object (grasps of all scenes, in the object frame)."""
    written = []
    for path in _object_files(Path(dataset)):
        record = read_record(path, with_images=False)
        parts, success = [], []
        for s, pose in enumerate(record.scene_poses):
            grasps, ok = record_grasps(record, s)
            parts.append(grasps.transformed(np.linalg.inv(pose)))
            success.append(ok)
        grasps = Grasps.concatenate(parts)
        ok = np.concatenate(success) if success else np.zeros(0, bool)
        target = Path(out) / f"{record.object_id}.h5"
        write_acronym_h5(target, grasps, record.object_id,
                         {ACRONYM_SUCCESS: ok.astype(np.int64), "epsilon": grasps.scores})
        _add_acronym_object_attrs(target, record)
        written.append(target)
    return written


def _add_acronym_object_attrs(path: Path, record: ObjectRecord) -> None:
    import h5py

    from gpnet.io.atomic import atomic_path
    import shutil

    with atomic_path(path) as tmp:
        shutil.copyfile(path, tmp)
        with h5py.File(tmp, "a") as f:
            obj = f.create_group("object")
            obj.create_dataset("file", data=str(record.object_attrs.get("source", record.object_id)))
            obj.create_dataset("scale", data=float(record.object_attrs.get("scale", 1.0)))
            obj.create_dataset("mass", data=float(record.object_attrs.get("mass", 0.0)))
            obj.create_dataset("friction", data=float(record.object_attrs.get("friction", 0.5)))


def _is_acronym_frame(path) -> bool:
    """True for ACRONYM's own files (no gpnet ``centre_convention`` on ``grasps``)."""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            return "grasps" in f and "centre_convention" not in f["grasps"].attrs
    except OSError:
        return False  # read_acronym_h5 names the problem


def import_acronym(paths: list[str | os.PathLike]) -> dict[str, tuple[Grasps, np.ndarray]]:
    """``{object_id: (grasps (object frame, gpnet's gripper frame), success (N,) bool)}``
    from ACRONYM files (Franka frame, converted) or gpnet's ACRONYM-style export."""
    out = {}
    for path in paths:
        object_id, grasps, qualities = read_acronym_h5(path)
        if _is_acronym_frame(path):
            centres, rotations = acronym_to_gpnet_poses(grasps.matrices())  # read as stored
            grasps = Grasps(centres, rotations, widths=grasps.widths, contacts=grasps.contacts, normals=grasps.normals,
                            scores=grasps.scores, groups=grasps.groups)
        if ACRONYM_SUCCESS in qualities:
            success = np.asarray(qualities[ACRONYM_SUCCESS]) > 0
        elif "success" in qualities:
            success = np.asarray(qualities["success"]) > 0
        else:
            raise FileFormatError(f"{path}: no grasps/qualities/{ACRONYM_SUCCESS} (success labels)")
        out[object_id or Path(path).stem] = (grasps, success)
    return out


def export_gpnet_annotations(dataset: str | os.PathLike, out: str | os.PathLike) -> list[str]:
    """Write GPNet's ``annotations/`` layout (see the module docstring); returns the ids."""
    from gpnet.io.atomic import atomic_write

    out = Path(out)
    ids = []
    for path in _object_files(Path(dataset)):
        record = read_record(path, with_images=False)
        scenes = len(record.scene_poses)
        for s in range(scenes):
            grasps, success = record_grasps(record, s)
            name = record.object_id if scenes == 1 else f"{record.object_id}_scene{s}"
            arrays = {
                f"candidate/{name}_c.npy": grasps.centres_in(CentreConvention.SIMULATOR),
                f"candidate/{name}_q.npy": grasps.quaternions,
                f"candidate/{name}_d.npy": grasps.widths,
                f"candidate/{name}_contact.npy": grasps.contacts,
                f"candidate/{name}_cos.npy": np.cos(grasps.pitches()),
                f"simulateResult/{name}.npy": success.astype(bool),
            }
            for rel, array in arrays.items():
                with atomic_write(out / rel) as handle:
                    np.save(handle, array)
            ids.append(name)
    return ids


def import_gpnet_annotations(root: str | os.PathLike) -> dict[str, tuple[Grasps, np.ndarray]]:
    """``{object_id: (grasps (world frame), success)}`` from GPNet's ``annotations/`` layout."""
    root = Path(root)
    candidate = root / "candidate"
    if not candidate.is_dir() or not (root / "simulateResult").is_dir():
        raise FileFormatError(f"{root}: expected candidate/ and simulateResult/ folders (GPNet annotations)")
    out = {}
    for centres_file in sorted(candidate.glob("*_c.npy")):
        name = centres_file.name[: -len("_c.npy")]
        try:
            centres = np.load(centres_file)
            quats = np.load(candidate / f"{name}_q.npy")
            widths = np.load(candidate / f"{name}_d.npy")
            contacts_file = candidate / f"{name}_contact.npy"
            contacts = np.load(contacts_file) if contacts_file.is_file() else None
            success = np.load(root / "simulateResult" / f"{name}.npy").reshape(-1).astype(bool)
        except (OSError, ValueError) as exc:
            raise FileFormatError(f"{root}: object {name}: {exc}") from None
        if not (len(centres) == len(quats) == len(widths) == len(success)):
            raise FileFormatError(f"{root}: object {name}: arrays of different lengths")
        grasps = Grasps.from_centre_quaternion(centres, quats, widths=widths.reshape(-1), contacts=contacts,
                                               convention=CentreConvention.SIMULATOR)
        out[name] = (grasps, success)
    if not out:
        raise FileFormatError(f"{root}/candidate: no <id>_c.npy files")
    return out
