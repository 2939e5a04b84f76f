"""Inference: predict from points / depth / files, NMS, the CLI, and clear errors."""

import math

import numpy as np
import pytest
import torch

import gpnet
from gpnet.errors import FileFormatError, InputError
from gpnet.grasp import Grasps, pairwise_centre_distance, pairwise_rotation_distance, read_grasp_sets
from gpnet.model.inference import PredictConfig, nms, points_from_depth, predict, read_cloud

ALL = PredictConfig(antipodal_threshold=0.0, score_threshold=0.0, nms=False, collision_check=False, max_occluded=1.0)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_predict_returns_ranked_valid_grasps(tiny_checkpoint, synthetic_points):
    timings = {}
    g = predict(synthetic_points, checkpoint=tiny_checkpoint, config=ALL, timings=timings)
    assert isinstance(g, Grasps) and len(g) > 0
    assert np.all(np.diff(g.scores) <= 0) and np.all((g.scores >= 0) & (g.scores <= 1))
    assert np.all(g.widths < 0.085)
    np.testing.assert_allclose(g.widths, np.linalg.norm(g.contacts[:, 1] - g.contacts[:, 0], axis=1))
    np.testing.assert_allclose(g.centres, g.contacts.mean(1), atol=1e-9)
    # the first contact is an observed point
    d = np.linalg.norm(g.contacts[:, 0][:, None] - synthetic_points[None].astype(np.float64), axis=-1).min(1)
    assert d.max() < 1e-6
    assert np.all(g.pitches() >= -1e-9) and np.all(g.pitches() <= math.pi + 1e-9)
    assert {"backbone", "proposals", "scoring", "nms"} <= set(timings)
    assert timings["num_proposals"] <= ALL.max_proposals
    # thresholds filter; the same call is deterministic
    strict = predict(synthetic_points, checkpoint=tiny_checkpoint, config=PredictConfig(antipodal_threshold=0.5, score_threshold=0.5,
                                                                    nms=False))
    assert len(strict) <= len(g) and np.all(strict.scores >= 0.5)
    again = predict(synthetic_points, checkpoint=tiny_checkpoint, config=ALL)
    np.testing.assert_array_equal(again.centres, g.centres)
    assert len(gpnet.predict(synthetic_points, checkpoint=tiny_checkpoint, config=ALL)) == len(g)


def test_nms_suppresses_near_and_similar_only():
    rng = np.random.default_rng(0)
    c1 = rng.uniform(-0.05, 0.05, (300, 3)) + [0, 0, 0.08]
    c2 = c1 + rng.normal(0, 1, (300, 3)) * 0.03
    grasps = Grasps.from_contacts(c1, c2, rng.uniform(0, np.pi, 300), scores=rng.uniform(0, 1, 300))
    keep = nms(grasps, 0.04, math.radians(60))
    kept = grasps[keep]
    assert np.all(np.diff(kept.scores) <= 0) and kept.scores[0] == grasps.scores.max()
    close = pairwise_centre_distance(kept.centres, kept.centres) < 0.04
    similar = pairwise_rotation_distance(kept.rotations, kept.rotations) < math.radians(60)
    np.fill_diagonal(close, False)
    assert not np.any(close & similar)
    # every suppressed grasp has a better kept neighbour
    dropped = np.setdiff1d(np.arange(len(grasps)), keep)
    dc = pairwise_centre_distance(grasps.centres[dropped], kept.centres) < 0.04
    dr = pairwise_rotation_distance(grasps.rotations[dropped], kept.rotations) < math.radians(60)
    better = grasps.scores[dropped][:, None] <= kept.scores[None]
    assert np.all(np.any(dc & dr & better, axis=1))
    assert len(nms(Grasps.empty())) == 0


