"""Shared fixtures.

* ``shared_dir``: ``../shared``; tests that take it are marked ``shared`` and skip without it.
* ``rng``, ``one_torch_thread``, ``private_cache``: per-test settings.
* Session-wide inputs, made once and read-only for the tests that take them (a test that
  needs to change one copies it into its own ``tmp_path``): ``tiny_checkpoint``,
  ``synthetic_points``, ``cube_obj``, ``render_meshes``, ``bundled_sources`` and
  ``prepared_bundled``.

Helpers that tests import rather than take as fixtures live beside this file:
``sim_objects`` (prepared boxes, simulator grasps), ``render_scenes`` (the render tests'
meshes and cameras), ``factory_configs`` (small dataset-factory configs), and
``evaluation_fakes``.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from render_scenes import write_render_meshes
from sim_objects import write_part_obj

REPO = Path(__file__).resolve().parents[1]
_SHARED_CANDIDATES = [Path(os.environ["GPNET_SHARED"])] if os.environ.get("GPNET_SHARED") else []
_SHARED_CANDIDATES.append(REPO.parent / "shared")
#: Bundled objects written per seed by ``bundled_sources``: the first of each category.
BUNDLED_COUNT = 7


def _find_shared() -> Path | None:
    for candidate in _SHARED_CANDIDATES:
        if (candidate / "objects" / "gpnet-train").is_dir():
            return candidate
    return None


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items) -> None:
    """Mark every test that takes ``shared_dir`` as ``shared``, so that ``-m "not shared"``
    deselects all of them (tryfirst: before pytest's own ``-m`` selection runs)."""
    for item in items:
        if "shared_dir" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.shared)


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


@pytest.fixture
def private_cache(tmp_path, monkeypatch) -> Path:
    """``$GPNET_CACHE_DIR`` set to an empty folder of the test's own: the decomposition cache
    of ``~/.cache/gpnet`` can neither answer for the test nor be filled by it."""
    cache = tmp_path / "gpnet-cache"
    monkeypatch.setenv("GPNET_CACHE_DIR", str(cache))
    return cache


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


@pytest.fixture(scope="session")
def synthetic_points() -> np.ndarray:
    """``(N, 3)`` float32 observed points (m, world) of ``synthetic_view(4)`` with 800 points
    sampled; read-only (``writeable`` is off), as it is shared by every test taking it."""
    from gpnet.model.synthetic import synthetic_view

    points = synthetic_view(4, num_points=800)["points"]
    points.setflags(write=False)
    return points


@pytest.fixture(scope="session")
def cube_obj(tmp_path_factory) -> Path:
    """``cube.obj``: a 5 cm cube standing on z = 0, centred on the z axis, written as one
    ``o part_0`` group (a GPNet-style mesh), alone in its folder (``cube_obj.parent`` is a
    folder of meshes holding only it)."""
    import trimesh

    mesh = trimesh.creation.box(extents=[0.05, 0.05, 0.05])
    mesh.apply_translation([0.0, 0.0, 0.025])
    return write_part_obj(mesh, tmp_path_factory.mktemp("cube") / "cube.obj")


@pytest.fixture(scope="session")
def render_meshes(tmp_path_factory) -> dict:
    """The render tests' meshes and URDF in one folder (see :func:`render_scenes.write_render_meshes`)."""
    return write_render_meshes(tmp_path_factory.mktemp("render_meshes"))


@pytest.fixture(scope="session")
def bundled_sources(tmp_path_factory):
    """``bundled_sources(seed) -> Path``: a folder of the first :data:`BUNDLED_COUNT` bundled
    objects of ``seed`` (``<category>-s<seed>-000.obj``, one per category), written once
    per session and seed."""
    from gpnet.objects.bundled import bundled_objects

    folders: dict[int, Path] = {}

    def sources(seed: int) -> Path:
        if seed not in folders:
            folders[seed] = bundled_objects(tmp_path_factory.mktemp(f"bundled-s{seed}"), BUNDLED_COUNT, seed)
        return folders[seed]

    return sources


@pytest.fixture(scope="session")
def prepared_bundled(bundled_sources, tmp_path_factory):
    """``prepared_bundled(object_id) -> PreparedObject``: bundled object ``object_id``
    (``<category>-s<seed>-000``) prepared with the default :class:`ObjectConfig`, once per
    session and object, alone in its output folder (``.root.parent`` holds only it)."""
    from gpnet.objects import ObjectConfig, prepare_object
    from gpnet.objects.normalise import NormalisationWarning

    prepared: dict[str, object] = {}

    def prepare(object_id: str):
        if object_id not in prepared:
            seed = int(object_id.rsplit("-", 2)[1].removeprefix("s"))
            source = bundled_sources(seed) / f"{object_id}.obj"
            with warnings.catch_warnings():
                # a size-rule warning is not what the tests taking these objects check
                warnings.simplefilter("ignore", NormalisationWarning)
                prepared[object_id] = prepare_object(source, tmp_path_factory.mktemp(object_id), ObjectConfig(),
                                                      object_id=object_id)
        return prepared[object_id]

    return prepare
