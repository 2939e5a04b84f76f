"""Grasp-trial throughput of the simulation protocols, and agreement with GPNet's simulator.

    python benchmarks/sim.py [--shared ../shared] [--stride 4] [--protocol gpnet]

GPNet protocol (:func:`bench_gpnet`): the reference set of ``shared/reference/`` (2,400
grasps on 40 objects, the original simulator's statuses; ``--stride k`` takes every k-th
grasp) is run in one process (one core) twice:

* ``fresh``: a new world per grasp, as the original simulator does (its own procedure, so
  the same-machine baseline);
* ``reuse``: gpnet's default, one world per object (plane and object loaded once).

It prints trials/s per core for both, the ratio to the original's published 22.4 trials/s
per core (2-vCPU Xeon, unloaded) and to the same-machine fresh baseline, and the
agreement with the original's statuses as a confusion table.

Seed protocol (:func:`bench_seed`): trials/s per core (one process, one reused world per
scene) on a fixed synthetic set (a box, a bar, a slab and a cylinder, with grasps built
like the reference set's: c1 on the surface, c2 along the inward normal) and on the first
``--seed-objects`` reference objects (every ``--seed-stride``-th grasp; contacts unknown,
so no contact comparison), with the outcome counts and physics steps per trial.
``--seed-save FILE.npz`` keeps every trial's outcome, contacts, opening, slip and steps;
``--seed-compare FILE.npz`` (one saved by an earlier version of the code) prints the
before/after outcome cross-table and whether the measured quantities are bit-identical, so
a speed-up can be checked not to change what the protocol measures.

Where a GPNet-protocol trial's time goes (``--phases``, :func:`bench_gpnet_phases`): the
reference grasps are run once more with every physics step timed and attributed to its
phase (the one-step collision test; closing sub-phases before the pads touch the object;
closing with contact; the lift).  On the 2-core CPU box, unloaded (every 8th reference
grasp, 300 trials, 33.4 trials/s per core): 86 % of the CPU time is ``stepSimulation``;
per trial, 49 free-closing steps at ~15,400 steps/s, 52 contact-closing steps at ~5,600
steps/s and 64 lift steps at ~4,900 steps/s.  ``perf`` puts ~53 % of all samples in
Bullet's multibody constraint solver (the friction-cone rows that spinning and rolling
friction add to every contact, the contact rows, and the multibody acceleration deltas)
at the original's 50 iterations and ~12 % in collision detection; the solver does not
converge early (a residual threshold of 1e-5 to 1e-3 saves < 10 % and flips 1–2 % of
outcomes).  Even a constraint solver that took no time would leave ≤ ~72 trials/s per
core, so the ≥ 100 trials/s/core target needs fewer or cheaper contact steps, and
neither exists without changing the physics the statuses come from (see
``gpnet.sim.gpnet_protocol``).

Each protocol has its own ``bench_<protocol>`` function returning a dict of figures.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np

ORIGINAL_TRIALS_PER_S = 22.4  # shared/reference/README.md, one process
STATUS_NAMES = {0: "success", 1: "ground", 2: "object", 3: "untouched", 4: "incorrect", 5: "fallen", 6: "timeout"}


def load_reference(shared: Path, stride: int) -> list[dict]:
    with open(shared / "reference" / "gpnet-sim-outcomes.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return rows[::stride]


def _grouped(rows: list[dict]) -> dict[str, list[int]]:
    groups: dict[str, list[int]] = {}
    for i, r in enumerate(rows):
        groups.setdefault(r["object_id"], []).append(i)
    return groups


def run_reference_rows(shared: Path, rows: list[dict], config) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Our statuses for ``rows`` (through :func:`gpnet.sim.simulate_gpnet`, per object),
    each trial's CPU seconds (world construction included), the total CPU and wall time (s).

    CPU time (``time.process_time``) is what "per core" means on a shared, loaded machine."""
    from gpnet.grasp import CentreConvention, Grasps
    from gpnet.sim import load_gpnet_object, simulate_gpnet

    statuses = np.zeros(len(rows), np.int8)
    seconds = np.zeros(len(rows))
    start, cpu_start = time.perf_counter(), time.process_time()
    for object_id, idx in _grouped(rows).items():
        values = np.array([[float(rows[i][k]) for k in ("x", "y", "z", "qw", "qx", "qy", "qz")] for i in idx])
        grasps = Grasps.from_centre_quaternion(values[:, :3], values[:, 3:], convention=CentreConvention.SIMULATOR)
        mesh = shared / "objects" / "gpnet-train" / f"{object_id}.obj"
        t0 = time.process_time()
        # the original reads prepared URDFs: the object's numbers are computed once per object
        obj = load_gpnet_object(mesh, config.mass_per_volume)
        stamps = [time.process_time()]
        result = simulate_gpnet(mesh, grasps, config, progress=lambda k: stamps.append(time.process_time()),
                                gpnet_object=obj)
        statuses[idx] = result.outcome
        seconds[idx] = np.diff(stamps) + (stamps[0] - t0) / len(idx)
    return statuses, seconds, time.process_time() - cpu_start, time.perf_counter() - start


