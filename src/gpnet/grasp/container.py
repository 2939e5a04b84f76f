"""The batched grasp container (struct of arrays); the frame convention is in :mod:`gpnet.grasp`."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from gpnet.errors import InputError
from gpnet.grasp import frames


def _column(value, n: int, shape: tuple[int, ...], name: str, dtype=np.float64, fill=np.nan) -> np.ndarray:
    if value is None:
        return np.full((n,) + shape, fill, dtype=dtype)
    arr = np.array(value, dtype=dtype, copy=True)
    if arr.ndim == 0 and shape == ():
        arr = np.full((n,), arr, dtype=dtype)
    if arr.shape != (n,) + shape:
        raise InputError(f"Grasps.{name}: expected shape {(n,) + shape}, got {arr.shape}")
    return arr


@dataclasses.dataclass(frozen=True, eq=False)
class Grasps:
    """``N`` parallel-jaw grasps as parallel arrays (MIDPOINT centre convention).

    Attributes:
        centres: ``(N, 3)`` float64, contact midpoint in the world frame (m).
        rotations: ``(N, 3, 3)`` float64, world ← gripper; columns X (closing), Y, Z (palm).
        widths: ``(N,)`` float64 opening (m); NaN where unknown.
        contacts: ``(N, 2, 3)`` float64 contact points c1, c2 (m, world); NaN where unknown.
        normals: ``(N, 2, 3)`` float64 outward unit surface normals at c1, c2; NaN where unknown.
        scores: ``(N,)`` float64 a ranking score (higher is better); NaN where unknown.
        groups: ``(N,)`` int64 id of the contact pair a grasp was made from (-1 unknown).
    """

    centres: np.ndarray
    rotations: np.ndarray
    widths: np.ndarray = None  # type: ignore[assignment]
    contacts: np.ndarray = None  # type: ignore[assignment]
    normals: np.ndarray = None  # type: ignore[assignment]
    scores: np.ndarray = None  # type: ignore[assignment]
    groups: np.ndarray = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        centres = np.array(self.centres, dtype=np.float64, copy=True).reshape(-1, 3) \
            if np.size(self.centres) else np.zeros((0, 3))
        n = centres.shape[0]
        if np.asarray(self.centres).ndim != 2 and n:
            raise InputError(f"Grasps.centres: expected shape (N, 3), got {np.shape(self.centres)}")
        rotations = _column(self.rotations, n, (3, 3), "rotations")
        if not np.all(np.isfinite(centres)) or not np.all(np.isfinite(rotations)):
            raise InputError("Grasps: centres and rotations must be finite")
        if n:
            ortho = np.abs(np.einsum("nji,njk->nik", rotations, rotations) - np.eye(3)).max()
            if ortho > 1e-6 or np.any(np.linalg.det(rotations) < 0):
                raise InputError(f"Grasps.rotations: not proper rotations (orthogonality error {ortho:.2e})")
        object.__setattr__(self, "centres", centres)
        object.__setattr__(self, "rotations", rotations)
        object.__setattr__(self, "widths", _column(self.widths, n, (), "widths"))
        object.__setattr__(self, "contacts", _column(self.contacts, n, (2, 3), "contacts"))
        object.__setattr__(self, "normals", _column(self.normals, n, (2, 3), "normals"))
        object.__setattr__(self, "scores", _column(self.scores, n, (), "scores"))
        object.__setattr__(self, "groups", _column(self.groups, n, (), "groups", np.int64, -1))
        for name in ("centres", "rotations", "widths", "contacts", "normals", "scores", "groups"):
            getattr(self, name).setflags(write=False)

    # ----------------------------------------------------------------- constructors
    @classmethod
    def empty(cls) -> "Grasps":
        return cls(np.zeros((0, 3)), np.zeros((0, 3, 3)))

    @classmethod
    def from_contacts(cls, c1, c2, pitch, normals=None, scores=None, groups=None, up=(0.0, 0.0, 1.0)) -> "Grasps":
        """Grasps from contact pairs ``(N, 3)`` and pitches ``(N,)``; contacts are stored in
        the order given, the frame is canonical (``X_z >= 0``)."""
        c1 = np.asarray(c1, dtype=np.float64)
        c2 = np.asarray(c2, dtype=np.float64)
        rotations, centres, widths = frames.rotations_from_contacts(c1, c2, pitch, up)
        return cls(centres, rotations, widths, np.stack([c1, c2], axis=1), normals, scores, groups)

    @classmethod
    def from_matrices(cls, matrices, widths=None, convention=frames.CentreConvention.MIDPOINT, **columns) -> "Grasps":
        """Grasps from ``(N, 4, 4)`` world ← gripper transforms in the given centre convention."""
        centres, rotations = frames.poses_from_matrices(matrices)
        centres = frames.convert_centres(centres, rotations, convention, frames.CentreConvention.MIDPOINT)
        return cls(centres, rotations, widths, **columns)

    @classmethod
    def from_centre_quaternion(cls, centres, quaternions, widths=None,
                               convention=frames.CentreConvention.MIDPOINT, **columns) -> "Grasps":
        """Grasps from centres ``(N, 3)`` and quaternions ``(N, 4)`` ``(w, x, y, z)``."""
        rotations = frames.quaternion_to_matrix(np.asarray(quaternions, dtype=np.float64).reshape(-1, 4))
        centres = np.asarray(centres, dtype=np.float64).reshape(-1, 3)
        centres = frames.convert_centres(centres, rotations, convention, frames.CentreConvention.MIDPOINT)
        return cls(centres, rotations, widths, **columns)

    @classmethod
    def concatenate(cls, items: list["Grasps"]) -> "Grasps":
        items = [g for g in items if len(g)]
        if not items:
            return cls.empty()
        return cls(**{f: np.concatenate([getattr(g, f) for g in items]) for f in cls.field_names()})

    # ----------------------------------------------------------------- views
    @staticmethod
    def field_names() -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(Grasps))

    def __len__(self) -> int:
        return self.centres.shape[0]

    def __getitem__(self, index) -> "Grasps":
        """Select grasps by slice, integer array or boolean mask (always a ``Grasps``)."""
        if isinstance(index, (int, np.integer)):
            index = [int(index)]
        return Grasps(**{f: getattr(self, f)[index] for f in self.field_names()})

    def replace(self, **changes: Any) -> "Grasps":
        return dataclasses.replace(self, **changes)

    def matrices(self, convention=frames.CentreConvention.MIDPOINT) -> np.ndarray:
        """``(N, 4, 4)`` world ← gripper transforms with origins in ``convention``."""
        return frames.matrices_from_poses(self.centres_in(convention), self.rotations)

    def centres_in(self, convention) -> np.ndarray:
        """``(N, 3)`` centres in ``convention`` (MIDPOINT or SIMULATOR)."""
        return frames.convert_centres(self.centres, self.rotations, frames.CentreConvention.MIDPOINT, convention)

    @property
    def quaternions(self) -> np.ndarray:
        """``(N, 4)`` ``(w, x, y, z)``, ``w >= 0``."""
        return frames.matrix_to_quaternion(self.rotations)

    @property
    def approach(self) -> np.ndarray:
        """``(N, 3)`` approach directions (−Z) in the world frame."""
        return -self.rotations[:, :, 2]

    def pitches(self, up=(0.0, 0.0, 1.0)) -> np.ndarray:
        """``(N,)`` pitch θ (rad) of the canonical twin; in ``[0, π]`` for grasps from above."""
        return frames.pitch_from_rotations(frames.canonical_rotations(self.rotations), up)

    def canonical(self) -> "Grasps":
        """The same grasps with every frame replaced by its ``X_z >= 0`` twin."""
        return self.replace(rotations=frames.canonical_rotations(self.rotations))

    def sorted_by_score(self, descending: bool = True) -> "Grasps":
        """Stable sort by score (NaN last)."""
        keys = np.where(np.isnan(self.scores), -np.inf, self.scores)
        order = np.argsort(-keys if descending else keys, kind="stable")
        return self[order]

    def transformed(self, transform) -> "Grasps":
        """Apply a rigid ``(4, 4)`` transform (new ← old) to every array."""
        t = np.asarray(transform, dtype=np.float64)
        if t.shape != (4, 4):
            raise InputError(f"transform: expected shape (4, 4), got {t.shape}")
        r, p = t[:3, :3], t[:3, 3]
        return self.replace(
            centres=self.centres @ r.T + p,
            rotations=np.einsum("ij,njk->nik", r, self.rotations),
            contacts=self.contacts @ r.T + p,
            normals=self.normals @ r.T,
        )

    def to_dict(self) -> dict[str, np.ndarray]:
        return {f: np.asarray(getattr(self, f)) for f in self.field_names()}

    @classmethod
    def from_dict(cls, data: dict[str, np.ndarray]) -> "Grasps":
        missing = {"centres", "rotations"} - set(data)
        if missing:
            raise InputError(f"Grasps.from_dict: missing {', '.join(sorted(missing))}")
        return cls(**{f: data[f] for f in cls.field_names() if f in data})

    def __repr__(self) -> str:
        return f"Grasps(n={len(self)})"
