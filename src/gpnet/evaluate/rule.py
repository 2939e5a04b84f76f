"""Rule-based evaluation: success@k % and coverage@k % against ground-truth positives.

A prediction *matches* a ground-truth positive when their MIDPOINT centres are within
``RuleConfig.centre_threshold`` (m) (:func:`gpnet.grasp.pairwise_centre_distance`) and their
orientations within ``RuleConfig.angle_threshold_deg`` (symmetry-aware,
:func:`gpnet.grasp.rotation_distance`, evaluated only for pairs whose centres are close).

For one object with ``N`` predictions ranked best first and ``M`` positives, the top k %
are the first ``n_k`` predictions, ``n_k`` by ``RuleConfig.top_k_rule`` (default
``gpnet-rule``, GPNet's rule-based evaluation: ``int(k / 100 · N)``, at least 1; the rules
are written once, in :mod:`gpnet.evaluate.topk`), and

* success@k = share of the top-k % predictions that match some positive;
* coverage@k = share of the positives matched by some top-k % prediction.

Both are computed from two rank arrays found in one pass over the distance matrices (see
:class:`ObjectMatches`), so any number of k levels (or a whole curve) costs nothing more.

Averages are plain means over objects.  An object with ground truth but no predictions
scores 0 on both and is listed; an object with no positives scores success 0 (nothing can
match), its coverage is undefined (NaN) and it is left out of the coverage mean and listed.
Predictions for an object the ground truth does not know are an error.

Against GPNet's own rule-based evaluation (``test.py`` with
``tools/coverage_vs_precision.py`` in Gorilla-Lab-SCUT/GPNet): the same thresholds
(centres 0.025 m, orientations 30°), the same top-k rule (``gpnet-rule``) and the same
plain mean over objects; it differs in four places, each a choice made here:

* GPNet tests ``distance < threshold``, this module ``<=`` (equal only on ties);
* GPNet's orientation distance is the plain quaternion angle ``2 arccos |q1 · q2|``: a grasp
  and its 180° twin about Z do not match; here they do unless ``RuleConfig.symmetric`` is
  false (the two poses put the same fingers on the same contacts);
* GPNet compares the centres of its files, which are SIMULATOR centres (0.015 m along each
  grasp's own Z from the contacts' midpoint); here MIDPOINT centres are compared, so two
  grasps on the same contacts match whatever their approach (the distance differs by at
  most ``2 · 0.015 · sin(θ/2)`` for an orientation difference θ, 7.8 mm at 30°);
* GPNet skips an object that has no prediction (it leaves the mean); here it scores 0 and
  is listed, so a planner cannot raise its mean by giving up on hard objects.
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path
from typing import Protocol, Sequence

import numpy as np

from gpnet.errors import FileFormatError, InputError
from gpnet.evaluate.config import RuleConfig
from gpnet.evaluate.inputs import read_quality
from gpnet.evaluate.topk import RULE_TOP_K_RULE, success_at_k, top_k_counts  # noqa: F401 (re-exported)
from gpnet.grasp import Grasps, pairwise_centre_distance, read_grasp_sets, rotation_distance


# ------------------------------------------------------------------ ground truth
class GroundTruthSource(Protocol):
    """Per-object ground-truth grasps with success labels (grasp files now, datasets later)."""

    def object_ids(self) -> list[str]:
        """Every object the ground truth covers, in a stable order."""

    def grasps(self, object_id: str) -> tuple[Grasps, np.ndarray]:
        """``(grasps (M,), success (M,) bool)`` in the object's world frame."""