def test_predict_from_depth_matches_points(tiny_checkpoint):
    # a flat square patch 0.3 m below a camera looking straight down (OpenCV: +Z forward)
    depth = np.zeros((60, 80))
    depth[10:50, 20:60] = 0.3
    fx = fy = 200.0
    cx, cy = 40.0, 30.0
    pose = np.eye(4)
    pose[:3, :3] = np.diag([1.0, -1.0, -1.0])  # camera +Z = world −Z
    pose[:3, 3] = [0.0, 0.0, 0.35]
    pts = points_from_depth(depth, (fx, fy, cx, cy), pose)
    assert pts.shape == (1600, 3)
    np.testing.assert_allclose(pts[:, 2], 0.05)
    v, u = 10, 20
    np.testing.assert_allclose(pts[0, :2], [(u - cx) / fx * 0.3, -(v - cy) / fy * 0.3])
    k = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]])
    np.testing.assert_allclose(points_from_depth(depth, k, pose), pts)
    no_cone = ALL.replace(friction_cone_deg=0.0, axis_snap_deg=0.0)  # nothing that uses the normals
    a = predict(depth=depth, intrinsics=(fx, fy, cx, cy), camera_pose=pose, checkpoint=tiny_checkpoint, config=no_cone)
    b = predict(pts, checkpoint=tiny_checkpoint, config=no_cone)
    assert len(a) > 0
    np.testing.assert_allclose(a.centres, b.centres)
    # a depth image brings its camera to the friction-cone check too (normals face the camera)
    a = predict(depth=depth, intrinsics=(fx, fy, cx, cy), camera_pose=pose, checkpoint=tiny_checkpoint, config=ALL)
    b = predict(pts, checkpoint=tiny_checkpoint, config=ALL, camera_position=pose[:3, 3])
    np.testing.assert_allclose(a.centres, b.centres)
    centres_above = predict(pts, checkpoint=tiny_checkpoint, config=no_cone).centres[:, 2] > 0.05
    # on the flat patch seen from above the inward normal points down: no grasp whose centre
    # lies above the patch passes with the camera-facing normals (here: none at all passes),
    # while without the camera some do -- so the depth image did bring its camera
    assert centres_above.any() and not (a.centres[:, 2] > 0.05).any()
    assert len(a) == len(b) == 0 < len(predict(pts, checkpoint=tiny_checkpoint, config=ALL))
    # a depth image brings its camera: the occlusion check runs from the camera's position
    # (friction-cone check off: with the camera it removes every grasp of this patch, above)
    occluding = no_cone.replace(max_occluded=0.0)
    a = predict(depth=depth, intrinsics=(fx, fy, cx, cy), camera_pose=pose, checkpoint=tiny_checkpoint, config=occluding)
    b = predict(pts, checkpoint=tiny_checkpoint, config=occluding, camera_position=pose[:3, 3])
    unchecked = predict(pts, checkpoint=tiny_checkpoint, config=occluding)
    assert len(a) == len(b) > 0
    assert len(a) < len(unchecked) or not np.allclose(a.scores, unchecked.scores)
    np.testing.assert_allclose(a.centres, b.centres)
    np.testing.assert_allclose(a.scores, b.scores)


def test_cloud_files(tmp_path, synthetic_points, tiny_checkpoint):
    np.save(tmp_path / "c.npy", synthetic_points)
    np.savez(tmp_path / "c.npz", points=synthetic_points)
    np.savetxt(tmp_path / "c.xyz", synthetic_points)
    np.savetxt(tmp_path / "c.csv", synthetic_points, delimiter=",")
    for name in ("c.npy", "c.npz", "c.xyz", "c.csv"):
        np.testing.assert_allclose(read_cloud(tmp_path / name), synthetic_points, rtol=1e-6, atol=1e-7)
    g = predict(cloud=tmp_path / "c.npy", checkpoint=tiny_checkpoint, config=ALL)
    assert len(g) > 0
    with pytest.raises(FileFormatError, match="no such"):
        read_cloud(tmp_path / "missing.npy")
    (tmp_path / "bad.npy").write_bytes(b"nope")
    with pytest.raises(FileFormatError, match="bad.npy"):
        read_cloud(tmp_path / "bad.npy")
    (tmp_path / "c.obj").write_text("v 0 0 0\n")
    with pytest.raises(FileFormatError, match="unknown point-cloud format"):
        read_cloud(tmp_path / "c.obj")


def test_bad_inputs_give_clear_errors(tiny_checkpoint, synthetic_points, tmp_path):
    with pytest.raises(InputError, match="empty"):
        predict(np.zeros((0, 3)), checkpoint=tiny_checkpoint)
    nan = synthetic_points.copy()
    nan[5] = np.nan
    with pytest.raises(InputError, match="non-finite"):
        predict(nan, checkpoint=tiny_checkpoint)
    with pytest.raises(InputError, match="at least"):
        predict(synthetic_points[:40], checkpoint=tiny_checkpoint)  # tiny config: at least 256 // 4
    with pytest.raises(InputError, match="exactly one"):
        predict(synthetic_points, cloud="x.npy", checkpoint=tiny_checkpoint)
    with pytest.raises(InputError, match="intrinsics"):
        predict(depth=np.ones((4, 4)), checkpoint=tiny_checkpoint)
    payload = torch.load(tiny_checkpoint, weights_only=True)
    payload["format_version"] = 99
    torch.save(payload, tmp_path / "v99.pt")
    with pytest.raises(FileFormatError, match="format version 99"):
        predict(synthetic_points, checkpoint=tmp_path / "v99.pt")
    with pytest.raises(InputError, match="device"):
        predict(synthetic_points, checkpoint=tiny_checkpoint, device="gpu0")


def test_cli_predict_writes_both_formats(tmp_path, tiny_checkpoint, synthetic_points):
    from gpnet.cli.main import main

    np.save(tmp_path / "cloud.npy", synthetic_points)
    for name in ("grasps.txt", "grasps.h5"):
        out = tmp_path / name
        assert main(["predict", "--cloud", str(tmp_path / "cloud.npy"), "--checkpoint", str(tiny_checkpoint), "--out", str(out),
                     "--max-grasps", "20"]) == 0
        sets = read_grasp_sets(out)
        assert list(sets) == ["cloud"] and len(sets["cloud"]) <= 20
    direct = predict(synthetic_points, checkpoint=tiny_checkpoint, config=PredictConfig(max_grasps=20))
    text = read_grasp_sets(tmp_path / "grasps.txt")["cloud"]
    assert len(text) == len(direct) > 0          # the default filters leave grasps to compare
    np.testing.assert_allclose(text.centres, direct.centres, atol=1e-9)
    h5 = read_grasp_sets(tmp_path / "grasps.h5")["cloud"]
    assert len(h5) == len(direct)
    np.testing.assert_allclose(h5.centres, direct.centres, atol=1e-9)
    assert main(["predict", "--cloud", str(tmp_path / "nope.npy"), "--checkpoint", str(tiny_checkpoint),
                 "--out", str(tmp_path / "x.txt")]) == 1
    assert main(["predict", "--out", str(tmp_path / "x.txt")]) == 1


