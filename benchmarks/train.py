"""Training speed: views per second per core of one training step, before and after the
per-view geometry cache, on the same views.

Settings, each timed over the same ``--steps`` views (after one warm-up pass that also
fills the cache):

* ``before``  — no geometry cache, point candidates from dense distances, in-place ReLUs,
  ``amax`` group pooling, the backbone's first layers on every group member and
  interpolated point (``forward_reference``), every annotated grasp row pooled on its own,
  the per-tensor Adam loop, and filing time's copies of the neighbour gathers (advanced
  indexing), of the candidate padding (boolean-mask assignment) and of the anchor distances
  of the targets (the training step as it was when #14 was filed); every other setting uses
  the training loop's fused Adam and pools each (contact, centre) pair once;
* ``cached``  — the default: the backbone's FPS / ball-query / interpolation indices and the
  neighbour candidates from the cache (k-d tree candidates on a miss);
* ``cached + weight_repeats`` — also weighting instead of repeating scarce examples (fewer
  rows per step when a view has few annotated grasps);
* ``cached + yaw`` — with yaw augmentation (the cache stays valid under it);
* ``cached + repeats, half rows`` — weight repeats and half the sampled rows per step (2,000
  proposals and 1,000 annotated grasps instead of 4,000 and 2,000);
* ``dense recipe (+ yaw)`` — that plus yaw augmentation: what ``scripts/dense/train_checkpoint.py``
  trains with.

Model and loss settings are the shipped checkpoint's recipe (compact model, 256 decoded
grasps, angle weight 1).  With ``--threads 1`` (default) the wall time estimates one core;
the process CPU time is printed too (what the figure would be on an idle machine).

    python benchmarks/train.py --data DATASET [--steps 40] [--threads 1] [--rounds 3]
    python benchmarks/train.py               # synthetic views (no dataset needed)
"""

from __future__ import annotations

import argparse
import time
from unittest import mock

import numpy as np
import torch

from gpnet.model.batch import as_view, open_source
from gpnet.model.loop import make_optimizer
from gpnet.model.network import GPNet, GPNetConfig
from gpnet.model.train import GeometryCache, TrainConfig, _step_loss, _view_step_inputs


# ---- the shared code of filing time that has been made faster since, for ``before`` only
def _filing_pack_candidates(rows, cols, dist, p, points):
    from gpnet.model.proposals import Candidates

    count = torch.bincount(rows, minlength=p)
    width = max(int(count.max()) if p else 1, 1)
    valid = torch.arange(width)[None, :] < count[:, None]
    index = torch.zeros(p, width, dtype=torch.long)
    distance = torch.full((p, width), float("inf"), dtype=points.dtype)
    index[valid] = cols                      # assignment through the boolean mask
    distance[valid] = dist
    return Candidates(index, distance, valid)


def _filing_disc_neighbourhood(points, contact_index, towards, radius, k, cap=128, candidates=None):
    from gpnet.model.proposals import Neighbourhoods

    q = contact_index.shape[0]
    cand = candidates.index[contact_index]   # advanced indexing
    p = points[contact_index]
    rel = points[cand] - p[:, None, :]
    axis = torch.nn.functional.normalize(p - towards, dim=-1)
    dprime = candidates.distance[contact_index] + torch.einsum("qcd,qd->qc", rel, axis).abs_()
    inside = dprime < radius
    rows, slots = torch.nonzero(inside, as_tuple=True)
    count = torch.bincount(rows, minlength=q)
    over = torch.nonzero(count > k).view(-1)
    if over.numel():
        d = torch.where(inside[over], dprime[over], torch.full_like(dprime[over], float("inf")))
        trimmed = torch.zeros_like(inside[over])
        trimmed.scatter_(1, d.topk(k, dim=-1, largest=False).indices, True)
        inside[over] = trimmed
        count[over] = k
        rows, slots = torch.nonzero(inside, as_tuple=True)
    return Neighbourhoods(rows, cand[rows, slots], dprime[rows, slots], count)


def _filing_cdist(a, b):
    return np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)


