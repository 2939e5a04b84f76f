"""Feature propagation: inverse-distance interpolation from the three nearest known points."""

from __future__ import annotations

import numpy as np
import torch

from gpnet.model.ops.group_points import group_points

_EPS = 1e-8


def three_nn_interpolate(unknown: torch.Tensor, known: torch.Tensor, known_features: torch.Tensor) -> torch.Tensor:
    """Interpolate features at ``unknown`` points from their three nearest ``known`` points.

    Weights are ``1 / (d + 1e-8)`` of the Euclidean distances, normalised to sum to one
    (as in the PointNet++ reference code).  With fewer than three known points, all are used.

    Args:
        unknown: ``(B, n, 3)`` query points.
        known: ``(B, m, 3)`` points carrying features.
        known_features: ``(B, m, C)``.
    Returns:
        ``(B, n, C)`` interpolated features.
    """
    idx, weight = three_nn_weights(unknown, known)
    return (group_points(known_features, idx) * weight[..., None]).sum(-2)


def three_nn_weights(unknown: torch.Tensor, known: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The interpolation of :func:`three_nn_interpolate` without the features: ``index (B, n, k)``
    int64 of the ``k = min(3, m)`` nearest known points and ``weight (B, n, k)`` (rows sum to 1)."""
    k = min(3, known.shape[1])
    with torch.no_grad():
        dist, idx = torch.cdist(unknown, known).topk(k, dim=-1, largest=False, sorted=True)
        weight = 1.0 / (dist + _EPS)
        weight = weight / weight.sum(-1, keepdim=True)
    return idx, weight


def three_nn_interpolate_naive(unknown, known, known_features) -> np.ndarray:
    """Reference interpolation with Python loops (float64)."""
    u = np.asarray(unknown, dtype=np.float64)
    kp = np.asarray(known, dtype=np.float64)
    f = np.asarray(known_features, dtype=np.float64)
    out = np.zeros(u.shape[:2] + (f.shape[-1],))
    for b in range(u.shape[0]):
        for i in range(u.shape[1]):
            d = np.sqrt(((kp[b] - u[b, i]) ** 2).sum(-1))
            order = np.argsort(d, kind="stable")[:3]
            w = 1.0 / (d[order] + _EPS)
            out[b, i] = (w[:, None] * f[b, order]).sum(0) / w.sum()
    return out
