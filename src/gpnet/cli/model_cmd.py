"""``gpnet train`` and ``gpnet predict``: the Grasp Proposal Network's commands.

The library calls are :func:`gpnet.train` (:func:`gpnet.model.run.train`) and
:func:`gpnet.predict` (:func:`gpnet.model.run.predict`, :func:`gpnet.model.run.predict_split`
for ``--split``); the defaults below are theirs and their configs' (``TrainConfig``,
``PredictConfig``; importing them here would load torch on every command, so
``tests/test_api.py`` checks that the two agree).
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from gpnet.cli.common import OVERWRITE_HINT, UsageError
from gpnet.data.labels import LabelConfig

#: :data:`gpnet.model.run.MODEL_PRESETS`.
MODEL_PRESETS = ("default", "compact", "tiny")
#: :data:`gpnet.model.run.GRASPNET6DOF`: ``--model`` that trains the 6-DOF-GraspNet-style baseline.
GRASPNET6DOF = "graspnet6dof"
#: The ``gpnet train`` flags the graspnet6dof trainer takes; the others are GPNet's and ignored.
GRASPNET6DOF_FLAGS = ("--data", "--out", "--epochs", "--device", "--seed", "--resume", "--model", "--lr",
                      "--weight-decay", "--val-fraction", "--checkpoint-every", "--threads", "--init", "--overwrite",
                      "--yaw-augmentation", "--lr-schedule", "--lr-min-fraction")


def _parse_floats(text: str, n: int, name: str) -> list[float]:
    try:
        values = [float(v) for v in text.replace(" ", ",").split(",") if v]
    except ValueError:
        values = []
    if len(values) != n:
        raise UsageError(f"{name}: expected {n} comma-separated numbers, got {text!r}")
    return values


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
        model: str = typer.Option("default", "--model", help="Network size: default (the original), compact, tiny; "
                                  "or graspnet6dof: the 6-DOF-GraspNet-style baseline (a conditional VAE and an "
                                  "evaluator), which takes only " + ", ".join(GRASPNET6DOF_FLAGS[2:]) + " and ignores "
                                  "the GPNet-specific flags. Ignored on --resume (the run's own config and kind "
                                  "are used)."),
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
        yaw_augmentation: bool = typer.Option(False, "--yaw-augmentation", help="Rotate each step's view about the "
                                              "world Z axis by a random angle (labels stay valid)."),
        fresh_subsample: bool = typer.Option(False, "--fresh-subsample", help="Subsample clouds larger than the "
                                             "network's max_points afresh each epoch (default: one fixed subsample)."),
        depth_noise: bool = typer.Option(False, "--depth-noise", help="Put the reader's depth-sensor noise model "
                                         "on every view (a gpnet dataset; the same noise each epoch)."),
        weight_repeats: bool = typer.Option(False, "--weight-repeats", help="Weight scarce examples instead of "
                                            "repeating them to fill a step."),
        offset_loss: str = typer.Option("mean", "--offset-loss", help="mean (over components and all positives) or "
                                        "original (summed over components, positives with a successful grasp)."),
        lr_schedule: str = typer.Option("constant", "--lr-schedule", help="constant or cosine (decays to "
                                        "--lr-min-fraction of --lr over the run)."),
        lr_min_fraction: float = typer.Option(0.05, "--lr-min-fraction", min=0.0, max=1.0,
                                              help="Final learning rate of the cosine schedule, as a share of --lr."),
        no_cache: bool = typer.Option(False, "--no-cache", help="Recompute each view's backbone geometry every step "
                                      "(same results, slower; saves about 0.25 MB of memory per view)."),
        inference_val_views: int = typer.Option(40, "--inference-val-views", min=0, help="Validation views scored on "
                                                "the inference distribution each epoch (0: off)."),
    ) -> None:
        """Train GPNet (Adam, one view per step) with per-epoch validation on held-out objects.

        Runs unchanged under `torchrun --nproc_per_node N` (DDP: gloo on CPU, NCCL on CUDA).
        """
        from gpnet.errors import InputError
        from gpnet.model.run import check_run_output, train
        from gpnet.model.train import TrainConfig

        if resume and overwrite:
            raise InputError("--resume continues the run in --out; --overwrite replaces it: give one of them")
        config = TrainConfig(epochs=epochs, seed=seed, lr=lr, weight_decay=weight_decay, proposals_per_view=proposals,
                             grasps_per_view=grasps, val_fraction=val_fraction, checkpoint_every=checkpoint_every,
                             offset_weight=offset_weight, angle_weight=angle_weight,
                             decoded_grasps_per_view=decoded_grasps, yaw_augmentation=yaw_augmentation,
                             fresh_subsample=fresh_subsample, depth_noise=depth_noise, weight_repeats=weight_repeats,
                             offset_loss=offset_loss,
                             lr_schedule=lr_schedule, lr_min_fraction=lr_min_fraction, cache_geometry=not no_cache,
                             inference_val_views=inference_val_views)
        if model not in MODEL_PRESETS + (GRASPNET6DOF,):
            raise InputError(f"--model must be one of {', '.join(MODEL_PRESETS + (GRASPNET6DOF,))}, got {model!r}")
        from gpnet.model.run import run_model_kind

        if model == GRASPNET6DOF or (resume and run_model_kind(out) == GRASPNET6DOF):
            from gpnet.model.graspnet6dof.train import GraspNet6DofTrainConfig

            config = GraspNet6DofTrainConfig(epochs=epochs, seed=seed, lr=lr, weight_decay=weight_decay,
                                             val_fraction=val_fraction, checkpoint_every=checkpoint_every,
                                             yaw_augmentation=yaw_augmentation, lr_schedule=lr_schedule,
                                             lr_min_fraction=lr_min_fraction)
            check_run_output(out, overwrite, hint=OVERWRITE_HINT)
            row = train(data, out, config, GRASPNET6DOF, resume=resume, overwrite=overwrite, init=init,
                        device=device, threads=threads, progress=True)
            keys = ("epoch", "train_total", "val_total", "val_evaluator_accuracy", "val_sample_success")
            typer.echo("  ".join(f"{k}={row[k]:.4g}" if isinstance(row.get(k), float) else f"{k}={row.get(k)}"
                                 for k in keys if k in row) + f"  -> {out}")
            return
        check_run_output(out, overwrite, hint=OVERWRITE_HINT)
        row = train(data, out, config, None if model == "default" else model, resume=resume, overwrite=overwrite,
                    init=init, device=device, threads=threads, progress=True)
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
        friction_cone_tolerance: float = typer.Option(LabelConfig.contact_tolerance, "--friction-cone-tolerance",
                                                      min=0.0, help="Widen the friction cone's apex by a disc of this "
                                                      "radius (m; default the label radius): the contact is an observed "
                                                      "point up to that far from the true one; the axes it admits are "
                                                      "snapped onto the normal keeping their depth (0: off)."),
        normal_radius: float = typer.Option(LabelConfig.contact_tolerance, "--normal-radius", min=0.0, help="Where a contact's own inward "
                                            "normal fails the friction cone, take the one best aligned with its "
                                            "closing axis among the observed points this close (m; 0: off): next "
                                            "to an edge a point a few millimetres in lies on one face."),
        axis_snap: float = typer.Option(30.0, "--axis-snap", min=0.0, max=89.9, help="Turn a "
                                        "closing axis this close (degrees) to the contact's inward normal onto it, "
                                        "keeping the centre's distance from the contact (0: off)."),
        pitch_samples: int = typer.Option(2, "--pitch-samples", min=0, max=64, help="Also score this many pitches "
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
        from gpnet.model.inference import PredictConfig
        from gpnet.model.run import check_prediction_output, predict, predict_split
        from gpnet.render import ViewConfig

        given = [n for n, v in (("--cloud", cloud), ("--depth", depth), ("--object", object_dir), ("--data", data))
                 if v is not None]
        if len(given) != 1:
            raise UsageError(f"pass exactly one of --cloud, --depth, --object, --data (got {', '.join(given) or 'none'})")
        if out.suffix.lower() not in (".h5", ".hdf5", ".txt"):
            raise UsageError(f"--out {out}: use a .h5 or .txt file name")
        if view < 0:
            raise UsageError(f"--view must be >= 0, got {view}")
        if camera_position is not None and cloud is None:
            raise UsageError("--camera-position is for --cloud only (the other inputs know their camera)")
        if depth is not None and (intrinsics is None or camera_pose is None):
            raise UsageError("--depth needs --intrinsics and --camera-pose")
        if data is not None and split is not None and object_id is not None:
            raise UsageError("--data takes either --object-id or --split, not both")
        if data is not None and split is None and object_id is None:
            raise UsageError("--data needs --object-id ID (or --split)")
        if split is not None and split not in ("train", "test", "all"):
            raise UsageError(f"--split must be train, test or all, got {split!r}")
        if threads:
            import torch

            torch.set_num_threads(threads)
        config = PredictConfig(nms=nms, max_grasps=max_grasps, collision_check=collision, approach_distance=approach,
                               friction_cone_deg=friction_cone, friction_cone_tolerance=friction_cone_tolerance,
                               axis_snap_deg=axis_snap, normal_radius=normal_radius,
                               score_threshold=score_threshold,
                               pitch_samples=pitch_samples, max_occluded=max_occluded)
        check_prediction_output(out)
        common = dict(checkpoint=checkpoint, config=config, device=device, out=out)
        if data is not None and split is not None:
            sets = predict_split(data, split, view, **common)
            typer.echo(f"{len(sets)} objects, {sum(len(g) for g in sets.values())} grasps -> {out}")
            return
        if cloud is not None:
            camera = _parse_floats(camera_position, 3, "--camera-position") if camera_position else None
            grasps = predict(cloud=cloud, camera_position=camera, object_id=object_id, **common)
        elif depth is not None:
            grasps = predict(depth=depth, intrinsics=_parse_floats(intrinsics, 4, "--intrinsics"),
                             camera_pose=camera_pose, object_id=object_id, **common)
        elif data is not None:
            grasps = predict(data=data, object_id=object_id, view=view, **common)
        else:
            grasps = predict(object_dir=object_dir, view=view, seed=seed,
                             view_config=ViewConfig(width=width, height=height), object_id=object_id, **common)
        best = f", best score {grasps.scores[0]:.3f}" if len(grasps) else ""
        typer.echo(f"{len(grasps)} grasps{best} -> {out}")
