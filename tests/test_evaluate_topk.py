"""The top-k rules (ceil, the GPNet simulator's, GPNet's rule-based evaluation's) and success@k."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from gpnet.errors import ConfigError, InputError
from gpnet.evaluate.topk import TOP_K_RULES, check_top_k_rule, success_at_k, top_k_counts

KS = (10, 30, 50, 100)


@pytest.mark.parametrize("n, rule, counts", [
    # N = 15: 1.5, 4.5, 7.5, 15
    (15, "gpnet-sim", [1, 4, 8, 15]),     # int(1.5) = 1, round(4.5) = 4, round(7.5) = 8 (half to even)
    (15, "gpnet-rule", [1, 4, 7, 15]),    # int(...) throughout
    (15, "ceil", [2, 5, 8, 15]),
    # N = 5: 0.5, 1.5, 2.5, 5
    (5, "gpnet-sim", [1, 2, 2, 5]),       # int(0.5) = 0 -> 1, round(1.5) = 2, round(2.5) = 2
    (5, "gpnet-rule", [1, 1, 2, 5]),
    (5, "ceil", [1, 2, 3, 5]),
    # N = 3: 0.3 * 3 is 0.8999999999999999 in float64
    (3, "gpnet-sim", [1, 1, 2, 3]),
    (3, "gpnet-rule", [1, 1, 1, 3]),
    (3, "ceil", [1, 1, 2, 3]),
    (10, "gpnet-sim", [1, 3, 5, 10]),
    (10, "gpnet-rule", [1, 3, 5, 10]),
    (10, "ceil", [1, 3, 5, 10]),
    (1, "gpnet-sim", [1, 1, 1, 1]),
    (10_000, "gpnet-rule", [1000, 3000, 5000, 10000]),
])
def test_hand_computed_counts(n, rule, counts):
    assert top_k_counts(n, KS, rule).tolist() == counts


def test_other_k_levels():
    # gpnet-sim outside {10, 30, 50, 100}: round(k / 100 * N), at least 1
    assert top_k_counts(10, [5, 20, 25, 35], "gpnet-sim").tolist() == [1, 2, 2, 4]   # round(0.5)=0->1, 2, round(2.5)=2, round(3.5)=4
    assert top_k_counts(10, [5, 20, 25, 35], "gpnet-rule").tolist() == [1, 2, 2, 3]
    assert top_k_counts(10, [5, 20, 25, 35], "ceil").tolist() == [1, 2, 3, 4]


def test_no_grasps_and_bad_input():
    for rule in TOP_K_RULES:
        assert top_k_counts(0, KS, rule).tolist() == [0, 0, 0, 0]
        assert np.isnan(success_at_k(np.zeros(0, bool), KS, rule)).all()
    with pytest.raises(ConfigError, match="unknown top-k rule 'round' .use ceil, gpnet-sim, gpnet-rule."):
        top_k_counts(5, KS, "round")
    with pytest.raises(ConfigError):
        check_top_k_rule("")
    with pytest.raises(InputError, match="n must be >= 0"):
        top_k_counts(-1, KS, "ceil")
    with pytest.raises(InputError, match="need 8 ranked outcomes, have 3"):
        success_at_k(np.ones(3, bool), (10, 30, 50), "gpnet-sim", n=15)


def test_success_at_k_on_ranked_outcomes():
    success = np.zeros(15, bool)
    success[[1, 5, 7]] = True          # ranks 1, 5, 7 of 15 succeed
    # top 1, 4, 8, 15: 0/1, 1/4, 3/8, 3/15
    np.testing.assert_allclose(success_at_k(success, KS, "gpnet-sim"), [0.0, 25.0, 37.5, 20.0])
    # top 1, 4, 7, 15: 0/1, 1/4, 2/7, 3/15
    np.testing.assert_allclose(success_at_k(success, KS, "gpnet-rule"), [0.0, 25.0, 200 / 7, 20.0])
    # top 2, 5, 8, 15: 1/2, 1/5, 3/8, 3/15
    np.testing.assert_allclose(success_at_k(success, KS, "ceil"), [50.0, 20.0, 37.5, 20.0])
    # only the deepest set needs simulating: n counts the ranked grasps, success holds the top 8
    np.testing.assert_allclose(success_at_k(success[:8], (10, 30, 50), "gpnet-sim", n=15), [0.0, 25.0, 37.5])


def original_get_statistic(annotation_success: np.ndarray) -> tuple[float, float, float, float]:
    """One object's numbers as the public GPNet simulator's ``AutoGraspUtil.getStatistic`` computes them."""
    annotation_num = len(annotation_success)
    top10_num = int(0.1 * annotation_num)
    if top10_num == 0:
        top10_num = 1
    top30_num = round(0.3 * annotation_num)
    if top30_num == 0:
        top30_num = 1
    top50_num = round(0.5 * annotation_num)
    if top50_num == 0:
        top50_num = 1
    return (np.sum(annotation_success[:top10_num]) / top10_num, np.sum(annotation_success[:top30_num]) / top30_num,
            np.sum(annotation_success[:top50_num]) / top50_num, np.sum(annotation_success) / annotation_num)


def test_gpnet_sim_rule_reproduces_the_original_statistic_on_the_reference_statuses(shared_dir):
    """Per object of ``reference/gpnet-sim-outcomes.csv`` (statuses in grasp-index order), and
    per prefix of its ranked list (so that N takes every value 1-60, ties included), the
    original's top-10/30/50/100 % success equals ours with the ``gpnet-sim`` rule."""
    path = shared_dir / "reference" / "gpnet-sim-outcomes.csv"
    if not path.is_file():
        pytest.skip(f"{path} is not present")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    per_object: dict[str, dict[int, int]] = {}
    for r in rows:
        per_object.setdefault(r["object_id"], {})[int(r["grasp_index"])] = int(r["status"])
    assert len(per_object) == 40
    checked = 0
    for object_id, statuses in per_object.items():
        success = np.array([statuses[i] == 0 for i in sorted(statuses)])
        for n in range(1, len(success) + 1):
            theirs = 100.0 * np.array(original_get_statistic(success[:n]))
            ours = success_at_k(success[:n], KS, "gpnet-sim")
            np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9, err_msg=f"{object_id}, first {n}")
            checked += 1
    assert checked == 2400
    # the ceil rule is not the original's: it differs on some prefixes
    assert any(not np.allclose(success_at_k(s[:n], KS, "ceil"), 100.0 * np.array(original_get_statistic(s[:n])))
               for s in [np.array([per_object[o][i] == 0 for i in sorted(per_object[o])]) for o in per_object]
               for n in range(1, 61))
