"""``gpnet.demo(...)``: the shipped checkpoint on a held-out bundled object, end to end,
offline (``gpnet demo``).

1. writes the bundled objects (:func:`gpnet.objects.bundled.bundled_objects`, seed 0: held
   out from the shipped checkpoint's training objects, which use seed 1) to
   ``OUT/sources/`` and prepares the chosen one(s) into ``OUT/objects/<id>/``;
2. puts each at its first stable pose, recentred on the workspace
   (:func:`gpnet.render.run.table_scene_pose`), writes the posed collision parts as
   ``OUT/scenes/<id>.obj`` (the mesh GPNet's simulator and ``gpnet.evaluate(objects=...)``
   take as they are) and renders view ``view`` (:func:`gpnet.render.run.render_view_cloud`);
3. predicts ranked grasps (``OUT/grasps.txt``, GPNet text; ``OUT/grasps.h5``, grasp sets);
4. simulates the best ``sim_grasps`` of them under the GPNet protocol (and the seed
   protocol with ``seed_protocol``): ``OUT/simulated.h5`` holds them with their
   ``outcome`` (for ``gpnet view --colour-by outcome``);
5. draws ``OUT/grasps.png`` (``OUT/<id>.png`` each with several objects): markers coloured
   by outcome on the mesh and on the observed cloud (saved as ``OUT/<id>_cloud.npy``);
   ``OUT/summary.json`` holds the numbers (simulated success@10/30/50/100 %, top-k sets
   by the original GPNet simulator's rule, :mod:`gpnet.evaluate.topk`).
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from gpnet.errors import InputError
from gpnet.io.outputs import OVERWRITE_HINT
from gpnet.sim.engines import DEFAULT_ENGINE

TOP_K = (10, 30, 50, 100)
#: Bundled objects written by default: one of each synthetic category.
DEFAULT_COUNT = 7
DEFAULT_OBJECT = "mug-s0-000"
#: Best-ranked grasps simulated per object by default.
DEFAULT_SIM_GRASPS = 100
#: The image size of the rendered view: the dataset factory's (``GenerateConfig.views``).
VIEW_WIDTH, VIEW_HEIGHT = 320, 240
#: What a demo folder holds (module docstring): such a folder is replaced by the next demo.
DEMO_ENTRIES = ("sources", "objects", "scenes", "grasps.txt", "grasps.h5", "simulated.h5", "*.png", "*_cloud.npy",
                "summary.json")


def check_demo_output(out: str | os.PathLike, overwrite: bool = False, hint: str = OVERWRITE_HINT) -> None:
    """A demo folder is replaced; any other non-empty folder only with ``overwrite`` (checked
    up front, nothing written)."""
    from gpnet.io.outputs import check_output_folder, made_of

    check_output_folder(out, overwrite=overwrite, own=made_of(*DEMO_ENTRIES), what="a demo folder", hint=hint)


@dataclasses.dataclass(frozen=True, eq=False)
class DemoObject:
    """One object through the demo.

    Attributes:
        object_id: the bundled object's id.
        grasps: :class:`gpnet.grasp.Grasps`, every prediction, best first: world frame of the
            scene (m, +Z up, table at z = 0), MIDPOINT centres, ``scores`` the classifier's.
        simulated: the first ``sim_grasps`` of ``grasps`` (the ones simulated).
        outcome: ``(len(simulated),)`` int64 GPNet-protocol outcome codes (0: success; names
            in :attr:`DemoResult.outcome_names`).
        seed_outcome: the same under the seed protocol, or None.
        points: ``(P, 3)`` float64 observed object cloud (m, world).
        pose: ``(4, 4)`` world ← object scene pose; camera_position: ``(3,)`` m, world.
        row: the object's numbers as in ``summary.json`` (``n_grasps``, ``predict_s``,
            ``gpnet_success`` (percent per k), ``seed_success``, ...).
        mesh: ``(vertices (V, 3) world, faces (F, 3))`` of the posed object.
    """

    object_id: str
    grasps: Any
    simulated: Any
    outcome: np.ndarray
    seed_outcome: np.ndarray | None
    points: np.ndarray
    pose: np.ndarray
    camera_position: np.ndarray
    row: dict
    mesh: tuple

    @property
    def success(self) -> list[float] | None:
        """Simulated success@10/30/50/100 % (GPNet protocol), or None when nothing was simulated."""
        return self.row.get("gpnet_success")


@dataclasses.dataclass(frozen=True, eq=False)
class DemoResult:
    """What :func:`demo` did and wrote.

    Attributes:
        out: the demo folder.
        objects: one :class:`DemoObject` per object run.
        top_k: the success@k levels (percent).
        outcome_names: ``{code: name}`` of the GPNet protocol's outcomes.
        files: ``{name: path}`` of what was written: ``grasps_txt``, ``grasps_h5``,
            ``summary``, ``simulated`` (when grasps were simulated), ``png:<id>`` and
            ``cloud:<id>`` per object.
    """

    out: Path
    objects: tuple
    top_k: tuple
    outcome_names: dict
    files: dict

    @property
    def rows(self) -> list[dict]:
        """Per-object numbers, as in ``summary.json``."""
        return [o.row for o in self.objects]


def demo_object(object_id: str, sources: Path, out: Path, *, checkpoint, view: int, seed: int, view_config,
                predict_config, sim_grasps: int, seed_protocol: bool, device: str = "cpu",
                engine: str = DEFAULT_ENGINE) -> DemoObject:
    """One object through the demo (module docstring, steps 1-4), writing its prepared
    object and posed scene mesh under ``out``."""
    from gpnet.evaluate.rule import rank_predictions
    from gpnet.evaluate.simulation import ProtocolSimulator, mesh_targets
    from gpnet.evaluate.topk import SIM_TOP_K_RULE, success_at_k
    from gpnet.model.inference import predict
    from gpnet.objects import prepare_object
    from gpnet.objects.urdf import write_posed_parts
    from gpnet.render.run import render_view_cloud, table_scene_pose

    prepared = prepare_object(sources / f"{object_id}.obj", out / "objects", object_id=object_id)
    pose = table_scene_pose(prepared, seed)
    scene_mesh = write_posed_parts(prepared.collision_parts, pose, out / "scenes" / f"{object_id}.obj")
    observed = render_view_cloud(prepared, view, seed, view_config, pose=pose)
    if len(observed.points) == 0:
        raise InputError(f"{object_id}: view {view} sees no object points")
    timings: dict = {}
    start = time.perf_counter()
    grasps = rank_predictions(predict(observed.points, checkpoint=checkpoint, config=predict_config,
                                      device=device, timings=timings,
                                      camera_position=observed.view.camera.position))
    seconds = time.perf_counter() - start
    simulated = grasps[:sim_grasps]
    row = {"object_id": object_id, "n_points": int(len(observed.points)), "n_grasps": int(len(grasps)),
           "predict_s": seconds, "stage_s": {k: float(v) for k, v in timings.items() if not k.startswith("num_")},
           "n_simulated": int(len(simulated)), "scene_pose": pose.tolist(), "scene_mesh": str(scene_mesh),
           "camera_position": np.asarray(observed.view.camera.position).tolist()}
    outcome, seed_outcome = np.zeros(0, np.int64), None
    if len(simulated):
        start = time.perf_counter()
        simulator = ProtocolSimulator(mesh_targets(out / "scenes"), "gpnet")
        outcome = np.asarray(simulator.simulate(object_id, simulated), np.int64)
        row["gpnet_sim_s"] = time.perf_counter() - start
        row["gpnet_success"] = success_at_k(outcome == simulator.success_code, TOP_K, SIM_TOP_K_RULE).tolist()
        if seed_protocol:
            from gpnet.sim import SimTarget

            start = time.perf_counter()
            simulator = ProtocolSimulator(lambda _id: SimTarget.scene(prepared, pose, object_id), "seed", engine=engine,
                                          seed=seed)
            seed_outcome = np.asarray(simulator.simulate(object_id, simulated), np.int64)
            row["seed_sim_s"] = time.perf_counter() - start
            row["seed_success"] = success_at_k(seed_outcome == simulator.success_code, TOP_K, SIM_TOP_K_RULE).tolist()
    mesh = (np.asarray(prepared.mesh.vertices) @ pose[:3, :3].T + pose[:3, 3], np.asarray(prepared.mesh.faces))
    return DemoObject(object_id=object_id, grasps=grasps, simulated=simulated, outcome=outcome,
                      seed_outcome=seed_outcome, points=observed.points, pose=pose,
                      camera_position=np.asarray(observed.view.camera.position, dtype=np.float64), row=row, mesh=mesh)


def demo(out: str | os.PathLike = "gpnet-demo", *, object_id: str = DEFAULT_OBJECT, all_objects: bool = False,
         count: int = DEFAULT_COUNT, checkpoint: str | os.PathLike | None = None, view: int = 0, seed: int = 0,
         view_config=None, predict_config=None, sim_grasps: int = DEFAULT_SIM_GRASPS, seed_protocol: bool = False,
         engine: str = DEFAULT_ENGINE, png: bool = True, device: str = "cpu", threads: int = 0,
         overwrite: bool = False, on_object: Callable[[str, int, int], None] | None = None) -> DemoResult:
    """Run the shipped checkpoint on a held-out bundled object (no download): prepare, render,
    predict, simulate the best grasps, draw them (module docstring).

    Args:
        out: the demo folder; it is replaced (an earlier demo folder there is moved aside and
            deleted once the new one is complete, put back if the run fails); a run that fails
            leaves nothing new behind.
        object_id: the bundled object to run (one of the first ``count``).
        all_objects: run every one of the ``count`` bundled objects instead.
        count: bundled objects written (categories cycle: box, cylinder, can, bottle, bowl,
            mug, glass, box, ...).
        checkpoint: checkpoint file (default: the shipped one).
        view: index of the rendered view; seed: seeds the stable pose and the cameras.
        view_config: :class:`gpnet.render.ViewConfig` (default 320 x 240, the dataset
            factory's image size).
        predict_config: :class:`gpnet.model.inference.PredictConfig` (default: its defaults).
        sim_grasps: best-ranked grasps simulated per object (0: no simulation).
        seed_protocol: also simulate them under the seed's protocol, with ``engine``
            (the GPNet protocol always runs the PyBullet replica).
        png: draw the picture(s); device: ``cpu``, ``cuda`` or ``cuda:N``; threads: torch
            CPU threads (0: torch's default).
        overwrite: replace a non-empty folder at ``out`` that is not a demo folder.
        on_object: called as ``on_object(object_id, index, total)`` before each object.
    Returns:
        :class:`DemoResult`: per object the predicted grasps, the simulated ones and their
        outcomes, the observed cloud and the numbers; and the paths written.
    """
    from gpnet.evaluate.inputs import outcome_names_attrs
    from gpnet.grasp import write_grasp_sets
    from gpnet.io import write_json
    from gpnet.io.outputs import made_of, output_folder
    from gpnet.model.inference import PredictConfig, load_model
    from gpnet.objects.bundled import bundled_objects, bundled_plan
    from gpnet.objects.run import check_object_count
    from gpnet.objects.synth import synth_object_id
    from gpnet.render import ViewConfig
    from gpnet.render.views import MAX_VIEWS
    from gpnet.sim import check_choice, protocol_spec

    if isinstance(view, bool) or not isinstance(view, (int, np.integer)) or not 0 <= view < MAX_VIEWS:
        raise InputError(f"demo: view must be in 0..{MAX_VIEWS - 1}, got {view!r}")
    if isinstance(sim_grasps, bool) or not isinstance(sim_grasps, (int, np.integer)) or sim_grasps < 0:
        raise InputError(f"demo: sim_grasps must be an integer >= 0, got {sim_grasps!r}")
    check_choice(engine, "seed")
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 0:
        raise InputError(f"demo: threads must be an integer >= 0 (0: torch's default), got {threads!r}")
    if threads:
        import torch

        torch.set_num_threads(threads)
    check_object_count(count)
    available = [synth_object_id(category, 0, index) for category, index in bundled_plan(count)]
    ids = available if all_objects else [object_id]
    if not all_objects and object_id not in available:
        raise InputError(f"demo: object {object_id!r} is not among the {count} bundled objects "
                         f"({', '.join(available[:8])}{', ...' if count > 8 else ''}); ask for more objects (count)?")
    load_model(checkpoint, device)  # a missing checkpoint fails before any work
    view_config = view_config if view_config is not None else ViewConfig(width=VIEW_WIDTH, height=VIEW_HEIGHT)
    predict_config = predict_config if predict_config is not None else PredictConfig()
    out = Path(out)
    names = dict(protocol_spec("gpnet").names)
    files: dict[str, Path] = {}
    with output_folder(out, overwrite=overwrite, own=made_of(*DEMO_ENTRIES), what="a demo folder",
                       hint=OVERWRITE_HINT, replace=True):
        sources = bundled_objects(out / "sources", count=count, seed=0)
        results = []
        for index, oid in enumerate(ids):
            if on_object is not None:
                on_object(oid, index, len(ids))
            results.append(demo_object(oid, sources, out, checkpoint=checkpoint, view=view, seed=seed,
                                       view_config=view_config, predict_config=predict_config, sim_grasps=sim_grasps,
                                       seed_protocol=seed_protocol, device=device, engine=engine))
        grasps = {r.object_id: r.grasps for r in results}
        files["grasps_txt"], files["grasps_h5"] = out / "grasps.txt", out / "grasps.h5"
        write_grasp_sets(files["grasps_txt"], grasps)
        write_grasp_sets(files["grasps_h5"], grasps)
        simulated = [r for r in results if len(r.simulated)]
        if simulated:
            files["simulated"] = out / "simulated.h5"
            write_grasp_sets(files["simulated"], {r.object_id: r.simulated for r in simulated},
                             {r.object_id: {"outcome": r.outcome} for r in simulated}, attrs=outcome_names_attrs(names))
        for r in results:
            files[f"cloud:{r.object_id}"] = out / f"{r.object_id}_cloud.npy"
            np.save(files[f"cloud:{r.object_id}"], r.points)
            if png:
                from gpnet.viz.markers import outcome_colours, outcome_legend, score_colours
                from gpnet.viz.render_png import render_grasps_png

                if len(r.simulated):
                    shown, colours, how = r.simulated, outcome_colours(r.outcome), "simulated outcome"
                    legend = outcome_legend(r.outcome, names)
                else:
                    shown, colours, how = r.grasps, score_colours(r.grasps.scores), "score"
                    legend = None
                picture = out / ("grasps.png" if len(results) == 1 else f"{r.object_id}.png")
                render_grasps_png(picture, shown, colours, mesh=r.mesh, points=r.points,
                                  title=f"{r.object_id}: best {min(len(shown), 50)} grasps, coloured by {how}",
                                  legend=legend)
                r.row["png"] = str(picture)
                files[f"png:{r.object_id}"] = picture
        files["summary"] = out / "summary.json"
        write_json(files["summary"], {"checkpoint": str(checkpoint) if checkpoint else "shipped", "view": view,
                                      "seed": seed, "top_k_percent": list(TOP_K), "objects": [r.row for r in results]})
    return DemoResult(out=out, objects=tuple(results), top_k=TOP_K, outcome_names=names, files=files)
