"""Surface normals of a point cloud by local PCA (k nearest neighbours), batched, pure torch.

The normal of a point is the eigenvector of the smallest eigenvalue of the covariance of
its ``k`` nearest neighbours (itself included).  A PCA normal has no sign; this op orients it

* towards the ``viewpoint`` when one is given (``n · (viewpoint − p) >= 0``): every point a
  camera sees lies on a surface that faces it, so this is the outward normal wherever the
  view saw the point, on concave parts too (a bowl's inner wall, a mug's inside); pass the
  camera position of the view the cloud came from;
* otherwise (a bare cloud, camera unknown) away from the cloud's centroid
  (``n · (p − centroid) >= 0``): the right guess on the convex parts of an object seen
  from outside, wrong on concave ones.

Shapes: points ``(N, 3)`` or ``(B, N, 3)`` (any length unit) → unit normals of the same
shape, same dtype; with ``query_index (M,)`` (unbatched clouds only) the normals of those
points alone, ``(M, 3)``, from the same neighbourhoods.  ``viewpoint``: ``(3,)``, or
``(B, 3)`` for a batch, in the points' frame and unit.
"""

from __future__ import annotations

import numpy as np
import torch


def estimate_normals(points: torch.Tensor, k: int = 16, chunk: int = 2048,
                     query_index: torch.Tensor | None = None, viewpoint=None) -> torch.Tensor:
    """Unit normals ``(…, N, 3)`` of ``points (…, N, 3)`` (see the module docstring)."""
    view = None if viewpoint is None else torch.as_tensor(viewpoint, dtype=points.dtype, device=points.device)
    if query_index is not None:
        if points.dim() != 2:
            raise ValueError("estimate_normals: query_index needs an unbatched (N, 3) cloud")
        return _normals_at(points, points[query_index], max(3, min(int(k), points.shape[0])), chunk,
                           None if view is None else view.reshape(3))
    batched = points.dim() == 3
    x = points if batched else points[None]
    b, n, _ = x.shape
    k = max(3, min(int(k), n))
    views = [None] * b if view is None else view.reshape(-1, 3).expand(b, 3)
    out = torch.stack([_normals_at(x[i], x[i], k, chunk, views[i]) for i in range(b)]) if b else torch.empty_like(x)
    return out if batched else out[0]


def nearest_indices(cloud: torch.Tensor, queries: torch.Tensor, k: int, chunk: int, tree: bool | None = None) -> torch.Tensor:
    """``(M, k)`` int64 indices into ``cloud (N, 3)`` of the ``k`` nearest points of each of
    ``queries (M, 3)``, nearest first: a k-d tree (scipy, float64; ``tree=None``: on the CPU),
    else dense distances in row chunks (the CPU's dense scan of every point dominated
    inference's normals)."""
    if tree or (tree is None and cloud.device.type == "cpu"):
        from scipy.spatial import cKDTree

        _, idx = cKDTree(cloud.detach().double().numpy()).query(queries.detach().double().numpy(), k)
        return torch.from_numpy(np.asarray(idx, dtype=np.int64).reshape(queries.shape[0], k))
    return torch.cat([torch.cdist(queries[s:s + chunk], cloud).topk(k, dim=-1, largest=False).indices
                      for s in range(0, queries.shape[0], chunk)]) if queries.shape[0] else \
        torch.zeros(0, k, dtype=torch.long, device=cloud.device)


def _normals_at(cloud: torch.Tensor, queries: torch.Tensor, k: int, chunk: int,
                viewpoint: torch.Tensor | None = None) -> torch.Tensor:
    """Normals ``(M, 3)`` at ``queries (M, 3)`` (points of ``cloud (N, 3)``) from their k-NN in
    the cloud, oriented towards ``viewpoint (3,)`` or, without one, away from the centroid."""
    centroid = cloud.mean(0)
    out = torch.empty_like(queries)
    neighbours = nearest_indices(cloud, queries, k, chunk)                         # (M, k)
    for s in range(0, queries.shape[0], chunk):
        rows = queries[s:s + chunk]
        nb = cloud[neighbours[s:s + chunk]]                                        # (R, k, 3)
        centred = nb - nb.mean(1, keepdim=True)
        cov = centred.transpose(1, 2) @ centred / k                                # (R, 3, 3)
        # float64 eigh: float32 is unreliable for near-degenerate (flat) patches
        normal = torch.linalg.eigh(cov.double()).eigenvectors[..., 0].to(cloud.dtype)  # smallest eigenvalue
        outward = (viewpoint - rows) if viewpoint is not None else (rows - centroid)
        flip = (outward * normal).sum(-1, keepdim=True) < 0
        out[s:s + chunk] = torch.where(flip, -normal, normal)
    return out


def estimate_normals_naive(points, k: int = 16, viewpoint=None) -> np.ndarray:
    """Reference: per point, sort all distances, PCA with numpy (float64)."""
    pts = np.asarray(points, dtype=np.float64)
    view = None if viewpoint is None else np.asarray(viewpoint, dtype=np.float64).reshape(3)
    k = max(3, min(int(k), len(pts)))
    centroid = pts.mean(0)
    out = np.zeros_like(pts)
    for i, p in enumerate(pts):
        nb = pts[np.argsort(np.linalg.norm(pts - p, axis=1), kind="stable")[:k]]
        c = nb - nb.mean(0)
        w, v = np.linalg.eigh(c.T @ c / k)
        normal = v[:, 0]
        outward = (view - p) if view is not None else (p - centroid)
        out[i] = -normal if normal @ outward < 0 else normal
    return out
