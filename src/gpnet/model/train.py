"""Training of GPNet: ``gpnet train --data DATASET --out RUN`` (method §3: Adam 1e-4, weight
decay 1e-4, one view per step).

Run folder::

    RUN/config.json            resolved model + train config, data source, split, versions
    RUN/metrics.csv            one row per epoch (train losses, validation metrics)
    RUN/checkpoints/last.pt    after every epoch (what ``--resume`` continues from)
    RUN/checkpoints/best.pt    lowest validation loss so far
    RUN/checkpoints/epoch_NNNN.pt   every ``checkpoint_every`` epochs
    RUN/tensorboard/           scalars, when the ``tensorboard`` package is installed

Determinism: the model is initialised from ``seed``; epoch ``e`` visits the training views
in the order of a generator seeded ``(seed, e)``; step ``s`` of epoch ``e`` on rank ``k``
samples with a generator seeded ``(seed, e, s, k)``.  A resumed run therefore continues
exactly as the uninterrupted one would (same machine, same thread count).

Validation holds out whole objects (``val_fraction`` of the object ids, seeded) and reports
per epoch: losses, antipodal and grasp classifier accuracy / precision / recall (at 0.5),
the centre error (m) and the cos θ error of the regression on antipodal positives (all on
the balanced training sampler); and, on up to ``inference_val_views`` of those views, the
inference distribution (:func:`evaluate_inference`): antipodal precision / recall over the
proposals inference scores (every pair of the view, or the same random subset of it), the
grasps per view the default pipeline keeps, and their rule-based success@10 % against the
view's annotated grasps.

Speed: what depends only on a view's points (the backbone's FPS / ball-query /
interpolation indices) is computed once per view and cached (``cache_geometry``); the
cached and uncached steps give the same loss.  ``yaw_augmentation`` rotates each step's
view about the world Z axis (:mod:`gpnet.model.augment`; the cache stays valid);
``depth_noise`` reads every view of a gpnet dataset through the depth-sensor noise model
(:mod:`gpnet.render.noise`, view ``i`` seeded ``(seed, i)``: the same noise each epoch, so
the annotations are mapped to the noisy points and the cache stays valid);
``weight_repeats`` weights instead of repeating scarce examples
(:mod:`gpnet.model.losses`); ``lr_schedule="cosine"`` decays the learning rate to
``lr_min_fraction`` of ``lr`` over the run's steps.

Several processes: run the same command under ``torchrun --nproc_per_node N``; each rank
takes every N-th view of the epoch order (padded so that all ranks take equally many
steps), gradients are averaged by DDP (gloo on CPU, NCCL on CUDA), rank 0 writes files.

The run folder's set-up and resume and the epoch loop are shared with the 6-DOF baseline's
trainer (:mod:`gpnet.model.loop`); this module brings GPNet's step on one view and its
validation.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
import torch

from gpnet.config import StageConfig, require, require_non_negative, require_positive
from gpnet.data.labels import LabelConfig, MappedGrasps, anchor_targets, map_view_grasps, view_targets
from gpnet.errors import ConfigError, InputError
from gpnet.model.batch import as_view
from gpnet.model.checkpoint import check_device
from gpnet.model.augment import rotate_view, yaw_matrix
from gpnet.model.backbone import BackbonePlan
from gpnet.model.loop import (LR_SCHEDULES, Dist, Run, evaluating, init_distributed, learning_rate, run_epochs,
                              set_up_run, split_objects, validation_inputs)
from gpnet.model.losses import OFFSET_LOSSES, closest_cos_error, decoded_grasp_labels, gpnet_loss, sample_step_targets
from gpnet.model.network import GPNet, GPNetConfig, prepare_cloud
from gpnet.model.proposals import Candidates, CompactCandidates

METRIC_COLUMNS = (
    "epoch", "steps", "seconds", "skipped_views",
    "train_total", "train_antipodal", "train_grasp", "train_offset", "train_angle", "train_decoded",
    "val_views", "val_total", "val_antipodal", "val_grasp", "val_offset", "val_angle", "val_decoded",
    "val_antipodal_accuracy", "val_antipodal_precision", "val_antipodal_recall",
    "val_grasp_accuracy", "val_grasp_precision", "val_grasp_recall",
    "val_centre_error_m", "val_cos_error",
    "val_inference_views", "val_pairs_precision", "val_pairs_recall", "val_grasps_mean", "val_rule_success10",
    "lr",
)
_LOSS_TERMS = ("total", "antipodal", "grasp", "offset", "angle", "decoded")


@dataclasses.dataclass(frozen=True)
class TrainConfig(StageConfig):
    """Optimisation and sampling settings (the model's are in :class:`GPNetConfig`).

    ``decoded_grasps_per_view`` > 0 (not in the original) also trains the grasp classifier
    on the grasps the network itself decodes from that many antipodal-positive proposals
    per step, labelled by :func:`gpnet.model.losses.decoded_grasp_labels` (centre within
    ``decoded_centre_tolerance`` m and cos θ within ``decoded_cos_tolerance`` of a
    successful annotation), with weight ``decoded_weight``: at inference the classifier
    ranks decoded grasps, which the annotated grasps alone never show it.
    """

    epochs: int = 400
    lr: float = 1e-4
    weight_decay: float = 1e-4
    seed: int = 0
    proposals_per_view: int = 4000
    positive_fraction: float = 0.5
    grasps_per_view: int = 2000
    grasp_positive_fraction: float = 0.5
    unlabelled_negative_fraction: float = 0.25
    offset_weight: float = 1.0
    angle_weight: float = 0.01
    decoded_grasps_per_view: int = 0       # 0: the original (grasp head sees annotated grasps only)
    decoded_weight: float = 1.0
    decoded_centre_tolerance: float = 0.01
    decoded_cos_tolerance: float = 0.2
    val_fraction: float = 0.2
    max_val_views: int = 200
    inference_val_views: int = 40
    checkpoint_every: int = 10
    cache_geometry: bool = True
    fresh_subsample: bool = False
    yaw_augmentation: bool = False
    depth_noise: bool = False              # the reader's sensor-noise model on every view's depth (a gpnet dataset)
    weight_repeats: bool = False
    offset_loss: str = "mean"
    lr_schedule: str = "constant"
    lr_min_fraction: float = 0.05

    def validate(self) -> None:
        owner = "TrainConfig"
        for name in ("epochs", "proposals_per_view", "grasps_per_view", "max_val_views", "checkpoint_every"):
            v = getattr(self, name)
            require(isinstance(v, int) and not isinstance(v, bool) and v > 0, owner, f"{name} must be a positive int")
        require(isinstance(self.seed, int) and self.seed >= 0, owner, "seed must be an int >= 0")
        require_positive(owner, lr=self.lr)
        require_non_negative(owner, weight_decay=self.weight_decay, offset_weight=self.offset_weight,
                             angle_weight=self.angle_weight, decoded_weight=self.decoded_weight)
        require(isinstance(self.decoded_grasps_per_view, int) and not isinstance(self.decoded_grasps_per_view, bool)
                and self.decoded_grasps_per_view >= 0, owner, "decoded_grasps_per_view must be an int >= 0")
        require_positive(owner, decoded_centre_tolerance=self.decoded_centre_tolerance,
                         decoded_cos_tolerance=self.decoded_cos_tolerance)
        require(isinstance(self.inference_val_views, int) and self.inference_val_views >= 0, owner,
                "inference_val_views must be an int >= 0")
        for name in ("cache_geometry", "fresh_subsample", "yaw_augmentation", "depth_noise", "weight_repeats"):
            require(isinstance(getattr(self, name), bool), owner, f"{name} must be true or false")
        require(self.offset_loss in OFFSET_LOSSES, owner, f"offset_loss must be one of {OFFSET_LOSSES}")
        require(self.lr_schedule in LR_SCHEDULES, owner, f"lr_schedule must be one of {LR_SCHEDULES}")
        require(0.0 <= self.lr_min_fraction <= 1.0, owner, "lr_min_fraction must be in [0, 1]")
        for name in ("positive_fraction", "grasp_positive_fraction", "unlabelled_negative_fraction", "val_fraction"):
            v = getattr(self, name)
            require(0.0 <= v <= 1.0 if name != "val_fraction" else 0.0 <= v < 1.0, owner, f"{name} out of range: {v}")

    # settings that may change when a run is resumed
    RESUMABLE_CHANGES = ("epochs", "max_val_views", "inference_val_views", "checkpoint_every", "cache_geometry")


# ---------------------------------------------------------------------------- one view
class GeometryCache:
    """Per-view cache of what depends only on a view's points and annotations: the prepared
    cloud ``(P, 3)`` float32 (m, world, before augmentation), its :class:`BackbonePlan` (int16
    indices), its neighbour candidates (:class:`gpnet.model.proposals.CompactCandidates`, int16
    CSR) and its annotations mapped onto the points (:class:`gpnet.data.labels.MappedGrasps`),
    keyed by ``(view index, cloud seed)``; a yaw of the cloud changes none of them but the
    mapped centres, which turn with it. Memory grows with the points per view (see the README's
    training figures)."""

    def __init__(self):
        self.entries: dict[tuple[int, int], tuple[torch.Tensor, BackbonePlan, CompactCandidates, MappedGrasps]] = {}

    def get(self, model: GPNet, view, key: tuple[int, int], cloud_seed: int
            ) -> tuple[torch.Tensor, BackbonePlan, CompactCandidates, MappedGrasps]:
        if len(view.points) <= model.config.max_points:  # not subsampled: the seed does not matter
            key = (key[0], -1)
        hit = self.entries.get(key)
        if hit is None:
            x = prepare_cloud(view.points, model.config, seed=cloud_seed)
            on = x.to(next(model.parameters()).device)
            hit = self.entries[key] = (x, model.plan(on).compact(), model.candidates(on).compact(),
                                       _mapped_grasps(model, x, view))
        return hit


def _label_config(model: GPNet) -> LabelConfig:
    """The target mapping's thresholds for ``model`` (its anchor radius)."""
    return LabelConfig(anchor_radius=model.config.anchor_radius)


def _mapped_grasps(model: GPNet, x: torch.Tensor, view) -> MappedGrasps:
    """``view``'s annotations mapped onto its prepared cloud ``x (P, 3)`` (same frame)."""
    return map_view_grasps(x.cpu().numpy(), view.gt_contacts, view.gt_centres, view.gt_cos, view.gt_success,
                           _label_config(model))


def _view_step_inputs(model: GPNet, view, config: TrainConfig, rng: np.random.Generator, device, cloud_seed: int,
                      cache: GeometryCache | None = None, key: tuple[int, int] | None = None, yaw: float = 0.0):
    """The prepared cloud, the step's sampled targets, and the backbone plan and neighbour
    candidates (both None without a cache) of one view, rotated by ``yaw`` (rad) about world
    Z first."""
    mc = model.config
    plan = candidates = mapped = None
    if cache is not None and (key is None or key[1] == -1 or len(view.points) <= mc.max_points):
        # (a fresh subsample of a large cloud, key (view, seed), is not worth keeping)
        x, plan, candidates, mapped = cache.get(model, view, key if key is not None else (cloud_seed, -1), cloud_seed)
        plan = plan.to(device)
    else:
        x = prepare_cloud(view.points, mc, seed=cloud_seed)
    if yaw:
        if not model.plan_is_yaw_invariant:
            raise ConfigError("yaw augmentation needs a model whose scale is the same in x and y")
        r = yaw_matrix(yaw)
        x = torch.from_numpy((x.double().numpy() @ r.T).astype(np.float32))
        if mapped is None:
            view = rotate_view(view, r)
        else:  # the cached mapping, its centres turned with the cloud (the GT itself is not needed)
            mapped = mapped.rotated(r)
    x = x.to(device)
    if candidates is not None:  # the cached lists, distances measured in the (rotated) cloud
        candidates = candidates.expand(x)
    anchors = model.anchors(x)
    if anchors.shape[0] == 0:
        raise InputError("no anchors inside the cloud's bounding box")
    if mapped is None:
        mapped = _mapped_grasps(model, x, view)
    targets = anchor_targets(mapped, anchors.cpu().numpy(), _label_config(model))
    st = sample_step_targets(x, anchors, targets, rng, config.proposals_per_view, config.positive_fraction,
                             config.grasps_per_view, config.grasp_positive_fraction,
                             config.unlabelled_negative_fraction, mc.pair_radius, config.weight_repeats)
    return x, st, plan, candidates


def _step_loss(module, model: GPNet, x, st, config: TrainConfig, plan: BackbonePlan | None = None,
               candidates: Candidates | None = None) -> tuple[dict, tuple]:
    """One view's forward pass (through ``module``: the model or its DDP wrapper) and loss
    terms; returns the terms and the network outputs (grasp logits of the GT grasps only)."""
    n_pos = int((st.prop_label > 0.5).sum())
    d = min(config.decoded_grasps_per_view, n_pos)
    anti, offsets, cos, grasp = module(x, st.prop_point, st.prop_anchor, st.grasp_point, st.grasp_centre,
                                       st.grasp_cos, decoded=d, plan=plan, candidates=candidates)
    labels = None
    if d:
        labels = decoded_grasp_labels(st, offsets[:d], cos[:d], model.config.anchor_radius,
                                      config.decoded_centre_tolerance, config.decoded_cos_tolerance)
    terms = gpnet_loss(anti, offsets, cos, grasp, st, config.offset_weight, config.angle_weight, labels,
                       config.decoded_weight, config.offset_loss)
    return terms, (anti, offsets, cos, grasp[:grasp.shape[0] - d])


def confusion(logits: torch.Tensor, labels: torch.Tensor, weight: torch.Tensor | None = None) -> np.ndarray:
    """``[tp, fp, tn, fn]`` (weighted counts) of logits ``> 0`` against labels ``> 0.5``."""
    pred = logits > 0
    true = labels > 0.5
    w = torch.ones_like(labels) if weight is None else weight
    return np.array([float((w * (pred & true)).sum()), float((w * (pred & ~true)).sum()),
                     float((w * (~pred & ~true)).sum()), float((w * (~pred & true)).sum())])


def _rates(c: np.ndarray) -> tuple[float, float, float]:
    tp, fp, tn, fn = c
    n = c.sum()
    return ((tp + tn) / n if n else float("nan"), tp / (tp + fp) if tp + fp else float("nan"),
            tp / (tp + fn) if tp + fn else float("nan"))


def evaluate_views(model: GPNet, source: Sequence, indices: Sequence[int], config: TrainConfig, device,
                   seed: int) -> np.ndarray:
    """Sums over views: ``[n, loss terms (5), antipodal confusion (tp, fp, tn, fn),
    grasp confusion (4), centre error sum, cos error sum, n positives, n with cos]`` (see
    :func:`validation_metrics`); views with too few points are skipped."""
    out = np.zeros(1 + len(_LOSS_TERMS) + 4 + 4 + 4)

    def inputs(i: int, rng: np.random.Generator):
        return _view_step_inputs(model, as_view(source[i]), config, rng, device, cloud_seed=i)

    with evaluating(model):
        for _, (x, st, _plan, _candidates) in validation_inputs(indices, seed, inputs):
            terms, (anti, offsets, cos, grasp) = _step_loss(model, model, x, st, config)
            pos = st.prop_label > 0.5
            centre_err = (model.config.anchor_radius * (offsets[pos] - st.prop_offset[pos])).norm(dim=-1)
            has = pos & st.prop_cos_mask.any(1)
            cos_err = closest_cos_error(cos[has], st.prop_cos[has], st.prop_cos_mask[has]).sqrt()
            out += np.concatenate([[1.0], [float(terms[k]) for k in _LOSS_TERMS],
                                   confusion(anti, st.prop_label), confusion(grasp, st.grasp_label, st.grasp_weight),
                                   [float(centre_err.sum()), float(cos_err.sum()), float(pos.sum()),
                                    float(has.sum())]])
    return out


def evaluate_inference(model: GPNet, source: Sequence, indices: Sequence[int], device, seed: int,
                       predict_config=None, rule_config=None) -> np.ndarray:
    """Validation on the distribution inference sees, summed over views: ``[n, tp, fp, fn,
    grasps, rule success@10 % (percent), views with grasps]``.

    Per view: the antipodal head scores the proposals :func:`gpnet.model.inference.predict_cloud`
    scores (every (point, anchor) pair within ``pair_radius``, or the same seeded random
    subset of ``max_proposals``), labelled by the view's targets (a pair is positive when an
    annotated grasp's centre lies within the anchor radius of the anchor, as in training);
    then the whole default pipeline (``predict_config``, no camera) runs and its grasps are
    matched by rule (:func:`gpnet.evaluate.rule.match_predictions`, ``rule_config``) against
    the view's successful annotated grasps.
    """
    from gpnet.evaluate.config import RuleConfig
    from gpnet.evaluate.rule import match_predictions
    from gpnet.grasp import Grasps
    from gpnet.model.inference import PredictConfig, predict_cloud
    from gpnet.model.proposals import proposal_pairs

    predict_config = predict_config or PredictConfig(seed=seed)
    rule_config = rule_config or RuleConfig()
    out = np.zeros(7)
    mc = model.config
    with evaluating(model):
        for i in indices:
            view = as_view(source[i])
            try:
                x = prepare_cloud(view.points, mc, seed=int(i)).to(device)
            except InputError:
                continue
            anchors = model.anchors(x)
            if anchors.shape[0] == 0:
                continue
            targets = view_targets(x.cpu().numpy(), view.gt_contacts, view.gt_centres, view.gt_cos, view.gt_success,
                                   anchors.cpu().numpy(), _label_config(model))
            pi, ai = proposal_pairs(x, anchors, torch.arange(x.shape[0], device=x.device), mc.pair_radius)
            if pi.shape[0] > predict_config.max_proposals:
                g = torch.Generator().manual_seed(predict_config.seed)
                pick = torch.sort(torch.randperm(pi.shape[0], generator=g)[:predict_config.max_proposals]).values
                pi, ai = pi[pick.to(x.device)], ai[pick.to(x.device)]
            features = model.point_features(x)
            logits, _, _ = model.score_proposals(x, features, pi, anchors[ai])
            positive = set((targets.pos_point * anchors.shape[0] + targets.pos_anchor).tolist())
            label = torch.tensor([k in positive for k in (pi * anchors.shape[0] + ai).cpu().tolist()], dtype=torch.bool)
            pred = (logits > 0).cpu()
            grasps = predict_cloud(model, x, predict_config)
            ok = view.gt_success
            positives = Grasps.from_contacts(view.gt_contacts[ok, 0], view.gt_contacts[ok, 1],
                                             np.arccos(np.clip(view.gt_cos[ok], -1, 1)))
            success = float(match_predictions(grasps, positives, rule_config).success_percent([10.0])[0]) \
                if len(grasps) else 0.0
            out += [1, float((pred & label).sum()), float((pred & ~label).sum()), float((~pred & label).sum()),
                    len(grasps), success, float(len(grasps) > 0)]
    return out


def inference_metrics(sums: np.ndarray) -> dict[str, float]:
    """Epoch-row metrics of :func:`evaluate_inference`'s sums."""
    n, tp, fp, fn, grasps, success, _ = sums
    if n == 0:
        return {"val_inference_views": 0}
    return {"val_inference_views": int(n), "val_pairs_precision": tp / (tp + fp) if tp + fp else float("nan"),
            "val_pairs_recall": tp / (tp + fn) if tp + fn else float("nan"), "val_grasps_mean": grasps / n,
            "val_rule_success10": success / n}


def validation_metrics(sums: np.ndarray) -> dict[str, float]:
    n = sums[0]
    m: dict[str, float] = {"val_views": int(n)}
    if n == 0:
        return m
    t = 1 + len(_LOSS_TERMS)
    for k, v in zip(_LOSS_TERMS, sums[1:t]):
        m[f"val_{k}"] = float(v / n)
    for name, c in (("antipodal", sums[t:t + 4]), ("grasp", sums[t + 4:t + 8])):
        acc, prec, rec = _rates(c)
        m[f"val_{name}_accuracy"], m[f"val_{name}_precision"], m[f"val_{name}_recall"] = \
            float(acc), float(prec), float(rec)
    e = sums[t + 8:t + 12]
    m["val_centre_error_m"] = float(e[0] / e[2]) if e[2] else float("nan")
    m["val_cos_error"] = float(e[1] / e[3]) if e[3] else float("nan")
    return m


# ---------------------------------------------------------------------------- one step, validation
@dataclasses.dataclass(frozen=True)
class _Step:
    """GPNet's training step on one view (:class:`gpnet.model.loop.ViewStep`)."""

    model: GPNet
    module: torch.nn.Module         # the model, or its DDP wrapper (which averages the gradients)
    source: Sequence
    config: TrainConfig
    dist: Dist
    cache: GeometryCache | None

    terms = _LOSS_TERMS
    unusable = "no training view has enough points for the network"

    def key(self, epoch: int, step: int) -> list[int]:
        return [self.config.seed, epoch, step, self.dist.rank]

    def inputs(self, view: int, epoch: int, rng: np.random.Generator, yaw: float):
        config = self.config
        # a fresh subsample draws its own seed per epoch; otherwise the view's one subsample is cached
        cloud_seed = int(np.random.default_rng([config.seed, epoch, view, 2]).integers(2 ** 31)) \
            if config.fresh_subsample else view
        return _view_step_inputs(self.model, as_view(self.source[view]), config, rng, self.dist.device, cloud_seed,
                                 self.cache, (view, cloud_seed if config.fresh_subsample else -1), yaw)

    def loss(self, inputs, key: list[int]) -> dict[str, torch.Tensor]:
        x, st, plan, candidates = inputs
        return _step_loss(self.module, self.model, x, st, self.config, plan, candidates)[0]


def _validation(run: Run, config: TrainConfig, d: Dist) -> tuple[Callable[[], dict], Callable[[], dict]]:
    """The epoch's validation, each rank on its share of the views: the losses and classifier
    metrics (:func:`evaluate_views`), then the inference-distribution metrics
    (:func:`evaluate_inference`, on the first ``inference_val_views`` validation views)."""
    val_idx = run.split.val_idx

    def losses() -> dict:
        return validation_metrics(d.all_sum(evaluate_views(run.model, run.source, val_idx[d.rank::d.world], config,
                                                           d.device, config.seed)))

    def inference() -> dict:
        if not config.inference_val_views:
            return {}
        chosen = val_idx[:config.inference_val_views]
        return inference_metrics(d.all_sum(evaluate_inference(run.model, run.source, chosen[d.rank::d.world],
                                                              d.device, config.seed)))

    return losses, inference


def _ddp(model: GPNet, d: Dist) -> torch.nn.Module:
    """``model`` wrapped for DDP under torchrun (itself in one process)."""
    if d.world <= 1:
        return model
    from torch.nn.parallel import DistributedDataParallel

    return DistributedDataParallel(model, device_ids=[d.device.index] if d.device.type == "cuda" else None)


# ---------------------------------------------------------------------------- train
def train(data, out: str | os.PathLike, config: TrainConfig | None = None, model_config: GPNetConfig | None = None,
          resume: bool = False, device: str = "cpu", progress: bool = False,
          on_epoch: Callable[[dict], None] | None = None,
          init: str | os.PathLike | None = None) -> dict[str, Any]:
    """Train (or continue training) GPNet; returns the last epoch's metrics row.

    Args:
        data: a ``--data`` spec (see :func:`gpnet.model.batch.open_source`) or a sequence of views.
        out: the run folder.
        config, model_config: settings (defaults: :class:`TrainConfig`, :class:`GPNetConfig`);
            on ``resume`` the model config is read from the run and ``config`` may only change
            ``epochs``, ``max_val_views`` and ``checkpoint_every``.
        resume: continue from ``out/checkpoints/last.pt``.
        init: a checkpoint whose weights start a *new* run (fine-tuning, or a second sitting
            with changed loss settings); its model config is used when ``model_config`` is
            None and must equal ``model_config`` otherwise.  The optimiser starts fresh.
            Recorded (path and SHA-256) in the run's ``config.json``.
        device: ``cpu``, ``cuda`` or ``cuda:N`` (under torchrun each rank takes its LOCAL_RANK GPU).
    Raises:
        gpnet.model.loop.RunExistsError: ``out`` holds a run and ``resume`` is False.
    """
    config = config or TrainConfig()
    check_device(device)
    d = init_distributed(device)
    run = set_up_run(data, Path(out), config, model_cls=GPNetConfig, make_model=GPNet, model_config=model_config,
                     resume=resume, init=init, device=d.device, kind="gpnet",
                     init_hint=" (leave the model size out to take the checkpoint's)")
    if d.main:
        run.write_config(run.record(config, d.world, d.device))
    step = _Step(run.model, _ddp(run.model, d), run.source, config, d,
                 GeometryCache() if config.cache_geometry else None)
    losses, inference = _validation(run, config, d)
    # a failing validation must not lose the epoch's steps: last.pt is written before it too
    return run_epochs(run, config, step, METRIC_COLUMNS, timed_validation=losses, validation=inference, dist=d,
                      save_before_validation=True, tensorboard=True, progress=progress, on_epoch=on_epoch)


__all__ = ["TrainConfig", "train", "split_objects", "evaluate_views", "validation_metrics", "evaluate_inference",
           "inference_metrics", "learning_rate", "GeometryCache"]
