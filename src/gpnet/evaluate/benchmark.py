"""``gpnet benchmark-planners``: every planner on the same observations, timed and scored.

The shape of the seed's table 1 (time to produce 10k grasps per object), plus each
planner's rule-based success/coverage@k % against the same ground truth (and, given a
simulator, simulated success@k %).  Planner calls are sequential and single-process so the
timings are comparable; the first call of each planner is a warm-up that is timed but
reported separately (model loading, JIT, caches), or, with ``warmup``, an extra call on the
first observation before the counted ones.

:meth:`BenchmarkResult.table1_rows` puts the seed's table 1 (:data:`SEED_TABLE1`: the
source document's time to produce and score 10k grasps per object) next to ours
(``gpnet benchmark-planners --table1``).
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Iterable, Sequence

import numpy as np

from gpnet.evaluate.config import BenchmarkConfig, SimEvalConfig
from gpnet.evaluate.planners import Observation, Planner
from gpnet.evaluate.rule import GroundTruthSource, RuleEvaluation, check_known_objects, match_predictions
from gpnet.evaluate.simulation import ObjectOutcomes, SimEvaluation, Simulator, statuses_of
from gpnet.evaluate.topk import top_k_counts
from gpnet.grasp import Grasps


@dataclasses.dataclass(frozen=True)
class PlannerRun:
    """One planner over every observation.

    Attributes:
        name: the planner's name.
        labels: ``id/view`` of each observation, in order.
        seconds: ``(V,)`` float64 wall-clock ``total_s`` per observation.
        n_grasps: ``(V,)`` int64 grasps returned per observation (after the planner's own
            filters).
        timings: the planner's timing dicts, per observation.
        rule: rule-based evaluation (one item per observation) or None without ground truth.
        sim: simulation-based evaluation (one item per observation) or None.
        n_asked: grasps the planner was asked to produce and score per observation (the
            seed's table 1 times 10k of them; filters may return fewer).
    """

    name: str
    labels: tuple[str, ...]
    seconds: np.ndarray
    n_grasps: np.ndarray
    timings: tuple[dict, ...]
    rule: RuleEvaluation | None = None
    sim: SimEvaluation | None = None
    grasps: tuple[Grasps, ...] = ()
    n_asked: int = 0
    warmed_up: bool = False
    warmup_seconds: float = float("nan")

    def first_view_predictions(self) -> dict[str, Grasps]:
        """``{object_id: grasps}`` of each object's first observation (a predictions file)."""
        out: dict[str, Grasps] = {}
        for label, grasps in zip(self.labels, self.grasps):
            out.setdefault(label.rsplit("/view", 1)[0], grasps)
        return out

    def timing_summary(self) -> dict:
        """Mean/median/max seconds per observation (after the first, warm-up, call; with a
        single observation, that one; every call when an untimed warm-up ran before them,
        ``warmed_up``) and the grasps returned; ``seconds_per_10k`` scales the
        mean time to producing and scoring 10k grasps: by the grasps asked for (the grasps
        the planner produced and scored, before its filters), or, where that is unknown,
        by the grasps returned."""
        steady = self.seconds[1:] if len(self.seconds) > 1 and not self.warmed_up else self.seconds
        mean_n = float(np.mean(self.n_grasps)) if len(self.n_grasps) else 0.0
        mean_s = float(np.mean(steady)) if len(steady) else float("nan")
        return {"planner": self.name, "observations": len(self.labels),
                "warmup_s": self.warmup_seconds if self.warmed_up else
                float(self.seconds[0]) if len(self.seconds) else float("nan"),
                "mean_s": mean_s, "median_s": float(np.median(steady)) if len(steady) else float("nan"),
                "max_s": float(np.max(steady)) if len(steady) else float("nan"),
                "mean_grasps": mean_n,
                "seconds_per_10k": _per_10k(mean_s, self.n_asked or mean_n)}


def _per_10k(seconds: float, grasps: float) -> float:
    return seconds * 10_000 / grasps if grasps > 0 else float("nan")


#: The seed's table 1 (from the source document): time to produce and score 10k grasps per
#: object, by the planner of ours that stands for each method.
SEED_TABLE1 = {
    "antipodal": ("GPD", "> 10 s"),
    "graspnet6dof": ("6-DOF GraspNet", "~10 s"),
    "gpnet": ("GPNet", "~2.0 s (GPU)"),
}


@dataclasses.dataclass(frozen=True)
class BenchmarkResult:
    """Every planner's run (:class:`PlannerRun`) on the same observations.

    ``gpu_runs``: the network planners timed again on a GPU (timings only; empty without
    one); ``table1``: the run was ``--table1`` (the seed's table 1 goes in the report).
    ``cpu_threads``: torch's CPU threads during the timed runs (0: not set).
    """

    runs: tuple[PlannerRun, ...]
    config: BenchmarkConfig
    gpu_runs: tuple[PlannerRun, ...] = ()
    table1: bool = False
    cpu_threads: int = 0
    gpu_name: str = ""

    def table1_rows(self) -> tuple[list[str], list[list]]:
        """The seed's table 1 next to ours: headers and one row per planner (seed's method and
        time per 10k grasps; ours on the CPU and, where a GPU was used, on it: seconds to
        produce and score 10k grasps per observation; grasps returned; success@k % and
        coverage@k % where there is ground truth)."""
        ks = self.config.rule.top_k_percent
        gpu = {r.name: r.timing_summary() for r in self.gpu_runs}
        threads = f"{self.cpu_threads} thread{'s' if self.cpu_threads != 1 else ''}" if self.cpu_threads else "threads as set"
        headers = ["planner", "seed's method", "seed: time per 10k", f"ours: CPU ({threads}) s per 10k",
                   f"ours: GPU{f' ({self.gpu_name})' if self.gpu_name else ''} s per 10k", "grasps/obs"]
        has_rule = any(r.rule is not None for r in self.runs)
        if has_rule:
            headers += [f"success@{k:g}%" for k in ks] + [f"coverage@{k:g}%" for k in ks]
        rows = []
        for run in self.runs:
            t = run.timing_summary()
            method, seed_time = SEED_TABLE1.get(run.name, ("", ""))
            g = gpu.get(run.name)
            row = [run.name, method, seed_time, t["seconds_per_10k"], g["seconds_per_10k"] if g else None,
                   t["mean_grasps"]]
            if has_rule:
                if run.rule is not None:
                    row += [float(v) for v in run.rule.mean_success(ks)] + [float(v) for v in run.rule.mean_coverage(ks)]
                else:
                    row += [None] * (2 * len(ks))
            rows.append(row)
        return headers, rows

    def table(self) -> list[dict]:
        """One row per planner: timing summary and mean success/coverage (%) per k."""
        rows = []
        for run in self.runs:
            row = run.timing_summary()
            ks = self.config.rule.top_k_percent
            if run.rule is not None:
                row["success"] = [float(v) for v in run.rule.mean_success(ks)]
                row["coverage"] = [float(v) for v in run.rule.mean_coverage(ks)]
            if run.sim is not None:
                row["sim_success"] = [float(v) for v in run.sim.mean_success()]
            rows.append(row)
        return rows

    def summary(self) -> dict:
        out = {"top_k_percent": list(self.config.rule.top_k_percent), "planners": self.table(),
               "config": self.config.to_dict()}
        if self.gpu_runs:
            out["gpu_planners"] = [r.timing_summary() for r in self.gpu_runs]
            out["gpu"] = self.gpu_name
        if self.table1:
            headers, rows = self.table1_rows()
            out["table1"] = {"headers": headers, "rows": rows, "cpu_threads": self.cpu_threads}
        return out


def run_benchmark(observations: Iterable[Observation], planners: Sequence[Planner],
                  ground_truth: GroundTruthSource | None = None, config: BenchmarkConfig = BenchmarkConfig(),
                  simulator: Simulator | None = None, sim_config: SimEvalConfig = SimEvalConfig(),
                  progress: Callable[[str, str], None] | None = None, warmup: bool = False) -> BenchmarkResult:
    """Run every planner on every observation (same order for all), then evaluate.

    Observations of objects the ground truth does not know are an error.  A planner that
    returns no grasps for an observation scores 0 there (and is counted, not dropped).
    ``warmup``: each planner first plans the first observation once, outside the timed and
    scored calls (its time is the run's ``warmup_s``), so that every counted call is a steady one.
    """
    observations = list(observations)
    if ground_truth is not None:
        check_known_objects(sorted({o.object_id for o in observations}), ground_truth.object_ids(), "the ground truth")
    positives = {}
    if ground_truth is not None:
        for object_id in sorted({o.object_id for o in observations}):
            gt, success = ground_truth.grasps(object_id)
            positives[object_id] = gt[np.asarray(success, dtype=bool)]
    runs = []
    for planner in planners:
        seconds, counts, timings, grasps_per_view = [], [], [], []
        warmup_seconds = float("nan")
        if warmup and observations:
            warmup_seconds = float(planner.plan(observations[0])[1]["total_s"])
        for obs in observations:
            grasps, timing = planner.plan(obs)
            seconds.append(float(timing["total_s"]))
            counts.append(len(grasps))
            timings.append(dict(timing))
            grasps_per_view.append(grasps)
            if progress is not None:
                progress(planner.name, obs.label)
        labels = tuple(o.label for o in observations)
        rule = None
        if ground_truth is not None:
            items = tuple(match_predictions(g, positives[o.object_id], config.rule, o.object_id, o.label)
                          for o, g in zip(observations, grasps_per_view))
            rule = RuleEvaluation(items, config.rule)
        sim = None
        if simulator is not None:
            sim = _simulate_views(observations, grasps_per_view, simulator, sim_config)
        runs.append(PlannerRun(planner.name, labels, np.asarray(seconds), np.asarray(counts, dtype=np.int64),
                               tuple(timings), rule, sim, tuple(grasps_per_view), n_asked=config.n_grasps,
                               warmed_up=warmup and bool(observations), warmup_seconds=warmup_seconds))
    return BenchmarkResult(tuple(runs), config)


def _simulate_views(observations: list[Observation], grasps_per_view: list[Grasps], simulator: Simulator,
                    config: SimEvalConfig) -> SimEvaluation:
    deepest = max(config.top_k_percent)
    items = []
    for obs, grasps in zip(observations, grasps_per_view):
        if config.max_grasps_per_object:
            grasps = grasps[: config.max_grasps_per_object]
        n_ranked = len(grasps)
        grasps = grasps[: int(top_k_counts(n_ranked, [deepest], config.top_k_rule)[0])]
        statuses = statuses_of(simulator.simulate(obs.object_id, grasps), len(grasps)) if len(grasps) else np.zeros(0, np.int64)
        items.append(ObjectOutcomes(obs.label, statuses, np.asarray(grasps.scores), n_ranked))
    return SimEvaluation(tuple(items), config, dict(simulator.status_names), simulator.success_code)


def render_observations(objects_dir, object_ids: Sequence[str], n_views: int, seed: int = 0,
                        min_points: int = 50, view_config=None) -> list[Observation]:
    """Observed point clouds of each mesh, as it is (world = mesh frame, standing on z = 0),
    from ``n_views`` seeded cameras (:func:`gpnet.render.sample_cameras`, one RNG stream per
    object) rendered on the table with :func:`gpnet.render.render_view`.

    The clouds are taken exactly as the dataset factory and ``gpnet predict`` take them
    (:func:`gpnet.render.run.observed_cloud`: every pixel above the table inside the
    workspace, no instance mask), at the dataset's default resolution (``view_config``:
    320 × 240 unless given), so the network is benchmarked on the clouds it was trained on.
    Views with fewer than ``min_points`` object points are skipped (the object is out of sight).
    """
    from gpnet.evaluate.planners import _stable_hash
    from gpnet.evaluate.simulation import find_mesh
    from gpnet.render import RenderScene, SceneBody, ViewConfig, render_view, sample_cameras
    from gpnet.render.run import observed_cloud

    view_config = view_config or ViewConfig(width=320, height=240)
    observations = []
    for object_id in object_ids:
        mesh = find_mesh(objects_dir, object_id)
        scene = RenderScene((SceneBody(mesh, np.eye(4), name=object_id),))
        rng = np.random.default_rng([seed, _stable_hash(object_id)])
        for view, camera in enumerate(sample_cameras(n_views, rng, view_config)):
            points = observed_cloud(render_view(scene, camera))
            if len(points) >= min_points:
                observations.append(Observation(object_id, points, camera.position, view))
    return observations
