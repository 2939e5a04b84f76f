"""The dataset factory end to end: determinism, resume after SIGKILL, local pool vs Ray,
the reader's labels, ``gpnet dataset info`` and bad inputs."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gpnet.cli.main import main
from gpnet.data.config import ExecutionOptions, GenerateConfig
from gpnet.data.factory import generate_dataset
from gpnet.data.records import DatasetError, read_record
from factory_configs import small_generate_config


def tiny_config(**changes) -> GenerateConfig:
    return small_generate_config(views=2, pairs=12, pitches=2, size=(64, 48), seed=3).replace(**changes)


@pytest.fixture(scope="module")
def meshes(tmp_path_factory) -> Path:
    from gpnet.objects.synth import write_synthesized

    folder = tmp_path_factory.mktemp("meshes")
    # small, graspable, convex (fast to prepare) objects
    write_synthesized("cylinder", 1, 0, folder)
    write_synthesized("can", 2, 0, folder)
    return folder


@pytest.fixture(scope="module")
def reference(meshes, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ref") / "ds"
    manifest = generate_dataset([meshes], out, tiny_config())
    assert manifest["totals"]["objects"] == 3 and not manifest["failed"]
    return out


def object_bytes(root: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((root / "objects").glob("*.h5"))}


def manifest_content(root: Path) -> dict:
    manifest = json.loads((root / "manifest.json").read_text())
    manifest.pop("timings")
    return manifest


def test_dataset_holds_every_stage(reference):
    rec = read_record(reference / "objects" / "can-s0-000.h5")
    assert rec.num_candidates > 0 and rec.num_views == 2
    c = rec.candidates
    assert c["contacts"].shape == (rec.num_candidates, 2, 3) and np.all(np.isfinite(c["epsilon"]))
    assert set(np.unique(c["outcome"])) <= set(rec.outcome_names)
    assert np.array_equal(c["success"], c["outcome"] == 0)
    assert rec.views["depth"].shape == (2, 48, 64) and rec.views["depth"].dtype == np.float32
    assert (rec.views["mask"] == 0).any()  # the object is in view
    assert rec.config == tiny_config().to_dict() and rec.versions["gpnet"]
    # the scene is at rest on the plane and centred for the network's crop
    world = rec.vertices @ rec.scene_poses[0, :3, :3].T + rec.scene_poses[0, :3, 3]
    assert abs(world[:, 2].min()) < 2e-3
    assert np.allclose((world.min(0) + world.max(0))[:2] / 2, 0, atol=1e-9)


def test_same_seed_gives_identical_content_and_another_seed_does_not(meshes, reference, tmp_path):
    generate_dataset([meshes], tmp_path / "again", tiny_config(), ExecutionOptions(jobs=2))
    assert object_bytes(tmp_path / "again") == object_bytes(reference)
    assert manifest_content(tmp_path / "again") == manifest_content(reference)
    other = tmp_path / "other"
    generate_dataset([meshes / "can-s0-000.obj"], other, tiny_config(seed=4))
    assert (other / "objects" / "can-s0-000.h5").read_bytes() != object_bytes(reference)["can-s0-000.h5"]


def test_rerun_is_idempotent_and_a_changed_config_is_refused(meshes, reference, tmp_path):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(reference, copy)
    manifest = generate_dataset([meshes], copy, tiny_config())
    assert manifest["run"] == {"requested": 3, "generated": 0, "skipped": 3}
    with pytest.raises(DatasetError, match="another config"):
        generate_dataset([meshes], copy, tiny_config(views_per_scene=3))


def _written(out: Path) -> int:
    """Finished object files in a dataset being made (temporary files not counted)."""
    folder = out / "objects"
    return len([p for p in folder.glob("*.h5") if not p.name.startswith(".")]) if folder.is_dir() else 0


def _run_killed_at(command: list[str], out: Path, kill_points, env) -> int:
    """Run ``command`` once per kill point, SIGKILLing it as soon as that many objects are
    on disk (the progress signal; 0: at its first temporary object file, mid-write); returns
    the number of kills."""
    kills = 0
    for wanted in kill_points:
        proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        deadline = time.monotonic() + 240
        while proc.poll() is None and time.monotonic() < deadline:
            if wanted == 0:
                folder = out / "objects"
                if folder.is_dir() and any(p.name.startswith(".") for p in folder.iterdir()):
                    break
            elif _written(out) >= wanted:
                break
            time.sleep(0.005)
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            kills += 1
        proc.wait()
    return kills


def test_resume_after_sigkill_equals_an_uninterrupted_run(meshes, reference, tmp_path):
    """Killed mid-write of its first object file, then right after one object and after
    two (kill points set by the objects on disk, not by the clock), the run ends with an
    uninterrupted run's bytes and no temporary file."""
    out = tmp_path / "killed"
    config_file = tmp_path / "config.json"
    config_file.write_text(tiny_config().to_json())
    command = [sys.executable, "-m", "gpnet.cli.main", "generate", "--objects", str(meshes), "--out", str(out),
               "--config", str(config_file)]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    kills = _run_killed_at(command, out, (0, 1, 2), env)
    assert kills == 3 and _written(out) == 2
    final = subprocess.run(command, capture_output=True, text=True, env=env, timeout=300)
    assert final.returncode == 0, final.stderr
    assert object_bytes(out) == object_bytes(reference)
    assert manifest_content(out) == manifest_content(reference)
    leftovers = [p for p in out.rglob("*") if ".tmp" in p.name]
    assert leftovers == []


