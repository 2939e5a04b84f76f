"""Inference: ranked grasps from one view (method §3), and the checkpoint it uses.

``predict`` takes exactly one of: an object cloud ``points`` (P, 3) in the world frame
(m, +Z up, table at z = 0); a metric ``depth`` image with ``intrinsics`` and the
``camera_pose`` (world ← camera, OpenCV axes: +X right, +Y down, +Z forward); or a
``cloud`` file (``.npy``, ``.npz`` with ``points``, ``.ply``, or text ``.txt/.xyz/.csv``).
Table points (z <= 0.002) and points outside the 0.22 m workspace are dropped.

Pipeline (timed per stage in ``timings`` when a dict is passed):

1. ``backbone``: per-point features.
2. ``proposals``: every (point, anchor) pair closer than 0.075 m (a seeded random subset of
   ``max_proposals`` = 10,000 when there are more), antipodal score, regressed centre and cos θ.
3. ``scoring``: keep antipodal > ``antipodal_threshold`` (0.2; the original 0.5 was chosen
   before axis snapping: with snapped axes the extra proposals it admits rank well, see the
   README's A/B), decode the grasp (contact ``p``, centre ``c``: the
   other contact is ``2c − p``; pitch ``arccos(cos θ)`` about the axis from ``p`` to ``c``,
   :func:`decode_grasps`), drop widths >= ``max_width`` (default: the ``gripper``'s
   ``max_opening``), drop grasps whose closing axis
   ``p → c`` leaves the friction cone of the observed contact (``friction_cone_deg``, 30°:
   the angle to the inward PCA normal at ``p``, :func:`gpnet.model.ops.estimate_normals`,
   oriented by the view's camera when it is known (``camera_position``, a depth input) and
   away from the cloud's centroid otherwise, which is wrong on concave surfaces;
   ``normal_radius`` (the label radius; 0: off): where that cone fails, the normal best
   aligned with the axis among the observed points that close to the contact,
   :func:`cone_inward_normals`: next to an edge the contact's own PCA patch straddles two faces;
   ``friction_cone_tolerance`` (the label radius, 3.5 mm; 0: off) widens the cone's apex by a
   disc of that radius, :func:`inside_friction_cone`: the observed contact lies up to that far
   from the true one, which on a thin wall tilts a sound pinch far out of the cone; before
   that check, ``axis_snap_deg`` (30°, the cone's angle, so the same grasps pass) turns a
   closing axis that close to the contact's inward normal onto it, keeping the centre's
   distance from the contact (:func:`snap_to_normal`: the regressed direction is the
   network's least precise output), and an axis that passes only by the tolerance onto it
   keeping the centre's depth (:func:`snap_admitted_by_tolerance`; unsnapped, the tolerance
   let in many tilted grasps that slip);
   every annotated grasp satisfies it by construction, since the sampler keeps only
   pairs inside both friction cones, so this keeps the decoded grasps inside the
   distribution the grasp classifier was trained on), give each decoded (contact, centre)
   pair ``pitch_samples`` (2) more pitches besides the regressed one (the centres of equal
   bins of cos θ over [−1, 1]: 60° and 120° for 2; the classifier then chooses among them
   and NMS keeps more, differently approached grasps; 0: the regressed pitch only, see the
   README's A/B),
   score every grasp with the grasp classifier, keep score >= ``score_threshold``, sort by
   score.  The original keeps >= 0.5; the
   shipped checkpoint's classifier also learnt from the network's own decoded grasps,
   most of which fail (``gpnet train --decoded-grasps``), so its scores sit lower, closer
   to success probabilities, and the default is 0.2.
4. ``collision`` (optional, on by default): drop grasps whose open gripper (the
   ``gripper``'s pads at full opening and its palm), swept over the last
   ``approach_distance`` (0.05 m) of a straight approach along −Z, would go below the
   table (z < 0) or hold an observed point (:func:`gpnet.grasp.collision.collision_free`).
   The network is not told about the gripper's body, so this is where it comes in; it
   can only see what the view saw.  Then ``occlusion``: when the camera's position is
   known (a ``depth`` input, or ``camera_position``), drop grasps with more than
   ``max_occluded`` (0.2) of a finger pad or the palm in the cloud's shadow, the space
   behind the observed surface that may be object (:func:`gpnet.grasp.occlusion.occluded_fraction`): a pad
   there is the far finger behind the object, the main cause of object collisions.  When
   no grasp passes, all are kept instead, their scores multiplied by their unoccluded
   share (``1 − occluded``) and re-sorted, so a view with grasps never comes back empty
   (``timings["num_occlusion_fallback"]`` is 1 then).  Its effect on the shipped
   checkpoint's simulated success is in the README (``--max-occluded 1`` turns it off).
5. ``nms`` (optional): greedily drop a grasp whose centre is within 0.04 m AND whose
   orientation is within 60° (symmetric distance of :mod:`gpnet.grasp`) of a better one.
   With NMS on, the checks of step 4 run lazily, best first: a grasp that a kept one
   suppresses is never checked, with the same result (:func:`filter_grasps`).

The result is a :class:`gpnet.grasp.Grasps` (MIDPOINT centres, canonical frames) with
``scores`` = grasp-classifier probability, best first.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time

import numpy as np
import torch

from gpnet.config import StageConfig, require, require_non_negative, require_positive
from gpnet.data.labels import LabelConfig
from gpnet.io.clouds import read_cloud
from gpnet.errors import InputError
from gpnet.grasp import Grasps, canonical_rotations, centre_distance, rotation_distance, rotations_from_axis_pitch
from gpnet.gripper import DEFAULT_GRIPPER, as_gripper
from gpnet.model.checkpoint import check_device, load_checkpoint, model_from_checkpoint, resolve_checkpoint
from gpnet.model.network import GPNet, prepare_cloud
from gpnet.model.ops.normals import nearest_indices
from gpnet.model.proposals import proposal_pairs

@dataclasses.dataclass(frozen=True)
class PredictConfig(StageConfig):
    """Inference thresholds (method §3 defaults); lengths in metres, angle in degrees."""

    antipodal_threshold: float = 0.2  # the original's 0.5: see the module docstring
    score_threshold: float = 0.2  # the original's 0.5 assumes a classifier trained on annotated grasps only
    max_width: float | None = None  # None: the gripper's max_opening
    max_proposals: int = 10000
    nms: bool = True
    nms_distance: float = 0.04
    nms_angle_deg: float = 60.0
    max_grasps: int = 0          # 0: keep all
    seed: int = 0                # cloud subsampling and proposal subset
    friction_cone_deg: float = 30.0  # 0: no friction-cone check of the decoded axis
    friction_cone_tolerance: float = LabelConfig.contact_tolerance  # m: the cone's apex widened by the label radius (inside_friction_cone)
    axis_snap_deg: float = 30.0  # 0: off; closing axes this close to the inward normal are turned onto it (snap_to_normal)
    normal_radius: float = LabelConfig.contact_tolerance  # m; 0: off; where the own normal fails the cone, the best-aligned within it (cone_inward_normals)
    collision_check: bool = True
    approach_distance: float = 0.05
    table_clearance: float = 0.0
    gripper: str = DEFAULT_GRIPPER  # a bundled gripper name or a gripper folder
    pitch_samples: int = 2       # 0: the regressed pitch only; K: also K pitches, bin centres of cos θ ∈ [−1, 1]
    max_occluded: float = 0.2    # 1: off; drop grasps with more of a box than this in the view's shadow

    def validate(self) -> None:
        owner = "PredictConfig"
        require(0.0 <= self.antipodal_threshold <= 1.0, owner, "antipodal_threshold must be in [0, 1]")
        require(0.0 <= self.score_threshold <= 1.0, owner, "score_threshold must be in [0, 1]")
        require_positive(owner, max_proposals=self.max_proposals)
        if self.max_width is not None:
            require_positive(owner, max_width=self.max_width)
        require_non_negative(owner, nms_distance=self.nms_distance, nms_angle_deg=self.nms_angle_deg,
                             max_grasps=self.max_grasps, approach_distance=self.approach_distance)
        require(isinstance(self.collision_check, bool), owner, "collision_check must be true or false")
        require(0.0 <= self.friction_cone_deg <= 180.0, owner, "friction_cone_deg must be in [0, 180] (0: off)")
        require(0.0 <= self.axis_snap_deg < 90.0, owner, "axis_snap_deg must be in [0, 90) (0: off)")
        require_non_negative(owner, friction_cone_tolerance=self.friction_cone_tolerance,
                             normal_radius=self.normal_radius)
        require(isinstance(self.pitch_samples, int) and not isinstance(self.pitch_samples, bool)
                and 0 <= self.pitch_samples <= 64, owner, "pitch_samples must be an integer in [0, 64]")
        require(0.0 <= self.max_occluded <= 1.0, owner, "max_occluded must be in [0, 1] (1: off)")


# ---------------------------------------------------------------------------- inputs
def points_from_depth(depth, intrinsics, camera_pose) -> np.ndarray:
    """World-frame points ``(P, 3)`` of the valid (finite, > 0) pixels of a metric depth image.

    Args:
        depth: ``(H, W)`` depth along the camera's +Z (m); 0 or non-finite = no return.
        intrinsics: ``(fx, fy, cx, cy)`` in pixels or a ``(3, 3)`` matrix.
        camera_pose: ``(4, 4)`` world ← camera (OpenCV axes).
    """
    d = np.asarray(depth, dtype=np.float64)
    if d.ndim != 2 or d.size == 0:
        raise InputError(f"depth: expected an (H, W) image, got shape {d.shape}")
    k = np.asarray(intrinsics, dtype=np.float64)
    if k.shape == (3, 3):
        fx, fy, cx, cy = k[0, 0], k[1, 1], k[0, 2], k[1, 2]
    elif k.shape == (4,):
        fx, fy, cx, cy = k
    else:
        raise InputError(f"intrinsics: expected (fx, fy, cx, cy) or a (3, 3) matrix, got shape {k.shape}")
    if not (np.isfinite([fx, fy, cx, cy]).all() and fx > 0 and fy > 0):
        raise InputError("intrinsics: fx and fy must be positive and finite")
    pose = np.asarray(camera_pose, dtype=np.float64)
    if pose.shape != (4, 4) or not np.isfinite(pose).all():
        raise InputError(f"camera_pose: expected a finite (4, 4) world <- camera matrix, got shape {pose.shape}")
    v, u = np.nonzero(np.isfinite(d) & (d > 0))
    z = d[v, u]
    cam = np.stack([(u - cx) / fx * z, (v - cy) / fy * z, z], -1)  # pixel (u, v) centres at integers
    return cam @ pose[:3, :3].T + pose[:3, 3]


# ---------------------------------------------------------------------------- checkpoint
_MODEL_CACHE: dict[tuple, GPNet] = {}


def load_model(checkpoint: str | os.PathLike | None = None, device: str = "cpu") -> GPNet:
    """The network of a checkpoint (default: the shipped one,
    :data:`gpnet.model.checkpoint.DEFAULT_CHECKPOINT`), cached per (path, mtime, device)."""
    check_device(device)
    path = resolve_checkpoint(checkpoint)
    key = (str(path.resolve()), path.stat().st_mtime_ns, str(device))
    if key not in _MODEL_CACHE:
        _MODEL_CACHE.clear()
        _MODEL_CACHE[key] = model_from_checkpoint(load_checkpoint(path), device)
    return _MODEL_CACHE[key]


# ---------------------------------------------------------------------------- NMS
def nms(grasps: Grasps, distance: float = 0.04, angle: float = math.pi / 3) -> np.ndarray:
    """Indices (best first) of the grasps kept by greedy NMS on score.

    A grasp is suppressed when a better kept one has its centre within ``distance`` (m) AND
    its orientation within ``angle`` (rad, symmetric distance of :mod:`gpnet.grasp`).  Each
    kept grasp is compared with all worse ones at once (one vectorised step per kept grasp).
    """
    n = len(grasps)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    keys = np.where(np.isnan(grasps.scores), -np.inf, grasps.scores)
    order = np.argsort(-keys, kind="stable")
    centres, rots = grasps.centres[order], grasps.rotations[order]
    alive = np.ones(n, dtype=bool)
    keep = []
    for i in range(n):
        if not alive[i]:
            continue
        keep.append(i)
        rest = np.nonzero(alive[i + 1:])[0] + i + 1
        if not len(rest):
            break
        alive[rest[_suppressed(centres[i], rots[i], centres[rest], rots[rest], distance, angle)]] = False
    return order[np.asarray(keep, dtype=np.int64)]


def _suppressed(centre, rotation, centres, rotations, distance: float, angle: float) -> np.ndarray:
    """``(N,)`` bool: the grasps ``centres (N, 3)`` (m), ``rotations (N, 3, 3)`` that NMS
    drops for a kept grasp ``centre (3,)``, ``rotation (3, 3)``: centre within ``distance``
    AND orientation within ``angle`` (rad); orientations compared only for the near ones."""
    out = centre_distance(np.broadcast_to(centre, centres.shape), centres) < distance
    if out.any():
        near = np.nonzero(out)[0]
        out[near] = rotation_distance(np.broadcast_to(rotation, (len(near), 3, 3)), rotations[near]) < angle
    return out


# ---------------------------------------------------------------------------- predict
def decode_grasps(contacts, centres, cos, scores) -> Grasps:
    """Grasps from contacts ``p (N, 3)``, centres ``c (N, 3)`` (m) and the contact-relative
    cos θ ``(N,)`` (about ``X_pc = (c − p)/|c − p|``, see :mod:`gpnet.data.labels`).

    The frame is built about ``X_pc`` by :func:`gpnet.grasp.rotations_from_axis_pitch` (the
    pitch ``arccos(cos θ) ∈ [0, π]``: approach from above) and then replaced by its
    canonical twin; contacts are ``(p, 2c − p)``.
    """
    p = np.asarray(contacts, dtype=np.float64).reshape(-1, 3)
    c = np.asarray(centres, dtype=np.float64).reshape(-1, 3)
    if len(p) == 0:
        return Grasps.empty()
    axis = c - p
    rotations = canonical_rotations(rotations_from_axis_pitch(axis, np.arccos(np.clip(cos, -1.0, 1.0))))
    return Grasps(c, rotations, 2.0 * np.linalg.norm(axis, axis=1), np.stack([p, 2.0 * c - p], 1),
                  scores=np.asarray(scores, dtype=np.float64))


def inward_normals(points: torch.Tensor, contact_index: torch.Tensor, neighbours: int = 16,
                   camera_position=None) -> torch.Tensor:
    """``(Q, 3)`` unit inward normals (into the object) at the contacts ``points[contact_index]``
    of a cloud ``points (P, 3)``: PCA normals of ``neighbours`` points, oriented by
    :func:`gpnet.model.ops.estimate_normals` (towards ``camera_position (3,)`` when known, then
    negated), each distinct contact estimated once."""
    from gpnet.model.ops import estimate_normals

    used, inverse = torch.unique(contact_index, return_inverse=True)
    return -estimate_normals(points, neighbours, query_index=used, viewpoint=camera_position)[inverse]


def aligned_inward_normals(points: torch.Tensor, contact_index: torch.Tensor, centres: torch.Tensor,
                           radius: float, neighbours: int = 16, camera_position=None,
                           candidates: int = 16) -> torch.Tensor:
    """``(Q, 3)`` unit inward normals for the closing axes ``points[contact_index] → centres
    (Q, 3)`` (m, the cloud ``points (P, 3)``'s frame): of the :func:`inward_normals` of the
    observed points within ``radius`` (m) of each contact (its ``candidates`` nearest, the
    contact included), the one closest in angle to the axis. ``radius`` 0: the contact's own.

    Why: the observed contact stands for a true contact up to the label radius away. Next to
    an edge its PCA patch straddles two faces and its normal is their blend, 45° off both on
    a box, while a point a few millimetres in lies on one face; the annotated grasps there are
    sound (README, friction-cone pass rates)."""
    if radius <= 0 or contact_index.shape[0] == 0:
        return inward_normals(points, contact_index, neighbours, camera_position)
    used, inverse = torch.unique(contact_index, return_inverse=True)
    near = nearest_indices(points, points[used], max(1, min(int(candidates), points.shape[0])), 2048).to(points.device)
    far = (points[near] - points[used][:, None]).norm(dim=-1) > radius                # (U, S)
    near = torch.where(far, used[:, None], near)
    pool, slot = torch.unique(near, return_inverse=True)
    normals = inward_normals(points, pool, neighbours, camera_position)[slot][inverse]  # (Q, S, 3)
    axis = centres - points[contact_index]
    best = (normals * axis[:, None]).sum(-1).argmax(1)
    return normals[torch.arange(axis.shape[0], device=axis.device), best]


def cone_inward_normals(points: torch.Tensor, contact_index: torch.Tensor, centres: torch.Tensor,
                        half_angle_deg: float, tolerance: float, radius: float, neighbours: int = 16,
                        camera_position=None) -> torch.Tensor:
    """``(Q, 3)`` unit inward normals that inference snaps to and checks the friction cone
    against, for the closing axes ``points[contact_index] → centres (Q, 3)`` (m, the frame
    of ``points (P, 3)``): the contact's own (:func:`inward_normals`) where its cone of
    ``half_angle_deg`` widened by ``tolerance`` (m, :func:`inside_friction_cone`) admits the
    axis, else the best-aligned within ``radius`` (m, :func:`aligned_inward_normals`).

    Why the own one first: a grasp that passes with it is left as it was, so the radius only
    adds grasps, those whose contact's patch straddles an edge."""
    own = inward_normals(points, contact_index, neighbours, camera_position)
    if radius <= 0 or contact_index.shape[0] == 0:
        return own
    ok = inside_friction_cone(points, contact_index, centres, half_angle_deg, tolerance=tolerance, inward=own)
    if bool(ok.all()):
        return own
    out = own.clone()
    out[~ok] = aligned_inward_normals(points, contact_index[~ok], centres[~ok], radius, neighbours, camera_position)
    return out


def snap_to_normal(contacts: torch.Tensor, centres: torch.Tensor, inward: torch.Tensor,
                   max_angle_deg: float) -> torch.Tensor:
    """Centres ``(Q, 3)`` (m) with every closing axis ``contact → centre`` that is within
    ``max_angle_deg`` of the contact's inward normal turned onto that normal, keeping the
    centre's distance from the contact (``c' = p + n·|c − p|``: the half-width stays); the
    others are returned unchanged.

    Why: the regressed centre's direction is the network's least precise output, while for a
    grasp through an observed contact the closing axis of a sound (antipodal) grasp lies near
    the contact's normal, which the camera-oriented PCA estimates well.

    Args:
        contacts ``(Q, 3)`` and centres ``(Q, 3)`` (m, the cloud's frame); inward ``(Q, 3)``
            unit inward normals at the contacts (:func:`inward_normals`).
    """
    offset = centres - contacts
    near = _within_angle(offset, inward, max_angle_deg)
    return torch.where(near[:, None], contacts + inward * offset.norm(dim=-1)[:, None], centres)


def snap_admitted_by_tolerance(contacts: torch.Tensor, centres: torch.Tensor, inward: torch.Tensor,
                               half_angle_deg: float, tolerance: float) -> torch.Tensor:
    """Centres ``(Q, 3)`` (m) with every closing axis that only the ``tolerance`` (m) of
    :func:`inside_friction_cone` admits (outside the cone of ``half_angle_deg``, inside the one
    widened by a disc of that radius about its apex) turned onto the contact's inward normal,
    keeping the centre's depth along it (``c' = p + n·((c − p)·n)``); the others unchanged.

    Why: on a thin wall the observed contact lies up to the label radius beside the true one,
    so a sound pinch (its centre a few mm deep) is decoded with a steeply tilted axis; its
    depth is the wall's half-thickness, its tilt only the contact's offset. Left tilted, such
    axes slip (README, "The shipped checkpoint"). Arguments as :func:`snap_to_normal`'s.
    """
    offset = centres - contacts
    depth = (offset * inward).sum(-1)
    admitted = ~_within_angle(offset, inward, half_angle_deg) & \
        _within_widened_cone(offset, inward, depth, half_angle_deg, tolerance)
    return torch.where(admitted[:, None], contacts + inward * depth[:, None], centres)


def _within_widened_cone(offset: torch.Tensor, inward: torch.Tensor, depth: torch.Tensor, angle_deg: float,
                         tolerance: float) -> torch.Tensor:
    """``(Q,)`` bool: ``offset (Q, 3)`` ends inside the cone of ``angle_deg`` about the unit
    ``inward (Q, 3)`` widened by a disc of radius ``tolerance`` (m) about its apex (``depth (Q,)``:
    ``offset · inward``)."""
    lateral = (offset - depth[:, None] * inward).norm(dim=-1)
    return (depth > 0) & (lateral <= math.tan(math.radians(angle_deg)) * depth + tolerance)


def _within_angle(offset: torch.Tensor, inward: torch.Tensor, angle_deg: float) -> torch.Tensor:
    """``(Q,)`` bool: the axes ``offset (Q, 3)`` lie within ``angle_deg`` of the unit ``inward (Q, 3)``."""
    return (offset * inward).sum(-1) > offset.norm(dim=-1) * math.cos(math.radians(angle_deg))


def inside_friction_cone(points: torch.Tensor, contact_index: torch.Tensor, centres: torch.Tensor,
                         half_angle_deg: float, neighbours: int = 16, camera_position=None,
                         tolerance: float = 0.0, inward: torch.Tensor | None = None) -> torch.Tensor:
    """``(Q,)`` bool: the closing axis from contact ``points[contact_index]`` to ``centres (Q, 3)``
    is within ``half_angle_deg`` of the inward surface normal at the contact (PCA normal of
    the cloud ``points (P, 3)``, oriented towards ``camera_position (3,)`` (m, the points'
    frame) when the view's camera is known, else away from the cloud's centroid; see
    :func:`gpnet.model.ops.estimate_normals`).

    ``tolerance`` (m) widens the cone by a disc of that radius about its apex: a centre
    passes when its distance from the normal line through the contact is at most
    ``tan(half_angle) * depth + tolerance`` (``depth > 0`` along the inward normal), i.e. when
    the axis from *some* point within ``tolerance`` of the contact, across the normal, is inside
    the cone. The network's contact is an observed point up to the label radius from the
    true one, which on a thin wall (centre a few mm deep) tilts ``p -> c`` far out of any cone
    while the grasp itself is sound. Cones of 90° or more ignore the tolerance.
    ``inward``: the contacts' :func:`inward_normals` when already known."""
    if inward is None:
        inward = inward_normals(points, contact_index, neighbours, camera_position)
    offset = centres - points[contact_index]
    inside = _within_angle(offset, inward, half_angle_deg)
    if tolerance > 0 and half_angle_deg < 90.0:
        inside |= _within_widened_cone(offset, inward, (offset * inward).sum(-1), half_angle_deg, tolerance)
    return inside


def _sync(device) -> None:
    if torch.device(device).type == "cuda":
        torch.cuda.synchronize()


@torch.no_grad()
def predict_cloud(model: GPNet, points: torch.Tensor, config: PredictConfig | None = None,
                  timings: dict | None = None, camera_position=None) -> Grasps:
    """Ranked grasps of a prepared cloud ``(P, 3)`` (output of :func:`prepare_cloud`);
    ``camera_position (3,)`` (m, world) enables the occlusion check (``max_occluded``; in
    its fallback the scores are discounted, see the module docstring)."""
    config = config or PredictConfig()
    gripper = as_gripper(config.gripper)  # its pads and palm (collision, occlusion) and its opening
    max_width = gripper.max_opening if config.max_width is None else config.max_width
    timings = {} if timings is None else timings
    model.eval()
    dev = next(model.parameters()).device
    x = points.to(dev)
    mc = model.config
    t0 = time.perf_counter()
    features = model.point_features(x)
    _sync(dev)
    t1 = time.perf_counter()
    anchors = model.anchors(x)
    pi, ai = proposal_pairs(x, anchors, torch.arange(x.shape[0], device=dev), mc.pair_radius)
    if pi.shape[0] > config.max_proposals:
        g = torch.Generator().manual_seed(config.seed)
        pick = torch.sort(torch.randperm(pi.shape[0], generator=g)[:config.max_proposals]).values.to(dev)
        pi, ai = pi[pick], ai[pick]
    timings["num_proposals"] = int(pi.shape[0])
    candidates = model.candidates(x)
    logits, offsets, cos = model.score_proposals(x, features, pi, anchors[ai], candidates=candidates)
    _sync(dev)
    t2 = time.perf_counter()
    keep = torch.sigmoid(logits) > config.antipodal_threshold if config.antipodal_threshold > 0 else \
        torch.ones_like(logits, dtype=torch.bool)
    pi, centre, cos = pi[keep], model.decode_centres(anchors[ai[keep]], offsets[keep]), cos[keep]
    timings["num_antipodal"] = int(pi.shape[0])
    p = x[pi]
    inward = None
    # what only the cone's tolerance admits is snapped whatever axis_snap_deg says
    cone = 0.0 < config.friction_cone_deg < 90.0
    tolerance = config.friction_cone_tolerance if cone else 0.0
    radius = config.normal_radius if cone else 0.0   # it picks among normals by the cone
    if (config.axis_snap_deg > 0 or tolerance > 0 or radius > 0) and pi.shape[0]:
        inward = cone_inward_normals(x, pi, centre, config.friction_cone_deg, tolerance, radius,
                                     camera_position=camera_position)
        if config.axis_snap_deg > 0:
            centre = snap_to_normal(p, centre, inward, config.axis_snap_deg)
        if tolerance > 0:
            centre = snap_admitted_by_tolerance(p, centre, inward, config.friction_cone_deg, tolerance)
    width = 2.0 * (centre - p).norm(dim=-1)
    ok = (width < max_width) & (width > 1e-4)
    if config.friction_cone_deg > 0 and bool(ok.any()):
        ok &= inside_friction_cone(x, pi, centre, config.friction_cone_deg, camera_position=camera_position,
                                   tolerance=config.friction_cone_tolerance, inward=inward)
    pi, centre, cos, p = pi[ok], centre[ok], cos[ok], p[ok]
    timings["num_in_friction_cone"] = int(pi.shape[0])
    if config.pitch_samples:
        # bin centres of K equal bins in cos θ: never exactly ±1 (a horizontal approach,
        # where the canonical twin's pitch is at the ±π seam)
        k = config.pitch_samples
        grid = (torch.arange(k, device=dev, dtype=cos.dtype) * 2.0 + 1.0) / k - 1.0
        cos = torch.cat([cos[:, None], grid.expand(cos.shape[0], -1)], 1)   # (Q, K + 1), the regressed first
    # each pair's neighbourhood is pooled once for all its pitches; scores pair after pair
    score = torch.sigmoid(model.score_grasps(x, features, pi, centre, cos, candidates=candidates))
    if config.pitch_samples:
        k = config.pitch_samples + 1
        cos, pi, centre, p = cos.reshape(-1), pi.repeat_interleave(k), centre.repeat_interleave(k, 0), p.repeat_interleave(k, 0)
    good = score >= config.score_threshold
    _sync(dev)
    grasps = decode_grasps(p[good].double().cpu().numpy(), centre[good].double().cpu().numpy(),
                           cos[good].double().cpu().numpy(), score[good].double().cpu().numpy()).sorted_by_score()
    t3 = time.perf_counter()
    timings["num_scored"] = int(pi.shape[0])
    timings["num_above_threshold"] = len(grasps)
    grasps = filter_grasps(grasps, x.double().cpu().numpy(), config, gripper, camera_position, timings)
    if config.max_grasps:
        grasps = grasps[:config.max_grasps]
    timings.update(backbone=t1 - t0, proposals=t2 - t1, scoring=t3 - t2)
    return grasps


def filter_grasps(grasps: Grasps, cloud: np.ndarray, config: PredictConfig | None = None, gripper=None,
                  camera_position=None, timings: dict | None = None) -> Grasps:
    """The checks after scoring, in inference's order: collision with the observed cloud
    (``collision_check``), the view's shadow (``max_occluded``, when ``camera_position`` is
    known) and NMS; the survivors best first.

    With NMS on, the checks run lazily, best first in chunks: a grasp that a better grasp
    already kept suppresses is never checked, since NMS would drop it whatever the checks
    said. The result is the same as checking every grasp first (tested); the counts
    ``num_collision_free`` and ``num_unoccluded`` then cover the ``num_checked`` grasps
    actually checked.

    Args:
        grasps: scored grasps (m, the cloud's frame).
        cloud: ``(P, 3)`` float64 observed points (m, the same frame).
        config: :class:`PredictConfig` (its collision, occlusion and NMS fields).
        gripper: a gripper spec or name (default: ``config.gripper``).
        camera_position: ``(3,)`` camera position (m), or None (no occlusion check).
        timings: filled with the counts after each check and their seconds when given.
    """
    config = config or PredictConfig()
    gripper = as_gripper(config.gripper if gripper is None else gripper)
    timings = {} if timings is None else timings
    occlusion = config.max_occluded < 1.0 and camera_position is not None
    if config.nms and (config.collision_check or occlusion) and len(grasps):
        return _filter_lazily(grasps, cloud, config, gripper, camera_position, occlusion, timings)
    return _filter_eagerly(grasps, cloud, config, gripper, camera_position, occlusion, timings)


def _collision_free(grasps: Grasps, cloud, config: PredictConfig, gripper) -> np.ndarray:
    from gpnet.grasp.collision import collision_free

    return collision_free(grasps, gripper, cloud, approach=config.approach_distance,
                          table_clearance=config.table_clearance)


def _hidden(grasps: Grasps, cloud, gripper, camera_position) -> np.ndarray:
    """``(N,)`` the most occluded share of a finger pad or the palm of each grasp."""
    from gpnet.grasp.occlusion import occluded_fraction

    return occluded_fraction(grasps, gripper, cloud, camera_position).max(axis=1)


def _occlusion_fallback(free: Grasps, hidden: np.ndarray) -> Grasps:
    """Nothing the view could check: the best guesses, discounted by how hidden they are."""
    return free.replace(scores=free.scores * (1.0 - hidden)).sorted_by_score()


def _filter_eagerly(grasps, cloud, config, gripper, camera_position, occlusion, timings) -> Grasps:
    """Every check on every grasp, then NMS: the definition :func:`_filter_lazily` follows."""
    t0 = time.perf_counter()
    timings["num_checked"] = len(grasps)
    if config.collision_check and len(grasps):
        grasps = grasps[np.nonzero(_collision_free(grasps, cloud, config, gripper))[0]]
    timings["num_collision_free"] = len(grasps)
    t1 = time.perf_counter()
    if occlusion and len(grasps):
        hidden = _hidden(grasps, cloud, gripper, camera_position)
        checkable = np.nonzero(hidden <= config.max_occluded)[0]
        timings["num_occlusion_fallback"] = int(len(checkable) == 0)
        grasps = grasps[checkable] if len(checkable) else _occlusion_fallback(grasps, hidden)
        timings["num_unoccluded"] = len(grasps)
    t2 = time.perf_counter()
    if config.nms and len(grasps):
        grasps = grasps[nms(grasps, config.nms_distance, math.radians(config.nms_angle_deg))]
    timings["num_after_nms"] = len(grasps)
    timings.update(collision=t1 - t0, occlusion=t2 - t1, nms=time.perf_counter() - t2)
    return grasps


def _filter_lazily(grasps, cloud, config, gripper, camera_position, occlusion, timings, chunk: int = 64) -> Grasps:
    """:func:`_filter_eagerly` with NMS on, checking only grasps no kept grasp suppresses.

    Greedy NMS keeps a grasp iff it passes the checks and no better kept grasp is within
    ``nms_distance`` AND ``nms_angle_deg`` of it, so walking the grasps best first (NMS's own
    order), dropping those a kept grasp suppresses before checking the rest, keeps the same
    grasps. If none passes both checks, nothing was kept and so every grasp was checked: the
    occlusion fallback then gets exactly the inputs it gets in the eager order.
    """
    angle = math.radians(config.nms_angle_deg)
    keys = np.where(np.isnan(grasps.scores), -np.inf, grasps.scores)
    order = np.argsort(-keys, kind="stable")                    # nms()'s order
    kept: list[int] = []
    free_all = np.zeros(len(grasps), dtype=bool)
    hidden_all = np.full(len(grasps), np.nan)
    checked = n_free = n_unoccluded = 0
    seconds = dict.fromkeys(("collision", "occlusion", "nms"), 0.0)

    def suppressed(candidates: np.ndarray) -> np.ndarray:     # by any grasp kept so far
        out = np.zeros(len(candidates), dtype=bool)
        for k in kept:
            out |= _suppressed(grasps.centres[k], grasps.rotations[k], grasps.centres[candidates],
                               grasps.rotations[candidates], config.nms_distance, angle)
        return out

    for start in range(0, len(order), chunk):
        t0 = time.perf_counter()
        block = order[start:start + chunk]
        block = block[~suppressed(block)]
        checked += len(block)
        t1 = time.perf_counter()
        if config.collision_check and len(block):
            free = _collision_free(grasps[block], cloud, config, gripper)
            block = block[free]
        free_all[block] = True
        n_free += len(block)
        t2 = time.perf_counter()
        if occlusion and len(block):
            hidden = _hidden(grasps[block], cloud, gripper, camera_position)
            hidden_all[block] = hidden
            block = block[hidden <= config.max_occluded]
            n_unoccluded += len(block)
        t3 = time.perf_counter()
        # no earlier kept grasp suppresses these (checked above, nothing kept since): NMS among
        # themselves, in the same order, finishes the block
        if len(block):
            kept.extend(block[nms(grasps[block], config.nms_distance, angle)].tolist())
        seconds["nms"] += (t1 - t0) + (time.perf_counter() - t3)
        seconds["collision"] += t2 - t1
        seconds["occlusion"] += t3 - t2
    timings.update(num_checked=checked, num_collision_free=n_free)
    if occlusion and n_free:    # (the eager order records these only when the shadow check ran)
        timings["num_unoccluded"] = n_unoccluded
        timings["num_occlusion_fallback"] = int(not kept)
    if not kept and occlusion and n_free:
        t = time.perf_counter()
        free = np.nonzero(free_all)[0]       # every grasp was checked: none was kept to suppress it
        out = _occlusion_fallback(grasps[free], hidden_all[free])
        out = out[nms(out, config.nms_distance, angle)]
        timings["num_unoccluded"] = n_free
        seconds["nms"] += time.perf_counter() - t
    else:
        out = grasps[np.asarray(kept, dtype=np.int64)]
    timings["num_after_nms"] = len(out)
    timings.update(seconds)
    return out


def predict(points=None, *, depth=None, intrinsics=None, camera_pose=None, cloud=None, checkpoint=None,
            model: GPNet | None = None, config: PredictConfig | None = None, device: str = "cpu",
            timings: dict | None = None, camera_position=None) -> Grasps:
    """Ranked grasps for one view (see the module docstring).

    Args:
        points: ``(P, 3)`` object cloud, m, world frame; or ``depth`` + ``intrinsics`` +
            ``camera_pose``; or ``cloud``: a point-cloud file.
        checkpoint: checkpoint file (default: the shipped one); or pass ``model``.
        config: thresholds and NMS settings (:class:`PredictConfig`).
        camera_position: ``(3,)`` position (m, world) of the camera that took ``points`` or
            ``cloud``, for the occlusion check (a ``depth`` input brings its own).
        timings: filled with each stage's seconds and some counts when given.
    Returns:
        :class:`gpnet.grasp.Grasps`, best first.
    """
    given = [name for name, v in (("points", points), ("depth", depth), ("cloud", cloud)) if v is not None]
    if len(given) != 1:
        raise InputError(f"predict: pass exactly one of points, depth or cloud (got {', '.join(given) or 'none'})")
    if depth is not None:
        if intrinsics is None or camera_pose is None:
            raise InputError("predict: depth needs intrinsics and camera_pose")
        points = points_from_depth(depth, intrinsics, camera_pose)
        if camera_position is None:
            camera_position = np.asarray(camera_pose, dtype=np.float64)[:3, 3]
    elif cloud is not None:
        points = read_cloud(cloud)
    config = config or PredictConfig()
    if camera_position is not None:
        camera_position = np.asarray(camera_position, dtype=np.float64).reshape(-1)
        if camera_position.shape != (3,) or not np.isfinite(camera_position).all():
            raise InputError(f"predict: camera_position must be a finite (x, y, z), got shape {camera_position.shape}")
    model = model if model is not None else load_model(checkpoint, device)
    x = prepare_cloud(points, model.config, seed=config.seed)
    return predict_cloud(model, x, config, timings, camera_position)