class GraspFileGroundTruth:
    """Ground truth from a grasp-set file (``.txt`` GPNet text or ``.h5`` gpnet sets).

    Grasps carrying a ``success`` quality (h5) are positives where it is > 0.5; grasps
    without one (every ``.txt`` file) are all positives.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self._sets = read_grasp_sets(self.path)
        if not self._sets:
            raise FileFormatError(f"{self.path}: no objects in the ground-truth file")
        self._success = _success_labels(self.path)

    def object_ids(self) -> list[str]:
        return list(self._sets)

    def grasps(self, object_id: str) -> tuple[Grasps, np.ndarray]:
        if object_id not in self._sets:
            raise InputError(f"{self.path}: no ground truth for object {object_id!r}")
        grasps = self._sets[object_id]
        labels = self._success.get(object_id)
        if labels is None:
            return grasps, np.ones(len(grasps), dtype=bool)
        if labels.shape != (len(grasps),):
            raise FileFormatError(f"{self.path}: {object_id!r} has {len(grasps)} grasps but {labels.shape[0]} success labels")
        return grasps, labels


def _success_labels(path: Path) -> dict[str, np.ndarray]:
    """``{object_id: success (M,) bool}`` from a grasp file's ``success`` quality."""
    out = {}
    for object_id, values in read_quality(path, "success").items():
        values = np.asarray(values, dtype=np.float64)
        if not np.all(np.isfinite(values)):
            raise FileFormatError(f"{path}: non-finite success labels for {object_id!r}")
        out[object_id] = values > 0.5
    return out


# ------------------------------------------------------------------ ranking and matching
def rank_predictions(grasps: Grasps) -> Grasps:
    """Best first: by score (descending, stable, NaN last) if any score is known, else file order."""
    if len(grasps) and np.any(np.isfinite(grasps.scores)):
        return grasps.sorted_by_score()
    return grasps


@dataclasses.dataclass(frozen=True)
class ObjectMatches:
    """Everything the rule metrics need for one object (or one view of it).

    Attributes:
        object_id: the object's id.
        label: what was evaluated (the object id, or ``id/view`` in a benchmark).
        prediction_matched: ``(N,)`` bool, ranked predictions (best first) that match any positive.
        first_match_rank: ``(M,)`` int64, for each positive the rank of the best prediction
            matching it, ``N`` where none does.
    """

    object_id: str
    label: str
    prediction_matched: np.ndarray
    first_match_rank: np.ndarray

    @property
    def n_predictions(self) -> int:
        return int(self.prediction_matched.shape[0])

    @property
    def n_positives(self) -> int:
        return int(self.first_match_rank.shape[0])

    def success_percent(self, top_k_percent: Sequence[float], rule: str = RULE_TOP_K_RULE) -> np.ndarray:
        """``(K,)`` success@k in % (top-k sets by ``rule``); 0 where there are no predictions."""
        if self.n_predictions == 0:
            return np.zeros(len(top_k_percent))
        return success_at_k(self.prediction_matched, top_k_percent, rule)

    def coverage_percent(self, top_k_percent: Sequence[float], rule: str = RULE_TOP_K_RULE) -> np.ndarray:
        """``(K,)`` coverage@k in % (top-k sets by ``rule``); NaN where there are no positives."""
        counts = top_k_counts(self.n_predictions, top_k_percent, rule)
        if self.n_positives == 0:
            return np.full(len(counts), np.nan)
        return 100.0 * (self.first_match_rank[None, :] < counts[:, None]).mean(axis=1)


