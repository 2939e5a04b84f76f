"""Simulation-based evaluation: success@k % of ranked predictions executed in a simulator.

The simulator is reached through the thin :class:`Simulator` protocol, so the metric is
tested with fakes and anything that returns outcome codes plugs in.
:class:`ProtocolSimulator` runs any protocol on any engine through the one simulation
interface, :func:`gpnet.sim.simulate`, on targets an object id names: meshes used as they
are (:func:`mesh_targets`, GPNet protocol) or a dataset's prepared objects at their scene
poses (:meth:`gpnet.evaluate.inputs.DatasetGroundTruth.sim_target`, either protocol).

success@k = share of the top-k % predictions whose outcome is the protocol's success code,
the top-k % sets by ``SimEvalConfig.top_k_rule`` (default ``gpnet-sim``, the original GPNet
simulator's; see :mod:`gpnet.evaluate.topk`).  Objects without predictions score 0 and
are listed.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any, Callable, Protocol, Sequence

import numpy as np

from gpnet.errors import GpnetError, InputError
from gpnet.evaluate.config import SimEvalConfig
from gpnet.evaluate.rule import check_known_objects, rank_predictions
from gpnet.evaluate.topk import SIM_TOP_K_RULE, success_at_k, top_k_counts
from gpnet.grasp import Grasps
from gpnet.sim.engines import DEFAULT_ENGINE, SimTarget, check_choice, protocol_spec, simulate

class Simulator(Protocol):
    """Runs grasps on one object and returns one status code per grasp."""

    #: ``{code: name}`` of every status the simulator returns.
    status_names: dict[int, str]
    #: The code meaning success.
    success_code: int

    def simulate(self, object_id: str, grasps: Grasps) -> np.ndarray:
        """``(N,)`` int64 status codes, in the order of ``grasps``."""


def find_mesh(objects_dir: str | os.PathLike, object_id: str) -> Path:
    """``<objects_dir>/<object_id>.<ext>`` for the first mesh suffix
    (:data:`gpnet.objects.loading.MESH_SUFFIXES`, in order) that exists."""
    from gpnet.objects.loading import MESH_SUFFIXES

    folder = Path(objects_dir)
    for ext in MESH_SUFFIXES:
        candidate = folder / f"{object_id}{ext}"
        if candidate.is_file():
            return candidate
    raise InputError(f"{folder}: no mesh for object {object_id!r} (tried {', '.join(MESH_SUFFIXES)})")


def list_mesh_ids(objects_dir: str | os.PathLike) -> list[str]:
    """Sorted ids of every mesh file (a suffix in :data:`gpnet.objects.loading.MESH_SUFFIXES`)
    directly in ``objects_dir``."""
    from gpnet.objects.loading import MESH_SUFFIXES

    folder = Path(objects_dir)
    if not folder.is_dir():
        raise InputError(f"{folder}: not a folder of object meshes")
    ids = sorted({p.stem for p in folder.iterdir() if p.is_file() and p.suffix.lower() in MESH_SUFFIXES})
    if not ids:
        raise InputError(f"{folder}: no mesh files ({', '.join(MESH_SUFFIXES)})")
    return ids


def mesh_targets(objects_dir: str | os.PathLike) -> Callable[[str], SimTarget]:
    """``target_of(object_id)``: the mesh ``<objects_dir>/<object_id>.<ext>`` used as it is."""
    folder = Path(objects_dir)

    def target_of(object_id: str) -> SimTarget:
        return SimTarget.from_mesh(find_mesh(folder, object_id), object_id)

    return target_of


class ProtocolSimulator:
    """A :class:`Simulator` running ``protocol`` on ``engine`` through :func:`gpnet.sim.simulate`.

    Args:
        target_of: ``target_of(object_id) -> SimTarget`` for every evaluated id.
        protocol, engine, config, gripper, seed: as for :func:`gpnet.sim.simulate`.
        check_contacts: a planner's grasp is judged by what the gripper does (approach,
            close, lift and shake).  The seed protocol's annotation-time comparison of the
            closed fingers with the candidate's own contacts and width
            (``CONTACT_MISMATCH``) is a check of an analytic label, not of a grasp, so it
            is skipped (:func:`without_contacts`) unless ``check_contacts`` is set (the
            GPNet protocol never looks at contacts).
    """

    def __init__(self, target_of: Callable[[str], SimTarget], protocol: str = "gpnet", engine: str = DEFAULT_ENGINE,
                 config: Any = None, gripper: Any = None, seed: int = 0, check_contacts: bool = False):
        check_choice(engine, protocol)
        spec = protocol_spec(protocol)
        self.target_of = target_of
        self.protocol, self.engine = protocol, engine
        self.config, self.gripper, self.seed = config, gripper, seed
        self.check_contacts = check_contacts
        self.status_names = spec.names
        self.success_code = spec.success_code

    def simulate(self, object_id: str, grasps: Grasps) -> np.ndarray:
        target = self.target_of(object_id)
        if not self.check_contacts:
            grasps = without_contacts(grasps)
        result = simulate(target, grasps, self.protocol, self.engine, self.config, self.gripper, self.seed)
        return np.asarray(result.outcome, dtype=np.int64)


class GpnetProtocolSimulator(ProtocolSimulator):
    """GPNet's public simulator test on the meshes ``<objects_dir>/<object_id>.<ext>`` used as they are."""

    def __init__(self, objects_dir: str | os.PathLike, config: Any = None, engine: str = DEFAULT_ENGINE):
        super().__init__(mesh_targets(objects_dir), "gpnet", engine, config)
        self.objects_dir = Path(objects_dir)


