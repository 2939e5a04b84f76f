"""Shared fixtures.  Tests that need ``../shared`` use ``shared_dir`` and skip without it."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
_SHARED_CANDIDATES = [Path(os.environ["GPNET_SHARED"])] if os.environ.get("GPNET_SHARED") else []
_SHARED_CANDIDATES.append(REPO.parent / "shared")


def _find_shared() -> Path | None:
    for candidate in _SHARED_CANDIDATES:
        if (candidate / "objects" / "gpnet-train").is_dir():
            return candidate
    return None


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """``../shared`` (or ``$GPNET_SHARED``); the test is skipped when it is absent."""
    found = _find_shared()
    if found is None:
        pytest.skip("../shared is not present (a clone elsewhere lacks it)")
    return found


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def one_torch_thread():
    """One torch thread: faster and steadier than two on a shared 2-core machine."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="session")
def tiny_checkpoint(tmp_path_factory) -> Path:
    """An untrained ``GPNetConfig.tiny()`` checkpoint: tests of the plumbing, not the numbers."""
    import torch

    from gpnet.model.checkpoint import save_checkpoint
    from gpnet.model.network import GPNet, GPNetConfig

    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("ckpt") / "tiny.pt"
    save_checkpoint(path, GPNet(GPNetConfig.tiny()))
    return path