def _top_down_view():
    """A 0.08 m square box top at z = 0.05 seen from 0.35 m straight above (OpenCV camera)."""
    from gpnet.render.camera import Camera, Intrinsics

    h, w, f = 60, 80, 200.0
    depth = np.full((h, w), 0.35, dtype=np.float32)  # the table
    mask = np.full((h, w), -2, dtype=np.int32)
    depth[10:50, 20:60] = 0.30
    mask[10:50, 20:60] = 0
    pose = np.eye(4)
    pose[:3, :3] = np.diag([1.0, -1.0, -1.0])
    pose[:3, 3] = [0.0, 0.0, 0.35]
    return depth, mask, Camera(Intrinsics(f, f, 40.0, 30.0, w, h), pose), pose


def test_cli_predict_from_rendered_object_and_depth(tmp_path, tiny_checkpoint):
    from gpnet.cli.main import main
    from gpnet.render.files import write_view
    from gpnet.render.pybullet_renderer import View
    from gpnet.render.pointcloud import object_points

    depth, mask, camera, pose = _top_down_view()
    view = View(depth=depth, rgb=np.zeros(depth.shape + (3,), np.uint8), mask=mask, camera=camera)
    write_view(tmp_path / "obj" / "views" / "000", view, previews=False)
    # the tiny test network's grasps are not antipodal: the friction-cone check is off here
    assert main(["predict", "--object", str(tmp_path / "obj"), "--view", "0", "--checkpoint", str(tiny_checkpoint),
                 "--out", str(tmp_path / "a.txt"), "--no-nms", "--friction-cone", "0"]) == 0
    direct = predict(object_points(view), checkpoint=tiny_checkpoint, config=PredictConfig(nms=False, friction_cone_deg=0.0),
                     camera_position=camera.position)  # the CLI knows the folder's camera
    assert len(direct) > 0
    np.testing.assert_allclose(read_grasp_sets(tmp_path / "a.txt")["obj"].centres, direct.centres, atol=1e-9)
    np.save(tmp_path / "depth.npy", np.where(mask == 0, depth, 0).astype(np.float32))
    np.save(tmp_path / "pose.npy", pose)
    assert main(["predict", "--depth", str(tmp_path / "depth.npy"), "--intrinsics", "200,200,40,30",
                 "--camera-pose", str(tmp_path / "pose.npy"), "--checkpoint", str(tiny_checkpoint), "--no-nms",
                 "--friction-cone", "0", "--out", str(tmp_path / "b.h5")]) == 0
    np.testing.assert_allclose(read_grasp_sets(tmp_path / "b.h5")["depth"].centres, direct.centres, atol=1e-6)
    assert main(["predict", "--object", str(tmp_path / "obj"), "--view", "3", "--checkpoint", str(tiny_checkpoint),
                 "--out", str(tmp_path / "c.txt")]) == 1


