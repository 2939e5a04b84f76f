"""Readers for what evaluation takes from files: predictions, per-grasp qualities, point
clouds, precomputed observations, and ground truth from a gpnet dataset.

Each raises a :mod:`gpnet.errors` subclass naming the file (and line, for text) on bad input.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from gpnet.errors import FileFormatError, InputError
from gpnet.grasp import Grasps, read_grasp_set_attrs, read_grasp_sets

#: File attribute holding the ``{code: name}`` of a grasp file's ``outcome`` quality.
OUTCOME_NAMES_ATTR = "outcome_names"


def load_predictions(path: str | os.PathLike) -> dict[str, Grasps]:
    """``{object_id: grasps}`` from a ``.txt`` (GPNet text) or ``.h5`` (gpnet sets) file.

    Raises :class:`FileFormatError` for a missing, empty or malformed file (the text reader
    names the line), or one that holds no object at all.
    """
    path = Path(path)
    if path.is_file() and path.stat().st_size == 0:
        raise FileFormatError(f"{path}: empty predictions file")
    sets = read_grasp_sets(path)
    if not sets:
        raise FileFormatError(f"{path}: no objects in the predictions file")
    return sets


def read_quality(path: str | os.PathLike, name: str) -> dict[str, np.ndarray]:
    """``{object_id: values (N,)}`` of ``grasps/qualities/<name>`` in a gpnet ``.h5`` grasp file
    (objects lacking it are left out; a ``.txt`` file has no qualities: ``{}``)."""
    path = Path(path)
    if path.suffix.lower() not in (".h5", ".hdf5"):
        return {}
    import h5py

    key = f"grasps/qualities/{name}"
    out: dict[str, np.ndarray] = {}
    try:
        with h5py.File(path, "r") as f:
            if "grasps" in f:  # one-object ACRONYM-style file, id as read_grasp_sets names it
                if key in f:
                    out[str(f.attrs.get("object_id", "")) or path.stem] = np.asarray(f[key])
            else:
                for object_id in f.keys():
                    if key in f[object_id]:
                        out[object_id] = np.asarray(f[object_id][key])
    except OSError as exc:
        raise FileFormatError(f"{path}: not a readable HDF5 file ({exc})") from None
    return out


def outcome_names_attrs(names: dict[int, str]) -> dict[str, str]:
    """The file attributes (for :func:`gpnet.grasp.write_grasp_sets`) recording the names of
    the ``outcome`` codes, so that a viewer can label them without knowing the simulator."""
    import json

    return {OUTCOME_NAMES_ATTR: json.dumps({str(int(k)): str(v) for k, v in sorted(names.items())})}


def read_outcome_names(path: str | os.PathLike) -> dict[int, str]:
    """``{code: name}`` of a grasp file's ``outcome`` quality (``{}`` when it records none)."""
    import json

    raw = read_grasp_set_attrs(path).get(OUTCOME_NAMES_ATTR)
    try:
        return {int(k): str(v) for k, v in json.loads(raw).items()} if raw else {}
    except (ValueError, AttributeError):
        return {}


#: Key pattern of an observations file: ``<object_id>/view<k>/points`` (and ``/camera``).
def load_observations(path: str | os.PathLike):
    """Precomputed observations from an ``.npz`` with arrays ``<object_id>/view<k>/points``
    ``(P, 3)`` and optionally ``<object_id>/view<k>/camera`` ``(3,)`` (m, world frame)."""
    from gpnet.evaluate.planners import Observation

    path = Path(path)
    if not path.is_file():
        raise FileFormatError(f"{path}: no such file")
    try:
        data = np.load(path, allow_pickle=False)
    except (ValueError, OSError) as exc:
        raise FileFormatError(f"{path}: not a readable .npz ({exc})") from None
    found = []
    with data:
        for key in sorted(data.files):
            parts = key.split("/")
            if len(parts) != 3 or not parts[1].startswith("view") or parts[2] not in ("points", "camera"):
                raise FileFormatError(f"{path}: unexpected array {key!r} (want <object_id>/view<k>/points)")
            if parts[2] != "points":
                continue
            try:
                view = int(parts[1][4:])
            except ValueError:
                raise FileFormatError(f"{path}: bad view index in {key!r}") from None
            camera_key = f"{parts[0]}/{parts[1]}/camera"
            camera = data[camera_key] if camera_key in data.files else None
            try:
                found.append(Observation(parts[0], data[key], camera, view))
            except InputError as exc:
                raise FileFormatError(f"{path}: {exc}") from None
    if not found:
        raise FileFormatError(f"{path}: no observations")
    return sorted(found, key=lambda o: (o.object_id, o.view))


