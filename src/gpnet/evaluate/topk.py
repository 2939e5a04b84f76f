"""The top-k % of ``N`` ranked grasps, and success@k %, under one of three written rules.

success@k % of ``N`` ranked grasps (best first) = 100 · (successes among the first
``n_k``) / ``n_k``, where the rule gives ``n_k``:

* ``"ceil"``: ``n_k = ceil(k / 100 · N)``, at least 1.  gpnet's own rule before the GPNet
  rules were written down (the tables measured earlier in the README used it).
* ``"gpnet-sim"``: the public GPNet simulator's ``getStatistic``
  (mrudorfer/GPNet-simulator, ``gpnet_sim/AutoGraspShapeCoreUtil.py``):
  ``n_10 = int(0.1 · N)``, ``n_30 = round(0.3 · N)``, ``n_50 = round(0.5 · N)`` with
  Python's ``round`` (half to even: ``round(4.5) = 4``, ``round(7.5) = 8``), ``n_100 = N``,
  each at least 1.  A k outside {10, 30, 50, 100} gets ``round(k / 100 · N)``, at least 1.
  The default of simulation-based success (``gpnet simulate``, ``gpnet evaluate --sim``,
  ``gpnet demo``, ``gpnet benchmark-planners --sim``).
* ``"gpnet-rule"``: GPNet's rule-based evaluation, ``precision_and_recall_at_k_percent``
  (Gorilla-Lab-SCUT/GPNet, ``tools/coverage_vs_precision.py``): ``n_k = int(k / 100 · N)``,
  at least 1, for every k.  The default of rule-based success and coverage
  (:mod:`gpnet.evaluate.rule`).

Every rule gives ``n_k = 0`` for ``N = 0`` and never more than ``N``.  The products are
taken in float64 exactly as the originals write them (``k / 100`` is the double nearest
``k / 100``, the same value as their literals ``0.1``, ``0.3``, ``0.5``), so the counts are
theirs, truncation and ties included.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from gpnet.errors import ConfigError, InputError

#: Every top-k rule (module docstring).
TOP_K_RULES = ("ceil", "gpnet-sim", "gpnet-rule")
#: Default rule of simulation-based success@k.
SIM_TOP_K_RULE = "gpnet-sim"
#: Default rule of rule-based success@k and coverage@k.
RULE_TOP_K_RULE = "gpnet-rule"


def check_top_k_rule(rule: str) -> str:
    """``rule`` if it is one of :data:`TOP_K_RULES`, else a one-line :class:`ConfigError`."""
    if rule not in TOP_K_RULES:
        raise ConfigError(f"unknown top-k rule {rule!r} (use {', '.join(TOP_K_RULES)})")
    return rule


def _count(n: int, k: float, rule: str) -> int:
    share = k / 100.0 * n
    if rule == "ceil":
        # the epsilon keeps e.g. 30 % of 10 at exactly 3 despite float rounding
        return math.ceil(share - 1e-9)
    if rule == "gpnet-sim":
        if k == 10:
            return int(share)
        if k == 100:
            return n
        return round(share)
    return int(share)  # gpnet-rule


def top_k_counts(n: int, top_k_percent: Sequence[float], rule: str) -> np.ndarray:
    """``(K,)`` int64: how many of ``n`` ranked grasps the top k % is, per k, under ``rule``.

    Args:
        n: number of ranked grasps (>= 0).
        top_k_percent: k levels in percent, each in (0, 100].
        rule: one of :data:`TOP_K_RULES` (module docstring).
    """
    check_top_k_rule(rule)
    n = int(n)
    if n < 0:
        raise InputError(f"top_k_counts: n must be >= 0, got {n}")
    counts = [_count(n, float(k), rule) for k in top_k_percent]
    return np.clip(np.asarray(counts, dtype=np.int64).reshape(-1), 1 if n > 0 else 0, n)


def success_at_k(success, top_k_percent: Sequence[float], rule: str, n: int | None = None) -> np.ndarray:
    """``(K,)`` float64 success@k in %: the share of successes among the top k % of ranked grasps.

    Args:
        success: ``(M,)`` bool, True where a ranked grasp (best first) succeeded.
        top_k_percent: k levels in percent.
        rule: one of :data:`TOP_K_RULES`.
        n: how many ranked grasps the top-k % sets are taken from (default ``M``); only the
            deepest set needs to be in ``success`` (e.g. only it was simulated).
    Returns:
        Percentages; NaN for every k when ``n == 0`` (no grasp: the caller decides what that scores).
    """
    success = np.asarray(success, dtype=bool).reshape(-1)
    n = len(success) if n is None else int(n)
    counts = top_k_counts(n, top_k_percent, rule)
    if n == 0:
        return np.full(len(counts), np.nan)
    if counts.max() > len(success):
        raise InputError(f"success_at_k: the top-k sets need {counts.max()} ranked outcomes, have {len(success)}")
    hits = np.concatenate([[0], np.cumsum(success)])
    return 100.0 * hits[counts] / counts
