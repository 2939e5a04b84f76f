"""Label-preserving augmentation of one training view (pure functions).

A rotation about the world Z axis (through the origin, the table centre the dataset's
objects stand on) moves the observed cloud and every annotated grasp together, so the
view's targets stay valid: contacts and centres rotate, and cos θ of each grasp's pitch is
unchanged (the pitch is measured from the plane of world Z and the closing axis,
:func:`gpnet.grasp.pitch_basis`, which turns with the grasp) except where the canonical
closing axis flips (a horizontal axis, whose canonical sign is decided by its y and x
components): there the same approach has cos θ negated.  The network's backbone
normalises x and y by the same scale, so the rotation also leaves every neighbourhood
index of the cloud unchanged (:class:`gpnet.model.backbone.BackbonePlan`); the training
cache relies on that.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from gpnet.grasp import closing_axes
from gpnet.model.batch import TrainingView


def yaw_matrix(angle: float) -> np.ndarray:
    """``(3, 3)`` float64 rotation by ``angle`` (rad) about +Z (world frame)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotate_view(view: TrainingView, rotation: np.ndarray) -> TrainingView:
    """The view with its cloud ``(P, 3)`` and grasps rotated by ``rotation (3, 3)`` about the
    world origin (a yaw about Z keeps every label valid, see the module docstring)."""
    r = np.asarray(rotation, dtype=np.float64)
    contacts = np.asarray(view.gt_contacts, dtype=np.float64) @ r.T
    cos = np.asarray(view.gt_cos, dtype=np.float64)
    if len(contacts):
        before, _ = closing_axes(view.gt_contacts[:, 0], view.gt_contacts[:, 1])
        after, _ = closing_axes(contacts[:, 0], contacts[:, 1])
        cos = np.where(((before @ r.T) * after).sum(-1) < 0, -cos, cos)
    return dataclasses.replace(
        view,
        points=(view.points.astype(np.float64) @ r.T).astype(np.float32),
        gt_contacts=contacts,
        gt_centres=np.asarray(view.gt_centres, dtype=np.float64) @ r.T,
        gt_cos=cos,
    )


__all__ = ["yaw_matrix", "rotate_view"]
