"""The Grasp Proposal Network: :class:`GPNetConfig` and the :class:`GPNet` module (method §3).

Input is one view's object cloud in the world frame (m, +Z up, table at z = 0), table points
removed and cropped to the workspace (:func:`prepare_cloud`); the backbone sees it divided
per axis by ``scale`` = (0.11, 0.11, 0.22).  The module exposes the three stages separately
so that training, inference and the benchmark can time and batch them:

1. :meth:`GPNet.point_features` — backbone, ``(P, 3)`` → ``(P, C)``;
2. :meth:`GPNet.score_proposals` — (contact, anchor) pairs → antipodal logit, centre offset,
   cos θ;
3. :meth:`GPNet.score_grasps` — (contact, centre, cos θ) → grasp-success logit.

Where this differs from the original code, and why:

* Local features are pooled by two *linear* poolings (mean, and mean weighted by
  ``1 − d'/0.011``) computed as sparse products (:func:`gpnet.model.proposals.pool_neighbourhood`).
  The original's learned weighted sum over the 100 distance-sorted slots (a
  ``Conv2d(C, C, (1, 100))``) is also linear but needs a ``Q × 100 × C`` tensor
  (0.5 GB and ~16 GFLOP for 10,000 proposals), which does not fit the CPU budget.
* Per-point features are projected to ``local_dim`` before pooling (128 by default: as
  the original; 64 in :meth:`GPNetConfig.compact`).
* The anchor embedding sees ``(a, a − p)`` and the grasp embedding ``(c, c − p, cos θ)``
  (dimensionless), not the absolute position alone; the relative vector is what decides
  the grasp axis.
* Anchors are taken inside the cloud's bounding box grown by ``anchor_bbox_margin``
  (0.011 m, half a cell), so thin partial views always get anchors.
* Optional ``norm="layer"`` (the original trains without normalisation layers).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from torch import nn

from gpnet.config import StageConfig, deep_tuples, require, require_positive
from gpnet.errors import InputError
from gpnet.gripper import DEFAULT_MAX_OPENING
from gpnet.model.anchors import anchor_radius, anchors_in_bbox, grid_anchors
from gpnet.model.backbone import BackbonePlan, PointNet2Backbone, shared_mlp
from gpnet.model.heads import AntipodalHead, GraspHead, RegressionHead
from gpnet.model.proposals import Candidates, disc_neighbourhood, point_candidates, pool_neighbourhood

_ORIGINAL_SA_MLPS = (
    ((16, 16, 32), (32, 32, 64)),
    ((64, 64, 128), (64, 96, 128)),
    ((128, 196, 256), (128, 196, 256)),
    ((256, 256, 512), (256, 384, 512)),
)
_ORIGINAL_FP_MLPS = ((128, 128), (256, 256), (512, 512), (512, 512))


@dataclasses.dataclass(frozen=True)
class GPNetConfig(StageConfig):
    """Architecture and geometry of the network (lengths in metres unless said otherwise).

    Defaults follow the original code; :meth:`compact` gives a smaller, CPU-friendly variant.
    """

    # input: crop and normalisation (world frame)
    scale: tuple[float, float, float] = (0.11, 0.11, 0.22)
    table_height: float = 0.002
    max_points: int = 4096          # larger clouds are subsampled (seeded) to this many
    # backbone (normalised units)
    sa_npoints: tuple[int, ...] = (1024, 256, 64, 16)
    sa_radii: tuple[tuple[float, float], ...] = ((0.05, 0.1), (0.1, 0.2), (0.2, 0.4), (0.4, 0.8))
    sa_nsamples: tuple[int, int] = (16, 32)
    sa_mlps: tuple = _ORIGINAL_SA_MLPS
    fp_mlps: tuple = _ORIGINAL_FP_MLPS
    feature_dim: int = 128
    local_dim: int = 128            # per-point features are projected to this before gathering
    norm: str = "none"              # "none" (original: no BN) or "layer"
    # anchors
    grid_cells: int = 10
    grid_size: float = 0.22
    max_anchors: int = 400
    anchor_bbox_margin: float = 0.011
    # proposals and neighbourhoods
    pair_radius: float = 0.075
    local_radius: float = 0.011
    local_points: int = 100
    local_candidates: int = 128
    max_width: float = DEFAULT_MAX_OPENING  # the grasp head sees contact → centre offsets / (max_width / 2)
    # heads
    embed_hidden: int = 64
    head_hidden: tuple[int, ...] = (256, 128)

    def validate(self) -> None:
        owner = "GPNetConfig"
        require(len(self.scale) == 3, owner, "scale must have three entries")
        require(self.table_height >= 0, owner, "table_height must be >= 0")
        require_positive(owner, grid_size=self.grid_size,
                         pair_radius=self.pair_radius, local_radius=self.local_radius,
                         max_width=self.max_width, anchor_radius=self.anchor_radius,
                         scale_x=self.scale[0], scale_y=self.scale[1], scale_z=self.scale[2])
        n = len(self.sa_npoints)
        require(n >= 1 and len(self.sa_radii) == n and len(self.sa_mlps) == n and len(self.fp_mlps) == n,
                owner, "sa_npoints, sa_radii, sa_mlps and fp_mlps must have one entry per level")
        require(all(isinstance(v, int) and v > 0 for v in self.sa_npoints), owner, "sa_npoints must be positive ints")
        require(list(self.sa_npoints) == sorted(self.sa_npoints, reverse=True), owner,
                "sa_npoints must not increase from level to level")
        for level, (radii, mlps) in enumerate(zip(self.sa_radii, self.sa_mlps)):
            require(len(radii) == len(self.sa_nsamples) == len(mlps), owner,
                    f"level {level}: one radius, nsample and MLP per scale")
        require(self.norm in ("none", "layer"), owner, f"norm must be 'none' or 'layer', got {self.norm!r}")
        for name in ("max_points", "feature_dim", "local_dim", "grid_cells", "max_anchors", "local_points",
                     "local_candidates", "embed_hidden"):
            value = getattr(self, name)
            require(isinstance(value, int) and not isinstance(value, bool) and value > 0, owner,
                    f"{name} must be a positive int, got {value!r}")
        require(self.max_points >= self.sa_npoints[0], owner, "max_points must be >= sa_npoints[0]")
        require(self.anchor_bbox_margin >= 0, owner, "anchor_bbox_margin must be >= 0")

    @classmethod
    def from_dict(cls, data):
        """As :meth:`StageConfig.from_dict`, with nested lists (from JSON) turned into tuples."""
        return super().from_dict(deep_tuples(data))

    @property
    def anchor_radius(self) -> float:
        """``r`` = grid spacing · √3 (0.022·√3 m)."""
        return anchor_radius(self.grid_cells, self.grid_size)

    @property
    def backbone_points(self) -> int:
        """Points the backbone's first level samples its centres from (its centre count);
        smaller clouds are padded to it by repeating points."""
        return self.sa_npoints[0]

    @property
    def min_points(self) -> int:
        """Fewest cloud points accepted: a quarter of :attr:`backbone_points` (a small or far
        object seen in a low-resolution view still gets grasps; fewer is no real view)."""
        return max(1, self.sa_npoints[0] // 4)

    @classmethod
    def compact(cls, **changes) -> "GPNetConfig":
        """Half-width backbone and heads, 64-d local features: 4x fewer parameters (0.85 M vs
        3.4 M), about a quarter less CPU time per view (``benchmarks/predict.py``)."""
        base = dict(
            sa_mlps=tuple(tuple(tuple(max(8, w // 2) for w in m) for m in level) for level in _ORIGINAL_SA_MLPS),
            fp_mlps=((64, 64), (128, 128), (256, 256), (256, 256)),
            feature_dim=64, local_dim=64, head_hidden=(128, 64), embed_hidden=32,
        )
        base.update(changes)
        return cls(**base)

    @classmethod
    def tiny(cls, **changes) -> "GPNetConfig":
        """A very small network for tests and smoke runs (few hundred points per view)."""
        base = dict(
            max_points=1024, sa_npoints=(256, 64, 16, 8),
            sa_mlps=(((8, 16), (8, 16)), ((16, 32), (16, 32)), ((32, 32), (32, 32)), ((32, 64), (32, 64))),
            fp_mlps=((32,), (32,), (64,), (64,)), feature_dim=32, local_dim=32, local_points=32,
            local_candidates=64, head_hidden=(64,), embed_hidden=16,
        )
        base.update(changes)
        return cls(**base)


def prepare_cloud(points, config: GPNetConfig, seed: int = 0) -> torch.Tensor:
    """Validate, crop and subsample one view's object cloud.

    Keeps points with ``table_height < z <= grid_size`` and ``|x| <= scale_x``,
    ``|y| <= scale_y`` (the 0.22 m workspace cube); subsamples (seeded, without
    replacement, order kept) to ``max_points``; pads a cloud smaller than
    ``backbone_points`` by repeating its points in order (duplicates add no geometry: the
    farthest-point sampler picks every distinct point before any copy).

    Args:
        points: ``(P, 3)`` array-like, m, world frame.
    Returns:
        ``(P', 3)`` float32 tensor on the CPU, ``backbone_points <= P' <= max_points``.
    Raises:
        InputError: wrong shape, non-finite values, or too few points after cropping.
    """
    arr = points.detach().cpu().numpy() if isinstance(points, torch.Tensor) else np.asarray(points)
    if arr.ndim == 2 and arr.shape[0] == 3 and arr.shape[1] > 3:
        raise InputError(f"point cloud: got shape {arr.shape}, which looks transposed: expected (P, 3), points as rows")
    if arr.ndim != 2 or arr.shape[-1] != 3:
        raise InputError(f"point cloud: expected shape (P, 3), got {arr.shape}")
    if arr.shape[0] == 0:
        raise InputError("point cloud is empty")
    if not np.issubdtype(arr.dtype, np.number):
        raise InputError(f"point cloud: expected numbers, got dtype {arr.dtype}")
    arr = arr.astype(np.float64)
    bad = ~np.isfinite(arr).all(1)
    if bad.any():
        raise InputError(f"point cloud has {int(bad.sum())} non-finite (NaN/inf) point(s)")
    sx, sy, _ = config.scale
    keep = ((arr[:, 2] > config.table_height) & (arr[:, 2] <= config.grid_size)
            & (np.abs(arr[:, 0]) <= sx) & (np.abs(arr[:, 1]) <= sy))
    arr = arr[keep]
    if arr.shape[0] < config.min_points:
        raise InputError(f"point cloud has {arr.shape[0]} point(s) above the table inside the workspace; "
                         f"the network needs at least {config.min_points}")
    if arr.shape[0] > config.max_points:
        rng = np.random.default_rng(seed)
        arr = arr[np.sort(rng.choice(arr.shape[0], config.max_points, replace=False))]
    elif arr.shape[0] < config.backbone_points:
        arr = arr[np.resize(np.arange(arr.shape[0]), config.backbone_points)]
    return torch.from_numpy(arr.astype(np.float32))


class GPNet(nn.Module):
    """GPNet (method §3); see the module docstring for the three stages."""

    def __init__(self, config: GPNetConfig | None = None):
        super().__init__()
        self.config = config = config or GPNetConfig()
        self.backbone = PointNet2Backbone(config.sa_npoints, config.sa_radii, config.sa_nsamples, config.sa_mlps,
                                          config.fp_mlps, config.feature_dim, config.norm)
        self.project = shared_mlp((config.feature_dim, config.local_dim), config.norm)
        pooled = 2 * config.local_dim
        self.antipodal = AntipodalHead(pooled, config.embed_hidden, config.head_hidden, config.norm)
        self.regression = RegressionHead(pooled, config.embed_hidden, config.head_hidden, config.norm)
        self.grasp = GraspHead(pooled, config.embed_hidden, config.head_hidden, config.norm)
        self.register_buffer("scale", torch.tensor(config.scale, dtype=torch.float32), persistent=False)
        self.register_buffer("grid", grid_anchors(config.grid_cells, config.grid_size), persistent=False)

    def forward(self, points, prop_point, prop_anchor, grasp_point, grasp_centre, grasp_cos, decoded: int = 0,
                plan: BackbonePlan | None = None, candidates: Candidates | None = None):
        """The training pass (one view; a real ``forward`` so that DDP can synchronise it).

        Args:
            points: ``(P, 3)`` prepared cloud (m); prop_point ``(Q,)``, prop_anchor ``(Q, 3)``;
            grasp_point ``(R,)``, grasp_centre ``(R, 3)`` (m), grasp_cos ``(R,)``;
            decoded: also score, with the grasp head, the grasps decoded from the first
                ``decoded`` proposals (centre and cos θ from heads 1–2, detached), as the
                pipeline does at inference (see :class:`gpnet.model.train.TrainConfig`).
            plan, candidates: this cloud's :meth:`plan` and :meth:`candidates` when already
                known (a training cache); computed when not given.
        Returns:
            antipodal logits ``(Q,)``, offsets ``(Q, 3)``, cos ``(Q,)``, grasp logits
            ``(R + decoded,)`` (the GT grasps', then the decoded ones').
        """
        features = self.point_features(points, plan)
        candidates = candidates if candidates is not None else self.candidates(points)
        anti, offsets, cos = self.score_proposals(points, features, prop_point, prop_anchor, candidates=candidates)
        if decoded > 0:
            centres = self.decode_centres(prop_anchor[:decoded], offsets[:decoded].detach())
            grasp_point = torch.cat([grasp_point, prop_point[:decoded]])
            grasp_centre = torch.cat([grasp_centre, centres])
            grasp_cos = torch.cat([grasp_cos, cos[:decoded].detach()])
        grasp = self.score_grasps(points, features, grasp_point, grasp_centre, grasp_cos, candidates=candidates,
                                  shared_pairs=True)
        return anti, offsets, cos, grasp

    # ------------------------------------------------------------------ stage 1
    def point_features(self, points: torch.Tensor, plan: BackbonePlan | None = None) -> torch.Tensor:
        """``(P, 3)`` or ``(B, P, 3)`` cloud (m, world) → ``(P, local_dim)`` / ``(B, P, local_dim)``;
        ``plan``: the cloud's :meth:`plan` (batched as ``points`` is), computed when not given."""
        batched = points.dim() == 3
        x = points if batched else points[None]
        f = self.project(self.backbone(x / self.scale, plan))
        return f if batched else f[0]

    def plan(self, points: torch.Tensor) -> BackbonePlan:
        """The backbone's index structure (:class:`BackbonePlan`) of a ``(P, 3)`` cloud (m),
        batched as ``(1, ...)``."""
        return self.backbone.plan((points if points.dim() == 3 else points[None]) / self.scale)

    @property
    def plan_is_yaw_invariant(self) -> bool:
        """Whether a rotation about the world Z axis leaves :meth:`plan` and :meth:`candidates`
        unchanged (the normalisation scales x and y alike)."""
        return self.config.scale[0] == self.config.scale[1]

    def anchors(self, points: torch.Tensor) -> torch.Tensor:
        """``(A, 3)`` anchors (m) inside the cloud's bounding box (see :func:`anchors_in_bbox`)."""
        c = self.config
        return anchors_in_bbox(points, self.grid, c.anchor_bbox_margin, c.max_anchors)

    # ------------------------------------------------------------------ stage 2
    def candidates(self, points: torch.Tensor) -> Candidates:
        """Per-point neighbour candidates of a cloud, shared by all its neighbourhoods (no gradient)."""
        with torch.no_grad():
            return point_candidates(points, self.config.local_radius, self.config.local_candidates)

    def neighbourhood(self, points, contact_index, towards, candidates: Candidates | None = None):
        """Sparse disc neighbourhoods of (contact, towards) pairs (no gradient)."""
        c = self.config
        with torch.no_grad():
            return disc_neighbourhood(points, contact_index, towards, c.local_radius, c.local_points,
                                      c.local_candidates, candidates if candidates is not None
                                      else self.candidates(points))

    def score_proposals(self, points: torch.Tensor, features: torch.Tensor, contact_index: torch.Tensor,
                        anchors: torch.Tensor, chunk: int = 4096, candidates: Candidates | None = None):
        """Heads 1 and 2 on ``Q`` proposals.

        Args:
            points: ``(P, 3)`` (m); features: ``(P, C)``; contact_index: ``(Q,)``;
            anchors: ``(Q, 3)`` the anchor of each proposal (m);
            candidates: :meth:`candidates` of ``points`` (computed when not given).
        Returns:
            antipodal logits ``(Q,)``, offsets ``(Q, 3)`` in (−1, 1), cos θ ``(Q,)`` in (−1, 1).
        """
        logits, offsets, coss = [], [], []
        candidates = candidates if candidates is not None else self.candidates(points)
        for s in range(0, contact_index.shape[0], chunk):
            ci, an = contact_index[s:s + chunk], anchors[s:s + chunk]
            pooled = pool_neighbourhood(features, self.neighbourhood(points, ci, an, candidates), self.config.local_radius)
            geometry = torch.cat([an / self.scale, (an - points[ci]) / self.config.pair_radius], -1)
            logits.append(self.antipodal(pooled, geometry))
            o, cs = self.regression(pooled, geometry)
            offsets.append(o)
            coss.append(cs)
        if not logits:
            z = features.new_zeros(0)
            return z, features.new_zeros(0, 3), z
        return torch.cat(logits), torch.cat(offsets), torch.cat(coss)

    def decode_centres(self, anchors: torch.Tensor, offsets: torch.Tensor) -> torch.Tensor:
        """Grasp centres ``(Q, 3)`` = ``a − r·offset`` (m)."""
        return anchors - self.config.anchor_radius * offsets

    # ------------------------------------------------------------------ stage 3
    def score_grasps(self, points: torch.Tensor, features: torch.Tensor, contact_index: torch.Tensor,
                     centres: torch.Tensor, cos: torch.Tensor, chunk: int = 4096,
                     candidates: Candidates | None = None, shared_pairs: bool = False) -> torch.Tensor:
        """Head 3: grasp-success logits of (contact, centre (Q, 3) m, cos θ).

        A pair's neighbourhood depends only on its contact and centre, so it is gathered and
        pooled once (in chunks of ``chunk`` pairs) for every pitch it is scored at:

        * ``cos (Q,)``: one pitch per pair, logits ``(Q,)``; with ``shared_pairs`` the rows may
          repeat a (contact, centre) pair at other pitches (a training step's annotated grasps
          do) and each distinct pair is pooled once;
        * ``cos (Q, K)``: K pitches of each pair, logits ``(Q·K,)``, pair after pair.
        """
        if contact_index.shape[0] == 0:
            return features.new_zeros(0)
        candidates = candidates if candidates is not None else self.candidates(points)
        row_pair = None                                   # the pair of each row (None: row i is pair i)
        if cos.dim() == 2:
            row_pair = torch.arange(cos.shape[0], device=cos.device).repeat_interleave(cos.shape[1])
            cos = cos.reshape(-1)
        elif shared_pairs:
            key = torch.cat([contact_index[:, None].to(centres.dtype), centres.detach()], 1)
            inverse, first = unique_rows(key)
            if first.shape[0] < key.shape[0]:
                contact_index, centres, row_pair = contact_index[first], centres[first], inverse
        pooled = torch.cat([pool_neighbourhood(features, self.neighbourhood(points, contact_index[s:s + chunk],
                                                                            centres[s:s + chunk], candidates),
                                               self.config.local_radius)
                            for s in range(0, contact_index.shape[0], chunk)])
        geometry = torch.cat([centres / self.scale, (centres - points[contact_index]) / (0.5 * self.config.max_width)], -1)
        out = []
        for s in range(0, cos.shape[0], chunk):      # the head on ``chunk`` rows at a time
            rows = slice(s, s + chunk) if row_pair is None else row_pair[s:s + chunk]
            out.append(self.grasp(pooled[rows], torch.cat([geometry[rows], cos[s:s + chunk, None]], -1)))
        return torch.cat(out)


def unique_rows(key: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The distinct rows of ``key (N, D)`` in lexicographic order (``torch.unique(key, dim=0)``'s):
    ``inverse (N,)`` int64, the distinct row of each row, and ``first (U,)`` int64, the first
    row holding each distinct one; ``key[first]`` are the distinct rows.

    D stable sorts of one column each, last column first (torch.unique with ``dim`` compares
    whole rows one pair at a time, many times slower)."""
    n = key.shape[0]
    order = torch.arange(n, device=key.device)
    for j in reversed(range(key.shape[1])):
        order = order[torch.sort(key[order, j], stable=True).indices]
    ordered = key[order]
    new = torch.ones(n, dtype=torch.bool, device=key.device)
    new[1:] = (ordered[1:] != ordered[:-1]).any(1)
    inverse = torch.empty(n, dtype=torch.long, device=key.device)
    inverse[order] = torch.cumsum(new, 0) - 1
    return inverse, order[new]   # stable sorts: each run starts at its lowest row


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


__all__ = ["GPNet", "GPNetConfig", "prepare_cloud", "count_parameters", "unique_rows"]
