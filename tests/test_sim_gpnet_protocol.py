"""GPNet-compatible simulator test: statuses, world reuse, determinism, reference cross-check."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

import trimesh  # noqa: E402  (core dependencies, pybullet too: a broken install must fail, not skip)

from gpnet.errors import ConfigError, InputError, MeshError  # noqa: E402
from gpnet.grasp import CentreConvention, Grasps  # noqa: E402
from gpnet.sim import GpnetProtocolConfig, GpnetStatus, GpnetWorld, load_gpnet_object, simulate_gpnet  # noqa: E402
from gpnet.sim.gpnet_object import gpnet_object_urdf  # noqa: E402
from sim_objects import side_grasps, write_part_obj  # noqa: E402

REFERENCE = "reference/gpnet-sim-outcomes.csv"


# ----------------------------------------------------------------- helpers
@pytest.fixture(scope="module")
def big_box(tmp_path_factory) -> Path:
    """A 10 cm cube: wider than the gripper's 85 mm opening."""
    mesh = trimesh.creation.box(extents=[0.1, 0.1, 0.1])
    mesh.apply_translation([0.0, 0.0, 0.05])
    return write_part_obj(mesh, tmp_path_factory.mktemp("big") / "big_box.obj")


def read_reference(shared: Path) -> list[dict]:
    with open(shared / REFERENCE, newline="") as f:
        return list(csv.DictReader(f))


def reference_grasps(rows: list[dict]) -> Grasps:
    values = np.array([[float(r[k]) for k in ("x", "y", "z", "qw", "qx", "qy", "qz")] for r in rows])
    return Grasps.from_centre_quaternion(values[:, :3], values[:, 3:], convention=CentreConvention.SIMULATOR)


def run_reference(shared: Path, rows: list[dict], config: GpnetProtocolConfig | None = None) -> np.ndarray:
    """Our statuses for reference rows (any order), grouped per object internally."""
    out = np.zeros(len(rows), np.int8)
    by_object: dict[str, list[int]] = {}
    for i, r in enumerate(rows):
        by_object.setdefault(r["object_id"], []).append(i)
    for object_id, idx in by_object.items():
        mesh = shared / "objects" / "gpnet-train" / f"{object_id}.obj"
        out[idx] = simulate_gpnet(mesh, reference_grasps([rows[i] for i in idx]), config).outcome
    return out


def agreement_report(reference: np.ndarray, ours: np.ndarray) -> str:
    lines = ["status  n  same-status  same-success"]
    for code in np.unique(reference):
        sel = reference == code
        lines.append(f"{GpnetStatus(int(code)).label:>15} {sel.sum():5d} {np.mean(ours[sel] == code):8.3f}"
                     f" {np.mean((ours[sel] == 0) == (code == 0)):8.3f}")
    return "\n".join(lines)


# ----------------------------------------------------------------- config and object
def test_openings_are_the_originals():
    openings = GpnetProtocolConfig().openings()
    assert len(openings) == 84
    assert openings[0] == 0.085 - 0.001 and openings[-1] == 0.085 - 84 * 0.001
    assert all(a > b for a, b in zip(openings, openings[1:]))


@pytest.mark.parametrize("change", [{"reach_depth": 0.0}, {"solver_iterations": 0}, {"max_phase_steps": 1.5},
                                    {"lateral_friction": -1.0}, {"max_opening": 0.2}, {"reuse_world": "yes"}])
def test_bad_config_is_rejected(change):
    with pytest.raises(ConfigError):
        GpnetProtocolConfig(**change)


def test_config_round_trip():
    config = GpnetProtocolConfig(lift_height=0.1, reuse_world=False)
    assert GpnetProtocolConfig.from_json(config.to_json()) == config


def test_object_mass_and_centre_as_the_original(cube_obj):
    obj = load_gpnet_object(cube_obj)
    mesh = trimesh.load(cube_obj, force="mesh")
    assert obj.mass == pytest.approx(2.0 * 0.05 ** 3, rel=1e-9)
    assert obj.mass == 2.0 * float(mesh.volume)
    # the area-weighted surface centroid, not the volume centre of mass
    np.testing.assert_allclose(obj.centre_of_mass, mesh.centroid, rtol=0, atol=0)
    text = gpnet_object_urdf(obj)
    assert f'<mass value="{obj.mass!r}"/>' in text and 'ixx="0.001"' in text


