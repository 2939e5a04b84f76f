"""Training of the 6-DOF-GraspNet-style networks: ``gpnet train --model graspnet6dof``.

The same data sources as GPNet's training (:func:`gpnet.model.batch.open_source`: a gpnet
dataset's ``train`` split, a folder of ``.npz`` views, ``synthetic:...`` smoke data), one
view per step (Adam).  Each step draws, from the view's annotated grasps
(:func:`gpnet.model.graspnet6dof.losses.sample_step_grasps`), successful grasps for the VAE
and successful, failed and hard-negative grasps for the evaluator, and minimises
``reconstruction + kl_weight · KL + evaluator_weight · BCE`` (both networks at once; they
share no weights, so this is the paper's separate training in one loop).

Run folder (as GPNet's, :mod:`gpnet.model.train`; the set-up, resume and epoch loop are
shared with it, :mod:`gpnet.model.loop`)::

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
import math
import os
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
import torch

from gpnet.config import StageConfig, require, require_non_negative, require_positive
from gpnet.errors import ConfigError, InputError
from gpnet.grasp import Grasps
from gpnet.model.augment import rotate_view, yaw_matrix
from gpnet.model.batch import as_view
from gpnet.model.checkpoint import check_device
from gpnet.model.graspnet6dof.losses import sample_step_grasps, step_loss, view_grasps, near_any
from gpnet.model.graspnet6dof.network import (MODEL_KIND, GraspNet6Dof, GraspNet6DofConfig, nearest_rotations,
                                               prepare_cloud)
from gpnet.model.loop import LR_SCHEDULES, evaluating, run_epochs, set_up_run, validation_inputs
from gpnet.model.train import confusion as _confusion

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

    def inputs(i: int, rng: np.random.Generator):
        return _step_inputs(model, as_view(source[i]), config, rng, device, i)

    with evaluating(model):
        for i, (x, step, (grasps, success)) in validation_inputs(indices, seed, inputs):
            terms = step_loss(model, x, step, config.kl_weight, config.evaluator_weight, torch.Generator().manual_seed(i))
            conf = _confusion(terms["logits"], terms["labels"]) if terms["logits"] is not None else np.zeros(4)
            s, cov = sample_success(model, x, grasps, success, config.val_samples, seed + i)
            known = not math.isnan(s)
            out += np.concatenate([[1.0], [float(terms[k]) for k in _TERMS], conf,
                                   [s if known else 0.0, cov if known else 0.0, float(known)]])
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


# ---------------------------------------------------------------------------- one step
@dataclasses.dataclass(frozen=True)
class _Step:
    """The training step on one view (:class:`gpnet.model.loop.ViewStep`): both networks at once."""

    model: GraspNet6Dof
    source: Sequence
    config: GraspNet6DofTrainConfig
    device: torch.device

    terms = _TERMS
    unusable = "no training view has enough points and annotated grasps"

    def key(self, epoch: int, step: int) -> list[int]:
        return [self.config.seed, epoch, step]

    def inputs(self, view: int, epoch: int, rng: np.random.Generator, yaw: float):
        return _step_inputs(self.model, as_view(self.source[view]), self.config, rng, self.device, view, yaw)

    def loss(self, inputs, key: list[int]) -> dict[str, torch.Tensor]:
        x, grasps, _ = inputs
        seed = int(np.random.default_rng([*key, 2]).integers(2 ** 31))  # the VAE's reparameterisation noise
        return step_loss(self.model, x, grasps, self.config.kl_weight, self.config.evaluator_weight,
                         torch.Generator().manual_seed(seed))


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
    Raises:
        gpnet.model.loop.RunExistsError: ``out`` holds a run and ``resume`` is False.
    """
    config = config or GraspNet6DofTrainConfig()
    if not isinstance(config, GraspNet6DofTrainConfig):
        raise ConfigError(f"graspnet6dof training takes a GraspNet6DofTrainConfig, got {type(config).__name__}")
    if int(os.environ.get("WORLD_SIZE", "1") or 1) > 1:
        raise ConfigError("graspnet6dof training runs in one process (no torchrun/DDP)")
    dev = check_device(device)
    run = set_up_run(data, Path(out), config, model_cls=GraspNet6DofConfig, make_model=GraspNet6Dof,
                     model_config=model_config, resume=resume, init=init, device=dev, kind=MODEL_KIND,
                     records_kind=True)
    run.write_config({"model_kind": MODEL_KIND, **run.record(config, 1, dev)})

    def validation() -> dict:
        return validation_metrics(evaluate_views(run.model, run.source, run.split.val_idx, config, dev, config.seed))

    return run_epochs(run, config, _Step(run.model, run.source, config, dev), METRIC_COLUMNS, validation=validation,
                      progress=progress, on_epoch=on_epoch)


__all__ = ["GraspNet6DofTrainConfig", "METRIC_COLUMNS", "evaluate_views", "sample_success", "train",
           "validation_metrics"]
