"""The evaluation stage's library calls: ``gpnet.evaluate(...)`` (``gpnet evaluate``) and
``gpnet.benchmark_planners(...)`` (``gpnet benchmark-planners``).

:func:`evaluate` scores predicted grasps by rule (:mod:`gpnet.evaluate.rule`: success@k %
and coverage@k % against ground-truth positives) and/or in simulation
(:mod:`gpnet.evaluate.simulation`), on a gpnet dataset or on a folder of meshes used as
they are; :func:`benchmark_planners` runs every planner on the same objects and views.
Both optionally write a report folder (:func:`gpnet.evaluate.report.write_report`:
``report.md``, CSV tables, PNG plots; :func:`evaluate` adds ``simulated.h5``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
from pathlib import Path
from typing import Any, Callable, Mapping

from gpnet.errors import InputError
from gpnet.evaluate.config import BenchmarkConfig, RuleConfig, SimEvalConfig
from gpnet.io.outputs import OVERWRITE_HINT

#: Top-ranked grasps simulated per observation by :func:`benchmark_planners` with ``sim=True``.
BENCHMARK_SIM_GRASPS = 100


def check_report_output(out: str | os.PathLike, overwrite: bool = False, hint: str = OVERWRITE_HINT) -> None:
    """A report folder (holding ``report.md``) is replaced; any other non-empty folder only
    with ``overwrite`` (checked up front, nothing written)."""
    from gpnet.io.outputs import check_output_folder, holds

    check_output_folder(out, overwrite=overwrite, own=holds("report.md"), what="a gpnet report", hint=hint)


def ground_truth_source(data=None, split: str | None = None, ground_truth=None, object_ids=None):
    """The ground truth of the evaluated objects: a grasp file (``ground_truth``: ``.txt`` all
    positive, ``.h5`` with a ``success`` quality) or a dataset (``data``, optionally one
    ``split``), restricted to ``object_ids`` (default: all it knows); None when neither is given."""
    from gpnet.evaluate.inputs import DatasetGroundTruth, RestrictedGroundTruth
    from gpnet.evaluate.rule import GraspFileGroundTruth

    if ground_truth is not None:
        source, name = GraspFileGroundTruth(ground_truth), str(ground_truth)
    elif data is not None:
        source, name = DatasetGroundTruth(data, split), str(data)
    else:
        return None
    ids = object_ids if object_ids is not None else source.object_ids()
    return RestrictedGroundTruth(source, ids, name)


def write_simulated(path: str | os.PathLike, predictions: Mapping[str, Any], sim_result) -> None:
    """The simulated grasps (ranked, as simulated) with their ``outcome`` quality and the
    outcome names, for ``gpnet view --colour-by outcome``; nothing when none was simulated."""
    from gpnet.evaluate.inputs import outcome_names_attrs
    from gpnet.evaluate.rule import rank_predictions
    from gpnet.grasp import write_grasp_sets

    sets, qualities = {}, {}
    for item in sim_result.objects:
        if item.n_predictions:
            ranked = rank_predictions(predictions[item.object_id])[: item.n_predictions]
            sets[item.object_id] = ranked
            qualities[item.object_id] = {"outcome": item.statuses.astype("int64")}
    if sets:
        write_grasp_sets(path, sets, qualities, attrs=outcome_names_attrs(sim_result.status_names))


@dataclasses.dataclass(frozen=True, eq=False)
class Evaluation:
    """What :func:`evaluate` found.

    Attributes:
        rule: :class:`gpnet.evaluate.rule.RuleEvaluation` (``mean_success()``,
            ``mean_coverage()``: percent per k) or None when not asked for.
        sim: :class:`gpnet.evaluate.simulation.SimEvaluation` (``mean_success()``,
            ``outcome_counts()``) or None.
        report: the ``report.md`` written, or None.
        inputs: what was evaluated against what (as the report lists it).
    """

    rule: Any
    sim: Any
    report: Path | None
    inputs: dict


def _config(value, kind, what: str):
    if value is True:
        return kind()
    if value is False or value is None:
        return None
    if not isinstance(value, kind):
        raise InputError(f"evaluate: {what} must be true, false or a {kind.__name__}, got {type(value).__name__}")
    return value


def evaluate(predictions, *, data=None, objects=None, split: str | None = None, ground_truth=None,
             rule: bool | RuleConfig | None = None, sim: bool | SimEvalConfig = False, check_contacts: bool = False,
             gripper: Any = None, out: str | os.PathLike | None = None, overwrite: bool = False,
             progress: Callable[[int, int], None] | None = None) -> Evaluation:
    """Evaluate predicted grasps: rule-based and/or simulated success@k % (and coverage@k %).

    Args:
        predictions: a grasp file (GPNet ``.txt`` or gpnet ``.h5`` grasp sets) or
            ``{object_id: gpnet.grasp.Grasps}``; ranked by score before the top k % are taken.
        data: a gpnet dataset folder (ground truth from its records; simulation at its scenes).
        objects: instead, a folder of meshes ``<object_id>.obj`` used as they are (world = mesh frame).
        split: with ``data``: evaluate only the objects of this split (``train``/``test``).
        ground_truth: a ground-truth grasp file (``.txt``: all positive; ``.h5``: its
            ``success`` quality); needed for rule-based evaluation with ``objects``.
        rule: rule-based matching, True or a :class:`gpnet.evaluate.config.RuleConfig`
            (thresholds, k levels, top-k rule); None: on unless ``sim`` is asked for.
        sim: simulation, True or a :class:`gpnet.evaluate.config.SimEvalConfig` (protocol,
            engine, k levels, how many grasps); the ``seed`` protocol needs ``data``.
        check_contacts: seed protocol: also fail a grasp whose closed fingers miss its own
            predicted contacts/width (the annotation check).
        gripper: seed protocol: the gripper that executes the grasps (a
            :class:`gpnet.gripper.GripperSpec`, a bundled name or a folder); None: the
            dataset's own, the one its candidates were simulated with.
        out: a report folder to write (an earlier report there is replaced atomically);
            overwrite: replace a non-empty folder that is not a report.
        progress: called as ``progress(done, total)`` after each simulated object.
    Returns:
        :class:`Evaluation`.
    """
    from gpnet.evaluate.inputs import DatasetGroundTruth, load_predictions
    from gpnet.evaluate.report import write_report
    from gpnet.evaluate.rule import evaluate_rule
    from gpnet.evaluate.simulation import ProtocolSimulator, evaluate_sim, list_mesh_ids, mesh_targets
    from gpnet.sim import protocol_spec

    if (data is None) == (objects is None):
        raise InputError("evaluate: give exactly one of data (a dataset) or objects (a folder of meshes)")
    if split is not None:
        from gpnet.data.splits import check_split_name

        if data is None:
            raise InputError("evaluate: split chooses objects of a dataset (data); with objects every object is evaluated")
        check_split_name(split)
    sim_config = _config(sim, SimEvalConfig, "sim")
    rule_config = _config(rule if rule is not None else sim_config is None, RuleConfig, "rule")
    if sim_config is not None and objects is not None and not protocol_spec(sim_config.protocol).accepts_mesh:
        raise InputError(f"evaluate: the {sim_config.protocol} protocol needs a dataset (data: prepared objects at "
                         "their scene poses), not meshes used as they are")
    if rule_config is not None and objects is not None and ground_truth is None:
        raise InputError("evaluate: rule-based evaluation with objects (meshes) needs a ground_truth file")
    if isinstance(predictions, (str, os.PathLike)):
        preds, named = load_predictions(predictions), str(predictions)
    else:
        preds, named = dict(predictions), f"{len(predictions)} objects' grasps"
    if out is not None:
        check_report_output(out, overwrite)  # after the settings and predictions, before any work
    object_ids = list_mesh_ids(objects) if objects is not None else None
    inputs = {"predictions": named, "data" if data is not None else "objects": str(data if data is not None else objects)}
    source = str(objects if objects is not None else data)
    rule_result = sim_result = None
    if rule_config is not None:
        gt = ground_truth_source(data, split, ground_truth, object_ids)
        rule_result = evaluate_rule(preds, gt, rule_config, source=source)
        if ground_truth is not None:
            inputs["ground_truth"] = str(ground_truth)
    if sim_config is not None:
        if objects is not None:
            targets, ids = mesh_targets(objects), object_ids
        else:
            dataset = DatasetGroundTruth(data, split)
            targets, ids = dataset.sim_target, dataset.object_ids()
            gripper = gripper if gripper is not None else dataset.gripper
        simulator = ProtocolSimulator(targets, sim_config.protocol, sim_config.engine, gripper=gripper,
                                      check_contacts=check_contacts)
        done = [0]

        def advance(_object_id: str) -> None:
            done[0] += 1
            if progress is not None:
                progress(done[0], len(ids))

        sim_result = evaluate_sim(preds, ids, simulator, sim_config, progress=advance, source=source)
    report = None
    if out is not None:
        extra = None if sim_result is None else (lambda folder: write_simulated(folder / "simulated.h5", preds,
                                                                                sim_result))
        report = write_report(out, title="gpnet evaluation", rule=rule_result, sim=sim_result, inputs=inputs,
                              extra=extra)
    return Evaluation(rule=rule_result, sim=sim_result, report=report, inputs=inputs)


@contextlib.contextmanager
def _torch_threads(threads: int):
    """torch's CPU threads set to ``threads`` inside the block (0: left as they are)."""
    if not threads:
        yield
        return
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _table1_gpu() -> str | None:
    """The name of the CUDA device ``--table1`` also times the network planners on, or None."""
    import torch

    return torch.cuda.get_device_name(0) if torch.cuda.is_available() else None


