"""Batches of grasp trials over a process pool; the results do not depend on the worker count.

``run_batches({key: TrialBatch(target, grasps)}, protocol, engine, ..., jobs=N) -> {key: TrialResults}``
runs every batch through :func:`gpnet.sim.engines.simulate`, split into work units that a
single call would produce identically:

* ``seed`` protocol: one unit per batch (an object at one scene pose), because the shake
  direction is drawn once per call from ``seed``: a batch split in two would not replay.
* ``gpnet`` protocol: runs of ``config.trials_per_world`` consecutive grasps of a batch,
  because a world serves exactly such a run (:func:`gpnet.sim.gpnet_protocol.simulate_gpnet`),
  so a split at run boundaries changes nothing.  A worker process keeps the last mesh's
  :class:`~gpnet.sim.gpnet_object.GpnetObject`, so the runs of one mesh read it once.

The pool is :func:`gpnet.parallel.parallel_map`'s.  With ``jobs=1`` everything runs in the
calling process, batch after batch.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Hashable, Mapping

from gpnet.errors import InputError
from gpnet.grasp import Grasps
from gpnet.sim.engines import DEFAULT_ENGINE, SimTarget, check_engine_config, engine_function, protocol_config, simulate
from gpnet.sim.outcomes import TrialResults


@dataclasses.dataclass(frozen=True, eq=False)
class TrialBatch:
    """Grasps to try on one target (one object at one scene, or one mesh), in order."""

    target: SimTarget
    grasps: Grasps

    def __post_init__(self) -> None:
        if not isinstance(self.target, SimTarget):
            raise InputError(f"TrialBatch: target must be a SimTarget, got {type(self.target).__name__}")
        if not isinstance(self.grasps, Grasps):
            raise InputError(f"TrialBatch: grasps must be a gpnet.grasp.Grasps, got {type(self.grasps).__name__}")


def work_units(batches: Mapping[Hashable, TrialBatch], protocol: str, config) -> list[tuple[Hashable, int, int]]:
    """``(key, start, stop)`` grasp ranges, one per work unit (module docstring)."""
    units = []
    for key, batch in batches.items():
        n = len(batch.grasps)
        size = config.trials_per_world if protocol == "gpnet" else max(n, 1)
        units.extend((key, start, min(n, start + size)) for start in range(0, n, size))
    return units


_WORKER_MESH: dict = {}  # per process: (mesh path, mass per volume) -> GpnetObject (the last one)


def _with_mesh_object(target: SimTarget, protocol: str, config) -> SimTarget:
    """The GPNet protocol on a mesh: the target carrying the mesh's (cached) GpnetObject."""
    if protocol != "gpnet" or not target.is_mesh or target.mesh_object is not None:
        return target
    from gpnet.sim.gpnet_object import load_gpnet_object

    key = (str(target.mesh), config.mass_per_volume)
    if key not in _WORKER_MESH:
        _WORKER_MESH.clear()
        _WORKER_MESH[key] = load_gpnet_object(target.mesh, config.mass_per_volume)
    return dataclasses.replace(target, mesh_object=_WORKER_MESH[key])


def _run_unit(target: SimTarget, grasps: Grasps, protocol: str, engine: str, config, gripper, seed,
              engine_config) -> TrialResults:
    """Worker: one work unit."""
    return simulate(_with_mesh_object(target, protocol, config), grasps, protocol, engine, config, gripper, seed,
                    engine_config=engine_config)


def run_batches(batches: Mapping[Hashable, TrialBatch], protocol: str = "seed", engine: str = DEFAULT_ENGINE,
                config=None, gripper: Any = None, seed: int = 0, jobs: int = 1,
                advance: Callable[[int], None] | None = None,
                engine_config=None) -> dict[Hashable, TrialResults]:
    """Simulate every batch; ``{key: TrialResults}`` in the order of ``batches``.

    Args:
        batches: ``{key: TrialBatch}`` (keys: e.g. object ids, or ``(object id, scene)``).
        protocol, engine, config, gripper, seed, engine_config: as for :func:`gpnet.sim.engines.simulate`,
            the same for every batch (``gripper``: prefer a name or folder with ``jobs > 1``:
            it travels to the workers).
        jobs: worker processes (1: in this process).
        advance: called with the number of trials just finished.
    """
    engine_function(engine, protocol)  # unknown names and unavailable engines fail here, once
    config = protocol_config(protocol, config)
    check_engine_config(engine, engine_config)
    if not isinstance(jobs, int) or isinstance(jobs, bool) or jobs < 1:
        raise InputError(f"run_batches: jobs must be an integer >= 1, got {jobs!r}")
    for batch in batches.values():
        if not isinstance(batch, TrialBatch):
            raise InputError(f"run_batches: batches must be TrialBatch values, got {type(batch).__name__}")
    if jobs == 1:
        out = {}
        for key, batch in batches.items():
            done = [0]

            def tick(k: int, done=done) -> None:
                if advance is not None:
                    advance(k - done[0])
                done[0] = k

            out[key] = simulate(batch.target, batch.grasps, protocol, engine, config, gripper, seed, progress=tick,
                                engine_config=engine_config)
        return out

    from gpnet.parallel import parallel_map

    units = work_units(batches, protocol, config)
    tasks = [(batches[key].target, batches[key].grasps[start:stop], protocol, engine, config, gripper, seed,
              engine_config) for key, start, stop in units]
    parts: dict[tuple[Hashable, int], TrialResults] = {}
    for index, result in parallel_map(_run_unit, tasks, jobs):
        key, start, _ = units[index]
        parts[(key, start)] = result
        if advance is not None:
            advance(len(result))
    starts: dict[Hashable, list[int]] = {key: [] for key in batches}
    for key, start, _ in units:
        starts[key].append(start)
    return {key: TrialResults.concatenate([parts[(key, s)] for s in starts[key]], protocol=protocol) for key in batches}
