"""Size normalisation and the object frame.

The seed's rule (GPNet supplementary, appendix B): scale each mesh uniformly (aspect
ratio kept) so that its longest axis-aligned bounding-box side is < ``max_side``
(0.150 m) and its shortest side > ``min_side`` (0.060 m).  Scaling is relative -- the
scale factor depends on the extents only -- so a mesh authored in millimetres (extents
~100 "metres") is brought into range like any other.

Policies (``ObjectConfig.scale_policy``); in all of them ``lo = min_side (1 + margin) /
shortest`` and ``hi = max_side (1 - margin) / longest`` bound the admissible factors:

``"clamp"`` (default)
    the factor nearest to 1 in ``[lo, hi]``: a mesh already in range keeps its size
    (the GPNet training meshes stay as they are), others move just inside the limits.
``"fit"``
    the geometric centre ``sqrt(lo hi)`` of the interval: independent of the source
    units, so the same shape in mm and in m gives the same object.
``"none"``
    factor 1 (the source is trusted); a warning when the result breaks the rule.

When the aspect ratio makes both limits impossible (``longest / shortest > max_side /
min_side``, i.e. ``lo > hi``), the longest-side rule wins: the factor is ``hi`` (largest
object whose longest side fits; the shortest side is as close to ``min_side`` as the
rule allows) and a :class:`NormalisationWarning` names the object.

Object frame: after scaling, the mesh is translated so that the centre of its axis-
aligned bounding box is the origin; axes are the source axes (no rotation).  The map is
``p_object = scale * p_source + translation``.
"""

from __future__ import annotations

import math

import numpy as np
import trimesh

SCALE_POLICIES = ("clamp", "fit", "none")


class NormalisationWarning(UserWarning):
    """The size rule could not be met in full (see the module docstring)."""


def normalisation_scale(
    extents: np.ndarray,
    min_side: float,
    max_side: float,
    policy: str = "clamp",
    margin: float = 1e-3,
) -> tuple[float, str | None]:
    """Uniform scale factor for a mesh with bounding-box ``extents`` (3,) (source units).

    Returns ``(scale, warning)``; ``warning`` is a message when the rule cannot be met
    in full, else ``None``. See the module docstring for the policies.
    """
    extents = np.asarray(extents, dtype=np.float64)
    longest, shortest = float(extents.max()), float(extents.min())
    if not (math.isfinite(longest) and shortest > 0):
        raise ValueError(f"extents must be finite and > 0, got {extents.tolist()}")
    if policy not in SCALE_POLICIES:
        raise ValueError(f"unknown scale policy {policy!r}; expected one of {SCALE_POLICIES}")
    lo = min_side * (1.0 + margin) / shortest
    hi = max_side * (1.0 - margin) / longest
    if policy == "none":
        if longest >= max_side or shortest <= min_side:
            return 1.0, (
                f"size rule not met (sides {shortest:.4g}..{longest:.4g}, wanted > {min_side:g} and < {max_side:g}); "
                "scale_policy='none' keeps it"
            )
        return 1.0, None
    if lo > hi:
        return hi, (
            f"aspect ratio {longest / shortest:.3g} exceeds {max_side / min_side:.3g}: longest side set to "
            f"{longest * hi:.4g} m, shortest side {shortest * hi:.4g} m stays below {min_side:g} m"
        )
    if policy == "fit":
        return math.sqrt(lo * hi), None
    if shortest > min_side and longest < max_side:
        return 1.0, None
    return min(max(1.0, lo), hi), None


def normalise_mesh(
    mesh: trimesh.Trimesh,
    min_side: float,
    max_side: float,
    policy: str = "clamp",
    margin: float = 1e-3,
) -> tuple[trimesh.Trimesh, float, np.ndarray, str | None]:
    """Scale ``mesh`` by the size rule and centre its bounding box at the origin.

    Returns ``(normalised_mesh, scale, translation (3,) metres, warning)`` with
    ``p_object = scale * p_source + translation``. The input mesh is not modified.
    """
    scale, warning = normalisation_scale(mesh.extents, min_side, max_side, policy, margin)
    out = mesh.copy()
    out.apply_scale(scale)
    translation = -out.bounds.mean(axis=0)
    out.apply_translation(translation)
    return out, float(scale), translation, warning


def transform_matrix(scale: float, translation: np.ndarray) -> np.ndarray:
    """(4, 4) float64 homogeneous map source -> object frame."""
    matrix = np.eye(4)
    matrix[:3, :3] *= scale
    matrix[:3, 3] = translation
    return matrix


def apply_similarity(mesh: trimesh.Trimesh, scale: float, translation: np.ndarray) -> trimesh.Trimesh:
    """A copy of ``mesh`` mapped by ``p -> scale p + translation``."""
    out = mesh.copy()
    out.apply_scale(scale)
    out.apply_translation(translation)
    return out
