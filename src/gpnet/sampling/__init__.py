"""Antipodal grasp-candidate sampling (seed appendix B).

* :func:`sample_contact_pairs` — antipodal contact pairs on a mesh (object frame).
* :func:`sample_candidates` — world-frame :class:`gpnet.grasp.Grasps` (MIDPOINT centres),
  K pitches per pair, pairs too close to the support plane dropped.
* :mod:`gpnet.sampling.raycast` — where a ray leaves a mesh (embree, or pure numpy).
* :class:`ConvexUnion` — exact exits from a union of convex parts (GPNet's decompositions).
"""

from gpnet.sampling.antipodal import (
    ContactPairs,
    pad_ground_clearance,
    propose_contact_pairs,
    sample_candidates,
    sample_cone_directions,
    sample_contact_pairs,
    sample_pitches,
    sample_surface_points,
)
from gpnet.sampling.config import SamplingConfig
from gpnet.sampling.convex_union import ConvexUnion
from gpnet.sampling.raycast import depth_behind, exit_points, first_hits, has_embree

__all__ = [
    "ContactPairs",
    "ConvexUnion",
    "SamplingConfig",
    "depth_behind",
    "exit_points",
    "first_hits",
    "has_embree",
    "pad_ground_clearance",
    "propose_contact_pairs",
    "sample_candidates",
    "sample_cone_directions",
    "sample_contact_pairs",
    "sample_pitches",
    "sample_surface_points",
]