def match_predictions(predictions: Grasps, positives: Grasps, config: RuleConfig = RuleConfig(),
                      object_id: str = "", label: str | None = None) -> ObjectMatches:
    """Match ranked ``predictions`` (best first) against ``positives`` (see :class:`ObjectMatches`).

    The ``(N, M)`` centre-distance matrix is built in row blocks of at most
    ``config.chunk_elements`` entries, so memory stays bounded for 10k × 10k; orientation
    distances are computed only for the pairs within the centre threshold.
    """
    n, m = len(predictions), len(positives)
    matched = np.zeros(n, dtype=bool)
    first = np.full(m, n, dtype=np.int64)
    if n and m:
        angle = math.radians(config.angle_threshold_deg)
        rows = max(1, config.chunk_elements // m)
        for start in range(0, n, rows):
            block = slice(start, min(n, start + rows))
            near = pairwise_centre_distance(predictions.centres[block], positives.centres) <= config.centre_threshold
            # orientations only for the (few) pairs whose centres are close enough
            i, j = np.nonzero(near)
            if i.size == 0:
                continue
            turn = rotation_distance(predictions.rotations[block][i], positives.rotations[j], config.symmetric)
            hit = turn <= angle
            i, j = i[hit] + start, j[hit]
            matched[i] = True
            np.minimum.at(first, j, i)
    return ObjectMatches(object_id, object_id if label is None else label, matched, first)


# ------------------------------------------------------------------ whole evaluations
@dataclasses.dataclass(frozen=True)
class RuleEvaluation:
    """Rule-based results over objects (one :class:`ObjectMatches` per object or view)."""

    objects: tuple[ObjectMatches, ...]
    config: RuleConfig

    @property
    def missing_predictions(self) -> list[str]:
        """Labels of evaluated items with no prediction at all (scored 0)."""
        return [o.label for o in self.objects if o.n_predictions == 0]

    @property
    def without_positives(self) -> list[str]:
        """Labels whose ground truth has no positive (coverage undefined)."""
        return [o.label for o in self.objects if o.n_positives == 0]

    def per_object(self, top_k_percent: Sequence[float] | None = None) -> list[dict]:
        """One row per item: ids, counts, ``success`` and ``coverage`` (% per k)."""
        ks = tuple(self.config.top_k_percent if top_k_percent is None else top_k_percent)
        return [{"object_id": o.object_id, "label": o.label, "n_predictions": o.n_predictions,
                 "n_positives": o.n_positives, "success": o.success_percent(ks, self.config.top_k_rule).tolist(),
                 "coverage": o.coverage_percent(ks, self.config.top_k_rule).tolist()} for o in self.objects]

    def mean_success(self, top_k_percent: Sequence[float] | None = None) -> np.ndarray:
        """``(K,)`` mean success@k % over all items (no-prediction items count as 0)."""
        ks = tuple(self.config.top_k_percent if top_k_percent is None else top_k_percent)
        if not self.objects:
            return np.full(len(ks), np.nan)
        return np.mean([o.success_percent(ks, self.config.top_k_rule) for o in self.objects], axis=0)

    def mean_coverage(self, top_k_percent: Sequence[float] | None = None) -> np.ndarray:
        """``(K,)`` mean coverage@k % over items that have positives."""
        ks = tuple(self.config.top_k_percent if top_k_percent is None else top_k_percent)
        rows = [o.coverage_percent(ks, self.config.top_k_rule) for o in self.objects if o.n_positives]
        return np.mean(rows, axis=0) if rows else np.full(len(ks), np.nan)

    def summary(self) -> dict:
        ks = list(self.config.top_k_percent)
        return {"top_k_percent": ks, "success": _plain_floats(self.mean_success()),
                "coverage": _plain_floats(self.mean_coverage()), "n_objects": len(self.objects),
                "missing_predictions": self.missing_predictions, "without_positives": self.without_positives,
                "config": self.config.to_dict()}


def _plain_floats(values: np.ndarray) -> list[float | None]:
    return [None if not np.isfinite(v) else float(v) for v in values]


def check_known_objects(prediction_ids: Sequence[str], known_ids: Sequence[str], source: str) -> None:
    """Raise :class:`InputError` naming prediction ids that ``source`` does not know."""
    unknown = [i for i in prediction_ids if i not in set(known_ids)]
    if unknown:
        shown = ", ".join(unknown[:5]) + (f" and {len(unknown) - 5} more" if len(unknown) > 5 else "")
        raise InputError(f"predictions for {len(unknown)} object(s) unknown to {source}: {shown}")


def evaluate_rule(predictions: dict[str, Grasps], ground_truth: GroundTruthSource,
                  config: RuleConfig = RuleConfig(), source: str = "the ground truth") -> RuleEvaluation:
    """Rule-based evaluation of ``{object_id: grasps}`` on every ground-truth object.

    Predictions are ranked by :func:`rank_predictions`.  Raises :class:`InputError` if a
    prediction names an object the ground truth does not cover.
    """
    ids = ground_truth.object_ids()
    check_known_objects(list(predictions), ids, source)
    items = []
    for object_id in ids:
        gt, success = ground_truth.grasps(object_id)
        success = np.asarray(success, dtype=bool)
        if success.shape != (len(gt),):
            raise InputError(f"ground truth {object_id!r}: {len(gt)} grasps but {success.shape} labels")
        ranked = rank_predictions(predictions.get(object_id, Grasps.empty()))
        items.append(match_predictions(ranked, gt[success], config, object_id))
    return RuleEvaluation(tuple(items), config)
