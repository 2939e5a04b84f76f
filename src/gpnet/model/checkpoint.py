"""GPNet checkpoints: one ``torch.save`` file holding a versioned, plain-data dict.

Layout (format version :data:`FORMAT_VERSION`)::

    {"format": "gpnet-checkpoint", "format_version": 1, "gpnet_version": str,
     "model_kind": "gpnet" | "graspnet6dof",   # absent in older files: "gpnet"
     "model_config": GPNetConfig.to_dict(), "model_state": state_dict,
     "train_state": {...} or None   # optimizer state, epoch, step, metrics history, configs
     "metadata": {...}}             # free-form: validation numbers, data description

Only tensors, numbers, strings, lists and dicts are stored, so the file loads with
``torch.load(weights_only=True)`` (no pickled code runs).  Writes are atomic.

``model_kind`` names the network (:data:`MODEL_KINDS`): GPNet (:class:`gpnet.model.network.GPNet`)
or the 6-DOF-GraspNet-style baseline (:mod:`gpnet.model.graspnet6dof`), so that a
checkpoint of one kind given where the other is expected fails with one line.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import torch

from gpnet import __version__
from gpnet.errors import FileFormatError, GpnetError, InputError, NoCheckpointError  # noqa: F401 (re-exported)
from gpnet.io.atomic import atomic_path

FORMAT = "gpnet-checkpoint"
FORMAT_VERSION = 1
#: The networks a checkpoint can hold (its ``model_kind``); a model class names its own in
#: ``MODEL_KIND`` (GPNet, which predates the field, has none: ``"gpnet"``).
MODEL_KINDS = ("gpnet", "graspnet6dof")

#: The checkpoint shipped inside the package (package data ``gpnet/checkpoints/``), used
#: whenever no checkpoint is named.
DEFAULT_CHECKPOINT = Path(__file__).resolve().parents[1] / "checkpoints" / "gpnet_compact.pt"


def resolve_checkpoint(checkpoint: str | os.PathLike | None = None, default: Path | None = None,
                       argument: str = "checkpoint", hint: str = "train one with `gpnet train`") -> Path:
    """The checkpoint file to load: ``checkpoint``, or ``default`` (:data:`DEFAULT_CHECKPOINT`)
    when None; ``argument`` and ``hint`` word the error when that default is not shipped.

    Raises:
        FileFormatError: the named file does not exist.
        NoCheckpointError: no checkpoint is named and this install ships none (one line).
    """
    if checkpoint is not None:
        path = Path(checkpoint)
        if not path.is_file():
            raise FileFormatError(f"{path}: no such checkpoint file")
        return path
    default = DEFAULT_CHECKPOINT if default is None else default
    if not default.is_file():
        raise NoCheckpointError(default, argument, hint)
    return default


def _plain(value):
    """Numpy scalars/arrays inside metadata become Python numbers/lists (weights_only-safe)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def save_checkpoint(path: str | os.PathLike, model, train_state: dict | None = None,
                    metadata: dict | None = None) -> None:
    """Write ``model`` (a :class:`GPNet`, possibly DDP-wrapped) and optional state atomically."""
    module = getattr(model, "module", model)
    payload = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "gpnet_version": __version__,
        "model_kind": getattr(module, "MODEL_KIND", "gpnet"),
        "model_config": module.config.to_dict(),
        "model_state": {k: v.detach().cpu() for k, v in module.state_dict().items()},
        "train_state": _train_state_plain(train_state),
        "metadata": _plain(metadata or {}),
    }
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)


def _train_state_plain(state):
    if state is None:
        return None
    return {k: (v if k == "optimizer" else _plain(v)) for k, v in state.items()}


def load_checkpoint(path: str | os.PathLike, kind: str | None = "gpnet") -> dict[str, Any]:
    """Read and check a checkpoint file (on the CPU).

    ``kind``: the ``model_kind`` expected (:data:`MODEL_KINDS`; None: any).

    Raises:
        FileFormatError: missing, unreadable, not a gpnet checkpoint, another format version,
            or a checkpoint of another model kind.
    """
    path = Path(path)
    if not path.is_file():
        raise FileFormatError(f"{path}: no such checkpoint file")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        raise FileFormatError(f"{path}: not a readable checkpoint ({type(exc).__name__})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise FileFormatError(f"{path}: not a gpnet checkpoint")
    version = payload.get("format_version")
    if version != FORMAT_VERSION:
        raise FileFormatError(f"{path}: checkpoint format version {version}, this gpnet "
                              f"({__version__}) reads version {FORMAT_VERSION}")
    for key in ("model_config", "model_state"):
        if key not in payload:
            raise FileFormatError(f"{path}: checkpoint lacks {key!r}")
    check_model_kind(payload, kind, str(path))
    return payload


def model_kind(payload: dict) -> str:
    """The ``model_kind`` of a loaded checkpoint (``"gpnet"`` for files that predate the field)."""
    return str(payload.get("model_kind", "gpnet"))


_KIND_NAMES = {"gpnet": "GPNet", "graspnet6dof": "6-DOF-GraspNet-style (graspnet6dof)"}


def check_model_kind(payload: dict, kind: str | None, where: str = "checkpoint") -> None:
    """Raise a one-line :class:`FileFormatError` unless the checkpoint holds a ``kind`` network
    (None: any kind)."""
    found = model_kind(payload)
    if kind is not None and found != kind:
        raise FileFormatError(f"{where}: a {_KIND_NAMES.get(found, repr(found))} checkpoint, not a "
                              f"{_KIND_NAMES.get(kind, repr(kind))} one (it is for the {found!r} planner)")


def model_from_checkpoint(payload_or_path, device: str | torch.device = "cpu"):
    """A :class:`GPNet` in eval mode with the checkpoint's config and weights."""
    from gpnet.model.network import GPNet, GPNetConfig

    payload = payload_or_path if isinstance(payload_or_path, dict) else load_checkpoint(payload_or_path)
    check_model_kind(payload, "gpnet")
    model = GPNet(GPNetConfig.from_dict(payload["model_config"]))
    try:
        model.load_state_dict(payload["model_state"])
    except RuntimeError as exc:
        raise FileFormatError(f"checkpoint weights do not match its config ({str(exc).splitlines()[0]})") from None
    return model.to(device).eval()


def check_device(device: str) -> torch.device:
    """``device`` as a :class:`torch.device`, or an :class:`InputError` naming it (unknown
    name, or CUDA asked for where none is available)."""
    try:
        parsed = torch.device(device)
    except RuntimeError:
        raise InputError(f"device {device!r}: expected cpu, cuda or cuda:N") from None
    if parsed.type == "cuda" and not torch.cuda.is_available():
        raise InputError(f"device {device!r}: CUDA is not available")
    return parsed
