"""Gripper marker geometry (from the gripper description) and colours."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gpnet.errors import InputError
from gpnet.grasp import SIMULATOR_CENTRE_OFFSET, Grasps
from gpnet.gripper import load_gripper
from gpnet.viz.markers import NAN_COLOUR, marker_segments, marker_skeleton, outcome_colours, score_colours


@pytest.fixture(scope="module")
def spec():
    return load_gripper()


def test_skeleton_follows_the_gripper_description(spec):
    s = marker_skeleton(spec)
    h = spec.pad_size[2] / 2
    np.testing.assert_allclose(s[0], [[-spec.max_opening / 2, 0, -h], [-spec.max_opening / 2, 0, h]])
    np.testing.assert_allclose(s[1], [[spec.max_opening / 2, 0, -h], [spec.max_opening / 2, 0, h]])
    np.testing.assert_allclose(s[3, 1], [0, 0, spec.palm_centre_z])
    assert marker_skeleton(spec, 0.04)[1, 0, 0] == pytest.approx(0.02)


def test_marker_segments_are_placed_in_the_simulator_frame(spec):
    r = Rotation.from_euler("xyz", [100, 20, 35], degrees=True).as_matrix()
    g = Grasps(np.array([[0.01, 0.02, 0.05]]), r[None], widths=[0.03])
    seg = marker_segments(g, spec)
    assert seg.shape == (1, 4, 2, 3)
    origin = g.centres[0] + spec.centre_offset * r[:, 2]
    assert spec.centre_offset == pytest.approx(SIMULATOR_CENTRE_OFFSET)
    # fingertips: origin ± w/2 along X, pad half-height back along the approach (−Z)
    h = spec.pad_size[2] / 2
    np.testing.assert_allclose(seg[0, 0, 0], origin - 0.015 * r[:, 0] - h * r[:, 2], atol=1e-12)
    np.testing.assert_allclose(seg[0, 1, 0], origin + 0.015 * r[:, 0] - h * r[:, 2], atol=1e-12)
    # the fingertips' midpoint lies 0.009 m below the contact midpoint along the approach axis
    tip_mid = seg[0, :2, 0].mean(axis=0)
    np.testing.assert_allclose(tip_mid, g.centres[0] + (spec.centre_offset - h) * r[:, 2], atol=1e-12)
    full = marker_segments(g.replace(widths=np.array([np.nan])), spec)
    assert np.linalg.norm(full[0, 1, 0] - full[0, 0, 0]) == pytest.approx(spec.max_opening)
    assert marker_segments(Grasps.empty(), spec).shape == (0, 4, 2, 3)


def test_colours():
    c = score_colours(np.array([0.0, 0.5, 1.0, np.nan]))
    assert c.shape == (4, 3) and np.all((c >= 0) & (c <= 1))
    np.testing.assert_allclose(c[3], NAN_COLOUR)
    assert not np.allclose(c[0], c[2])
    same = score_colours(np.array([2.0, 2.0]))
    np.testing.assert_allclose(same[0], same[1])
    o = outcome_colours(np.array([0, 1, 0, 99]))
    np.testing.assert_allclose(o[0], o[2])
    assert o[0][1] > o[0][0] and not np.allclose(o[0], o[1])    # success is green, failure is not
    np.testing.assert_allclose(o[3], NAN_COLOUR)
    with pytest.raises(InputError):
        outcome_colours(np.array([np.nan]))
