"""The seed protocol in two engines: PyBullet (the reference) and MuJoCo, on the same grasps.

    python benchmarks/sim_engines.py [--bundled 8] [--pybullet 8] [--gpnet-train 8]
                                     [--pairs 25] [--pitches 4] [--grasps factory|antipodal]
                                     [--shared ../shared] [--work DIR] [--json FILE]
                                     [--mujoco-model JSON]

Objects: the first ``--bundled`` bundled procedural objects (seed 7: no dataset or
checkpoint of the project uses it), the first ``--pybullet`` ``random_urdfs`` meshes that
ship with pybullet, and every k-th of GPNet's training meshes (``--gpnet-train`` of them,
from ``../shared/objects/gpnet-train/`` when present), all prepared with the factory's
default :class:`~gpnet.objects.ObjectConfig` and put at their first seeded stable pose.

Grasps (``--grasps``): ``factory`` (default) — the dataset factory's own candidates
(:func:`gpnet.sampling.sample_candidates`, ``--pairs`` antipodal pairs × ``--pitches``),
i.e. exactly what an engine labels in ``gpnet generate``; ``antipodal`` — grasps built
like the reference set's (c1 on the surface, c2 along the inward normal, see
``benchmarks/sim.py``), most of which reach the physics phases, so the per-trial physics
cost shows.

Both engines run the same grasps in one process (one core), one after the other, each
given the whole object (its world or model built inside the timing).  Printed: trials per
CPU-second for each engine and their ratio, per source and in all; the success/failure
confusion table (rows PyBullet, columns MuJoCo) and the agreement; the agreement among the
grasps that passed the (kinematic) approach check in PyBullet, where the physics decides;
and the most frequent outcome pairs where the engines disagree.
"""

from __future__ import annotations

import argparse
import collections
import json
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np


def _sources(args, work: Path) -> list[tuple[str, str, Path]]:
    """``(source, object_id, mesh path)`` of every benchmark object."""
    from gpnet.objects.bundled import bundled_objects
    from gpnet.objects.pybullet_data import pybullet_meshes

    items = []
    if args.bundled:
        folder = bundled_objects(work / "bundled", count=args.bundled, seed=7)
        items += [("bundled", p.stem, p) for p in sorted(folder.glob("*.obj"))]
    items += [("pybullet", oid, path) for oid, path in pybullet_meshes("random_urdfs", args.pybullet)]
    train = args.shared / "objects" / "gpnet-train"
    if args.gpnet_train and train.is_dir():
        meshes = sorted(train.glob("*.obj"))
        step = max(1, len(meshes) // args.gpnet_train)
        items += [("gpnet-train", p.stem[:12], p) for p in meshes[::step][:args.gpnet_train]]
    elif args.gpnet_train:
        print(f"(no {train}: GPNet training meshes skipped)")
    return items


def _grasps(kind: str, prepared, pose, gripper, args, rng):
    if kind == "antipodal":
        import sys

        sys.path.insert(0, str(Path(__file__).parent))
        from sim import antipodal_grasps

        return antipodal_grasps(prepared.mesh, pose, args.pairs * args.pitches, rng)
    from gpnet.sampling import SamplingConfig, sample_candidates

    return sample_candidates(prepared.mesh, SamplingConfig(n_pairs=args.pairs, pitches=args.pitches), rng,
                             object_pose=pose, gripper=gripper)


def run(args) -> dict:
    from gpnet.gripper import load_gripper
    from gpnet.objects import ObjectConfig, prepare_object
    from gpnet.objects.normalise import NormalisationWarning
    from gpnet.sim import Outcome, SimTarget, find_stable_poses, simulate

    gripper = load_gripper()
    model = None
    if args.mujoco_model:
        from gpnet.sim.mjcf import MujocoModelConfig
        from gpnet.sim.mujoco_seed import simulate_seed_mujoco

        model = MujocoModelConfig.from_dict(json.loads(args.mujoco_model))
    work = args.work or Path(tempfile.mkdtemp(prefix="gpnet-sim-engines-"))
    rows = []
    for source, object_id, mesh in _sources(args, work):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NormalisationWarning)
            try:
                prepared = prepare_object(mesh, work / "prepared", ObjectConfig(), object_id=object_id)
            except Exception as exc:  # a benchmark reports a bad mesh and goes on
                print(f"{object_id}: not prepared ({exc})")
                continue
        rng = np.random.default_rng(args.seed)
        pose = find_stable_poses(prepared, 1, rng)[0]
        grasps = _grasps(args.grasps, prepared, pose, gripper, args, rng)
        if len(grasps) == 0:
            print(f"{object_id}: no candidates")
            continue
        row = {"source": source, "object_id": object_id, "n": len(grasps)}
        for engine in ("pybullet", "mujoco"):
            start = time.process_time()
            if engine == "mujoco" and model is not None:  # a variant of the engine's modelling choices
                result = simulate_seed_mujoco(prepared, pose, grasps, gripper, seed=args.seed, engine_config=model)
            else:
                result = simulate(SimTarget(prepared=prepared, pose=pose), grasps, protocol="seed", engine=engine,
                                  gripper=gripper, seed=args.seed)
            row[engine] = {"cpu_s": time.process_time() - start, "outcome": np.asarray(result.outcome).tolist(),
                           "steps": int(np.sum(result.steps))}
        a, b = np.asarray(row["pybullet"]["outcome"]), np.asarray(row["mujoco"]["outcome"])
        print(f"{source:12s} {object_id:24s} {len(grasps):4d} grasps  pybullet {len(grasps) / row['pybullet']['cpu_s']:7.1f}/s"
              f"  mujoco {len(grasps) / row['mujoco']['cpu_s']:7.1f}/s  success {int((a == 0).sum()):3d} / {int((b == 0).sum()):3d}"
              f"  agree {100 * np.mean((a == 0) == (b == 0)):5.1f} %")
        rows.append(row)
    return summarise(rows, Outcome)