def test_object_urdf_matches_a_released_gpnet_urdf(shared_dir):
    # GPNet's release ships 10d3d5961e00b2133ff038bc77759685.urdf with these exact numbers.
    obj = load_gpnet_object(shared_dir / "objects" / "gpnet-train" / "10d3d5961e00b2133ff038bc77759685.obj")
    assert repr(obj.mass) == "0.00034729911818283865"
    assert [repr(c) for c in obj.centre_of_mass] == ["-6.733391908862921e-06", "-2.872886885711819e-07",
                                                      "0.06084997836368168"]


def test_pybullet_ignores_the_urdf_inertia(cube_obj):
    """The loaded object uses the solid-box inertia of its grown bounding box, not 0.001."""
    with GpnetWorld(cube_obj) as world:
        info = world.client.getDynamicsInfo(world.body, -1)
        mass, inertia = info[0], np.array(info[2])
        assert mass == pytest.approx(2.0 * 0.05 ** 3)
        side = 0.05 + 2 * 0.004  # the bounding box grown by 4 mm per side (method §4)
        np.testing.assert_allclose(inertia, mass * (2 * side ** 2) / 12, rtol=1e-6)
        assert not np.allclose(inertia, 0.001)


def test_missing_or_broken_mesh(tmp_path):
    with pytest.raises(MeshError, match="no such mesh"):
        simulate_gpnet(tmp_path / "nope.obj", side_grasps([[0, 0, 0.03]]))
    flat = tmp_path / "flat.obj"
    flat.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(MeshError, match="volume"):
        simulate_gpnet(flat, side_grasps([[0, 0, 0.03]]))
    with pytest.raises(InputError):
        simulate_gpnet(flat, np.zeros((1, 7)))


# ----------------------------------------------------------------- every status the test returns
def test_every_status(cube_obj, big_box):
    cases = {
        GpnetStatus.SUCCESS: [0.0, 0.0, 0.03],          # centred side grasp on the cube
        GpnetStatus.COLLIDE_GROUND: [0.0, 0.0, 0.0],    # pads reach 24 mm below the table
        GpnetStatus.UNTOUCHED: [0.5, 0.0, 0.1],         # nothing between the fingers
        GpnetStatus.FALLEN: [0.0, 0.0, 0.072],          # pads overlap only the cube's top 2 mm: it slips
    }
    result = simulate_gpnet(cube_obj, side_grasps(list(cases.values())))
    assert [GpnetStatus(int(s)) for s in result.outcome] == list(cases)
    assert result.steps[1] == 1  # a collision ends after one step
    assert result.opening[0] == pytest.approx(0.045) and np.isnan(result.opening[2])
    assert result.counts()["success"] == 1 and len(result.labels) == 4

    inside = simulate_gpnet(big_box, side_grasps([[0.0, 0.0, 0.05]]))  # pads inside the box
    assert inside.outcome.tolist() == [GpnetStatus.COLLIDE_OBJECT]

    # a closing sub-phase that must settle within one step cannot: TIMEOUT
    hurried = simulate_gpnet(cube_obj, side_grasps([[0.0, 0.0, 0.03]]), GpnetProtocolConfig(max_phase_steps=1))
    assert hurried.outcome.tolist() == [GpnetStatus.TIMEOUT]


def test_world_reuse_and_fresh_worlds_agree_exactly(cube_obj):
    """Deterministic pairs: a reused world reproduces a fresh world per grasp bit for bit."""
    grasps = side_grasps([[0, 0, 0.03], [0.004, -0.003, 0.035], [0, 0, 0.0], [0, 0, 0.072], [0.01, 0, 0.04]])
    config = GpnetProtocolConfig(deterministic_pairs=True)
    reused = simulate_gpnet(cube_obj, grasps, config)
    fresh = simulate_gpnet(cube_obj, grasps, config.replace(reuse_world=False))
    np.testing.assert_array_equal(reused.outcome, fresh.outcome)
    np.testing.assert_array_equal(reused.steps, fresh.steps)
    np.testing.assert_array_equal(reused.opening, fresh.opening)
    # order does not matter either: the world carries nothing from one trial to the next
    backwards = simulate_gpnet(cube_obj, grasps[::-1], config)
    np.testing.assert_array_equal(backwards.steps[::-1], reused.steps)


