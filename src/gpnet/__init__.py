"""gpnet: a grasp-dataset factory and the Grasp Proposal Network (GPNet, NeurIPS 2020).

The package reads like the pipeline::

    objects -> sampling -> quality -> sim -> render -> data -> model -> evaluate -> viz

Every stage is a module (or small subpackage) of pure array functions with a thin façade,
one validated config dataclass, and I/O only in :mod:`gpnet.io` and the file readers and
writers of each stage.  The grasp frame convention is written once, in :mod:`gpnet.grasp`.

Every command is a thin layer over a library call with the same defaults:
:func:`gpnet.objects.prepare`, :func:`sample`, :func:`simulate`, :func:`gpnet.render`,
:func:`generate`, :func:`train`, :func:`predict`, :func:`gpnet.evaluate`,
:func:`benchmark_planners` and :func:`demo`.  Importing :mod:`gpnet` loads none of the heavy
dependencies (torch, pybullet, trimesh); each call imports what it needs.
"""

from __future__ import annotations

__version__ = "0.1.0"

#: The library calls, one per command (``gpnet <command>`` is a thin layer over each, with
#: the same defaults).  ``gpnet.objects.prepare``, ``gpnet.render`` and ``gpnet.evaluate`` are
#: packages (modules) that are themselves callable (:mod:`gpnet._callable`).
__all__ = ["__version__", "benchmark_planners", "demo", "evaluate", "generate", "objects", "predict", "render",
           "sample", "simulate", "train"]

#: Subpackages reachable as attributes without an explicit import (imported on first use).
_LAZY_SUBPACKAGES = ("evaluate", "objects", "render")


