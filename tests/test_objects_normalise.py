"""gpnet.objects.normalise: the seed's size rule, its policies, and the object frame."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from gpnet.objects.normalise import normalisation_scale, normalise_mesh

MIN, MAX = 0.060, 0.150
extents_st = st.lists(st.floats(1e-4, 1e4), min_size=3, max_size=3).map(np.array)


@settings(max_examples=200, deadline=None)
@given(extents=extents_st, policy=st.sampled_from(["clamp", "fit"]))
def test_rule_met_when_feasible_else_longest_rule_and_warning(extents, policy):
    scale, warning = normalisation_scale(extents, MIN, MAX, policy)
    scaled = extents * scale
    assert scaled.max() < MAX
    if extents.max() / extents.min() < (MAX / MIN) * (1 - 3e-3):
        assert warning is None
        assert scaled.min() > MIN
    elif extents.max() / extents.min() > MAX / MIN:
        assert warning is not None and "aspect ratio" in warning
        assert scaled.max() == pytest.approx(MAX * (1 - 1e-3))


@settings(max_examples=100, deadline=None)
@given(extents=extents_st, units=st.sampled_from([1e-3, 1e-2, 1.0, 25.4e-3]))
def test_fit_policy_does_not_depend_on_units(extents, units):
    a, _ = normalisation_scale(extents, MIN, MAX, "fit")
    b, _ = normalisation_scale(extents / units, MIN, MAX, "fit")
    assert extents * a == pytest.approx(extents / units * b, rel=1e-9)


def test_clamp_keeps_in_range_sizes_and_moves_others_just_inside():
    assert normalisation_scale(np.array([0.07, 0.1, 0.14]), MIN, MAX, "clamp") == (1.0, None)
    big, _ = normalisation_scale(np.array([70.0, 100.0, 140.0]), MIN, MAX, "clamp")  # millimetres
    assert 140 * big == pytest.approx(MAX * (1 - 1e-3))
    small, _ = normalisation_scale(np.array([0.03, 0.04, 0.05]), MIN, MAX, "clamp")
    assert 0.03 * small == pytest.approx(MIN * (1 + 1e-3))


def test_none_policy_warns_out_of_range():
    assert normalisation_scale(np.array([0.07, 0.1, 0.14]), MIN, MAX, "none") == (1.0, None)
    scale, warning = normalisation_scale(np.array([7.0, 10.0, 14.0]), MIN, MAX, "none")
    assert scale == 1.0 and "size rule not met" in warning


def test_normalised_mesh_is_centred_and_keeps_aspect():
    mesh = trimesh.creation.box(extents=(80.0, 100.0, 120.0))  # a box modelled in mm
    mesh.apply_translation([500.0, -20.0, 60.0])
    out, scale, translation, warning = normalise_mesh(mesh, MIN, MAX)
    assert warning is None
    assert np.allclose(out.bounds.mean(axis=0), 0.0, atol=1e-12)
    assert out.extents / out.extents.max() == pytest.approx(mesh.extents / mesh.extents.max())
    assert np.allclose(scale * mesh.vertices + translation, out.vertices)
    assert out.extents.max() < MAX and out.extents.min() > MIN


def test_bad_extents_raise():
    with pytest.raises(ValueError):
        normalisation_scale(np.array([0.0, 1.0, 1.0]), MIN, MAX)
    with pytest.raises(ValueError):
        normalisation_scale(np.array([1.0, 1.0, 1.0]), MIN, MAX, "stretch")
