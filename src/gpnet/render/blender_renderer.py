"""Blender (Cycles, CPU) as a renderer backend, in a separate Blender Python.

``bpy`` (Blender as a Python module, 5.0.1 on the package registry) needs numpy < 2 and
Python 3.11, while gpnet runs on numpy >= 2, so Blender never loads into gpnet's process:
a worker script (:mod:`gpnet.render.blender_worker`, bpy + numpy + the standard library)
runs under a Python that has ``bpy``, one worker per gpnet process, started on first use
and reused (Blender starts in about a second; meshes stay loaded).  The Python is

1. ``$GPNET_BLENDER_PYTHON`` when set (any Python that imports ``bpy``), else
2. ``~/.cache/gpnet/blender/bin/python`` (``$XDG_CACHE_HOME`` respected), made by::

       python3.11 -m venv ~/.cache/gpnet/blender
       ~/.cache/gpnet/blender/bin/pip install "bpy==5.0.1" "numpy<2"

   (:data:`INSTALL_COMMAND`).  Without it a render with ``backend="blender"`` fails with one
   :class:`~gpnet.errors.SetupError` line saying so.

Every call of :func:`render_images` is one request to the worker: the scene's meshes
(vertex and face arrays, sent once per file), the body poses, the render settings and all
the cameras, through files in a private temporary folder; the worker renders each camera
and writes ``depth``/``rgb``/``mask`` back.  ``$GPNET_BLENDER_THREADS`` sets Cycles' thread
count (default: all cores); it does not change the images.

Conventions: the camera is ``Camera.opengl_extrinsics()`` (Blender cameras look along
−Z with +Y up) with :meth:`Intrinsics.to_blender` (square pixels needed), so pixels sample
the same rays as the pybullet backend; depth is Cycles' Z pass (camera-frame Z, metres),
0 where nothing was hit; the mask comes from the object-index pass.
"""

from __future__ import annotations

import collections
import json
import math
import os
import shutil
import subprocess
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from gpnet.errors import GpnetError, InputError, MeshError, SetupError
from gpnet.parallel import PerProcess
from gpnet.render.camera import Camera
from gpnet.render.config import RenderConfig
from gpnet.render.scene import RenderScene, SceneBody, read_mesh_arrays

BPY_VERSION = "5.0.1"
ENV_PYTHON = "GPNET_BLENDER_PYTHON"
ENV_THREADS = "GPNET_BLENDER_THREADS"
WORKER_SCRIPT = Path(__file__).with_name("blender_worker.py")
#: Every sample goes through the pixel centre (Cycles' smallest box filter, in px).
FILTER_WIDTH = 0.01


def default_venv() -> Path:
    """``~/.cache/gpnet/blender`` (under ``$XDG_CACHE_HOME`` when set)."""
    cache = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(cache) / "gpnet" / "blender"


def install_command(venv: Path | None = None) -> str:
    """The two commands that set the Blender backend up (a venv with bpy and numpy < 2)."""
    venv = venv or default_venv()
    return f'python3.11 -m venv {venv} && {venv}/bin/pip install "bpy=={BPY_VERSION}" "numpy<2"'


INSTALL_COMMAND = install_command()


def blender_python() -> Path:
    """The Python that runs the worker (module docstring); :class:`SetupError` if none."""
    value = os.environ.get(ENV_PYTHON)
    if value:
        path = Path(value).expanduser()
        if not path.is_file():
            raise SetupError(f"the blender renderer: {ENV_PYTHON}={value} is not a file (set it to a Python "
                             f"that has bpy, or unset it and run: {install_command()})")
        return path
    path = default_venv() / "bin" / "python"
    if not path.is_file():
        raise SetupError(f"the blender renderer is not set up: no Blender Python at {path} and {ENV_PYTHON} is not set; "
                         f"set it up with: {install_command()}")
    return path


