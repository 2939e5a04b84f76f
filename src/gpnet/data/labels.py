"""Per-view training targets of GPNet (method §3): a pure function of one view's ground truth.

:func:`view_targets` maps an object's annotated grasps (whole-object GT, world frame) onto
the points one view observed and onto the grid anchors:

* **Mapping.**  A GT grasp is *mapped* to an observed point if one of its contacts lies
  within ``contact_tolerance`` (0.0035 m) of an observed point; it is mapped to the point
  nearest to the closer of its two contacts.  That point is the grasp's observed contact
  ``p``.
* **Contact-relative pitch.**  The regressed and classified cos θ is measured about the
  closing axis pointing from the grasp's mapped contact to its centre,
  ``X_pc = (c − contact)/|c − contact|`` (``pitch_basis`` of :mod:`gpnet.grasp` applied to
  ``X_pc``): ``cos_pc = ±gt_cos``, negated where ``X_pc`` is the opposite of the canonical
  ``X``.  The canonical ``X`` (``X_z >= 0``) flips for near-horizontal closing axes under
  tiny perturbations, which would make the target's sign depend on noise; ``X_pc`` is
  known from the proposal itself, so the target is continuous.  Inference decodes with the
  same axis (:func:`gpnet.model.inference.predict_cloud`).
* **Groups.**  Mapped grasps sharing ``p`` and their centre (the same contact pair, several
  pitches) form a *group*; a group keeps the contact-relative cos θ of up to
  ``max_pitches`` (9) of its successful grasps, in GT order.
* **Antipodal labels.**  A (point, anchor) pair is positive if some group of that point has
  its centre within the anchor radius ``r`` (0.022·√3 m) of the anchor; its regression
  target is the nearest such group: the centre (offset target ``(a − c)/r``) and its
  successful cos θ (the angle loss takes the closest).  Every other pair is negative.
* **Grasp labels.**  Each mapped grasp is a (p, centre, cos θ, success) example for the
  grasp classifier.

All lengths in metres; indices refer to the ``points`` and ``anchors`` given.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from gpnet.config import StageConfig, require_positive
from gpnet.errors import InputError
from gpnet.grasp import closing_axes

#: Centres closer than this (m) are the same centre (grasps of one contact pair share it exactly).
_SAME_CENTRE = 1e-5


@dataclasses.dataclass(frozen=True)
class LabelConfig(StageConfig):
    """Thresholds of the target mapping (m)."""

    contact_tolerance: float = 0.0035
    max_pitches: int = 9
    anchor_radius: float = 0.022 * math.sqrt(3.0)

    def validate(self) -> None:
        require_positive("LabelConfig", contact_tolerance=self.contact_tolerance, max_pitches=self.max_pitches,
                         anchor_radius=self.anchor_radius)


@dataclasses.dataclass(frozen=True, eq=False)
class ViewTargets:
    """Training targets of one view.

    Mapped grasps (``M``):
        grasp_point ``(M,)`` int64 observed contact; grasp_index ``(M,)`` int64 into the GT;
        grasp_centre ``(M, 3)`` float64 (m); grasp_cos ``(M,)`` contact-relative cos θ;
        grasp_success ``(M,)`` bool.
    Antipodal positives (``K`` (point, anchor) pairs, sorted by point then anchor):
        pos_point ``(K,)``, pos_anchor ``(K,)`` int64; pos_centre ``(K, 3)`` target centre (m);
        pos_offset ``(K, 3)`` = (anchor − centre) / r; pos_cos ``(K, max_pitches)`` successful
        contact-relative cos θ of the target group, padded with 0; pos_cos_mask ``(K, max_pitches)`` bool.
    """

    grasp_point: np.ndarray
    grasp_index: np.ndarray
    grasp_centre: np.ndarray
    grasp_cos: np.ndarray
    grasp_success: np.ndarray
    pos_point: np.ndarray
    pos_anchor: np.ndarray
    pos_centre: np.ndarray
    pos_offset: np.ndarray
    pos_cos: np.ndarray
    pos_cos_mask: np.ndarray

    @property
    def num_positive_pairs(self) -> int:
        return int(self.pos_point.shape[0])


def _check(name, a, tail):
    a = np.asarray(a, dtype=np.float64)
    if a.ndim != len(tail) + 1 or tuple(a.shape[1:]) != tail or not np.all(np.isfinite(a)):
        raise InputError(f"view_targets: {name} must be finite with shape (N, {', '.join(map(str, tail))}), "
                         f"got {a.shape}")
    return a


def map_grasps_to_points(points, gt_contacts, tolerance: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Observed contact of every GT grasp: ``point (G,)`` int64 (−1 where unmapped),
    ``distance (G,)`` (m) from the closer contact to it, and ``which (G,)`` (0: c1, 1: c2)."""
    pts = _check("points", points, (3,))
    contacts = _check("gt_contacts", gt_contacts, (2, 3))
    if contacts.shape[0] == 0 or pts.shape[0] == 0:
        g = contacts.shape[0]
        return np.full(g, -1, dtype=np.int64), np.full(g, np.inf), np.zeros(g, dtype=np.int64)
    d, i = cKDTree(pts).query(contacts.reshape(-1, 3))
    d, i = d.reshape(-1, 2), i.reshape(-1, 2)
    closer = np.argmin(d, axis=1)  # ties: c1
    rows = np.arange(len(d))
    dist, point = d[rows, closer], i[rows, closer].astype(np.int64)
    return np.where(dist <= tolerance, point, -1), dist, closer.astype(np.int64)


