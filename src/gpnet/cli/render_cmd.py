"""``gpnet render``: depth, RGB and mask views of a prepared object, with PNG previews."""

from __future__ import annotations

from pathlib import Path

import typer


def register(app: typer.Typer) -> None:
    """Add ``gpnet render`` to ``app``."""

    @app.command("render")
    def render(
        object_dir: Path = typer.Argument(..., help="A prepared object folder (from `gpnet objects`)."),
        out: Path = typer.Option(..., "--out", "-o", help="Output folder (a `gpnet render` folder there is replaced "
                                 "atomically; another non-empty folder only with --overwrite)."),
        views: int = typer.Option(8, "--views", "-v", min=1, help="Number of random views."),
        width: int = typer.Option(640, "--width", min=1, help="Image width (px)."),
        height: int = typer.Option(480, "--height", min=1, help="Image height (px)."),
        fov: float = typer.Option(45.0, "--fov", help="Vertical field of view (degrees)."),
        noise: bool = typer.Option(False, "--noise/--no-noise", help="Apply the default depth-sensor noise model."),
        seed: int = typer.Option(0, "--seed", min=0, help="Seed (>= 0) of the scene pose, cameras and noise."),
        depth_format: str = typer.Option("npy", "--depth-format", help="'npy' (float32 m) or 'png' (uint16 mm)."),
        previews: bool = typer.Option(True, "--previews/--no-previews", help="Write depth/mask preview PNGs."),
        pose: str = typer.Option("sim", "--pose", help="Scene pose: 'sim' (a stable pose from gpnet.sim; the "
                                 "bbox-face rule if gpnet.sim is missing) or 'bbox-face' (rest on a bounding-box face)."),
        overwrite: bool = typer.Option(False, "--overwrite", help="Replace --out even when it is a non-empty folder "
                                       "that is not a `gpnet render` folder."),
    ) -> None:
        """Render VIEWS random views of a prepared object resting on the table.

        Writes OUT/render.json (configs, seed, scene pose and its source) and
        OUT/views/NNN/ with camera.json, depth.npy|depth.png, mask.npy, rgb.png and previews.
        """
        from rich.progress import Progress

        from gpnet.errors import InputError
        from gpnet.io import atomic_directory, write_json
        from gpnet.io.outputs import check_output_folder, holds
        from gpnet.render import DepthNoise, RenderConfig, ViewConfig
        from gpnet.render.files import DEPTH_FORMATS, write_view
        from gpnet.render.run import render_object, resting_on_bbox_face
        from gpnet.render.views import check_view_count

        if depth_format not in DEPTH_FORMATS:
            raise InputError(f"--depth-format must be 'npy' or 'png', got {depth_format!r}")
        if pose not in ("sim", "bbox-face"):
            raise InputError(f"--pose must be 'sim' or 'bbox-face', got {pose!r}")
        if not object_dir.is_dir():
            raise InputError(f"{object_dir} is not a folder")
        view_config = ViewConfig(width=width, height=height, fov_y_deg=fov)
        render_config = RenderConfig(noise=DepthNoise(enabled=noise))
        check_view_count(views, view_config, "--views")
        check_output_folder(out, overwrite=overwrite, own=holds("render.json"), what="a `gpnet render` folder",
                            hint="pass --overwrite to replace it")
        from gpnet.objects import load_prepared

        prepared = load_prepared(object_dir)
        given = resting_on_bbox_face(prepared.mesh.vertices) if pose == "bbox-face" else None
        with Progress(transient=True) as bar:
            task = bar.add_task(f"rendering {object_dir.name}", total=views)
            result = render_object(prepared, views, seed, view_config, render_config, pose=given,
                                   progress=lambda done: bar.update(task, completed=done))
        source = "bbox_face" if pose == "bbox-face" else result.pose_source
        with atomic_directory(out) as tmp:
            for i, view in enumerate(result.views):
                write_view(tmp / "views" / f"{i:03d}", view, depth_format, previews)
            write_json(tmp / "render.json", {
                "object_dir": str(object_dir.resolve()),
                "object_id": str(getattr(prepared, "object_id", object_dir.name)),
                "seed": seed,
                "views": views,
                "depth_format": depth_format,
                "scene_pose_world_from_object": result.pose.tolist(),
                "scene_pose_source": source,
                "view_config": view_config.to_dict(),
                "render_config": render_config.to_dict(),
            })
        typer.echo(f"wrote {views} views of {object_dir.name} to {out} (scene pose: {source})")
