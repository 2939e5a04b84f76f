"""The Blender side of gpnet's Blender renderer: a worker run by a Python that has ``bpy``.

This file is a standalone script: it imports only ``bpy``, ``numpy`` and the standard
library (never ``gpnet``: the Blender interpreter has numpy < 2 and no gpnet), and is
started by :mod:`gpnet.render.blender_renderer` as::

    BLENDER_PYTHON -I blender_worker.py [FOLDER]

Protocol (one JSON object per line): the worker answers ``{"ready": true, "blender":
VERSION}`` (or ``{"ready": false, "error": ...}``) once, then reads one request per line
on stdin and answers one line per request: ``{"ok": true}`` or ``{"ok": false, "error":
...}``.  Blender's own prints are sent to stderr so that they cannot mix with the answers.
End of stdin ends the worker, which then removes ``FOLDER`` (gpnet's temporary folder for
it: also when gpnet's process ended without cleaning up, e.g. a pool worker).

A request (see ``BlenderWorker.render`` on the gpnet side)::

    {"settings": {...},                     # samples, seed, threads, lights, table, clip
     "meshes": {KEY: "m.npz", ...},          # meshes to load (vertices (V, 3), faces (F, 3))
     "keep": [KEY, ...],                     # meshes to keep cached (others are freed)
     "bodies": [{"mesh": KEY, "matrix": 4x4 world <- mesh, "rgba": [r, g, b, a]}, ...],
     "views": [{"matrix_world": 4x4, "lens": .., "sensor_width": .., "shift_x": ..,
                "shift_y": .., "resolution_x": W, "resolution_y": H, "out": "v.npz"}, ...]}

Every view is rendered with Cycles on the CPU into an uncompressed multilayer OpenEXR
(combined, Z and object-index passes), read back here and written to ``out`` as
``depth`` float32 (camera-frame Z, m, 0 = no hit), ``rgb`` uint8 (sRGB, Blender's
"Standard" view transform) and ``mask`` int32 (body index, -2 table, -1 background).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import struct
import sys
import traceback

#: Object pass indices: the table is 1, body ``i`` is ``i + 2``, nothing is 0.
TABLE_INDEX = 1
BODY_OFFSET = 2
#: Cycles writes this depth where a ray hits nothing.
NO_HIT_DEPTH = 1.0e9
#: Linear grey that camera rays missing everything see (the sky itself lights the scene).
BACKGROUND_SEEN = 0.03


# -- OpenEXR (uncompressed scanline files, as written below) -----------------------------
def _read_cstring(data: bytes, pos: int) -> tuple[str, int]:
    end = data.index(b"\0", pos)
    return data[pos:end].decode("latin-1"), end + 1


def _read_header(data: bytes, pos: int) -> tuple[dict, int]:
    header = {}
    while data[pos] != 0:
        name, pos = _read_cstring(data, pos)
        kind, pos = _read_cstring(data, pos)
        (size,) = struct.unpack_from("<i", data, pos)
        pos += 4
        header[name] = (kind, data[pos:pos + size])
        pos += size
    return header, pos + 1


def read_exr(path: str) -> dict:
    """``{channel name: (H, W) float32}`` of an uncompressed scanline OpenEXR, single- or
    multi-part (Blender 5 writes one part per pass)."""
    import numpy as np

    with open(path, "rb") as handle:
        data = handle.read()
    magic, version = struct.unpack_from("<ii", data, 0)
    if magic != 20000630:
        raise ValueError(f"{path}: not an OpenEXR file")
    if version & 0xA00:  # tiled or deep
        raise ValueError(f"{path}: only scanline OpenEXR files are read")
    multipart = bool(version & 0x1000)
    headers, pos = [], 8
    while True:
        header, pos = _read_header(data, pos)
        headers.append(header)
        if not multipart or data[pos] == 0:
            break
    if multipart:
        pos += 1  # the empty header that ends the list
    dtypes = {0: np.dtype("<u4"), 1: np.dtype("<f2"), 2: np.dtype("<f4")}
    parts = []
    for header in headers:
        if header["compression"][1][0] != 0:
            raise ValueError(f"{path}: compressed OpenEXR (expected compression NONE)")
        channels, raw, cpos = [], header["channels"][1], 0
        while raw[cpos] != 0:
            name, cpos = _read_cstring(raw, cpos)
            channels.append((name, struct.unpack_from("<i", raw, cpos)[0]))
            cpos += 16
        xmin, ymin, xmax, ymax = struct.unpack_from("<iiii", header["dataWindow"][1], 0)
        width, height = xmax - xmin + 1, ymax - ymin + 1
        row = np.dtype([(name, dtypes[t], (width,)) for name, t in channels])
        offsets = np.frombuffer(data, dtype="<u8", count=height, offset=pos)
        pos += 8 * height
        parts.append((channels, ymin, width, height, row, offsets))
    out = {}
    for channels, ymin, width, height, row, offsets in parts:
        images = {name: np.empty((height, width), dtype=np.float32) for name, _ in channels}
        skip = 4 if multipart else 0  # the part number before each chunk
        for offset in offsets:
            line_y, _ = struct.unpack_from("<ii", data, int(offset) + skip)
            line = np.frombuffer(data, dtype=row, count=1, offset=int(offset) + skip + 8)[0]
            for name, _ in channels:
                images[name][line_y - ymin] = line[name]
        out.update(images)
    return out


def srgb_encode(linear):
    """Linear Rec.709 → 8-bit sRGB (Blender's "Standard" view transform, no dither)."""
    import numpy as np

    c = np.clip(np.nan_to_num(linear, nan=0.0), 0.0, 1.0)
    s = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)
    return np.round(s * 255.0).astype(np.uint8)