def contact_relative_cos(gt_contacts, gt_centres, gt_cos, which) -> np.ndarray:
    """``cos θ`` about the axis from contact ``which`` (0/1) to the centre (module docstring)."""
    contacts = np.asarray(gt_contacts, dtype=np.float64)
    centres = np.asarray(gt_centres, dtype=np.float64)
    if len(contacts) == 0:
        return np.zeros(0)
    canonical, _ = closing_axes(contacts[:, 0], contacts[:, 1])
    towards = centres - contacts[np.arange(len(contacts)), which]
    sign = np.where((towards * canonical).sum(-1) < 0, -1.0, 1.0)
    return sign * np.asarray(gt_cos, dtype=np.float64)


@dataclasses.dataclass(frozen=True, eq=False)
class MappedGrasps:
    """What :func:`view_targets` derives from a view's annotated grasps before the anchors:
    the mapping onto the observed points and the groups (``M`` mapped grasps, ``N`` groups).

    grasp_point ``(M,)`` int64 observed contact; grasp_index ``(M,)`` int64 into the GT;
    grasp_centre ``(M, 3)`` float64 (m); grasp_cos ``(M,)`` contact-relative cos θ;
    grasp_success ``(M,)`` bool; group_point ``(N,)`` int64; group_centre ``(N, 3)`` float64 (m);
    group_cos ``(N, max_pitches)`` successful contact-relative cos θ padded with 0 and
    group_mask ``(N, max_pitches)`` bool.

    A rotation of the view (cloud and grasps together) leaves all of it unchanged but the
    centres (:meth:`rotated`; contact-relative cos θ turns with the grasp), so a training cache
    keeps it across yaw augmentation while the anchors, a grid in the rotated cloud's box, change.
    """

    grasp_point: np.ndarray
    grasp_index: np.ndarray
    grasp_centre: np.ndarray
    grasp_cos: np.ndarray
    grasp_success: np.ndarray
    group_point: np.ndarray
    group_centre: np.ndarray
    group_cos: np.ndarray
    group_mask: np.ndarray

    def rotated(self, rotation: np.ndarray) -> "MappedGrasps":
        """The same mapping of the view rotated by ``rotation (3, 3)`` about the world origin."""
        r = np.asarray(rotation, dtype=np.float64)
        return dataclasses.replace(self, grasp_centre=self.grasp_centre @ r.T, group_centre=self.group_centre @ r.T)


