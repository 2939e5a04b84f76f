"""``gpnet sample``: antipodal grasp candidates of one object, with their Ferrari–Canny ε.

The library call is :func:`gpnet.sample` (:func:`gpnet.sampling.run.sample`): the object in
its scene (a prepared object at its first stable pose seeded by ``--seed``, a bare
``mesh.obj`` folder standing on its lowest vertex), candidates, contacts and normals in that
world frame, the pose stored with them; ``<out>.config.json`` records the settings, the pose
(world ← object) and the mass centre (world).
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from gpnet.errors import ConfigError
from gpnet.gripper import DEFAULT_GRIPPER

# The defaults below are gpnet.sampling.run.sample's (importing gpnet.sampling here would load
# trimesh on every command; tests/test_api.py checks that they agree).


def register(app):
    """Add ``gpnet sample`` to ``app``."""

    @app.command("sample")
    def sample(
        object_dir: Path = typer.Argument(..., help="Object folder (prepared object, or one holding mesh.obj)."),
        out: Path = typer.Option(..., "--out", help="Output grasp file (.h5, ACRONYM-style; quality 'epsilon')."),
        pairs: Optional[int] = typer.Option(None, "--pairs", help="Antipodal contact pairs to sample (default: the "
                                            "config's, 1000)."),
        pitches: Optional[int] = typer.Option(None, "--pitches", help="Pitches per pair (K; default: the config's, 8)."),
        seed: int = typer.Option(0, "--seed", min=0, help="Random seed (>= 0)."),
        friction: Optional[float] = typer.Option(None, "--friction", help="Friction γ (default: the object's, else 0.5)."),
        gripper: str = typer.Option(DEFAULT_GRIPPER, "--gripper", help="Gripper name or folder."),
        config: Optional[Path] = typer.Option(None, "--config", help="SamplingConfig JSON (flags override it)."),
        solid: str = typer.Option("auto", "--solid",
                                  help="auto: the union of convex groups when mesh.obj is a convex decomposition, "
                                       "else the mesh; mesh; parts."),
    ) -> None:
        """Sample antipodal grasp candidates of one object and score them with Ferrari–Canny ε."""
        from rich.progress import Progress

        from gpnet.sampling import SamplingConfig
        from gpnet.sampling.run import sample as sample_object

        base = SamplingConfig()
        if config is not None:
            try:
                base = SamplingConfig.from_json(config.read_text(encoding="utf-8"))
            except (OSError, UnicodeDecodeError) as exc:
                raise ConfigError(f"{config}: cannot read config ({type(exc).__name__})") from None
        overrides = {k: v for k, v in {"n_pairs": pairs, "pitches": pitches, "friction": friction}.items()
                     if v is not None}
        cfg = base.replace(**overrides)
        with Progress(transient=True) as progress:
            task = progress.add_task("Ferrari–Canny", total=None)
            result = sample_object(object_dir, out, cfg, seed=seed, gripper=gripper, solid=solid,
                                   progress=lambda done, total: progress.update(task, completed=done, total=total))
        typer.echo(f"{result.object_id}: {result.n_pairs} pairs x {cfg.pitches} pitches = {len(result.grasps)} "
                   f"candidates ({result.force_closure:.0%} force closure) -> {out}")
