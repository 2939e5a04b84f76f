"""Report folders: Markdown tables, CSV, JSON summary and PNG plots."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from gpnet.evaluate.benchmark import run_benchmark
from gpnet.evaluate.config import BenchmarkConfig, RuleConfig, SimEvalConfig
from gpnet.evaluate.planners import Observation
from gpnet.evaluate.report import calibration_bins, markdown_table, write_report
from gpnet.evaluate.rule import ObjectMatches, RuleEvaluation
from gpnet.evaluate.simulation import ObjectOutcomes, SimEvaluation
from gpnet.sim import protocol_spec
from gpnet.grasp import Grasps


def read_png(path):
    import matplotlib.image

    image = matplotlib.image.imread(path)
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
    return image


def rule_eval() -> RuleEvaluation:
    items = (
        ObjectMatches("a", "a", np.array([True, False, True, True]), np.array([0, 2, 4])),
        ObjectMatches("b", "b", np.zeros(0, bool), np.array([0, 0])),       # no predictions
        ObjectMatches("c", "c", np.array([False, False]), np.zeros(0, np.int64)),  # no positives
    )
    return RuleEvaluation(items, RuleConfig())


def sim_eval() -> SimEvaluation:
    rng = np.random.default_rng(0)
    scores = np.sort(rng.uniform(0, 1, 40))[::-1]
    statuses = np.where(rng.uniform(0, 1, 40) < scores, 0, rng.integers(1, 7, 40))
    items = (ObjectOutcomes("a", statuses, scores, 40), ObjectOutcomes("b", np.zeros(0, np.int64), np.zeros(0), 0))
    return SimEvaluation(items, SimEvalConfig(), protocol_spec("gpnet").names)


def test_rule_and_sim_report(tmp_path):
    out = tmp_path / "report"
    path = write_report(out, rule=rule_eval(), sim=sim_eval(), inputs={"predictions": "p.txt"})
    assert path == out / "report.md"
    text = path.read_text()
    for needle in ("## Rule-based evaluation", "success@10%", "coverage@100%", "Objects without predictions",
                   "`b`", "Objects without positives", "`c`", "## Simulation-based evaluation (gpnet protocol)",
                   "sim success@50%", "![calibration](calibration.png)", "### Score calibration"):
        assert needle in text, needle
    # a: top-k counts (GPNet's rule) 1, 1, 2, 4 -> success 100/100/50/75, coverage 33.3/33.3/33.3/66.7;
    # b (no predictions) scores 0; c (no positives) scores success 0 and is left out of coverage
    assert "| mean over 3 | 6 | 5 | 33.3 | 33.3 | 16.7 | 25.0 | 16.7 | 16.7 | 16.7 | 33.3 |" in text
    assert "top-k rule `gpnet-rule`" in text and "top-k rule `gpnet-sim`" in text and "Engine `pybullet`" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["rule"]["missing_predictions"] == ["b"] and summary["rule"]["without_positives"] == ["c"]
    assert summary["sim"]["outcomes"]["success"] + sum(
        v for k, v in summary["sim"]["outcomes"].items() if k != "success") == 40
    assert sum(b["count"] for b in summary["sim"]["calibration"]) == 40
    rows = list(csv.reader((out / "rule_per_object.csv").open()))
    assert rows[0][:3] == ["object", "predictions", "positives"] and len(rows) == 1 + 3 + 1
    assert rows[3][-1] == ""           # c: coverage undefined -> empty cell
    for png in ("success_coverage.png", "outcomes.png", "calibration.png"):
        image = read_png(out / png)
        assert image[..., :3].std() > 0.01     # not a blank canvas
    # rewriting replaces the folder atomically (no stale files from the first report)
    write_report(out, rule=rule_eval())
    assert not (out / "outcomes.png").exists() and (out / "success_coverage.png").exists()


def test_benchmark_report(tmp_path):
    class Fixed:
        def __init__(self, name, grasps):
            self.name, self.grasps = name, grasps

        def plan(self, observation):
            return self.grasps, {"total_s": 0.25}

    class GT:
        def object_ids(self):
            return ["a"]

        def grasps(self, object_id):
            return Grasps(np.zeros((2, 3)), np.repeat(np.eye(3)[None], 2, axis=0)), np.ones(2, bool)

    g = Grasps(np.zeros((3, 3)), np.repeat(np.eye(3)[None], 3, axis=0), scores=[3.0, 2.0, 1.0])
    result = run_benchmark([Observation("a", np.zeros((4, 3)))], [Fixed("p1", g), Fixed("p2", g[:1])], GT(),
                           BenchmarkConfig(planners=("random",), n_grasps=3))
    write_report(tmp_path / "bench", benchmark=result, title="bench")
    text = (tmp_path / "bench" / "report.md").read_text()
    assert "## Planners (same objects and views)" in text and "| p1 | 1 | 3.0 | 0.2" in text
    rows = list(csv.reader((tmp_path / "bench" / "planners.csv").open()))
    assert [r[0] for r in rows[1:]] == ["p1", "p2"]
    read_png(tmp_path / "bench" / "success_coverage.png")


def test_calibration_bins():
    scores = np.array([0.1, 0.2, 0.3, 0.4, 0.6, 0.7, 0.8, 0.9])
    success = np.array([0, 0, 0, 1, 1, 1, 1, 1], bool)
    bins = calibration_bins(scores, success, n_bins=2)
    assert [b["count"] for b in bins] == [4, 4]
    assert [b["success_percent"] for b in bins] == [25.0, 100.0]
    assert bins[0]["mean_score"] == pytest.approx(0.25)
    assert calibration_bins(np.zeros(0), np.zeros(0, bool)) == []
    one = calibration_bins(np.full(5, 0.5), np.ones(5, bool))
    assert len(one) == 1 and one[0]["count"] == 5


def test_markdown_table_formats_missing_values():
    text = markdown_table(["a", "b"], [["x|y", float("nan")], ["z", 1.25]])
    assert text.splitlines()[2] == "| x\\|y | n/a |" and text.splitlines()[3] == "| z | 1.2 |"
