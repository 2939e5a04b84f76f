"""Planners behind one interface, and the benchmark that runs them side by side."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gpnet.errors import ConfigError, InputError
from gpnet.evaluate.benchmark import run_benchmark
from gpnet.evaluate.config import AntipodalPlannerConfig, BenchmarkConfig, RandomPlannerConfig
from gpnet.evaluate.planners import (
    AntipodalPlanner,
    GpnetPlanner,
    Observation,
    RandomPlanner,
    antipodal_pair_mask,
    make_planner,
    observed_normals,
)
from gpnet.evaluate.planners import gripper_boxes, gripper_hits_points, gripper_lowest_z
from gpnet.sim import protocol_spec
from gpnet.grasp import Grasps
from gpnet.gripper import load_gripper

from evaluation_fakes import DictGroundTruth


def sphere_points(rng, n=2000, radius=0.05, centre=(0.0, 0.0, 0.1)):
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.asarray(centre) + radius * d, d


def box_points(rng, n=4000, half=(0.02, 0.03, 0.025), centre=(0.0, 0.0, 0.025)):
    """Points on a box's surface and their exact outward normals."""
    half = np.asarray(half)
    face = rng.integers(0, 6, n)
    axis, sign = face // 2, np.where(face % 2 == 0, -1.0, 1.0)
    pts = rng.uniform(-1, 1, (n, 3)) * half
    pts[np.arange(n), axis] = sign * half[axis]
    normals = np.zeros((n, 3))
    normals[np.arange(n), axis] = sign
    return pts + np.asarray(centre), normals


def test_observed_normals_on_a_sphere(rng):
    pts, true = sphere_points(rng)
    normals = observed_normals(pts, 16)                      # no viewpoint: away from the centroid
    assert np.mean(np.einsum("ij,ij->i", normals, true) > 0.95) > 0.97
    camera = np.array([0.5, 0.0, 0.1])
    visible = pts[:, 0] > 0.01
    towards = observed_normals(pts[visible], 16, camera)
    assert np.all(np.einsum("ij,ij->i", towards, camera - pts[visible]) > 0)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-9)
    with pytest.raises(InputError):
        observed_normals(pts[:2])


def test_antipodal_pair_mask():
    c1, c2 = np.array([[0.0, 0, 0], [0, 0, 0], [0, 0, 0]]), np.array([[0.04, 0, 0], [0.04, 0, 0], [0.2, 0, 0]])
    n1 = np.array([[-1.0, 0, 0], [-1.0, 0, 0], [-1.0, 0, 0]])
    tilted = np.array([np.cos(0.8), np.sin(0.8), 0.0])          # 46° off: outside a γ = 0.5 cone
    n2 = np.array([[1.0, 0, 0], tilted, [1.0, 0, 0]])
    assert antipodal_pair_mask(c1, c2, n1, n2, 0.5, 0.002, 0.085).tolist() == [True, False, False]
    assert antipodal_pair_mask(c1, c2, n1, n2, 1.1, 0.002, 0.085).tolist() == [True, True, False]


def test_gripper_collision_geometry():
    spec = load_gripper()
    centres, half = gripper_boxes(spec)
    assert centres[1, 0] - half[1, 0] == pytest.approx(spec.max_opening / 2)   # inner pad face
    # a top-down grasp (approach −Z world) with its contact midpoint at height h
    h = 0.03
    top_down = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])    # Z up: palm above, approach −Z
    g = Grasps(np.array([[0.0, 0.0, h]]), top_down[None])
    # the fingertips are the lowest point: h + offset − pad half-height
    assert gripper_lowest_z(g, spec)[0] == pytest.approx(h + spec.centre_offset - spec.pad_size[2] / 2)
    tilted = Grasps(np.array([[0.0, 0.0, h]]), (Rotation.from_euler("y", 30, degrees=True).as_matrix())[None])
    assert gripper_lowest_z(tilted, spec)[0] < gripper_lowest_z(g, spec)[0]
    # a point inside the right finger's box is a hit; one between the fingers is not
    origin = g.centres[0] + spec.centre_offset * np.array([0, 0, 1.0])
    in_finger = origin + centres[1] + [0.001, 0.002, -0.01]
    between = origin + [0.03, 0.0, 0.0]
    cloud = np.random.default_rng(0).uniform(-0.3, -0.2, (50, 3))  # far-away clutter
    assert gripper_hits_points(g, spec, np.vstack([cloud, in_finger]))[0]
    assert not gripper_hits_points(g, spec, np.vstack([cloud, between]))[0]
    assert not gripper_hits_points(g, spec, cloud)[0]


