"""``gpnet.data.GraspViewDataset``: a PyTorch ``Dataset`` over the views of a gpnet dataset.

Each item is one view of one object (method §3): the object cloud the network sees and the
object's ground truth in the same (world, scene) frame::

    points       (P, 3) float32   object cloud: table removed (z > 0.002), cropped to the
                                  GPNet workspace, optional depth noise (m, world frame)
    gt_contacts  (G, 2, 3) float32  contacts c1, c2 of the scene's annotated grasps
    gt_centres   (G, 3) float32   contact midpoints
    gt_cos       (G,) float32     cos θ (pitch)
    gt_success   (G,) bool        physics outcome == success
    object_id    str;  view  int (index into the object's views);  scene  int

The per-(point, anchor) training targets (visible contacts mapped from ground-truth
contacts within 0.0035 m, up to 9 successful cos θ per contact, antipodal labels) are
computed from these by :func:`gpnet.data.labels` inside the model's training step.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch.utils.data

from gpnet.data.records import DatasetError, read_header, read_record, read_view
from gpnet.data.splits import read_splits
from gpnet.errors import GpnetError


class GraspViewDataset(torch.utils.data.Dataset):
    """Views of a dataset's objects in one split (``train``, ``test`` or ``all``).

    Args:
        root: dataset folder (``gpnet generate --out``).
        split: ``train``/``test`` from ``splits.json``, or ``all``.
        object_ids: explicit object ids (overrides ``split``).
        cloud: :class:`gpnet.render.CloudConfig` (crop, table threshold; sampling ignored here).
        noise: optional :class:`gpnet.render.DepthNoise` applied to depth before back-projection.
        seed: seed of the noise (item ``i`` uses ``(seed, i)``, so items are reproducible).
    """

    def __init__(self, root: str | os.PathLike, split: str = "train", object_ids: list[str] | None = None,
                 cloud=None, noise=None, seed: int = 0) -> None:
        from gpnet.render import CloudConfig

        self.root = Path(root)
        if not (self.root / "objects").is_dir():
            raise DatasetError(f"{self.root}: not a gpnet dataset (no objects/ folder)")
        if object_ids is None:
            if split == "all":
                object_ids = sorted(p.stem for p in (self.root / "objects").glob("*.h5"))
            elif split in ("train", "test"):
                object_ids = read_splits(self.root)[split]
            else:
                raise GpnetError(f"split must be 'train', 'test' or 'all', got {split!r}")
        self.object_ids = list(object_ids)
        self.cloud = cloud or CloudConfig()
        self.noise = noise
        self.seed = int(seed)
        self.index: list[tuple[str, int]] = []
        self._gt: dict[str, dict[str, np.ndarray]] = {}  # object id -> candidates (small, no images)
        for object_id in self.object_ids:
            path = self._path(object_id)
            read_header(path)  # fail early, naming the file, if it is missing or corrupt
            import h5py

            with h5py.File(path, "r") as f:
                n_views = int(f["views/extrinsics"].shape[0])
            self.index.extend((object_id, v) for v in range(n_views))

    def _path(self, object_id: str) -> Path:
        return self.root / "objects" / f"{object_id}.h5"

    def __len__(self) -> int:
        return len(self.index)

    def _ground_truth(self, object_id: str) -> dict[str, np.ndarray]:
        if object_id not in self._gt:
            self._gt[object_id] = read_record(self._path(object_id), with_images=False).candidates
        return self._gt[object_id]

    def camera(self, view: dict):
        from gpnet.render import Camera, Intrinsics

        fx, fy, cx, cy = view["intrinsics"]
        return Camera(Intrinsics(fx, fy, cx, cy, view["width"], view["height"]), view["extrinsics"])

    def observed_points(self, object_id: str, view_index: int, item: int = 0) -> tuple[np.ndarray, int]:
        """``(P, 3)`` float64 world-frame cloud of one view (table removed, cropped) and its scene."""
        points, scene, _ = self.observed_view(object_id, view_index, item)
        return points, scene

    def observed_view(self, object_id: str, view_index: int, item: int = 0):
        """:meth:`observed_points` and the view's :class:`gpnet.render.Camera` (intrinsics,
        world ← camera pose), from one read of the view."""
        from gpnet.render import apply_depth_noise, backproject, workspace_mask

        view = read_view(self._path(object_id), view_index)
        camera = self.camera(view)
        depth = view["depth"]
        if self.noise is not None:
            rng = np.random.default_rng([self.seed, item])
            depth = apply_depth_noise(depth, self.noise, rng)
        points = backproject(depth, camera, "world")
        points = points[points[:, 2] > self.cloud.table_z]
        points = points[workspace_mask(points, self.cloud)]
        return points, int(view["scene"]), camera

    def __getitem__(self, item: int) -> dict:
        object_id, view_index = self.index[item]
        points, scene = self.observed_points(object_id, view_index, item)
        gt = self._ground_truth(object_id)
        sel = gt["scene"] == scene
        return {
            "points": points.astype(np.float32),
            "gt_contacts": gt["contacts"][sel].astype(np.float32),
            "gt_centres": gt["centres"][sel].astype(np.float32),
            "gt_cos": np.cos(gt["pitches"][sel]).astype(np.float32),
            "gt_success": gt["success"][sel].astype(bool),
            "object_id": object_id,
            "view": view_index,
            "scene": scene,
        }
