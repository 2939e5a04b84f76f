"""PointNet++ multi-scale-grouping segmentation backbone (method §3), channel-last, pure torch.

Four set-abstraction (SA) levels with two ball-query scales each, then four feature-
propagation (FP) levels back to every input point.  Points are in the network's normalised
units (the cloud divided per axis by ``GPNetConfig.scale``); radii are in those units.
"""

from __future__ import annotations

from typing import Sequence

import torch
from torch import nn

from gpnet.model.ops import ball_query, farthest_point_sample, group_points, three_nn_interpolate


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
            layers.append(nn.ReLU(inplace=True))
    return nn.Sequential(*layers)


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

    def forward(self, xyz: torch.Tensor, features: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
        """``xyz (B, N, 3)``, ``features (B, N, C)`` or None → ``(B, npoint, 3)``, ``(B, npoint, C')``."""
        with torch.no_grad():
            centre_idx = farthest_point_sample(xyz, self.npoint)
        centres = group_points(xyz, centre_idx)
        outputs = []
        with torch.no_grad():
            sq_dist = torch.cdist(centres, xyz).square_()  # shared by the scales
        for radius, nsample, mlp in zip(self.radii, self.nsamples, self.mlps):
            with torch.no_grad():
                idx = ball_query(xyz, centres, radius, nsample, sq_dist)
            grouped = group_points(xyz, idx) - centres[:, :, None, :]
            if features is not None:
                grouped = torch.cat([grouped, group_points(features, idx)], dim=-1)
            outputs.append(mlp(grouped).amax(dim=2))
        return centres, torch.cat(outputs, dim=-1)


class FeaturePropagation(nn.Module):
    """Interpolate coarse features to finer points, concatenate skip features, MLP."""

    def __init__(self, in_channels: int, widths: Sequence[int], norm: str = "none"):
        super().__init__()
        self.mlp = shared_mlp((in_channels,) + tuple(widths), norm)
        self.out_channels = widths[-1]

    def forward(self, fine_xyz, coarse_xyz, fine_features, coarse_features):
        up = three_nn_interpolate(fine_xyz, coarse_xyz, coarse_features)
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

    def forward(self, xyz: torch.Tensor) -> torch.Tensor:
        xyzs, feats = [xyz], [None]
        for sa in self.sa:
            x, f = sa(xyzs[-1], feats[-1])
            xyzs.append(x)
            feats.append(f)
        up = feats[-1]
        for i in reversed(range(len(self.fp))):
            up = self.fp[i](xyzs[i], xyzs[i + 1], feats[i], up)
        return self.head(up)
