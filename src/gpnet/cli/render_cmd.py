"""``gpnet render``: depth, RGB and mask views of a prepared object, with PNG previews.

The library call is :func:`gpnet.render` (:func:`gpnet.render.run.render_folder`); the
defaults are its own and :class:`gpnet.render.ViewConfig`'s.
"""

from __future__ import annotations

from pathlib import Path

import typer

from gpnet.cli.common import OVERWRITE_HINT, UsageError, default
from gpnet.render.run import render_folder as _render_folder
from gpnet.render.views import ViewConfig as _ViewConfig


def register(app: typer.Typer) -> None:
    """Add ``gpnet render`` to ``app``."""

    @app.command("render")
    def render(
        object_dir: Path = typer.Argument(..., help="A prepared object folder (from `gpnet objects`)."),
        out: Path = typer.Option(..., "--out", "-o", help="Output folder (a `gpnet render` folder there is replaced "
                                 "atomically; another non-empty folder only with --overwrite)."),
        views: int = typer.Option(default(_render_folder, "views"), "--views", "-v", min=1, help="Number of random views."),
        width: int = typer.Option(default(_ViewConfig, "width"), "--width", min=1, help="Image width (px)."),
        height: int = typer.Option(default(_ViewConfig, "height"), "--height", min=1, help="Image height (px)."),
        fov: float = typer.Option(default(_ViewConfig, "fov_y_deg"), "--fov", help="Vertical field of view (degrees)."),
        noise: bool = typer.Option(False, "--noise/--no-noise", help="Apply the default depth-sensor noise model."),
        backend: str = typer.Option("pybullet", "--backend", help="Renderer: 'pybullet' (TinyRenderer, default) or "
                                    "'blender' (Cycles on the CPU; needs the Blender Python, see the README)."),
        seed: int = typer.Option(default(_render_folder, "seed"), "--seed", min=0, help="Seed (>= 0) of the scene pose, cameras and noise."),
        depth_format: str = typer.Option(default(_render_folder, "depth_format"), "--depth-format", help="'npy' (float32 m) or 'png' (uint16 mm)."),
        previews: bool = typer.Option(default(_render_folder, "previews"), "--previews/--no-previews", help="Write depth/mask preview PNGs."),
        pose: str = typer.Option(default(_render_folder, "pose"), "--pose", help="Scene pose: 'sim' (a stable pose found by "
                                 "simulation) or 'bbox-face' (rest on a bounding-box face, no physics)."),
        overwrite: bool = typer.Option(False, "--overwrite", help="Replace --out even when it is a non-empty folder "
                                       "that is not a `gpnet render` folder."),
    ) -> None:
        """Render VIEWS random views of a prepared object resting on the table.

        Writes OUT/render.json (configs, seed, scene pose and its source) and
        OUT/views/NNN/ with camera.json, depth.npy|depth.png, mask.npy, rgb.png and previews.
        """
        from rich.progress import Progress

        from gpnet.errors import InputError
        from gpnet.render import DepthNoise, RenderConfig, ViewConfig
        from gpnet.render.backends import check_renderer, renderer_spec
        from gpnet.render.files import DEPTH_FORMATS
        from gpnet.render.run import check_render_output, render_folder
        from gpnet.render.views import check_view_count

        if depth_format not in DEPTH_FORMATS:
            raise UsageError(f"--depth-format must be 'npy' or 'png', got {depth_format!r}")
        if pose not in ("sim", "bbox-face"):
            raise UsageError(f"--pose must be 'sim' or 'bbox-face', got {pose!r}")
        if not object_dir.is_dir():
            raise InputError(f"{object_dir} is not a folder")
        view_config = ViewConfig(width=width, height=height, fov_y_deg=fov)
        render_config = RenderConfig(backend=renderer_spec(backend).config_name, noise=DepthNoise(enabled=noise))
        check_renderer(backend)
        check_view_count(views, view_config, "--views")
        check_render_output(out, overwrite, hint=OVERWRITE_HINT)
        with Progress(transient=True) as bar:
            task = bar.add_task(f"rendering {object_dir.name}", total=views)
            result = render_folder(object_dir, out, views, view_config=view_config, render_config=render_config,
                                   seed=seed, depth_format=depth_format, previews=previews, pose=pose,
                                   overwrite=overwrite, progress=lambda done: bar.update(task, completed=done))
        typer.echo(f"wrote {views} views of {object_dir.name} to {out} (scene pose: {result.pose_source})")