def fake_scorer(contacts, normals, friction, mass_center):
    """Deterministic stand-in for Ferrari–Canny: closer to the mass centre is better."""
    return -np.linalg.norm(contacts.mean(axis=1) - mass_center, axis=1)


def test_antipodal_planner_on_a_box_cloud(rng):
    pts, _ = box_points(rng)
    obs = Observation("box", pts)
    cfg = AntipodalPlannerConfig(n_grasps=300, pitches_per_pair=10, pair_batch=20_000)
    planner = AntipodalPlanner(cfg, seed=3, scorer=fake_scorer)
    grasps, timing = planner.plan(obs)
    assert len(grasps) == 300                 # rounds make up for the grasps collision checks drop
    assert set(timing) >= {"total_s", "normals_s", "sampling_s", "scoring_s", "collision_s"}
    spec = load_gripper()
    assert np.all(gripper_lowest_z(grasps, spec) >= cfg.table_clearance)
    assert not gripper_hits_points(grasps, spec, pts).any()
    unchecked, _ = AntipodalPlanner(cfg.replace(collision_check=False), seed=3, scorer=fake_scorer).plan(obs)
    assert len(unchecked) == 300
    assert gripper_hits_points(unchecked, spec, pts).any() or (gripper_lowest_z(unchecked, spec) < 0).any()
    assert np.all(np.diff(grasps.scores) <= 0)
    assert cfg.max_width is None                            # the gripper's opening bounds the widths
    assert np.all((grasps.widths >= cfg.min_width) & (grasps.widths <= spec.max_opening))
    # contacts are observed points; every grasp approaches from above and is in its pair's group
    assert np.all(grasps.rotations[:, 2, 2] >= -1e-9)
    assert np.all(grasps.centres[:, 2] >= cfg.min_centre_height - 1e-12)
    _, counts = np.unique(grasps.groups, return_counts=True)
    assert counts.max() <= cfg.pitches_per_pair
    # contacts are observed points, antipodal under the cloud's estimated normals
    index = {tuple(p): i for i, p in enumerate(pts)}
    i1 = np.array([index[tuple(c)] for c in grasps.contacts[:, 0]])
    i2 = np.array([index[tuple(c)] for c in grasps.contacts[:, 1]])
    normals = observed_normals(pts, cfg.normal_neighbours)
    assert antipodal_pair_mask(pts[i1], pts[i2], normals[i1], normals[i2], cfg.friction, cfg.min_width,
                               spec.max_opening).all()
    # a box's antipodal pairs lie on opposite faces: most closing axes are near a box axis
    # (PCA normals are blurred at the box's edges, hence "most" and the 10° slack)
    x_axes = np.abs(grasps.rotations[:, :, 0])
    assert np.mean(x_axes.max(axis=1) > np.cos(np.arctan(0.5) + np.radians(10))) > 0.8
    again, _ = AntipodalPlanner(cfg, seed=3, scorer=fake_scorer).plan(obs)
    np.testing.assert_array_equal(again.centres, grasps.centres)


def test_antipodal_planner_with_ferrari_canny(rng):
    pts, _ = box_points(rng, n=3000)
    cfg = AntipodalPlannerConfig(n_grasps=40, pitches_per_pair=4, pair_batch=20_000)
    grasps, timing = AntipodalPlanner(cfg, seed=1).plan(Observation("box", pts))
    assert len(grasps) == 40 and timing["n_pairs"] >= 30     # rounds continue until 40 survive
    assert np.all(np.diff(grasps.scores) <= 0)
    assert grasps.scores[0] > 0          # the best pair of a box is in force closure


