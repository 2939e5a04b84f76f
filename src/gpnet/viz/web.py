"""Interactive web viewer (viser, optional extra ``viewer``), served on localhost.

The scene: the mesh (translucent), the observed point cloud, the support plane as a grid,
and gripper markers (:mod:`gpnet.viz.markers`) coloured per grasp; a slider chooses how
many of the best-ranked grasps are shown.  Everything is in the world frame (m, +Z up).
The viser client is bundled with the package: nothing is fetched from the internet.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gpnet.errors import GpnetError, InputError
from gpnet.grasp import Grasps
from gpnet.gripper import GripperSpec, as_gripper
from gpnet.viz.markers import SEGMENTS_PER_MARKER, marker_segments, score_colours


def _require_viser():
    try:
        import viser
    except ImportError:
        raise GpnetError("the web viewer needs viser: pip install 'gpnet[viewer]'") from None
    return viser


def _rgb255(colours: np.ndarray) -> np.ndarray:
    return np.clip(np.round(np.asarray(colours, dtype=np.float64) * 255.0), 0, 255).astype(np.uint8)


def marker_line_arrays(grasps: Grasps, colours: np.ndarray, gripper: GripperSpec) -> tuple[np.ndarray, np.ndarray]:
    """``(points (N·4, 2, 3) float32, colours (N·4, 2, 3) uint8)`` for viser's line segments."""
    segments = marker_segments(grasps, gripper).reshape(-1, 2, 3).astype(np.float32)
    rgb = np.repeat(_rgb255(colours), SEGMENTS_PER_MARKER, axis=0)
    return segments, np.repeat(rgb[:, None, :], 2, axis=1)


def build_scene(server: Any, grasps: Grasps, colours: np.ndarray | None = None, *,
                mesh: tuple[np.ndarray, np.ndarray] | None = None, points: np.ndarray | None = None,
                gripper: GripperSpec | None = None, initial_grasps: int = 50,
                environment_map: bool = False) -> dict[str, Any]:
    """Add the scene to a running ``viser.ViserServer``; returns the handles by name.

    ``environment_map`` keeps viser's default HDRI lighting; it is off by default because
    building it costs tens of seconds on software WebGL (headless or remote browsers).
    """
    gripper = as_gripper(gripper)
    colours = score_colours(grasps.scores) if colours is None else np.asarray(colours, dtype=np.float64)
    if colours.shape != (len(grasps), 3):
        raise InputError(f"viewer: colours must be ({len(grasps)}, 3), got {colours.shape}")
    handles: dict[str, Any] = {}
    scene = server.scene
    if not environment_map:
        scene.configure_environment_map(hdri=None)
        # plain lights instead: cheap to render, and the mesh is not left black
        handles["ambient"] = scene.add_light_ambient("/lights/ambient", intensity=0.9)
        handles["sun"] = scene.add_light_directional("/lights/sun", intensity=1.5, position=(0.3, -0.4, 0.8))
    extents = [np.zeros((1, 3))]
    handles["ground"] = scene.add_grid("/ground", width=0.4, height=0.4, cell_size=0.01, section_size=0.1)
    if mesh is not None:
        vertices = np.asarray(mesh[0], dtype=np.float32)
        faces = np.asarray(mesh[1], dtype=np.uint32)
        handles["mesh"] = scene.add_mesh_simple("/object/mesh", vertices, faces, color=(170, 185, 210), opacity=0.7,
                                                side="double")
        extents.append(vertices)
    if points is not None:
        points = np.asarray(points, dtype=np.float32)
        handles["points"] = scene.add_point_cloud("/object/points", points, colors=(60, 60, 60), point_size=0.002)
        extents.append(points)

    def show(count: int) -> None:
        count = int(np.clip(count, 0, len(grasps)))
        if "grasps" in handles:
            handles["grasps"].remove()
            del handles["grasps"]
        if count:
            seg, rgb = marker_line_arrays(grasps[:count], colours[:count], gripper)
            handles["grasps"] = scene.add_line_segments("/grasps", seg, rgb, thickness=2.0, thickness_units="screen")

    shown = min(initial_grasps, len(grasps))
    show(shown)
    if len(grasps) > 1:
        slider = server.gui.add_slider("grasps shown (best first)", min=1, max=len(grasps), step=1, initial_value=max(1, shown))
        slider.on_update(lambda _event: show(slider.value))
        handles["slider"] = slider
    all_points = np.concatenate(extents + [marker_segments(grasps[:shown], gripper).reshape(-1, 3)])
    centre = (all_points.min(axis=0) + all_points.max(axis=0)) / 2.0
    radius = max(float(np.ptp(all_points, axis=0).max()), 0.05)
    server.initial_camera.look_at = centre
    server.initial_camera.position = centre + radius * np.array([1.2, -1.2, 1.0])
    server.initial_camera.up = (0.0, 0.0, 1.0)
    return handles


def serve_viewer(grasps: Grasps, colours: np.ndarray | None = None, *, mesh=None, points=None,
                 gripper: GripperSpec | None = None, host: str = "127.0.0.1", port: int = 8080,
                 initial_grasps: int = 50) -> Any:
    """Start a viser server on ``host:port`` with the scene; returns the server (call
    ``server.stop()`` to end it).  Binds to localhost unless told otherwise."""
    viser = _require_viser()
    try:
        server = viser.ViserServer(host=host, port=port, verbose=False)
    except OSError as exc:
        raise GpnetError(f"cannot serve the viewer on {host}:{port} ({exc})") from None
    build_scene(server, grasps, colours, mesh=mesh, points=points, gripper=gripper, initial_grasps=initial_grasps)
    return server