def prediction_file(save_predictions: str | os.PathLike, planner: str) -> Path:
    """Where :func:`benchmark_planners` writes a planner's grasps: ``<stem>_<planner><suffix or .h5>``."""
    save_predictions = Path(save_predictions)
    return save_predictions.with_name(f"{save_predictions.stem}_{planner}{save_predictions.suffix or '.h5'}")


def benchmark_planners(objects: str | os.PathLike, config: BenchmarkConfig | None = None, *, ground_truth=None,
                       observations=None, views: int = 1, checkpoint=None, sim: bool | SimEvalConfig = False,
                       out: str | os.PathLike | None = None, save_predictions: str | os.PathLike | None = None,
                       overwrite: bool = False, progress: Callable[[str, int, int], None] | None = None,
                       table1: bool = False, graspnet6dof_checkpoint=None):
    """Time every planner on the same objects and views (seed table 1) and score their grasps.

    Args:
        objects: a folder of meshes ``<object_id>.obj``, used as they are (world = mesh frame).
        config: :class:`gpnet.evaluate.config.BenchmarkConfig` (planners ``gpnet``,
            ``graspnet6dof``, ``antipodal``, ``random``; grasps asked per observation; root
            seed; rule settings).
        ground_truth: a ground-truth grasp file, for rule-based success and coverage.
        observations: precomputed clouds (``.npz`` with ``<id>/view<k>/points`` ``(P, 3)`` and
            optionally ``/camera`` ``(3,)``, m, world; or a list of
            :class:`gpnet.evaluate.planners.Observation`); default: render ``views`` views
            of each mesh (:func:`gpnet.evaluate.benchmark.render_observations`, seeded by
            ``config.seed``).
        checkpoint: the GPNet planner's checkpoint (default: the shipped one).
        graspnet6dof_checkpoint: the ``graspnet6dof`` planner's checkpoint (default:
            :data:`gpnet.model.graspnet6dof.planner.DEFAULT_CHECKPOINT`, the shipped one;
            where it is missing, that planner fails up front in one line).
        sim: also simulate (GPNet protocol): True (the best :data:`BENCHMARK_SIM_GRASPS` per
            observation) or a :class:`gpnet.evaluate.config.SimEvalConfig`.
        out: a report folder to write; overwrite: replace a non-empty folder that is not one.
        save_predictions: write each planner's grasps (first view per object) to
            :func:`prediction_file` ``(save_predictions, planner)``.
        progress: called as ``progress(stage, done, total)``, stage ``rendering`` (once,
            before the views are rendered) or ``planning`` (after each planner x observation).
        table1: the seed's table 1 in one run: the planners are
            :data:`gpnet.evaluate.config.TABLE1_PLANNERS` (GPD-like ``antipodal``,
            ``graspnet6dof``, ``gpnet``; ``config.planners`` is ignored), torch runs on one CPU
            thread, each planner makes an untimed warm-up call first, the network planners are
            timed again on the GPU when CUDA is available, and the report gets the seed's
            table next to ours (:meth:`gpnet.evaluate.benchmark.BenchmarkResult.table1_rows`).
    Returns:
        :class:`gpnet.evaluate.benchmark.BenchmarkResult` (``runs`` per planner: timings,
        ``rule``, ``sim``; ``table()`` one row per planner).
    """
    from gpnet.evaluate.benchmark import render_observations, run_benchmark
    from gpnet.evaluate.inputs import load_observations
    from gpnet.evaluate.planners import make_planner
    from gpnet.evaluate.report import write_report
    from gpnet.evaluate.simulation import ProtocolSimulator, list_mesh_ids, mesh_targets
    from gpnet.io.outputs import check_output_file
    from gpnet.render.views import check_view_count

    config = config if config is not None else BenchmarkConfig()
    if not isinstance(config, BenchmarkConfig):
        raise InputError(f"benchmark_planners: config must be a BenchmarkConfig, got {type(config).__name__}")
    if table1:
        from gpnet.evaluate.config import TABLE1_PLANNERS

        config = config.replace(planners=TABLE1_PLANNERS)
    checkpoints = {"gpnet": checkpoint, "graspnet6dof": graspnet6dof_checkpoint}
    if sim is True:
        sim_config = SimEvalConfig(max_grasps_per_object=BENCHMARK_SIM_GRASPS)
    else:
        sim_config = _config(sim, SimEvalConfig, "sim")
    if observations is None:
        check_view_count(views, owner="views")
    if out is not None:
        check_report_output(out, overwrite)
    if save_predictions is not None:
        for name in config.planners:
            check_output_file(prediction_file(save_predictions, name))
    ids = list_mesh_ids(objects)
    if observations is not None:
        obs = load_observations(observations) if isinstance(observations, (str, os.PathLike)) else list(observations)
        unknown = sorted({o.object_id for o in obs} - set(ids))
        if unknown:
            raise InputError(f"{observations if isinstance(observations, (str, os.PathLike)) else 'observations'}: "
                             f"observations of objects not in {objects}: {', '.join(unknown[:5])}")
    if "gpnet" in config.planners:
        from gpnet.model.inference import load_model

        load_model(checkpoint)  # fail now, not after the other planners ran (the model is cached)
    if "graspnet6dof" in config.planners:
        from gpnet.model.graspnet6dof.planner import load_model as load_graspnet6dof

        load_graspnet6dof(graspnet6dof_checkpoint)  # likewise: a missing or wrong file fails before any work
    if observations is None:
        if progress is not None:
            progress("rendering", 0, len(ids) * views)
        obs = render_observations(objects, ids, views, config.seed)
    if not obs:
        raise InputError("benchmark_planners: no observations to plan on")
    gt = ground_truth_source(None, None, ground_truth, sorted({o.object_id for o in obs})) if ground_truth else None
    planners = [make_planner(name, config.n_grasps, config.seed, checkpoints.get(name)) for name in config.planners]
    simulator = ProtocolSimulator(mesh_targets(objects), sim_config.protocol, sim_config.engine) if sim_config else None
    gpu = _table1_gpu() if table1 else None
    gpu_planners = [n for n in config.planners if n in checkpoints] if gpu else []
    total, done = len(obs) * (len(planners) + len(gpu_planners)), [0]

    def advance(_planner: str, _label: str) -> None:
        done[0] += 1
        if progress is not None:
            progress("planning", done[0], total)

    with _torch_threads(1 if table1 else 0):
        result = run_benchmark(obs, planners, gt, config, simulator, sim_config or SimEvalConfig(), progress=advance,
                               warmup=table1)
        gpu_runs = ()
        if gpu_planners:
            on_gpu = [make_planner(name, config.n_grasps, config.seed, checkpoints[name], device="cuda")
                      for name in gpu_planners]
            gpu_runs = run_benchmark(obs, on_gpu, None, config, progress=advance, warmup=True).runs
    if table1:
        result = dataclasses.replace(result, gpu_runs=tuple(gpu_runs), table1=True, cpu_threads=1, gpu_name=gpu or "")
    if save_predictions is not None:
        from gpnet.grasp import write_grasp_sets

        for run in result.runs:
            write_grasp_sets(prediction_file(save_predictions, run.name), run.first_view_predictions())
    if out is not None:
        inputs = {"objects": str(objects),
                  "observations": str(observations) if observations is not None
                  else f"rendered, {views} view(s), seed {config.seed}"}
        if ground_truth:
            inputs["ground_truth"] = str(ground_truth)
        for name in ("gpnet", "graspnet6dof"):
            if name in config.planners:
                inputs[f"{name} checkpoint"] = str(checkpoints[name]) if checkpoints[name] is not None else "default"
        write_report(out, title="gpnet planner benchmark" + (" (seed table 1)" if table1 else ""), benchmark=result,
                     inputs=inputs)
    return result
