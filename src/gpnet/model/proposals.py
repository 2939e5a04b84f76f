"""(point, anchor) proposals and their disc-shaped local neighbourhoods (method §3), batched.

A proposal pairs a candidate contact ``p`` (a cloud point) with an anchor ``a`` (a candidate
grasp centre) when ``|p − a| < pair_radius`` (0.075 m).  Its local neighbourhood is a disc
around ``p`` flattened along the ``p–a`` axis, as in the original code: with
``u = (p − a)/|p − a|`` a point ``q`` is at the *disc distance*

    d'(q) = |q − p| · (1 + |u · (q − p)/|q − p||) = |q − p| + |u · (q − p)|,

so ``d' < 0.011`` keeps points up to 0.011 m away across the axis but only 0.0055 m along
it.  The ``local_points`` (100) nearest in ``d'`` are kept, sorted by ``d'``; when fewer
qualify, the neighbourhood is smaller (``p`` itself is always in it, at ``d' = 0``).

Neighbourhoods are kept sparse (:class:`Neighbourhoods`: one entry per (proposal, point)),
and pooled with sparse matrix products (:func:`pool_neighbourhood`), so no
``Q × 100 × C`` tensor is ever built.  Everything is vectorised over proposals.

Candidates (:func:`point_candidates`, computed once per cloud) are the points within the
radius of ``p`` (``d' >= |q − p|``, so nothing farther can qualify); the result is exact
unless more than ``cap`` points lie within the radius of ``p`` (then only the ``cap``
nearest are considered); ``cap`` defaults to 128, about 2.5 times the count in a
3000-point view.  All lengths in metres, world frame.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import torch


def proposal_pairs(points: torch.Tensor, anchors: torch.Tensor, contact_index: torch.Tensor,
                   pair_radius: float) -> tuple[torch.Tensor, torch.Tensor]:
    """All (contact, anchor) pairs closer than ``pair_radius``.

    Args:
        points: ``(P, 3)``; anchors: ``(A, 3)``; contact_index: ``(U,)`` int64 candidate contacts.
    Returns:
        ``point_index (Q,)`` into ``P`` and ``anchor_index (Q,)`` into ``A`` (contact-major order).
    """
    d = torch.cdist(points[contact_index], anchors)
    u, a = torch.nonzero(d < pair_radius, as_tuple=True)
    return contact_index[u], a


@dataclasses.dataclass(frozen=True)
class Candidates:
    """For every cloud point, the points within ``radius`` of it (at most ``cap``, the nearest
    when more), padded to a common width ``W``: ``index (P, W)`` int64 in increasing point
    index, ``distance (P, W)`` (m) and ``valid (P, W)`` bool."""

    index: torch.Tensor
    distance: torch.Tensor
    valid: torch.Tensor

    def compact(self) -> "CompactCandidates":
        """The neighbour lists alone, on the CPU, without padding and with int16 indices where
        they fit, for caches (:class:`CompactCandidates`; distances are not kept)."""
        valid = self.valid.cpu()
        count = valid.sum(1)
        cols = self.index.cpu()[valid]               # row-major: each row's columns ascending
        small = cols.numel() == 0 or int(cols.max()) < 2 ** 15
        return CompactCandidates(count.to(torch.int32), cols.to(torch.int16 if small else torch.int32))


@dataclasses.dataclass(frozen=True)
class CompactCandidates:
    """:class:`Candidates` without padding or distances: ``count (P,)`` int32 neighbours of
    each point and ``cols (sum(count),)`` int16/int32 their indices, row after row (a CSR
    list). Depends only on which points are near which, so a cloud rotated about any axis
    keeps it (up to the rounding of points at the radius)."""

    count: torch.Tensor
    cols: torch.Tensor

    def expand(self, points: torch.Tensor) -> Candidates:
        """The :class:`Candidates` of ``points (P, 3)`` (m) with these neighbour lists, the
        distances measured in ``points`` as :func:`point_candidates` measures them."""
        p = points.shape[0]
        if self.count.shape[0] != p:
            raise ValueError(f"CompactCandidates of {self.count.shape[0]} points used for a cloud of {p}")
        dev = points.device
        count = self.count.to(device=dev, dtype=torch.long)
        rows = torch.repeat_interleave(torch.arange(p, device=dev), count)
        cols = self.cols.to(device=dev, dtype=torch.long)
        return _pack_candidates(rows, cols, _pair_distance(points.detach(), rows, cols), p, points)


def point_candidates(points: torch.Tensor, radius: float, cap: int, chunk: int = 2048) -> Candidates:
    """The :class:`Candidates` of every point of ``points (P, 3)`` (m), computed once per cloud
    and shared by every proposal.

    On the CPU the pairs within ``radius`` come from a k-d tree (scipy); on other devices
    from dense distances in row chunks (:func:`point_candidates_dense`, also the twin the
    tests compare with).  Both keep ``distance < radius`` measured in ``points``' dtype.
    """
    if points.device.type != "cpu" or points.shape[0] == 0:
        return point_candidates_dense(points, radius, cap, chunk)
    from scipy.spatial import cKDTree

    x = points.detach()
    tree = cKDTree(x.numpy().astype(np.float64))
    # a hair beyond the radius, then the exact test in the points' dtype below
    pairs = tree.query_pairs(radius * (1 + 1e-6) + 1e-9, output_type="ndarray")
    p = x.shape[0]
    rows = np.concatenate([np.arange(p), pairs[:, 0], pairs[:, 1]])
    cols = np.concatenate([np.arange(p), pairs[:, 1], pairs[:, 0]])
    dist = _pair_distance(x, torch.from_numpy(rows), torch.from_numpy(cols)).numpy()
    keep = (dist < radius) | (rows == cols)
    rows, cols, dist = rows[keep], cols[keep], dist[keep]
    count = np.bincount(rows, minlength=p)
    if count.max() > cap:  # dense clouds: keep the cap nearest of each row
        order = np.lexsort((cols, dist, rows))
        rows, cols, dist = rows[order], cols[order], dist[order]
        rank = np.arange(len(rows)) - (np.cumsum(count) - count)[rows]
        keep = rank < cap
        rows, cols, dist = rows[keep], cols[keep], dist[keep]
    order = np.argsort(rows * p + cols, kind="stable")  # row-major, columns ascending
    return _pack_candidates(torch.from_numpy(rows[order]), torch.from_numpy(cols[order]),
                            torch.from_numpy(dist[order]), p, points)


def _pack_candidates(rows: torch.Tensor, cols: torch.Tensor, dist: torch.Tensor, p: int, points) -> Candidates:
    """Pad row-major ``(rows, cols, dist)`` entries (rows non-decreasing) to ``(P, W)``."""
    count = torch.bincount(rows, minlength=p)
    width = max(int(count.max()) if p else 1, 1)
    # row-major entries fill the row-major True slots of the mask in order (masked_scatter_:
    # several times faster than assigning through the boolean mask)
    valid = torch.arange(width, device=points.device)[None, :] < count[:, None]
    index = torch.zeros(p, width, dtype=torch.long, device=points.device).masked_scatter_(valid, cols)
    distance = torch.full((p, width), float("inf"), dtype=points.dtype, device=points.device)
    distance.masked_scatter_(valid, dist.to(points.dtype))
    return Candidates(index, distance, valid)


def _pair_distance(x: torch.Tensor, rows: torch.Tensor, cols: torch.Tensor) -> torch.Tensor:
    """``|x[rows] − x[cols]|`` ``(E,)`` in ``x``'s dtype (``x (P, 3)``, int64 ``rows``/``cols (E,)``):
    the one measurement of candidate distances (a cached list's, :meth:`CompactCandidates.expand`,
    equals a fresh one's bit for bit)."""
    d = x.index_select(0, rows) - x.index_select(0, cols)
    return d.mul_(d).sum(1).sqrt_()


def point_candidates_dense(points: torch.Tensor, radius: float, cap: int, chunk: int = 2048) -> Candidates:
    """:func:`point_candidates` from dense distances in row chunks (any device)."""
    p = points.shape[0]
    rows_all, cols_all, dist_all = [], [], []
    for s in range(0, p, chunk):
        d = torch.cdist(points[s:s + chunk], points)
        inside = d < radius
        inside[torch.arange(inside.shape[0], device=points.device), torch.arange(s, s + inside.shape[0],
                                                                                 device=points.device)] = True
        r, c = torch.nonzero(inside, as_tuple=True)  # row-major: columns ascending within a row
        over = torch.nonzero(torch.bincount(r, minlength=d.shape[0]) > cap).view(-1)
        if over.numel():  # dense clouds: keep the cap nearest
            dd = torch.where(inside[over], d[over], torch.full_like(d[over], float("inf")))
            keep = dd.topk(cap, dim=-1, largest=False, sorted=False).indices
            trimmed = torch.zeros_like(inside[over])
            trimmed.scatter_(1, keep, True)
            inside[over] = trimmed
            r, c = torch.nonzero(inside, as_tuple=True)
        rows_all.append(r + s)
        cols_all.append(c)
        dist_all.append(d[r, c])
    if not rows_all:
        z = torch.zeros(0, dtype=torch.long, device=points.device)
        return _pack_candidates(z, z, z.to(points.dtype), p, points)
    return _pack_candidates(torch.cat(rows_all), torch.cat(cols_all), torch.cat(dist_all), p, points)


@dataclasses.dataclass(frozen=True)
class Neighbourhoods:
    """Sparse neighbourhoods of ``Q`` proposals: entry ``i`` says point ``cols[i]`` belongs to
    proposal ``rows[i]`` at disc distance ``dprime[i]`` (m).  Entries are sorted by
    ``(rows, cols)`` (CSR order); ``count (Q,)`` is the size of each neighbourhood (>= 1:
    the contact itself)."""

    rows: torch.Tensor
    cols: torch.Tensor
    dprime: torch.Tensor
    count: torch.Tensor

    @property
    def num_proposals(self) -> int:
        return int(self.count.shape[0])

    def dense(self, k: int) -> tuple[torch.Tensor, torch.Tensor]:
        """``index (Q, k)`` sorted by ``d'`` (ties by point index) and ``valid (Q, k)``; for tests."""
        q = self.num_proposals
        index = torch.full((q, k), -1, dtype=torch.long)
        order = torch.from_numpy(np.lexsort((self.cols.cpu().numpy(), self.dprime.cpu().numpy(),
                                             self.rows.cpu().numpy())))
        rows, cols = self.rows.cpu()[order], self.cols.cpu()[order]
        start = torch.cumsum(self.count.cpu(), 0) - self.count.cpu()
        slot = torch.arange(rows.shape[0]) - start[rows]
        index[rows, slot] = cols
        return index, index >= 0


def disc_neighbourhood(points: torch.Tensor, contact_index: torch.Tensor, towards: torch.Tensor,
                       radius: float, k: int, cap: int = 128, candidates: Candidates | None = None) -> Neighbourhoods:
    """Disc-shaped neighbourhoods of ``Q`` (contact, direction point) pairs.

    Args:
        points: ``(P, 3)`` cloud (m).
        contact_index: ``(Q,)`` int64 contact ``p`` of each pair (a point of the cloud).
        towards: ``(Q, 3)`` the second point of each pair (an anchor or a grasp centre, m).
        radius: disc radius (m); k: most points per neighbourhood; cap: candidates per contact.
        candidates: :func:`point_candidates` of ``points`` (computed here when not given).
    Returns:
        :class:`Neighbourhoods` with the (at most ``k``) points of smallest ``d' < radius``.
    """
    q = contact_index.shape[0]
    dev = points.device
    if q == 0:
        z = torch.zeros(0, dtype=torch.long, device=dev)
        return Neighbourhoods(z, z, z.to(points.dtype), z)
    if candidates is None:
        candidates = point_candidates(points, radius, cap)
    # index_select, not advanced indexing: the same gathers, several times faster on the CPU
    cand = candidates.index.index_select(0, contact_index)  # (Q, W)
    p = points.index_select(0, contact_index)
    rel = points.index_select(0, cand.view(-1)).view(q, -1, 3) - p[:, None, :]  # (Q, W, 3)
    axis = torch.nn.functional.normalize(p - towards, dim=-1)
    # padding slots have distance inf, so they never pass the radius test
    dprime = candidates.distance.index_select(0, contact_index) + torch.bmm(rel, axis[:, :, None])[..., 0].abs_()
    inside = dprime < radius
    count = inside.sum(1)
    over = torch.nonzero(count > k).view(-1)
    if over.numel():  # more than k qualify: keep the k smallest d'
        d = torch.where(inside[over], dprime[over], torch.full_like(dprime[over], float("inf")))
        keep = d.topk(k, dim=-1, largest=False, sorted=False).indices   # a set: unsorted is ~3x faster
        trimmed = torch.zeros_like(inside[over])
        trimmed.scatter_(1, keep, True)
        inside[over] = trimmed
        count[over] = k
    rows = torch.repeat_interleave(torch.arange(q, device=dev), count)   # row-major, as masked_select
    return Neighbourhoods(rows, cand.masked_select(inside), dprime.masked_select(inside), count)


def disc_neighbourhood_naive(points, contact_index, towards, radius: float, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Reference: per pair, ``d'`` to every point with Python loops (float64).

    Returns ``index (Q, k)`` sorted by ``d'`` (ties by index), -1 past the end, and ``valid``.
    """
    pts = np.asarray(points, dtype=np.float64)
    out = np.full((len(contact_index), k), -1, dtype=np.int64)
    for i, (ci, t) in enumerate(zip(np.asarray(contact_index), np.asarray(towards, dtype=np.float64))):
        p = pts[ci]
        u = (p - t) / np.linalg.norm(p - t)
        found = []
        for j, qpt in enumerate(pts):
            rel = qpt - p
            d = np.linalg.norm(rel) + abs(float(rel @ u))
            if d < radius:
                found.append((d, j))
        found.sort()
        found = [j for _, j in found[:k]]
        out[i, :len(found)] = found
    return out, out >= 0


def _csr_from_sorted(crow: torch.Tensor, cols: torch.Tensor, values: torch.Tensor, shape) -> torch.Tensor:
    with warnings.catch_warnings():  # "sparse CSR support is in beta": CSR @ dense is stable
        warnings.simplefilter("ignore", UserWarning)
        return torch.sparse_csr_tensor(crow, cols, values, shape, check_invariants=False)


def _csr_transposed(rows: torch.Tensor, cols: torch.Tensor, values: list[torch.Tensor], n_rows: int, n_cols: int):
    """``Sᵀ`` as CSR for each of ``values`` (matrices sharing the structure ``rows, cols``):
    the sort of the shared structure is done once."""
    order = torch.argsort(cols * n_rows + rows)
    crow = torch.zeros(n_cols + 1, dtype=torch.long, device=rows.device)
    crow[1:] = torch.cumsum(torch.bincount(cols, minlength=n_cols), 0)
    t_cols = rows[order]
    return [_csr_from_sorted(crow, t_cols, v[order], (n_cols, n_rows)) for v in values]


class _SparseRowsTimesDense(torch.autograd.Function):
    """``[S₁ @ F, S₂ @ F]`` for two sparse matrices sharing one CSR structure; the backward
    builds ``Sᵀ`` as its own CSR (much faster than autograd through sparse tensors)."""

    @staticmethod
    def forward(ctx, features, crow, rows, cols, values1, values2):
        ctx.save_for_backward(rows, cols, values1, values2)
        ctx.n_points = features.shape[0]
        shape = (crow.shape[0] - 1, features.shape[0])
        return torch.cat([_csr_from_sorted(crow, cols, values1, shape) @ features,
                          _csr_from_sorted(crow, cols, values2, shape) @ features], -1)

    @staticmethod
    def backward(ctx, grad):
        rows, cols, values1, values2 = ctx.saved_tensors
        grad_features = None
        if ctx.needs_input_grad[0]:
            c = grad.shape[1] // 2
            q = grad.shape[0]
            g1, g2 = grad[:, :c].contiguous(), grad[:, c:].contiguous()
            t1, t2 = _csr_transposed(rows, cols, [values1, values2], q, ctx.n_points)
            grad_features = t1 @ g1 + t2 @ g2
        return grad_features, None, None, None, None, None


def pool_neighbourhood(features: torch.Tensor, hood: Neighbourhoods, radius: float) -> torch.Tensor:
    """Two linear poolings of each neighbourhood's features: the plain mean, and a mean
    weighted by ``1 − d'/radius`` (the contact counts most, the disc rim least).

    The original code pools the 100 distance-sorted slots with a learned weighted sum,
    another linear pooling; these two are computed as sparse matrix products, cheap in
    time and memory, with gradients to the features.

    Args:
        features: ``(P, C)`` per-point features; hood: :class:`Neighbourhoods` of ``Q``.
    Returns:
        ``(Q, 2C)``: ``[mean, weighted mean]``.
    """
    q = hood.num_proposals
    if q == 0:
        return features.new_zeros(0, 2 * features.shape[1])
    count = hood.count.to(features.dtype)
    uniform = 1.0 / count[hood.rows]
    w = (1.0 - hood.dprime / radius).clamp_(min=0.0).to(features.dtype)
    w_sum = torch.zeros(q, dtype=features.dtype, device=features.device).index_add_(0, hood.rows, w)
    weighted = w / w_sum.clamp(min=1e-12)[hood.rows]
    crow = torch.zeros(q + 1, dtype=torch.long, device=features.device)
    crow[1:] = torch.cumsum(hood.count, 0)
    return _SparseRowsTimesDense.apply(features, crow, hood.rows, hood.cols, uniform, weighted)