def test_results_do_not_depend_on_how_grasps_are_split(cube_obj):
    """Worlds serve fixed runs of ``trials_per_world`` grasps: splitting at run boundaries
    (as ``gpnet simulate --jobs`` does) reproduces one call over all grasps."""
    grasps = side_grasps([[0, 0, 0.03], [0.004, 0, 0.04], [0, 0, 0.0], [0, 0.003, 0.035], [0, 0, 0.072]])
    config = GpnetProtocolConfig(trials_per_world=2)
    whole = simulate_gpnet(cube_obj, grasps, config)
    parts = [simulate_gpnet(cube_obj, grasps[i:i + 2], config) for i in (0, 2, 4)]
    for field in ("outcome", "steps", "opening"):
        np.testing.assert_array_equal(getattr(whole, field), np.concatenate([getattr(p, field) for p in parts]))
    done = []
    simulate_gpnet(cube_obj, grasps, config, progress=done.append)
    assert done == [1, 2, 3, 4, 5]


def test_replays_are_identical(cube_obj):
    grasps = side_grasps([[0, 0, 0.03], [0.003, 0.002, 0.05]])
    a = simulate_gpnet(cube_obj, grasps)
    b = simulate_gpnet(cube_obj, grasps)
    np.testing.assert_array_equal(a.outcome, b.outcome)
    np.testing.assert_array_equal(a.steps, b.steps)
    np.testing.assert_array_equal(a.opening, b.opening)


# ----------------------------------------------------------------- the original's outcomes
def stratified_rows(rows: list[dict], per_status: dict[int, int], seed: int = 0) -> list[dict]:
    rng = np.random.default_rng(seed)
    picked = []
    for code, n in per_status.items():
        candidates = [r for r in rows if int(r["status"]) == code]
        picked.extend(candidates[i] for i in sorted(rng.choice(len(candidates), n, replace=False)))
    return picked


def test_reference_subset_agrees(shared_dir):
    rows = stratified_rows(read_reference(shared_dir), {0: 22, 1: 10, 2: 10, 3: 6, 5: 12})
    reference = np.array([int(r["status"]) for r in rows])
    ours = run_reference(shared_dir, rows)
    # measured: every one of these 60 statuses is the original's (the 4 of 2,400 that
    # differ are not among them; test_reference_all_grasps_agree checks those)
    np.testing.assert_array_equal(ours, reference, err_msg=agreement_report(reference, ours))
    # collisions are decided after one step: they must match exactly
    collisions = np.isin(reference, [1, 2])
    np.testing.assert_array_equal(ours[collisions], reference[collisions])


def test_reference_reuse_and_fresh_worlds_agree_exactly(shared_dir):
    """Real objects (many convex pieces), deterministic pairs: reuse reproduces fresh worlds."""
    rows = stratified_rows(read_reference(shared_dir), {0: 3, 3: 1, 5: 2}, seed=1)
    config = GpnetProtocolConfig(deterministic_pairs=True)
    np.testing.assert_array_equal(run_reference(shared_dir, rows, config),
                                  run_reference(shared_dir, rows, config.replace(reuse_world=False)))


@pytest.mark.slow
def test_reference_reuse_and_fresh_worlds_mostly_agree(shared_dir):
    """Default (the original's pair order): reuse is not bit-identical to fresh worlds,
    but the statuses agree on nearly every grasp (every 10th reference grasp)."""
    rows = read_reference(shared_dir)[::10]
    config = GpnetProtocolConfig()
    reused = run_reference(shared_dir, rows, config)
    fresh = run_reference(shared_dir, rows, config.replace(reuse_world=False))
    assert np.mean(reused == fresh) >= 0.98


@pytest.mark.slow
def test_reference_all_grasps_agree(shared_dir):
    """The measured agreement, exactly: 2,396 of the 2,400 reference statuses identical
    (99.83 %); every collision, untouched and timeout matches; 3 successes become fallen
    and 1 fallen becomes a success (default config: reused worlds, the original's pair order)."""
    rows = read_reference(shared_dir)
    assert len(rows) == 2400
    reference = np.array([int(r["status"]) for r in rows])
    ours = run_reference(shared_dir, rows)
    print(agreement_report(reference, ours))
    assert int((ours == reference).sum()) == 2396, agreement_report(reference, ours)
    assert int(((ours == 0) == (reference == 0)).sum()) == 2396, agreement_report(reference, ours)
    differ = ours != reference
    assert sorted(zip(reference[differ].tolist(), ours[differ].tolist())) == [
        (GpnetStatus.SUCCESS, GpnetStatus.FALLEN)] * 3 + [(GpnetStatus.FALLEN, GpnetStatus.SUCCESS)]
