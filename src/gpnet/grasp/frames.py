"""Pure, batched array functions for the grasp frame convention of :mod:`gpnet.grasp`.

All functions take and return float64 arrays; ``N`` is the batch size.  Rotations are
``(N, 3, 3)`` with columns X, Y, Z of the gripper in the world frame.
"""

from __future__ import annotations

import enum

import numpy as np

from gpnet.errors import InputError

#: Distance (m) along +Z from the contact midpoint to GPNet's simulator centre.
SIMULATOR_CENTRE_OFFSET = 0.015

_UP = np.array([0.0, 0.0, 1.0])
_EPS = 1e-12


class CentreConvention(str, enum.Enum):
    """Where a pose's origin sits along the gripper's Z axis (see :mod:`gpnet.grasp`)."""

    MIDPOINT = "midpoint"
    SIMULATOR = "simulator"


def _as_batch(array, last_shape: tuple[int, ...], name: str) -> np.ndarray:
    arr = np.asarray(array, dtype=np.float64)
    if arr.shape[-len(last_shape):] != last_shape:
        raise InputError(f"{name}: expected shape (N, {', '.join(map(str, last_shape))}), got {arr.shape}")
    return arr


def _normalise(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(norm, _EPS), norm[..., 0]


def closing_axes(c1, c2) -> tuple[np.ndarray, np.ndarray]:
    """Canonical closing axes and widths of contact pairs.

    Args:
        c1, c2: ``(N, 3)`` contact points (m, world frame).
    Returns:
        ``X`` ``(N, 3)`` unit vectors from c1 to c2, flipped so that ``X_z >= 0`` (ties:
        ``X_y >= 0``, then ``X_x >= 0``), and widths ``(N,)`` (m).
    """
    c1 = _as_batch(c1, (3,), "c1")
    c2 = _as_batch(c2, (3,), "c2")
    x, width = _normalise(c2 - c1)
    return _canonical_axis(x), width


def _canonical_axis(x: np.ndarray) -> np.ndarray:
    return x * np.where(_axis_needs_flip(x), -1.0, 1.0)[..., None]


def _axis_needs_flip(x: np.ndarray, tol: float = 1e-12) -> np.ndarray:
    """True where X must be negated to reach the canonical half-space."""
    xz, xy, xx = x[..., 2], x[..., 1], x[..., 0]
    return (xz < -tol) | ((np.abs(xz) <= tol) & ((xy < -tol) | ((np.abs(xy) <= tol) & (xx < 0))))


def pitch_basis(x_axes, up=_UP) -> tuple[np.ndarray, np.ndarray]:
    """The basis ``(T_y, T_z)`` of the plane normal to X in which the pitch is measured.

    ``T_y = normalise(up × X)`` (fallback ``normalise(e_x × X)`` for vertical X) and
    ``T_z = X × T_y``; both ``(N, 3)``.
    """
    x = _as_batch(x_axes, (3,), "x_axes")
    up = np.broadcast_to(np.asarray(up, dtype=np.float64), x.shape)
    ty, norm = _normalise(np.cross(up, x))
    degenerate = norm < 1e-9
    if np.any(degenerate):
        ex = np.broadcast_to(np.array([1.0, 0.0, 0.0]), x.shape)
        fallback, _ = _normalise(np.cross(ex, x))
        ty = np.where(degenerate[..., None], fallback, ty)
    tz = np.cross(x, ty)
    return ty, tz


def rotations_from_axis_pitch(x_axes, pitch, up=_UP) -> np.ndarray:
    """Rotations ``(N, 3, 3)`` from closing axes ``(N, 3)`` and pitches ``(N,)`` (rad)."""
    x, _ = _normalise(_as_batch(x_axes, (3,), "x_axes"))
    pitch = np.broadcast_to(np.asarray(pitch, dtype=np.float64), x.shape[:-1])
    ty, tz = pitch_basis(x, up)
    z = np.cos(pitch)[..., None] * ty + np.sin(pitch)[..., None] * tz
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)


