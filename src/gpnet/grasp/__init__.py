"""One grasp representation for all of gpnet: the GPNet convention, written once.

Frames and units
----------------
* Lengths in metres, angles in radians, quaternions ``(w, x, y, z)`` with ``w >= 0``.
* The *world* (object/scene) frame has +Z up; the support plane is ``z = 0``.
* The *gripper* frame of a parallel-jaw grasp:

  - **X** is the closing axis: the fingers move along ±X.
  - **Z** points from the fingertips towards the palm; the approach direction is −Z.
  - **Y = Z × X** (right-handed: X × Y = Z).

* A pose is the rigid transform *world ← gripper* as a ``(4, 4)`` float64 matrix (or a
  centre ``(3,)`` plus a rotation ``(3, 3)`` whose columns are X, Y, Z in world).

Two centre conventions (:class:`CentreConvention`)
--------------------------------------------------
* ``MIDPOINT`` (gpnet's internal convention, used by :class:`Grasps`, the sampler and the
  network): the origin is the contact midpoint ``m = (c1 + c2) / 2``.
* ``SIMULATOR`` (GPNet's simulator and its released files): the origin is at the finger
  pads' mid-height, ``m + 0.015 · Z`` (:data:`SIMULATOR_CENTRE_OFFSET`).  The GPNet pose text
  format uses it.  Conversions happen only at file-format boundaries via
  :func:`convert_centres`.

Grasp from a contact pair and a pitch
-------------------------------------
``X = (c2 − c1) / |c2 − c1|``, flipped so that ``X_z >= 0`` (ties broken by ``X_y >= 0``,
then ``X_x >= 0``); width ``w = |c2 − c1|``; with ``T_y = normalise(up × X)`` (fallback
``normalise(e_x × X)`` when X is vertical) and ``T_z = X × T_y``, the approach axis is
``Z = cos θ · T_y + sin θ · T_z`` for the pitch ``θ ∈ [0, π]`` (``sin θ >= 0``: the grasp
approaches from the upper half-space).  The network regresses ``cos θ``.

Symmetry and canonical form
---------------------------
A parallel-jaw gripper is symmetric under a 180° turn about Z (X → −X, Y → −Y), which maps
θ → π − θ.  The canonical form picks the twin with ``X_z >= 0`` (the tie-break above);
orientation distances take the minimum over both twins.
"""

from gpnet.grasp.frames import (
    SIMULATOR_CENTRE_OFFSET,
    CentreConvention,
    canonical_rotations,
    centre_distance,
    closing_axes,
    convert_centres,
    invert_transform,
    matrices_from_poses,
    matrix_to_quaternion,
    pairwise_centre_distance,
    pairwise_rotation_distance,
    pitch_basis,
    pitch_from_rotations,
    poses_from_matrices,
    quaternion_to_matrix,
    rotation_distance,
    rotations_from_axis_pitch,
    rotations_from_contacts,
)
from gpnet.grasp.container import Grasps
from gpnet.grasp.formats import (
    parse_gpnet_text,
    read_acronym_h5,
    read_gpnet_text,
    read_grasp_set_attrs,
    read_grasp_sets,
    read_scene_poses,
    write_acronym_h5,
    write_grasp_sets,
    write_gpnet_text,
)

__all__ = [
    "SIMULATOR_CENTRE_OFFSET",
    "CentreConvention",
    "Grasps",
    "canonical_rotations",
    "centre_distance",
    "closing_axes",
    "convert_centres",
    "invert_transform",
    "matrices_from_poses",
    "matrix_to_quaternion",
    "pairwise_centre_distance",
    "parse_gpnet_text",
    "read_acronym_h5",
    "read_gpnet_text",
    "read_grasp_set_attrs",
    "read_grasp_sets",
    "read_scene_poses",
    "write_acronym_h5",
    "write_gpnet_text",
    "write_grasp_sets",
    "pairwise_rotation_distance",
    "pitch_basis",
    "pitch_from_rotations",
    "poses_from_matrices",
    "quaternion_to_matrix",
    "rotation_distance",
    "rotations_from_axis_pitch",
    "rotations_from_contacts",
]
