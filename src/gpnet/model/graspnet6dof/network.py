"""The 6-DOF-GraspNet-style networks (Mousavian et al., ICCV 2019) in pure PyTorch.

Two networks in one module, :class:`GraspNet6Dof`, sharing nothing but the input:

* a **conditional VAE** over grasp poses given the observed cloud: the encoder maps
  (cloud, grasp) to the mean and log-variance of a ``latent_dim``-dimensional Gaussian
  (2, as the paper), the decoder maps (cloud, z) back to a grasp pose;
* an **evaluator** that scores (cloud, grasp) with a success logit, from the object's
  points around the gripper's points at the grasp pose.

Frames and units.  Input clouds are one view's object points in the world frame (m, +Z up,
table at z = 0; :func:`prepare_cloud` drops table points and resamples to ``num_points``).
Each network centres the cloud at its centroid and divides by ``scale`` (m): the
*normalised* frame, in which the PointNet++ radii are given.  Grasp poses are the
:mod:`gpnet.grasp` convention: MIDPOINT centres ``(N, 3)`` (m, world) and rotations
``(N, 3, 3)`` world ← gripper with columns X (closing), Y = Z × X, Z (fingertips to palm;
the approach is −Z).  A pose and its 180° twin about Z are the same grasp: the VAE loss takes
the nearer of the two, and the encoder's and the evaluator's inputs are the same for both
(:func:`twin_invariant_pose`; the evaluator reads each finger in its own mirrored frame and
combines the two fingers symmetrically), so neither has a seam where the canonical twin
(``X_z >= 0``) would switch.

Rotation representation: the decoder outputs 6 numbers, the raw X and Z columns, made a
rotation by Gram–Schmidt (:func:`rotation_from_6d`; Zhou et al., CVPR 2019: continuous,
unlike a quaternion).  The gripper's **control points** (:func:`control_points`: its two
fingertips, the middles and bases of its two pads, the palm's bottom and centre, from the
gripper's geometry) are where poses are compared (the VAE's L1 loss) and where the evaluator
looks.

Where this differs from the paper, and why (both for CPU cost at 10,000 grasps per view):

* The paper concatenates the grasp (encoder) or z (decoder) to every point's features
  before its PointNet++; here the cloud's PointNet++ feature is computed once per view and
  the grasp or z joins it after the global pooling (late fusion), so 10,000 latents cost one
  MLP pass instead of 10,000 PointNet++ passes.
* The paper's evaluator runs PointNet++ over the object cloud merged with the gripper's
  points (a binary feature tells them apart), once per grasp.  Here the object's first
  set-abstraction level (centres and features) is computed once per view and each grasp
  adds one set-abstraction step centred on its gripper points: each gripper point groups
  the object centres within ``gripper_radius`` (their offsets in the gripper's frame and
  their features), an MLP and a max pool give its feature (zero where no object point is
  near: free space), and a head reads every gripper point's feature together with the
  object's global feature, each gripper point's height above the table and the approach
  direction.  The object/gripper distinction is structural instead of a binary feature.
  A left-finger point's offsets are mirrored (x, y → −x, −y) so that both fingers see
  their surroundings in the same outward/inward frame, the two fingers' features are
  combined by an elementwise max and min, and the palm points read offsets through
  ``(x², y², xy, z)``: the score is the same for a grasp and its 180° twin.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from torch import nn

from gpnet.config import StageConfig, deep_tuples, require, require_positive
from gpnet.errors import InputError
from gpnet.gripper import DEFAULT_GRIPPER, as_gripper
from gpnet.model.backbone import SetAbstractionMSG, shared_mlp
from gpnet.model.ops import ball_query

#: The value of a checkpoint's ``model_kind`` for this network (:mod:`gpnet.model.checkpoint`).
MODEL_KIND = "graspnet6dof"
#: Reorders :func:`control_points` into those of the gripper's 180° twin about Z.
TWIN_PERMUTATION = (1, 0, 3, 2, 5, 4, 6, 7)


@dataclasses.dataclass(frozen=True)
class GraspNet6DofConfig(StageConfig):
    """Architecture and input geometry (lengths in metres unless they say *normalised*:
    divided by ``scale``)."""

    # input (world frame)
    table_height: float = 0.002     # points at or below are the table
    num_points: int = 1024          # clouds are resampled (seeded) to this many points
    min_points: int = 32            # fewer points above the table: no grasps
    scale: float = 0.1              # normalised = (world − cloud centroid) / scale
    # object PointNet++ (normalised units): two MSG set-abstraction levels, then group-all
    sa_npoints: tuple[int, int] = (256, 64)
    sa_radii: tuple[tuple[float, float], tuple[float, float]] = ((0.1, 0.2), (0.2, 0.4))
    sa_nsamples: tuple[int, int] = (16, 32)
    sa_mlps: tuple = (((32, 32, 64), (32, 32, 64)), ((64, 64, 128), (64, 64, 128)))
    global_mlp: tuple[int, ...] = (256, 256)
    # conditional VAE
    latent_dim: int = 2
    vae_hidden: tuple[int, ...] = (256, 256)
    # evaluator
    local_dim: int = 32             # first-level object features are projected to this
    gripper_radius: float = 0.3     # normalised: object centres a gripper point groups
    gripper_nsample: int = 8
    gripper_mlp: tuple[int, ...] = (64,)
    eval_hidden: tuple[int, ...] = (128, 64)
    gripper: str = DEFAULT_GRIPPER  # the gripper whose control points are used (a bundled name or a folder)

    def validate(self) -> None:
        owner = "GraspNet6DofConfig"
        require_positive(owner, scale=self.scale, gripper_radius=self.gripper_radius)
        require(isinstance(self.table_height, (int, float)) and self.table_height >= 0, owner,
                "table_height must be >= 0")
        for name in ("num_points", "min_points", "latent_dim", "local_dim", "gripper_nsample"):
            v = getattr(self, name)
            require(isinstance(v, int) and not isinstance(v, bool) and v > 0, owner, f"{name} must be a positive int")
        require(len(self.sa_npoints) == 2 and len(self.sa_radii) == 2 and len(self.sa_mlps) == 2, owner,
                "sa_npoints, sa_radii and sa_mlps must have two levels")
        require(self.num_points >= self.sa_npoints[0] >= self.sa_npoints[1] >= 1, owner,
                "need num_points >= sa_npoints[0] >= sa_npoints[1] >= 1")
        require(self.min_points <= self.num_points, owner, "min_points must be <= num_points")
        for level, (radii, mlps) in enumerate(zip(self.sa_radii, self.sa_mlps)):
            require(len(radii) == len(self.sa_nsamples) == len(mlps), owner,
                    f"level {level}: one radius, nsample and MLP per scale")
        for name in ("global_mlp", "vae_hidden", "gripper_mlp", "eval_hidden"):
            v = getattr(self, name)
            require(len(v) >= 1 and all(isinstance(w, int) and w > 0 for w in v), owner,
                    f"{name} must be one or more positive ints")

    @classmethod
    def from_dict(cls, data):
        """As :meth:`StageConfig.from_dict`, with nested lists (from JSON) turned into tuples."""
        return super().from_dict(deep_tuples(data))

    @classmethod
    def tiny(cls, **changes) -> "GraspNet6DofConfig":
        """A very small network for tests and smoke runs."""
        base = dict(num_points=256, sa_npoints=(64, 16), sa_mlps=(((16,), (16,)), ((32,), (32,))),
                    global_mlp=(64,), vae_hidden=(128, 128), local_dim=16, gripper_mlp=(16,), eval_hidden=(32,))
        base.update(changes)
        return cls(**base)


# ---------------------------------------------------------------------------- geometry
def control_points(gripper=None) -> np.ndarray:
    """The gripper's 8 control points ``(8, 3)`` float64 in its own frame (MIDPOINT origin,
    m): left and right fingertips, pad middles, pad bases (at the inner faces of the fully
    open fingers, ``x = ∓max_opening/2``), then the palm's bottom centre and its centre.
    ``gripper``: a :class:`gpnet.gripper.GripperSpec`, a bundled name or a folder
    (:func:`gpnet.gripper.as_gripper`; None: the default gripper).  The 180° twin about Z
    permutes them by :data:`TWIN_PERMUTATION`."""
    spec = as_gripper(gripper)
    h = spec.max_opening / 2.0
    pad_half = spec.pad_size[2] / 2.0
    mid = spec.centre_offset                          # the pads' mid-height, above the contact midpoint
    tip, base = mid - pad_half, mid + pad_half
    palm = spec.centre_offset + spec.palm_centre_z   # the palm box's centre
    palm_bottom = palm - spec.palm_size[2] / 2.0
    return np.array([[-h, 0, tip], [h, 0, tip], [-h, 0, mid], [h, 0, mid], [-h, 0, base], [h, 0, base],
                     [0, 0, palm_bottom], [0, 0, palm]], dtype=np.float64)


def rotation_from_6d(r6: torch.Tensor) -> torch.Tensor:
    """Rotations ``(..., 3, 3)`` from raw ``(..., 6)`` = (X direction, Z direction) by
    Gram–Schmidt: X = normalise(a), Z = normalise(b − (b·X) X), Y = Z × X."""
    a, b = r6[..., :3], r6[..., 3:]
    x = nn.functional.normalize(a, dim=-1, eps=1e-8)
    z = nn.functional.normalize(b - (b * x).sum(-1, keepdim=True) * x, dim=-1, eps=1e-8)
    y = torch.cross(z, x, dim=-1)
    return torch.stack([x, y, z], dim=-1)


def rotation_to_6d(rotations: torch.Tensor) -> torch.Tensor:
    """``(..., 6)``: the X and Z columns of rotations ``(..., 3, 3)`` (inverse of :func:`rotation_from_6d`)."""
    return torch.cat([rotations[..., :, 0], rotations[..., :, 2]], dim=-1)


def twin_invariant_pose(rotations: torch.Tensor) -> torch.Tensor:
    """``(..., 9)``: a rotation's Z column and the six distinct products of its X column with
    itself (``xx, yy, zz, xy, xz, yz``): the same for a rotation and its 180° twin about Z
    (which negates X and Y), and continuous."""
    x, z = rotations[..., :, 0], rotations[..., :, 2]
    products = torch.stack([x[..., 0] * x[..., 0], x[..., 1] * x[..., 1], x[..., 2] * x[..., 2],
                            x[..., 0] * x[..., 1], x[..., 0] * x[..., 2], x[..., 1] * x[..., 2]], -1)
    return torch.cat([z, products], -1)


def canonical(rotations: torch.Tensor) -> torch.Tensor:
    """The 180° twin about Z with ``X_z >= 0`` of rotations ``(..., 3, 3)`` (differentiable:
    a sign flip of the X and Y columns where ``X_z < 0``)."""
    flip = rotations[..., 2, 0] < 0
    sign = torch.where(flip[..., None], rotations.new_tensor([-1.0, -1.0, 1.0]), rotations.new_ones(3))
    return rotations * sign[..., None, :]


def axis_angle_to_matrix(v: torch.Tensor) -> torch.Tensor:
    """Rotations ``(..., 3, 3)`` of rotation vectors ``(..., 3)`` (axis × angle, rad; Rodrigues),
    differentiable at 0."""
    theta2 = (v * v).sum(-1, keepdim=True)[..., None]                        # (..., 1, 1)
    small = theta2 < 1e-8
    theta = torch.sqrt(torch.where(small, torch.ones_like(theta2), theta2))
    a = torch.where(small, 1.0 - theta2 / 6.0, torch.sin(theta) / theta)
    b = torch.where(small, 0.5 - theta2 / 24.0, (1.0 - torch.cos(theta)) / (theta * theta))
    zero = torch.zeros_like(v[..., 0])
    k = torch.stack([torch.stack([zero, -v[..., 2], v[..., 1]], -1),
                     torch.stack([v[..., 2], zero, -v[..., 0]], -1),
                     torch.stack([-v[..., 1], v[..., 0], zero], -1)], -2)
    eye = torch.eye(3, dtype=v.dtype, device=v.device).expand(k.shape)
    return eye + a * k + b * (k @ k)


def nearest_rotations(rotations: np.ndarray) -> np.ndarray:
    """The nearest proper rotations ``(N, 3, 3)`` float64 (SVD) of nearly orthonormal
    matrices ``(N, 3, 3)`` (e.g. float32 network outputs after refinement steps)."""
    r = np.asarray(rotations, dtype=np.float64)
    if not len(r):
        return r.reshape(0, 3, 3)
    u, _, vt = np.linalg.svd(r)
    flip = np.linalg.det(u @ vt) < 0
    u[flip, :, -1] *= -1.0
    return u @ vt


def prepare_cloud(points, config: GraspNet6DofConfig, seed: int = 0) -> torch.Tensor | None:
    """One view's object cloud for the networks: ``(num_points, 3)`` float32 (m, world).

    Drops points at or below ``table_height``, then draws ``num_points`` of the rest (seeded;
    without replacement when there are enough, otherwise every point once and the rest
    repeated).  Returns None when fewer than ``min_points`` remain (no grasps from such a
    view).  Raises :class:`InputError` for a wrong shape or non-finite points.
    """
    arr = points.detach().cpu().numpy() if isinstance(points, torch.Tensor) else np.asarray(points)
    if arr.ndim != 2 or arr.shape[-1] != 3:
        raise InputError(f"point cloud: expected shape (P, 3), got {arr.shape}")
    arr = arr.astype(np.float64)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"point cloud has {int((~np.isfinite(arr).all(1)).sum())} non-finite (NaN/inf) point(s)")
    arr = arr[arr[:, 2] > config.table_height]
    if arr.shape[0] < config.min_points:
        return None
    rng = np.random.default_rng(seed)
    n = config.num_points
    if arr.shape[0] >= n:
        pick = np.sort(rng.choice(arr.shape[0], n, replace=False))
    else:
        pick = np.concatenate([np.arange(arr.shape[0]), rng.choice(arr.shape[0], n - arr.shape[0])])
    return torch.from_numpy(arr[pick].astype(np.float32))


# ---------------------------------------------------------------------------- modules
@dataclasses.dataclass(frozen=True, eq=False)
class CloudContext:
    """What the networks need of one view, computed once (:meth:`GraspNet6Dof.context`).

    Attributes:
        centroid: ``(3,)`` the cloud's centroid (m, world).
        vae_global: ``(Cg,)`` the VAE's global cloud feature.
        eval_xyz: ``(M, 3)`` the evaluator's first-level centres (normalised).
        eval_local: ``(M, H)`` their features' share of the gripper-point MLP's first layer
            (``H = gripper_mlp[0]``; that layer is linear in the features, so this part is
            computed once per view instead of once per grasp and neighbour).
        eval_global: ``(Cg,)`` the evaluator's global cloud feature.
    """

    centroid: torch.Tensor
    vae_global: torch.Tensor
    eval_xyz: torch.Tensor
    eval_local: torch.Tensor
    eval_global: torch.Tensor

    def detach(self) -> "CloudContext":
        return CloudContext(*(t.detach() for t in dataclasses.astuple(self)))


class CloudEncoder(nn.Module):
    """PointNet++ over one normalised cloud: two MSG set-abstraction levels (FPS, ball
    query, MLP, max) and a group-all level; returns the first level's centres ``(B, M, 3)``
    and features ``(B, M, C1)`` and the global feature ``(B, Cg)``."""

    def __init__(self, config: GraspNet6DofConfig):
        super().__init__()
        c = config
        self.sa1 = SetAbstractionMSG(c.sa_npoints[0], c.sa_radii[0], c.sa_nsamples, 0, c.sa_mlps[0])
        self.sa2 = SetAbstractionMSG(c.sa_npoints[1], c.sa_radii[1], c.sa_nsamples, self.sa1.out_channels, c.sa_mlps[1])
        self.glob = shared_mlp((3 + self.sa2.out_channels,) + tuple(c.global_mlp))
        self.local_channels = self.sa1.out_channels
        self.out_channels = c.global_mlp[-1]

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        xyz1, f1 = self.sa1(x, None)
        xyz2, f2 = self.sa2(xyz1, f1)
        g = self.glob(torch.cat([xyz2, f2], -1)).amax(dim=1)
        return xyz1, f1, g


def _mlp_with_output(widths, out: int) -> nn.Sequential:
    return nn.Sequential(shared_mlp(tuple(widths)), nn.Linear(widths[-1], out))


class GraspNet6Dof(nn.Module):
    """The conditional VAE and the evaluator (see the module docstring)."""

    MODEL_KIND = MODEL_KIND

    def __init__(self, config: GraspNet6DofConfig | None = None):
        super().__init__()
        self.config = c = config or GraspNet6DofConfig()
        self.vae_cloud = CloudEncoder(c)
        self.eval_cloud = CloudEncoder(c)
        g = self.vae_cloud.out_channels
        self.encoder = _mlp_with_output((g + 3 + 9,) + tuple(c.vae_hidden), 2 * c.latent_dim)
        self.decoder = _mlp_with_output((g + c.latent_dim,) + tuple(c.vae_hidden), 9)
        self.local = shared_mlp((self.eval_cloud.local_channels, c.local_dim))
        # the gripper-point MLP over [offset in the gripper frame, local feature]: its first
        # layer split into the offset's part (fingers: the offset; palm: (x², y², xy, z)) and
        # the feature's, the rest as usual
        self.gripper_offset = nn.Linear(3, c.gripper_mlp[0])
        self.palm_offset = nn.Linear(4, c.gripper_mlp[0])
        self.gripper_feature = nn.Linear(c.local_dim, c.gripper_mlp[0], bias=False)
        self.gripper_mlp = shared_mlp(tuple(c.gripper_mlp)) if len(c.gripper_mlp) > 1 else nn.Identity()
        k = len(TWIN_PERMUTATION)
        self.head = _mlp_with_output((k * c.gripper_mlp[-1] + g + k + 3,) + tuple(c.eval_hidden), 1)
        self.register_buffer("control", torch.tensor(control_points(c.gripper), dtype=torch.float32), persistent=False)
        mirror = torch.ones(6, 1, 3)
        mirror[0::2, :, :2] = -1.0                                  # the left finger's points: x, y -> -x, -y
        self.register_buffer("_mirror", mirror, persistent=False)

    # ------------------------------------------------------------------ per view
    def context(self, points: torch.Tensor) -> CloudContext:
        """The :class:`CloudContext` of a prepared cloud ``(P, 3)`` (m, world; :func:`prepare_cloud`)."""
        centroid = points.mean(0)
        x = ((points - centroid) / self.config.scale)[None]
        _, _, vae_global = self.vae_cloud(x)
        xyz1, f1, eval_global = self.eval_cloud(x)
        return CloudContext(centroid, vae_global[0], xyz1[0], self.gripper_feature(self.local(f1[0])), eval_global[0])

    def _normalised(self, ctx: CloudContext, centres: torch.Tensor) -> torch.Tensor:
        return (centres - ctx.centroid) / self.config.scale

    # ------------------------------------------------------------------ CVAE
    def encode(self, ctx: CloudContext, centres: torch.Tensor, rotations: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Posterior ``mean, logvar`` ``(N, latent_dim)`` of grasps ``centres (N, 3)`` (m, world),
        ``rotations (N, 3, 3)`` on the view (the same for a grasp and its 180° twin)."""
        g = ctx.vae_global.expand(centres.shape[0], -1)
        out = self.encoder(torch.cat([g, self._normalised(ctx, centres), twin_invariant_pose(rotations)], -1))
        mean, logvar = out.chunk(2, dim=-1)
        return mean, logvar.clamp(-12.0, 8.0)

    def decode(self, ctx: CloudContext, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Grasps of latents ``z (N, latent_dim)``: ``centres (N, 3)`` (m, world) and rotations
        ``(N, 3, 3)`` (not canonicalised)."""
        out = self.decoder(torch.cat([ctx.vae_global.expand(z.shape[0], -1), z], -1))
        return ctx.centroid + self.config.scale * out[:, :3], rotation_from_6d(out[:, 3:])

    # ------------------------------------------------------------------ evaluator
    def gripper_points(self, centres: torch.Tensor, rotations: torch.Tensor) -> torch.Tensor:
        """The control points ``(N, 8, 3)`` (m, world) of grasps ``(N, 3)``, ``(N, 3, 3)``."""
        return centres[:, None, :] + torch.einsum("nij,kj->nki", rotations, self.control)

    def evaluate(self, ctx: CloudContext, centres: torch.Tensor, rotations: torch.Tensor) -> torch.Tensor:
        """Success logits ``(N,)`` of grasps ``centres (N, 3)`` (m, world), ``rotations (N, 3, 3)``
        on the view; differentiable with respect to the poses, the same for a grasp and its
        180° twin."""
        c = self.config
        n = centres.shape[0]
        rot = rotations
        world = self.gripper_points(centres, rot)                                   # (N, K, 3) m
        g = (world - ctx.centroid) / c.scale                                        # normalised
        k = g.shape[1]
        with torch.no_grad():
            idx = ball_query(ctx.eval_xyz[None], g.detach().reshape(1, n * k, 3), c.gripper_radius,
                             c.gripper_nsample)[0].reshape(n, k, c.gripper_nsample)
        s = c.gripper_nsample
        offsets = ctx.eval_xyz[idx.reshape(n, k * s)] - g.repeat_interleave(s, dim=1)      # (N, K·S, 3)
        # ball_query repeats a point's first neighbour, which lies inside the ball unless it has none
        has = (offsets.detach()[:, ::s].square().sum(-1) < c.gripper_radius ** 2)          # (N, K)
        local = (torch.bmm(offsets, rot) / c.gripper_radius).reshape(n, k, s, 3)          # gripper frame
        fingers = local[:, :6] * self._mirror                                              # left fingers mirrored
        palm = local[:, 6:]
        palm = torch.stack([palm[..., 0].square(), palm[..., 1].square(), palm[..., 0] * palm[..., 1], palm[..., 2]], -1)
        first = torch.cat([self.gripper_offset(fingers), self.palm_offset(palm)], 1) \
            + ctx.eval_local[idx].reshape(n, k, s, -1)
        h = self.gripper_mlp(torch.relu(first)).max(dim=2).values                         # (N, K, C)
        h = h * has[..., None].to(h.dtype)                                                 # 0 = free space
        height = world[..., 2] / c.scale                                                   # above the table
        left, right = [0, 2, 4], [1, 3, 5]
        h = torch.cat([torch.maximum(h[:, left], h[:, right]), torch.minimum(h[:, left], h[:, right]), h[:, 6:]], 1)
        height = torch.cat([torch.maximum(height[:, left], height[:, right]),
                            torch.minimum(height[:, left], height[:, right]), height[:, 6:]], 1)
        head_in = torch.cat([h.reshape(n, -1), ctx.eval_global.expand(n, -1), height, rot[:, :, 2]], -1)
        return self.head(head_in)[:, 0]


__all__ = ["GraspNet6Dof", "GraspNet6DofConfig", "CloudContext", "CloudEncoder", "MODEL_KIND", "TWIN_PERMUTATION",
           "axis_angle_to_matrix", "canonical", "control_points", "nearest_rotations", "prepare_cloud", "rotation_from_6d",
           "rotation_to_6d", "twin_invariant_pose"]
