"""Losses and per-step grasp sampling of the 6-DOF-GraspNet-style networks.

* VAE: the L1 distance between the gripper's control points at the decoded pose and at the
  annotated pose (:func:`control_point_l1`, in the networks' normalised units: metres divided
  by :attr:`GraspNet6DofConfig.scale`; the nearer of the annotated pose and its 180° twin
  about Z), plus ``kl_weight`` times the KL divergence of the posterior from N(0, I).
* Evaluator: binary cross-entropy on successful annotated grasps (label 1), failed annotated
  grasps (label 0) and **hard negatives** (label 0): successful grasps perturbed by a random
  translation and rotation (:func:`perturb`), kept only where the result is not near any
  successful annotation (:func:`near_any`: centre within ``match_distance`` m and
  orientation within ``match_angle_deg``, symmetric), as the paper's perturbed positives.

Poses are :mod:`gpnet.grasp` ones: MIDPOINT centres ``(N, 3)`` (m, world), rotations
``(N, 3, 3)`` world ← gripper.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import torch

from gpnet.grasp import Grasps, pairwise_centre_distance, pairwise_rotation_distance
from gpnet.model.graspnet6dof.network import TWIN_PERMUTATION


def control_point_l1(pred_points: torch.Tensor, target_points: torch.Tensor) -> torch.Tensor:
    """``(N,)`` mean absolute difference between control points ``(N, K, 3)`` of predicted and
    target poses, the smaller over the target and its 180° twin (the points permuted by
    :data:`TWIN_PERMUTATION`); the unit is that of the points."""
    direct = (pred_points - target_points).abs().mean(dim=(1, 2))
    twin = (pred_points - target_points[:, list(TWIN_PERMUTATION)]).abs().mean(dim=(1, 2))
    return torch.minimum(direct, twin)


def kl_divergence(mean: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """``(N,)`` KL(N(mean, exp(logvar)) ‖ N(0, I)) of posteriors ``(N, L)`` (nats)."""
    return -0.5 * (1.0 + logvar - mean.square() - logvar.exp()).sum(-1)


def near_any(centres: np.ndarray, rotations: np.ndarray, positives: Grasps, distance: float, angle_deg: float,
             chunk: int = 4096) -> np.ndarray:
    """``(N,)`` bool: grasp ``n`` (centres ``(N, 3)`` m, rotations ``(N, 3, 3)``) has a
    ``positives`` grasp with its centre within ``distance`` m and its orientation within
    ``angle_deg`` (the gripper's 180° twin counts as the same grasp)."""
    out = np.zeros(len(centres), dtype=bool)
    if not len(positives) or not len(centres):
        return out
    limit = math.radians(angle_deg)
    for s in range(0, len(positives), chunk):
        p = positives[s:s + chunk]
        close = pairwise_centre_distance(centres, p.centres) <= distance
        rows = np.nonzero(close.any(1) & ~out)[0]
        if len(rows):
            ang = pairwise_rotation_distance(rotations[rows], p.rotations)
            out[rows] |= (close[rows] & (ang <= limit)).any(1)
    return out


def random_rotation_vectors(n: int, rng: np.random.Generator, low: float, high: float) -> np.ndarray:
    """``(n, 3)`` rotation vectors: uniform random axes, angles uniform in ``[low, high]`` rad."""
    axes = rng.normal(size=(n, 3))
    axes /= np.maximum(np.linalg.norm(axes, axis=1, keepdims=True), 1e-12)
    return axes * rng.uniform(low, high, (n, 1))


def _rotvec_matrices(v: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(v).as_matrix() if len(v) else np.zeros((0, 3, 3))


def perturb(grasps: Grasps, rng: np.random.Generator, translation: tuple[float, float],
            rotation: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Each grasp moved by a random translation (uniform direction, length uniform in
    ``translation`` m), turned about its centre by a random rotation (angle uniform in
    ``rotation`` rad), or both (a third each): centres ``(N, 3)`` and rotations ``(N, 3, 3)``."""
    n = len(grasps)
    kind = rng.integers(0, 3, n)                        # 0: translate, 1: rotate, 2: both
    d = rng.normal(size=(n, 3))
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    shift = d * rng.uniform(*translation, (n, 1)) * (kind != 1)[:, None]
    turn = _rotvec_matrices(random_rotation_vectors(n, rng, *rotation) * (kind != 0)[:, None])
    return grasps.centres + shift, np.einsum("nij,njk->nik", turn, grasps.rotations)


@dataclasses.dataclass(frozen=True, eq=False)
class StepGrasps:
    """One step's grasps of one view (float64 numpy, m, world).

    Attributes:
        vae_centres, vae_rotations: ``(V, 3)``, ``(V, 3, 3)`` successful grasps the VAE reconstructs.
        eval_centres, eval_rotations: ``(E, 3)``, ``(E, 3, 3)`` grasps the evaluator scores.
        eval_labels: ``(E,)`` 1.0 success, 0.0 failure.
        eval_kind: ``(E,)`` int 0 successful annotation, 1 failed annotation, 2 hard negative.
    """

    vae_centres: np.ndarray
    vae_rotations: np.ndarray
    eval_centres: np.ndarray
    eval_rotations: np.ndarray
    eval_labels: np.ndarray
    eval_kind: np.ndarray


def view_grasps(view) -> tuple[Grasps, np.ndarray]:
    """The annotated grasps of a training view (:class:`gpnet.model.batch.TrainingView`):
    ``Grasps.from_contacts(c1, c2, arccos(cos θ))`` and their success ``(G,)`` bool."""
    contacts = np.asarray(view.gt_contacts, dtype=np.float64)
    if not len(contacts):
        return Grasps.empty(), np.zeros(0, dtype=bool)
    pitch = np.arccos(np.clip(np.asarray(view.gt_cos, dtype=np.float64), -1.0, 1.0))
    return Grasps.from_contacts(contacts[:, 0], contacts[:, 1], pitch), np.asarray(view.gt_success, dtype=bool)


def sample_step_grasps(grasps: Grasps, success: np.ndarray, rng: np.random.Generator, config) -> StepGrasps:
    """One step's grasps (:class:`StepGrasps`) of a view's annotated ``grasps`` and ``success``.

    ``config`` (a :class:`gpnet.model.graspnet6dof.train.GraspNet6DofTrainConfig`) gives the
    counts: ``vae_grasps`` successful grasps (with repetition when there are fewer) for the
    VAE; ``eval_grasps`` for the evaluator, ``positive_fraction`` of them successful,
    ``hard_negative_fraction`` hard negatives and the rest failed annotations (hard
    negatives where there are none).  A view without successful grasps gives the VAE nothing
    and the evaluator failed annotations only.
    """
    pos = np.nonzero(success)[0]
    neg = np.nonzero(~success)[0]
    positives = grasps[pos]

    def draw(index, k):
        if k <= 0 or not len(index):
            return index[:0]
        return rng.choice(index, k, replace=len(index) < k)

    vae = draw(pos, config.vae_grasps)
    n_eval = config.eval_grasps
    n_pos = int(round(config.positive_fraction * n_eval)) if len(pos) else 0
    n_hard = int(round(config.hard_negative_fraction * n_eval)) if len(pos) else 0
    n_fail = n_eval - n_pos - n_hard
    if not len(neg):
        n_hard, n_fail = (n_hard + n_fail, 0) if len(pos) else (0, 0)
    chosen_pos, chosen_neg = draw(pos, n_pos), draw(neg, n_fail)
    centres = [grasps.centres[chosen_pos], grasps.centres[chosen_neg]]
    rotations = [grasps.rotations[chosen_pos], grasps.rotations[chosen_neg]]
    kind = [np.zeros(len(chosen_pos), np.int64), np.ones(len(chosen_neg), np.int64)]
    if n_hard:
        # draw 2x, keep the perturbations that left every success behind
        base = grasps[draw(pos, 2 * n_hard)]
        c, r = perturb(base, rng, config.hard_negative_translation, config.hard_negative_rotation)
        far = ~near_any(c, r, positives, config.match_distance, config.match_angle_deg)
        c, r = c[far][:n_hard], r[far][:n_hard]
        centres.append(c)
        rotations.append(r)
        kind.append(np.full(len(c), 2, np.int64))
    kind_all = np.concatenate(kind)
    return StepGrasps(grasps.centres[vae], grasps.rotations[vae], np.concatenate(centres),
                      np.concatenate(rotations), (kind_all == 0).astype(np.float64), kind_all)


def step_loss(model, points: torch.Tensor, step: StepGrasps, kl_weight: float, evaluator_weight: float,
              generator: torch.Generator | None = None) -> dict[str, torch.Tensor]:
    """The loss terms of one view: ``total``, ``reconstruction`` (mean control-point L1,
    normalised units), ``kl`` (mean, nats), ``evaluator`` (mean BCE), and ``logits`` ``(E,)``
    (detached) and ``labels`` of the evaluator's grasps.  ``points``: the prepared cloud
    ``(P, 3)`` (m, world) on the model's device."""
    dev = points.device
    ctx = model.context(points)
    zero = points.new_zeros(())
    terms = {"reconstruction": zero, "kl": zero, "evaluator": zero}
    scale = model.config.scale

    def t(a):
        return torch.as_tensor(a, dtype=torch.float32, device=dev)

    if len(step.vae_centres):
        centres, rotations = t(step.vae_centres), t(step.vae_rotations)
        mean, logvar = model.encode(ctx, centres, rotations)
        eps = torch.randn(mean.shape, generator=generator, dtype=mean.dtype).to(dev)
        z = mean + eps * (0.5 * logvar).exp()
        pred_c, pred_r = model.decode(ctx, z)
        target = model.gripper_points(centres, rotations) / scale
        terms["reconstruction"] = control_point_l1(model.gripper_points(pred_c, pred_r) / scale, target).mean()
        terms["kl"] = kl_divergence(mean, logvar).mean()
    logits = labels = None
    if len(step.eval_centres):
        labels = t(step.eval_labels)
        logits = model.evaluate(ctx, t(step.eval_centres), t(step.eval_rotations))
        terms["evaluator"] = torch.nn.functional.binary_cross_entropy_with_logits(logits, labels)
    terms["total"] = terms["reconstruction"] + kl_weight * terms["kl"] + evaluator_weight * terms["evaluator"]
    terms["logits"] = logits.detach() if logits is not None else None
    terms["labels"] = labels
    return terms


__all__ = ["StepGrasps", "control_point_l1", "kl_divergence", "near_any", "perturb", "random_rotation_vectors",
           "sample_step_grasps", "step_loss", "view_grasps"]
