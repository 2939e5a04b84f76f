"""The gpnet dataset format, version 1 (one HDF5 file per object).

A dataset is a folder::

    DATASET/
      config.json          the resolved GenerateConfig (content-defining; hashed)
      manifest.json        per-object statistics, failures, library versions
      splits.json          object-level train/test split
      objects/<id>.h5      one file per object (below)
      prepared/<id>/       the prepared object (see gpnet.objects)

``objects/<id>.h5`` (all lengths in metres, angles in radians, quaternions (w, x, y, z)):

=========================  =================  ============================================
key                        shape, dtype       meaning
=========================  =================  ============================================
attrs ``schema_version``   int                :data:`SCHEMA_VERSION`
attrs ``object_id``        str
attrs ``seed``             int                the object's generation seed entropy
attrs ``config_sha256``    str                hash of the GenerateConfig that produced it
attrs ``config``           JSON str           that config, resolved
attrs ``versions``         JSON str           gpnet, numpy, pybullet, trimesh, h5py versions
attrs ``protocol``         str                ``seed`` or ``gpnet`` (outcome codes below)
attrs ``engine``           str                physics engine that ran it (``pybullet``,
                                              ``mujoco``); absent in older files: pybullet
attrs ``outcome_names``    JSON str           {code: name} of the protocol's outcome codes
object/ attrs              floats/str         mass (kg), com (3,) (object frame), inertia
                                              (3, 3) (kg m², about com), friction,
                                              spinning_friction, rolling_friction, density,
                                              scale, source, source_sha256
object/vertices            (V, 3) float64     normalised mesh, object frame
object/faces               (F, 3) int64
scenes/poses               (S, 4, 4) float64  world ← object of each scene at rest on z = 0
candidates/scene           (M,) int32         scene index of each candidate
candidates/centres         (M, 3) float64     contact midpoint, world frame of its scene
candidates/quaternions     (M, 4) float64     world ← gripper (gpnet.grasp convention)
candidates/widths          (M,) float64       |c2 − c1|
candidates/pitches         (M,) float64       θ ∈ [0, π]
candidates/contacts        (M, 2, 3) float64  c1, c2 (world frame)
candidates/normals         (M, 2, 3) float64  outward unit normals at c1, c2
candidates/pair            (M,) int64         contact-pair id (candidates sharing c1, c2)
candidates/epsilon         (M,) float64       Ferrari–Canny score (−1: not force closure)
candidates/outcome         (M,) int8          physics outcome code (see outcome_names)
candidates/success         (M,) bool          outcome is the protocol's success
views/scene                (V,) int32         scene index of each view
views/intrinsics           (V, 4) float64     fx, fy, cx, cy (pixels); attrs width, height
views/extrinsics           (V, 4, 4) float64  world ← camera, OpenCV (+Z forward, +Y down)
views/depth                (V, H, W) float32  metric depth along +Z (m); 0 = no hit
views/rgb                  (V, H, W, 3) uint8
views/mask                 (V, H, W) int16    0 = object, −2 = table, −1 = background
=========================  =================  ============================================

Candidates removed by clean-up (near-duplicates) are not stored; negatives are kept with
their outcome codes.  Grasp centres follow the MIDPOINT convention of :mod:`gpnet.grasp`.
"""

from __future__ import annotations

SCHEMA_VERSION = 1

CANDIDATE_KEYS = ("scene", "centres", "quaternions", "widths", "pitches", "contacts", "normals",
                  "pair", "epsilon", "outcome", "success")
VIEW_KEYS = ("scene", "intrinsics", "extrinsics", "depth", "rgb", "mask")
OBJECT_ATTRS = ("mass", "com", "inertia", "friction", "spinning_friction", "rolling_friction",
                "density", "scale", "source", "source_sha256")
