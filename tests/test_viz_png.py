"""Offscreen PNGs of grasps on a mesh and on the observed cloud (headless, Agg)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from gpnet.errors import InputError
from gpnet.grasp import Grasps
from gpnet.viz.markers import outcome_colours
from gpnet.viz.render_png import render_grasps_png


def read_png(path):
    import matplotlib.image

    return matplotlib.image.imread(path)


@pytest.fixture(scope="module")
def scene():
    box = trimesh.creation.box((0.04, 0.06, 0.05))
    box.apply_translation((0, 0, 0.025))
    points = box.sample(1500, seed=0) if "seed" in trimesh.Trimesh.sample.__code__.co_varnames else box.sample(1500)
    # three top-down grasps across the box's x faces
    c1 = np.array([[-0.02, y, 0.04] for y in (-0.02, 0.0, 0.02)])
    c2 = c1 * [-1, 1, 1]
    grasps = Grasps.from_contacts(c1, c2, np.full(3, np.pi / 2), scores=[0.9, 0.5, 0.1])
    return (np.asarray(box.vertices), np.asarray(box.faces)), points, grasps


def coloured_pixels(image) -> int:
    rgb = image[..., :3]
    return int(((rgb.max(axis=-1) - rgb.min(axis=-1)) > 0.25).sum())


def test_png_on_mesh_and_cloud(tmp_path, scene):
    mesh, points, grasps = scene
    path = render_grasps_png(tmp_path / "g.png", grasps, mesh=mesh, points=points, title="box")
    image = read_png(path)
    assert image.shape[:2] == (520, 1000)
    assert coloured_pixels(image) > 200          # the viridis markers are drawn
    none = render_grasps_png(tmp_path / "none.png", grasps, mesh=mesh, points=points, max_grasps=0)
    assert coloured_pixels(read_png(none)) < coloured_pixels(image) / 4


def test_png_coloured_by_outcome_and_single_panel(tmp_path, scene):
    mesh, _, grasps = scene
    path = render_grasps_png(tmp_path / "o.png", grasps, outcome_colours(np.array([0, 1, 0])), mesh=mesh)
    image = read_png(path)[..., :3]
    green = (image[..., 1] > 0.5) & (image[..., 0] < 0.35) & (image[..., 2] < 0.35)
    red = (image[..., 0] > 0.7) & (image[..., 1] < 0.3) & (image[..., 2] < 0.3)
    assert green.sum() > 20 and red.sum() > 10


def test_png_bad_input(tmp_path, scene):
    mesh, points, grasps = scene
    with pytest.raises(InputError, match="nothing to draw"):
        render_grasps_png(tmp_path / "x.png", Grasps.empty())
    with pytest.raises(InputError, match="colours"):
        render_grasps_png(tmp_path / "x.png", grasps, np.zeros((2, 3)), mesh=mesh)
    with pytest.raises(InputError, match="points"):
        render_grasps_png(tmp_path / "x.png", grasps, points=np.full((3, 3), np.nan))
    assert not (tmp_path / "x.png").exists()


def test_outcome_legend_names_the_codes_present(tmp_path, scene):
    from gpnet.viz.markers import outcome_legend

    legend = outcome_legend(np.array([5, 0, 0, 42]), {0: "success", 5: "fallen"})
    assert [label for label, _ in legend] == ["success (2)", "fallen (1)", "other (1)"]
    np.testing.assert_allclose(legend[0][1], outcome_colours(np.array([0]))[0])
    assert [label for label, _ in outcome_legend(np.array([1]))] == ["code 1 (1)"]
    mesh, points, grasps = scene
    outcomes = np.array([0, 1, 5])
    plain = render_grasps_png(tmp_path / "a.png", grasps, outcome_colours(outcomes), mesh=mesh)
    with_legend = render_grasps_png(tmp_path / "b.png", grasps, outcome_colours(outcomes), mesh=mesh,
                                    legend=outcome_legend(outcomes, {0: "success", 1: "ground", 5: "fallen"}))
    a, b = read_png(plain), read_png(with_legend)
    assert a.shape == b.shape and coloured_pixels(b) > coloured_pixels(a)   # the legend's swatches