def per_status_times(statuses: np.ndarray, seconds: np.ndarray) -> str:
    lines = ["status (ours)   n  CPU ms/trial  trials/s/core"]
    for code in sorted(set(statuses.tolist())):
        sel = statuses == code
        mean = float(seconds[sel].mean())
        lines.append(f"{STATUS_NAMES[code]:>13} {sel.sum():4d} {mean * 1e3:12.1f} {1.0 / max(mean, 1e-9):14.1f}")
    return "\n".join(lines)


def confusion_table(reference: np.ndarray, ours: np.ndarray) -> str:
    codes = sorted(set(reference.tolist()) | set(ours.tolist()))
    head = "original \\ ours " + "".join(f"{STATUS_NAMES[c]:>10}" for c in codes) + "   same status"
    lines = [head]
    for a in sorted(set(reference.tolist())):
        sel = reference == a
        cells = "".join(f"{int(np.sum(ours[sel] == b)):>10}" for b in codes)
        lines.append(f"{STATUS_NAMES[a]:>15} {cells}   {np.mean(ours[sel] == a) * 100:6.1f} %")
    return "\n".join(lines)


def _warm_up(shared: Path, object_id: str) -> None:
    """Import what a trial needs and build one world, so the first timed mode does not pay
    the one-off imports (~0.5 s, which used to land on the first object's trials)."""
    from gpnet.sim import GpnetProtocolConfig, GpnetWorld

    with GpnetWorld(shared / "objects" / "gpnet-train" / f"{object_id}.obj", GpnetProtocolConfig()):
        pass


def bench_gpnet(shared: Path, stride: int = 4, modes=("reuse", "fresh")) -> dict:
    """Trials/s per core of the GPNet protocol on the reference set, and its agreement."""
    from gpnet.sim import GpnetProtocolConfig

    rows = load_reference(shared, stride)
    reference = np.array([int(r["status"]) for r in rows])
    figures: dict = {"trials": len(rows)}
    _warm_up(shared, rows[0]["object_id"])
    for mode in modes:
        config = GpnetProtocolConfig(reuse_world=(mode == "reuse"))
        ours, per_trial, seconds, wall = run_reference_rows(shared, rows, config)
        rate = len(rows) / seconds
        same_success = float(np.mean((ours == 0) == (reference == 0)))
        same_status = float(np.mean(ours == reference))
        figures[mode] = {"trials_per_s": rate, "cpu_seconds": seconds, "wall_seconds": wall, "same_success": same_success,
                         "same_status": same_status, "ratio_to_original": rate / ORIGINAL_TRIALS_PER_S}
        print(f"\n[gpnet protocol, {mode} worlds] {len(rows)} grasps in {seconds:.1f} CPU s (wall {wall:.1f} s): "
              f"{rate:.1f} trials/s/core "
              f"({rate / ORIGINAL_TRIALS_PER_S:.2f}x the original's {ORIGINAL_TRIALS_PER_S}/s)")
        print(f"same success/failure as the original: {same_success * 100:.2f} %, same status {same_status * 100:.2f} %")
        print(confusion_table(reference, ours))
        print(per_status_times(ours, per_trial))
    if "reuse" in figures and "fresh" in figures:
        ratio = figures["reuse"]["trials_per_s"] / figures["fresh"]["trials_per_s"]
        figures["reuse_over_fresh"] = ratio
        print(f"\nreuse / fresh on this machine: {ratio:.2f}x")
    return figures


# --------------------------------------------------------------------- seed protocol
SEED_OBJECTS = {  # the fixed synthetic set: name -> box extents (m) or ("cylinder", radius, height)
    "box": (0.05, 0.05, 0.08),
    "bar": (0.20, 0.04, 0.04),
    "slab": (0.12, 0.07, 0.03),
    "cylinder": ("cylinder", 0.03, 0.10),
}


