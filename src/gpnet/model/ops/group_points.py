"""Grouping: gather per-point rows for index sets, batched."""

from __future__ import annotations

import numpy as np
import torch


def group_points(features: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """Gather rows of ``features`` for every index.

    Args:
        features: ``(B, N, C)`` per-point rows (channel-last).
        index: ``(B, ...)`` int64 indices into ``N`` (e.g. ``(B, M, K)``).
    Returns:
        ``(B, ..., C)``: ``out[b, ...] = features[b, index[b, ...]]``.
    """
    b, n, c = features.shape
    flat = index.reshape(b, -1)
    offset = (torch.arange(b, device=index.device) * n)[:, None]
    rows = features.reshape(b * n, c).index_select(0, (flat + offset).reshape(-1))
    return rows.reshape(index.shape + (c,))


def group_points_naive(features, index) -> np.ndarray:
    """Reference grouping with a Python loop over the batch."""
    f = np.asarray(features)
    idx = np.asarray(index)
    return np.stack([f[b][idx[b]] for b in range(f.shape[0])])
