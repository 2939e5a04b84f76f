"""Grippers as data: ``grippers/<name>/gripper.json`` (+ its URDF), read by sampling, sim and viz.

A gripper description (all lengths in metres, in the gripper frame of :mod:`gpnet.grasp`,
origin at the SIMULATOR centre, i.e. the finger pads' mid-height):

* ``max_opening``: the largest distance between the inner pad faces.
* ``pad_size``: one finger pad's box ``(x, y, z)``; pads span ``z ∈ [−z/2, z/2]``.
* ``palm_size``, ``palm_centre_z``: the palm box and its centre on the Z axis.
* ``centre_offset``: distance along +Z from the contact midpoint (MIDPOINT convention) to
  this frame's origin (0.015 for GPNet's box gripper).
* ``closing_force`` (N), ``closing_speed`` (m/s), ``finger_joints``: used by the simulator.
* ``urdf``: file name of the body, relative to the description's folder; the URDF's base
  frame is the gripper frame above.

Adding a gripper means adding a folder with these two files, not code.  Every stage takes
its gripper's geometry from here (:func:`as_gripper`); a default that must be a constant
(a config dataclass field) is :data:`DEFAULT_MAX_OPENING`, read from the default gripper's
``gripper.json`` once.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
from pathlib import Path
from typing import Any

from gpnet.config import StageConfig, require, require_positive
from gpnet.errors import ConfigError

GRIPPER_ROOT = Path(__file__).parent / "grippers"
DEFAULT_GRIPPER = "gpnet_box"


@dataclasses.dataclass(frozen=True)
class GripperSpec(StageConfig):
    """A parallel-jaw gripper description (see the module docstring for units and frame)."""

    # every field comes from the gripper's gripper.json (no defaults: the folder is the one source)
    name: str
    urdf: str
    max_opening: float
    pad_size: tuple[float, float, float]
    palm_size: tuple[float, float, float]
    palm_centre_z: float
    centre_offset: float
    closing_force: float
    closing_speed: float
    finger_joints: tuple[str, ...]
    root: str = ""

    def validate(self) -> None:
        owner = f"gripper {self.name!r}"
        require_positive(owner, max_opening=self.max_opening, closing_force=self.closing_force,
                         closing_speed=self.closing_speed)
        for field in ("pad_size", "palm_size"):
            value = getattr(self, field)
            require(len(value) == 3 and all(isinstance(v, (int, float)) and math.isfinite(v) and v > 0 for v in value),
                    owner, f"{field} must be three positive lengths, got {value!r}")
        require(len(self.finger_joints) == 2, owner, "finger_joints must name two joints")

    @property
    def urdf_path(self) -> Path:
        return Path(self.root) / self.urdf

    @property
    def pad_half_height(self) -> float:
        return self.pad_size[2] / 2.0


def available_grippers() -> list[str]:
    return sorted(p.name for p in GRIPPER_ROOT.iterdir() if (p / "gripper.json").is_file())


def load_gripper(name_or_path: str | Path = DEFAULT_GRIPPER) -> GripperSpec:
    """Load a gripper by bundled name (``gpnet_box``) or by a folder / ``gripper.json`` path."""
    candidate = Path(name_or_path)
    if candidate.is_file():
        folder = candidate.parent
    elif candidate.is_dir():
        folder = candidate
    elif (GRIPPER_ROOT / str(name_or_path)).is_dir():
        folder = GRIPPER_ROOT / str(name_or_path)
    else:
        raise ConfigError(f"unknown gripper {str(name_or_path)!r}; bundled: {', '.join(available_grippers())}")
    spec_file = folder / "gripper.json"
    try:
        data = json.loads(spec_file.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{spec_file}: no gripper.json") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{spec_file}: invalid JSON ({exc})") from None
    data["root"] = str(folder)
    spec = GripperSpec.from_dict(data)
    if not spec.urdf_path.is_file():
        raise ConfigError(f"gripper {spec.name!r}: URDF {spec.urdf_path} not found")
    return spec


@functools.lru_cache(maxsize=None)
def default_gripper() -> GripperSpec:
    """The bundled :data:`DEFAULT_GRIPPER` (read once)."""
    return load_gripper(DEFAULT_GRIPPER)


def as_gripper(gripper: Any = None) -> GripperSpec:
    """A :class:`GripperSpec` from a spec, a bundled name or a folder (or its ``gripper.json``),
    or None (the default gripper)."""
    if gripper is None:
        return default_gripper()
    if isinstance(gripper, GripperSpec):
        return gripper
    if isinstance(gripper, (str, os.PathLike)):
        return load_gripper(gripper)
    raise ConfigError(f"gripper must be a GripperSpec, a bundled name or a folder, got {type(gripper).__name__}")


#: The default gripper's largest opening (m), from its ``gripper.json``: the default of the
#: config fields that must be constants (e.g. :class:`gpnet.model.network.GPNetConfig`'s width scale).
DEFAULT_MAX_OPENING: float = default_gripper().max_opening
