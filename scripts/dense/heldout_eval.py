"""Held-out evaluation of planners on objects no training saw, one view each, GPNet protocol:
every planner plans on the same rendered view of each object at its seeded stable pose, and
its best ``--sim-grasps`` grasps are simulated on the posed scene mesh.

Objects: the demo's held-out bundled set (seed 0, ``--bundled`` of them) and pybullet's
``random_urdfs`` from index ``--urdf-start`` (the dense training set uses 000-360; 900-999
are kept out of every training set), and/or every mesh of ``--sources DIR`` (the method check's
30 held-out GPNet meshes, prepared with ``--scale-policy none`` to keep their own size).

    python scripts/dense/heldout_eval.py OUT --planner gpnet:CKPT --planner antipodal [--bundled 14] [--urdfs 30]
    python scripts/dense/heldout_eval.py OUT --planner gpnet:CKPT --bundled 0 --urdfs 0 --sources DIR --scale-policy none

Prints and writes ``OUT/heldout.json``: per planner success@10/30/50/100 % (mean over objects,
an object without grasps counts 0), grasps per view (median, mean), the outcome counts and, for gpnet, the
median count left after each inference stage (``funnel_median``).
"""
import argparse
import json
import shutil
from pathlib import Path

import numpy as np

from gpnet.evaluate.planners import Observation, make_planner
from gpnet.evaluate.simulation import ProtocolSimulator, mesh_targets
from gpnet.evaluate.topk import SIM_TOP_K_RULE, success_at_k
from gpnet.model.inference import PredictConfig
from gpnet.objects import ObjectConfig, prepare_object
from gpnet.objects.bundled import bundled_objects
from gpnet.objects.loading import MESH_SUFFIXES
from gpnet.objects.pybullet_data import pybullet_meshes
from gpnet.objects.urdf import write_posed_parts
from gpnet.render import ViewConfig
from gpnet.render.run import render_view_cloud, table_scene_pose
from gpnet.sim import protocol_spec

TOP_K = (10, 30, 50, 100)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out", type=Path)
    ap.add_argument("--planner", action="append", required=True,
                    help="gpnet[:CHECKPOINT][@field=value,...] (PredictConfig overrides) or antipodal")
    ap.add_argument("--bundled", type=int, default=14)
    ap.add_argument("--urdfs", type=int, default=30)
    ap.add_argument("--urdf-start", type=int, default=900)
    ap.add_argument("--sim-grasps", type=int, default=20)
    ap.add_argument("--n-grasps", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sources", type=Path, default=None, help="a folder of meshes to add (their stems are the ids)")
    ap.add_argument("--scale-policy", default=None, help="ObjectConfig.scale_policy (default: the config's own)")
    args = ap.parse_args()
    object_config = ObjectConfig() if args.scale_policy is None else ObjectConfig(scale_policy=args.scale_policy)
    sources = args.out / "sources"
    sources.mkdir(parents=True, exist_ok=True)
    ids = []
    if args.bundled:
        bundled_objects(sources, count=args.bundled, seed=0)
        # the bundled ones only: a rerun in the same OUT also finds the random_urdfs copied before
        ids += sorted(p.stem for p in sources.glob("*.obj") if not p.stem.startswith("random_urdfs"))
    urdfs = list(pybullet_meshes("random_urdfs", args.urdf_start + args.urdfs))[args.urdf_start:]
    for object_id, path in urdfs:
        shutil.copyfile(path, sources / f"{object_id}.obj")
        ids.append(object_id)
    extra = []  # --sources meshes, read in place (in OUT/sources a rerun would take them for bundled ones)
    if args.sources is not None:
        extra = sorted(p for p in args.sources.iterdir() if p.suffix.lower() in MESH_SUFFIXES)
        if not extra:
            ap.error(f"no meshes in {args.sources}")
        ids += [path.stem for path in extra]
    paths = {p.stem: p for p in [*sources.iterdir(), *extra] if p.suffix.lower() in MESH_SUFFIXES}
    own = {p.stem for p in extra}
    view_config = ViewConfig(width=320, height=240)
    observations = {}
    for object_id in ids:
        prepared = prepare_object(paths[object_id], args.out / "objects", object_config, object_id=object_id)
        pose = table_scene_pose(prepared, args.seed)
        write_posed_parts(prepared.collision_parts, pose, args.out / "scenes" / f"{object_id}.obj")
        observed = render_view_cloud(prepared, 0, args.seed, view_config, pose=pose)
        if len(observed.points):
            observations[object_id] = Observation(object_id, observed.points, observed.view.camera.position)
    simulator = ProtocolSimulator(mesh_targets(args.out / "scenes"), "gpnet")
    names = dict(protocol_spec("gpnet").names)
    report = {"objects": ids, "planners": {}}
    for spec in args.planner:
        head, _, extra = spec.partition("@")
        name, _, checkpoint = head.partition(":")
        planner = make_planner(name, args.n_grasps, args.seed, checkpoint or None)
        if name == "gpnet":  # the default pipeline (all proposals up to its max), plus overrides
            changes = {k: json.loads(v) for k, v in (item.split("=") for item in extra.split(",") if item)}
            planner.predict_config = PredictConfig(seed=args.seed).replace(**changes)
        rows, outcomes = [], {}
        for object_id in ids:
            obs = observations.get(object_id)
            grasps, timing = planner.plan(obs) if obs is not None else (None, {})
            n = 0 if grasps is None else len(grasps)
            funnel = {k[4:-2]: int(v) for k, v in timing.items() if k.startswith("num_")}  # gpnet's stage counts
            success = np.zeros(len(TOP_K))
            if n:
                top = grasps[:args.sim_grasps]
                outcome = np.asarray(simulator.simulate(object_id, top), np.int64)
                success = success_at_k(outcome == simulator.success_code, TOP_K, SIM_TOP_K_RULE)
                for code in outcome:
                    outcomes[names[int(code)]] = outcomes.get(names[int(code)], 0) + 1
            rows.append({"object_id": object_id, "grasps": n, "success": np.asarray(success).tolist(), "funnel": funnel})
        succ = np.array([r["success"] for r in rows])
        counts = np.array([r["grasps"] for r in rows])
        groups = {"bundled": [i for i, o in enumerate(ids) if not o.startswith("random_urdfs") and o not in own],
                  "random_urdfs": [i for i, o in enumerate(ids) if o.startswith("random_urdfs")],
                  "sources": [i for i, o in enumerate(ids) if o in own]}
        summary = {"success_at": dict(zip(map(str, TOP_K), succ.mean(0).round(2).tolist())),
                   "by_set": {k: dict(zip(map(str, TOP_K), succ[v].mean(0).round(2).tolist())) for k, v in groups.items() if v},
                   "grasps_median": float(np.median(counts)), "grasps_mean": float(counts.mean()),
                   "objects_without_grasps": int((counts == 0).sum()), "outcomes": outcomes,
                   "funnel_median": {k: float(np.median([r["funnel"].get(k, 0) for r in rows]))
                                     for k in dict.fromkeys(k for r in rows for k in r["funnel"])},
                   "rows": rows}
        report["planners"][spec] = summary
        print(spec, json.dumps({k: v for k, v in summary.items() if k != "rows"}), flush=True)
    (args.out / "heldout.json").write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
