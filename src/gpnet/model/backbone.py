"""PointNet++ multi-scale-grouping segmentation backbone (method §3), channel-last, pure torch.

Four set-abstraction (SA) levels with two ball-query scales each, then four feature-
propagation (FP) levels back to every input point.  Points are in the network's normalised
units (the cloud divided per axis by ``GPNetConfig.scale``); radii are in those units.
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import torch
import torch.nn.functional as F
from torch import nn

from gpnet.model.ops import ball_query, farthest_point_sample, group_points
from gpnet.model.ops.three_nn_interpolate import three_nn_weights


@dataclasses.dataclass(frozen=True, eq=False)
class BackbonePlan:
    """The index structure of one backbone pass: everything that depends on the cloud's
    points alone (no weights), so it can be computed once per view and reused.

    For a batch of ``B`` clouds of ``N`` points and levels ``l = 0..L-1``:
        centres[l]: ``(B, npoint_l)`` int FPS indices into level ``l``'s input points;
        groups[l][s]: ``(B, npoint_l, nsample_s)`` int ball-query indices into the same;
        interp_index[l]: ``(B, n_l, 3)`` int indices of the three nearest level-``l+1``
            points of every level-``l`` point (``n_0 = N``);
        interp_weight[l]: ``(B, n_l, 3)`` float inverse-distance weights (rows sum to 1).

    Distances are measured in the backbone's normalised units, so a rotation of the cloud
    about the world Z axis leaves the plan unchanged when the normalisation scales x and y
    alike (:meth:`gpnet.model.network.GPNet.plan_is_yaw_invariant`).
    """

    centres: tuple
    groups: tuple
    interp_index: tuple
    interp_weight: tuple

    def compact(self) -> "BackbonePlan":
        """The same plan on the CPU with int16 indices where they fit (a quarter of the
        memory), for caches; :meth:`to` restores int64."""
        fits = all(int(t.max()) < 2 ** 15 for level in self.groups for t in level if t.numel())

        def small(t):
            return t.to(device="cpu", dtype=torch.int16 if fits else t.dtype)
        return BackbonePlan(tuple(small(t) for t in self.centres),
                            tuple(tuple(small(g) for g in level) for level in self.groups),
                            tuple(small(t) for t in self.interp_index), tuple(w.cpu() for w in self.interp_weight))

    def to(self, device) -> "BackbonePlan":
        """On ``device`` with int64 indices (what the gathers take)."""
        def idx(t):
            return t.to(device=device, dtype=torch.long)
        return BackbonePlan(tuple(idx(t) for t in self.centres),
                            tuple(tuple(idx(g) for g in level) for level in self.groups),
                            tuple(idx(t) for t in self.interp_index),
                            tuple(w.to(device) for w in self.interp_weight))


class ReLU(nn.ReLU):
    """ReLU in place when no gradient is recorded, out of place otherwise: in training, an
    in-place ReLU on the view ``nn.Linear`` returns for 3-D input makes backward copy the whole
    tensor (CopySlices); in inference in place saves the allocation. ``inplace=True``: always
    in place (``nn.ReLU``'s own behaviour)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.relu_(x) if self.inplace or not torch.is_grad_enabled() else torch.relu(x)


def shared_mlp(widths: Sequence[int], norm: str = "none", last_activation: bool = True) -> nn.Sequential:
    """Linear layers over the last axis (a 1×1 convolution in channel-last layout).

    ``widths`` = (input, hidden..., output).  ``norm="layer"`` adds a LayerNorm before
    every ReLU (per row, so it behaves the same in training and inference and with one view
    per step, unlike BatchNorm).
    """
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(widths[:-1], widths[1:])):
        layers.append(nn.Linear(a, b))
        if last_activation or i < len(widths) - 2:
            if norm == "layer":
                layers.append(nn.LayerNorm(b))
            layers.append(ReLU())
    return nn.Sequential(*layers)


