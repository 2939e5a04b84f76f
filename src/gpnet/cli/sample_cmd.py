"""``gpnet sample``: antipodal grasp candidates of one object, with their Ferrari–Canny ε.

The object is placed upright on the support plane: its object frame translated along z so
that its lowest vertex touches z = 0 (a prepared object's frame is centred on its bounding
box).  Candidates, contacts and normals are written in that world frame; the pose
(world ← object) and the mass centre (world) are recorded in ``<out>.config.json``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from gpnet.errors import ConfigError, FileFormatError, GpnetError, MeshError


def load_sampling_object(object_dir: Path):
    """``(mesh, friction or None, mass centre (3,), object id)`` of an object folder.

    A prepared object (``gpnet.objects.load_prepared``) is used when that reader exists and
    accepts the folder; otherwise the folder must hold ``mesh.obj`` (object frame = world
    frame, standing on z = 0), whose mass centre is its volume centroid when watertight.
    """
    import numpy as np

    object_dir = Path(object_dir)
    if not object_dir.is_dir():
        raise MeshError(f"{object_dir}: not a folder")
    try:
        from gpnet.objects import load_prepared  # written by the objects stage
    except ImportError:
        load_prepared = None
    if load_prepared is not None:
        try:
            prepared = load_prepared(object_dir)
        except GpnetError:
            if not (object_dir / "mesh.obj").is_file():
                raise
        else:
            mesh = prepared.mesh
            com = getattr(prepared, "com", None)
            com = np.asarray(com if com is not None else _mass_centre(mesh), dtype=np.float64)
            return mesh, getattr(prepared, "friction", None), com, getattr(prepared, "object_id", object_dir.name)
    mesh_path = object_dir / "mesh.obj"
    if not mesh_path.is_file():
        raise MeshError(f"{object_dir}: no mesh.obj (and not a prepared object)")
    mesh = _read_mesh(mesh_path)
    return mesh, None, _mass_centre(mesh), object_dir.name


def _read_mesh(path: Path):
    try:
        from gpnet.objects.loading import read_raw_mesh
    except ImportError:
        read_raw_mesh = None
    if read_raw_mesh is not None:
        return read_raw_mesh(path)
    import trimesh

    try:
        mesh = trimesh.load(path, force="mesh", process=True)
    except Exception as exc:  # trimesh raises many types for corrupt files
        raise MeshError(f"{path}: cannot read mesh ({type(exc).__name__})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise MeshError(f"{path}: no triangles")
    return mesh


def convex_groups(mesh_path: Path, tolerance: float = 1e-4):
    """The OBJ's groups when there are several and each is closed and convex (within
    ``tolerance`` m): a convex decomposition, sampled as the union of its parts; else None."""
    try:
        from gpnet.objects.decompose import is_convex
        from gpnet.objects.loading import load_obj_groups
    except ImportError:
        return None
    if Path(mesh_path).suffix.lower() != ".obj":
        return None
    groups = load_obj_groups(mesh_path)
    if len(groups) < 2:
        return None
    import trimesh

    closed = [trimesh.Trimesh(g.vertices, g.faces, process=True) for g in groups]
    if all(c.is_watertight and is_convex(c, tolerance) for c in closed):
        return closed
    return None


def _mass_centre(mesh):
    import numpy as np

    if mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0:
        return np.asarray(mesh.center_mass, dtype=np.float64)
    return np.asarray(mesh.centroid, dtype=np.float64)


def scene_pose(object_dir: Path, mesh, seed: int):
    """``(4, 4)`` world ← object of the scene the candidates are made in: a prepared object's
    first stable pose seeded by ``seed`` (the pose ``gpnet simulate --protocol seed`` drops it
    to, and the factory's scene frame), else (a bare ``mesh.obj`` folder, which cannot be
    dropped) :func:`resting_pose`.  The file stores it with the grasps."""
    from gpnet.errors import GpnetError
    from gpnet.objects import load_prepared

    try:
        prepared = load_prepared(object_dir)
    except GpnetError:
        return resting_pose(mesh)
    from gpnet.render.run import table_scene_pose

    return table_scene_pose(prepared, seed)


def resting_pose(mesh):
    """``(4, 4)`` world ← object: the object frame lifted so its lowest vertex is at z = 0."""
    import numpy as np

    pose = np.eye(4)
    pose[2, 3] = -float(mesh.bounds[0, 2])
    return pose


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
        gripper: str = typer.Option("gpnet_box", "--gripper", help="Gripper name or folder."),
        config: Optional[Path] = typer.Option(None, "--config", help="SamplingConfig JSON (flags override it)."),
        solid: str = typer.Option("auto", "--solid",
                                  help="auto: the union of convex groups when mesh.obj is a convex decomposition, "
                                       "else the mesh; mesh; parts."),
    ) -> None:
        """Sample antipodal grasp candidates of one object and score them with Ferrari–Canny ε."""
        import numpy as np
        from rich.progress import Progress

        from gpnet.grasp import write_acronym_h5
        from gpnet.gripper import load_gripper
        from gpnet.io import write_json
        from gpnet.quality import ferrari_canny
        from gpnet.sampling import SamplingConfig, sample_candidates

        from gpnet.io.outputs import check_output_file

        if out.suffix.lower() not in (".h5", ".hdf5"):
            raise FileFormatError(f"{out}: output must be .h5 or .hdf5")
        sidecar = out.with_name(out.name + ".config.json")
        base = SamplingConfig()
        if config is not None:
            try:
                base = SamplingConfig.from_json(config.read_text(encoding="utf-8"))
            except (OSError, UnicodeDecodeError) as exc:
                raise ConfigError(f"{config}: cannot read config ({type(exc).__name__})") from None
        overrides = {k: v for k, v in {"n_pairs": pairs, "pitches": pitches, "friction": friction}.items()
                     if v is not None}
        cfg = base.replace(**overrides)
        spec = load_gripper(gripper)
        if solid not in ("auto", "mesh", "parts"):
            raise ConfigError(f"--solid must be auto, mesh or parts, got {solid!r}")
        check_output_file(out)  # after every setting is checked, before any work
        check_output_file(sidecar)
        mesh, object_friction, com, object_id = load_sampling_object(object_dir)
        parts = convex_groups(object_dir / "mesh.obj") if solid != "mesh" else None
        if solid == "parts" and parts is None:
            raise MeshError(f"{object_dir / 'mesh.obj'}: not several closed convex groups (--solid parts)")
        gamma = cfg.friction if cfg.friction is not None else (object_friction if object_friction is not None else 0.5)
        rng = np.random.default_rng(seed)
        pose = scene_pose(object_dir, mesh, seed)
        com = pose[:3, :3] @ com + pose[:3, 3]  # the torque origin in the same (world) frame
        grasps = sample_candidates(mesh, cfg, rng, object_pose=pose, gripper=spec, friction=gamma, parts=parts)
        # ferrari_canny runs one Qhull call per distinct grasp: the pitches of a pair share it
        first = np.flatnonzero(np.r_[True, grasps.groups[1:] != grasps.groups[:-1]]) if len(grasps) else np.zeros(0, int)
        epsilon = np.zeros(len(grasps))
        chunk = 2000
        with Progress(transient=True) as progress:
            task = progress.add_task("Ferrari–Canny", total=len(grasps))
            for start in range(0, len(grasps), chunk):
                part = slice(start, start + chunk)
                epsilon[part] = ferrari_canny(grasps.contacts[part], grasps.normals[part], gamma, com)
                progress.advance(task, len(epsilon[part]))
        pair_eps = epsilon[first]
        write_acronym_h5(out, grasps, object_id=str(object_id), qualities={"epsilon": epsilon}, scene_pose=pose)
        write_json(sidecar,
                   {"sampling": cfg.to_dict(), "seed": seed, "friction": gamma, "gripper": spec.name,
                    "object_pose": pose.tolist(), "mass_center": [float(v) for v in com], "object_dir": str(object_dir),
                    "object_id": str(object_id), "n_grasps": len(grasps), "n_pairs": len(first),
                    "solid": "mesh" if parts is None else f"union of {len(parts)} convex parts"})
        closure = float(np.mean(pair_eps > 0)) if len(first) else 0.0
        typer.echo(f"{object_id}: {len(first)} pairs x {cfg.pitches} pitches = {len(grasps)} candidates "
                   f"({closure:.0%} force closure) -> {out}")