def _time(model, views, config, cache, yaw: bool, fused: bool) -> tuple[float, float]:
    # the training loop's optimiser (fused Adam), or the per-tensor Adam of filing time
    opt = make_optimizer(model, 1e-5, 0.0) if fused else torch.optim.Adam(model.parameters(), lr=1e-5)
    wall = cpu = 0.0
    for i, v in enumerate(views):
        t0, c0 = time.perf_counter(), time.process_time()
        angle = float(np.random.default_rng(i).uniform(0, 2 * np.pi)) if yaw else 0.0
        x, st, plan, candidates = _view_step_inputs(model, v, config, np.random.default_rng(i), "cpu", i, cache, (i, -1), angle)
        terms, _ = _step_loss(model, model, x, st, config, plan, candidates)
        opt.zero_grad(set_to_none=True)
        terms["total"].backward()
        opt.step()
        wall += time.perf_counter() - t0
        cpu += time.process_time() - c0
    return wall / len(views), cpu / len(views)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="synthetic:10:4", help="a gpnet dataset (its train split) or another --data spec")
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--rounds", type=int, default=3, help="interleaved timing rounds (the median is printed)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    source = open_source(args.data)
    idx = np.linspace(0, len(source) - 1, min(args.steps, len(source))).astype(int)
    views = [as_view(source[int(i)]) for i in idx]
    torch.manual_seed(0)
    model = GPNet(GPNetConfig.compact())
    base = TrainConfig(decoded_grasps_per_view=256, angle_weight=1.0)
    half = base.replace(weight_repeats=True, proposals_per_view=2000, grasps_per_view=1000)
    from gpnet.data import labels
    from gpnet.model import backbone, proposals

    settings = [
        ("before", base, None, False, True),
        ("cached", base, GeometryCache(), False, False),
        ("cached + weight_repeats", base.replace(weight_repeats=True), GeometryCache(), False, False),
        ("cached + yaw", base.replace(yaw_augmentation=True), GeometryCache(), True, False),
        ("cached + repeats, half rows", half, GeometryCache(), False, False),
        ("dense recipe (+ yaw)", half.replace(yaw_augmentation=True), GeometryCache(), True, False),
    ]
    print(f"{len(views)} views of {args.data}, points per view: median "
          f"{int(np.median([len(v.points) for v in views]))}; {args.threads} thread(s); "
          f"median of {args.rounds} interleaved rounds")
    relus = [m for m in model.modules() if isinstance(m, torch.nn.ReLU)]

    def run(config, cache, yaw, dense, steps):
        for m in relus:
            m.inplace = dense
        candidates = proposals.point_candidates_dense if dense else proposals.point_candidates
        pool = (lambda t: t.amax(dim=2)) if dense else backbone.group_max
        score_grasps = model.score_grasps
        per_row = (lambda *a, shared_pairs=False, **k: score_grasps(*a, **k)) if dense else score_grasps
        sa = backbone.SetAbstractionMSG.forward_reference if dense else backbone.SetAbstractionMSG.forward
        fp = backbone.FeaturePropagation.forward_reference if dense else backbone.FeaturePropagation.forward
        pack = _filing_pack_candidates if dense else proposals._pack_candidates
        disc = _filing_disc_neighbourhood if dense else proposals.disc_neighbourhood
        cdist = _filing_cdist if dense else labels.cdist
        with mock.patch.object(proposals, "point_candidates", candidates), \
                mock.patch.object(proposals, "_pack_candidates", pack), \
                mock.patch("gpnet.model.network.disc_neighbourhood", disc), \
                mock.patch.object(labels, "cdist", cdist), \
                mock.patch.object(backbone.SetAbstractionMSG, "forward", sa), \
                mock.patch.object(backbone.FeaturePropagation, "forward", fp), \
                mock.patch("gpnet.model.network.point_candidates", candidates), \
                mock.patch("gpnet.model.backbone.group_max", pool), \
                mock.patch.object(model, "score_grasps", per_row):
            return _time(model, steps, config, cache, yaw, fused=not dense)

    for _, config, cache, yaw, dense in settings:   # warm-up (fills the caches)
        run(config, cache, yaw, dense, views[:3] if cache is None else views)
    times = {name: [] for name, *_ in settings}
    for _ in range(args.rounds):  # interleaved, so that a busy spell of the machine hits every setting
        for name, config, cache, yaw, dense in settings:
            times[name].append(run(config, cache, yaw, dense, views))
    print(f"{'setting':28s} {'s/step':>8s} {'CPU s/step':>11s} {'views/s/core':>13s} {'vs before':>10s}")
    first = None
    for name, *_ in settings:
        wall, cpu = np.median(np.asarray(times[name]), axis=0)
        first = first or cpu
        print(f"{name:28s} {wall:8.3f} {cpu:11.3f} {1.0 / cpu:13.2f} {first / cpu:9.2f}x")


if __name__ == "__main__":
    main()
