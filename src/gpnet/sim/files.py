"""``gpnet.simulate(...)``: grasp files (or sets) through a physics protocol, success@k % and
a per-grasp outcome table (``gpnet simulate``).

* ``protocol="gpnet"`` (default): GPNet's public simulator test (:mod:`gpnet.sim.gpnet_protocol`)
  on ``objects/<object_id>.obj`` meshes used as they are.
* ``protocol="seed"``: the seed's annotation protocol (:mod:`gpnet.sim.seed_protocol`) on
  prepared objects ``objects/<object_id>/``, placed by ``pose`` (:data:`POSES`): at the
  scene pose the grasp file stores with an object's grasps (``gpnet.sample`` writes it; the
  grasps are then in that scene's world frame), else at its first stable pose seeded by
  ``scene_seed`` with the grasps in the object frame moving with it (``"stable"`` always
  does this), or standing as the source mesh stood (``"as-is"``: e.g. predictions made on a
  view of the mesh as given).

Grasps are taken in file order, which is score order (best first).  success@k % of an
object is the share of successes among its first ``n_k`` grasps, ``n_k`` by ``top_k_rule``
(:mod:`gpnet.evaluate.topk`); the mean is over objects.  Workers
(:func:`gpnet.sim.run_batches`) never change the outcomes.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from gpnet.errors import GpnetError
from gpnet.evaluate.topk import SIM_TOP_K_RULE
from gpnet.gripper import DEFAULT_GRIPPER
from gpnet.sim.engines import DEFAULT_ENGINE

#: The success@k levels (percent) reported.
TOP_K = (10, 30, 50, 100)
#: Where a prepared object stands under the seed protocol (module docstring).
POSES = ("auto", "stable", "as-is")
#: Per-grasp outcome table suffixes.
TABLE_SUFFIXES = (".csv", ".parquet")


def mesh_targets(objects: str | os.PathLike, object_ids) -> dict:
    """``{object_id: SimTarget}`` of ``objects/<object_id>.obj`` meshes used as they are."""
    from gpnet.sim import SimTarget

    objects = Path(objects)
    if not objects.is_dir():
        raise GpnetError(f"objects folder {objects}: not a folder")
    paths = {oid: objects / f"{oid}.obj" for oid in object_ids}
    missing = [oid for oid, p in paths.items() if not p.is_file()]
    if missing:
        more = f" (and {len(missing) - 3} more)" if len(missing) > 3 else ""
        raise GpnetError(f"objects folder {objects}: no mesh for object(s) {', '.join(missing[:3])}{more} "
                         f"(expected <object_id>.obj)")
    return {oid: SimTarget.from_mesh(path, oid) for oid, path in paths.items()}


def prepared_targets(objects: str | os.PathLike, object_ids, scene_seed: int = 0, pose: str = "auto",
                     scene_poses: Mapping[str, np.ndarray] | None = None) -> dict:
    """``{object_id: SimTarget}`` of prepared objects ``objects/<object_id>/``, placed by ``pose``
    (module docstring; ``scene_poses``: ``{object_id: (4, 4) world ← object}``, as
    :func:`gpnet.grasp.read_scene_poses` reads them from a grasp file)."""
    from gpnet.sim import SimTarget

    objects = Path(objects)
    if not objects.is_dir():
        raise GpnetError(f"objects folder {objects}: not a folder")
    folders = {oid: objects / oid for oid in object_ids}
    missing = [oid for oid, f in folders.items() if not (f / "object.json").is_file()]
    if missing:
        raise GpnetError(f"objects folder {objects}: no prepared object for {', '.join(missing[:3])}"
                         f"{' and more' if len(missing) > 3 else ''} (expected <object_id>/object.json "
                         f"from `gpnet objects prepare`)")
    check_pose(pose)
    targets = {}
    for oid, folder in folders.items():
        if pose == "as-is":
            from gpnet.objects import load_prepared

            to_object = np.asarray(load_prepared(folder).metadata["source_to_object"], dtype=np.float64)
            targets[oid] = SimTarget.scene(str(folder), np.linalg.inv(to_object), oid)
        elif pose == "auto" and scene_poses and oid in scene_poses:
            targets[oid] = SimTarget.scene(str(folder), scene_poses[oid], oid)
        else:
            targets[oid] = SimTarget.at_stable_pose(str(folder), scene_seed, oid)
    return targets


def check_pose(pose: str) -> None:
    if pose not in POSES:
        raise GpnetError(f"pose {pose!r}: use {', '.join(POSES)}")


def _require_pyarrow(path: Path) -> None:
    try:
        import pyarrow  # noqa: F401
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        raise GpnetError(f"{path}: writing Parquet needs pyarrow (pip install pyarrow), or use a .csv name") from None


def check_table_output(path: str | os.PathLike) -> None:
    """An outcome table (``.csv``, or ``.parquet`` with pyarrow) can be written at ``path``
    (checked before simulating; nothing written)."""
    from gpnet.io.outputs import check_output_file

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in TABLE_SUFFIXES:
        raise GpnetError(f"{path}: unknown table extension {path.suffix!r} (use .csv or .parquet)")
    if suffix == ".parquet":
        _require_pyarrow(path)
    check_output_file(path)


def write_outcome_table(path: str | os.PathLike, rows: dict[str, list]) -> None:
    """Per-grasp table ``{column: values}``, CSV or Parquet by extension, written atomically."""
    from gpnet.io.atomic import atomic_path, atomic_write_text

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".parquet":
        _require_pyarrow(path)
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table(rows)
        with atomic_path(path) as tmp:
            pq.write_table(table, str(tmp))
        return
    if suffix != ".csv":
        raise GpnetError(f"{path}: unknown table extension {suffix!r} (use .csv or .parquet)")
    import csv
    import io

    names = list(rows)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(names)
    writer.writerows(zip(*(rows[n] for n in names)))
    atomic_write_text(path, buffer.getvalue())


@dataclasses.dataclass(frozen=True, eq=False)
class SimulateResult:
    """Outcomes of every grasp, per object.

    Attributes:
        results: ``{object_id: gpnet.sim.TrialResults}`` (``outcome`` codes, ``labels``,
            ``success``, in the grasps' order).
        success: ``{object_id: (len(top_k),) float64}`` success@k % of each object with grasps.
        top_k: the k levels (percent); top_k_rule: how many grasps the top k % is.
        names: ``{code: name}`` of the protocol's outcomes.
        path: the outcome table written (None when none was asked for).
    """

    results: dict
    success: dict
    top_k: tuple
    top_k_rule: str
    names: dict
    path: Path | None = None

    @property
    def mean_success(self) -> np.ndarray:
        """``(len(top_k),)`` success@k % averaged over objects (NaN without any)."""
        if not self.success:
            return np.full(len(self.top_k), np.nan)
        return np.nanmean(np.array(list(self.success.values())), axis=0)

    @property
    def counts(self) -> dict[str, int]:
        """``{outcome name: grasps}`` over every object, in code order."""
        return {name: sum(int((r.outcome == code).sum()) for r in self.results.values())
                for code, name in sorted(self.names.items())}

    def table(self) -> dict[str, list]:
        """One row per grasp: ``object_id, grasp_index, outcome, outcome_name``."""
        rows = {"object_id": [], "grasp_index": [], "outcome": [], "outcome_name": []}
        for oid, r in self.results.items():
            rows["object_id"].extend([oid] * len(r))
            rows["grasp_index"].extend(range(len(r)))
            rows["outcome"].extend(int(v) for v in r.outcome)
            rows["outcome_name"].extend(r.labels)
        return rows


def simulate_grasps(grasps: str | os.PathLike | Mapping[str, Any], objects: str | os.PathLike, *,
                    protocol: str = "gpnet", engine: str = DEFAULT_ENGINE, jobs: int = 1,
                    out: str | os.PathLike | None = None, fresh_worlds: bool = False, gripper: str = DEFAULT_GRIPPER,
                    scene_seed: int = 0, pose: str = "auto", top_k_rule: str = SIM_TOP_K_RULE,
                    scene_poses: Mapping[str, np.ndarray] | None = None,
                    progress: Callable[[int, int], None] | None = None) -> SimulateResult:
    """Simulate every grasp and report success@10/30/50/100 % per object.

    Args:
        grasps: a grasp file (GPNet ``.txt`` or gpnet ``.h5`` grasp sets; an ``.h5`` may store
            each object's scene pose) or ``{object_id: gpnet.grasp.Grasps}``, best first.
        objects: ``gpnet`` protocol: a folder of ``<object_id>.obj`` meshes (used as they
            are, their frame the world frame); ``seed``: a folder of prepared objects.
        protocol: :data:`gpnet.sim.PROTOCOLS` (``gpnet``: GPNet's public simulator test).
        engine: :data:`gpnet.sim.ENGINES` (``mujoco`` runs the seed protocol only).
        jobs: worker processes (the outcomes do not depend on it).
        out: per-grasp outcome table (``.csv``, or ``.parquet`` with pyarrow); None: none.
        fresh_worlds: ``gpnet``: a new world per grasp, exactly as the original (slower).
        gripper: ``seed``: the gripper (bundled name or folder).
        scene_seed: ``seed``: seeds each object's stable pose and shake.
        pose: ``seed``: where each object stands (:data:`POSES`, module docstring).
        top_k_rule: :data:`gpnet.evaluate.topk.TOP_K_RULES` (default ``gpnet-sim``, the
            original simulator's).
        scene_poses: ``{object_id: (4, 4) world ← object}`` for ``grasps`` given as sets
            (a file's own are read from it).
        progress: called as ``progress(done, total)`` with the trials finished and to run.
    Returns:
        :class:`SimulateResult`.
    """
    from gpnet.evaluate.topk import check_top_k_rule, success_at_k
    from gpnet.grasp import read_grasp_sets, read_scene_poses
    from gpnet.sim import GpnetProtocolConfig, TrialBatch, check_choice, protocol_spec, run_batches

    check_choice(engine, protocol)
    check_top_k_rule(top_k_rule)
    if out is not None:
        check_table_output(out)  # fail before simulating, not after
    if isinstance(grasps, (str, os.PathLike)):
        path = grasps
        sets = read_grasp_sets(path)
        scene_poses = read_scene_poses(path) if scene_poses is None else scene_poses
    else:
        sets = dict(grasps)
    # the protocol's kind of target: meshes used as they are, or prepared objects
    if protocol_spec(protocol).accepts_mesh:
        targets = mesh_targets(objects, list(sets))
    else:
        targets = prepared_targets(objects, list(sets), scene_seed, pose, scene_poses)
    config = GpnetProtocolConfig(reuse_world=not fresh_worlds) if protocol == "gpnet" else None
    batches = {oid: TrialBatch(targets[oid], g) for oid, g in sets.items()}
    total, done = sum(len(g) for g in sets.values()), [0]

    def advance(n: int) -> None:
        done[0] += n
        if progress is not None:
            progress(done[0], total)

    results = run_batches(batches, protocol, engine, config, gripper=gripper, seed=scene_seed, jobs=jobs,
                          advance=advance)
    success = {oid: success_at_k(r.success, TOP_K, top_k_rule) for oid, r in results.items() if len(r)}
    result = SimulateResult(results=results, success=success, top_k=TOP_K, top_k_rule=top_k_rule,
                            names=dict(protocol_spec(protocol).names))
    if out is not None:
        write_outcome_table(out, result.table())
        result = dataclasses.replace(result, path=Path(out))
    return result