def test_friction_cone_check_keeps_axes_along_the_inward_normal(tiny_checkpoint, synthetic_points):
    from gpnet.model.inference import inside_friction_cone

    rng = np.random.default_rng(0)
    d = rng.normal(size=(600, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    centre = np.array([0.0, 0.0, 0.08])
    sphere = torch.tensor(centre + 0.04 * d)
    idx = torch.arange(0, 600, 10)
    p = sphere[idx].numpy()
    inward = torch.tensor(p + 0.5 * (centre - p))                      # towards the sphere's centre
    tangent_dir = np.cross(centre - p, [0.3, 0.5, 0.8])
    tangent = torch.tensor(p + 0.02 * tangent_dir / np.linalg.norm(tangent_dir, axis=1, keepdims=True))
    outward = torch.tensor(p - 0.5 * (centre - p))
    assert inside_friction_cone(sphere, idx, inward, 30.0).all()
    assert not inside_friction_cone(sphere, idx, tangent, 30.0).any()
    assert not inside_friction_cone(sphere, idx, outward, 30.0).any()
    assert inside_friction_cone(sphere, idx, tangent, 100.0).all()    # a wide cone takes the tangent
    # in predict: every kept grasp passes, and the check only removes grasps
    loose = PredictConfig(antipodal_threshold=0.0, score_threshold=0.0, nms=False, collision_check=False,
                          friction_cone_deg=0.0, friction_cone_tolerance=0.0, normal_radius=0.0)
    everything = predict(synthetic_points, checkpoint=tiny_checkpoint, config=loose)
    checked = predict(synthetic_points, checkpoint=tiny_checkpoint, config=loose.replace(friction_cone_deg=60.0))
    assert 0 < len(checked) < len(everything)
    from gpnet.model.inference import load_model
    from gpnet.model.network import prepare_cloud

    x = prepare_cloud(synthetic_points, load_model(tiny_checkpoint).config).double()          # the cloud predict saw
    near = torch.cdist(torch.tensor(checked.contacts[:, 0]), x).argmin(1)
    assert inside_friction_cone(x, near, torch.tensor(checked.centres), 60.0 + 1.0).all()
    with pytest.raises(Exception, match="friction_cone_deg"):
        PredictConfig(friction_cone_deg=-1.0)


def test_friction_cone_tolerance_widens_the_apex_by_a_disc():
    """A flat patch z = 0 seen from above (inward normal -Z): a centre 2 mm deep and 3 mm to the
    side (a thin wall's grasp from an observed point off the contact) is 56° off the normal,
    out of a 30° cone, yet within tan(30°)·2 mm + 3.5 mm of the normal line."""
    from gpnet.model.inference import inside_friction_cone

    g = np.linspace(-0.01, 0.01, 21)
    patch = torch.tensor(np.stack(np.meshgrid(g, g, [0.0]), -1).reshape(-1, 3))
    idx = torch.tensor([220] * 5)                                     # the patch's middle point
    centres = torch.tensor([[0.003, 0.0, -0.002],    # thin wall: in only with the tolerance
                            [0.0, 0.0, -0.002],      # along the normal: in either way
                            [0.003, 0.0, 0.002],     # outward: never
                            [0.03, 0.0, -0.02],      # 56° off, far from the apex: out either way
                            [0.0045, 0.0, -0.0015]])  # 4.5 mm > tan(30°)·1.5 mm + 3.5 mm = 4.37 mm: out
    camera = np.array([0.0, 0.0, 0.5])
    plain = inside_friction_cone(patch, idx, centres, 30.0, camera_position=camera)
    wide = inside_friction_cone(patch, idx, centres, 30.0, camera_position=camera, tolerance=0.0035)
    assert plain.tolist() == [False, True, False, False, False]
    assert wide.tolist() == [True, True, False, False, False]
    with pytest.raises(Exception, match="friction_cone_tolerance"):
        PredictConfig(friction_cone_tolerance=-0.001)


def test_snap_with_tolerance_turns_thin_wall_axes_onto_the_normal_keeping_the_depth():
    """The patch of the tolerance test: with the tolerance, the thin wall's centre (2 mm deep,
    3 mm aside, 56° off) is snapped onto the normal at its depth, 2 mm; without it, it stays;
    a centre within the angle keeps its distance either way; one outside the widened cone stays."""
    from gpnet.model.inference import inside_friction_cone, inward_normals, snap_admitted_by_tolerance, snap_to_normal

    g = np.linspace(-0.01, 0.01, 21)
    patch = torch.tensor(np.stack(np.meshgrid(g, g, [0.0]), -1).reshape(-1, 3))
    idx = torch.tensor([220] * 4)
    camera = np.array([0.0, 0.0, 0.5])
    inward = inward_normals(patch, idx, camera_position=camera)
    t20 = math.tan(math.radians(20.0))
    centres = torch.tensor([[0.003, 0.0, -0.002],      # thin wall: snapped to depth 2 mm with the tolerance
                            [0.01 * t20, 0.0, -0.01],   # 20° off: snapped keeping its length either way
                            [0.0045, 0.0, -0.0015],     # beyond the widened cone: stays
                            [0.003, 0.0, 0.002]])       # outward: stays
    plain = snap_to_normal(patch[idx], centres, inward, 30.0)
    wide = snap_admitted_by_tolerance(patch[idx], plain, inward, 30.0, 0.0035)     # inference's order
    length20 = 0.01 / math.cos(math.radians(20.0))
    np.testing.assert_allclose(plain.numpy(), [[0.003, 0.0, -0.002], [0.0, 0.0, -length20], [0.0045, 0.0, -0.0015],
                                               [0.003, 0.0, 0.002]], atol=1e-12)
    np.testing.assert_allclose(wide.numpy(), [[0.0, 0.0, -0.002], [0.0, 0.0, -length20], [0.0045, 0.0, -0.0015],
                                              [0.003, 0.0, 0.002]], atol=1e-12)
    # what the tolerance snapped is inside even the strict cone afterwards
    assert inside_friction_cone(patch, idx, wide, 30.0, camera_position=camera).tolist() == [True, True, False, False]


def test_what_the_tolerance_admits_is_snapped_even_with_axis_snapping_off(tiny_checkpoint, synthetic_points):
    """predict with axis_snap_deg=0: the grasps the tolerance adds are on their contact's
    normal, so every kept grasp lies inside the strict cone."""
    from gpnet.model.inference import inside_friction_cone, load_model
    from gpnet.model.network import prepare_cloud

    loose = PredictConfig(antipodal_threshold=0.0, score_threshold=0.0, nms=False, collision_check=False,
                          axis_snap_deg=0.0, max_proposals=2000, normal_radius=0.0)
    strict = predict(synthetic_points, checkpoint=tiny_checkpoint, config=loose.replace(friction_cone_tolerance=0.0))
    widened = predict(synthetic_points, checkpoint=tiny_checkpoint, config=loose)
    assert loose.friction_cone_tolerance > 0 and len(widened) > len(strict) > 0
    x = prepare_cloud(synthetic_points, load_model(tiny_checkpoint).config).double()
    near = torch.cdist(torch.tensor(widened.contacts[:, 0]), x).argmin(1)
    assert inside_friction_cone(x, near, torch.tensor(widened.centres), 30.0 + 0.1).all()


def _box_edge(spacing: float = 0.001):
    """A box's edge seen from above and the +X side: the top face z = 0 (x <= 0) and the side
    face x = 0 (z <= 0), 1 mm grid, camera up and out along +X (inward normals -Z and -X)."""
    g = np.arange(-0.015, 0.0151, spacing)
    a, b = np.meshgrid(g[g <= 0] - spacing / 2, g, indexing="ij")
    top = np.stack([a.ravel(), b.ravel(), np.zeros(a.size)], 1)
    side = np.stack([np.zeros(a.size), b.ravel(), a.ravel()], 1)
    return torch.tensor(np.concatenate([top, side])), np.array([0.4, 0.0, 0.4])


def test_aligned_normals_find_the_side_face_next_to_an_edge():
    """On the side face 0.5 mm below a box's edge, the contact's own 16-point PCA patch reaches
    over the edge and its normal leans towards the top face (about 24°), so an axis 10° off the
    side face's normal, away from the top (a sound grasp at friction 0.5), is 34° off it and fails
    the 30° cone; the best-aligned normal within the label radius is the side face's own."""
    from gpnet.model.inference import aligned_inward_normals, cone_inward_normals, inside_friction_cone, inward_normals

    cloud, camera = _box_edge()
    contact = int(torch.argmin((cloud - torch.tensor([0.0, 0.0, -0.0005])).norm(dim=-1)))
    idx = torch.tensor([contact, contact])
    t = math.radians(10.0)
    centres = cloud[idx] + torch.tensor([[-0.02 * math.cos(t), 0.0, 0.02 * math.sin(t)],   # 10° off -X
                                         [0.0, 0.02, 0.0]])    # along the edge: no face's normal
    own = inward_normals(cloud, idx, camera_position=camera)
    assert -own[0, 2] > 0.3                                                    # leans towards -Z (the top's)
    best = aligned_inward_normals(cloud, idx, centres, 0.0035, camera_position=camera)
    np.testing.assert_allclose(best[0].numpy(), [-1.0, 0.0, 0.0], atol=1e-9)  # a clean side-face patch
    assert inside_friction_cone(cloud, idx, centres, 30.0, camera_position=camera).tolist() == [False, False]
    assert inside_friction_cone(cloud, idx, centres, 30.0, inward=best).tolist() == [True, False]
    # radius 0 is the contact's own normal, bit for bit
    assert torch.equal(aligned_inward_normals(cloud, idx, centres, 0.0, camera_position=camera), own)
    # what inference uses: the own normal where its cone passes (an axis along it), else the
    # best-aligned; the strict cone here (the 3.5 mm tolerance admits the first axis already)
    idx3 = torch.tensor([contact] * 3)
    centres3 = torch.cat([centres, cloud[contact][None] + 0.02 * own[0][None]])
    chosen = cone_inward_normals(cloud, idx3, centres3, 30.0, 0.0, 0.0035, camera_position=camera)
    np.testing.assert_allclose(chosen[0].numpy(), [-1.0, 0.0, 0.0], atol=1e-9)
    assert torch.equal(chosen[2], own[0])
    assert inside_friction_cone(cloud, idx3, centres3, 30.0, camera_position=camera, tolerance=0.0035).tolist() == \
        [True, False, True]
    assert torch.equal(cone_inward_normals(cloud, idx3, centres3, 30.0, 0.0, 0.0, camera_position=camera),
                       own[[0, 0, 0]])
    with pytest.raises(Exception, match="normal_radius"):
        PredictConfig(normal_radius=-0.001)


def test_aligned_normals_match_a_naive_twin():
    """Random cloud: per query, the candidates' normals (its 16 nearest within the radius, by
    the naive PCA twin) and the one with the largest cosine to the axis."""
    from gpnet.model.inference import aligned_inward_normals
    from gpnet.model.ops import estimate_normals_naive

    rng = np.random.default_rng(3)
    pts = rng.uniform(-0.02, 0.02, size=(300, 3)) * [1.0, 1.0, 0.2]
    camera = np.array([0.0, 0.0, 0.5])
    idx = rng.integers(0, 300, size=40)
    centres = pts[idx] + rng.normal(size=(40, 3)) * 0.01
    fast = aligned_inward_normals(torch.tensor(pts), torch.tensor(idx), torch.tensor(centres), 0.006,
                                  camera_position=camera).numpy()
    inward = -estimate_normals_naive(pts, 16, viewpoint=camera)
    for q, i in enumerate(idx):
        d = np.linalg.norm(pts - pts[i], axis=1)
        near = np.argsort(d, kind="stable")[:16]
        near = near[d[near] <= 0.006]
        cand = inward[near]
        want = cand[np.argmax(cand @ (centres[q] - pts[i]))]
        np.testing.assert_allclose(fast[q], want, atol=1e-9)
    assert (np.abs(fast - inward[idx]).max(axis=1) > 1e-6).sum() > 5       # the search does move normals


def test_normal_radius_in_predict_keeps_every_grasp_in_its_chosen_cone(tiny_checkpoint, synthetic_points):
    """predict with normal_radius: more pairs pass the cone than with the contact's own normal,
    and each kept axis lies in the 30° cone of a normal within the radius."""
    from gpnet.model.inference import aligned_inward_normals, inside_friction_cone, load_model
    from gpnet.model.network import prepare_cloud

    loose = PredictConfig(antipodal_threshold=0.0, score_threshold=0.0, nms=False, collision_check=False,
                          max_proposals=2000, pitch_samples=0, normal_radius=0.0)
    timings_own, timings_near = {}, {}
    own = predict(synthetic_points, checkpoint=tiny_checkpoint, config=loose, timings=timings_own)
    near = predict(synthetic_points, checkpoint=tiny_checkpoint, config=loose.replace(normal_radius=0.0035),
                   timings=timings_near)
    assert timings_near["num_in_friction_cone"] > timings_own["num_in_friction_cone"] > 0 and len(near) > len(own)
    x = prepare_cloud(synthetic_points, load_model(tiny_checkpoint).config).double()
    at = torch.cdist(torch.tensor(near.contacts[:, 0]), x).argmin(1)
    centres = torch.tensor(near.centres)
    inward = aligned_inward_normals(x, at, centres, 0.0035)
    assert inside_friction_cone(x, at, centres, 30.0 + 0.1, tolerance=0.0035, inward=inward).all()


def test_snap_to_normal_turns_near_axes_onto_the_inward_normal(tiny_checkpoint, synthetic_points):
    """A flat patch z = 0 seen from above (inward normal -Z): axes within the snap angle are
    turned onto -Z keeping their length, the others stay; in predict the snapped grasps' axes
    lie on the normals."""
    from gpnet.model.inference import inward_normals, snap_to_normal

    g = np.linspace(-0.01, 0.01, 21)
    patch = torch.tensor(np.stack(np.meshgrid(g, g, [0.0]), -1).reshape(-1, 3))
    idx = torch.tensor([220] * 4)
    inward = inward_normals(patch, idx, camera_position=np.array([0.0, 0.0, 0.5]))
    np.testing.assert_allclose(inward.numpy(), np.tile([0.0, 0.0, -1.0], (4, 1)), atol=1e-9)
    t40, t50 = math.tan(math.radians(40.0)), math.tan(math.radians(50.0))
    centres = torch.tensor([[0.02 * t40, 0.0, -0.02],   # 40° off: snapped to (0, 0, -0.02 / cos 40°)
                            [0.0, 0.02 * t50, -0.02],   # 50° off: kept
                            [0.0, 0.0, -0.03],          # on the normal: unchanged
                            [0.01, 0.0, 0.01]])         # outward: kept
    snapped = snap_to_normal(patch[idx], centres, inward, 45.0)
    c40 = math.cos(math.radians(40.0))
    np.testing.assert_allclose(snapped.numpy(), [[0.0, 0.0, -0.02 / c40], [0.0, 0.02 * t50, -0.02], [0.0, 0.0, -0.03],
                                                 [0.01, 0.0, 0.01]], atol=1e-12)
    loose = PredictConfig(antipodal_threshold=0.0, score_threshold=0.0, nms=False, collision_check=False,
                          friction_cone_deg=0.0, friction_cone_tolerance=0.0, axis_snap_deg=0.0, max_proposals=2000)
    plain = predict(synthetic_points, checkpoint=tiny_checkpoint, config=loose)
    snap = predict(synthetic_points, checkpoint=tiny_checkpoint, config=loose.replace(axis_snap_deg=60.0))
    assert len(snap) == len(plain) > 0   # widths are kept, so the same grasps pass the width limit
    from gpnet.model.inference import load_model
    from gpnet.model.network import prepare_cloud

    x = prepare_cloud(synthetic_points, load_model(tiny_checkpoint).config).double()
    for grasps, expect_on_normal in ((snap, True), (plain, False)):
        contact = torch.tensor(grasps.contacts[:, 0])
        near = torch.cdist(contact, x).argmin(1)
        n = inward_normals(x, near)
        axis = torch.nn.functional.normalize(torch.tensor(grasps.centres) - contact, dim=-1)
        on = (axis * n).sum(-1) > 1.0 - 1e-9
        assert (on.float().mean() > 0.2) if expect_on_normal else (on.float().mean() < 0.05)
    with pytest.raises(Exception, match="axis_snap_deg"):
        PredictConfig(axis_snap_deg=90.0)


def test_occlusion_check_keeps_only_grasps_the_view_could_check(tiny_checkpoint, synthetic_points):
    from gpnet.grasp.occlusion import occluded_fraction
    from gpnet.gripper import load_gripper
    from gpnet.model.inference import load_model
    from gpnet.model.network import prepare_cloud

    loose = PredictConfig(antipodal_threshold=0.0, score_threshold=0.0, nms=False, collision_check=False,
                          friction_cone_deg=0.0, axis_snap_deg=0.0, max_occluded=1.0, max_proposals=1500)
    camera = np.asarray(synthetic_points, np.float64).mean(0) + [0.4, 0.1, 0.3]
    everything = predict(synthetic_points, checkpoint=tiny_checkpoint, config=loose, camera_position=camera)
    assert len(predict(synthetic_points, checkpoint=tiny_checkpoint, config=loose.replace(max_occluded=0.2))) == len(everything), \
        "without a camera position the check cannot run and removes nothing"
    x = prepare_cloud(synthetic_points, load_model(tiny_checkpoint).config).double().numpy()   # the cloud predict saw
    hidden = occluded_fraction(everything, load_gripper(), x, camera).max(axis=1)
    assert hidden.min() < 0.2 < hidden.max()
    timings = {}
    checked = predict(synthetic_points, checkpoint=tiny_checkpoint, config=loose.replace(max_occluded=0.2), camera_position=camera,
                      timings=timings)
    assert timings["num_occlusion_fallback"] == 0   # the grasps the view could check, their scores untouched
    assert {"collision", "occlusion", "nms"} <= set(timings)
    np.testing.assert_allclose(checked.centres, everything.centres[hidden <= 0.2])
    np.testing.assert_allclose(checked.scores, everything.scores[hidden <= 0.2])


def test_occlusion_check_falls_back_to_discounted_scores_when_nothing_passes(tiny_checkpoint, synthetic_points, monkeypatch):
    import gpnet.grasp.occlusion as occlusion

    loose = PredictConfig(antipodal_threshold=0.0, score_threshold=0.0, nms=False, collision_check=False,
                          friction_cone_deg=0.0, axis_snap_deg=0.0, max_occluded=1.0, max_proposals=1500)
    everything = predict(synthetic_points, checkpoint=tiny_checkpoint, config=loose)
    hidden = np.random.default_rng(0).uniform(0.3, 1.0, len(everything))     # every grasp over the limit
    monkeypatch.setattr(occlusion, "occluded_fraction", lambda grasps, *a, **k: np.stack([hidden] * 3, 1))
    timings = {}
    kept = predict(synthetic_points, checkpoint=tiny_checkpoint, config=loose.replace(max_occluded=0.2), camera_position=[0.5, 0.0, 0.3],
                   timings=timings)
    assert timings["num_occlusion_fallback"] == 1
    discounted = everything.scores * (1.0 - hidden)
    order = np.argsort(-discounted, kind="stable")
    np.testing.assert_allclose(kept.scores, discounted[order])
    np.testing.assert_allclose(kept.centres, everything.centres[order])


def test_occlusion_inputs_are_checked(tiny_checkpoint, synthetic_points, tmp_path, capsys):
    from gpnet.cli.main import main

    with pytest.raises(InputError, match="camera_position"):
        predict(synthetic_points, checkpoint=tiny_checkpoint, camera_position=[0.0, np.nan, 1.0])
    np.save(tmp_path / "cloud.npy", synthetic_points)
    out = str(tmp_path / "g.h5")
    assert main(["predict", "--cloud", str(tmp_path / "cloud.npy"), "--camera-position", "0.5,0,0.3",
                 "--checkpoint", str(tiny_checkpoint), "--out", out]) == 0
    assert main(["predict", "--cloud", str(tmp_path / "cloud.npy"), "--camera-position", "0.5,0",
                 "--checkpoint", str(tiny_checkpoint), "--out", out]) != 0
    assert "--camera-position" in capsys.readouterr().err
    assert main(["predict", "--data", str(tmp_path), "--object-id", "x", "--camera-position", "0.5,0,0.3",
                 "--checkpoint", str(tiny_checkpoint), "--out", out]) != 0
    assert "for --cloud only" in capsys.readouterr().err
    with pytest.raises(Exception, match="max_occluded"):
        PredictConfig(max_occluded=1.5)


def test_pitch_samples_score_every_pitch_of_each_decoded_pair(tiny_checkpoint, synthetic_points):
    loose = PredictConfig(antipodal_threshold=0.0, score_threshold=0.0, nms=False, collision_check=False,
                          friction_cone_deg=0.0, pitch_samples=0)
    one, many = {}, {}
    base = predict(synthetic_points, checkpoint=tiny_checkpoint, config=loose, timings=one)
    spread = predict(synthetic_points, checkpoint=tiny_checkpoint, config=loose.replace(pitch_samples=4), timings=many)
    assert len(base) > 0 and many["num_scored"] == 5 * one["num_scored"]
    assert len(spread) == 5 * len(base)
    # each decoded (contact, centre) pair now comes with the regressed pitch and cos θ = ±0.25, ±0.75
    pairs = {tuple(np.round(np.r_[c[0], m], 9)) for c, m in zip(base.contacts, base.centres)}
    spread_pairs = {tuple(np.round(np.r_[c[0], m], 9)) for c, m in zip(spread.contacts, spread.centres)}
    assert spread_pairs == pairs
    added = np.setdiff1d(np.round(np.abs(np.cos(spread.pitches())), 9), np.round(np.abs(np.cos(base.pitches())), 9))
    assert set(added.tolist()) <= {0.25, 0.75}
    assert np.all(np.diff(spread.scores) <= 0)
    with pytest.raises(Exception, match="pitch_samples"):
        PredictConfig(pitch_samples=-1)


def test_stage_counts_follow_the_grasps_through_the_pipeline(tiny_checkpoint, synthetic_points):
    """``timings["num_*"]``: each stage keeps at most what the one before kept, and the last
    count is the number of grasps returned (no ``max_grasps`` cut); the pitch samples
    multiply the pairs inside the friction cone into the grasps scored."""
    config = PredictConfig(antipodal_threshold=0.3, score_threshold=0.0, friction_cone_deg=60.0, max_proposals=3000)
    assert config.pitch_samples == 2
    camera = np.asarray(synthetic_points, np.float64).mean(0) + [0.4, 0.1, 0.3]
    timings = {}
    grasps = predict(synthetic_points, checkpoint=tiny_checkpoint, config=config, camera_position=camera, timings=timings)
    stages = ["num_proposals", "num_antipodal", "num_in_friction_cone", "num_scored", "num_above_threshold",
              "num_collision_free", "num_unoccluded", "num_after_nms"]
    counts = [timings[k] for k in stages]
    assert counts[1] > 0 and counts[-1] == len(grasps) > 0, counts
    assert counts[3] == 3 * counts[2], counts       # the regressed pitch and two more per pair
    for chain in (counts[:3], counts[3:]):
        assert all(a >= b for a, b in zip(chain, chain[1:])), counts
    assert counts[2] < counts[1]                    # the friction cone acted on this cloud


def test_filter_grasps_is_the_pipeline_after_scoring(tiny_checkpoint, synthetic_points):
    """Scored grasps with every post-scoring check off, then :func:`filter_grasps` with the
    checks on, are exactly what ``predict`` returns with the checks on."""
    from gpnet.model.inference import filter_grasps, load_model
    from gpnet.model.network import prepare_cloud

    checks = PredictConfig(antipodal_threshold=0.3, score_threshold=0.0, friction_cone_deg=60.0, max_proposals=3000)
    unchecked = checks.replace(collision_check=False, max_occluded=1.0, nms=False)
    camera = np.asarray(synthetic_points, np.float64).mean(0) + [0.4, 0.1, 0.3]
    scored = predict(synthetic_points, checkpoint=tiny_checkpoint, config=unchecked, camera_position=camera)
    full, t_full = {}, {}
    expected = predict(synthetic_points, checkpoint=tiny_checkpoint, config=checks, camera_position=camera, timings=t_full)
    cloud = prepare_cloud(synthetic_points, load_model(tiny_checkpoint).config).double().numpy()
    kept = filter_grasps(scored, cloud, checks, camera_position=camera, timings=full)
    assert 0 < len(kept) < t_full["num_unoccluded"] < len(scored)      # the checks and NMS acted here
    np.testing.assert_array_equal(kept.centres, expected.centres)
    np.testing.assert_array_equal(kept.rotations, expected.rotations)
    for key in ("num_collision_free", "num_unoccluded", "num_after_nms"):
        assert full[key] == t_full[key]
    assert len(filter_grasps(scored, cloud, unchecked, camera_position=camera)) == len(scored)
    assert len(filter_grasps(scored[:0], cloud, checks, camera_position=camera)) == 0


@pytest.mark.parametrize("case", ["network", "random", "fallback", "no_camera"])
def test_lazy_checks_keep_what_checking_everything_keeps(tiny_checkpoint, synthetic_points, case, monkeypatch):
    """With NMS on, :func:`filter_grasps` skips the checks of grasps a kept one suppresses;
    it returns exactly what every check on every grasp and then NMS returns, and checks fewer."""
    from scipy.spatial.transform import Rotation

    import gpnet.model.inference as inference
    from gpnet.model.network import prepare_cloud

    config = PredictConfig(antipodal_threshold=0.0, score_threshold=0.0, friction_cone_deg=0.0, max_proposals=3000)
    camera = np.asarray(synthetic_points, np.float64).mean(0) + [0.4, 0.1, 0.3]
    cloud = prepare_cloud(synthetic_points, inference.load_model(tiny_checkpoint).config).double().numpy()
    unchecked = config.replace(collision_check=False, max_occluded=1.0, nms=False)
    grasps = predict(synthetic_points, checkpoint=tiny_checkpoint, config=unchecked, camera_position=camera)
    if case == "random":   # poses around the cloud, ties in score included
        rng = np.random.default_rng(5)
        n = 600
        grasps = Grasps(cloud[rng.integers(0, len(cloud), n)] + rng.normal(0, 0.01, (n, 3)),
                        Rotation.random(n, random_state=rng).as_matrix(), scores=np.round(rng.random(n), 2))
    if case == "fallback":  # nothing passes the shadow check: the discounted ranking of every free grasp
        real = inference._hidden
        monkeypatch.setattr(inference, "_hidden", lambda g, *a: np.maximum(real(g, *a), 0.5))
    cam = None if case == "no_camera" else camera
    lazy, eager = {}, {}
    kept = inference.filter_grasps(grasps, cloud, config, camera_position=cam, timings=lazy)
    gripper = inference.as_gripper(config.gripper)
    expected = inference._filter_eagerly(grasps, cloud, config, gripper, cam, cam is not None, eager)
    assert len(expected) > 0 and eager["num_collision_free"] < len(grasps)
    np.testing.assert_array_equal(kept.centres, expected.centres)
    np.testing.assert_array_equal(kept.rotations, expected.rotations)
    np.testing.assert_array_equal(kept.scores, expected.scores)
    assert lazy.get("num_occlusion_fallback") == eager.get("num_occlusion_fallback")
    assert (lazy.get("num_occlusion_fallback") == 1) == (case == "fallback")
    if case == "fallback":
        assert lazy["num_checked"] == len(grasps)      # nothing kept, so nothing suppressed
    else:
        assert lazy["num_checked"] < eager["num_checked"] == len(grasps)