def rotations_from_contacts(c1, c2, pitch, up=_UP) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grasp frames of contact pairs: ``(rotations (N,3,3), midpoints (N,3), widths (N,))``."""
    c1 = _as_batch(c1, (3,), "c1")
    c2 = _as_batch(c2, (3,), "c2")
    x, width = closing_axes(c1, c2)
    return rotations_from_axis_pitch(x, pitch, up), 0.5 * (c1 + c2), width


def pitch_from_rotations(rotations, up=_UP) -> np.ndarray:
    """Pitch ``(N,)`` in ``(−π, π]`` of canonical rotations (``[0, π]`` from above)."""
    rot = _as_batch(rotations, (3, 3), "rotations")
    ty, tz = pitch_basis(rot[..., :, 0], up)
    z = rot[..., :, 2]
    return np.arctan2(np.sum(z * tz, axis=-1), np.sum(z * ty, axis=-1))


def canonical_rotations(rotations) -> np.ndarray:
    """The symmetric twin (180° about Z) with ``X_z >= 0``; idempotent."""
    rot = _as_batch(rotations, (3, 3), "rotations").copy()
    flip = _axis_needs_flip(rot[..., :, 0])
    rot[flip, :, 0] *= -1.0
    rot[flip, :, 1] *= -1.0
    return rot


def quaternion_to_matrix(quaternions) -> np.ndarray:
    """Rotations ``(N, 3, 3)`` from quaternions ``(N, 4)`` ``(w, x, y, z)`` (normalised here)."""
    q = _as_batch(quaternions, (4,), "quaternions")
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(~np.isfinite(norm)) or np.any(norm < 1e-9):
        raise InputError("quaternions: zero or non-finite quaternion")
    w, x, y, z = np.moveaxis(q / norm, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def matrix_to_quaternion(rotations) -> np.ndarray:
    """Quaternions ``(N, 4)`` ``(w, x, y, z)`` with ``w >= 0`` from rotations ``(N, 3, 3)``.

    Shepperd's method, vectorised: the largest of the four candidate divisors is used per
    rotation, which is numerically stable for every rotation.
    """
    r = _as_batch(rotations, (3, 3), "rotations")
    with np.errstate(divide="ignore", invalid="ignore"):
        return _shepperd(r)


def _shepperd(r: np.ndarray) -> np.ndarray:
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    trace = m00 + m11 + m22
    candidates = np.stack([trace, m00, m11, m22], axis=-1)
    choice = np.argmax(candidates, axis=-1)
    # one candidate per largest diagonal term; the chosen one has a divisor >= 1
    s = np.sqrt(np.maximum(1.0 + trace, 0.0)) * 2
    q0 = np.stack([0.25 * s, (r[..., 2, 1] - r[..., 1, 2]) / s, (r[..., 0, 2] - r[..., 2, 0]) / s,
                   (r[..., 1, 0] - r[..., 0, 1]) / s], -1)
    s1 = np.sqrt(np.maximum(1.0 + m00 - m11 - m22, 0.0)) * 2
    q1 = np.stack([(r[..., 2, 1] - r[..., 1, 2]) / s1, 0.25 * s1, (r[..., 0, 1] + r[..., 1, 0]) / s1,
                   (r[..., 0, 2] + r[..., 2, 0]) / s1], -1)
    s2 = np.sqrt(np.maximum(1.0 + m11 - m00 - m22, 0.0)) * 2
    q2 = np.stack([(r[..., 0, 2] - r[..., 2, 0]) / s2, (r[..., 0, 1] + r[..., 1, 0]) / s2, 0.25 * s2,
                   (r[..., 1, 2] + r[..., 2, 1]) / s2], -1)
    s3 = np.sqrt(np.maximum(1.0 + m22 - m00 - m11, 0.0)) * 2
    q3 = np.stack([(r[..., 1, 0] - r[..., 0, 1]) / s3, (r[..., 0, 2] + r[..., 2, 0]) / s3,
                   (r[..., 1, 2] + r[..., 2, 1]) / s3, 0.25 * s3], -1)
    q = np.select([choice[..., None] == k for k in range(4)], [q0, q1, q2, q3])
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return q * np.where(q[..., :1] < 0, -1.0, 1.0)


def matrices_from_poses(centres, rotations) -> np.ndarray:
    """Homogeneous ``(N, 4, 4)`` world ← gripper from centres ``(N, 3)`` and rotations."""
    c = _as_batch(centres, (3,), "centres")
    r = _as_batch(rotations, (3, 3), "rotations")
    out = np.zeros(r.shape[:-2] + (4, 4))
    out[..., :3, :3] = r
    out[..., :3, 3] = c
    out[..., 3, 3] = 1.0
    return out


def invert_transform(transform) -> np.ndarray:
    """Inverse of rigid ``(..., 4, 4)`` transforms (transpose the rotation); the one rigid
    inversion of the package (cameras, simulator poses)."""
    t = np.asarray(transform, dtype=np.float64)
    out = np.zeros_like(t)
    rot_t = np.swapaxes(t[..., :3, :3], -1, -2)
    out[..., :3, :3] = rot_t
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", rot_t, t[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def poses_from_matrices(matrices) -> tuple[np.ndarray, np.ndarray]:
    """Split ``(N, 4, 4)`` homogeneous transforms into centres ``(N, 3)`` and rotations."""
    m = _as_batch(matrices, (4, 4), "matrices")
    return m[..., :3, 3].copy(), m[..., :3, :3].copy()


def convert_centres(centres, rotations, source: CentreConvention | str, target: CentreConvention | str,
                    offset: float = SIMULATOR_CENTRE_OFFSET) -> np.ndarray:
    """Move pose origins ``(N, 3)`` between the two centre conventions along each Z axis."""
    source, target = CentreConvention(source), CentreConvention(target)
    c = _as_batch(centres, (3,), "centres")
    if source == target:
        return c.copy()
    z = _as_batch(rotations, (3, 3), "rotations")[..., :, 2]
    sign = 1.0 if target == CentreConvention.SIMULATOR else -1.0
    return c + sign * offset * z


def rotation_distance(ra, rb, symmetric: bool = True) -> np.ndarray:
    """Angle (rad) between paired rotations ``(N, 3, 3)``; with ``symmetric`` the minimum
    over the gripper's 180° twin about Z."""
    ra = _as_batch(ra, (3, 3), "ra")
    rb = _as_batch(rb, (3, 3), "rb")
    # trace(Ra^T Rb) = sum of elementwise products
    trace = np.einsum("...ij,...ij->...", ra, rb)
    if symmetric:
        # Rb·Rz(π) negates Rb's X and Y columns; its trace with Ra is that below.
        twin = -trace + 2.0 * np.einsum("...i,...i->...", ra[..., :, 2], rb[..., :, 2])
        trace = np.maximum(trace, twin)
    return np.arccos(np.clip((trace - 1.0) / 2.0, -1.0, 1.0))