def _threads() -> int:
    value = os.environ.get(ENV_THREADS, "0") or "0"
    try:
        threads = int(value)
    except ValueError:
        raise InputError(f"{ENV_THREADS} must be an integer >= 0 (0 = all cores), got {value!r}") from None
    if threads < 0:
        raise InputError(f"{ENV_THREADS} must be an integer >= 0 (0 = all cores), got {value!r}")
    return threads


# -- meshes ----------------------------------------------------------------------------------
def _floats(text: str | None, n: int, default, where: str) -> np.ndarray:
    if text is None:
        return np.asarray(default, dtype=np.float64)
    try:
        values = np.array([float(v) for v in text.split()], dtype=np.float64)
    except ValueError:
        values = np.zeros(0)
    if values.shape != (n,) or not np.all(np.isfinite(values)):
        raise MeshError(f"{where}: expected {n} numbers, got {text!r}")
    return values


def _urdf_rotation(rpy: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("xyz", rpy).as_matrix()  # URDF: fixed-axis roll, pitch, yaw


def urdf_visual_mesh(path: Path) -> tuple[np.ndarray, np.ndarray, tuple | None]:
    """``(vertices, faces, rgba or None)`` of a one-link URDF's visual elements, in the
    link frame (meshes with ``scale``, boxes, cylinders, spheres; the first ``<color>``)."""
    import trimesh

    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise MeshError(f"cannot read the URDF {path}: {exc}") from None
    links = root.findall("link")
    if len(links) != 1 or root.findall("joint"):
        raise MeshError(f"{path}: the blender renderer draws one-link URDFs only (found {len(links)} links, "
                        f"{len(root.findall('joint'))} joints); give the mesh file instead")
    parts, rgba = [], None
    for visual in links[0].findall("visual"):
        origin = visual.find("origin")
        xyz = _floats(origin.get("xyz") if origin is not None else None, 3, (0, 0, 0), f"{path}: visual origin xyz")
        rpy = _floats(origin.get("rpy") if origin is not None else None, 3, (0, 0, 0), f"{path}: visual origin rpy")
        geometry = visual.find("geometry")
        shape = geometry[0] if geometry is not None and len(geometry) else None
        if shape is None:
            raise MeshError(f"{path}: a visual element has no geometry")
        if shape.tag == "mesh":
            filename = shape.get("filename", "")
            if filename.startswith("package://") or not filename:
                raise MeshError(f"{path}: cannot resolve the mesh {filename!r}")
            vertices, faces = read_mesh_arrays((path.parent / filename).resolve())
            vertices = vertices * _floats(shape.get("scale"), 3, (1, 1, 1), f"{path}: mesh scale")
        elif shape.tag == "box":
            m = trimesh.creation.box(extents=_floats(shape.get("size"), 3, None, f"{path}: box size"))
            vertices, faces = np.asarray(m.vertices), np.asarray(m.faces)
        elif shape.tag == "cylinder":
            m = trimesh.creation.cylinder(radius=float(shape.get("radius", "nan")), height=float(shape.get("length", "nan")), sections=48)
            vertices, faces = np.asarray(m.vertices), np.asarray(m.faces)
        elif shape.tag == "sphere":
            m = trimesh.creation.icosphere(subdivisions=3, radius=float(shape.get("radius", "nan")))
            vertices, faces = np.asarray(m.vertices), np.asarray(m.faces)
        else:
            raise MeshError(f"{path}: unsupported visual geometry <{shape.tag}>")
        parts.append((vertices @ _urdf_rotation(rpy).T + xyz, faces))
        colour = visual.find("material/color")
        if rgba is None and colour is not None and colour.get("rgba"):
            rgba = tuple(np.clip(_floats(colour.get("rgba"), 4, None, f"{path}: material rgba"), 0, 1).tolist())
    if not parts:
        raise MeshError(f"{path}: the URDF has no visual elements")
    offsets = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
    vertices = np.concatenate([v for v, _ in parts])
    faces = np.concatenate([f + o for (_, f), o in zip(parts, offsets)])
    return vertices, faces, rgba


def camera_settings(camera: Camera) -> dict:
    """The worker's camera: Blender ``matrix_world`` and lens settings (see the module docstring)."""
    intr = camera.intrinsics
    if not math.isclose(intr.fx, intr.fy, rel_tol=1e-9):
        raise InputError(f"the blender renderer needs square pixels (fx == fy), got fx={intr.fx}, fy={intr.fy}")
    settings = intr.to_blender()
    return {"matrix_world": camera.opengl_extrinsics().tolist(), "lens": settings["lens"],
            "sensor_width": settings["sensor_width"], "shift_x": settings["shift_x"], "shift_y": settings["shift_y"],
            "resolution_x": intr.width, "resolution_y": intr.height}


def worker_settings(config: RenderConfig) -> dict:
    b = config.blender
    return {"samples": b.samples, "seed": b.seed, "max_bounces": b.max_bounces, "filter_width": FILTER_WIDTH,
            "threads": _threads(), "near": config.near, "far": config.far,
            "sun_strength": b.sun_strength, "sun_angle_deg": b.sun_angle_deg, "shadows": b.shadows,
            "light_direction": list(config.light_direction), "ambient": b.ambient,
            "table": config.table, "table_half_extent": config.table_half_extent,
            "table_rgba": list(config.table_rgba), "table_roughness": b.table_roughness}


# -- the worker ------------------------------------------------------------------------------
class BlenderWorker:
    """One Blender worker process and its temporary folder (see the module docstring)."""

    def __init__(self, python: Path | None = None) -> None:
        self.python = Path(python) if python is not None else blender_python()
        self.folder = Path(tempfile.mkdtemp(prefix="gpnet-blender-"))
        self.log_path = self.folder / "worker.log"
        self._log = open(self.log_path, "w+b")
        self._meshes: collections.OrderedDict[tuple, dict] = collections.OrderedDict()  # file key -> {key, rgba}
        self._requests = 0
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP")}
        try:
            self.proc = subprocess.Popen([str(self.python), "-I", str(WORKER_SCRIPT), str(self.folder)], stdin=subprocess.PIPE,
                                         stdout=subprocess.PIPE, stderr=self._log, env=env, text=True, bufsize=1,
                                         cwd=self.folder)
        except OSError as exc:
            self._cleanup()
            raise SetupError(f"the blender renderer: cannot run {self.python} ({exc}); set it up with: {install_command()}") from None
        ready = self._answer(starting=True)
        if not ready.get("ready"):
            self.close()
            raise SetupError(f"the blender renderer: {self.python} cannot run Blender ({ready.get('error')}); "
                             f"set it up with: {install_command()}")
        self.version = str(ready.get("blender", "?"))

    def _log_tail(self) -> str:
        try:
            lines = [line for line in self.log_path.read_text(errors="replace").splitlines() if line.strip()]
        except OSError:
            return ""
        return lines[-1].strip() if lines else ""

    def _answer(self, starting: bool = False) -> dict:
        line = self.proc.stdout.readline()
        if not line:
            code = self.proc.wait()
            tail = self._log_tail()
            what = "could not start" if starting else "stopped"
            error = SetupError if starting else GpnetError
            self._cleanup()
            raise error(f"the blender worker ({self.python}) {what} (exit code {code}){': ' + tail if tail else ''}"
                        + (f"; set it up with: {install_command()}" if starting else ""))
        try:
            return json.loads(line)
        except json.JSONDecodeError:
            raise GpnetError(f"the blender worker answered nonsense: {line.strip()[:200]!r}") from None

    def alive(self) -> bool:
        return self.proc.poll() is None

    def _mesh(self, body: SceneBody, config: RenderConfig, request: Path, new: dict) -> dict:
        stat = os.stat(body.path)
        file_key = (str(body.path), stat.st_mtime_ns, stat.st_size)
        entry = self._meshes.get(file_key)
        if entry is None:
            if body.is_urdf:
                vertices, faces, rgba = urdf_visual_mesh(body.path)
            else:
                (vertices, faces), rgba = read_mesh_arrays(body.path), None
            key = f"m{len(self._meshes)}_{self._requests}"
            path = request / f"{key}.npz"
            np.savez(path, vertices=vertices, faces=faces)
            new[key] = str(path)
            entry = self._meshes[file_key] = {"key": key, "rgba": rgba}
        self._meshes.move_to_end(file_key)
        return entry

    def render(self, scene: RenderScene, cameras, config: RenderConfig) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        if not self.alive():
            raise GpnetError(f"the blender worker stopped{': ' + self._log_tail() if self._log_tail() else ''}")
        self._requests += 1
        request = self.folder / f"request_{self._requests}"
        request.mkdir()
        try:
            new: dict[str, str] = {}
            bodies, used = [], set()
            for body in scene.bodies:
                entry = self._mesh(body, config, request, new)
                used.add(entry["key"])
                rgba = body.rgba or (entry["rgba"] if body.is_urdf else None) or tuple(config.object_rgba)
                bodies.append({"mesh": entry["key"], "matrix": np.asarray(body.pose).tolist(), "rgba": list(rgba),
                               "roughness": config.blender.object_roughness})
            while len(self._meshes) > max(config.max_cached_bodies, len(used)):  # forget the least recently used
                oldest = next(k for k, e in self._meshes.items() if e["key"] not in used)
                del self._meshes[oldest]
            views = []
            for i, camera in enumerate(cameras):
                views.append({**camera_settings(camera), "out": str(request / f"view_{i}.npz")})
            payload = {"settings": worker_settings(config), "meshes": new, "bodies": bodies,
                       "keep": [e["key"] for e in self._meshes.values()], "views": views}
            self._log.seek(0)
            self._log.truncate()
            try:
                self.proc.stdin.write(json.dumps(payload) + "\n")
                self.proc.stdin.flush()
            except (BrokenPipeError, OSError):
                self._answer()  # raises with the worker's last words
            answer = self._answer()
            if not answer.get("ok"):
                self._meshes.clear()  # the worker may hold a half-made scene: send every mesh again
                raise GpnetError(f"the blender renderer failed: {answer.get('error')}")
            images = []
            for view in views:
                with np.load(view["out"], allow_pickle=False) as data:
                    images.append((np.ascontiguousarray(data["depth"], dtype=np.float32),
                                   np.ascontiguousarray(data["rgb"], dtype=np.uint8),
                                   np.ascontiguousarray(data["mask"], dtype=np.int32)))
            return images
        finally:
            shutil.rmtree(request, ignore_errors=True)

    def _cleanup(self) -> None:
        try:
            self._log.close()
        except OSError:
            pass
        shutil.rmtree(self.folder, ignore_errors=True)

    def close(self) -> None:
        proc = getattr(self, "proc", None)
        if proc is not None and proc.poll() is None:
            try:
                proc.stdin.close()
                proc.wait(timeout=10)
            except (OSError, subprocess.TimeoutExpired):
                proc.kill()
                proc.wait()
        if proc is not None and proc.stdout is not None:
            proc.stdout.close()
        self._cleanup()


_WORKERS: PerProcess[BlenderWorker] = PerProcess(BlenderWorker, healthy=BlenderWorker.alive)


def blender_worker() -> BlenderWorker:
    """This process's Blender worker (started on first use, again when it died; forked
    children start their own)."""
    return _WORKERS.get()


def check_setup() -> None:
    """Start this process's worker now (:class:`SetupError` if Blender is not set up)."""
    blender_worker()


def blender_problem() -> str | None:
    """``None`` when the Blender backend can render here, else the reason (one line)."""
    try:
        blender_worker()
    except SetupError as exc:
        return str(exc)
    return None


def render_images(scene: RenderScene, cameras, config: RenderConfig) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The renderer-registry entry (:mod:`gpnet.render.backends`): ``(depth, rgb, mask)`` per camera."""
    cameras = list(cameras)
    for camera in cameras:
        camera_settings(camera)  # refuse what Blender cannot do before starting it
    return blender_worker().render(scene, cameras, config)