def test_ray_backend_gives_the_same_dataset(meshes, reference, tmp_path):
    pytest.importorskip("ray")
    generate_dataset([meshes], tmp_path / "ray", tiny_config(), ExecutionOptions(jobs=2, backend="ray"))
    assert object_bytes(tmp_path / "ray") == object_bytes(reference)


def test_reader_yields_clouds_and_ground_truth_in_one_frame(reference):
    from gpnet.data.reader import GraspViewDataset
    from gpnet.data.splits import make_splits, write_splits

    write_splits(reference, make_splits([p.stem for p in (reference / "objects").glob("*.h5")], 0.34, seed=0))
    ds = GraspViewDataset(reference, split="all")
    assert len(ds) == 6
    item = ds[0]
    rec = read_record(reference / "objects" / f"{item['object_id']}.h5")
    assert item["points"].dtype == np.float32 and item["points"].shape[1] == 3 and len(item["points"]) > 20
    assert np.all(item["points"][:, 2] > 0.002) and np.all(np.abs(item["points"][:, :2]) <= 0.11)
    # observed points lie on the posed mesh surface (same world frame as the ground truth)
    import trimesh

    pose = rec.scene_poses[item["scene"]]
    mesh = trimesh.Trimesh(rec.vertices @ pose[:3, :3].T + pose[:3, 3], rec.faces, process=False)
    dist = np.abs(trimesh.proximity.signed_distance(mesh, item["points"][:200].astype(np.float64)))
    assert np.median(dist) < 2e-3
    assert np.allclose(item["gt_centres"], item["gt_contacts"].mean(1), atol=1e-6)
    assert np.all(np.abs(item["gt_cos"]) <= 1)
    train, test = GraspViewDataset(reference, "train"), GraspViewDataset(reference, "test")
    assert not {o for o, _ in train.index} & {o for o, _ in test.index}


