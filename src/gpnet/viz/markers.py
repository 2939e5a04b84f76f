"""Gripper marker geometry and colours, from the gripper description (:mod:`gpnet.gripper`).

A marker is the gripper's skeleton in its own frame (the SIMULATOR frame of
:mod:`gpnet.grasp`: origin at the pads' mid-height, X closing, Z towards the palm):

* two finger segments at ``x = ±opening / 2`` spanning the pad height ``z ∈ [−h, h]``;
* the bar joining the fingers' tops at ``z = h``;
* the stem from the bar's middle up to the palm's centre (``palm_centre_z``).

so the fingertips sit at ``z = −h``, where the approach ends.  :func:`marker_segments`
places markers at grasps (MIDPOINT centres moved by the gripper's ``centre_offset``).
"""

from __future__ import annotations

import numpy as np

from gpnet.errors import InputError
from gpnet.grasp import Grasps
from gpnet.gripper import GripperSpec

#: Segments per marker: left finger, right finger, bar, stem.
SEGMENTS_PER_MARKER = 4

#: Colour of failed outcomes by code (success is green); RGB in [0, 1].
_OUTCOME_PALETTE = np.array([
    [0.17, 0.63, 0.17],  # 0 success
    [0.84, 0.15, 0.16],  # 1
    [1.00, 0.50, 0.05],  # 2
    [0.58, 0.40, 0.74],  # 3
    [0.55, 0.34, 0.29],  # 4
    [0.89, 0.47, 0.76],  # 5
    [0.74, 0.74, 0.13],  # 6
    [0.09, 0.75, 0.81],  # 7
])
NAN_COLOUR = np.array([0.6, 0.6, 0.6])


def marker_skeleton(spec: GripperSpec, opening: float | None = None) -> np.ndarray:
    """``(4, 2, 3)`` segment end points (m) in the gripper (SIMULATOR) frame at ``opening``
    (default the gripper's ``max_opening``)."""
    w = spec.max_opening if opening is None else float(opening)
    h = spec.pad_half_height
    half = w / 2.0
    return np.array([
        [[-half, 0.0, -h], [-half, 0.0, h]],
        [[half, 0.0, -h], [half, 0.0, h]],
        [[-half, 0.0, h], [half, 0.0, h]],
        [[0.0, 0.0, h], [0.0, 0.0, spec.palm_centre_z]],
    ])


def marker_segments(grasps: Grasps, spec: GripperSpec, use_widths: bool = True) -> np.ndarray:
    """``(N, 4, 2, 3)`` world-frame marker segments (m) of ``grasps``.

    With ``use_widths`` the fingers are drawn at each grasp's width where it is known
    (finite, clipped to the gripper's opening) and fully open elsewhere.
    """
    n = len(grasps)
    base = marker_skeleton(spec)                                            # (4, 2, 3)
    local = np.broadcast_to(base, (n,) + base.shape).copy()
    if use_widths and n:
        widths = np.where(np.isfinite(grasps.widths), np.clip(grasps.widths, 0.0, spec.max_opening), spec.max_opening)
        half = widths / 2.0
        local[:, 0, :, 0] = -half[:, None]
        local[:, 1, :, 0] = half[:, None]
        local[:, 2, 0, 0] = -half
        local[:, 2, 1, 0] = half
    origins = grasps.centres + spec.centre_offset * grasps.rotations[:, :, 2]
    return np.einsum("nij,nspj->nspi", grasps.rotations, local) + origins[:, None, None, :]


def score_colours(scores: np.ndarray, cmap: str = "viridis", vmin: float | None = None,
                  vmax: float | None = None) -> np.ndarray:
    """``(N, 3)`` RGB in [0, 1] for ``scores (N,)`` (min–max normalised; NaN grey)."""
    from matplotlib import colormaps

    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    finite = np.isfinite(s)
    out = np.tile(NAN_COLOUR, (s.size, 1))
    if finite.any():
        lo = float(np.min(s[finite])) if vmin is None else vmin
        hi = float(np.max(s[finite])) if vmax is None else vmax
        t = (s[finite] - lo) / (hi - lo) if hi > lo else np.full(int(finite.sum()), 1.0)
        out[finite] = colormaps[cmap](np.clip(t, 0.0, 1.0))[:, :3]
    return out


def outcome_legend(statuses: np.ndarray, names: dict[int, str] | None = None) -> list[tuple[str, np.ndarray]]:
    """``[(label, rgb (3,))]`` for each outcome code present in ``statuses``, in code order,
    each with its count: ``"success (2)"`` when ``names`` knows the code, ``"code 7 (1)"``
    otherwise (grey entries for codes outside the palette share one ``"other (n)"`` label).
    (A bare code beside a name read as a count of grasps.)"""
    codes, counts = np.unique(np.asarray(statuses).reshape(-1).astype(np.int64), return_counts=True)
    names = names or {}
    legend, other = [], 0
    for code, count in zip(codes.tolist(), counts.tolist()):
        if 0 <= code < len(_OUTCOME_PALETTE):
            label = names[code] if code in names else f"code {code}"
            legend.append((f"{label} ({count})", _OUTCOME_PALETTE[code]))
        else:
            other += count
    if other:
        legend.append((f"other ({other})", NAN_COLOUR))
    return legend


def outcome_colours(statuses: np.ndarray) -> np.ndarray:
    """``(N, 3)`` RGB in [0, 1] for outcome codes ``(N,)``: green success (0), a distinct
    colour per failure code (0–7), grey for anything else."""
    codes = np.asarray(statuses).reshape(-1)
    if codes.size and not np.issubdtype(codes.dtype, np.integer):
        if not np.all(np.isfinite(codes)):
            raise InputError("outcome_colours: non-finite outcome codes")
        codes = codes.astype(np.int64)
    known = (codes >= 0) & (codes < len(_OUTCOME_PALETTE))
    out = np.tile(NAN_COLOUR, (codes.size, 1))
    out[known] = _OUTCOME_PALETTE[codes[known]]
    return out