class SeedProtocolSimulator(ProtocolSimulator):
    """The seed protocol on ``load_target(object_id) -> (prepared_object, scene_pose (4, 4))``
    (e.g. a dataset's scenes); see :class:`ProtocolSimulator` for ``check_contacts``."""

    def __init__(self, load_target: Callable[[str], tuple[Any, np.ndarray]], config: Any = None,
                 gripper: Any = None, seed: int = 0, check_contacts: bool = False, engine: str = DEFAULT_ENGINE):
        super().__init__(lambda object_id: SimTarget.scene(*load_target(object_id), name=object_id), "seed", engine,
                         config, gripper, seed, check_contacts)


def without_contacts(grasps: Grasps) -> Grasps:
    """The same poses with unknown (NaN) contacts and widths: the seed protocol then skips
    its contact and width comparison (everything else about a trial is unchanged)."""
    n = len(grasps)
    return grasps.replace(contacts=np.full((n, 2, 3), np.nan), widths=np.full(n, np.nan))


def statuses_of(result: Any, n: int) -> np.ndarray:
    """``(n,)`` int64 status codes from what a simulator returns: codes, or a
    :class:`gpnet.sim.TrialResults` (its ``outcome``)."""
    codes = np.asarray(getattr(result, "outcome", result)).reshape(-1).astype(np.int64)
    if codes.shape != (n,):
        raise GpnetError(f"simulator returned {codes.shape[0]} statuses for {n} grasps")
    return codes


@dataclasses.dataclass(frozen=True)
class ObjectOutcomes:
    """Simulated outcomes of one object's ranked predictions.

    Attributes:
        object_id: the object.
        statuses: ``(N,)`` int64 status codes, best-ranked prediction first.
        scores: ``(N,)`` float64 the predictions' scores (NaN where unknown), same order.
        n_ranked: how many ranked predictions the top-k % sets are taken from (>= N; only
            the deepest top-k % set is simulated).
    """

    object_id: str
    statuses: np.ndarray
    scores: np.ndarray
    n_ranked: int

    @property
    def n_predictions(self) -> int:
        return int(self.statuses.shape[0])

    def success_percent(self, top_k_percent: Sequence[float], success_code: int = 0,
                        rule: str = SIM_TOP_K_RULE) -> np.ndarray:
        """``(K,)`` success@k in % (top-k sets of the ``n_ranked`` by ``rule``); 0 without predictions."""
        if self.n_ranked == 0:
            return np.zeros(len(top_k_percent))
        counts = top_k_counts(self.n_ranked, top_k_percent, rule)
        if counts.max() > self.n_predictions:
            raise InputError(f"{self.object_id}: top-k sets need {counts.max()} simulated grasps, have {self.n_predictions}")
        return success_at_k(self.statuses == success_code, top_k_percent, rule, n=self.n_ranked)


