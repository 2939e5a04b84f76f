"""Grid anchors (method §3): cell centres of a regular grid over the workspace cube.

The workspace is the cube ``x, y ∈ [−s/2, s/2]``, ``z ∈ [0, s]`` (s = 0.22 m) in the world
frame; a ``n × n × n`` grid (n = 10) has cell centres spaced ``s / n`` = 0.022 m apart.
Each anchor stands for the grasp centres within ``r = spacing·√3`` of it.
"""

from __future__ import annotations

import math

import torch


def grid_anchors(cells: int = 10, size: float = 0.22, device=None, dtype=torch.float32) -> torch.Tensor:
    """All ``(cells³, 3)`` cell centres (m, world frame), x fastest, then y, then z."""
    spacing = size / cells
    axis = (torch.arange(cells, dtype=torch.float64) + 0.5) * spacing
    x = axis - size / 2
    z = axis
    gz, gy, gx = torch.meshgrid(z, x, x, indexing="ij")
    return torch.stack([gx, gy, gz], -1).reshape(-1, 3).to(device=device, dtype=dtype)


def anchor_radius(cells: int = 10, size: float = 0.22) -> float:
    """Radius ``r`` (m) of the ball of centres an anchor is responsible for: spacing·√3."""
    return size / cells * math.sqrt(3.0)


def anchors_in_bbox(points: torch.Tensor, grid: torch.Tensor, margin: float, max_anchors: int) -> torch.Tensor:
    """Anchors inside the axis-aligned bounding box of a cloud, grown by ``margin``.

    ``margin`` (default 0.011 = half a cell) guarantees at least one anchor per axis for thin
    partial views, where the strict box can fall between two cell centres.  When more than
    ``max_anchors`` qualify, those nearest to the box centre are kept (ties by grid order).

    Args:
        points: ``(P, 3)`` cloud (m, world frame).
        grid: ``(A0, 3)`` candidate anchors (m).
    Returns:
        ``(A, 3)`` anchors, ``A <= max_anchors``, in grid order.
    """
    lo = points.min(0).values - margin
    hi = points.max(0).values + margin
    inside = ((grid >= lo) & (grid <= hi)).all(-1)
    chosen = grid[inside]
    if chosen.shape[0] > max_anchors:
        d = (chosen - 0.5 * (lo + hi)).norm(dim=-1)
        keep = torch.sort(torch.argsort(d, stable=True)[:max_anchors]).values
        chosen = chosen[keep]
    return chosen