def _rate(rows, engine) -> float:
    n = sum(r["n"] for r in rows)
    cpu = sum(r[engine]["cpu_s"] for r in rows)
    return n / cpu if cpu > 0 else float("nan")


def summarise(rows: list[dict], outcome_enum) -> dict:
    if not rows:
        print("no objects")
        return {}
    print()
    summary = {"objects": len(rows), "grasps": sum(r["n"] for r in rows), "sources": {}}
    for source in sorted({r["source"] for r in rows}) + ["all"]:
        part = [r for r in rows if source in ("all", r["source"])]
        a = np.concatenate([r["pybullet"]["outcome"] for r in part])
        b = np.concatenate([r["mujoco"]["outcome"] for r in part])
        pb, mj = _rate(part, "pybullet"), _rate(part, "mujoco")
        physics = (a == int(outcome_enum.SUCCESS)) | (a > int(outcome_enum.COLLIDED_OBJECT))  # passed PyBullet's approach check
        figures = {"objects": len(part), "grasps": int(len(a)), "pybullet_trials_per_cpu_s": pb,
                   "mujoco_trials_per_cpu_s": mj, "ratio": mj / pb,
                   "agreement": float(np.mean((a == 0) == (b == 0))),
                   "agreement_after_approach": float(np.mean((a[physics] == 0) == (b[physics] == 0))) if physics.any() else float("nan"),
                   "pybullet_success": int((a == 0).sum()), "mujoco_success": int((b == 0).sum())}
        summary["sources"][source] = figures
        print(f"[{source}] {figures['objects']} objects, {figures['grasps']} grasps: pybullet {pb:.1f} trials/CPU-s, "
              f"mujoco {mj:.1f} trials/CPU-s, ratio {mj / pb:.1f}x; success/failure agreement "
              f"{100 * figures['agreement']:.2f} % ({100 * figures['agreement_after_approach']:.1f} % of the "
              f"{int(physics.sum())} grasps past the approach check); successes {figures['pybullet_success']} / "
              f"{figures['mujoco_success']}")
    a = np.concatenate([r["pybullet"]["outcome"] for r in rows])
    b = np.concatenate([r["mujoco"]["outcome"] for r in rows])
    table = np.zeros((2, 2), int)
    np.add.at(table, ((a == 0).astype(int), (b == 0).astype(int)), 1)
    print("\nsuccess/failure (rows PyBullet, columns MuJoCo)")
    print(f"{'':18s}{'mj failure':>12s}{'mj success':>12s}")
    for k, name in ((0, "pb failure"), (1, "pb success")):
        print(f"{name:18s}{table[k, 0]:12d}{table[k, 1]:12d}")
    pairs = collections.Counter((outcome_enum(int(x)).label, outcome_enum(int(y)).label) for x, y in zip(a, b) if x != y)
    print("\noutcome pairs where the engines differ (pybullet -> mujoco): "
          + ", ".join(f"{x}->{y} {n}" for (x, y), n in pairs.most_common(12)))
    steps = {e: sum(r[e]["steps"] for r in rows) for e in ("pybullet", "mujoco")}
    cpu = {e: sum(r[e]["cpu_s"] for r in rows) for e in ("pybullet", "mujoco")}
    print(f"physics steps: pybullet {steps['pybullet']} ({cpu['pybullet']:.1f} CPU-s), mujoco {steps['mujoco']} "
          f"({cpu['mujoco']:.1f} CPU-s)")
    summary["per_object"] = rows
    summary["confusion"] = table.tolist()
    summary["differences"] = {f"{x}->{y}": n for (x, y), n in pairs.most_common()}
    return summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bundled", type=int, default=8, help="bundled procedural objects (seed 7)")
    parser.add_argument("--pybullet", type=int, default=8, help="pybullet random_urdfs meshes")
    parser.add_argument("--gpnet-train", type=int, default=8, help="GPNet training meshes (from --shared)")
    parser.add_argument("--pairs", type=int, default=25, help="antipodal pairs per object")
    parser.add_argument("--pitches", type=int, default=4, help="pitches per pair")
    parser.add_argument("--grasps", choices=["factory", "antipodal"], default="factory")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--shared", type=Path, default=Path(__file__).resolve().parents[1].parent / "shared")
    parser.add_argument("--work", type=Path, help="keep prepared objects here (default: a temporary folder)")
    parser.add_argument("--mujoco-model", help='MuJoCo modelling choices to try, as JSON (e.g. \'{"multiccd": true}\')')
    parser.add_argument("--json", type=Path, help="write the figures and per-object outcomes here")
    args = parser.parse_args()
    summary = run(args)
    if args.json:
        args.json.write_text(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
