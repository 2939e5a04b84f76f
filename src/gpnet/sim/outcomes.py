"""Seed-protocol outcome codes and :class:`TrialResults`, the batched result of grasp trials
(every protocol, every engine).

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

:class:`TrialResults` holds ``N`` trials of one protocol; the protocol's outcome codes
(:class:`Outcome` for ``seed``, :class:`gpnet.sim.gpnet_protocol.GpnetStatus` for
``gpnet``), their names and its success code come from the protocol registry
(:mod:`gpnet.sim.engines`).
"""

from __future__ import annotations

import dataclasses
import enum

import numpy as np

from gpnet.errors import InputError


class OutcomeCodes(enum.IntEnum):
    """Base of a protocol's outcome codes: each code's name in tables is its :attr:`label`."""

    @property
    def label(self) -> str:
        """Lower-case name used in tables (``"collided_ground"``)."""
        return self.name.lower()


class Outcome(OutcomeCodes):
    """Outcome of one seed-protocol grasp trial (see the module docstring)."""

    SUCCESS = 0
    COLLIDED_GROUND = 1
    COLLIDED_OBJECT = 2
    CONTACT_MISMATCH = 3
    UNTOUCHED = 4
    SLIPPED = 5
    DROPPED = 6
    UNSTABLE = 7


#: The array columns of :class:`TrialResults`, in order.
ARRAY_FIELDS = ("outcome", "contacts", "opening", "slip", "steps")


@dataclasses.dataclass(frozen=True, eq=False)
class TrialResults:
    """Results of ``N`` grasp trials of one protocol as parallel arrays.

    Attributes:
        outcome: ``(N,)`` int8 outcome codes of ``protocol`` (:attr:`names`).
        contacts: ``(N, 2, 3)`` float64 measured contact points on the object (m, world
            frame), row 0 for the finger on the gripper's −X side, row 1 for the +X side;
            force-weighted mean of that finger's contact points when closing ended; NaN
            where a finger touched nothing, the trial stopped before closing, or the
            protocol does not measure them (``gpnet``).
        opening: ``(N,)`` float64 opening (m): the distance between the pads' inner faces
            at the end of the trial (``seed``), the opening at which closing stopped
            (``gpnet``); NaN where the trial stopped before closing.
        slip: ``(N,)`` float64 displacement (m) of the object's centre of mass in the
            gripper frame between the end of closing and the end of the trial; NaN where
            the trial stopped before lifting or the protocol does not measure it (``gpnet``).
        steps: ``(N,)`` int64 physics steps the trial took (0 for the kinematic pre-check failures).
        protocol: the protocol's name in :data:`gpnet.sim.engines.PROTOCOLS`.
    """

    outcome: np.ndarray
    contacts: np.ndarray
    opening: np.ndarray
    slip: np.ndarray
    steps: np.ndarray
    protocol: str = "seed"

    def __post_init__(self) -> None:
        spec = _protocol(self.protocol)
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
        valid = set(spec.names)
        if not set(np.unique(outcome).tolist()) <= valid:
            raise InputError(f"TrialResults.outcome: codes outside {sorted(valid)} (the {spec.name} protocol's)")

    @classmethod
    def empty(cls, protocol: str = "seed") -> "TrialResults":
        """No trials."""
        return cls(np.zeros(0, np.int8), np.zeros((0, 2, 3)), np.zeros(0), np.zeros(0), np.zeros(0, np.int64),
                   protocol=protocol)

    @classmethod
    def unmeasured(cls, outcome, steps, opening, protocol: str) -> "TrialResults":
        """Trials that report only outcome, steps and opening (contacts and slip NaN)."""
        outcome = np.asarray(outcome, dtype=np.int8).reshape(-1)
        n = outcome.shape[0]
        return cls(outcome, np.full((n, 2, 3), np.nan), opening, np.full(n, np.nan), steps, protocol=protocol)

    @classmethod
    def concatenate(cls, items: list["TrialResults"], protocol: str | None = None) -> "TrialResults":
        """The trials of ``items`` in order; all of one protocol (``protocol``, if given, for none)."""
        protocols = {r.protocol for r in items} | ({protocol} if protocol is not None else set())
        if len(protocols) > 1:
            raise InputError(f"TrialResults.concatenate: results of several protocols ({', '.join(sorted(protocols))})")
        protocol = protocols.pop() if protocols else "seed"
        if not items:
            return cls.empty(protocol)
        return cls(**{f: np.concatenate([getattr(r, f) for r in items]) for f in ARRAY_FIELDS}, protocol=protocol)

    @staticmethod
    def field_names() -> tuple[str, ...]:
        """The array columns (:data:`ARRAY_FIELDS`)."""
        return ARRAY_FIELDS

    def __len__(self) -> int:
        return self.outcome.shape[0]

    def __getitem__(self, index) -> "TrialResults":
        if isinstance(index, (int, np.integer)):
            index = [int(index)]
        return TrialResults(**{f: getattr(self, f)[index] for f in ARRAY_FIELDS}, protocol=self.protocol)

    @property
    def names(self) -> dict[int, str]:
        """``{code: name}`` of every outcome code of the protocol."""
        return dict(_protocol(self.protocol).names)

    @property
    def success_code(self) -> int:
        """The protocol's success code."""
        return _protocol(self.protocol).success_code

    @property
    def success(self) -> np.ndarray:
        """``(N,)`` bool, True where the outcome is the protocol's success."""
        return self.outcome == self.success_code

    @property
    def labels(self) -> list[str]:
        """Outcome names (``"success"``, ``"dropped"``, ...) in trial order."""
        names = _protocol(self.protocol).names
        return [names[int(o)] for o in self.outcome]

    def counts(self) -> dict[str, int]:
        """Number of trials per outcome name, in code order (every name, zeros included)."""
        names = _protocol(self.protocol).names
        return {name: int(np.sum(self.outcome == code)) for code, name in sorted(names.items())}

    def to_dict(self) -> dict[str, np.ndarray]:
        """``{column: array}`` of the array columns."""
        return {f: np.asarray(getattr(self, f)) for f in ARRAY_FIELDS}

    def __repr__(self) -> str:
        return f"TrialResults(protocol={self.protocol!r}, n={len(self)}, {self.counts()})"


def _protocol(name: str):
    from gpnet.sim.engines import protocol_spec  # the registry imports this module

    return protocol_spec(name)