def save_observations(path: str | os.PathLike, observations) -> None:
    """Write observations in the layout :func:`load_observations` reads, atomically."""
    from gpnet.io.atomic import atomic_write

    arrays = {}
    for obs in observations:
        arrays[f"{obs.object_id}/view{obs.view}/points"] = obs.points
        if obs.camera_position is not None:
            arrays[f"{obs.object_id}/view{obs.view}/camera"] = obs.camera_position
    with atomic_write(path) as handle:
        np.savez_compressed(handle, **arrays)


class DatasetGroundTruth:
    """Ground truth from a gpnet dataset folder (``objects/*.h5`` records).

    Ids follow :func:`gpnet.data.interop.export_gpnet_annotations`: the object id, or
    ``<object_id>_scene<k>`` for objects with several scenes (grasps in that scene's world
    frame).  ``split`` (``train``/``test``) restricts to the dataset's split file.
    ``gripper``: the gripper the dataset's candidates were simulated with (its config's).
    """

    def __init__(self, root: str | os.PathLike, split: str | None = None):
        from gpnet.data.interop import record_grasps
        from gpnet.data.records import read_record

        root = Path(root)
        files = sorted((root / "objects").glob("*.h5"))
        if not files:
            raise InputError(f"{root}: no objects/*.h5 (not a gpnet dataset?)")
        keep = None
        if split is not None:
            from gpnet.data.splits import split_object_ids

            keep = set(split_object_ids(root, split))
        self.root = root
        self.gripper: str | None = None
        self._sets: dict[str, tuple[Grasps, np.ndarray]] = {}
        self._scenes: dict[str, tuple[str, np.ndarray]] = {}
        for path in files:
            record = read_record(path, with_images=False)
            if keep is not None and record.object_id not in keep:
                continue
            self.gripper = self.gripper or record.config.get("gripper")
            scenes = len(record.scene_poses)
            for s in range(scenes):
                name = record.object_id if scenes == 1 else f"{record.object_id}_scene{s}"
                grasps, success = record_grasps(record, s)
                self._sets[name] = (grasps, np.asarray(success, dtype=bool))
                self._scenes[name] = (record.object_id, np.asarray(record.scene_poses[s], dtype=np.float64))
        if not self._sets:
            raise InputError(f"{root}: no objects{f' in split {split!r}' if split else ''}")

    def object_ids(self) -> list[str]:
        return list(self._sets)

    def grasps(self, object_id: str) -> tuple[Grasps, np.ndarray]:
        if object_id not in self._sets:
            raise InputError(f"dataset: no ground truth for object {object_id!r}")
        return self._sets[object_id]

    def sim_target(self, object_id: str):
        """The :class:`gpnet.sim.SimTarget` of an evaluated id: the prepared object from the
        dataset's ``prepared/<object_id>/`` folder at the scene's pose (either protocol)."""
        from gpnet.objects.prepare import load_prepared
        from gpnet.sim import SimTarget

        if object_id not in self._scenes:
            raise InputError(f"dataset: no scene for object {object_id!r}")
        name, pose = self._scenes[object_id]
        return SimTarget.scene(load_prepared(self.root / "prepared" / name), pose, name=object_id)


class RestrictedGroundTruth:
    """A :class:`~gpnet.evaluate.rule.GroundTruthSource` limited to ``object_ids`` (each must be known)."""

    def __init__(self, source, object_ids: list[str], source_name: str = "the ground truth"):
        known = set(source.object_ids())
        lacking = [i for i in object_ids if i not in known]
        if lacking:
            shown = ", ".join(lacking[:5]) + (f" and {len(lacking) - 5} more" if len(lacking) > 5 else "")
            raise InputError(f"{source_name} has no grasps for {len(lacking)} evaluated object(s): {shown}")
        self._source = source
        self._ids = list(object_ids)

    def object_ids(self) -> list[str]:
        return list(self._ids)

    def grasps(self, object_id: str) -> tuple[Grasps, np.ndarray]:
        return self._source.grasps(object_id)
