"""Seconds to produce and score 10,000 grasp proposals from one view, and peak memory.

The setting of the seed's table 1 (GPNet: about 2.0 s per object on a GPU).  One synthetic
view (:mod:`gpnet.model.synthetic`, a box, ``--points`` observed points) goes through a
randomly initialised network (the timing does not depend on the weights): every one of the
``--proposals`` (point, anchor) proposals is scored by the antipodal head, regressed, and
then scored by the grasp classifier (thresholds off, so all 10,000 reach every head: the
worst case).  Stages:

* ``backbone``  — PointNet++ features of every point;
* ``proposals`` — (point, anchor) pairs within 0.075 m, disc neighbourhoods, antipodal score
  and centre / cos θ regression;
* ``scoring``   — decoding, neighbourhoods around (contact, predicted centre), the grasp
  classifier, and the ranked :class:`gpnet.grasp.Grasps`.

Wall-clock times are medians over ``--repeats`` runs after a warm-up; the process CPU time
is printed too (with ``--threads 1`` it estimates the wall time of an unloaded machine).

Peak memory: the process's peak resident set (CPU; it includes Python and torch)
and, on CUDA, ``torch.cuda.max_memory_allocated``.

End to end (``--end-to-end``, on by default): the whole planner as a user calls it,
``gpnet.predict(points, model=..., camera_position=...)`` with the default
:class:`~gpnet.model.inference.PredictConfig` (thresholds, friction-cone, collision and
occlusion checks, NMS), the shipped checkpoint already loaded, on one rendered 320x240 view
of each of the seven bundled categories (seed 0, the demo's held-out set): median seconds
per view over ``--repeats`` runs after a warm-up, and the grasps it returns.

    python benchmarks/predict.py [--config default|compact|tiny] [--points 3000] [--threads 1] [--device cuda] [--set FIELD=JSON]
                                 [--no-end-to-end]
"""

from __future__ import annotations

import argparse
import resource
import statistics
import time

import torch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="default", choices=("default", "compact", "tiny"))
    ap.add_argument("--points", type=int, default=3000, help="observed points in the view")
    ap.add_argument("--proposals", type=int, default=10000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=1,
                    help="torch threads (default 1; 0: torch's default. On a 2-core machine shared with other "
                         "jobs two threads were 3-4x slower than one)")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=JSON",
                    help="end to end: a PredictConfig override (e.g. pitch_samples=0)")
    ap.add_argument("--end-to-end", action=argparse.BooleanOptionalAction, default=True,
                    help="also time gpnet.predict end to end with the shipped checkpoint")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)

    from gpnet.model.inference import PredictConfig, predict_cloud
    from gpnet.model.network import GPNet, GPNetConfig, count_parameters, prepare_cloud
    from gpnet.model.synthetic import synthetic_view

    config = {"default": GPNetConfig, "compact": GPNetConfig.compact, "tiny": GPNetConfig.tiny}[args.config]()
    torch.manual_seed(0)
    model = GPNet(config).to(args.device).eval()
    view = synthetic_view(2, num_points=args.points, shape="box")
    x = prepare_cloud(view["points"], config)
    # every proposal is scored: no threshold, no friction-cone, collision or NMS filter, and
    # one pitch per proposal (the paper's 10k grasps per object)
    everything = PredictConfig(antipodal_threshold=0.0, score_threshold=0.0, max_width=10.0, nms=False,
                               collision_check=False, friction_cone_deg=0.0, max_proposals=args.proposals,
                               pitch_samples=0)
    if args.device.startswith("cuda"):
        torch.cuda.reset_peak_memory_stats()
    runs = []
    for i in range(args.repeats + 1):
        t = {}
        start, cpu = time.perf_counter(), time.process_time()
        grasps = predict_cloud(model, x, everything, t)
        t["total"] = time.perf_counter() - start
        t["cpu"] = time.process_time() - cpu
        if i:  # the first run warms up caches and allocators
            runs.append(t)
    med = {k: statistics.median(r[k] for r in runs) for k in ("backbone", "proposals", "scoring", "total", "cpu")}
    rss_gb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2 ** 20
    print(f"config {args.config} ({count_parameters(model) / 1e6:.2f} M parameters), device {args.device}, "
          f"torch threads {torch.get_num_threads()}")
    print(f"view: {x.shape[0]} points; proposals {runs[0]['num_proposals']}, "
          f"scored by the grasp classifier {runs[0]['num_scored']}, grasps out {len(grasps)}")
    print(f"median of {args.repeats}:  backbone {med['backbone']:.3f} s  proposals {med['proposals']:.3f} s  "
          f"scoring {med['scoring']:.3f} s  total {med['total']:.3f} s  "
          f"({med['total'] / 1.0:.2f}x the 1.0 s CPU target; GPNet paper: ~2.0 s on a GPU)")
    print(f"min total {min(r['total'] for r in runs):.3f} s; process CPU time per run {med['cpu']:.3f} s "
          f"(on a machine shared with other jobs this is the better estimate of the unloaded wall time with "
          f"one thread); peak RSS {rss_gb:.2f} GB (target <= 2 GB)")
    if args.device.startswith("cuda"):
        print(f"peak CUDA memory allocated {torch.cuda.max_memory_allocated() / 2 ** 30:.2f} GB")
    if args.end_to_end:
        end_to_end(args.repeats, args.device, args.set)