def group_max(grouped: torch.Tensor) -> torch.Tensor:
    """``(B, M, K, C)`` → ``(B, M, C)``: the max over each group's ``K`` samples.

    ``max`` with indices, not ``amax``: its backward is one scatter where amax's compares and
    counts ties. The gradients differ only on ties: the ball query's repeated padding slots (the
    same point, so what its features receive is the same) and zeros after a ReLU (gradient 0).
    """
    return grouped.max(dim=2).values


class SetAbstractionMSG(nn.Module):
    """FPS centres, then per scale: ball query, group ``[xyz − centre, features]``, MLP, max."""

    def __init__(self, npoint: int, radii: Sequence[float], nsamples: Sequence[int], in_channels: int,
                 mlps: Sequence[Sequence[int]], norm: str = "none"):
        super().__init__()
        self.npoint = npoint
        self.radii = tuple(radii)
        self.nsamples = tuple(nsamples)
        self.mlps = nn.ModuleList(shared_mlp((in_channels + 3,) + tuple(m), norm) for m in mlps)
        self.out_channels = sum(m[-1] for m in mlps)

    @torch.no_grad()
    def plan(self, xyz: torch.Tensor) -> tuple[torch.Tensor, tuple[torch.Tensor, ...]]:
        """FPS centre indices ``(B, npoint)`` and one ball-query index ``(B, npoint, nsample)``
        per scale, of ``xyz (B, N, 3)``."""
        centre_idx = farthest_point_sample(xyz, self.npoint)
        centres = group_points(xyz, centre_idx)
        sq_dist = torch.cdist(centres, xyz).square_()  # shared by the scales
        return centre_idx, tuple(ball_query(xyz, centres, r, k, sq_dist) for r, k in zip(self.radii, self.nsamples))

    def forward(self, xyz: torch.Tensor, features: torch.Tensor | None, centre_idx: torch.Tensor | None = None,
                groups: Sequence[torch.Tensor] | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """``xyz (B, N, 3)``, ``features (B, N, C)`` or None → ``(B, npoint, 3)``, ``(B, npoint, C')``;
        ``centre_idx``/``groups``: this level's :meth:`plan` (computed when not given)."""
        if centre_idx is None or groups is None:
            centre_idx, groups = self.plan(xyz)
        centres = group_points(xyz, centre_idx)
        inputs = xyz if features is None else torch.cat([xyz, features], dim=-1)
        outputs = []
        for idx, mlp in zip(groups, self.mlps):
            first, rest = mlp[0], mlp[1:]
            # the first layer is affine, so W·[xyz_j − c, f_j] + b = (W·[xyz_j, f_j])_j − (W_xyz·c − b):
            # applied once per input point and gathered, instead of once per group member (each
            # point sits in several groups), and the grouped [xyz − c, f] is never built
            h = group_points(F.linear(inputs, first.weight), idx) \
                - F.linear(centres, first.weight[:, :3], -first.bias)[:, :, None, :]
            if isinstance(rest[-1], nn.ReLU):  # max(relu(z)) = relu(max(z)): K times less ReLU work
                outputs.append(torch.relu(group_max(rest[:-1](h))))
            else:
                outputs.append(group_max(rest(h)))
        return centres, torch.cat(outputs, dim=-1)

    def forward_reference(self, xyz: torch.Tensor, features: torch.Tensor | None, centre_idx: torch.Tensor | None = None,
                          groups: Sequence[torch.Tensor] | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`forward` as written in the method (group ``[xyz − centre, features]``, the
        whole MLP on every group member, then the max): the twin the tests compare with."""
        if centre_idx is None or groups is None:
            centre_idx, groups = self.plan(xyz)
        centres = group_points(xyz, centre_idx)
        outputs = []
        for idx, mlp in zip(groups, self.mlps):
            grouped = group_points(xyz, idx) - centres[:, :, None, :]
            if features is not None:
                grouped = torch.cat([grouped, group_points(features, idx)], dim=-1)
            outputs.append(group_max(mlp(grouped)))
        return centres, torch.cat(outputs, dim=-1)


class FeaturePropagation(nn.Module):
    """Interpolate coarse features to finer points, concatenate skip features, MLP."""

    def __init__(self, in_channels: int, widths: Sequence[int], norm: str = "none"):
        super().__init__()
        self.mlp = shared_mlp((in_channels,) + tuple(widths), norm)
        self.out_channels = widths[-1]

    def forward(self, fine_features, coarse_features, index, weight):
        """``index``/``weight (B, n, 3)``: the fine points' three nearest coarse points
        (:func:`gpnet.model.ops.three_nn_interpolate.three_nn_weights`)."""
        first, rest = self.mlp[0], self.mlp[1:]
        c = coarse_features.shape[-1]
        # the first layer is affine: W·[Σ w_i c_i, f] + b = Σ w_i (W_c·c_i) + (W_f·f + b), so it
        # runs on the coarse points (a quarter as many) before the interpolation
        h = (group_points(F.linear(coarse_features, first.weight[:, :c]), index) * weight[..., None]).sum(-2)
        h = h + (first.bias if fine_features is None else F.linear(fine_features, first.weight[:, c:], first.bias))
        return rest(h)

    def forward_reference(self, fine_features, coarse_features, index, weight):
        """:meth:`forward` as written in the method (interpolate, concatenate, MLP): the twin
        the tests compare with."""
        up = (group_points(coarse_features, index) * weight[..., None]).sum(-2)
        if fine_features is not None:
            up = torch.cat([up, fine_features], dim=-1)
        return self.mlp(up)


class PointNet2Backbone(nn.Module):
    """Per-point features ``(B, N, feature_dim)`` of normalised clouds ``(B, N, 3)``."""

    def __init__(self, npoints, radii, nsamples, sa_mlps, fp_mlps, feature_dim: int, norm: str = "none"):
        super().__init__()
        self.sa = nn.ModuleList()
        skip = [0]
        c_in = 0
        for npoint, level_radii, level_mlps in zip(npoints, radii, sa_mlps):
            module = SetAbstractionMSG(npoint, level_radii, nsamples, c_in, level_mlps, norm)
            self.sa.append(module)
            c_in = module.out_channels
            skip.append(c_in)
        # fp[i] maps level i+1 onto level i; run from the coarsest level down
        self.fp = nn.ModuleList()
        coarse = skip[-1]
        fp_out = [None] * len(fp_mlps)
        for i in reversed(range(len(fp_mlps))):
            module = FeaturePropagation(coarse + skip[i], fp_mlps[i], norm)
            fp_out[i] = module
            coarse = module.out_channels
        self.fp.extend(fp_out)
        self.head = shared_mlp((coarse, feature_dim), norm)
        self.out_channels = feature_dim

    @torch.no_grad()
    def plan(self, xyz: torch.Tensor) -> BackbonePlan:
        """The :class:`BackbonePlan` of normalised clouds ``xyz (B, N, 3)``."""
        xyzs, centres, groups = [xyz], [], []
        for sa in self.sa:
            c, g = sa.plan(xyzs[-1])
            centres.append(c)
            groups.append(g)
            xyzs.append(group_points(xyzs[-1], c))
        weights = [three_nn_weights(xyzs[i], xyzs[i + 1]) for i in range(len(self.fp))]
        return BackbonePlan(tuple(centres), tuple(groups), tuple(w[0] for w in weights), tuple(w[1] for w in weights))

    def forward(self, xyz: torch.Tensor, plan: BackbonePlan | None = None) -> torch.Tensor:
        """Per-point features of ``xyz (B, N, 3)``; ``plan``: its :meth:`plan` (computed when
        not given; must be the plan of these points, or of a yaw rotation of them)."""
        plan = plan if plan is not None else self.plan(xyz)
        xyzs, feats = [xyz], [None]
        for sa, c, g in zip(self.sa, plan.centres, plan.groups):
            x, f = sa(xyzs[-1], feats[-1], c, g)
            xyzs.append(x)
            feats.append(f)
        up = feats[-1]
        for i in reversed(range(len(self.fp))):
            up = self.fp[i](feats[i], up, plan.interp_index[i], plan.interp_weight[i])
        return self.head(up)
