"""Evaluation: rule-based and simulated metrics, planners behind one interface, benchmarks, reports.

* :mod:`gpnet.evaluate.topk`: how many grasps the top k % is (three written rules) and success@k.
* :mod:`gpnet.evaluate.rule`: success@k % and coverage@k % against ground-truth positives.
* :mod:`gpnet.evaluate.simulation`: simulated success@k % through a :class:`Simulator`.
* :mod:`gpnet.evaluate.planners`: ``plan(observation) -> (Grasps, timing)`` for GPNet, a
  6-DOF-GraspNet-style planner, a GPD-like antipodal baseline and random grasps.
* :mod:`gpnet.evaluate.benchmark`: every planner on the same observations (seed table 1).
* :mod:`gpnet.evaluate.report`: Markdown + CSV + PNG report folders.
"""

from gpnet.evaluate.config import (
    AntipodalPlannerConfig,
    BenchmarkConfig,
    RandomPlannerConfig,
    RuleConfig,
    SimEvalConfig,
)
from gpnet.evaluate.rule import (
    GraspFileGroundTruth,
    GroundTruthSource,
    ObjectMatches,
    RuleEvaluation,
    evaluate_rule,
    match_predictions,
    rank_predictions,
    top_k_counts,
)
from gpnet.evaluate.simulation import (
    GpnetProtocolSimulator,
    ProtocolSimulator,
    SeedProtocolSimulator,
    SimEvaluation,
    Simulator,
    evaluate_sim,
    mesh_targets,
)
from gpnet.evaluate.topk import TOP_K_RULES, success_at_k

__all__ = [
    "AntipodalPlannerConfig",
    "BenchmarkConfig",
    "GpnetProtocolSimulator",
    "GraspFileGroundTruth",
    "GroundTruthSource",
    "ObjectMatches",
    "ProtocolSimulator",
    "RandomPlannerConfig",
    "RuleConfig",
    "RuleEvaluation",
    "SeedProtocolSimulator",
    "SimEvalConfig",
    "SimEvaluation",
    "Simulator",
    "TOP_K_RULES",
    "evaluate_rule",
    "evaluate_sim",
    "match_predictions",
    "mesh_targets",
    "rank_predictions",
    "success_at_k",
    "top_k_counts",
]

# ``gpnet.evaluate(predictions, ...)`` is the library call of ``gpnet evaluate``
# (:func:`gpnet.evaluate.run.evaluate`): this package is callable (gpnet._callable).
from gpnet._callable import make_callable  # noqa: E402

make_callable(__name__, "gpnet.evaluate.run:evaluate")
