"""Farthest point sampling (FPS), batched over clouds: the one FPS of the package
(:func:`gpnet.render.farthest_point_sampling` is its single-cloud numpy front end)."""

from __future__ import annotations

import numpy as np
import torch


def farthest_point_sample(xyz: torch.Tensor, npoint: int, start: torch.Tensor | None = None) -> torch.Tensor:
    """Indices of ``npoint`` farthest-point samples of each cloud.

    The iteration over ``npoint`` is sequential by nature; each step is vectorised over the
    batch and the points, and costs four tensor ops: the squared distance to the newest
    sample is one batched product of augmented coordinates (``[x, |x|², 1] · [−2c, 1, |c|²]``)
    instead of a subtraction and a reduction over the size-3 axis.  Like the original CUDA kernel it
    starts at index 0 (unless ``start`` says otherwise) and picks the lowest index on ties, so the
    result is deterministic.

    Args:
        xyz: ``(B, N, 3)`` float points (any unit).
        npoint: number of samples, ``1 <= npoint <= N``.
        start: ``(B,)`` int64 index of each cloud's first sample (default 0).
    Returns:
        ``(B, npoint)`` int64 indices into ``N``.
    """
    b, n, _ = xyz.shape
    if not 1 <= npoint <= n:
        raise ValueError(f"farthest_point_sample: npoint={npoint} must be in [1, {n}]")
    # |x − c|² = [x, |x|², 1] · [−2c, 1, |c|²]: one gather and one batched product per step
    sq = (xyz * xyz).sum(-1, keepdim=True)
    ones = torch.ones_like(sq)
    points_aug = torch.cat([xyz, sq, ones], -1).transpose(1, 2).contiguous()  # (B, 5, N)
    centres_aug = torch.cat([-2.0 * xyz, ones, sq], -1)  # (B, N, 5)
    nearest = torch.full((b, 1, n), float("inf"), dtype=xyz.dtype, device=xyz.device)
    if start is None:
        last = torch.zeros(b, 1, 1, dtype=torch.long, device=xyz.device)
    else:
        last = torch.as_tensor(start, dtype=torch.long, device=xyz.device).reshape(b, 1, 1)
        if bool(((last < 0) | (last >= n)).any()):
            raise ValueError(f"farthest_point_sample: start indices must be in [0, {n})")
    chosen = [last.view(b)]
    for _ in range(1, npoint):
        centre = torch.gather(centres_aug, 1, last.expand(b, 1, 5))  # (B, 1, 5)
        torch.minimum(nearest, torch.bmm(centre, points_aug), out=nearest)
        last = nearest.argmax(dim=2, keepdim=True)  # first maximum on ties
        chosen.append(last.view(b))
    return torch.stack(chosen, 1)


def farthest_point_sample_naive(xyz, npoint: int) -> np.ndarray:
    """Reference FPS with Python loops over points (float64); same tie rule."""
    pts = np.asarray(xyz, dtype=np.float64)
    out = np.zeros((pts.shape[0], npoint), dtype=np.int64)
    for bi, cloud in enumerate(pts):
        chosen = [0]
        nearest = [float("inf")] * len(cloud)
        for _ in range(1, npoint):
            c = cloud[chosen[-1]]
            for j, p in enumerate(cloud):
                nearest[j] = min(nearest[j], float(((p - c) ** 2).sum()))
            chosen.append(int(np.argmax(nearest)))
        out[bi] = chosen
    return out
