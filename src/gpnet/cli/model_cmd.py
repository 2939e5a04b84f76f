"""``gpnet train`` and ``gpnet predict``: the Grasp Proposal Network's commands."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

_PRESETS = ("default", "compact", "tiny")


def _model_config(preset: str):
    from gpnet.errors import ConfigError
    from gpnet.model.network import GPNetConfig

    if preset not in _PRESETS:
        raise ConfigError(f"--model must be one of {', '.join(_PRESETS)}, got {preset!r}")
    return {"default": GPNetConfig, "compact": GPNetConfig.compact, "tiny": GPNetConfig.tiny}[preset]()


def _parse_floats(text: str, n: int, name: str) -> list[float]:
    from gpnet.errors import InputError

    try:
        values = [float(v) for v in text.replace(" ", ",").split(",") if v]
    except ValueError:
        values = []
    if len(values) != n:
        raise InputError(f"{name}: expected {n} comma-separated numbers, got {text!r}")
    return values


def _read_depth(path: Path):
    """A depth image ``(H, W)`` float64 in metres: ``.png`` (uint16 millimetres) or ``.npy`` (metres)."""
    import numpy as np

    from gpnet.errors import InputError

    if not path.is_file():
        raise InputError(f"--depth {path}: no such file")
    suffix = path.suffix.lower()
    if suffix not in (".png", ".npy"):
        raise InputError(f"--depth {path}: use a .png (uint16 mm) or .npy (float m) depth image")
    try:
        if suffix == ".png":
            from PIL import Image

            with Image.open(path) as picture:
                image = np.asarray(picture)
            if not np.issubdtype(image.dtype, np.integer):
                raise ValueError(f"pixels of type {image.dtype}")
            image = image.astype(np.float64) / 1000.0
        else:
            image = np.load(path, allow_pickle=False)
    except Exception as exc:  # PIL and numpy raise many types for a corrupt file
        raise InputError(f"--depth {path}: not a readable {suffix[1:].upper()} depth image "
                         f"({type(exc).__name__}{': ' + str(exc) if str(exc) else ''})") from None
    if image.ndim != 2 or not np.issubdtype(image.dtype, np.number) or np.issubdtype(image.dtype, np.complexfloating):
        raise InputError(f"--depth {path}: expected one (H, W) channel of numbers, got shape {image.shape} "
                         f"of {image.dtype}")
    return image.astype(np.float64)


def _read_pose(path: Path):
    import json

    import numpy as np

    from gpnet.errors import InputError

    try:
        pose = np.load(path, allow_pickle=False) if path.suffix == ".npy" else np.asarray(json.loads(path.read_text()), dtype=float)
        pose = np.asarray(pose, dtype=np.float64)
    except Exception as exc:
        raise InputError(f"--camera-pose {path}: unreadable ({type(exc).__name__})") from None
    if pose.shape != (4, 4) or not np.isfinite(pose).all():
        raise InputError(f"--camera-pose {path}: expected a finite 4x4 matrix, got shape {pose.shape}")
    return pose


def object_view_points(object_dir: Path, view: int, seed: int = 0, view_config=None):
    """``(P, 3)`` world-frame object cloud of view ``view`` of ``object_dir`` and the camera's
    position ``(3,)`` (m, world): a prepared object (rendered now,
    :func:`gpnet.render.run.render_view_cloud`) or a `gpnet render` folder (its
    ``views/NNN/``, object pixels by instance mask)."""
    from gpnet.errors import InputError
    from gpnet.objects.prepare import METADATA_FILE

    if not object_dir.is_dir():
        raise InputError(f"--object {object_dir}: no such folder")
    if (object_dir / METADATA_FILE).is_file():
        from gpnet.objects import load_prepared
        from gpnet.render.run import render_view_cloud

        observed = render_view_cloud(load_prepared(object_dir), view, seed, view_config)
        if len(observed.points) == 0:
            raise InputError(f"--object {object_dir}: view {view} sees no object points")
        return observed.points, observed.view.camera.position
    from gpnet.render.files import read_view
    from gpnet.render.pointcloud import object_points

    folder = object_dir / "views" / f"{view:03d}"
    if not folder.is_dir():
        if not (object_dir / "views").is_dir():
            raise InputError(f"--object {object_dir}: neither a prepared object (no {METADATA_FILE}) "
                             "nor a `gpnet render` folder (no views/)")
        n = len([p for p in (object_dir / "views").iterdir() if p.is_dir()])
        raise InputError(f"--object {object_dir}: no view folder views/{view:03d} (it has {n} views)")
    rendered = read_view(folder)
    return object_points(rendered), rendered.camera.position


def _split_object_ids(data: Path, split: str) -> list[str]:
    """Object ids of a dataset split (``all``: every object file)."""
    from gpnet.data.splits import read_splits
    from gpnet.errors import InputError

    if split == "all":
        return sorted(p.stem for p in (data / "objects").glob("*.h5"))
    if split not in ("train", "test"):
        raise InputError(f"--split must be train, test or all, got {split!r}")
    return read_splits(data)[split]


def dataset_view_points(data: Path, object_id: str, view: int):
    """``(P, 3)`` object cloud of view ``view`` of ``object_id`` in a gpnet dataset, exactly as
    training saw it (:meth:`gpnet.data.GraspViewDataset.observed_view`, no noise), and the
    view's camera position ``(3,)`` (m, world)."""
    from gpnet.data.reader import GraspViewDataset
    from gpnet.errors import InputError

    if not (data / "objects" / f"{object_id}.h5").is_file():
        raise InputError(f"--data {data}: no object {object_id!r} (no objects/{object_id}.h5)")
    dataset = GraspViewDataset(data, object_ids=[object_id])
    if not 0 <= view < len(dataset):
        raise InputError(f"--view {view}: object {object_id!r} has {len(dataset)} views (0..{len(dataset) - 1})")
    points, _, camera = dataset.observed_view(object_id, view)
    return points, camera.position