def _seed_object(kind, folder: Path, name: str):
    """A prepared synthetic object of the fixed set (sizes as given, density 400 kg/m³)."""
    import warnings

    import trimesh

    from gpnet.objects import ObjectConfig, prepare_object
    from gpnet.objects.normalise import NormalisationWarning

    mesh = (trimesh.creation.cylinder(radius=kind[1], height=kind[2], sections=32) if kind[0] == "cylinder"
            else trimesh.creation.box(extents=kind))
    config = ObjectConfig(density=400.0, scale_policy="none", decomposition="none")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NormalisationWarning)
        return prepare_object(mesh, folder, config, object_id=name, force=True)


def antipodal_grasps(mesh, scene_pose: np.ndarray, n: int, rng: np.random.Generator):
    """``n`` grasps on a posed mesh, built like the reference set's: c1 area-uniform on the
    surface, c2 where the ray along the inward normal leaves the mesh, width in 5–80 mm,
    the midpoint at least 30 mm above the table, pitch uniform in [π/3, 2π/3] (world
    frame, MIDPOINT centres)."""
    from gpnet.grasp import Grasps

    posed = mesh.copy()
    posed.apply_transform(scene_pose)
    points, faces = posed.sample(50 * n, return_index=True, seed=int(rng.integers(2**31)))
    inward = -posed.face_normals[faces]
    exits, rays, _ = posed.ray.intersects_location(points + 1e-5 * inward, inward, multiple_hits=False)
    c1, c2 = points[rays], exits
    width = np.linalg.norm(c2 - c1, axis=1)
    keep = (width > 0.005) & (width < 0.08) & (0.5 * (c1[:, 2] + c2[:, 2]) > 0.03)
    c1, c2 = c1[keep][:n], c2[keep][:n]
    return Grasps.from_contacts(c1, c2, rng.uniform(np.pi / 3, 2 * np.pi / 3, len(c1)))