def test_random_planner(rng):
    pts, _ = sphere_points(rng, 500)
    obs = Observation("s", pts, view=2)
    planner = RandomPlanner(RandomPlannerConfig(n_grasps=1000), seed=5)
    grasps, timing = planner.plan(obs)
    assert len(grasps) == 1000 and timing["total_s"] >= 0
    assert np.all(grasps.rotations[:, 2, 2] >= 0)
    assert np.all(np.diff(grasps.scores) <= 0)
    same, _ = RandomPlanner(RandomPlannerConfig(n_grasps=1000), seed=5).plan(obs)
    other, _ = RandomPlanner(RandomPlannerConfig(n_grasps=1000), seed=5).plan(Observation("s", pts, view=3))
    np.testing.assert_array_equal(same.centres, grasps.centres)
    assert not np.allclose(other.centres, grasps.centres)


def test_gpnet_planner_calls_predict_and_ranks():
    seen = {}

    def predict(points, checkpoint=None):
        seen["n"], seen["checkpoint"] = len(points), checkpoint
        return Grasps(np.zeros((3, 3)), np.repeat(np.eye(3)[None], 3, axis=0), scores=[0.1, 0.9, 0.5])

    ticks = iter([10.0, 12.5])
    planner = GpnetPlanner("ckpt.pt", predict=predict, clock=lambda: next(ticks))
    grasps, timing = planner.plan(Observation("o", np.zeros((7, 3))))
    assert seen == {"n": 7, "checkpoint": "ckpt.pt"}
    assert grasps.scores.tolist() == [0.9, 0.5, 0.1] and timing == {"total_s": 2.5}


def test_observation_and_config_validation():
    with pytest.raises(InputError, match="points must be"):
        Observation("o", np.zeros((4, 2)))
    with pytest.raises(InputError, match="non-finite"):
        Observation("o", np.full((4, 3), np.nan))
    with pytest.raises(ConfigError, match="min_width"):
        AntipodalPlannerConfig(min_width=0.1, max_width=0.085)
    with pytest.raises(ConfigError, match="unknown planner"):
        BenchmarkConfig(planners=("gpd",))
    with pytest.raises(InputError, match="unknown planner"):
        make_planner("gpd", 10)
    cfg = BenchmarkConfig(n_grasps=50)
    assert BenchmarkConfig.from_dict(cfg.to_dict()) == cfg


class FixedPlanner:
    """Returns the same grasps for every observation, with a fixed time."""

    def __init__(self, name, grasps, seconds):
        self.name, self.grasps, self.seconds = name, grasps, seconds

    def plan(self, observation):
        return self.grasps, {"total_s": self.seconds}


class AllSucceed:
    status_names = protocol_spec("gpnet").names
    success_code = 0

    def simulate(self, object_id, grasps):
        return np.zeros(len(grasps), int)


def test_benchmark_runs_every_planner_on_the_same_views():
    eye = np.repeat(np.eye(3)[None], 4, axis=0)
    positives = Grasps(np.array([[0.0, 0, 0.05], [0.2, 0, 0.05], [0.4, 0, 0.05], [0.6, 0, 0.05]]), eye)
    good = Grasps(positives.centres, eye, scores=[4.0, 3.0, 2.0, 1.0])
    bad = Grasps(positives.centres + 0.1, eye, scores=[4.0, 3.0, 2.0, 1.0])
    observations = [Observation("a", np.zeros((5, 3)), view=0), Observation("a", np.zeros((5, 3)), view=1),
                    Observation("b", np.zeros((5, 3)), view=0)]
    gt = DictGroundTruth({"a": (positives, np.ones(4, bool)), "b": (positives, np.ones(4, bool))})
    planners = [FixedPlanner("good", good, 0.5), FixedPlanner("bad", bad, 2.0), FixedPlanner("none", Grasps.empty(), 0.1)]
    result = run_benchmark(observations, planners, gt, BenchmarkConfig(n_grasps=4), simulator=AllSucceed())
    rows = {r["planner"]: r for r in result.table()}
    # GPNet's rule on 4 predictions: top 1, 1, 2, 4 -> each covers that many of the 4 positives
    assert rows["good"]["success"] == [100.0] * 4 and rows["good"]["coverage"] == [25.0, 25.0, 50.0, 100.0]
    assert rows["bad"]["success"] == [0.0] * 4
    assert rows["none"]["success"] == [0.0] * 4 and rows["none"]["coverage"] == [0.0] * 4
    assert rows["good"]["mean_s"] == 0.5 and rows["good"]["seconds_per_10k"] == pytest.approx(0.5 * 10_000 / 4)
    # the time per 10k is per grasp asked for, not per grasp that survived the planner's filters
    assert rows["none"]["mean_grasps"] == 0 and rows["none"]["seconds_per_10k"] == pytest.approx(0.1 * 10_000 / 4)
    assert rows["good"]["sim_success"] == [100.0] * 4 and rows["none"]["sim_success"] == [0.0] * 4
    assert result.runs[0].labels == ("a/view0", "a/view1", "b/view0")
    with pytest.raises(InputError, match="unknown to the ground truth"):
        run_benchmark([Observation("zz", np.zeros((5, 3)))], planners, gt)


