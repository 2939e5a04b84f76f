"""gpnet.objects.prepare: the object folder, skip-by-hash, atomicity, the convex-group
fast path, and URDFs that load in pybullet and stand still on a plane."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from gpnet.errors import ConfigError, FileFormatError, MeshError
from gpnet.objects import ObjectConfig, load_prepared, prepare_object, synthesize
from gpnet.objects.synth import synthesize_objects
import gpnet.objects.prepare as prepare_module
from gpnet.objects.prepare import prepare, prepare_batch


pytestmark = pytest.mark.usefixtures("private_cache")


def _write(mesh: trimesh.Trimesh, path):
    mesh.export(path)
    return path


def _groups_obj(path, meshes):
    lines, offset = [], 1
    for k, m in enumerate(meshes):
        lines.append(f"o convex_{k}")
        lines += [f"v {x:.9f} {y:.9f} {z:.9f}" for x, y, z in m.vertices]
        lines += [f"f {a + offset} {b + offset} {c + offset}" for a, b, c in m.faces]
        offset += len(m.vertices)
    path.write_text("\n".join(lines) + "\n")
    return path


def _table() -> list[trimesh.Trimesh]:
    """A concave 'bridge' of three convex boxes (two legs and a top), z up, metres."""
    top = trimesh.creation.box(extents=(0.12, 0.07, 0.02))
    top.apply_translation([0, 0, 0.07])
    legs = []
    for x in (-0.05, 0.05):
        leg = trimesh.creation.box(extents=(0.02, 0.07, 0.07))
        leg.apply_translation([x, 0, 0.035])
        legs.append(leg)
    return [top] + legs


def test_folder_layout_and_metadata(tmp_path):
    box = synthesize("box", 1, 0)[0]
    source = _write(box, tmp_path / "my box.stl")
    obj = prepare_object(source, tmp_path / "out")
    assert obj.object_id == "my_box" and obj.root == tmp_path / "out" / "my_box"
    assert sorted(p.name for p in obj.root.iterdir()) == ["collision.obj", "mesh.obj", "object.json", "object.urdf"]
    meta = json.loads(obj.metadata_path.read_text())
    assert meta["scale"] == 1.0 and obj.scale == 1.0  # already within the size rule
    assert obj.mass == pytest.approx(2000.0 * box.volume, rel=1e-6)
    assert np.allclose(obj.com, 0.0, atol=1e-9)  # box: COM = bounding-box centre = origin
    assert meta["collision"] == {"parts": 1, "method": "convex", "seconds": 0.0, "cached": False}
    assert meta["config"] == ObjectConfig().to_dict()
    assert meta["friction"] == {"lateral": 0.5, "spinning": 0.1, "rolling": 0.1}
    assert np.allclose(np.asarray(meta["source_to_object"])[:3, 3], -box.bounds.mean(axis=0))
    assert obj.mesh.is_watertight and obj.mesh.volume == pytest.approx(box.volume, rel=1e-6)
    assert np.allclose(obj.mesh.bounds.mean(axis=0), 0.0, atol=1e-9)
    assert len(obj.collision_parts) == 1
    again = load_prepared(obj.root)
    assert again.object_id == obj.object_id and np.array_equal(again.inertia, obj.inertia)
    assert again.config == obj.config


def test_mm_scaled_input_is_normalised(tmp_path):
    mm = trimesh.creation.box(extents=(300.0, 200.0, 150.0))  # authored in millimetres
    obj = prepare_object(_write(mm, tmp_path / "mm.obj"), tmp_path / "out")
    extents = obj.mesh.extents
    assert extents.max() < 0.150 and extents.min() > 0.060
    assert extents / extents.max() == pytest.approx([1.0, 2 / 3, 0.5])
    assert obj.scale == pytest.approx(0.150 * (1 - 1e-3) / 300.0)


def test_skip_when_same_hash_and_config_rebuild_otherwise(tmp_path):
    source = _write(synthesize("cylinder", 1, 0)[0], tmp_path / "c.obj")
    out = tmp_path / "out"
    first = prepare(source, out)
    assert not first.skipped
    stamp = (out / "c" / "object.json").stat().st_mtime_ns
    assert prepare(source, out).skipped
    assert (out / "c" / "object.json").stat().st_mtime_ns == stamp
    denser = prepare(source, out, ObjectConfig(density=4000.0))
    assert not denser.skipped and denser.object.mass == pytest.approx(2 * first.object.mass)
    _write(synthesize("cylinder", 2, 0)[1], source)  # new content, same name
    assert not prepare(source, out, ObjectConfig(density=4000.0)).skipped
    assert prepare(source, out, ObjectConfig(density=4000.0), force=False).skipped
    assert not prepare(source, out, ObjectConfig(density=4000.0), force=True).skipped


def test_failures_leave_no_folder(tmp_path, monkeypatch):
    out = tmp_path / "out"
    bad = tmp_path / "garbage.obj"
    bad.write_bytes(b"\x00\xff" * 100)
    with pytest.raises(MeshError, match="garbage.obj"):
        prepare_object(bad, out)
    assert not out.exists() or not any(out.iterdir())
    # A failure while writing (here: the URDF writer) leaves neither a partial folder nor
    # a temporary one, and an existing good folder survives.
    source = _write(synthesize("box", 1, 1)[0], tmp_path / "b.obj")
    good = prepare_object(source, out)
    before = good.metadata_path.read_text()

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(prepare_module, "urdf_text", broken)
    with pytest.raises(OSError):
        prepare_object(source, out, ObjectConfig(density=1000.0))
    assert sorted(p.name for p in out.iterdir()) == ["b"]
    assert (out / "b" / "object.json").read_text() == before
    with pytest.raises(OSError):
        prepare_object(source, out, object_id="fresh")
    assert not (out / "fresh").exists()


def test_convex_groups_are_kept_as_parts(tmp_path):
    parts = _table()
    source = _groups_obj(tmp_path / "table.obj", parts)
    obj = prepare_object(source, tmp_path / "out", ObjectConfig(decomposition="vhacd"))
    meta = obj.metadata
    assert meta["collision"]["method"] == "convex-groups" and meta["collision"]["parts"] == 3
    assert meta["source"]["input"] == "obj-groups (union)"
    # The legs reach 1 cm into the top: the visual mesh is the union, counted once.
    union_volume = sum(p.volume for p in parts) - 2 * 0.02 * 0.07 * 0.01
    assert obj.mesh.is_watertight and obj.mesh.volume == pytest.approx(union_volume, rel=1e-6)
    assert obj.mass == pytest.approx(2000.0 * union_volume, rel=1e-6)
    assert sum(p.volume for p in obj.collision_parts) == pytest.approx(sum(p.volume for p in parts), rel=1e-6)


def test_open_groups_fall_back_to_the_whole_mesh(tmp_path):
    # A closed box split into two open halves (two `o` groups): not convex parts, but the
    # file as a whole is a valid closed mesh.
    box = trimesh.creation.box(extents=(0.1, 0.08, 0.07))
    halves = [trimesh.Trimesh(box.vertices, box.faces[:6], process=False), trimesh.Trimesh(box.vertices, box.faces[6:], process=False)]
    obj = prepare_object(_groups_obj(tmp_path / "halves.obj", halves), tmp_path / "out")
    assert obj.metadata["source"]["input"] == "mesh" and obj.metadata["collision"]["parts"] == 1
    assert obj.mesh.volume == pytest.approx(box.volume, rel=1e-6)


def test_touching_bodies_in_one_group_are_united(tmp_path, monkeypatch):
    # Two closed boxes sharing one edge, in a single group: merging their vertices makes
    # that edge non-manifold (four faces), so they are repaired one by one and united.
    a = trimesh.creation.box(extents=(0.05, 0.05, 0.05))
    b = a.copy()
    b.apply_translation([0.05, 0.0, 0.05])
    lines, offset = [], 1
    for m in (a, b):
        lines += [f"v {x:.9f} {y:.9f} {z:.9f}" for x, y, z in m.vertices]
        lines += [f"f {i + offset} {j + offset} {k + offset}" for i, j, k in m.faces]
        offset += len(m.vertices)
    source = tmp_path / "pair.obj"
    source.write_text("\n".join(lines) + "\n")
    obj = prepare_object(source, tmp_path / "out")
    assert obj.metadata["source"]["input"] == "bodies (union)"
    assert obj.metadata["collision"]["parts"] == 2
    assert obj.mesh.volume == pytest.approx(2 * 0.05**3 * obj.scale**3, rel=1e-6)


def test_in_memory_mesh_needs_an_id(tmp_path):
    with pytest.raises(MeshError, match="object_id"):
        prepare(synthesize("box", 1, 0)[0], tmp_path)
    obj = prepare_object(synthesize("box", 1, 0)[0], tmp_path, object_id="b0")
    assert obj.object_id == "b0"


def test_config_validation():
    with pytest.raises(ConfigError, match="density"):
        ObjectConfig(density=0.0)
    with pytest.raises(ConfigError, match="min_side"):
        ObjectConfig(min_side=0.2)
    with pytest.raises(ConfigError, match="decomposition"):
        ObjectConfig(decomposition="hacd")
    with pytest.raises(ConfigError, match="friction"):
        ObjectConfig(friction=-1.0)
    with pytest.raises(ConfigError, match="unknown"):
        ObjectConfig.from_dict({"densty": 1.0})
    assert ObjectConfig.from_json(ObjectConfig(friction=0.3).to_json()) == ObjectConfig(friction=0.3)


def test_load_prepared_rejects_incomplete(tmp_path):
    (tmp_path / "x").mkdir()
    with pytest.raises(FileFormatError, match="missing object.json"):
        load_prepared(tmp_path / "x")


def test_batch_goes_on_after_failures(tmp_path):
    good = _write(synthesize("box", 1, 2)[0], tmp_path / "good.obj")
    empty = tmp_path / "empty.ply"
    empty.write_bytes(b"")
    twin = tmp_path / "sub"
    twin.mkdir()
    _write(synthesize("box", 1, 3)[0], twin / "good.obj")
    items = {i.source: i for i in prepare_batch([empty, good, twin / "good.obj"], tmp_path / "out")}
    assert [items[str(p)].status for p in (empty, good, twin / "good.obj")] == ["failed", "prepared", "failed"]
    assert "empty.ply" in items[str(empty)].message and "already used" in items[str(twin / "good.obj")].message


# ---------------------------------------------------------------- pybullet
def _settle(urdf, mesh_bottom: float, seconds: float = 1.5, inertia_from_file: bool = True):
    """Drop the object from 1 mm above a plane resting on its bottom face; return the
    (linear speed, angular speed, tilt angle, xy drift, collision shape count) at the end."""
    import pybullet
    from pybullet_utils.bullet_client import BulletClient

    client = BulletClient(connection_mode=pybullet.DIRECT)
    try:
        client.setGravity(0, 0, -9.81)
        plane = client.createCollisionShape(pybullet.GEOM_PLANE)
        client.createMultiBody(0, plane)
        flags = pybullet.URDF_USE_INERTIA_FROM_FILE if inertia_from_file else 0
        start = [0.0, 0.0, -mesh_bottom + 0.001]
        body = client.loadURDF(str(urdf), start, flags=flags)
        shapes = len(client.getCollisionShapeData(body, -1))
        for _ in range(int(seconds * 240)):
            client.stepSimulation()
        # The base pose pybullet reports is that of the inertial (principal-axes) frame;
        # map it back to the link (object) frame.
        dynamics = client.getDynamicsInfo(body, -1)
        com_pose = client.getBasePositionAndOrientation(body)
        position, orientation = client.multiplyTransforms(*com_pose, *client.invertTransform(dynamics[3], dynamics[4]))
        linear, angular = client.getBaseVelocity(body)
        z_axis = np.asarray(client.getMatrixFromQuaternion(orientation)).reshape(3, 3)[:, 2]
        tilt = float(np.degrees(np.arccos(np.clip(z_axis[2], -1, 1))))
        return (float(np.linalg.norm(linear)), float(np.linalg.norm(angular)), tilt,
                float(np.linalg.norm(np.asarray(position[:2]) - start[:2])), shapes, dynamics)
    finally:
        client.disconnect()


@pytest.mark.parametrize("category", ["box", "cylinder", "can"])
def test_urdf_loads_and_stands_still(tmp_path, category):
    obj = prepare_object(synthesize(category, 1, 0)[0], tmp_path, object_id=category)
    speed, spin, tilt, drift, shapes, dynamics = _settle(obj.urdf_path, obj.mesh.bounds[0, 2])
    assert speed < 1e-3 and spin < 1e-2 and tilt < 0.5 and drift < 1e-3
    assert shapes == len(obj.collision_parts)
    mass, lateral, rolling, spinning = dynamics[0], dynamics[1], dynamics[6], dynamics[7]
    assert mass == pytest.approx(obj.mass, rel=1e-6)
    assert (lateral, rolling, spinning) == pytest.approx((0.5, 0.1, 0.1))
    assert np.allclose(dynamics[3], obj.com, atol=1e-6)  # local inertial position = COM
    principal = np.sort(np.linalg.eigvalsh(obj.inertia))
    assert np.sort(dynamics[2]) == pytest.approx(principal, rel=1e-6)  # the URDF inertia is used


def test_compound_of_convex_groups_stands_still(tmp_path):
    source = _groups_obj(tmp_path / "table.obj", _table())
    obj = prepare_object(source, tmp_path / "out")
    speed, spin, tilt, drift, _, _ = _settle(obj.urdf_path, obj.mesh.bounds[0, 2])
    assert speed < 1e-3 and spin < 1e-2 and tilt < 0.5 and drift < 1e-3
    # One convex shape per `o` group: a ray through the arch passes, one through a leg hits.
    import pybullet
    from pybullet_utils.bullet_client import BulletClient

    client = BulletClient(connection_mode=pybullet.DIRECT)
    try:
        body = client.loadURDF(str(obj.urdf_path), [0, 0, 0])
        z = obj.mesh.bounds[0, 2] + 0.03
        through_arch = client.rayTest([0, -0.2, z], [0, 0.2, z])[0][0]
        through_leg = client.rayTest([0.05, -0.2, z], [0.05, 0.2, z])[0][0]
    finally:
        client.disconnect()
    assert through_arch == -1 and through_leg == body


@pytest.mark.filterwarnings("ignore::gpnet.objects.normalise.NormalisationWarning")  # box000: aspect 3.5
def test_prepares_three_shared_meshes(tmp_path, shared_dir):
    folder = shared_dir / "objects" / "gpnet-train"
    for name in ("box000", "cylinder003", "2efc35a3625fa50961a9876fa6384765"):
        obj = prepare_object(folder / f"{name}.obj", tmp_path)
        text = (folder / f"{name}.obj").read_text()
        source_groups = sum(1 for line in text.splitlines() if line.startswith("o "))
        assert obj.metadata["collision"]["parts"] == source_groups
        assert obj.mesh.is_watertight and obj.mesh.extents.max() < 0.150
        speed, spin, tilt, drift, shapes, _ = _settle(obj.urdf_path, obj.mesh.bounds[0, 2], seconds=1.0)
        assert speed < 1e-3 and tilt < 1.0


@pytest.mark.slow
def test_all_shared_meshes_prepare(tmp_path, shared_dir):
    sources = sorted((shared_dir / "objects" / "gpnet-train").glob("*.obj"))
    assert len(sources) == 196
    items = list(prepare_batch(sources, tmp_path / "out", jobs=2))
    failed = [i.message for i in items if i.status == "failed"]
    assert not failed, failed


@pytest.mark.parametrize("category", ["mug", "bowl", "bottle", "glass"])
def test_concave_synthetic_objects_stand_still(tmp_path, category):
    (synth,) = synthesize_objects(category, 1, 0)
    obj = prepare_object(synth.mesh, tmp_path, object_id=category, parts=synth.parts)
    meta = obj.metadata
    assert meta["collision"]["method"] == "convex-groups" and meta["collision"]["parts"] == len(synth.parts)
    assert meta["source"]["input"] == "mesh+parts"
    speed, spin, tilt, drift, _, _ = _settle(obj.urdf_path, obj.mesh.bounds[0, 2])
    assert speed < 1e-3 and spin < 1e-2 and tilt < 0.5 and drift < 1e-3


@pytest.mark.slow
def test_decomposed_mug_stands_still(tmp_path):
    obj = prepare_object(synthesize("mug", 1, 0)[0], tmp_path, object_id="mug")  # auto decomposition
    assert obj.metadata["collision"]["parts"] > 1
    speed, spin, tilt, drift, _, _ = _settle(obj.urdf_path, obj.mesh.bounds[0, 2])
    assert speed < 1e-3 and spin < 1e-2 and tilt < 0.5 and drift < 1e-3