def map_view_grasps(points, gt_contacts, gt_centres, gt_cos, gt_success,
                    config: LabelConfig | None = None) -> MappedGrasps:
    """The mapping and groups of :func:`view_targets` (see the module docstring): the part of
    a view's targets that does not depend on the anchors. Arguments as :func:`view_targets`'."""
    config = config or LabelConfig()
    pts = _check("points", points, (3,))
    centres = _check("gt_centres", gt_centres, (3,))
    cos = np.asarray(gt_cos, dtype=np.float64).reshape(-1)
    success = np.asarray(gt_success, dtype=bool).reshape(-1)
    if not (len(cos) == len(success) == len(centres) == len(np.asarray(gt_contacts))):
        raise InputError("view_targets: gt_contacts, gt_centres, gt_cos and gt_success must have the same length")
    point, _, which = map_grasps_to_points(pts, gt_contacts, config.contact_tolerance)
    mapped = np.nonzero(point >= 0)[0]
    gp, gc, gsucc = point[mapped], centres[mapped], success[mapped]
    gcos = contact_relative_cos(np.asarray(gt_contacts)[mapped], gc, cos[mapped], which[mapped])

    # groups: same observed point and (numerically) the same centre
    key = np.column_stack([gp.astype(np.float64), np.round(gc / _SAME_CENTRE)])
    if len(gp):
        group = np.unique(key, axis=0, return_inverse=True)[1].reshape(-1)
    else:
        group = np.zeros(0, dtype=np.int64)
    n_groups = int(group.max()) + 1 if len(group) else 0
    first = np.full(n_groups, len(group), dtype=np.int64)
    np.minimum.at(first, group, np.arange(len(group)))

    # up to max_pitches successful cos per group, in GT order
    k = config.max_pitches
    group_cos = np.zeros((n_groups, k))
    group_mask = np.zeros((n_groups, k), dtype=bool)
    succ_rows = np.nonzero(gsucc)[0]
    if len(succ_rows):
        g_of = group[succ_rows]
        order = np.lexsort((succ_rows, g_of))
        g_sorted, rows_sorted = g_of[order], succ_rows[order]
        start = np.searchsorted(g_sorted, g_sorted, side="left")
        slot = np.arange(len(g_sorted)) - start
        keep = slot < k
        group_cos[g_sorted[keep], slot[keep]] = gcos[rows_sorted[keep]]
        group_mask[g_sorted[keep], slot[keep]] = True
    return MappedGrasps(gp, mapped.astype(np.int64), gc, gcos, gsucc, gp[first], gc[first].reshape(-1, 3),
                        group_cos, group_mask)


def anchor_targets(mapped: MappedGrasps, anchors, config: LabelConfig | None = None) -> ViewTargets:
    """The view's targets from its :func:`map_view_grasps` and its anchors ``(A, 3)`` (m):
    the antipodal positives and their regression targets (module docstring)."""
    config = config or LabelConfig()
    anchors = _check("anchors", anchors, (3,))
    group_point, group_centre = mapped.group_point, mapped.group_centre
    n_groups, k = len(group_point), config.max_pitches
    # antipodal positives: (group, anchor) with |centre − anchor| < r; one target per (point, anchor)
    r = config.anchor_radius
    if n_groups and len(anchors):
        d = cdist(group_centre, anchors)
        g_idx, a_idx = np.nonzero(d < r)
        dist = d[g_idx, a_idx]
        p_idx = group_point[g_idx]
        order = np.lexsort((dist, a_idx, p_idx))
        g_idx, a_idx, p_idx = g_idx[order], a_idx[order], p_idx[order]
        first_pair = np.ones(len(order), dtype=bool)
        first_pair[1:] = (p_idx[1:] != p_idx[:-1]) | (a_idx[1:] != a_idx[:-1])
        g_idx, a_idx, p_idx = g_idx[first_pair], a_idx[first_pair], p_idx[first_pair]
    else:
        g_idx = a_idx = p_idx = np.zeros(0, dtype=np.int64)
    pos_centre = group_centre[g_idx] if n_groups else np.zeros((0, 3))
    return ViewTargets(
        grasp_point=mapped.grasp_point, grasp_index=mapped.grasp_index, grasp_centre=mapped.grasp_centre,
        grasp_cos=mapped.grasp_cos, grasp_success=mapped.grasp_success,
        pos_point=p_idx.astype(np.int64), pos_anchor=a_idx.astype(np.int64), pos_centre=pos_centre,
        pos_offset=(anchors[a_idx] - pos_centre) / r if len(a_idx) else np.zeros((0, 3)),
        pos_cos=mapped.group_cos[g_idx] if n_groups else np.zeros((0, k)),
        pos_cos_mask=mapped.group_mask[g_idx] if n_groups else np.zeros((0, k), dtype=bool),
    )


def view_targets(points, gt_contacts, gt_centres, gt_cos, gt_success, anchors,
                 config: LabelConfig | None = None) -> ViewTargets:
    """Training targets of one view (see the module docstring):
    :func:`anchor_targets` of :func:`map_view_grasps`.

    Args:
        points: ``(P, 3)`` observed cloud (m, world) exactly as the network sees it.
        gt_contacts ``(G, 2, 3)``, gt_centres ``(G, 3)``, gt_cos ``(G,)``, gt_success ``(G,)``:
            the object's annotated grasps in the same frame.
        anchors: ``(A, 3)`` anchors of this view (m).
    """
    config = config or LabelConfig()
    return anchor_targets(map_view_grasps(points, gt_contacts, gt_centres, gt_cos, gt_success, config), anchors, config)