def test_dataset_info_cli(reference, capsys):
    assert main(["dataset", "info", str(reference), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["totals"]["objects"] == 3 and sum(report["outcomes"].values()) == report["totals"]["candidates"]
    assert 0 <= report["analytic_vs_physics"]["agreement"] <= 1


def test_bad_inputs_give_one_line_errors(tmp_path, capsys, meshes):
    assert main(["generate", "--objects", str(tmp_path / "missing"), "--out", str(tmp_path / "o")]) == 1
    assert "no such file or folder" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["generate", "--objects", str(tmp_path / "empty"), "--out", str(tmp_path / "o2")]) == 1
    assert "no mesh files" in capsys.readouterr().err
    ds = tmp_path / "corrupt"
    (ds / "objects").mkdir(parents=True)
    (ds / "config.json").write_text("{}")
    (ds / "objects" / "x.h5").write_bytes(b"broken")
    assert main(["dataset", "info", str(ds)]) == 1
    err = capsys.readouterr().err
    assert "x.h5" in err and "corrupt" in err and len(err.strip().splitlines()) == 1
    bad = tmp_path / "bad.obj"
    bad.write_bytes(b"\x00\xff garbage \x13")
    shutil_dir = tmp_path / "mixed"
    shutil_dir.mkdir()
    (shutil_dir / "bad.obj").write_bytes(bad.read_bytes())
    (shutil_dir / "can.obj").write_bytes((meshes / "can-s0-000.obj").read_bytes())
    config_file = tmp_path / "c.json"
    config_file.write_text(tiny_config().to_json())
    assert main(["generate", "--objects", str(shutil_dir), "--out", str(tmp_path / "o3"), "--config", str(config_file)]) == 1
    err = capsys.readouterr().err
    assert "bad" in err
    assert (tmp_path / "o3" / "objects" / "can.h5").is_file()  # the batch went on
    assert not (tmp_path / "o3" / "objects" / "bad.h5").exists()


# ------------------------------------------------------------------ the MuJoCo engine in the factory
@pytest.fixture(scope="module")
def mujoco_reference(meshes, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("mjref") / "ds"
    manifest = generate_dataset([meshes], out, tiny_config(engine="mujoco"))
    assert manifest["totals"]["objects"] == 3 and not manifest["failed"]
    return out


def test_mujoco_engine_is_recorded_and_deterministic_across_jobs(meshes, mujoco_reference, reference, tmp_path):
    manifest = json.loads((mujoco_reference / "manifest.json").read_text())
    assert manifest["engine"] == "mujoco" and json.loads((reference / "manifest.json").read_text())["engine"] == "pybullet"
    rec = read_record(mujoco_reference / "objects" / "can-s0-000.h5")
    assert rec.engine == "mujoco" and rec.config["engine"] == "mujoco" and rec.versions["mujoco"]
    assert rec.num_candidates > 0 and rec.candidates["success"].any()
    generate_dataset([meshes], tmp_path / "jobs2", tiny_config(engine="mujoco"), ExecutionOptions(jobs=2))
    assert object_bytes(tmp_path / "jobs2") == object_bytes(mujoco_reference)
    assert manifest_content(tmp_path / "jobs2") == manifest_content(mujoco_reference)
    assert object_bytes(mujoco_reference) != object_bytes(reference)  # another engine: other labels


def test_resume_after_sigkill_with_the_mujoco_engine(meshes, mujoco_reference, tmp_path):
    """Killed right after its first object is written and after its second (the progress
    signal is the objects folder), the run ends with an uninterrupted run's bytes."""
    out = tmp_path / "killed"
    config_file = tmp_path / "config.json"
    config_file.write_text(tiny_config(engine="mujoco").to_json())
    command = [sys.executable, "-m", "gpnet.cli.main", "generate", "--objects", str(meshes), "--out", str(out),
               "--config", str(config_file)]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    kills = _run_killed_at(command, out, (1, 2), env)
    assert kills >= 1 and 1 <= _written(out) < 3
    final = subprocess.run(command, capture_output=True, text=True, env=env, timeout=300)
    assert final.returncode == 0, final.stderr
    assert object_bytes(out) == object_bytes(mujoco_reference)
    assert manifest_content(out) == manifest_content(mujoco_reference)
    assert [p for p in out.rglob("*") if ".tmp" in p.name] == []


def test_a_retried_task_finds_its_object_written_and_does_not_write_it_again(meshes, reference, tmp_path):
    """Ray re-runs a task whose worker died; if it died after the write, the retry must not
    regenerate (or rewrite) the object. A damaged file, though, is made again."""
    from gpnet.data.factory import find_meshes, run_object_task

    out = tmp_path / "ds"
    shutil.copytree(reference, out)
    task = next(t for t in find_meshes([meshes]) if t.object_id == "can-s0-000")
    path = out / "objects" / "can-s0-000.h5"
    before = path.stat().st_mtime_ns
    done = run_object_task(task, str(out), tiny_config().to_json())
    assert done.ok and done.seconds == {} and path.stat().st_mtime_ns == before
    path.write_bytes(b"not hdf5")
    done = run_object_task(task, str(out), tiny_config().to_json())
    assert done.ok and done.seconds["total"] > 0
    assert path.read_bytes() == (reference / "objects" / "can-s0-000.h5").read_bytes()
    other = run_object_task(task, str(out), tiny_config(seed=4).to_json())  # another config: regenerated
    assert other.ok and other.seconds["total"] > 0


# ------------------------------------------------------------------ a real local Ray cluster, a worker killed
def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _task_workers() -> list[int]:
    """PIDs of Ray worker processes running a factory task now (Ray titles them ``ray::<task>``)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if b"ray::run_object_task" in (entry / "cmdline").read_bytes():
                    pids.append(int(entry.name))
            except OSError:
                continue
    return pids


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finds Ray's worker processes through /proc")
def test_ray_cluster_with_a_killed_worker_gives_the_local_dataset(meshes, reference, tmp_path):
    """A head (``ray start --head``) and a second node, both on this machine (loopback only);
    a worker process killed mid-task costs only the retry of its object: the objects already
    written are not written again, and the dataset equals the local run's bytes."""
    import tempfile

    pytest.importorskip("ray")
    ray_cli = shutil.which("ray") or str(Path(sys.executable).parent / "ray")
    port = _free_port()
    temp = tempfile.mkdtemp(prefix="gr", dir="/tmp")  # Ray's socket paths must stay short
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")
    common = ["--num-cpus=1", "--node-ip-address=127.0.0.1", "--disable-usage-stats"]
    out = tmp_path / "cluster"
    config_file = tmp_path / "config.json"
    config_file.write_text(tiny_config().to_json())
    try:
        subprocess.run([ray_cli, "start", "--head", f"--port={port}", "--include-dashboard=false",
                        f"--temp-dir={temp}", *common], check=True, env=env, capture_output=True, timeout=120)
        subprocess.run([ray_cli, "start", f"--address=127.0.0.1:{port}", *common], check=True, env=env,
                       capture_output=True, timeout=120)
        proc = subprocess.Popen([sys.executable, "-m", "gpnet.cli.main", "generate", "--objects", str(meshes),
                                 "--out", str(out), "--config", str(config_file), "--backend", "ray",
                                 "--ray-address", f"127.0.0.1:{port}"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
        killed, before = None, {}
        deadline = time.monotonic() + 240
        while proc.poll() is None and killed is None and time.monotonic() < deadline:
            written = sorted(p for p in (out / "objects").glob("*.h5") if not p.name.startswith(".")) \
                if (out / "objects").is_dir() else []  # finished objects, not temporary files
            workers = _task_workers()
            if written and workers:  # one object done, another being made: kill its worker
                before = {p.name: p.stat().st_mtime_ns for p in written}
                os.kill(workers[0], signal.SIGKILL)
                killed = workers[0]
            time.sleep(0.01)
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err.decode()[-2000:]
        assert killed is not None, "no worker was caught running a task"
    finally:
        subprocess.run([ray_cli, "stop", "--force"], env=env, capture_output=True, timeout=120)
        shutil.rmtree(temp, ignore_errors=True)
    assert object_bytes(out) == object_bytes(reference)
    assert manifest_content(out) == manifest_content(reference)
    assert {p.name: p.stat().st_mtime_ns for p in (out / "objects").glob("*.h5") if p.name in before} == before
    assert [p for p in out.rglob("*") if ".tmp" in p.name] == []


def test_manifest_ignores_a_workers_temporary_file_and_a_damaged_header(meshes, reference, tmp_path):
    """A worker's half-written temporary object file (what a kill leaves, or what another
    worker is writing while the manifest is rebuilt) is not read as an object, and a
    damaged object file is one DatasetError, then regenerated."""
    copy = tmp_path / "copy"
    shutil.copytree(reference, copy)
    good = (copy / "objects" / "can-s0-000.h5").read_bytes()
    (copy / "objects" / ".can-s0-001.h5.k2j3.tmp.h5").write_bytes(good[:5000])  # truncated mid-write
    writer_manifest = generate_dataset([meshes], copy, tiny_config())
    assert writer_manifest["run"]["generated"] == 0 and sorted(writer_manifest["objects"]) == sorted(
        p.stem for p in (reference / "objects").glob("*.h5"))
    damaged = copy / "objects" / "can-s0-000.h5"
    damaged.write_bytes(good[:2048] + bytes(len(good) - 2048))  # header block intact, the rest zeroed
    from gpnet.data.records import read_header

    with pytest.raises(DatasetError, match="can-s0-000.h5"):
        read_header(damaged)
    manifest = generate_dataset([meshes], copy, tiny_config())
    assert manifest["run"]["generated"] == 1 and not manifest["failed"]
    assert object_bytes(copy) == object_bytes(reference)
