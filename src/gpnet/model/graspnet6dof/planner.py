"""The 6-DOF-GraspNet-style planner: sample, evaluate, refine (Mousavian et al., ICCV 2019).

Per observation (one view's object cloud, world frame, m):

1. ``context``: the cloud is prepared (:func:`~gpnet.model.graspnet6dof.network.prepare_cloud`)
   and both networks' PointNet++ features are computed once;
2. ``sampling``: ``n_grasps`` latents drawn from the prior N(0, I) (seeded per observation)
   are decoded into grasp poses;
3. ``scoring``: the evaluator scores every pose (success logit);
4. ``refine``: ``refine_steps`` steps of gradient ascent on the evaluator's log-probability
   of success ``log σ(logit)`` with respect to each grasp's translation and rotation (the
   paper's gradient-based refinement).  A step moves the centre along the gradient by
   ``translation_step`` (m) and turns the grasp about its centre along the gradient of a
   rotation vector by ``rotation_step`` (rad); a grasp takes the step only where it raises
   its score, and halves its step lengths where it does not, so no grasp's score ever
   falls;
5. ``collision``: grasps scoring below ``score_threshold`` (0.5: those the evaluator
   predicts to fail) are dropped, then (``collision_check``, on by default as in the other
   planners) those whose open gripper, swept over the last ``approach_distance`` of its
   approach, would go below the table or hold an observed point (any of the observation's
   points above the table, not only the networks' resampled ones;
   :func:`gpnet.grasp.collision.collision_free`).

The result is :class:`gpnet.grasp.Grasps` (MIDPOINT centres, canonical frames, widths and
contacts unknown: NaN), ``scores`` = the evaluator's probability, best first.
"""

from __future__ import annotations

import dataclasses
import os
import time
import zlib
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

from gpnet.config import StageConfig, require, require_non_negative, require_positive
from gpnet.errors import FileFormatError
from gpnet.gripper import DEFAULT_GRIPPER
from gpnet.grasp import Grasps
from gpnet.model.checkpoint import check_device, load_checkpoint
from gpnet.model.graspnet6dof.network import (
    MODEL_KIND,
    CloudContext,
    GraspNet6Dof,
    GraspNet6DofConfig,
    axis_angle_to_matrix,
    nearest_rotations,
    prepare_cloud,
)

#: The shipped graspnet6dof checkpoint (package data ``gpnet/checkpoints/``; trained on free
#: objects only, ``scripts/graspnet6dof/reproduce.sh``).
DEFAULT_CHECKPOINT = Path(__file__).resolve().parents[2] / "checkpoints" / "graspnet6dof.pt"


@dataclasses.dataclass(frozen=True)
class GraspNet6DofPlannerConfig(StageConfig):
    """Sampling and refinement (lengths in metres, angles in radians)."""

    n_grasps: int = 10_000
    refine_steps: int = 5
    translation_step: float = 0.01   # first step length of a grasp's centre (the paper's 1 cm)
    rotation_step: float = 0.1       # first step angle of a grasp's rotation
    chunk: int = 2048                # grasps per evaluator pass (memory)
    score_threshold: float = 0.5     # the evaluator's decision boundary: keep the grasps it predicts succeed
    collision_check: bool = True
    approach_distance: float = 0.05
    table_clearance: float = 0.0
    gripper: str = DEFAULT_GRIPPER
    max_grasps: int = 0              # 0: keep all
    seed: int = 0

    def validate(self) -> None:
        owner = "GraspNet6DofPlannerConfig"
        for name in ("n_grasps", "chunk"):
            v = getattr(self, name)
            require(isinstance(v, int) and not isinstance(v, bool) and v > 0, owner, f"{name} must be a positive int")
        for name in ("refine_steps", "max_grasps", "seed"):
            v = getattr(self, name)
            require(isinstance(v, int) and not isinstance(v, bool) and v >= 0, owner, f"{name} must be an int >= 0")
        require_positive(owner, translation_step=self.translation_step, rotation_step=self.rotation_step)
        require_non_negative(owner, approach_distance=self.approach_distance)
        require(0.0 <= self.score_threshold <= 1.0, owner, "score_threshold must be in [0, 1]")
        require(isinstance(self.collision_check, bool), owner, "collision_check must be true or false")


def resolve_checkpoint(checkpoint: str | os.PathLike | None = None) -> Path:
    """The graspnet6dof checkpoint file: ``checkpoint``, or :data:`DEFAULT_CHECKPOINT`.

    Raises:
        FileFormatError: the named file does not exist.
        GpnetError: none is named and none is shipped (one line naming the missing file).
    """
    from gpnet.model.checkpoint import resolve_checkpoint as resolve

    return resolve(checkpoint, DEFAULT_CHECKPOINT, "graspnet6dof_checkpoint",
                   "train one with `gpnet train --model graspnet6dof`")


