"""Training of the 6-DOF-GraspNet-style networks: ``gpnet train --model graspnet6dof``.

The same data sources as GPNet's training (:func:`gpnet.model.batch.open_source`: a gpnet
dataset's ``train`` split, a folder of ``.npz`` views, ``synthetic:...`` smoke data), one
view per step (Adam).  Each step draws, from the view's annotated grasps
(:func:`gpnet.model.graspnet6dof.losses.sample_step_grasps`), successful grasps for the VAE
and successful, failed and hard-negative grasps for the evaluator, and minimises
``reconstruction + kl_weight · KL + evaluator_weight · BCE`` (both networks at once; they
share no weights, so this is the paper's separate training in one loop).

Run folder (as GPNet's, :mod:`gpnet.model.train`)::

    RUN/config.json            model_kind "graspnet6dof", model + train config, data, split, versions
    RUN/metrics.csv            one row per epoch (:data:`METRIC_COLUMNS`)
    RUN/checkpoints/last.pt    after every epoch (what ``--resume`` continues from)
    RUN/checkpoints/best.pt    lowest validation loss so far
    RUN/checkpoints/epoch_NNNN.pt   every ``checkpoint_every`` epochs

Validation holds out whole objects (``val_fraction`` of the ids, seeded, as GPNet's
training) and reports per epoch the losses, the evaluator's accuracy / precision / recall at
0.5, ``val_sample_success``: the share of ``val_samples`` grasps decoded from the prior
N(0, I) (no refinement) within 0.025 m and 30° of a successful annotation of the view
(GPNet's rule thresholds), and ``val_sample_coverage``: the share of the view's successful
annotations within those thresholds of one of those samples (a VAE that decodes every
latent to one safe mean grasp scores high on the first and low on the second).

Determinism: the model is initialised from ``seed``; epoch ``e`` visits the training views
in the order of a generator seeded ``(seed, e)``, and step ``s`` samples with generators
seeded ``(seed, e, s)``, so a resumed run continues as the uninterrupted one would.  One
process (no DDP).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
import torch

from gpnet.config import StageConfig, require, require_non_negative, require_positive
from gpnet.errors import ConfigError, GpnetError, InputError
from gpnet.grasp import Grasps
from gpnet.io import file_sha256, write_json
from gpnet.model.augment import rotate_view, yaw_matrix
from gpnet.model.batch import as_view, object_ids_of, open_source
from gpnet.model.checkpoint import check_device, load_checkpoint, save_checkpoint
from gpnet.model.graspnet6dof.losses import sample_step_grasps, step_loss, view_grasps, near_any
from gpnet.model.graspnet6dof.network import (MODEL_KIND, GraspNet6Dof, GraspNet6DofConfig, nearest_rotations,
                                               prepare_cloud)
from gpnet.model.train import LR_SCHEDULES, learning_rate, optimizer_step, split_objects
from gpnet.model.train import _progress, _versions, confusion as _confusion
from gpnet.model.train import _write_metrics_csv as write_metrics_csv

METRIC_COLUMNS = (
    "epoch", "steps", "seconds", "skipped_views",
    "train_total", "train_reconstruction", "train_kl", "train_evaluator",
    "val_views", "val_total", "val_reconstruction", "val_kl", "val_evaluator",
    "val_evaluator_accuracy", "val_evaluator_precision", "val_evaluator_recall", "val_sample_success",
    "val_sample_coverage",
    "lr",
)
_TERMS = ("total", "reconstruction", "kl", "evaluator")


@dataclasses.dataclass(frozen=True)
class GraspNet6DofTrainConfig(StageConfig):
    """Optimisation and per-step sampling (the networks' settings are in
    :class:`GraspNet6DofConfig`).  Lengths in metres, angles in radians unless ``_deg``.

    ``kl_weight`` multiplies the KL term (nats) against the control-point L1 (the mean over
    points and coordinates, in normalised units: m / ``scale``).  The paper's 0.01 against an L1
    summed over coordinates in metres would be about 0.033 here; the default is lower, since
    a 2-d latent that the KL term outweighs early is ignored by the decoder (posterior collapse).
    Hard negatives: a successful grasp moved by ``hard_negative_translation`` (m, range),
    turned by ``hard_negative_rotation`` (rad, range) or both, dropped when it lands within
    ``match_distance`` and ``match_angle_deg`` of a successful annotation.
    """

    epochs: int = 400               # epochs, lr, weight_decay, val_fraction, checkpoint_every: `gpnet train`'s
    lr: float = 1e-4                # defaults, shared with GPNet's training (the paper: Adam, 2e-4)
    weight_decay: float = 1e-4
    seed: int = 0
    vae_grasps: int = 64
    eval_grasps: int = 128
    positive_fraction: float = 0.5
    hard_negative_fraction: float = 0.25
    kl_weight: float = 0.01
    evaluator_weight: float = 1.0
    hard_negative_translation: tuple[float, float] = (0.02, 0.05)
    hard_negative_rotation: tuple[float, float] = (0.35, 1.2)
    match_distance: float = 0.01
    match_angle_deg: float = 20.0
    val_fraction: float = 0.2
    max_val_views: int = 200
    val_samples: int = 64
    checkpoint_every: int = 10
    yaw_augmentation: bool = False
    lr_schedule: str = "constant"
    lr_min_fraction: float = 0.05

    # settings that may change when a run is resumed
    RESUMABLE_CHANGES = ("epochs", "max_val_views", "checkpoint_every")

    def validate(self) -> None:
        owner = "GraspNet6DofTrainConfig"
        for name in ("epochs", "vae_grasps", "eval_grasps", "max_val_views", "checkpoint_every"):
            v = getattr(self, name)
            require(isinstance(v, int) and not isinstance(v, bool) and v > 0, owner, f"{name} must be a positive int")
        require(isinstance(self.val_samples, int) and self.val_samples >= 0, owner, "val_samples must be an int >= 0")
        require(isinstance(self.seed, int) and not isinstance(self.seed, bool) and self.seed >= 0, owner,
                "seed must be an int >= 0")
        require_positive(owner, lr=self.lr, match_distance=self.match_distance, match_angle_deg=self.match_angle_deg)
        require_non_negative(owner, weight_decay=self.weight_decay, kl_weight=self.kl_weight,
                             evaluator_weight=self.evaluator_weight)
        for name in ("positive_fraction", "hard_negative_fraction"):
            require(0.0 <= getattr(self, name) <= 1.0, owner, f"{name} must be in [0, 1]")
        require(self.positive_fraction + self.hard_negative_fraction <= 1.0, owner,
                "positive_fraction + hard_negative_fraction must be <= 1")
        require(0.0 <= self.val_fraction < 1.0, owner, "val_fraction must be in [0, 1)")
        for name in ("hard_negative_translation", "hard_negative_rotation"):
            lo_hi = getattr(self, name)
            require(len(lo_hi) == 2 and 0.0 <= lo_hi[0] <= lo_hi[1] and math.isfinite(lo_hi[1]), owner,
                    f"{name} must be a range (low, high) with 0 <= low <= high")
        require(isinstance(self.yaw_augmentation, bool), owner, "yaw_augmentation must be true or false")
        require(self.lr_schedule in LR_SCHEDULES, owner, f"lr_schedule must be one of {LR_SCHEDULES}")
        require(0.0 <= self.lr_min_fraction <= 1.0, owner, "lr_min_fraction must be in [0, 1]")


# ---------------------------------------------------------------------------- one view
def _step_inputs(model: GraspNet6Dof, view, config: GraspNet6DofTrainConfig, rng: np.random.Generator, device,
                 cloud_seed: int, yaw: float = 0.0):
    """The prepared cloud (on ``device``) and the step's grasps of one view, turned by ``yaw``
    (rad) about world Z first; :class:`InputError` for a view without points or grasps."""
    if yaw:
        view = rotate_view(view, yaw_matrix(yaw))
    x = prepare_cloud(view.points, model.config, seed=cloud_seed)
    if x is None:
        raise InputError("view has too few points above the table")
    grasps, success = view_grasps(view)
    if not len(grasps):
        raise InputError("view has no annotated grasps")
    return x.to(device), sample_step_grasps(grasps, success, rng, config), (grasps, success)


@torch.no_grad()
def sample_success(model: GraspNet6Dof, points: torch.Tensor, grasps, success: np.ndarray, n: int,
                   seed: int) -> tuple[float, float]:
    """``(success, coverage)`` of ``n`` grasps decoded from prior samples (seeded): the share of
    them within 0.025 m and 30° of a successful annotation (``grasps``, ``success``), and the
    share of the successful annotations within that of one of them; NaN without successes."""
    if not success.any() or n == 0:
        return float("nan"), float("nan")
    ctx = model.context(points)
    z = torch.randn(n, model.config.latent_dim, generator=torch.Generator().manual_seed(seed)).to(points.device)
    centres, rotations = model.decode(ctx, z)
    c, r = centres.double().cpu().numpy(), rotations.double().cpu().numpy()
    finite = np.isfinite(c).all(1) & np.isfinite(r).all((1, 2))
    c, r = c[finite], nearest_rotations(r[finite])
    positives = grasps[success]
    if not len(c):
        return 0.0, 0.0
    hit = near_any(c, r, positives, 0.025, 30.0)
    covered = near_any(positives.centres, positives.rotations, Grasps(c, r), 0.025, 30.0)
    return float(hit.mean()), float(covered.mean())


def evaluate_views(model: GraspNet6Dof, source: Sequence, indices: Sequence[int], config: GraspNet6DofTrainConfig,
                   device, seed: int) -> np.ndarray:
    """Sums over views: ``[n, loss terms (4), evaluator confusion (tp, fp, tn, fn),
    sample-success sum, sample-coverage sum, views with both]``; views without points or grasps
    are skipped."""
    out = np.zeros(1 + len(_TERMS) + 4 + 3)
    was_training = model.training
    model.eval()
    with torch.no_grad():
        for i in indices:
            rng = np.random.default_rng([seed, 99, int(i)])
            try:
                x, step, (grasps, success) = _step_inputs(model, as_view(source[i]), config, rng, device, int(i))
            except InputError:
                continue
            terms = step_loss(model, x, step, config.kl_weight, config.evaluator_weight,
                              torch.Generator().manual_seed(int(i)))
            conf = _confusion(terms["logits"], terms["labels"]) if terms["logits"] is not None else np.zeros(4)
            s, cov = sample_success(model, x, grasps, success, config.val_samples, seed + int(i))
            known = not math.isnan(s)
            out += np.concatenate([[1.0], [float(terms[k]) for k in _TERMS], conf,
                                   [s if known else 0.0, cov if known else 0.0, float(known)]])
    model.train(was_training)
    return out


def validation_metrics(sums: np.ndarray) -> dict[str, float]:
    """Epoch-row metrics of :func:`evaluate_views`'s sums."""
    n = sums[0]
    m: dict[str, float] = {"val_views": int(n)}
    if n == 0:
        return m
    for k, v in zip(_TERMS, sums[1:1 + len(_TERMS)]):
        m[f"val_{k}"] = float(v / n)
    tp, fp, tn, fn = sums[1 + len(_TERMS):5 + len(_TERMS)]
    total = tp + fp + tn + fn
    m["val_evaluator_accuracy"] = float((tp + tn) / total) if total else float("nan")
    m["val_evaluator_precision"] = float(tp / (tp + fp)) if tp + fp else float("nan")
    m["val_evaluator_recall"] = float(tp / (tp + fn)) if tp + fn else float("nan")
    s, cov, ns = sums[-3:]
    m["val_sample_success"] = float(s / ns) if ns else float("nan")
    m["val_sample_coverage"] = float(cov / ns) if ns else float("nan")
    return m


