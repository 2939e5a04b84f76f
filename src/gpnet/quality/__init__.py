"""Analytic grasp quality: the Ferrari–Canny ε metric (seed appendix C) and force closure.

* :func:`ferrari_canny` — vectorised wrench construction, one Qhull call per grasp.
* :func:`ferrari_canny_naive` — a plain per-grasp twin (loops, robust Qhull options), for tests.
* :func:`force_closure` — the two-contact antipodal (Nguyen) test: the contact line lies in
  both friction cones.
"""

from gpnet.quality.ferrari_canny import (
    DEFAULT_NUM_FACETS,
    contact_wrenches,
    default_torque_scale,
    ferrari_canny,
    ferrari_canny_naive,
    pyramid_tangents,
)
from gpnet.quality.force_closure import cone_cosine, force_closure, inside_friction_cone

__all__ = [
    "DEFAULT_NUM_FACETS",
    "cone_cosine",
    "contact_wrenches",
    "default_torque_scale",
    "ferrari_canny",
    "ferrari_canny_naive",
    "force_closure",
    "inside_friction_cone",
    "pyramid_tangents",
]