def model_from_checkpoint(payload_or_path, device: str | torch.device = "cpu") -> GraspNet6Dof:
    """A :class:`GraspNet6Dof` in eval mode with a checkpoint's config and weights, its
    parameters frozen (planning differentiates the poses only)."""
    from gpnet.model.checkpoint import check_model_kind

    if isinstance(payload_or_path, dict):
        payload = payload_or_path
        check_model_kind(payload, MODEL_KIND)
    else:
        payload = load_checkpoint(payload_or_path, kind=MODEL_KIND)
    model = GraspNet6Dof(GraspNet6DofConfig.from_dict(payload["model_config"]))
    try:
        model.load_state_dict(payload["model_state"])
    except RuntimeError as exc:
        raise FileFormatError(f"checkpoint weights do not match its config ({str(exc).splitlines()[0]})") from None
    return model.to(device).eval().requires_grad_(False)


_MODEL_CACHE: dict[tuple, GraspNet6Dof] = {}


def load_model(checkpoint: str | os.PathLike | None = None, device: str = "cpu") -> GraspNet6Dof:
    """The networks of a graspnet6dof checkpoint (default :data:`DEFAULT_CHECKPOINT`), cached
    per (path, mtime, device)."""
    check_device(device)
    path = resolve_checkpoint(checkpoint)
    key = (str(path.resolve()), path.stat().st_mtime_ns, str(device))
    if key not in _MODEL_CACHE:
        _MODEL_CACHE.clear()
        _MODEL_CACHE[key] = model_from_checkpoint(path, device)
    return _MODEL_CACHE[key]


# ---------------------------------------------------------------------------- refinement
def score_and_gradient(model: GraspNet6Dof, ctx: CloudContext, centres: torch.Tensor, rotations: torch.Tensor,
                       chunk: int = 2048) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Evaluator logits ``(N,)`` of poses ``centres (N, 3)`` (m, world), ``rotations (N, 3, 3)``
    and the gradients of ``log σ(logit)`` with respect to each centre ``(N, 3)`` (per m) and to
    a rotation vector ``(N, 3)`` (per rad, world frame) turning the grasp about its centre."""
    logits, g_t, g_r = [], [], []
    for s in range(0, centres.shape[0], chunk):
        with torch.enable_grad():
            t = centres[s:s + chunk].detach().clone().requires_grad_(True)
            v = torch.zeros_like(t, requires_grad=True)
            r = axis_angle_to_matrix(v) @ rotations[s:s + chunk].detach()
            logit = model.evaluate(ctx, t, r)
            gt, gr = torch.autograd.grad(torch.nn.functional.logsigmoid(logit).sum(), [t, v])
        logits.append(logit.detach())
        g_t.append(gt)
        g_r.append(gr)
    return torch.cat(logits), torch.cat(g_t), torch.cat(g_r)


def refine(model: GraspNet6Dof, ctx: CloudContext, centres: torch.Tensor, rotations: torch.Tensor, steps: int,
           translation_step: float, rotation_step: float, chunk: int = 2048,
           start: tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None = None
           ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``steps`` steps of gradient ascent on ``log σ(evaluator logit)`` (see the module
    docstring): returns the refined ``centres (N, 3)``, ``rotations (N, 3, 3)`` and their logits
    ``(N,)``, each grasp's logit at least its starting one.  ``start``: the poses'
    :func:`score_and_gradient` when already known."""
    logit, g_t, g_r = start if start is not None else score_and_gradient(model, ctx, centres, rotations, chunk)
    n = centres.shape[0]
    lt = torch.full((n, 1), translation_step, dtype=centres.dtype, device=centres.device)
    lr = torch.full((n, 1), rotation_step, dtype=centres.dtype, device=centres.device)
    for _ in range(steps):
        dt = lt * torch.nn.functional.normalize(g_t, dim=-1)
        dr = lr * torch.nn.functional.normalize(g_r, dim=-1)
        cand_c = centres + dt
        cand_r = axis_angle_to_matrix(dr) @ rotations
        cand_logit, cand_gt, cand_gr = score_and_gradient(model, ctx, cand_c, cand_r, chunk)
        better = cand_logit > logit
        b = better[:, None]
        centres = torch.where(b, cand_c, centres)
        rotations = torch.where(b[..., None], cand_r, rotations)
        logit = torch.where(better, cand_logit, logit)
        g_t, g_r = torch.where(b, cand_gt, g_t), torch.where(b, cand_gr, g_r)
        lt, lr = torch.where(b, lt, lt / 2), torch.where(b, lr, lr / 2)
    return centres, rotations, logit


