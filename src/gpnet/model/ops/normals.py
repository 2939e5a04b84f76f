"""Surface normals of a point cloud by local PCA (k nearest neighbours), batched, pure torch.

The normal of a point is the eigenvector of the smallest eigenvalue of the covariance of
its ``k`` nearest neighbours (itself included).  A PCA normal has no sign; this op orients
it away from the cloud's centroid (``n · (p − centroid) >= 0``), the right guess for the
convex parts of an object seen from outside.

Shapes: points ``(N, 3)`` or ``(B, N, 3)`` (any length unit) → unit normals of the same
shape, same dtype; with ``query_index (M,)`` (unbatched clouds only) the normals of those
points alone, ``(M, 3)``, from the same neighbourhoods.
"""

from __future__ import annotations

import numpy as np
import torch


def estimate_normals(points: torch.Tensor, k: int = 16, chunk: int = 2048,
                     query_index: torch.Tensor | None = None) -> torch.Tensor:
    """Unit normals ``(…, N, 3)`` of ``points (…, N, 3)`` (see the module docstring)."""
    if query_index is not None:
        if points.dim() != 2:
            raise ValueError("estimate_normals: query_index needs an unbatched (N, 3) cloud")
        return _normals_at(points, points[query_index], max(3, min(int(k), points.shape[0])), chunk)
    batched = points.dim() == 3
    x = points if batched else points[None]
    b, n, _ = x.shape
    k = max(3, min(int(k), n))
    out = torch.stack([_normals_at(x[i], x[i], k, chunk) for i in range(b)]) if b else torch.empty_like(x)
    return out if batched else out[0]


def _normals_at(cloud: torch.Tensor, queries: torch.Tensor, k: int, chunk: int) -> torch.Tensor:
    """Normals ``(M, 3)`` at ``queries (M, 3)`` (points of ``cloud (N, 3)``) from their k-NN in the cloud."""
    centroid = cloud.mean(0)
    out = torch.empty_like(queries)
    for s in range(0, queries.shape[0], chunk):
        rows = queries[s:s + chunk]
        idx = torch.cdist(rows, cloud).topk(k, dim=-1, largest=False).indices      # (R, k)
        nb = cloud[idx]                                                            # (R, k, 3)
        centred = nb - nb.mean(1, keepdim=True)
        cov = centred.transpose(1, 2) @ centred / k                                # (R, 3, 3)
        # float64 eigh: float32 is unreliable for near-degenerate (flat) patches
        normal = torch.linalg.eigh(cov.double()).eigenvectors[..., 0].to(cloud.dtype)  # smallest eigenvalue
        flip = ((rows - centroid) * normal).sum(-1, keepdim=True) < 0
        out[s:s + chunk] = torch.where(flip, -normal, normal)
    return out


def estimate_normals_naive(points, k: int = 16) -> np.ndarray:
    """Reference: per point, sort all distances, PCA with numpy (float64)."""
    pts = np.asarray(points, dtype=np.float64)
    k = max(3, min(int(k), len(pts)))
    centroid = pts.mean(0)
    out = np.zeros_like(pts)
    for i, p in enumerate(pts):
        nb = pts[np.argsort(np.linalg.norm(pts - p, axis=1), kind="stable")[:k]]
        c = nb - nb.mean(0)
        w, v = np.linalg.eigh(c.T @ c / k)
        normal = v[:, 0]
        out[i] = -normal if normal @ (p - centroid) < 0 else normal
    return out