def __getattr__(name: str):
    if name in _LAZY_SUBPACKAGES:
        import importlib

        return importlib.import_module(f"gpnet.{name}")
    raise AttributeError(f"module 'gpnet' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


def sample(object_dir, out=None, config=None, **options):
    """Sample antipodal grasp candidates of one object and score them with Ferrari–Canny ε
    (``gpnet sample``; :func:`gpnet.sampling.run.sample`).

    Args:
        object_dir: a prepared object folder (:func:`gpnet.objects.prepare`), or a folder
            holding ``mesh.obj`` (its frame the world frame, standing on z = 0).
        out: grasp file to write (``.h5``, ACRONYM-style: candidates, quality ``epsilon``,
            scene pose) plus ``<out>.config.json``; None: write nothing.
        config: :class:`gpnet.sampling.SamplingConfig` (contact pairs, pitches per pair,
            friction; default its defaults).
        options: ``seed`` (seeds the scene's stable pose and the sampling), ``gripper``
            (bundled name or folder), ``solid`` (``auto``: the union of convex groups when
            ``mesh.obj`` is a convex decomposition, else the mesh; ``mesh``; ``parts``),
            ``progress(done, total)`` while ε is computed.
    Returns:
        :class:`gpnet.sampling.run.SampleResult`: ``grasps`` (:class:`gpnet.grasp.Grasps`, N
        candidates in the scene's world frame, m, MIDPOINT centres), ``epsilon`` ``(N,)``
        float64 (0: no force closure), ``pose`` ``(4, 4)`` world ← object, ``mass_centre``
        ``(3,)`` m world, ``friction``, ``n_pairs``, ``path``.
    """
    from gpnet.sampling.run import sample as _sample

    return _sample(object_dir, out, config, **options)


def simulate(grasps, objects, **options):
    """Simulate every grasp of a grasp file (or sets) and report success@10/30/50/100 % per
    object (``gpnet simulate``; :func:`gpnet.sim.files.simulate_grasps`).

    Args:
        grasps: a grasp file (GPNet ``.txt`` or gpnet ``.h5``; an ``.h5`` may store each
            object's scene pose) or ``{object_id: gpnet.grasp.Grasps}``, best first.
        objects: ``gpnet`` protocol: a folder of ``<object_id>.obj`` meshes used as they are;
            ``seed`` protocol: a folder of prepared objects.
        options: ``protocol`` (``gpnet``: GPNet's public simulator test, or ``seed``),
            ``engine`` (``pybullet`` or ``mujoco``), ``jobs`` (worker processes; outcomes do
            not depend on it), ``out`` (per-grasp outcome table, ``.csv`` or ``.parquet``),
            ``fresh_worlds``, ``gripper``, ``scene_seed``, ``pose`` (``auto``/``stable``/
            ``as-is``), ``top_k_rule``, ``scene_poses``, ``progress`` (``(done, total)``).
    Returns:
        :class:`gpnet.sim.files.SimulateResult`: ``results`` ``{object_id: TrialResults}``
        (per-grasp ``outcome`` codes and ``labels``), ``success`` ``{object_id: (4,)}``
        percent, ``mean_success``, ``counts`` per outcome name, ``path`` of the table.
    """
    from gpnet.sim.files import simulate_grasps

    return simulate_grasps(grasps, objects, **options)


def generate(out, objects=None, config=None, **options):
    """Meshes in, a grasp dataset out, with its train/test splits (``gpnet generate``;
    :func:`gpnet.data.generate.generate`).

    Args:
        out: the dataset folder (created, or resumed when it holds a dataset of the same config).
        objects: mesh files and/or folders (default: bundled procedural objects, written to
            ``out/sources/``).
        config: :class:`gpnet.data.config.GenerateConfig` (scenes, views, sampling, protocol,
            engine, master seed; default the ``default`` preset).
        options: ``jobs``, ``backend`` (``local``/``ray``), ``ray_address`` (never change the
            content), ``bundled_count``, ``overwrite``, ``on_done(done, finished, total)``.
    Returns:
        The manifest ``dict`` (``totals``: objects, scenes, views, candidates, success_rate;
        ``objects``: per-object statistics; ``run``: requested, generated, skipped).
    Writes:
        ``out/config.json``, ``out/manifest.json``, ``out/objects/<id>.h5`` (schema
        :mod:`gpnet.data.schema`), ``out/prepared/``, ``out/splits.json`` (object-level
        ``train``/``test`` ids).  Raises :class:`gpnet.errors.BatchError` when some objects
        failed (the others are kept and the dataset resumes).
    """
    from gpnet.data.generate import generate as _generate

    return _generate(out, objects, config, **options)


def train(data, out, config=None, model=None, **options):
    """Train GPNet with per-epoch validation on held-out objects (``gpnet train``;
    :func:`gpnet.model.run.train` over :func:`gpnet.model.train.train`).

    Args:
        data: a gpnet dataset folder, a folder of ``.npz`` views, ``"synthetic:N[:V[:SEED]]"``,
            or a sequence of views.
        out: the run folder.
        config: :class:`gpnet.model.train.TrainConfig` (default: the original's recipe).
        model: a size preset (``default``, ``compact``, ``tiny``) or a ``GPNetConfig``.
        options: ``resume``, ``overwrite``, ``init`` (a checkpoint whose weights start the
            run), ``device``, ``threads``, ``progress``, ``on_epoch(row)``.
    Returns:
        The last epoch's metrics row (``dict``, as a row of ``out/metrics.csv``).
    Writes:
        ``out/config.json``, ``out/metrics.csv``, ``out/checkpoints/{last,best,epoch_NNNN}.pt``.
    """
    from gpnet.model.run import train as _train

    return _train(data, out, config, model, **options)


def predict(points=None, **options):
    """Ranked 6-DoF grasps from one view of one object (``gpnet predict``;
    :func:`gpnet.model.run.predict` over :func:`gpnet.model.inference.predict`).

    Args:
        points: ``(P, 3)`` object cloud, m, world frame (+Z up, table at z = 0); or one of the
            keywords ``depth`` (``(H, W)`` m, or a ``.npy``/uint16-mm ``.png`` file) with
            ``intrinsics`` ``(fx, fy, cx, cy)`` px and ``camera_pose`` ``(4, 4)`` world ←
            camera (OpenCV axes), ``cloud`` (a point-cloud file), ``object_dir`` (a prepared
            object, rendered now, or a ``gpnet render`` folder) or ``data`` + ``object_id``
            (a dataset's view ``view``).
        options: ``checkpoint`` (default the shipped one) or ``model``, ``config``
            (:class:`gpnet.model.inference.PredictConfig`), ``device``, ``camera_position``
            ``(3,)`` m world, ``view``, ``seed``, ``view_config``, ``timings`` (dict filled
            with stage seconds), ``out`` (``.h5``/``.txt`` grasp file to write).
    Returns:
        :class:`gpnet.grasp.Grasps`, best first: world frame, MIDPOINT centres (m),
        ``scores`` the grasp classifier's probabilities.
    """
    from gpnet.model.run import predict as _predict

    return _predict(points, **options)


def benchmark_planners(objects, config=None, **options):
    """Time every planner (GPNet, antipodal + Ferrari–Canny, random) on the same objects and
    views and score their grasps (``gpnet benchmark-planners``;
    :func:`gpnet.evaluate.run.benchmark_planners`).

    Args:
        objects: a folder of meshes ``<object_id>.obj``, used as they are.
        config: :class:`gpnet.evaluate.config.BenchmarkConfig` (planners, grasps asked per
            observation, root seed, rule settings).
        options: ``ground_truth`` (grasp file), ``observations`` (``.npz`` clouds; default:
            render ``views`` views per mesh), ``views``, ``checkpoint``, ``sim`` (True or a
            ``SimEvalConfig``), ``out`` (report folder), ``save_predictions``, ``overwrite``,
            ``progress(stage, done, total)``.
    Returns:
        :class:`gpnet.evaluate.benchmark.BenchmarkResult` (per planner: timings in seconds
        per observation, rule and simulated success@k %, coverage@k %; ``table()``).
    """
    from gpnet.evaluate.run import benchmark_planners as _benchmark

    return _benchmark(objects, config, **options)


def demo(out="gpnet-demo", **options):
    """The main job, offline: the shipped checkpoint on a held-out bundled object — prepare,
    stable pose, render one view, predict, simulate the best grasps, draw them
    (``gpnet demo``; :func:`gpnet.demo_run.demo`).

    Args:
        out: the demo folder (replaced; a failed run leaves nothing new).
        options: ``object_id`` (a bundled object's id), ``all_objects``, ``count`` (bundled
            objects written), ``checkpoint`` (default the shipped one), ``view``, ``seed``,
            ``view_config``, ``predict_config``, ``sim_grasps`` (0: no simulation),
            ``seed_protocol``, ``engine``, ``png``, ``device``, ``threads``, ``overwrite``,
            ``on_object(object_id, index, total)``.
    Returns:
        :class:`gpnet.demo_run.DemoResult`: ``objects`` (per object: ``grasps``, best first,
        world frame, m, MIDPOINT centres; ``simulated`` and their GPNet-protocol ``outcome``
        codes ``(n,)`` int64, 0 = success; ``points`` ``(P, 3)`` m world; ``success``
        success@10/30/50/100 %), ``outcome_names`` and ``files`` (the paths written).
    Writes:
        ``out/grasps.txt``, ``out/grasps.h5``, ``out/simulated.h5``, ``out/grasps.png``,
        ``out/<id>_cloud.npy``, ``out/summary.json``, ``out/sources/``, ``out/objects/``, ``out/scenes/``.
    """
    from gpnet.demo_run import demo as _demo

    return _demo(out, **options)
