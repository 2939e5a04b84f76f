"""Friction-cone membership and the plain two-contact force-closure (antipodal) test.

Conventions: contacts ``(N, 2, 3)`` in metres, normals ``(N, 2, 3)`` **outward** unit surface
normals, all in one common frame; the friction coefficient γ is a scalar or ``(N,)``.  A
finger pushes into the object, so its admissible forces lie in the cone of half-angle
``arctan γ`` around the **inward** normal ``−n``.
"""

from __future__ import annotations

import numpy as np

from gpnet.errors import InputError


def cone_cosine(friction) -> np.ndarray:
    """``cos(arctan γ) = 1 / sqrt(1 + γ²)``: the cosine of the friction cone's half-angle."""
    friction = np.asarray(friction, dtype=np.float64)
    return 1.0 / np.sqrt(1.0 + friction * friction)


def inside_friction_cone(directions, outward_normals, friction, strict: bool = False) -> np.ndarray:
    """Whether each push direction lies in the friction cone around the inward normal.

    Args:
        directions: ``(N, 3)`` push directions (any length > 0).
        outward_normals: ``(N, 3)`` outward unit normals.
        friction: γ, scalar or ``(N,)``.
        strict: require the open cone (``>``) instead of the closed one (``>=``).
    Returns:
        ``(N,)`` bool; False for zero-length directions.
    """
    d = np.asarray(directions, dtype=np.float64)
    n = np.asarray(outward_normals, dtype=np.float64)
    if d.shape != n.shape or d.shape[-1:] != (3,):
        raise InputError(f"directions {d.shape} and normals {n.shape} must both be (N, 3)")
    length = np.linalg.norm(d, axis=-1)
    cos_angle = -np.einsum("...i,...i->...", d, n) / np.maximum(length, 1e-300)
    bound = cone_cosine(friction)
    inside = cos_angle > bound if strict else cos_angle >= bound
    return inside & (length > 0)


def force_closure(contacts, normals, friction, strict: bool = True) -> np.ndarray:
    """Two-contact force closure (Nguyen): the line ``c1 → c2`` lies in both friction cones.

    Args:
        contacts: ``(N, 2, 3)`` contact points c1, c2 (m).
        normals: ``(N, 2, 3)`` outward unit normals n1, n2.
        friction: γ, scalar or ``(N,)``, ``>= 0``.
        strict: open cones (the force-closure definition); ``False`` gives the closed-cone
            antipodal test the sampler uses.
    Returns:
        ``(N,)`` bool.  Finger 1 pushes along ``c2 − c1`` and finger 2 along ``c1 − c2``.
    """
    contacts = np.asarray(contacts, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    if contacts.ndim != 3 or contacts.shape[1:] != (2, 3) or normals.shape != contacts.shape:
        raise InputError(f"contacts {contacts.shape} and normals {normals.shape} must both be (N, 2, 3)")
    friction = np.asarray(friction, dtype=np.float64)
    if np.any(~np.isfinite(friction)) or np.any(friction < 0):
        raise InputError("friction must be finite and >= 0")
    axis = contacts[:, 1] - contacts[:, 0]
    return (inside_friction_cone(axis, normals[:, 0], friction, strict)
            & inside_friction_cone(-axis, normals[:, 1], friction, strict))
