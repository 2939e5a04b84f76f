"""The Ferrari–Canny ε metric of a two-contact grasp, exactly the seed's appendix C, eq. 1–3.

Model (per grasp; all arrays in one common frame, lengths in metres)
-------------------------------------------------------------------
* Contact ``i ∈ {1, 2}`` at ``c_i`` with **outward** unit normal ``n_i``.  The finger force
  lies in the L-edge friction pyramid around the inward normal, with (unnormalised) edges
  ``f_ij = −n_i + γ (cos(2πj/L) t1_i + sin(2πj/L) t2_i)``, ``j = 0..L−1``.
* Tangents (the shared reference convention): ``t1 = normalise(−n × a)`` with ``a = e_x``,
  or ``a = e_y`` where ``|n_x| >= 0.9``; ``t2 = −n × t1``.  The pyramid's rotation about the
  normal is a free choice that moves ε slightly (a few per cent).
* Wrenches ``w_ij = [f_ij, c (ρ_i × f_ij)]`` with ``ρ_i = c_i − z`` (``z``: mass centre) and
  torque scale ``c`` (1/m).  Soft finger: one extra wrench ``[0, −n_i]`` per contact, the
  torsional moment about the inward normal, unscaled as the seed writes it.
* ε is the distance from the origin to the nearest facet of the convex hull of the
  ``2(L+1)`` wrenches (``2L`` without the soft-finger wrenches), or **−1** when the origin is
  not strictly inside (no force closure).

Default torque scale
--------------------
``torque_scale=None`` uses ``c = 1 / max(|ρ_1|, |ρ_2|)`` per grasp (the reference's choice):
``cρ`` is then dimensionless with norm <= 1, so ε is unchanged by rigid motions and by
uniform scaling of contacts and mass centre, and symmetric in the two contacts.

Qhull and degenerate input
--------------------------
Each grasp is one Qhull call with option ``Q0`` (no pre-merging; about 5× faster than the
default exact merging in 6-d), through scipy's private ``_Qhull`` wrapper when it exists
(~20 % less overhead than ``scipy.spatial.ConvexHull``, which is the fallback).  The result is accepted
only if every wrench lies on the inner side of every reported facet (within 1e-9 of the
wrench scale); otherwise, or on any Qhull error, the grasp is recomputed with the robust
``Qx`` (exact pre-merge) options.  If Qhull still fails, the wrench set is flat (it spans
less than 6 dimensions, e.g. γ = 0), so its hull has no interior and ε = −1: this is exact,
not a guess, and no joggling (``QJ``) is used because joggle turns boundary cases into
spurious tiny positive ε.  The origin counts as strictly inside only if ε > 1e-10 (below,
the distance is rounding noise), so boundary cases get −1.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import ConvexHull, QhullError

try:  # scipy's private Qhull wrapper skips ConvexHull's bookkeeping (~20 % faster per call)
    from scipy.spatial._qhull import _Qhull
except ImportError:  # pragma: no cover - other scipy layouts use the public class
    _Qhull = None

from gpnet.errors import InputError

#: L, the number of friction-pyramid edges per contact (seed: 8).
DEFAULT_NUM_FACETS = 8
#: ε at or below this is treated as "origin on the boundary" (−1).
INSIDE_TOLERANCE = 1e-10
_FAST_OPTIONS = "Q0"
_ROBUST_OPTIONS = "Qx"
_FACET_CHECK_TOLERANCE = 1e-9
_OPTION_BYTES = {_FAST_OPTIONS: _FAST_OPTIONS.encode(), _ROBUST_OPTIONS: _ROBUST_OPTIONS.encode()}


# ----------------------------------------------------------------------------- inputs
def _validated(contacts, normals, friction, mass_center, torque_scale, num_facets):
    contacts = np.asarray(contacts, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    if contacts.ndim != 3 or contacts.shape[1:] != (2, 3):
        raise InputError(f"contacts: expected shape (N, 2, 3), got {contacts.shape}")
    if normals.shape != contacts.shape:
        raise InputError(f"normals: expected shape {contacts.shape}, got {normals.shape}")
    n = contacts.shape[0]
    if not (np.all(np.isfinite(contacts)) and np.all(np.isfinite(normals))):
        raise InputError("contacts and normals must be finite")
    length = np.linalg.norm(normals, axis=-1, keepdims=True)
    if np.any(length < 1e-9):
        raise InputError("normals: zero-length normal")
    normals = normals / length
    friction = np.asarray(friction, dtype=np.float64)
    if friction.ndim == 0:
        friction = np.full(n, float(friction))
    if friction.shape != (n,):
        raise InputError(f"friction: expected a scalar or shape ({n},), got {friction.shape}")
    if np.any(~np.isfinite(friction)) or np.any(friction < 0):
        raise InputError("friction must be finite and >= 0")
    mass_center = np.asarray(mass_center, dtype=np.float64)
    if mass_center.shape != (3,) or not np.all(np.isfinite(mass_center)):
        raise InputError(f"mass_center: expected a finite (3,) point, got shape {mass_center.shape}")
    if torque_scale is None:
        scale = default_torque_scale(contacts, mass_center)
    else:
        scale = np.asarray(torque_scale, dtype=np.float64)
        if scale.ndim == 0:
            scale = np.full(n, float(scale))
        if scale.shape != (n,) or np.any(~np.isfinite(scale)) or np.any(scale <= 0):
            raise InputError(f"torque_scale: expected a positive scalar or ({n},) array")
    if isinstance(num_facets, bool) or not isinstance(num_facets, (int, np.integer)) or num_facets < 3:
        raise InputError(f"num_facets must be an integer >= 3, got {num_facets!r}")
    return contacts, normals, friction, mass_center, scale, int(num_facets)


def default_torque_scale(contacts, mass_center) -> np.ndarray:
    """``(N,)`` torque scale ``c = 1 / max(|c_1 − z|, |c_2 − z|)`` (1/m); 1 where both
    contacts sit on the mass centre (their torques vanish anyway)."""
    contacts = np.asarray(contacts, dtype=np.float64)
    radius = np.linalg.norm(contacts - np.asarray(mass_center, dtype=np.float64), axis=-1).max(axis=-1)
    return np.where(radius > 0, 1.0 / np.where(radius > 0, radius, 1.0), 1.0)


def pyramid_tangents(normals) -> tuple[np.ndarray, np.ndarray]:
    """Tangent pair ``(t1, t2)`` (each ``(..., 3)``) of outward unit normals ``(..., 3)``:
    ``t1 = normalise(−n × a)``, ``a = e_x`` (``e_y`` where ``|n_x| >= 0.9``), ``t2 = −n × t1``."""
    n = np.asarray(normals, dtype=np.float64)
    use_y = np.abs(n[..., 0]) >= 0.9
    a = np.zeros_like(n)
    a[..., 0] = ~use_y
    a[..., 1] = use_y
    t1 = np.cross(-n, a)
    t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
    return t1, np.cross(-n, t1)


# ----------------------------------------------------------------------------- vectorised
def contact_wrenches(contacts, normals, friction, mass_center, torque_scale=None,
                     num_facets: int = DEFAULT_NUM_FACETS, soft_finger: bool = True) -> np.ndarray:
    """The grasp wrench points, ``(N, 2(L+1), 6)`` (``(N, 2L, 6)`` without soft finger).

    Rows ``[0, L)`` are contact 1's pyramid edges, ``[L, 2L)`` contact 2's, then the soft
    wrenches ``[0, −n_1]`` and ``[0, −n_2]``.  Columns: force (3, unitless), torque (3).
    """
    contacts, normals, friction, mass_center, scale, num_facets = _validated(
        contacts, normals, friction, mass_center, torque_scale, num_facets)
    return _wrenches(contacts, normals, friction, mass_center, scale, num_facets, soft_finger)


def _wrenches(contacts, normals, friction, mass_center, scale, num_facets, soft_finger):
    n_grasps = contacts.shape[0]
    t1, t2 = pyramid_tangents(normals)                                   # (N, 2, 3)
    angles = 2.0 * np.pi * np.arange(num_facets) / num_facets
    ring = (np.cos(angles)[None, None, :, None] * t1[:, :, None, :]
            + np.sin(angles)[None, None, :, None] * t2[:, :, None, :])  # (N, 2, L, 3)
    forces = -normals[:, :, None, :] + friction[:, None, None, None] * ring
    rho = (contacts - mass_center)[:, :, None, :]
    torques = scale[:, None, None, None] * np.cross(rho, forces)
    edges = np.concatenate([forces, torques], axis=-1).reshape(n_grasps, 2 * num_facets, 6)
    if not soft_finger:
        return edges
    soft = np.concatenate([np.zeros_like(normals), -normals], axis=-1)  # (N, 2, 6)
    return np.concatenate([edges, soft], axis=1)


def _epsilon_of_points(points: np.ndarray, check_tolerance: float) -> float:
    """ε of one wrench set ``(M, 6)`` (see the module docstring for the Qhull strategy)."""
    equations = _hull_equations(points, _FAST_OPTIONS, check_tolerance)
    if equations is None:
        equations = _hull_equations(points, _ROBUST_OPTIONS, None)
    if equations is None:
        return -1.0
    epsilon = -float(equations[:, -1].max())
    return epsilon if epsilon > INSIDE_TOLERANCE else -1.0


def _facet_equations(points: np.ndarray, options: str) -> np.ndarray:
    """``(F, 7)`` outward facet equations ``[normal, offset]`` (Qhull 'i Qt' + ``options``).

    ``points`` must be C-contiguous float64; no option used here rescales its input in place
    (as ``Qbb`` would), so it is passed without a copy.
    """
    global _Qhull
    if _Qhull is not None:
        try:
            qhull = _Qhull(b"i", points, _OPTION_BYTES[options], required_options=b"Qt")
        except TypeError:  # pragma: no cover - private signature changed: use the public class
            _Qhull = None
        else:
            try:
                return qhull.get_simplex_facet_array()[2]
            finally:
                qhull.close()
    return ConvexHull(points, qhull_options=options).equations


def _hull_equations(points: np.ndarray, options: str, check_tolerance: float | None) -> np.ndarray | None:
    try:
        equations = _facet_equations(points, options)
    except (QhullError, ValueError):
        return None
    if check_tolerance is not None:
        # without pre-merging, Qhull may return a non-convex surface on near-degenerate input
        reach = (points @ equations[:, :-1].T + equations[:, -1]).max()
        if not reach <= check_tolerance:
            return None
    return equations


def ferrari_canny(contacts, normals, friction, mass_center, torque_scale=None,
                  num_facets: int = DEFAULT_NUM_FACETS, soft_finger: bool = True) -> np.ndarray:
    """Ferrari–Canny ε of ``N`` two-contact grasps (seed eq. 1–3; see the module docstring).

    Args:
        contacts: ``(N, 2, 3)`` float64 contact points c1, c2 (m, any common frame).
        normals: ``(N, 2, 3)`` outward unit surface normals at c1, c2 (same frame).
        friction: γ, scalar or ``(N,)``, ``>= 0``.
        mass_center: ``(3,)`` torque origin z (m, same frame).
        torque_scale: c (1/m), scalar or ``(N,)``; None: ``1 / max_i |c_i − z|`` per grasp.
        num_facets: L, friction-pyramid edges per contact.
        soft_finger: add the torsional wrench ``[0, −n_i]`` per contact.
    Returns:
        ``(N,)`` float64: ε > 0 for force closure, −1 otherwise.
    """
    contacts, normals, friction, mass_center, scale, num_facets = _validated(
        contacts, normals, friction, mass_center, torque_scale, num_facets)
    wrenches = np.ascontiguousarray(_wrenches(contacts, normals, friction, mass_center, scale, num_facets,
                                              soft_finger))
    if len(wrenches) == 0:
        return np.empty(0)
    # grasps with the same wrench points (the pitches of one contact pair share contacts and
    # normals) have the same ε: one Qhull call per distinct grasp, the irreducible cost
    _, first, inverse = np.unique(wrenches.reshape(len(wrenches), -1), axis=0, return_index=True,
                                  return_inverse=True)
    distinct = wrenches[first]
    tolerances = (_FACET_CHECK_TOLERANCE * np.maximum(1.0, np.abs(distinct).max(axis=(1, 2), initial=0.0))).tolist()
    epsilon = np.empty(len(distinct))
    for i, (points, tolerance) in enumerate(zip(distinct, tolerances)):
        epsilon[i] = _epsilon_of_points(points, tolerance)
    return epsilon[inverse.reshape(-1)]


# ----------------------------------------------------------------------------- naive twin
def ferrari_canny_naive(contacts, normals, friction, mass_center, torque_scale=None,
                        num_facets: int = DEFAULT_NUM_FACETS, soft_finger: bool = True) -> np.ndarray:
    """Per-grasp, loop-by-loop twin of :func:`ferrari_canny` (same arguments and result).

    Written independently for the tests: plain Python loops build each wrench, and every hull
    uses the robust ``Qx`` options only (no fast path, no facet check).
    """
    contacts, normals, friction, mass_center, scale, num_facets = _validated(
        contacts, normals, friction, mass_center, torque_scale, num_facets)
    out = np.empty(len(contacts))
    for g in range(len(contacts)):
        points = []
        for i in range(2):
            n = [float(v) for v in normals[g, i]]
            rho = [float(contacts[g, i, k] - mass_center[k]) for k in range(3)]
            a = (0.0, 1.0, 0.0) if abs(n[0]) >= 0.9 else (1.0, 0.0, 0.0)
            t1 = _cross([-v for v in n], a)
            length = math.sqrt(sum(v * v for v in t1))
            t1 = [v / length for v in t1]
            t2 = _cross([-v for v in n], t1)
            for j in range(num_facets):
                phi = 2.0 * math.pi * j / num_facets
                f = [-n[k] + friction[g] * (math.cos(phi) * t1[k] + math.sin(phi) * t2[k]) for k in range(3)]
                tau = [scale[g] * v for v in _cross(rho, f)]
                points.append(f + tau)
        if soft_finger:
            for i in range(2):
                points.append([0.0, 0.0, 0.0] + [-float(v) for v in normals[g, i]])
        try:
            equations = ConvexHull(np.array(points), qhull_options=_ROBUST_OPTIONS).equations
        except QhullError:
            out[g] = -1.0
            continue
        epsilon = min(-float(e[-1]) for e in equations)
        out[g] = epsilon if epsilon > INSIDE_TOLERANCE else -1.0
    return out


def _cross(a, b) -> list[float]:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