def _stable_hash(text: str) -> int:
    return zlib.crc32(text.encode("utf-8"))


class GraspNet6DofPlanner:
    """The planner behind :mod:`gpnet.evaluate.planners`' interface: ``plan(observation) ->
    (Grasps, timing)``, timing in wall-clock seconds (``context_s``, ``sampling_s``,
    ``scoring_s``, ``refine_s``, ``collision_s``, ``total_s``).

    The checkpoint is loaded when the planner is made (a missing one fails then, in one line).
    """

    name = "graspnet6dof"

    def __init__(self, checkpoint: Any = None, config: GraspNet6DofPlannerConfig | None = None, device: str = "cpu",
                 model: GraspNet6Dof | None = None, clock: Callable[[], float] = time.perf_counter):
        self.config = config or GraspNet6DofPlannerConfig()
        self.device = device
        self.model = model if model is not None else load_model(checkpoint, device)
        self._clock = clock

    def _sync(self) -> None:
        if torch.device(self.device).type == "cuda":
            torch.cuda.synchronize()

    def plan(self, observation) -> tuple[Grasps, dict[str, float]]:
        cfg, model, clock = self.config, self.model, self._clock
        times = dict.fromkeys(("context_s", "sampling_s", "scoring_s", "refine_s", "collision_s"), 0.0)
        seed = [cfg.seed, int(getattr(observation, "view", 0)), _stable_hash(str(getattr(observation, "object_id", "")))]
        t0 = clock()
        x = prepare_cloud(observation.points, model.config, seed=int(np.random.default_rng(seed).integers(2 ** 31)))
        if x is None:  # nothing above the table to grasp: no grasps, not an error
            return Grasps.empty(), {**times, "total_s": clock() - t0}
        dev = next(model.parameters()).device
        with torch.no_grad():
            ctx = model.context(x.to(dev)).detach()
            self._sync()
            t1 = clock()
            z = torch.randn(cfg.n_grasps, model.config.latent_dim,
                            generator=torch.Generator().manual_seed(int(np.random.default_rng(seed + [1]).integers(2 ** 31))))
            centres, rotations = [], []
            for s in range(0, cfg.n_grasps, cfg.chunk):
                c, r = model.decode(ctx, z[s:s + cfg.chunk].to(dev))
                centres.append(c)
                rotations.append(r)
            centres, rotations = torch.cat(centres), torch.cat(rotations)
            self._sync()
            t2 = clock()
            if cfg.refine_steps == 0:
                logits = torch.cat([model.evaluate(ctx, centres[s:s + cfg.chunk], rotations[s:s + cfg.chunk])
                                    for s in range(0, cfg.n_grasps, cfg.chunk)])
                self._sync()
                t3 = t4 = clock()
            else:
                start = score_and_gradient(model, ctx, centres, rotations, cfg.chunk)
                self._sync()
                t3 = clock()
                centres, rotations, logits = refine(model, ctx, centres, rotations, cfg.refine_steps,
                                                    cfg.translation_step, cfg.rotation_step, cfg.chunk, start)
                self._sync()
                t4 = clock()
        scores = torch.sigmoid(logits).double().cpu().numpy()
        rot, cen = rotations.double().cpu().numpy(), centres.double().cpu().numpy()
        finite = np.isfinite(rot).all(axis=(1, 2)) & np.isfinite(cen).all(axis=1) & np.isfinite(scores)
        grasps = Grasps(cen[finite], nearest_rotations(rot[finite]), scores=scores[finite]).canonical()
        grasps = grasps[np.nonzero(grasps.scores >= cfg.score_threshold)[0]].sorted_by_score()
        if cfg.collision_check and len(grasps):
            from gpnet.grasp.collision import collision_free
            from gpnet.gripper import as_gripper

            pts = np.asarray(observation.points, dtype=np.float64)
            cloud = pts[pts[:, 2] > model.config.table_height]        # every observed object point
            free = collision_free(grasps, as_gripper(cfg.gripper), cloud, approach=cfg.approach_distance,
                                  table_clearance=cfg.table_clearance)
            grasps = grasps[np.nonzero(free)[0]]
        if cfg.max_grasps:
            grasps = grasps[:cfg.max_grasps]
        t5 = clock()
        times.update(context_s=t1 - t0, sampling_s=t2 - t1, scoring_s=t3 - t2, refine_s=t4 - t3, collision_s=t5 - t4,
                     total_s=t5 - t0)
        return grasps, times


__all__ = ["DEFAULT_CHECKPOINT", "GraspNet6DofPlanner", "GraspNet6DofPlannerConfig", "load_model",
           "model_from_checkpoint", "refine", "resolve_checkpoint", "score_and_gradient"]
