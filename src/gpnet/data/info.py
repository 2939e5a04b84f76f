"""``gpnet dataset info``: what a dataset holds, and how the analytic score agrees with physics."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from gpnet.data.records import DatasetError, read_record


def rank_auc(scores: np.ndarray, labels: np.ndarray) -> float:
    """ROC AUC ``P(score_pos > score_neg)`` (ties count ½), NaN when a class is empty."""
    labels = np.asarray(labels, dtype=bool)
    pos, neg = int(labels.sum()), int((~labels).sum())
    if pos == 0 or neg == 0:
        return float("nan")
    from scipy.stats import rankdata

    ranks = rankdata(scores)
    return float((ranks[labels].sum() - pos * (pos + 1) / 2) / (pos * neg))


def analytic_agreement(epsilon: np.ndarray, success: np.ndarray) -> dict[str, float]:
    """How well Ferrari–Canny (ε > 0: force closure) predicts the physics outcome."""
    closure = epsilon > 0
    success = success.astype(bool)
    return {
        "agreement": float(np.mean(closure == success)) if success.size else float("nan"),
        "success_rate_if_force_closure": float(success[closure].mean()) if closure.any() else float("nan"),
        "success_rate_if_not_force_closure": float(success[~closure].mean()) if (~closure).any() else float("nan"),
        "epsilon_auc": rank_auc(epsilon, success),
    }


def dataset_info(root: str | os.PathLike) -> dict:
    """Counts, success rate, outcome histogram and analytic/physics agreement of a dataset."""
    root = Path(root)
    files = sorted((root / "objects").glob("*.h5"))
    if not (root / "config.json").is_file() or not files:
        raise DatasetError(f"{root}: not a gpnet dataset (no config.json or no objects/*.h5)")
    totals = {"objects": 0, "scenes": 0, "views": 0, "candidates": 0, "successes": 0}
    outcomes: dict[str, int] = {}
    epsilon, success, per_object = [], [], {}
    for path in files:
        record = read_record(path, with_images=False)
        stats = record.statistics()
        per_object[record.object_id] = stats
        totals["objects"] += 1
        for key in ("scenes", "views", "candidates", "successes"):
            totals[key] += stats[key]
        for name, count in stats["outcomes"].items():
            outcomes[name] = outcomes.get(name, 0) + count
        epsilon.append(record.candidates["epsilon"])
        success.append(record.candidates["success"])
    eps, suc = np.concatenate(epsilon), np.concatenate(success)
    totals["success_rate"] = totals["successes"] / totals["candidates"] if totals["candidates"] else 0.0
    return {"totals": totals, "outcomes": dict(sorted(outcomes.items())),
            "analytic_vs_physics": analytic_agreement(eps, suc), "objects": per_object}