def pairwise_rotation_distance(ra, rb, symmetric: bool = True) -> np.ndarray:
    """All-pairs angles ``(N, M)`` (rad) between rotations ``(N,3,3)`` and ``(M,3,3)``."""
    ra = _as_batch(ra, (3, 3), "ra").reshape(-1, 9)
    rb = _as_batch(rb, (3, 3), "rb")
    trace = ra @ rb.reshape(-1, 9).T
    if symmetric:
        za = ra.reshape(-1, 3, 3)[:, :, 2]
        twin = -trace + 2.0 * (za @ rb[:, :, 2].T)
        trace = np.maximum(trace, twin)
    return np.arccos(np.clip((trace - 1.0) / 2.0, -1.0, 1.0))


def centre_distance(ca, cb) -> np.ndarray:
    """Euclidean distance ``(N,)`` (m) between paired centres ``(N, 3)``."""
    return np.linalg.norm(_as_batch(ca, (3,), "ca") - _as_batch(cb, (3,), "cb"), axis=-1)


def pairwise_centre_distance(ca, cb) -> np.ndarray:
    """All-pairs distances ``(N, M)`` (m) between centres ``(N, 3)`` and ``(M, 3)``."""
    ca = _as_batch(ca, (3,), "ca")
    cb = _as_batch(cb, (3,), "cb")
    sq = (ca * ca).sum(-1)[:, None] + (cb * cb).sum(-1)[None, :] - 2.0 * ca @ cb.T
    return np.sqrt(np.maximum(sq, 0.0))
