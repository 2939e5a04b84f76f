"""Training: loss decreases / overfits, checkpoints round-trip exactly, resume = uninterrupted,
DDP on two gloo processes, the CLI, and clear errors."""

import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from gpnet.errors import ConfigError, FileFormatError, GpnetError
from gpnet.model.batch import NpzViewFolder, TrainingView, open_source, write_view_npz
from gpnet.model.checkpoint import FORMAT_VERSION, load_checkpoint, model_from_checkpoint, save_checkpoint
from gpnet.model.loop import RunExistsError
from gpnet.model.network import GPNet, GPNetConfig, prepare_cloud
from gpnet.model.synthetic import synthetic_view, synthetic_views
from gpnet.model.train import TrainConfig, split_objects, train

TINY = GPNetConfig.tiny()
FAST = dict(proposals_per_view=128, grasps_per_view=64, lr=3e-3, checkpoint_every=1000)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def views():
    return synthetic_views(2, 2, seed=0, num_points=400)


def _csv(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_quick_training_lowers_the_loss(tmp_path, views):
    losses = []
    train(views[:2], tmp_path / "run", TrainConfig(epochs=10, val_fraction=0.0, **FAST), TINY,
          on_epoch=lambda r: losses.append(r["train_total"]))
    assert np.mean(losses[-3:]) < np.mean(losses[:3]) - 0.03
    rows = _csv(tmp_path / "run" / "metrics.csv")
    assert len(rows) == 10 and float(rows[-1]["train_total"]) == pytest.approx(losses[-1], rel=1e-4)
    cfg = json.loads((tmp_path / "run" / "config.json").read_text())
    assert GPNetConfig.from_dict(cfg["model"]) == TINY and cfg["train"]["epochs"] == 10


@pytest.mark.slow
def test_overfits_a_tiny_dataset(tmp_path):
    """2 views of one object, tiny network, 240 steps on one CPU thread (about a minute)."""
    two = synthetic_views(1, 2, seed=0, num_points=500)
    rows = []
    train(two, tmp_path / "run", TrainConfig(epochs=120, val_fraction=0.0, proposals_per_view=512,
                                            grasps_per_view=256, lr=3e-3, checkpoint_every=1000), TINY,
          on_epoch=rows.append)
    last = {k: np.mean([r[f"train_{k}"] for r in rows[-5:]]) for k in ("antipodal", "grasp", "offset", "angle")}
    assert last["antipodal"] < 0.35 and last["grasp"] < 0.1 and last["offset"] < 0.01 and last["angle"] < 0.01, last


def test_validation_holds_out_objects(tmp_path, views):
    row = train(views, tmp_path / "run", TrainConfig(epochs=1, val_fraction=0.5, **FAST), TINY)
    split = json.loads((tmp_path / "run" / "config.json").read_text())["split"]
    assert len(split["val_objects"]) == 1 and not set(split["val_objects"]) & set(split["train_objects"])
    assert split["val_views"] == 2 and row["val_views"] == 2
    for key in ("val_antipodal_accuracy", "val_antipodal_precision", "val_antipodal_recall", "val_grasp_accuracy",
                "val_centre_error_m", "val_cos_error"):
        assert np.isfinite(row[key]), key
    assert 0 <= row["val_antipodal_accuracy"] <= 1
    train_ids, val_ids = split_objects(["a", "b", "c", "d", "e"], 0.2, 0)
    assert len(val_ids) == 1 and sorted(train_ids + val_ids) == ["a", "b", "c", "d", "e"]


def test_resume_continues_the_same_run(tmp_path, views):
    cfg = dict(val_fraction=0.5, **FAST)
    full = train(views, tmp_path / "full", TrainConfig(epochs=2, **cfg), TINY)
    train(views, tmp_path / "part", TrainConfig(epochs=1, **cfg), TINY)
    with pytest.raises(RunExistsError, match=r"already holds a run; pass resume=True") as refused:
        train(views, tmp_path / "part", TrainConfig(epochs=2, **cfg), TINY)
    assert "--" not in str(refused.value) and refused.value.out == tmp_path / "part"  # the library's words
    resumed = train(views, tmp_path / "part", TrainConfig(epochs=2, **cfg), resume=True)
    assert resumed["train_total"] == full["train_total"] and resumed["val_total"] == full["val_total"]
    a = load_checkpoint(tmp_path / "full" / "checkpoints" / "last.pt")["model_state"]
    b = load_checkpoint(tmp_path / "part" / "checkpoints" / "last.pt")["model_state"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    drop = ("seconds",)
    assert [{k: v for k, v in r.items() if k not in drop} for r in _csv(tmp_path / "full" / "metrics.csv")] == \
        [{k: v for k, v in r.items() if k not in drop} for r in _csv(tmp_path / "part" / "metrics.csv")]
    with pytest.raises(ConfigError, match="lr"):
        train(views, tmp_path / "part", TrainConfig(epochs=3, **{**cfg, "lr": 1e-2}), resume=True)
    with pytest.raises(GpnetError, match="no run to resume"):
        train(views, tmp_path / "nothing", TrainConfig(epochs=1, **cfg), resume=True)


def test_a_cosine_run_resumes(tmp_path, views):
    """The scheduled learning rate enters the optimiser's state: it must be a plain float,
    or last.pt cannot be read back (torch.load(weights_only=True)) and resume fails."""
    cfg = dict(val_fraction=0.5, lr_schedule="cosine", **FAST)
    train(views, tmp_path / "run", TrainConfig(epochs=1, **cfg), TINY)
    state = torch.load(tmp_path / "run" / "checkpoints" / "last.pt", weights_only=True)["train_state"]["optimizer"]
    assert all(type(g["lr"]) is float for g in state["param_groups"])
    row = train(views, tmp_path / "run", TrainConfig(epochs=2, **cfg), resume=True)
    assert row["epoch"] == 2 and 0 < row["lr"] < 1e-3


def test_checkpoint_round_trip_reproduces_outputs_exactly(tmp_path):
    torch.manual_seed(3)
    net = GPNet(TINY).eval()
    x = prepare_cloud(synthetic_view(5, num_points=600)["points"], TINY)
    save_checkpoint(tmp_path / "m.pt", net, metadata={"note": np.float64(1.5)})
    again = model_from_checkpoint(tmp_path / "m.pt")
    with torch.no_grad():
        f1, f2 = net.point_features(x), again.point_features(x)
        a = net.anchors(x)
        ci = torch.arange(0, x.shape[0], 5)
        anchors = a[torch.arange(len(ci)) % len(a)]
        assert torch.equal(f1, f2)
        for o1, o2 in zip(net.score_proposals(x, f1, ci, anchors), again.score_proposals(x, f2, ci, anchors)):
            assert torch.equal(o1, o2)
    assert load_checkpoint(tmp_path / "m.pt")["metadata"]["note"] == 1.5


def test_checkpoint_errors(tmp_path):
    net = GPNet(TINY)
    save_checkpoint(tmp_path / "m.pt", net)
    payload = torch.load(tmp_path / "m.pt", weights_only=True)
    payload["format_version"] = FORMAT_VERSION + 1
    torch.save(payload, tmp_path / "future.pt")
    with pytest.raises(FileFormatError, match=f"format version {FORMAT_VERSION + 1}"):
        load_checkpoint(tmp_path / "future.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(FileFormatError, match="not a readable checkpoint"):
        load_checkpoint(tmp_path / "junk.pt")
    torch.save({"hello": 1}, tmp_path / "other.pt")
    with pytest.raises(FileFormatError, match="not a gpnet checkpoint"):
        load_checkpoint(tmp_path / "other.pt")
    with pytest.raises(FileFormatError, match="no such"):
        load_checkpoint(tmp_path / "missing.pt")


def test_npz_view_folder_round_trip_and_bad_files(tmp_path, views):
    for i, v in enumerate(views):
        write_view_npz(tmp_path / "views" / f"{i:03d}.npz", v)
    folder = open_source(tmp_path / "views")
    assert isinstance(folder, NpzViewFolder) and len(folder) == 4
    assert folder.view_object_ids() == [v["object_id"] for v in views]
    np.testing.assert_array_equal(folder[1].points, views[1]["points"])
    bad = dict(views[0])
    bad["gt_cos"] = bad["gt_cos"][:-1]
    with pytest.raises(GpnetError, match="same length"):
        TrainingView.from_mapping(bad)
    (tmp_path / "views" / "zzz.npz").write_bytes(b"garbage")
    with pytest.raises(FileFormatError, match="zzz.npz"):
        open_source(tmp_path / "views")[4]
    with pytest.raises(FileFormatError):
        open_source(tmp_path / "empty-does-not-exist")
    with pytest.raises(GpnetError, match="synthetic"):
        open_source("synthetic:zero")


def test_cli_train_on_npz_folder_and_resume(tmp_path, views, capsys):
    from gpnet.cli.main import main

    for i, v in enumerate(views):
        write_view_npz(tmp_path / "views" / f"{i:03d}.npz", v)
    args = ["train", "--data", str(tmp_path / "views"), "--out", str(tmp_path / "run"), "--model", "tiny",
            "--proposals", "64", "--grasps", "32", "--val-fraction", "0.5", "--threads", "1"]
    assert main(args + ["--epochs", "1"]) == 0
    assert main(args + ["--epochs", "2", "--resume"]) == 0
    assert len(_csv(tmp_path / "run" / "metrics.csv")) == 2
    capsys.readouterr()
    assert main(args + ["--epochs", "2"]) == 1  # already a run there: clear error, exit 1
    err = capsys.readouterr().err  # the CLI relays the library's refusal in its flags
    assert "already holds a run; pass --resume to continue it or choose a new --out" in err and "resume=True" not in err
    assert main(["train", "--data", str(tmp_path / "nope"), "--out", str(tmp_path / "r2")]) == 1
    assert main(["train", "--data", "synthetic:2", "--out", str(tmp_path / "r3"), "--device", "gpu0"]) == 1


@pytest.mark.slow
def test_ddp_two_gloo_processes(tmp_path):
    """`torchrun --nproc_per_node 2 gpnet train ...` on the CPU (gloo)."""
    torchrun = shutil.which("torchrun", path=str(Path(sys.executable).parent)) or shutil.which("torchrun")
    if torchrun is None:
        pytest.skip("torchrun not found")
    env = dict(os.environ, OMP_NUM_THREADS="1")
    cmd = [torchrun, "--standalone", "--nproc_per_node", "2", "-m", "gpnet.cli.main", "train",
           "--data", "synthetic:2:2", "--out", str(tmp_path / "run"), "--model", "tiny", "--epochs", "2",
           "--proposals", "128", "--grasps", "64", "--val-fraction", "0.5", "--threads", "1"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    cfg = json.loads((tmp_path / "run" / "config.json").read_text())
    assert cfg["world_size"] == 2
    rows = _csv(tmp_path / "run" / "metrics.csv")
    # 2 training views over 2 ranks: one step per rank per epoch, and both ranks' views counted
    assert [int(r["steps"]) for r in rows] == [1, 2]
    assert np.isfinite(float(rows[-1]["val_total"]))
    model_from_checkpoint(tmp_path / "run" / "checkpoints" / "last.pt")


class _DatasetLike(torch.utils.data.Dataset):
    """Mimics gpnet.data.GraspViewDataset: ``index`` of (object_id, view), float32 GT, extra keys."""

    def __init__(self, views):
        self.views = views
        self.index = [(v["object_id"], i) for i, v in enumerate(views)]
        self.loads = 0

    def __len__(self):
        return len(self.views)

    def __getitem__(self, i):
        self.loads += 1
        v = dict(self.views[i])
        for k in ("gt_contacts", "gt_centres", "gt_cos"):
            v[k] = v[k].astype(np.float32)
        v.update(view=i, scene=0)
        return v


def test_trains_on_a_torch_dataset_of_view_dicts(tmp_path, views):
    ds = _DatasetLike(views)
    row = train(ds, tmp_path / "run", TrainConfig(epochs=1, val_fraction=0.5, **FAST), TINY)
    # object ids came from .index: each view loaded once for training and validation (2 + 2),
    # and the 2 validation views once more for the inference-distribution metrics
    assert ds.loads == 6
    assert row["val_views"] == 2 and np.isfinite(row["train_total"])


def test_decoded_grasp_labels_follow_the_targets():
    from gpnet.model.losses import StepTargets, decoded_grasp_labels

    r = 0.038
    q = 4
    anchor = torch.zeros(q, 3)
    target_offset = torch.tensor([[0.2, 0.0, 0.0]] * q)          # target centre = a − r·offset
    cos_targets = torch.zeros(q, 9)
    cos_targets[:, 0] = 0.5
    mask = torch.zeros(q, 9, dtype=torch.bool)
    mask[:3, 0] = True                                            # proposal 3 has no successful pitch
    st = StepTargets(prop_point=torch.zeros(q, dtype=torch.long), prop_anchor=anchor,
                     prop_label=torch.tensor([1.0, 1.0, 1.0, 1.0]), prop_offset=target_offset, prop_cos=cos_targets,
                     prop_cos_mask=mask, grasp_point=torch.zeros(1, dtype=torch.long), grasp_centre=torch.zeros(1, 3),
                     grasp_cos=torch.zeros(1), grasp_label=torch.zeros(1), grasp_weight=torch.ones(1))
    far = 0.2 + 0.02 / r                                          # 2 cm from the target centre
    offsets = torch.tensor([[0.2, 0.0, 0.0], [far, 0.0, 0.0], [0.2, 0.0, 0.0], [0.2, 0.0, 0.0]])
    cos = torch.tensor([0.55, 0.5, 0.9, 0.5])                     # #2's pitch is off by 0.4
    labels = decoded_grasp_labels(st, offsets, cos, r, centre_tolerance=0.01, cos_tolerance=0.2)
    assert labels.tolist() == [1.0, 0.0, 0.0, 0.0]
    assert decoded_grasp_labels(st, offsets, cos, r, 0.03, 0.5).tolist() == [1.0, 1.0, 1.0, 0.0]


def test_training_on_decoded_grasps(tmp_path, views):
    rows = []
    cfg = TrainConfig(epochs=2, val_fraction=0.5, decoded_grasps_per_view=32, **FAST)
    train(views, tmp_path / "run", cfg, TINY, on_epoch=rows.append)
    assert all(r["train_decoded"] > 0 and r["val_decoded"] > 0 for r in rows)
    assert rows[-1]["train_total"] > rows[-1]["train_antipodal"] + rows[-1]["train_grasp"]
    header = _csv(tmp_path / "run" / "metrics.csv")[0]
    assert "train_decoded" in header and "val_decoded" in header
    plain = []
    train(views, tmp_path / "plain", cfg.replace(decoded_grasps_per_view=0), TINY, on_epoch=plain.append)
    assert all(r["train_decoded"] == 0 for r in plain)
    with pytest.raises(ConfigError, match="decoded_grasps_per_view"):
        TrainConfig(decoded_grasps_per_view=-1)


def test_concat_views_joins_sources_and_skips_repeated_objects():
    from gpnet.model.batch import ConcatViews, ViewList, object_ids_of

    a = ViewList(synthetic_views(2, 2, seed=0))
    b = ViewList(synthetic_views(1, 2, seed=0) + synthetic_views(1, 2, seed=1))  # one object of a's, one new
    ids_a, ids_b = object_ids_of(a), object_ids_of(b)
    both = ConcatViews([a, b])
    new_b = [i for i in ids_b if i not in set(ids_a)]
    assert len(new_b) > 0 and len(new_b) < len(ids_b)
    assert both.view_object_ids() == ids_a + new_b
    assert len(both) == len(ids_a) + len(new_b)
    assert both[len(ids_a)].object_id == new_b[0] and both[0].object_id == ids_a[0]
    assert len(ConcatViews([a, b], skip_repeated_objects=False)) == len(ids_a) + len(ids_b)
    with pytest.raises(ConfigError):
        ConcatViews([])



def test_make_optimizer_is_fused_adam_with_the_per_tensor_update():
    """The training loop's fused Adam follows the per-tensor Adam loop of method §3 (to
    float32 rounding) over several steps with weight decay and a changing learning rate."""
    import copy

    from gpnet.model.loop import make_optimizer, optimizer_step
    from gpnet.model.network import GPNet, GPNetConfig

    torch.manual_seed(0)
    a = GPNet(GPNetConfig.compact())
    b, start = copy.deepcopy(a), copy.deepcopy(a)
    fused = make_optimizer(a, 1e-3, 1e-4)
    plain = torch.optim.Adam(b.parameters(), lr=1e-3, weight_decay=1e-4, foreach=False)
    assert fused.defaults["fused"] and not plain.defaults["fused"]
    x = torch.rand(2000, 3) * 0.1
    for lr in (1e-3, 5e-4, 2e-4):
        for model, opt in ((a, fused), (b, plain)):
            optimizer_step(opt, model.point_features(x).square().mean(), lr)
    moved = 0
    for (name, pa), pb, p0 in zip(a.named_parameters(), b.parameters(), start.parameters()):
        torch.testing.assert_close(pa, pb, rtol=1e-5, atol=1e-6, msg=name)
        moved += int(not torch.equal(pa, p0))
    assert moved > 10     # the steps changed the backbone's weights: the comparison is not vacuous