@dataclasses.dataclass(frozen=True)
class SimEvaluation:
    """Simulation-based results over objects."""

    objects: tuple[ObjectOutcomes, ...]
    config: SimEvalConfig
    status_names: dict[int, str]
    success_code: int = 0

    @property
    def missing_predictions(self) -> list[str]:
        return [o.object_id for o in self.objects if o.n_predictions == 0]

    def per_object(self) -> list[dict]:
        ks = self.config.top_k_percent
        return [{"object_id": o.object_id, "n_predictions": o.n_ranked, "n_simulated": o.n_predictions,
                 "success": o.success_percent(ks, self.success_code, self.config.top_k_rule).tolist(),
                 "outcomes": self._counts(o.statuses)} for o in self.objects]

    def mean_success(self, top_k_percent: Sequence[float] | None = None) -> np.ndarray:
        ks = tuple(self.config.top_k_percent if top_k_percent is None else top_k_percent)
        if not self.objects:
            return np.full(len(ks), np.nan)
        return np.mean([o.success_percent(ks, self.success_code, self.config.top_k_rule) for o in self.objects], axis=0)

    def outcome_counts(self) -> dict[str, int]:
        """Trials per status name over every simulated grasp (all names, zeros included)."""
        statuses = np.concatenate([o.statuses for o in self.objects]) if self.objects else np.zeros(0, np.int64)
        return self._counts(statuses)

    def _counts(self, statuses: np.ndarray) -> dict[str, int]:
        counts = {name: int(np.sum(statuses == code)) for code, name in sorted(self.status_names.items())}
        unknown = int(np.sum(~np.isin(statuses, list(self.status_names))))
        if unknown:
            counts["unknown"] = unknown
        return counts

    def scored_outcomes(self) -> tuple[np.ndarray, np.ndarray]:
        """``(scores (T,), success (T,) bool)`` of every simulated grasp with a finite score."""
        if not self.objects:
            return np.zeros(0), np.zeros(0, dtype=bool)
        scores = np.concatenate([o.scores for o in self.objects])
        success = np.concatenate([o.statuses == self.success_code for o in self.objects])
        keep = np.isfinite(scores)
        return scores[keep], success[keep]

    def summary(self) -> dict:
        return {"protocol": self.config.protocol, "engine": self.config.engine,
                "top_k_percent": list(self.config.top_k_percent),
                "success": [float(v) for v in self.mean_success()], "n_objects": len(self.objects),
                "missing_predictions": self.missing_predictions, "outcomes": self.outcome_counts(),
                "config": self.config.to_dict()}


def evaluate_sim(predictions: dict[str, Grasps], object_ids: Sequence[str], simulator: Simulator,
                 config: SimEvalConfig = SimEvalConfig(), progress: Callable[[str], None] | None = None,
                 source: str = "the objects") -> SimEvaluation:
    """Simulate the ranked predictions of every object in ``object_ids``.

    Only the top ``max(k)`` % (after the optional ``max_grasps_per_object`` cut) are run,
    since no metric looks further.  ``progress(object_id)`` is called after each object.
    """
    check_known_objects(list(predictions), list(object_ids), source)
    deepest = max(config.top_k_percent)
    items = []
    for object_id in object_ids:
        ranked = rank_predictions(predictions.get(object_id, Grasps.empty()))
        if config.max_grasps_per_object:
            ranked = ranked[: config.max_grasps_per_object]
        n_ranked = len(ranked)
        ranked = ranked[: int(top_k_counts(n_ranked, [deepest], config.top_k_rule)[0])]
        statuses = statuses_of(simulator.simulate(object_id, ranked), len(ranked)) if len(ranked) else np.zeros(0, np.int64)
        items.append(ObjectOutcomes(object_id, statuses, np.asarray(ranked.scores), n_ranked))
        if progress is not None:
            progress(object_id)
    return SimEvaluation(tuple(items), config, dict(simulator.status_names), simulator.success_code)