def srgb_to_linear(value: float) -> float:
    return value / 12.92 if value <= 0.04045 else ((value + 0.055) / 1.055) ** 2.4


# -- the Blender scene -------------------------------------------------------------------
class Worker:
    def __init__(self) -> None:
        import bpy

        self.bpy = bpy
        bpy.ops.wm.read_factory_settings(use_empty=True)
        self.scene = bpy.context.scene
        self.meshes: dict = {}  # key -> bpy mesh
        self.materials: dict = {}  # rgba (+ roughness) -> bpy material
        self.objects: list = []  # body objects of the last request
        self.table = None
        self.settings_key = None
        scene = self.scene
        scene.render.engine = "CYCLES"
        scene.cycles.device = "CPU"
        scene.render.use_persistent_data = True
        scene.render.resolution_percentage = 100
        scene.render.pixel_aspect_x = scene.render.pixel_aspect_y = 1.0
        scene.render.film_transparent = False
        layer = scene.view_layers[0]
        layer.use_pass_combined = True
        layer.use_pass_z = True
        layer.use_pass_object_index = True
        settings = scene.render.image_settings
        if hasattr(settings, "media_type"):  # Blender >= 5.0
            settings.media_type = "MULTI_LAYER_IMAGE"
        settings.file_format = "OPEN_EXR_MULTILAYER"
        settings.exr_codec = "NONE"
        settings.color_depth = "32"
        camera = bpy.data.cameras.new("gpnet_camera")
        self.camera = bpy.data.objects.new("gpnet_camera", camera)
        scene.collection.objects.link(self.camera)
        scene.camera = self.camera
        sun = bpy.data.lights.new("gpnet_sun", "SUN")
        self.sun = bpy.data.objects.new("gpnet_sun", sun)
        scene.collection.objects.link(self.sun)
        world = bpy.data.worlds.new("gpnet_world")
        world.use_nodes = True
        scene.world = world
        # The sky lights the scene (white, strength "ambient"); camera rays that miss
        # everything see a dark grey instead, so the table's edge shows.
        nodes, links = world.node_tree.nodes, world.node_tree.links
        nodes.clear()
        self.sky = nodes.new("ShaderNodeBackground")
        seen = nodes.new("ShaderNodeBackground")
        seen.inputs["Color"].default_value = (BACKGROUND_SEEN,) * 3 + (1.0,)
        seen.inputs["Strength"].default_value = 1.0
        path, mix, output = nodes.new("ShaderNodeLightPath"), nodes.new("ShaderNodeMixShader"), nodes.new("ShaderNodeOutputWorld")
        links.new(path.outputs["Is Camera Ray"], mix.inputs[0])
        links.new(self.sky.outputs[0], mix.inputs[1])
        links.new(seen.outputs[0], mix.inputs[2])
        links.new(mix.outputs[0], output.inputs["Surface"])

    # -- settings ------------------------------------------------------------------------
    def apply_settings(self, s: dict) -> None:
        key = json.dumps(s, sort_keys=True)
        if key == self.settings_key:
            return
        from mathutils import Vector

        scene, cycles = self.scene, self.scene.cycles
        cycles.samples = int(s["samples"])
        cycles.seed = int(s["seed"])
        cycles.use_animated_seed = False
        cycles.use_adaptive_sampling = False
        cycles.use_denoising = False
        cycles.pixel_filter_type = "BOX"
        cycles.filter_width = float(s["filter_width"])  # every sample through the pixel centre
        cycles.max_bounces = int(s["max_bounces"])
        cycles.diffuse_bounces = cycles.glossy_bounces = int(s["max_bounces"])
        cycles.transmission_bounces = cycles.volume_bounces = cycles.transparent_max_bounces = 0
        cycles.caustics_reflective = cycles.caustics_refractive = False
        if hasattr(cycles, "tile_size"):
            cycles.tile_size = 4096
        if hasattr(cycles, "use_light_tree"):
            cycles.use_light_tree = False  # one sun and the sky: the tree only costs time
        scene.render.threads_mode = "FIXED" if int(s["threads"]) > 0 else "AUTO"
        if int(s["threads"]) > 0:
            scene.render.threads = int(s["threads"])
        cam = self.camera.data
        cam.type = "PERSP"
        cam.sensor_fit = "HORIZONTAL"
        cam.clip_start, cam.clip_end = float(s["near"]), float(s["far"])
        sun = self.sun.data
        sun.energy = float(s["sun_strength"])
        sun.angle = math.radians(float(s["sun_angle_deg"]))
        if hasattr(sun, "use_shadow"):
            sun.use_shadow = bool(s["shadows"])
        direction = Vector(s["light_direction"]).normalized()  # towards the light
        self.sun.rotation_mode = "QUATERNION"
        self.sun.rotation_quaternion = direction.to_track_quat("Z", "Y")  # the sun shines along its -Z
        self.sky.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
        self.sky.inputs["Strength"].default_value = float(s["ambient"])
        self._table(s)
        self.settings_key = key

    def _material(self, rgba, roughness: float):
        key = (tuple(round(float(v), 6) for v in rgba), round(float(roughness), 6))
        mat = self.materials.get(key)
        if mat is None:
            mat = self.bpy.data.materials.new(f"gpnet_material_{len(self.materials)}")
            mat.use_nodes = True
            bsdf = mat.node_tree.nodes.get("Principled BSDF")
            colour = tuple(srgb_to_linear(float(v)) for v in rgba[:3]) + (1.0,)
            bsdf.inputs["Base Color"].default_value = colour
            bsdf.inputs["Roughness"].default_value = float(roughness)
            mat.diffuse_color = colour
            self.materials[key] = mat
        return mat

    def _table(self, s: dict) -> None:
        bpy = self.bpy
        if self.table is not None:
            mesh = self.table.data
            bpy.data.objects.remove(self.table)
            bpy.data.meshes.remove(mesh)
            self.table = None
        if not s["table"]:
            return
        h = float(s["table_half_extent"])
        mesh = bpy.data.meshes.new("gpnet_table")
        mesh.from_pydata([(-h, -h, 0.0), (h, -h, 0.0), (h, h, 0.0), (-h, h, 0.0)], [], [(0, 1, 2, 3)])
        mesh.update()
        mesh.materials.append(self._material(s["table_rgba"], s.get("table_roughness", 0.8)))
        table = bpy.data.objects.new("gpnet_table", mesh)
        table.pass_index = TABLE_INDEX
        self.scene.collection.objects.link(table)
        self.table = table

    # -- meshes and bodies ---------------------------------------------------------------
    def load_mesh(self, key: str, path: str) -> None:
        import numpy as np

        with np.load(path, allow_pickle=False) as data:
            vertices = np.ascontiguousarray(data["vertices"], dtype=np.float32)
            faces = np.ascontiguousarray(data["faces"], dtype=np.int32)
        mesh = self.bpy.data.meshes.new(f"gpnet_mesh_{len(self.meshes)}")
        n_faces = len(faces)
        mesh.vertices.add(len(vertices))
        mesh.vertices.foreach_set("co", vertices.ravel())
        mesh.loops.add(3 * n_faces)
        mesh.loops.foreach_set("vertex_index", faces.ravel())
        mesh.polygons.add(n_faces)
        mesh.polygons.foreach_set("loop_start", np.arange(0, 3 * n_faces, 3, dtype=np.int32))
        mesh.update(calc_edges=True)
        mesh.materials.append(None)
        old = self.meshes.pop(key, None)
        if old is not None:
            self.bpy.data.meshes.remove(old)
        self.meshes[key] = mesh

    def place(self, bodies: list, keep: list) -> None:
        from mathutils import Matrix

        bpy = self.bpy
        for obj in self.objects:
            bpy.data.objects.remove(obj)
        self.objects = []
        for key in [k for k in self.meshes if k not in set(keep)]:
            bpy.data.meshes.remove(self.meshes.pop(key))
        for index, body in enumerate(bodies):
            obj = bpy.data.objects.new(f"gpnet_body_{index}", self.meshes[body["mesh"]])
            obj.matrix_world = Matrix(body["matrix"])
            obj.pass_index = BODY_OFFSET + index
            # The mesh has one empty material slot; each object links its own material to it.
            obj.material_slots[0].link = "OBJECT"
            obj.material_slots[0].material = self._material(body["rgba"], body.get("roughness", 0.5))
            self.scene.collection.objects.link(obj)
            self.objects.append(obj)

    # -- views ---------------------------------------------------------------------------
    def render_view(self, view: dict, exr_path: str) -> None:
        import numpy as np
        from mathutils import Matrix

        scene, cam = self.scene, self.camera.data
        scene.render.resolution_x = int(view["resolution_x"])
        scene.render.resolution_y = int(view["resolution_y"])
        cam.lens = float(view["lens"])
        cam.sensor_width = float(view["sensor_width"])
        cam.shift_x, cam.shift_y = float(view["shift_x"]), float(view["shift_y"])
        self.camera.matrix_world = Matrix(view["matrix_world"])
        scene.render.filepath = exr_path
        self.bpy.ops.render.render(write_still=True)
        channels = read_exr(exr_path)
        os.unlink(exr_path)
        prefix = scene.view_layers[0].name + "."
        z = channels[prefix + "Depth.Z"]
        index_name = next(prefix + n for n in ("Object Index.X", "IndexOB.X") if prefix + n in channels)
        index = np.rint(channels[index_name]).astype(np.int32)
        rgb = np.stack([channels[prefix + f"Combined.{c}"] for c in "RGB"], axis=-1)
        hit = (z < NO_HIT_DEPTH) & np.isfinite(z)
        mask = np.full(z.shape, -1, dtype=np.int32)
        mask[hit & (index == TABLE_INDEX)] = -2
        bodies = hit & (index >= BODY_OFFSET)
        mask[bodies] = index[bodies] - BODY_OFFSET
        depth = np.where(mask != -1, z, 0.0).astype(np.float32)
        tmp = view["out"] + ".part.npz"
        np.savez(tmp, depth=depth, rgb=srgb_encode(rgb), mask=mask)
        os.replace(tmp, view["out"])

    def handle(self, request: dict) -> None:
        self.apply_settings(request["settings"])
        for key, path in request.get("meshes", {}).items():
            self.load_mesh(key, path)
        self.place(request["bodies"], request.get("keep", list(self.meshes)))
        for i, view in enumerate(request["views"]):
            self.render_view(view, os.path.join(os.path.dirname(view["out"]), f"view_{i}.exr"))


def main() -> int:
    answers = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)  # Blender's (and Cycles') prints go to stderr, never into the answers
    sys.stdout = sys.stderr

    def answer(obj: dict) -> None:
        answers.write(json.dumps(obj) + "\n")
        answers.flush()

    try:
        worker = Worker()
        import bpy

        answer({"ready": True, "blender": bpy.app.version_string, "python": sys.version.split()[0]})
    except Exception as exc:  # bpy missing or broken: say so in one line
        answer({"ready": False, "error": f"{type(exc).__name__}: {exc}"})
        return 1
    for line in sys.stdin:
        if not line.strip():
            continue
        try:
            worker.handle(json.loads(line))
            answer({"ok": True})
        except Exception as exc:
            traceback.print_exc()
            answer({"ok": False, "error": f"{type(exc).__name__}: {exc}"})
    if len(sys.argv) > 1:
        shutil.rmtree(sys.argv[1], ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