@pytest.mark.usefixtures("one_torch_thread")
def test_gpnet_planner_with_a_real_tiny_checkpoint(tiny_checkpoint, synthetic_points):
    from gpnet.model.inference import PredictConfig

    points = np.asarray(synthetic_points, dtype=np.float64)
    planner = make_planner("gpnet", 500, seed=0, checkpoint=tiny_checkpoint)
    grasps, timing = planner.plan(Observation("synthetic", points))
    # no thresholds, friction-cone check or NMS (the untrained net's axes fail them): many
    # grasps, so the ranking check below compares something
    loose = GpnetPlanner(tiny_checkpoint, predict_config=PredictConfig(max_proposals=500, seed=0, score_threshold=0.0,
                                                                       antipodal_threshold=0.0, friction_cone_deg=0.0,
                                                                       nms=False))
    ranked, loose_timing = loose.plan(Observation("synthetic", points))
    assert isinstance(grasps, Grasps) and len(grasps) > 0 and np.all(np.diff(grasps.scores) <= 0)
    assert {"total_s", "backbone_s", "proposals_s", "scoring_s"} <= set(timing)
    assert timing["total_s"] >= timing["backbone_s"] > 0
    assert len(ranked) >= 5 and len(ranked) >= len(grasps) and np.all(np.diff(ranked.scores) <= 0)
    assert ranked.scores[0] > ranked.scores[-1]
    assert loose_timing["total_s"] >= loose_timing["backbone_s"] > 0


def test_planners_on_a_nearly_empty_view():
    obs = Observation("o", np.zeros((2, 3)))
    grasps, timing = AntipodalPlanner(AntipodalPlannerConfig(n_grasps=10), scorer=fake_scorer).plan(obs)
    assert len(grasps) == 0 and timing["n_pairs"] == 0
    grasps, _ = RandomPlanner(RandomPlannerConfig(n_grasps=10)).plan(Observation("o", np.zeros((0, 3))))
    assert len(grasps) == 0


def test_benchmark_observations_are_taken_like_the_training_clouds(tmp_path):
    """benchmark-planners renders 320x240 views and keeps every pixel above the table inside
    the workspace (the dataset factory's selection), not an instance mask at 640x480."""
    import trimesh

    from gpnet.evaluate.benchmark import render_observations

    box = trimesh.creation.box(extents=(0.05, 0.04, 0.08))
    box.apply_translation([0.0, 0.0, 0.04])                       # standing on z = 0
    box.export(tmp_path / "box.obj")
    obs = render_observations(tmp_path, ["box"], n_views=2, seed=0)
    assert [o.view for o in obs] == [0, 1]
    for o in obs:
        pts = o.points
        assert len(pts) > 200
        assert pts[:, 2].min() > 0.002                             # the table is removed
        # every point lies on the box (within the depth resolution)
        inside = np.abs(pts - [0.0, 0.0, 0.04]) <= np.array([0.025, 0.02, 0.04]) + 1e-3
        assert inside.all()
    # the pixel count follows the 320x240 default (a 640x480 view would give ~4x more points)
    from gpnet.render import ViewConfig

    big = render_observations(tmp_path, ["box"], n_views=1, seed=0, view_config=ViewConfig(width=640, height=480))
    assert len(big[0].points) > 3 * len(obs[0].points)