def _reference_seed_sets(shared: Path, folder: Path, max_objects: int, stride: int):
    """(prepared object, scene pose, grasps) for ``max_objects`` reference objects evenly
    spread over the id order: GPNet meshes as they are (metres, standing on z = 0), each
    ``stride``-th grasp, contacts and widths unknown."""
    import warnings

    from gpnet.grasp import CentreConvention, Grasps
    from gpnet.objects import ObjectConfig, prepare_object
    from gpnet.objects.normalise import NormalisationWarning

    rows = load_reference(shared, 1)
    groups = _grouped(rows)
    chosen = list(groups)[:: max(1, len(groups) // max(max_objects, 1))][:max_objects]
    sets = []
    for object_id in chosen:
        idx = groups[object_id][::stride]
        values = np.array([[float(rows[i][k]) for k in ("x", "y", "z", "qw", "qx", "qy", "qz")] for i in idx])
        grasps = Grasps.from_centre_quaternion(values[:, :3], values[:, 3:], convention=CentreConvention.SIMULATOR)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NormalisationWarning)
            prepared = prepare_object(shared / "objects" / "gpnet-train" / f"{object_id}.obj", folder,
                                      ObjectConfig(scale_policy="none"), object_id=object_id)
        scene_pose = np.linalg.inv(np.asarray(prepared.metadata["source_to_object"], dtype=np.float64))
        sets.append((prepared, scene_pose, grasps, np.array([int(rows[i]["status"]) for i in idx])))
    return sets


def seed_vs_original_table(original: np.ndarray, outcome: np.ndarray) -> str:
    """Counts of seed-protocol outcomes (columns) per original GPNet status (rows)."""
    from gpnet.sim import Outcome

    present = [o for o in Outcome if np.any(outcome == o)]
    lines = ["original \\ seed " + "".join(f"{o.label:>17}" for o in present)]
    for status in sorted(set(original.tolist())):
        sel = original == status
        lines.append(f"{STATUS_NAMES[status]:>15}  " + "".join(f"{int(np.sum(outcome[sel] == o)):>17}" for o in present))
    return "\n".join(lines)


def outcome_cross_table(before: np.ndarray, after: np.ndarray) -> str:
    """Counts of seed-protocol outcomes after (columns) per outcome before (rows)."""
    from gpnet.sim import Outcome

    present = [o for o in Outcome if np.any(before == o) or np.any(after == o)]
    lines = ["before \\ after   " + "".join(f"{o.label:>17}" for o in present)]
    for o in present:
        if np.any(before == o):
            sel = before == o
            lines.append(f"{o.label:>16} " + "".join(f"{int(np.sum(after[sel] == b)):>17}" for b in present))
    return "\n".join(lines)


def _compare_saved(saved: dict, set_name: str, results) -> None:
    keys = ("outcome", "contacts", "opening", "slip", "steps")
    if f"{set_name}_outcome" not in saved or len(saved[f"{set_name}_outcome"]) != len(results):
        print(f"(no comparable saved results for the {set_name} set)")
        return
    before = saved[f"{set_name}_outcome"]
    same = [k for k in keys if np.array_equal(saved[f"{set_name}_{k}"], getattr(results, k), equal_nan=True)]
    print(f"same outcome as saved: {int(np.sum(before == results.outcome))}/{len(before)}; "
          f"bit-identical: {', '.join(same) or 'nothing'}")
    print(outcome_cross_table(before, results.outcome))


def bench_seed(shared: Path | None = None, grasps_per_object: int = 12, reference_objects: int = 4,
               reference_stride: int = 6, save: Path | None = None, compare: Path | None = None) -> dict:
    """Trials/s per core of the seed protocol (one process, one reused world per scene) on
    the fixed synthetic set and, when ``shared`` is there, on part of the reference set;
    optionally saves every trial's results to ``save`` (``.npz``) and compares them with
    those of an earlier run saved in ``compare``."""
    import tempfile

    from gpnet.gripper import load_gripper
    from gpnet.sim import SeedTrialConfig, TrialResults, simulate_seed

    gripper, config = load_gripper("gpnet_box"), SeedTrialConfig()
    figures: dict = {}
    saved = dict(np.load(compare)) if compare is not None else None
    columns: dict[str, np.ndarray] = {}
    with tempfile.TemporaryDirectory() as tmp:
        rng = np.random.default_rng(2024)
        scenes = []
        for name, kind in SEED_OBJECTS.items():
            prepared = _seed_object(kind, Path(tmp), name)
            pose = np.eye(4)
            pose[2, 3] = -prepared.mesh.bounds[0, 2]
            scenes.append((prepared, pose, antipodal_grasps(prepared.mesh, pose, grasps_per_object, rng)))
        sets = {"synthetic": scenes}
        if shared is not None and (shared / "reference" / "gpnet-sim-outcomes.csv").is_file():
            sets["reference"] = _reference_seed_sets(shared, Path(tmp), reference_objects, reference_stride)
        for set_name, scenes in sets.items():
            start, cpu_start = time.perf_counter(), time.process_time()
            results = TrialResults.concatenate([simulate_seed(scene[0], scene[1], scene[2], gripper, config, seed=0)
                                                for scene in scenes])
            seconds, cpu = time.perf_counter() - start, time.process_time() - cpu_start
            n, steps = len(results), int(results.steps.sum())
            figures[set_name] = {"trials": n, "seconds": seconds, "cpu_seconds": cpu, "trials_per_s": n / seconds,
                                 "trials_per_cpu_s": n / cpu, "mean_steps": steps / max(n, 1),
                                 "outcomes": results.counts()}
            # per core = per CPU-second of this single-threaded process: wall time on a loaded
            # machine also counts the other jobs' share of the core
            print(f"\n[seed protocol, {set_name} set] {n} trials on {len(scenes)} objects: "
                  f"{n / cpu:.2f} trials/s per core (CPU time {cpu:.1f} s; wall {seconds:.1f} s, {n / seconds:.2f}/s), "
                  f"{steps / max(n, 1):.0f} steps/trial, {steps / cpu:.0f} steps per CPU-second")
            print("outcomes: " + ", ".join(f"{k} {v}" for k, v in results.counts().items() if v))
            if set_name == "reference":  # not the same test, but the pre-checks should agree
                original = np.concatenate([scene[3] for scene in scenes])
                print(seed_vs_original_table(original, results.outcome))
            for key in ("outcome", "contacts", "opening", "slip", "steps"):
                columns[f"{set_name}_{key}"] = getattr(results, key)
            if saved is not None:
                _compare_saved(saved, set_name, results)
    if save is not None:
        np.savez(save, **columns)
    return figures


def bench_gpnet_phases(shared: Path, stride: int = 8) -> dict:
    """Physics steps and CPU time per trial phase of the GPNet protocol (reused worlds).

    Subclasses :class:`gpnet.sim.gpnet_protocol.GpnetWorld` only to time each step; the
    statuses are the ordinary ones (printed with their agreement as a check)."""
    from gpnet.grasp import CentreConvention, Grasps
    from gpnet.sim import GpnetProtocolConfig, load_gpnet_object
    from gpnet.sim import gpnet_protocol as gp

    phase = ["collision test"]
    totals: dict[str, list[float]] = {}

    class TimedWorld(gp.GpnetWorld):
        def trial(self, position, quaternion):
            phase[0] = "collision test"
            return super().trial(position, quaternion)

        def _step(self):
            t = time.process_time()
            super()._step()
            entry = totals.setdefault(phase[0], [0, 0.0])
            entry[0] += 1
            entry[1] += time.process_time() - t

        def _close_to(self, gripper, position, quaternion, finger_joint, first):
            touching = self.client.getContactPoints(gripper, self.body)
            phase[0] = "closing, in contact" if touching else "closing, free"
            return super()._close_to(gripper, position, quaternion, finger_joint, first)

        def _lift(self, *args):
            phase[0] = "lift"
            return super()._lift(*args)

    rows = load_reference(shared, stride)
    reference = np.array([int(r["status"]) for r in rows])
    ours = np.zeros(len(rows), np.int8)
    config = GpnetProtocolConfig()
    _warm_up(shared, rows[0]["object_id"])
    cpu0 = time.process_time()
    for object_id, idx in _grouped(rows).items():
        values = np.array([[float(rows[i][k]) for k in ("x", "y", "z", "qw", "qx", "qy", "qz")] for i in idx])
        grasps = Grasps.from_centre_quaternion(values[:, :3], values[:, 3:], convention=CentreConvention.SIMULATOR)
        mesh = shared / "objects" / "gpnet-train" / f"{object_id}.obj"
        obj = load_gpnet_object(mesh, config.mass_per_volume)
        for start in range(0, len(idx), config.trials_per_world):
            with TimedWorld(mesh, config, obj) as world:
                chunk = idx[start:start + config.trials_per_world]
                ours[chunk] = world.run(grasps[start:start + config.trials_per_world]).outcome
    cpu = time.process_time() - cpu0
    stepping = sum(v[1] for v in totals.values())
    print(f"\n[gpnet protocol, phases] {len(rows)} trials in {cpu:.1f} CPU s ({len(rows) / cpu:.1f} trials/s/core), "
          f"same status as the original {np.mean(ours == reference) * 100:.1f} %; stepSimulation {stepping / cpu * 100:.0f} %")
    print("phase                  steps/trial  steps/s  share of CPU")
    for name, (steps, seconds) in totals.items():
        print(f"{name:<22} {steps / len(rows):11.1f} {steps / max(seconds, 1e-9):8.0f} {seconds / cpu * 100:10.1f} %")
    return {"trials": len(rows), "cpu_seconds": cpu, "stepping_share": stepping / cpu,
            "phases": {k: {"steps": v[0], "cpu_seconds": v[1]} for k, v in totals.items()}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--shared", type=Path, default=Path(__file__).resolve().parents[2] / "shared")
    parser.add_argument("--stride", type=int, default=4, help="use every k-th reference grasp (1 = all 2,400)")
    parser.add_argument("--protocol", choices=["gpnet", "seed", "all"], default="all")
    parser.add_argument("--modes", default="reuse,fresh", help="gpnet: comma-separated reuse,fresh")
    parser.add_argument("--seed-grasps", type=int, default=12, help="seed: grasps per synthetic object")
    parser.add_argument("--seed-objects", type=int, default=4, help="seed: reference objects (0 = none)")
    parser.add_argument("--seed-stride", type=int, default=6, help="seed: every k-th grasp of a reference object")
    parser.add_argument("--seed-save", type=Path, help="seed: save every trial's results to this .npz")
    parser.add_argument("--seed-compare", type=Path, help="seed: compare with results saved by --seed-save")
    parser.add_argument("--phases", action="store_true", help="gpnet: only the per-phase step profile")
    args = parser.parse_args()
    if args.phases:
        bench_gpnet_phases(args.shared, args.stride)
        return
    if args.protocol in ("gpnet", "all"):
        bench_gpnet(args.shared, args.stride, tuple(args.modes.split(",")))
    if args.protocol in ("seed", "all"):
        bench_seed(args.shared if args.shared.is_dir() else None, args.seed_grasps, args.seed_objects, args.seed_stride,
                   args.seed_save, args.seed_compare)


if __name__ == "__main__":
    main()
