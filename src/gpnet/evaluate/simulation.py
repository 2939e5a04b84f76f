"""Simulation-based evaluation: success@k % of ranked predictions executed in a simulator.

The simulator is reached through the thin :class:`Simulator` protocol, so the metric is
tested with fakes and any protocol plugs in.  Two adapters call :mod:`gpnet.sim`:
:class:`GpnetProtocolSimulator` (GPNet's public test, meshes used as they are) and
:class:`SeedProtocolSimulator` (the seed's annotation protocol on prepared objects).

success@k = share of the top ``ceil(k / 100 · N)`` predictions whose status is the
simulator's success code.  Objects without predictions score 0 and are listed.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any, Callable, Protocol, Sequence

import numpy as np

from gpnet.errors import GpnetError, InputError
from gpnet.evaluate.config import SimEvalConfig
from gpnet.evaluate.rule import check_known_objects, rank_predictions, top_k_counts
from gpnet.grasp import Grasps

#: Status codes of GPNet's public simulator (see ``shared/reference/README.md``).
GPNET_STATUS_NAMES = {0: "success", 1: "collide_ground", 2: "collide_object", 3: "untouched",
                      4: "incorrect_contact", 5: "fallen", 6: "timeout"}

#: File extensions tried, in order, for ``<objects_dir>/<object_id>.<ext>``.
MESH_EXTENSIONS = (".obj", ".stl", ".ply", ".off", ".glb")


class Simulator(Protocol):
    """Runs grasps on one object and returns one status code per grasp."""

    #: ``{code: name}`` of every status the simulator returns.
    status_names: dict[int, str]
    #: The code meaning success.
    success_code: int

    def simulate(self, object_id: str, grasps: Grasps) -> np.ndarray:
        """``(N,)`` int64 status codes, in the order of ``grasps``."""


def find_mesh(objects_dir: str | os.PathLike, object_id: str) -> Path:
    """``<objects_dir>/<object_id>.<ext>`` for the first known mesh extension that exists."""
    folder = Path(objects_dir)
    for ext in MESH_EXTENSIONS:
        candidate = folder / f"{object_id}{ext}"
        if candidate.is_file():
            return candidate
    raise InputError(f"{folder}: no mesh for object {object_id!r} (tried {', '.join(MESH_EXTENSIONS)})")


def list_mesh_ids(objects_dir: str | os.PathLike) -> list[str]:
    """Sorted ids of every mesh file (known extension) directly in ``objects_dir``."""
    folder = Path(objects_dir)
    if not folder.is_dir():
        raise InputError(f"{folder}: not a folder of object meshes")
    ids = sorted({p.stem for p in folder.iterdir() if p.is_file() and p.suffix.lower() in MESH_EXTENSIONS})
    if not ids:
        raise InputError(f"{folder}: no mesh files ({', '.join(MESH_EXTENSIONS)})")
    return ids


class GpnetProtocolSimulator:
    """GPNet's public simulator test via ``gpnet.sim.simulate_gpnet(mesh_path, grasps, config)``.

    ``simulate_fn`` replaces that function (tests, other back ends).
    """

    status_names = GPNET_STATUS_NAMES
    success_code = 0

    def __init__(self, objects_dir: str | os.PathLike, config: Any = None,
                 simulate_fn: Callable[..., Any] | None = None):
        self.objects_dir = Path(objects_dir)
        self.config = config
        self._simulate = simulate_fn

    def simulate(self, object_id: str, grasps: Grasps) -> np.ndarray:
        fn = self._simulate
        if fn is None:
            try:
                from gpnet.sim import simulate_gpnet as fn  # heavy (pybullet): import on use
            except ImportError as exc:
                raise GpnetError(f"the GPNet-protocol simulator is not available ({exc})") from None
        mesh = find_mesh(self.objects_dir, object_id)
        result = fn(mesh, grasps, self.config) if self.config is not None else fn(mesh, grasps)
        return statuses_of(result, len(grasps))


class SeedProtocolSimulator:
    """The seed protocol via ``gpnet.sim.simulate_seed(prepared, scene_pose, grasps, gripper,
    config, seed)``.

    ``load_target(object_id) -> (prepared_object, scene_pose (4, 4))`` gives what the trial
    needs for an evaluated id (e.g. :meth:`gpnet.evaluate.inputs.DatasetGroundTruth.seed_target`);
    outcome names come from :class:`gpnet.sim.outcomes.Outcome`.

    A planner's grasp is judged by what the gripper does: approach, close, lift and shake.
    The seed protocol's annotation-time comparison of the closed fingers with the
    candidate's own contacts and width (``CONTACT_MISMATCH``) is a check of an analytic
    label, not of a grasp, so it is skipped (:func:`without_contacts`) unless
    ``check_contacts`` is set.
    """

    success_code = 0

    def __init__(self, load_target: Callable[[str], tuple[Any, np.ndarray]], config: Any = None,
                 gripper: Any = None, seed: int = 0, simulate_fn: Callable[..., Any] | None = None,
                 status_names: dict[int, str] | None = None, check_contacts: bool = False):
        self._load = load_target
        self.check_contacts = check_contacts
        self.config = config
        self.gripper = gripper
        self.seed = seed
        self._simulate = simulate_fn
        if status_names is None:
            from gpnet.sim.outcomes import Outcome

            status_names = {int(o): o.label for o in Outcome}
        self.status_names = status_names

    def simulate(self, object_id: str, grasps: Grasps) -> np.ndarray:
        fn = self._simulate
        if fn is None:
            try:
                from gpnet.sim import simulate_seed as fn
            except ImportError as exc:
                raise GpnetError(f"the seed-protocol simulator is not available ({exc})") from None
        gripper = self.gripper
        if gripper is None:
            from gpnet.gripper import load_gripper

            gripper = load_gripper()
        prepared, pose = self._load(object_id)
        if not self.check_contacts:
            grasps = without_contacts(grasps)
        return statuses_of(fn(prepared, pose, grasps, gripper, self.config, self.seed), len(grasps))


def without_contacts(grasps: Grasps) -> Grasps:
    """The same poses with unknown (NaN) contacts and widths: the seed protocol then skips
    its contact and width comparison (everything else about a trial is unchanged)."""
    n = len(grasps)
    return grasps.replace(contacts=np.full((n, 2, 3), np.nan), widths=np.full(n, np.nan))


def statuses_of(result: Any, n: int) -> np.ndarray:
    """Status codes from what a simulator returns: codes, or results with ``.status``
    (:class:`gpnet.sim.GpnetTrialResults`) or ``.outcome`` (:class:`gpnet.sim.TrialResults`)."""
    codes = getattr(result, "status", None)
    codes = getattr(result, "outcome", result) if codes is None else codes
    codes = np.asarray(codes).reshape(-1).astype(np.int64)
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

    def success_percent(self, top_k_percent: Sequence[float], success_code: int = 0) -> np.ndarray:
        counts = top_k_counts(self.n_ranked, top_k_percent)
        if self.n_ranked == 0:
            return np.zeros(len(counts))
        if counts.max() > self.n_predictions:
            raise InputError(f"{self.object_id}: top-k sets need {counts.max()} simulated grasps, have {self.n_predictions}")
        hits = np.concatenate([[0], np.cumsum(self.statuses == success_code)])
        return 100.0 * hits[counts] / counts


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
                 "success": o.success_percent(ks, self.success_code).tolist(),
                 "outcomes": self._counts(o.statuses)} for o in self.objects]

    def mean_success(self, top_k_percent: Sequence[float] | None = None) -> np.ndarray:
        ks = tuple(self.config.top_k_percent if top_k_percent is None else top_k_percent)
        if not self.objects:
            return np.full(len(ks), np.nan)
        return np.mean([o.success_percent(ks, self.success_code) for o in self.objects], axis=0)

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
        return {"protocol": self.config.protocol, "top_k_percent": list(self.config.top_k_percent),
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
        ranked = ranked[: int(top_k_counts(n_ranked, [deepest])[0])]
        statuses = statuses_of(simulator.simulate(object_id, ranked), len(ranked)) if len(ranked) else np.zeros(0, np.int64)
        items.append(ObjectOutcomes(object_id, statuses, np.asarray(ranked.scores), n_ranked))
        if progress is not None:
            progress(object_id)
    return SimEvaluation(tuple(items), config, dict(simulator.status_names), simulator.success_code)
