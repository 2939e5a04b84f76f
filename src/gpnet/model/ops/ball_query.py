"""Ball query: neighbours within a radius, batched, via a dense distance matrix."""

from __future__ import annotations

import numpy as np
import torch


def ball_query(xyz: torch.Tensor, centres: torch.Tensor, radius: float, nsample: int,
               sq_dist: torch.Tensor | None = None) -> torch.Tensor:
    """The first ``nsample`` points (in index order) within ``radius`` of each centre.

    Matches the original CUDA kernel: neighbours are taken in increasing point index; a
    centre with fewer than ``nsample`` neighbours repeats its first neighbour; a centre
    with none gets index 0 (cannot happen when the centres are a subset of ``xyz``).
    Memory is ``B·M·N`` (a few MB for the backbone's sizes).

    Args:
        xyz: ``(B, N, 3)`` points.
        centres: ``(B, M, 3)`` query centres (same unit as ``xyz``).
        radius: strict upper bound on the distance.
        nsample: neighbours per centre.
        sq_dist: optional precomputed ``(B, M, N)`` squared distances (shared by the scales
            of a multi-scale level).
    Returns:
        ``(B, M, nsample)`` int64 indices into ``N``.
    """
    b, n = xyz.shape[:2]
    m = centres.shape[1]
    out = torch.full((b, m, nsample), -1, dtype=torch.long, device=xyz.device)
    if n == 0 or m == 0:
        return out.clamp_(min=0)
    d2 = sq_dist if sq_dist is not None else torch.cdist(centres, xyz).square_()
    inside = d2 < radius * radius
    # rank of each neighbour in index order; keep ranks 1..nsample (no sort or top-k needed)
    rank = inside.cumsum(-1, dtype=torch.int32)
    bi, mi, ni = torch.nonzero(inside & (rank <= nsample), as_tuple=True)
    out[bi, mi, rank[bi, mi, ni].long() - 1] = ni
    first = out[..., :1].clamp(min=0)  # a centre without neighbours gets index 0
    return torch.where(out < 0, first.expand_as(out), out)


def ball_query_naive(xyz, centres, radius: float, nsample: int) -> np.ndarray:
    """Reference ball query with Python loops (float64 distances)."""
    pts = np.asarray(xyz, dtype=np.float64)
    cen = np.asarray(centres, dtype=np.float64)
    out = np.zeros(cen.shape[:2] + (nsample,), dtype=np.int64)
    for b in range(cen.shape[0]):
        for m in range(cen.shape[1]):
            found = [j for j in range(pts.shape[1]) if ((pts[b, j] - cen[b, m]) ** 2).sum() < radius ** 2]
            found = found[:nsample]
            if not found:
                found = [0]
            out[b, m] = found + [found[0]] * (nsample - len(found))
    return out
