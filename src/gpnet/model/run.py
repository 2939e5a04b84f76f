"""The network's library calls: ``gpnet.train(...)`` (``gpnet train``) and
``gpnet.predict(...)`` (``gpnet predict``), each a thin layer over
:func:`gpnet.model.train.train` and :func:`gpnet.model.inference.predict` that adds what the
commands add: the run folder's output rule, model size presets, and inputs given as files
or folders (:mod:`gpnet.model.inputs`) with the predictions written to a grasp file.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np

from gpnet.errors import ConfigError, InputError
from gpnet.io.outputs import OVERWRITE_HINT

#: Network sizes: ``default`` (the original), ``compact`` (the shipped checkpoint's), ``tiny``.
MODEL_PRESETS = ("default", "compact", "tiny")
#: The ``model`` of :func:`train` that trains the 6-DOF-GraspNet-style baseline instead of
#: GPNet (:mod:`gpnet.model.graspnet6dof`).
GRASPNET6DOF = "graspnet6dof"
#: What a training run folder holds (:mod:`gpnet.model.train`): a folder of only these is a run.
RUN_ENTRIES = ("config.json", "metrics.csv", "checkpoints", "tensorboard")
#: The image size a prepared object is rendered at for prediction: the dataset factory's
#: views (``GenerateConfig.views``), which the shipped checkpoint was trained on.
VIEW_WIDTH, VIEW_HEIGHT = 320, 240
#: Grasp file suffixes predictions are written to (``.h5`` grasp sets, ``.txt`` GPNet text).
PREDICTION_SUFFIXES = (".h5", ".hdf5", ".txt")


def model_config(preset: str):
    """The :class:`gpnet.model.network.GPNetConfig` of a size preset (:data:`MODEL_PRESETS`)."""
    from gpnet.model.network import GPNetConfig

    if preset not in MODEL_PRESETS:
        raise ConfigError(f"model must be one of {', '.join(MODEL_PRESETS)}, got {preset!r}")
    return {"default": GPNetConfig, "compact": GPNetConfig.compact, "tiny": GPNetConfig.tiny}[preset]()


def _set_threads(threads: int) -> None:
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 0:
        raise ConfigError(f"threads must be an integer >= 0 (0: torch's default), got {threads!r}")
    if threads:
        import torch

        torch.set_num_threads(threads)


def check_run_output(out: str | os.PathLike, overwrite: bool = False, hint: str = OVERWRITE_HINT) -> None:
    """The output rule for a run folder, checked up front (nothing written): a run folder is
    resumed (or refused by the trainer without ``resume``), any other non-empty folder only
    with ``overwrite``.  Under torchrun only rank 0 decides (the others check the kinds only)."""
    from gpnet.io.outputs import check_output_folder, made_of

    if int(os.environ.get("RANK", "0") or 0) != 0:
        check_output_folder(out, overwrite=True)
        return
    check_output_folder(out, overwrite=overwrite, own=made_of(*RUN_ENTRIES), what="a training run", hint=hint)


def run_folder(out: str | os.PathLike, overwrite: bool = False):
    """The run folder (:func:`gpnet.io.outputs.output_folder`): a run folder is resumed (or,
    without ``resume``, refused by the trainer); any other non-empty folder only with
    ``overwrite``; a run that fails before its first checkpoint leaves nothing.  Under
    torchrun only rank 0 manages it (the trainer writes from rank 0 alone)."""
    from gpnet.io.outputs import check_output_folder, holds, made_of, output_folder

    if int(os.environ.get("RANK", "0") or 0) != 0:
        check_output_folder(out, overwrite=True)  # the kinds only: rank 0 decides the rest
        return contextlib.nullcontext(Path(out))
    return output_folder(out, overwrite=overwrite, own=made_of(*RUN_ENTRIES), what="a training run", hint=OVERWRITE_HINT,
                         keep=holds("checkpoints/last.pt"))


def run_model_kind(out: str | os.PathLike) -> str | None:
    """The ``model_kind`` of the training run in ``out`` (``gpnet`` or ``graspnet6dof``, from
    its ``config.json``; a GPNet run predates the field), or None when ``out`` holds no run."""
    import json

    path = Path(out) / "config.json"
    if not path.is_file():
        return None
    try:
        saved = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return str(saved.get("model_kind", "gpnet")) if isinstance(saved, dict) else None


def train(data, out: str | os.PathLike, config=None, model=None, *, resume: bool = False, overwrite: bool = False,
          init: str | os.PathLike | None = None, device: str = "cpu", threads: int = 0, progress: bool = False,
          on_epoch: Callable[[dict], None] | None = None) -> dict[str, Any]:
    """Train GPNet (Adam, one view per step) with per-epoch validation on held-out objects,
    or, with ``model="graspnet6dof"``, the 6-DOF-GraspNet-style baseline
    (:func:`gpnet.model.graspnet6dof.train.train`).

    Args:
        data: a gpnet dataset folder, a folder of ``.npz`` training views
            (:mod:`gpnet.model.batch`), ``"synthetic:OBJECTS[:VIEWS[:SEED]]"`` smoke data, or
            a sequence of views.
        out: the run folder.
        config: :class:`gpnet.model.train.TrainConfig` (default: its defaults, the
            original's recipe); for graspnet6dof a
            :class:`gpnet.model.graspnet6dof.train.GraspNet6DofTrainConfig`.
        model: a size preset (:data:`MODEL_PRESETS`) or a :class:`gpnet.model.network.GPNetConfig`;
            None: the run's own config on ``resume``, the checkpoint's with ``init``, else
            ``default``.  ``"graspnet6dof"`` (:data:`GRASPNET6DOF`) or a
            :class:`gpnet.model.graspnet6dof.network.GraspNet6DofConfig`: train that baseline
            (a run in ``out`` of that kind is resumed as one whatever ``model`` says).
        resume: continue the run in ``out`` from ``out/checkpoints/last.pt``.
        overwrite: start a new run in ``out`` even when it holds a run or other files
            (they are replaced); not with ``resume``.
        init: start a new run from this checkpoint's weights (its model size unless
            ``model`` is given; the optimiser starts fresh).
        device: ``cpu``, ``cuda`` or ``cuda:N``; threads: torch CPU threads (0: torch's default).
        progress: show a progress bar; on_epoch: called with each epoch's metrics row.
    Returns:
        The last epoch's metrics row (``dict``: ``epoch``, ``train_total``, ``val_total``,
        ``val_antipodal_accuracy``, ``val_grasp_accuracy``, ... as in ``metrics.csv``).
    Writes:
        ``out/config.json``, ``out/metrics.csv``, ``out/checkpoints/{last,best,epoch_NNNN}.pt``
        (and ``out/tensorboard/`` with tensorboard), see :mod:`gpnet.model.train`.  Runs
        unchanged under ``torchrun --nproc_per_node N`` (DDP; rank 0 writes).
    """
    from gpnet.model.network import GPNetConfig
    from gpnet.model.train import train as train_model

    if resume and overwrite:
        raise ConfigError("resume continues the run in out; overwrite replaces it: give one of them")
    _set_threads(threads)
    if model == GRASPNET6DOF or type(model).__name__ == "GraspNet6DofConfig" or \
            (resume and run_model_kind(out) == GRASPNET6DOF):
        from gpnet.model.graspnet6dof.network import GraspNet6DofConfig
        from gpnet.model.graspnet6dof.train import train as train_graspnet6dof

        model_cfg = model if isinstance(model, GraspNet6DofConfig) and not resume else None
        with run_folder(out, overwrite):
            return train_graspnet6dof(data, out, config, model_cfg, resume=resume, device=device, progress=progress,
                                      on_epoch=on_epoch, init=init)
    if isinstance(model, str):
        model_cfg = model_config(model)
    elif model is None or isinstance(model, GPNetConfig):
        model_cfg = model
    else:
        raise ConfigError(f"model must be a preset name or a GPNetConfig, got {type(model).__name__}")
    if model_cfg is None and not resume and init is None:
        model_cfg = GPNetConfig()
    if resume:
        model_cfg = None  # the run's own config is used
    with run_folder(out, overwrite):
        return train_model(data, out, config, model_cfg, resume=resume, device=device, progress=progress,
                           on_epoch=on_epoch, init=init)


def check_prediction_output(out: str | os.PathLike) -> None:
    """A grasp file (``.h5``/``.txt``) can be written at ``out`` (nothing written)."""
    from gpnet.io.outputs import check_output_file

    if Path(out).suffix.lower() not in PREDICTION_SUFFIXES:
        raise InputError(f"{out}: use a .h5 or .txt file name for predictions")
    check_output_file(out)


def _is_path(value) -> bool:
    return isinstance(value, (str, os.PathLike))


def predict(points=None, *, depth=None, intrinsics=None, camera_pose=None, cloud=None, object_dir=None, data=None,
            object_id: str | None = None, view: int = 0, seed: int = 0, view_config=None, checkpoint=None, model=None,
            config=None, device: str = "cpu", camera_position=None, timings: dict | None = None,
            out: str | os.PathLike | None = None, **options):
    """Ranked 6-DoF grasps from one view of one object (method §3; see :mod:`gpnet.model.inference`).

    Give exactly one input:

    * ``points``: ``(P, 3)`` object cloud, m, world frame (+Z up, table at z = 0);
    * ``depth``: a metric depth image ``(H, W)`` (m; or a ``.npy`` / uint16-mm ``.png``
      file) with ``intrinsics`` ``(fx, fy, cx, cy)`` in pixels and ``camera_pose``
      ``(4, 4)`` world ← camera, OpenCV axes (or a ``.npy``/JSON file);
    * ``cloud``: a point-cloud file (``.npy``, ``.npz`` with ``points``, ``.ply``,
      ``.txt``/``.xyz``/``.csv``), world frame, m;
    * ``object_dir``: a prepared object (view ``view`` rendered now at its first stable pose
      seeded by ``seed``, ``view_config`` default 320 x 240) or a ``gpnet render`` folder
      (its ``views/NNN/``);
    * ``data`` with ``object_id``: view ``view`` of that object in a gpnet dataset, as
      training saw it.

    Args:
        checkpoint: checkpoint file (default: the shipped one), or pass a loaded ``model``.
        config: :class:`gpnet.model.inference.PredictConfig` (thresholds, filters, NMS).
        device: ``cpu``, ``cuda`` or ``cuda:N``.
        camera_position: ``(3,)`` (m, world) of the camera that took ``points`` or
            ``cloud``, for the occlusion check (the other inputs know their camera).
        timings: filled with each stage's seconds and some counts when given.
        out: grasp file to write (``.h5`` grasp sets or ``.txt`` GPNet pose text, under
            ``object_id`` or the input's name); None: write nothing.
        options: further keywords of :func:`gpnet.model.inference.predict`.
    Returns:
        :class:`gpnet.grasp.Grasps`, best first: world frame, MIDPOINT centres (m),
        ``scores`` the grasp classifier's probabilities.
    """
    from gpnet.model.inference import load_model, predict as predict_cloud

    given = [n for n, v in (("points", points), ("depth", depth), ("cloud", cloud), ("object_dir", object_dir),
                            ("data", data)) if v is not None]
    if len(given) != 1:
        raise InputError(f"predict: pass exactly one of points, depth, cloud, object_dir or data "
                         f"(got {', '.join(given) or 'none'})")
    if isinstance(view, bool) or not isinstance(view, (int, np.integer)) or view < 0:
        raise InputError(f"predict: view must be an integer >= 0, got {view!r}")
    if camera_position is not None and points is None and cloud is None:
        raise InputError("predict: camera_position is for points or cloud only (the other inputs know their camera)")
    if data is not None and object_id is None:
        raise InputError("predict: data needs object_id (predict_split predicts a whole split)")
    if out is not None:
        check_prediction_output(out)  # after every setting is checked, before any work
    if model is None:
        model = load_model(checkpoint, device)  # a missing checkpoint fails before any rendering
    name = object_id
    kwargs = dict(model=model, config=config, device=device, timings=timings, **options)
    if points is not None or cloud is not None:
        grasps = predict_cloud(points, cloud=cloud, camera_position=camera_position, **kwargs)
        name = name or (Path(cloud).stem if cloud is not None else "object")
    elif depth is not None:
        if intrinsics is None or camera_pose is None:
            raise InputError("predict: depth needs intrinsics and camera_pose")
        from gpnet.model.inputs import read_camera_pose, read_depth_image

        image = read_depth_image(depth) if _is_path(depth) else depth
        pose = read_camera_pose(camera_pose) if _is_path(camera_pose) else camera_pose
        grasps = predict_cloud(depth=image, intrinsics=intrinsics, camera_pose=pose, **kwargs)
        name = name or (Path(depth).stem if _is_path(depth) else "object")
    else:
        from gpnet.model.inputs import dataset_view_points, object_view_points

        if data is not None:
            observed, camera = dataset_view_points(data, object_id, view)
        else:
            if view_config is None:
                from gpnet.render import ViewConfig

                view_config = ViewConfig(width=VIEW_WIDTH, height=VIEW_HEIGHT)
            observed, camera = object_view_points(object_dir, view, seed, view_config)
            name = name or Path(object_dir).name
        grasps = predict_cloud(observed, camera_position=camera, **kwargs)
    if out is not None:
        from gpnet.grasp import write_grasp_sets

        write_grasp_sets(out, {name: grasps})
    return grasps


def predict_split(data: str | os.PathLike, split: str = "test", view: int = 0, *, checkpoint=None, model=None,
                  config=None, device: str = "cpu", out: str | os.PathLike | None = None) -> dict:
    """Predict view ``view`` of every object of a dataset split (``train``, ``test`` or ``all``).

    Returns ``{object_id: gpnet.grasp.Grasps}`` (as :func:`predict`, best first) and writes
    them to ``out`` (one grasp-set file, ``.h5`` or ``.txt``) when given.
    """
    from gpnet.model.inference import load_model, predict as predict_cloud
    from gpnet.model.inputs import dataset_view_points, split_object_ids

    if isinstance(view, bool) or not isinstance(view, (int, np.integer)) or view < 0:
        raise InputError(f"predict_split: view must be an integer >= 0, got {view!r}")
    if out is not None:
        check_prediction_output(out)
    model = model if model is not None else load_model(checkpoint, device)
    sets = {}
    for object_id in split_object_ids(data, split):
        points, camera = dataset_view_points(data, object_id, view)
        sets[object_id] = predict_cloud(points, model=model, config=config, device=device, camera_position=camera)
    if out is not None:
        from gpnet.grasp import write_grasp_sets

        write_grasp_sets(out, sets)
    return sets
