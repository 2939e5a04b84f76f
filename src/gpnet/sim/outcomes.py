"""Outcome codes and the batched result of grasp trials (seed protocol).

:class:`Outcome` (stored as ``int8``) — what happened to one grasp candidate, in the order
the seed protocol tests for it (see :mod:`gpnet.sim.seed_protocol`):

* ``SUCCESS`` (0): the object was lifted and shaken and is still held, within
  ``slip_tolerance`` of where it sat in the gripper after closing.
* ``COLLIDED_GROUND`` (1): the open gripper penetrates the support plane somewhere on its
  approach path or at the grasp pose.
* ``COLLIDED_OBJECT`` (2): the open gripper penetrates the object (beyond the tolerance) on
  its approach path or at the grasp pose: it cannot be placed there.
* ``CONTACT_MISMATCH`` (3): both fingers touch the object, but the contacts found are not
  close to the candidate's ``(c1, c2)``, or the final opening is not close to its width.
* ``UNTOUCHED`` (4): the fingers closed (fully, or until the closing time ran out) without
  both touching the object: the gripper closed on nothing (or on one side only).
* ``SLIPPED`` (5): still held by both fingers at the end, but the object moved relative to
  the gripper by more than ``slip_tolerance``.
* ``DROPPED`` (6): the object left the gripper (no longer touched by both fingers).
* ``UNSTABLE`` (7): the physics blew up (NaN or exploding velocities); the trial is
  void — never an exception.
"""

from __future__ import annotations

import dataclasses
import enum

import numpy as np

from gpnet.errors import InputError


class Outcome(enum.IntEnum):
    """Outcome of one seed-protocol grasp trial (see the module docstring)."""

    SUCCESS = 0
    COLLIDED_GROUND = 1
    COLLIDED_OBJECT = 2
    CONTACT_MISMATCH = 3
    UNTOUCHED = 4
    SLIPPED = 5
    DROPPED = 6
    UNSTABLE = 7

    @property
    def label(self) -> str:
        """Lower-case name used in tables (``"collided_ground"``)."""
        return self.name.lower()


@dataclasses.dataclass(frozen=True, eq=False)
class TrialResults:
    """Results of ``N`` grasp trials as parallel arrays.

    Attributes:
        outcome: ``(N,)`` int8 :class:`Outcome` codes.
        contacts: ``(N, 2, 3)`` float64 measured contact points on the object (m, world
            frame), row 0 for the finger on the gripper's −X side, row 1 for the +X side;
            force-weighted mean of that finger's contact points when closing ended; NaN
            where a finger touched nothing or the trial stopped before closing.
        opening: ``(N,)`` float64 distance between the pads' inner faces (m) at the end of
            the trial; NaN where the trial stopped before closing.
        slip: ``(N,)`` float64 displacement (m) of the object's centre of mass in the
            gripper frame between the end of closing and the end of the trial; NaN where
            the trial stopped before lifting.
        steps: ``(N,)`` int64 physics steps the trial took (0 for the pre-check failures).
    """

    outcome: np.ndarray
    contacts: np.ndarray
    opening: np.ndarray
    slip: np.ndarray
    steps: np.ndarray

    def __post_init__(self) -> None:
        outcome = np.asarray(self.outcome, dtype=np.int8).reshape(-1)
        n = outcome.shape[0]
        columns = {
            "outcome": (outcome, (n,), np.int8),
            "contacts": (self.contacts, (n, 2, 3), np.float64),
            "opening": (self.opening, (n,), np.float64),
            "slip": (self.slip, (n,), np.float64),
            "steps": (self.steps, (n,), np.int64),
        }
        for name, (value, shape, dtype) in columns.items():
            arr = np.array(value, dtype=dtype, copy=True)
            if arr.shape != shape:
                raise InputError(f"TrialResults.{name}: expected shape {shape}, got {arr.shape}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        valid = {int(o) for o in Outcome}
        if not set(np.unique(outcome).tolist()) <= valid:
            raise InputError(f"TrialResults.outcome: codes outside {sorted(valid)}")

    @classmethod
    def empty(cls) -> "TrialResults":
        """No trials."""
        return cls(np.zeros(0, np.int8), np.zeros((0, 2, 3)), np.zeros(0), np.zeros(0), np.zeros(0, np.int64))

    @classmethod
    def concatenate(cls, items: list["TrialResults"]) -> "TrialResults":
        if not items:
            return cls.empty()
        return cls(**{f: np.concatenate([getattr(r, f) for r in items]) for f in cls.field_names()})

    @staticmethod
    def field_names() -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(TrialResults))

    def __len__(self) -> int:
        return self.outcome.shape[0]

    def __getitem__(self, index) -> "TrialResults":
        if isinstance(index, (int, np.integer)):
            index = [int(index)]
        return TrialResults(**{f: getattr(self, f)[index] for f in self.field_names()})

    @property
    def success(self) -> np.ndarray:
        """``(N,)`` bool, True where the outcome is SUCCESS."""
        return self.outcome == Outcome.SUCCESS

    @property
    def labels(self) -> list[str]:
        """Outcome labels (``"success"``, ``"dropped"``, ...) in trial order."""
        return [Outcome(int(o)).label for o in self.outcome]

    def counts(self) -> dict[str, int]:
        """Number of trials per outcome label (every label present, zeros included)."""
        found = np.bincount(self.outcome.astype(np.int64), minlength=len(Outcome))
        return {o.label: int(found[o]) for o in Outcome}

    def to_dict(self) -> dict[str, np.ndarray]:
        return {f: np.asarray(getattr(self, f)) for f in self.field_names()}

    def __repr__(self) -> str:
        return f"TrialResults(n={len(self)}, {self.counts()})"