#: What a training run folder holds (gpnet.model.train): a folder of only these is a run.
RUN_ENTRIES = ("config.json", "metrics.csv", "checkpoints", "tensorboard")


def _run_folder(out: Path, overwrite: bool):
    """The run folder (:func:`gpnet.io.outputs.output_folder`): a run folder is resumed (or,
    without --resume, refused by the trainer); any other non-empty folder only with
    --overwrite; a run that fails before its first checkpoint leaves nothing.  Under
    torchrun only rank 0 manages it (the trainer writes from rank 0 alone)."""
    import contextlib
    import os

    from gpnet.io.outputs import check_output_folder, holds, made_of, output_folder

    own = made_of(*RUN_ENTRIES)
    if int(os.environ.get("RANK", "0") or 0) != 0:
        check_output_folder(out, overwrite=True)  # the kinds only: rank 0 decides the rest
        return contextlib.nullcontext(out)
    return output_folder(out, overwrite=overwrite, own=own, what="a training run", hint="pass --overwrite to replace it",
                         keep=holds("checkpoints/last.pt"))


def register(app: typer.Typer) -> None:
    """Add ``train`` and ``predict`` to ``app``."""

    @app.command("train")
    def train_cmd(
        data: str = typer.Option(..., "--data", help="A folder of .npz training views (gpnet.model.batch), a gpnet "
                                 "dataset folder, or synthetic:OBJECTS[:VIEWS[:SEED]] smoke data."),
        out: Path = typer.Option(..., "--out", help="Run folder (config.json, metrics.csv, checkpoints/)."),
        epochs: int = typer.Option(400, "--epochs", min=1, help="Total epochs (a resumed run continues to this)."),
        device: str = typer.Option("cpu", "--device", help="cpu, cuda or cuda:N."),
        seed: int = typer.Option(0, "--seed", min=0, help="Seed of initialisation, view order and sampling."),
        resume: bool = typer.Option(False, "--resume", help="Continue the run in --out from checkpoints/last.pt."),
        model: str = typer.Option("default", "--model", help="Network size: default (the original), compact, tiny. "
                                  "Ignored on --resume (the run's own config is used)."),
        lr: float = typer.Option(1e-4, "--lr", help="Adam learning rate."),
        weight_decay: float = typer.Option(1e-4, "--weight-decay", help="Adam weight decay."),
        proposals: int = typer.Option(4000, "--proposals", min=1, help="Proposals sampled per view and step."),
        grasps: int = typer.Option(2000, "--grasps", min=1, help="GT grasps sampled per view for the grasp classifier."),
        val_fraction: float = typer.Option(0.2, "--val-fraction", help="Share of objects held out for validation."),
        checkpoint_every: int = typer.Option(10, "--checkpoint-every", min=1, help="Keep epoch_NNNN.pt every N epochs."),
        threads: int = typer.Option(0, "--threads", min=0, help="torch CPU threads (0: torch's default)."),
        init: Optional[Path] = typer.Option(None, "--init", help="Start a new run from this checkpoint's weights "
                                            "(its model size is used; the optimiser starts fresh)."),
        offset_weight: float = typer.Option(1.0, "--offset-weight", min=0.0, help="Weight of the centre-offset loss."),
        decoded_grasps: int = typer.Option(0, "--decoded-grasps", min=0, help="Also train the grasp classifier on "
                                           "the network's own decoded grasps from this many positive proposals per "
                                           "view (0: the original's training)."),
        angle_weight: float = typer.Option(0.01, "--angle-weight", min=0.0, help="Weight of the cos-theta loss "
                                           "(the original's 0.01 learns the pitch only over long runs)."),
        overwrite: bool = typer.Option(False, "--overwrite", help="Start a new run in --out even when it holds a run "
                                       "or other files (they are replaced)."),
    ) -> None:
        """Train GPNet (Adam, one view per step) with per-epoch validation on held-out objects.

        Runs unchanged under `torchrun --nproc_per_node N` (DDP: gloo on CPU, NCCL on CUDA).
        """
        import torch

        from gpnet.errors import InputError
        from gpnet.model.train import TrainConfig, train

        if resume and overwrite:
            raise InputError("--resume continues the run in --out; --overwrite replaces it: give one of them")
        if threads:
            torch.set_num_threads(threads)
        config = TrainConfig(epochs=epochs, seed=seed, lr=lr, weight_decay=weight_decay, proposals_per_view=proposals,
                             grasps_per_view=grasps, val_fraction=val_fraction, checkpoint_every=checkpoint_every,
                             offset_weight=offset_weight, angle_weight=angle_weight,
                             decoded_grasps_per_view=decoded_grasps)
        model_config = None if resume or (init is not None and model == "default") else _model_config(model)
        with _run_folder(out, overwrite):
            row = train(data, out, config, model_config, resume=resume, device=device, progress=True, init=init)
        keys = ("epoch", "train_total", "val_total", "val_antipodal_accuracy", "val_grasp_accuracy")
        typer.echo("  ".join(f"{k}={row[k]:.4g}" if isinstance(row.get(k), float) else f"{k}={row.get(k)}"
                             for k in keys if k in row) + f"  -> {out}")

    @app.command("predict")
    def predict_cmd(
        out: Path = typer.Option(..., "--out", help="Grasp file: .h5 (gpnet grasp sets) or .txt (GPNet pose text)."),
        cloud: Optional[Path] = typer.Option(None, "--cloud", help="Point-cloud file (.npy, .npz, .ply, .txt/.xyz/.csv), "
                                             "world frame, m."),
        depth: Optional[Path] = typer.Option(None, "--depth", help="Depth image (.npy float m, or .png uint16 mm)."),
        intrinsics: Optional[str] = typer.Option(None, "--intrinsics", help="fx,fy,cx,cy in pixels (with --depth)."),
        camera_pose: Optional[Path] = typer.Option(None, "--camera-pose", help="4x4 world<-camera (OpenCV axes), .npy "
                                                   "or JSON (with --depth)."),
        object_dir: Optional[Path] = typer.Option(None, "--object", help="A prepared object folder (`gpnet objects "
                                                  "prepare`): view --view is rendered at its first stable pose; or a "
                                                  "rendered folder (`gpnet render`): its views/NNN/ is used."),
        data: Optional[Path] = typer.Option(None, "--data", help="A gpnet dataset folder: view --view of --object-id."),
        view: int = typer.Option(0, "--view", help="View index (of --object or of --object-id in --data)."),
        seed: int = typer.Option(0, "--seed", min=0, help="With a prepared --object: seed of the stable pose and cameras."),
        width: int = typer.Option(320, "--width", min=1, help="With a prepared --object: image width (px; the "
                                  "dataset factory's default)."),
        height: int = typer.Option(240, "--height", min=1, help="With a prepared --object: image height (px)."),
        checkpoint: Optional[Path] = typer.Option(None, "--checkpoint", help="Checkpoint (default: the shipped one)."),
        object_id: Optional[str] = typer.Option(None, "--object-id", help="With --data: the object to predict for; "
                                                "otherwise the id written with the grasps (default: input name)."),
        split: Optional[str] = typer.Option(None, "--split", help="With --data instead of --object-id: predict view "
                                            "--view of every object of this split (train, test or all) into one file."),
        nms: bool = typer.Option(True, "--nms/--no-nms", help="Non-maximum suppression (0.04 m and 60 degrees)."),
        collision: bool = typer.Option(True, "--collision-check/--no-collision-check",
                                       help="Drop grasps whose open gripper, swept over --approach, hits the table "
                                       "or the observed cloud."),
        approach: float = typer.Option(0.05, "--approach", min=0.0, help="Approach length (m) the collision check "
                                       "sweeps along -Z."),
        score_threshold: float = typer.Option(0.2, "--score-threshold", min=0.0, max=1.0, help="Keep grasps whose "
                                              "grasp-classifier score is at least this."),
        friction_cone: float = typer.Option(30.0, "--friction-cone", min=0.0, max=180.0, help="Drop grasps whose "
                                            "closing axis is farther than this (degrees) from the contact's inward "
                                            "normal (0: off)."),
        pitch_samples: int = typer.Option(0, "--pitch-samples", min=0, max=64, help="Also score this many pitches "
                                          "(bin centres of cos) per decoded contact pair; the classifier ranks them (0: "
                                          "the regressed pitch only)."),
        max_occluded: float = typer.Option(0.2, "--max-occluded", min=0.0, max=1.0, help="Drop grasps with more "
                                           "than this share of a finger pad or the palm in the view's shadow (1: "
                                           "off; needs the camera: known for --depth, --object and --data, "
                                           "--camera-position for --cloud)."),
        camera_position: Optional[str] = typer.Option(None, "--camera-position", help="x,y,z of the camera (m, "
                                                      "world) that took --cloud."),
        max_grasps: int = typer.Option(0, "--max-grasps", min=0, help="Keep the best N (0: all)."),
        device: str = typer.Option("cpu", "--device", help="cpu, cuda or cuda:N."),
        threads: int = typer.Option(0, "--threads", min=0, help="torch CPU threads (0: torch's default; 1 is "
                                    "fastest on a machine busy with other jobs)."),
    ) -> None:
        """Predict ranked grasps for one view and write them (best first)."""
        import torch

        if threads:
            torch.set_num_threads(threads)

        from gpnet.errors import InputError
        from gpnet.grasp import write_grasp_sets
        from gpnet.model.inference import PredictConfig, load_model, predict
        from gpnet.render import ViewConfig

        given = [n for n, v in (("--cloud", cloud), ("--depth", depth), ("--object", object_dir), ("--data", data))
                 if v is not None]
        if len(given) != 1:
            raise InputError(f"pass exactly one of --cloud, --depth, --object, --data (got {', '.join(given) or 'none'})")
        if out.suffix.lower() not in (".h5", ".hdf5", ".txt"):
            raise InputError(f"--out {out}: use a .h5 or .txt file name")

        if view < 0:
            raise InputError(f"--view must be >= 0, got {view}")
        if camera_position is not None and cloud is None:
            raise InputError("--camera-position is for --cloud only (the other inputs know their camera)")
        config = PredictConfig(nms=nms, max_grasps=max_grasps, collision_check=collision, approach_distance=approach,
                               friction_cone_deg=friction_cone, score_threshold=score_threshold,
                               pitch_samples=pitch_samples, max_occluded=max_occluded)
        from gpnet.io.outputs import check_output_file

        check_output_file(out)  # after every setting is checked, before any work
        if cloud is not None:
            camera = _parse_floats(camera_position, 3, "--camera-position") if camera_position else None
            grasps = predict(cloud=cloud, checkpoint=checkpoint, config=config, device=device, camera_position=camera)
            name = cloud.stem
        elif depth is not None:
            if intrinsics is None or camera_pose is None:
                raise InputError("--depth needs --intrinsics and --camera-pose")
            image = _read_depth(depth)
            grasps = predict(depth=image, intrinsics=_parse_floats(intrinsics, 4, "--intrinsics"),
                             camera_pose=_read_pose(camera_pose), checkpoint=checkpoint, config=config, device=device)
            name = depth.stem
        else:
            load_model(checkpoint, device)  # a missing checkpoint fails before any rendering
            if data is not None and split is not None:
                if object_id is not None:
                    raise InputError("--data takes either --object-id or --split, not both")
                ids = _split_object_ids(data, split)
                sets = {}
                for i in ids:
                    points, camera = dataset_view_points(data, i, view)
                    sets[i] = predict(points, checkpoint=checkpoint, config=config, device=device,
                                      camera_position=camera)
                write_grasp_sets(out, sets)
                typer.echo(f"{len(sets)} objects, {sum(len(g) for g in sets.values())} grasps -> {out}")
                return
            if data is not None:
                if object_id is None:
                    raise InputError("--data needs --object-id ID (or --split)")
                points, camera = dataset_view_points(data, object_id, view)
                name = object_id
            else:
                points, camera = object_view_points(object_dir, view, seed, ViewConfig(width=width, height=height))
                name = object_dir.name
            grasps = predict(points, checkpoint=checkpoint, config=config, device=device, camera_position=camera)
        write_grasp_sets(out, {object_id or name: grasps})
        best = f", best score {grasps.scores[0]:.3f}" if len(grasps) else ""
        typer.echo(f"{len(grasps)} grasps{best} -> {out}")