def end_to_end(repeats: int, device: str, overrides=()) -> None:
    """Median seconds (wall and process CPU) of ``gpnet.predict`` with its defaults, plus
    ``overrides`` (``FIELD=JSON`` strings), on one view per bundled category."""
    import json
    import tempfile
    import warnings
    from pathlib import Path

    from gpnet.model.inference import PredictConfig, load_model, predict
    from gpnet.objects import prepare_object
    from gpnet.objects.bundled import bundled_objects
    from gpnet.objects.normalise import NormalisationWarning
    from gpnet.render import ViewConfig
    from gpnet.render.run import render_view_cloud

    config = PredictConfig().replace(**{k: json.loads(v) for k, v in (o.split("=", 1) for o in overrides)})
    model = load_model(None, device)
    work = Path(tempfile.mkdtemp(prefix="gpnet-predict-bench-"))
    sources = bundled_objects(work / "sources", count=7, seed=0)
    print(f"\nend to end: gpnet.predict, default filters and NMS{' + ' + ', '.join(overrides) if overrides else ''}, "
          f"shipped checkpoint loaded, torch threads {torch.get_num_threads()}")
    medians, cpu_medians = [], []
    for mesh in sorted(sources.glob("*.obj")):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NormalisationWarning)
            prepared = prepare_object(mesh, work / "prepared", object_id=mesh.stem)
        observed = render_view_cloud(prepared, 0, 0, ViewConfig(width=320, height=240))
        camera = observed.view.camera.position
        seconds, cpu = [], []
        for i in range(repeats + 1):
            start, cpu_start = time.perf_counter(), time.process_time()
            grasps = predict(observed.points, model=model, config=config, camera_position=camera, device=device)
            if i:
                seconds.append(time.perf_counter() - start)
                cpu.append(time.process_time() - cpu_start)
        medians.append(statistics.median(seconds))
        cpu_medians.append(statistics.median(cpu))
        print(f"  {mesh.stem:14s} {len(observed.points):5d} points  {medians[-1]:.3f} s ({cpu_medians[-1]:.3f} CPU s)  "
              f"{len(grasps):3d} grasps")
    print(f"median over views {statistics.median(medians):.3f} s, max {max(medians):.3f} s; CPU "
          f"{statistics.median(cpu_medians):.3f} s, max {max(cpu_medians):.3f} s (target <= 0.5 s on one thread)")


if __name__ == "__main__":
    main()
