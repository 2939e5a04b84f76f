"""Rule-based success@k % and coverage@k %: hand-built cases, symmetry, naive twin, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from gpnet.errors import ConfigError, FileFormatError, InputError
from gpnet.evaluate.config import RuleConfig
from gpnet.evaluate.rule import (
    GraspFileGroundTruth,
    evaluate_rule,
    match_predictions,
    rank_predictions,
    top_k_counts,
)
from gpnet.grasp import Grasps, rotation_distance, write_grasp_sets, write_gpnet_text

from evaluation_fakes import DictGroundTruth

KS = (10, 30, 50, 100)
RZ_PI = np.diag([-1.0, -1.0, 1.0])


def rot(axis: str, deg: float) -> np.ndarray:
    return Rotation.from_euler(axis, deg, degrees=True).as_matrix()


def grasps(centres, rotations, scores=None) -> Grasps:
    return Grasps(np.asarray(centres, float), np.asarray(rotations, float), scores=scores)


@pytest.fixture
def hand_case():
    """Two positives, five ranked predictions with known matches (see the test below)."""
    r0 = rot("y", 20) @ rot("x", 110)
    r1 = rot("z", 70) @ rot("x", 95)
    positives = grasps([[0, 0, 0.05], [0.1, 0, 0.05]], [r0, r1])
    predictions = grasps(
        [[0.01, 0, 0.05],          # 0: 1 cm and 10° from positive 0 -> match
         [0.5, 0.5, 0.5],          # 1: far away
         [0.1, 0, 0.05],           # 2: the 180° twin of positive 1 -> match (symmetric only)
         [0, 0.005, 0.05],         # 3: at positive 0 but 45° off
         [0.03, 0, 0.05]],         # 4: 3 cm from positive 0
        [r0 @ rot("x", 10), r0, r1 @ RZ_PI, r0 @ rot("y", 45), r0])
    return predictions, positives


def test_hand_built_success_and_coverage(hand_case):
    predictions, positives = hand_case
    m = match_predictions(predictions, positives, RuleConfig())
    assert m.prediction_matched.tolist() == [True, False, True, False, False]
    assert m.first_match_rank.tolist() == [0, 2]
    # GPNet's rule (the default), top-k counts for N = 5: int(0.5) -> 1, int(1.5) = 1, int(2.5) = 2, 5
    np.testing.assert_allclose(m.success_percent(KS), [100.0, 100.0, 50.0, 40.0])
    np.testing.assert_allclose(m.coverage_percent(KS), [50.0, 50.0, 50.0, 100.0])
    # the ceil rule: 1, 2, 3, 5
    np.testing.assert_allclose(m.success_percent(KS, "ceil"), [100.0, 50.0, 200.0 / 3.0, 40.0])
    np.testing.assert_allclose(m.coverage_percent(KS, "ceil"), [50.0, 50.0, 100.0, 100.0])


def test_symmetry_twin_matches_only_when_symmetric(hand_case):
    predictions, positives = hand_case
    m = match_predictions(predictions, positives, RuleConfig(symmetric=False))
    assert m.prediction_matched.tolist() == [True, False, False, False, False]
    np.testing.assert_allclose(m.success_percent(KS), [100.0, 100.0, 50.0, 20.0])
    np.testing.assert_allclose(m.coverage_percent(KS), [50.0, 50.0, 50.0, 50.0])


def test_thresholds_are_inclusive_and_configurable():
    r = rot("x", 100)
    positive = grasps([[0, 0, 0.05]], [r])
    inside = grasps([[0.0249, 0, 0.05]], [r @ rot("z", 29.9)])
    outside_c = grasps([[0.0251, 0, 0.05]], [r])
    outside_a = grasps([[0, 0, 0.05]], [r @ rot("z", 30.1)])
    cfg = RuleConfig()
    assert match_predictions(inside, positive, cfg).prediction_matched.all()
    assert not match_predictions(outside_c, positive, cfg).prediction_matched.any()
    assert not match_predictions(outside_a, positive, cfg).prediction_matched.any()
    wide = RuleConfig(centre_threshold=0.03, angle_threshold_deg=31.0)
    assert match_predictions(outside_c, positive, wide).prediction_matched.all()
    assert match_predictions(outside_a, positive, wide).prediction_matched.all()


def test_top_k_counts_is_reexported_with_the_rule_argument():
    assert top_k_counts(5, KS, "ceil").tolist() == [1, 2, 3, 5]
    assert top_k_counts(5, KS, "gpnet-rule").tolist() == [1, 1, 2, 5]


def test_the_rule_config_picks_the_top_k_rule(hand_case):
    predictions, positives = hand_case
    gt = DictGroundTruth({"a": (positives, np.ones(2, bool))})
    default = evaluate_rule({"a": predictions}, gt)
    assert default.config.top_k_rule == "gpnet-rule"
    np.testing.assert_allclose(default.mean_success(), [100.0, 100.0, 50.0, 40.0])
    ceil = evaluate_rule({"a": predictions}, gt, RuleConfig(top_k_rule="ceil"))
    np.testing.assert_allclose(ceil.mean_success(), [100.0, 50.0, 200.0 / 3.0, 40.0])
    np.testing.assert_allclose(ceil.mean_coverage(), [50.0, 50.0, 100.0, 100.0])
    with pytest.raises(ConfigError, match="top_k_rule must be one of ceil, gpnet-sim, gpnet-rule"):
        RuleConfig(top_k_rule="round")


def naive_matches(pred: Grasps, pos: Grasps, cfg: RuleConfig):
    matched = np.zeros(len(pred), bool)
    first = np.full(len(pos), len(pred))
    for i in range(len(pred)):
        for j in range(len(pos)):
            d = np.linalg.norm(pred.centres[i] - pos.centres[j])
            a = rotation_distance(pred.rotations[i:i + 1], pos.rotations[j:j + 1], cfg.symmetric)[0]
            if d <= cfg.centre_threshold and a <= math.radians(cfg.angle_threshold_deg):
                matched[i] = True
                first[j] = min(first[j], i)
    return matched, first


@settings(max_examples=25, deadline=None)
@given(n=st.integers(0, 25), m=st.integers(0, 25), seed=st.integers(0, 2**31 - 1),
       chunk=st.sampled_from([1, 7, 4_000_000]), symmetric=st.booleans())
def test_fast_equals_naive(n, m, seed, chunk, symmetric):
    rng = np.random.default_rng(seed)
    # clustered centres and a few shared orientations so that matches actually happen
    base = Rotation.random(3, random_state=seed).as_matrix()

    def draw(k):
        r = base[rng.integers(0, 3, k)] @ Rotation.from_rotvec(rng.normal(0, 0.4, (k, 3))).as_matrix() if k else np.zeros((0, 3, 3))
        if k:
            r = np.where(rng.random(k)[:, None, None] < 0.5, r @ RZ_PI, r)
        return grasps(rng.normal(0, 0.02, (k, 3)), r)

    pred, pos = draw(n), draw(m)
    cfg = RuleConfig(symmetric=symmetric, chunk_elements=chunk)
    fast = match_predictions(pred, pos, cfg)
    matched, first = naive_matches(pred, pos, cfg)
    assert fast.prediction_matched.tolist() == matched.tolist()
    assert fast.first_match_rank.tolist() == first.tolist()
    succ, cov = fast.success_percent(KS), fast.coverage_percent(KS)
    assert np.all((succ >= 0) & (succ <= 100))
    if m:
        assert np.all(np.diff(cov) >= 0)  # coverage never drops as k grows
        assert cov[-1] == pytest.approx(100.0 * np.mean(first < n))


def test_ranking_by_score_then_file_order():
    r = np.repeat(np.eye(3)[None], 3, axis=0)
    g = grasps(np.arange(9.0).reshape(3, 3), r, scores=[0.2, np.nan, 0.9])
    assert rank_predictions(g).centres[:, 0].tolist() == [6.0, 0.0, 3.0]
    unscored = grasps(np.arange(9.0).reshape(3, 3), r)
    assert rank_predictions(unscored).centres[:, 0].tolist() == [0.0, 3.0, 6.0]


def test_objects_without_predictions_count_as_zero_and_are_listed(hand_case):
    predictions, positives = hand_case
    gt = DictGroundTruth({"a": (positives, np.ones(2, bool)), "b": (positives, np.ones(2, bool)),
                          "c": (positives, np.zeros(2, bool))})
    result = evaluate_rule({"a": predictions, "c": predictions}, gt)
    assert result.missing_predictions == ["b"]
    assert result.without_positives == ["c"]
    per = {r["label"]: r for r in result.per_object()}
    assert per["b"]["success"] == [0.0] * 4 and per["b"]["coverage"] == [0.0] * 4
    assert per["c"]["success"] == [0.0] * 4 and all(math.isnan(v) for v in per["c"]["coverage"])
    a_succ = np.array(per["a"]["success"])
    # success averages over a, b (0) and c (0); coverage over a and b only
    np.testing.assert_allclose(result.mean_success(), a_succ / 3.0)
    np.testing.assert_allclose(result.mean_coverage(), np.array(per["a"]["coverage"]) / 2.0)
    summary = result.summary()
    assert summary["missing_predictions"] == ["b"] and summary["n_objects"] == 3


def test_unknown_prediction_objects_are_an_error(hand_case):
    predictions, positives = hand_case
    gt = DictGroundTruth({"a": (positives, np.ones(2, bool))})
    with pytest.raises(InputError, match="unknown to .*: zzz"):
        evaluate_rule({"a": predictions, "zzz": predictions}, gt)


def test_ground_truth_from_files(tmp_path, hand_case):
    predictions, positives = hand_case
    txt = tmp_path / "gt.txt"
    write_gpnet_text(txt, {"a": positives})
    gt = GraspFileGroundTruth(txt)
    g, ok = gt.grasps("a")
    assert gt.object_ids() == ["a"] and ok.tolist() == [True, True]
    np.testing.assert_allclose(g.centres, positives.centres, atol=1e-12)

    h5 = tmp_path / "gt.h5"
    write_grasp_sets(h5, {"a": positives, "b": positives}, {"a": {"success": np.array([1.0, 0.0])}})
    gt = GraspFileGroundTruth(h5)
    assert gt.grasps("a")[1].tolist() == [True, False]
    assert gt.grasps("b")[1].tolist() == [True, True]      # no labels: all positive
    result = evaluate_rule({"a": predictions}, gt)
    per = {r["label"]: r for r in result.per_object()}
    # only positive 0 remains for "a"; it is matched by prediction 0
    assert per["a"]["coverage"] == [100.0] * 4
    np.testing.assert_allclose(per["a"]["success"], [100.0, 100.0, 50.0, 20.0])  # top 1, 1, 2, 5
    with pytest.raises(InputError, match="no ground truth"):
        gt.grasps("nope")


def test_bad_config():
    with pytest.raises(ConfigError, match="centre_threshold"):
        RuleConfig(centre_threshold=-1.0)
    with pytest.raises(ConfigError, match="top_k_percent"):
        RuleConfig(top_k_percent=(50, 10))
    with pytest.raises(ConfigError, match="top_k_percent"):
        RuleConfig(top_k_percent=(0, 10))
    assert RuleConfig.from_dict(RuleConfig(top_k_percent=(5, 100)).to_dict()) == RuleConfig(top_k_percent=(5, 100))


def test_bad_ground_truth_file(tmp_path):
    with pytest.raises(FileFormatError, match="no such file"):
        GraspFileGroundTruth(tmp_path / "missing.h5")
    bad = tmp_path / "bad.txt"
    bad.write_text("obj\n0,0,0,1,0,0\n")
    with pytest.raises(FileFormatError, match=":2:"):
        GraspFileGroundTruth(bad)