# ---------------------------------------------------------------------------- run folder
def _write_metrics_csv(path: Path, history: list[dict]) -> None:
    write_metrics_csv(path, history, METRIC_COLUMNS)


def _check_resume(saved: dict, model_config: GraspNet6DofConfig, config: GraspNet6DofTrainConfig, data: str) -> None:
    if saved.get("model_kind") != MODEL_KIND:
        raise ConfigError(f"--resume: the run is not a {MODEL_KIND} run (its config.json says model_kind "
                          f"{saved.get('model_kind', 'gpnet')!r})")
    if GraspNet6DofConfig.from_dict(saved["model"]) != model_config:
        raise ConfigError("--resume: the model config differs from the run's config.json")
    old = GraspNet6DofTrainConfig.from_dict(saved["train"])
    changed = [f.name for f in dataclasses.fields(GraspNet6DofTrainConfig)
               if getattr(old, f.name) != getattr(config, f.name) and f.name not in config.RESUMABLE_CHANGES]
    if changed:
        raise ConfigError(f"--resume: setting(s) {', '.join(changed)} differ from the run's config.json")
    if saved.get("data") != data:
        raise ConfigError(f"--resume: data {data!r} differs from the run's {saved.get('data')!r}")


# ---------------------------------------------------------------------------- train
def train(data, out: str | os.PathLike, config: GraspNet6DofTrainConfig | None = None,
          model_config: GraspNet6DofConfig | None = None, resume: bool = False, device: str = "cpu",
          progress: bool = False, on_epoch: Callable[[dict], None] | None = None,
          init: str | os.PathLike | None = None) -> dict[str, Any]:
    """Train (or continue training) the 6-DOF-GraspNet-style networks.

    Args:
        data: a ``--data`` spec (:func:`gpnet.model.batch.open_source`) or a sequence of views.
        out: the run folder (see the module docstring).
        config: :class:`GraspNet6DofTrainConfig` (default: its defaults); on ``resume`` only
            ``epochs``, ``max_val_views`` and ``checkpoint_every`` may change.
        model_config: :class:`GraspNet6DofConfig` (default: its defaults; on ``resume`` the
            run's, with ``init`` the checkpoint's).
        resume: continue from ``out/checkpoints/last.pt``.
        device: ``cpu``, ``cuda`` or ``cuda:N``.
        progress: show a progress bar; on_epoch: called with each epoch's metrics row.
        init: a graspnet6dof checkpoint whose weights start a new run (optimiser fresh).
    Returns:
        The last epoch's metrics row (``dict`` with the keys of :data:`METRIC_COLUMNS`).
    """
    config = config or GraspNet6DofTrainConfig()
    if not isinstance(config, GraspNet6DofTrainConfig):
        raise ConfigError(f"graspnet6dof training takes a GraspNet6DofTrainConfig, got {type(config).__name__}")
    if int(os.environ.get("WORLD_SIZE", "1") or 1) > 1:
        raise ConfigError("graspnet6dof training runs in one process (no torchrun/DDP)")
    out = Path(out)
    ckpt_dir = out / "checkpoints"
    data_desc = str(data) if isinstance(data, (str, os.PathLike)) else f"<{type(data).__name__} of {len(data)} views>"
    dev = check_device(device)
    saved = None
    if resume:
        if not (out / "config.json").is_file() or not (ckpt_dir / "last.pt").is_file():
            raise GpnetError(f"--resume: {out} holds no run to resume (no config.json / checkpoints/last.pt)")
        saved = json.loads((out / "config.json").read_text())
        if saved.get("model_kind") == MODEL_KIND:
            model_config = model_config or GraspNet6DofConfig.from_dict(saved["model"])
        _check_resume(saved, model_config, config, data_desc)
    elif (ckpt_dir / "last.pt").exists():
        raise GpnetError(f"{out} already holds a run; pass --resume to continue it or choose a new --out")
    init_payload = init_desc = None
    if init is not None and not resume:
        init_payload = load_checkpoint(init, kind=MODEL_KIND)
        init_config = GraspNet6DofConfig.from_dict(init_payload["model_config"])
        if model_config is not None and model_config != init_config:
            raise ConfigError(f"--init {init}: the checkpoint's model config differs from the requested one")
        model_config = init_config
        init_desc = {"path": str(init), "sha256": file_sha256(init)}
    elif saved is not None:
        init_desc = saved.get("init")
    model_config = model_config or GraspNet6DofConfig()

    source = open_source(data)
    ids = object_ids_of(source)
    if not ids:
        raise InputError("training data holds no views")
    train_objects, val_objects = split_objects(ids, config.val_fraction, config.seed)
    val_set = set(val_objects)
    train_idx = np.array([i for i, o in enumerate(ids) if o not in val_set], dtype=np.int64)
    val_idx = np.array([i for i, o in enumerate(ids) if o in val_set], dtype=np.int64)
    val_idx = np.sort(val_idx[np.random.default_rng([config.seed, 11]).permutation(len(val_idx))[:config.max_val_views]])

    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(config.seed)
        model = GraspNet6Dof(model_config)
    if init_payload is not None:
        model.load_state_dict(init_payload["model_state"])
    model = model.to(dev)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    history: list[dict] = []
    start_epoch, step, best = 0, 0, float("inf")
    if resume:
        payload = load_checkpoint(ckpt_dir / "last.pt", kind=MODEL_KIND)
        model.load_state_dict(payload["model_state"])
        ts = payload["train_state"]
        optimizer.load_state_dict(ts["optimizer"])
        start_epoch, step, best, history = ts["epoch"], ts["step"], ts["best"], ts["history"]
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "config.json", {
        "model_kind": MODEL_KIND, "model": model_config.to_dict(), "train": config.to_dict(), "data": data_desc,
        "init": init_desc, "split": {"train_objects": train_objects, "val_objects": val_objects,
                                     "train_views": int(len(train_idx)), "val_views": int(len(val_idx))},
        "world_size": 1, "device": str(dev), "versions": _versions(),
    })
    row: dict[str, Any] = history[-1] if history else {}
    total_steps = config.epochs * len(train_idx)
    lr = learning_rate(config, step, total_steps)
    bar = _progress(progress)
    with bar:
        for epoch in range(start_epoch, config.epochs):
            t0 = time.time()
            order = train_idx[np.random.default_rng([config.seed, epoch]).permutation(len(train_idx))]
            task = bar.add_task(f"epoch {epoch + 1}/{config.epochs}", total=len(order)) if bar.enabled else None
            sums = np.zeros(len(_TERMS) + 2)  # terms, steps, skipped
            model.train()
            for s in range(len(order)):
                rng = np.random.default_rng([config.seed, epoch, s])
                yaw = float(np.random.default_rng([config.seed, epoch, s, 1]).uniform(0.0, 2.0 * np.pi)) \
                    if config.yaw_augmentation else 0.0
                inputs = None
                for attempt in range(len(order)):  # a view without points or grasps: take the next one
                    vi = int(order[(s + attempt) % len(order)])
                    try:
                        inputs = _step_inputs(model, as_view(source[vi]), config, rng, dev, vi, yaw)
                        break
                    except InputError:
                        sums[-1] += 1
                if inputs is None:
                    raise InputError("no training view has enough points and annotated grasps")
                x, grasps, _ = inputs
                terms = step_loss(model, x, grasps, config.kl_weight, config.evaluator_weight,
                                  torch.Generator().manual_seed(int(np.random.default_rng([config.seed, epoch, s, 2])
                                                                    .integers(2 ** 31))))
                lr = optimizer_step(optimizer, terms["total"], learning_rate(config, step, total_steps))
                step += 1
                sums[:len(_TERMS)] += [float(terms[k].detach()) for k in _TERMS]
                sums[len(_TERMS)] += 1
                if task is not None:
                    bar.update(task, advance=1, description=f"epoch {epoch + 1}/{config.epochs} "
                                                           f"loss {sums[0] / sums[len(_TERMS)]:.3f}")
            n_steps = max(sums[len(_TERMS)], 1)
            row = {"epoch": epoch + 1, "steps": step, "seconds": round(time.time() - t0, 3),
                   "skipped_views": int(sums[-1])}
            row.update({f"train_{k}": float(sums[i] / n_steps) for i, k in enumerate(_TERMS)})
            row.update(validation_metrics(evaluate_views(model, source, val_idx, config, dev, config.seed)))
            row["lr"] = lr
            history.append(row)
            score = float(row.get("val_total", row["train_total"]))
            is_best = score < best
            best = min(best, score)
            state = {"optimizer": optimizer.state_dict(), "epoch": epoch + 1, "step": step, "best": best,
                     "history": history, "train_config": config.to_dict()}
            meta = {"metrics": row, "data": data_desc}
            save_checkpoint(ckpt_dir / "last.pt", model, state, meta)
            if is_best:
                save_checkpoint(ckpt_dir / "best.pt", model, None, meta)
            if (epoch + 1) % config.checkpoint_every == 0 or epoch + 1 == config.epochs:
                save_checkpoint(ckpt_dir / f"epoch_{epoch + 1:04d}.pt", model, None, meta)
            _write_metrics_csv(out / "metrics.csv", history)
            if on_epoch is not None:
                on_epoch(row)
    return row


__all__ = ["GraspNet6DofTrainConfig", "METRIC_COLUMNS", "evaluate_views", "sample_success", "train",
           "validation_metrics"]
