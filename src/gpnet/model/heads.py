"""The three heads of GPNet (method §3), each an MLP over pooled local features.

Every head sees the ``[max, mean]``-pooled backbone features of a disc neighbourhood
(:func:`gpnet.model.proposals.pool_neighbourhood`, ``2C`` wide) plus a learned embedding
of its geometry, added channel-wise (adding it to each gathered feature before pooling,
as the original does, is the same thing for max and mean pooling).

* :class:`AntipodalHead`: logit that an annotated grasp through ``p`` has its centre within
  ``r`` of anchor ``a``.
* :class:`RegressionHead`: ``tanh`` centre offset ``t`` (centre = a − r·t) and ``tanh`` cos θ.
* :class:`GraspHead`: logit that the grasp (p, centre, cos θ) succeeds in simulation.

Geometry inputs are dimensionless: positions divided by the workspace scale and
differences by the pair radius / half the maximum opening.
"""

from __future__ import annotations

from typing import Sequence

import torch
from torch import nn

from gpnet.model.backbone import shared_mlp


class _PooledHead(nn.Module):
    def __init__(self, pooled_dim: int, geometry_dim: int, embed_hidden: int, hidden: Sequence[int],
                 out_dim: int, norm: str):
        super().__init__()
        self.embed = shared_mlp((geometry_dim, embed_hidden, pooled_dim), norm, last_activation=False)
        self.mlp = shared_mlp((pooled_dim,) + tuple(hidden) + (out_dim,), norm, last_activation=False)

    def forward(self, pooled: torch.Tensor, geometry: torch.Tensor) -> torch.Tensor:
        return self.mlp(pooled + self.embed(geometry))


class AntipodalHead(_PooledHead):
    """``(Q, 2C)`` pooled features + ``(Q, 6)`` anchor geometry → ``(Q,)`` logits."""

    def __init__(self, pooled_dim, embed_hidden, hidden, norm="none"):
        super().__init__(pooled_dim, 6, embed_hidden, hidden, 1, norm)

    def forward(self, pooled, geometry):
        return super().forward(pooled, geometry)[:, 0]


class RegressionHead(_PooledHead):
    """→ ``offset (Q, 3)`` in (−1, 1) (centre = a − r·offset) and ``cos (Q,)`` in (−1, 1)."""

    def __init__(self, pooled_dim, embed_hidden, hidden, norm="none"):
        super().__init__(pooled_dim, 6, embed_hidden, hidden, 4, norm)

    def forward(self, pooled, geometry):
        out = torch.tanh(super().forward(pooled, geometry))
        return out[:, :3], out[:, 3]


class GraspHead(_PooledHead):
    """``(Q, 2C)`` pooled features + ``(Q, 7)`` (centre, centre − p, cos θ) → ``(Q,)`` logits."""

    def __init__(self, pooled_dim, embed_hidden, hidden, norm="none"):
        super().__init__(pooled_dim, 7, embed_hidden, hidden, 1, norm)

    def forward(self, pooled, geometry):
        return super().forward(pooled, geometry)[:, 0]
