"""Pass rates of inference's friction-cone filter on annotated grasps, per object category.

    python benchmarks/friction_cone.py DATASET [--half-angle 30] [--neighbours 16] [--max-views N] [--tolerance M] [--normal-radius M] [--any-facing]

For every view of a dataset made by ``gpnet generate`` and every *successful* annotated
grasp of that view's scene, each of the grasp's two contacts that the view saw (an observed
point within the label radius, 3.5 mm, and the contact's own surface facing the camera: its
annotated outward normal points to the camera's side) is checked the way ``gpnet.model.inference``
checks a decoded grasp: is the closing axis from that observed point to the grasp's centre
within ``--half-angle`` of the inward PCA normal there?  Every annotated grasp is inside
both friction cones of the *mesh* by construction, so the filter should pass nearly all of
them; what it rejects is the cost of estimating normals from one view.

Why the facing test: next to an edge the nearest observed point may lie on another face
while the contact's own face is turned away from the camera (a box's hidden side face);
no normal estimated from that view can be the contact's, so such a contact was not seen.
``--any-facing`` counts those as seen too (the definition before session 12).

Printed per category (the object id's prefix, e.g. ``bowl`` for ``bowl-s0-001``): checked
contacts and the share that passes with normals oriented towards the view's camera (what
inference does when the camera is known) and away from the cloud's centroid (the fallback
for a bare cloud); and the grasps with a visible contact and the share with at least one
passing contact (the network may decode a grasp from either of its contacts).
``--tolerance`` is inference's ``PredictConfig.friction_cone_tolerance`` (the cone's apex
widened by that radius, see :func:`gpnet.model.inference.inside_friction_cone`; default:
inference's default, the label radius; 0 for the strict cone).

The last column checks the *annotated* closing axis (contact → centre of the annotation)
at the observed point with the camera-oriented normal: it separates the normal's error
from the observed point's offset from the contact (up to the label radius), which tilts the
axis from that point to the centre a lot on narrow grasps (a bowl's or a glass's wall pinched
between the fingers) but not the axis the network would decode there.
"""

from __future__ import annotations

import argparse
import collections
from pathlib import Path

import numpy as np

def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    from gpnet.data.labels import LabelConfig
    from gpnet.model.inference import PredictConfig

    parser.add_argument("dataset", type=Path)
    parser.add_argument("--half-angle", type=float, default=30.0)
    parser.add_argument("--neighbours", type=int, default=16)
    parser.add_argument("--tolerance", type=float, default=PredictConfig.friction_cone_tolerance,
                        help="m, the cone apex's lateral slack (0: the strict cone)")
    parser.add_argument("--normal-radius", type=float, default=PredictConfig.normal_radius,
                        help="m, inference's normal_radius (where the contact's cone fails, the best-aligned normal this close)")
    parser.add_argument("--max-views", type=int, default=0, help="views per object (0: all)")
    parser.add_argument("--any-facing", action="store_true",
                        help="count a contact as seen whatever way its surface faces the camera")
    args = parser.parse_args()

    import torch
    from scipy.spatial import cKDTree

    from gpnet.data.reader import GraspViewDataset
    from gpnet.model.inference import cone_inward_normals, inside_friction_cone

    def passes(cloud, index, targets, camera_position=None):
        inward = cone_inward_normals(cloud, index, targets, args.half_angle, args.tolerance, args.normal_radius,
                                     args.neighbours, camera_position)
        return inside_friction_cone(cloud, index, targets, args.half_angle, tolerance=args.tolerance, inward=inward)

    dataset = GraspViewDataset(args.dataset, split="all")
    # per category: checked contacts, passing (camera), passing (centroid); grasps with a
    # visible contact, grasps with a passing one (camera), (centroid); contacts whose
    # annotated axis passes (camera)
    totals = collections.defaultdict(lambda: np.zeros(7, np.int64))
    seen_views = collections.Counter()
    for item, (object_id, view) in enumerate(dataset.index):
        if args.max_views and seen_views[object_id] >= args.max_views:
            continue
        seen_views[object_id] += 1
        points, scene, camera = dataset.observed_view(object_id, view, item)
        gt = dataset._ground_truth(object_id)
        keep = (gt["scene"] == scene) & gt["success"]
        if len(points) < 16 or not keep.any():
            continue
        contacts, centres = gt["contacts"][keep], gt["centres"][keep]          # (G, 2, 3), (G, 3)
        distance, nearest = cKDTree(points).query(contacts.reshape(-1, 3))
        visible = distance <= LabelConfig.contact_tolerance   # the label radius
        if not args.any_facing:   # and its own surface (outward normal, world frame) faces the camera
            flat = contacts.reshape(-1, 3)
            visible &= ((np.asarray(camera.position) - flat) * gt["normals"][keep].reshape(-1, 3)).sum(-1) > 0
        if not visible.any():
            continue
        index = torch.as_tensor(nearest[visible])
        targets = torch.as_tensor(np.repeat(centres, 2, axis=0)[visible])
        cloud = torch.as_tensor(points)
        with_camera = passes(cloud, index, targets, np.asarray(camera.position))
        without = passes(cloud, index, targets)
        # the annotation's own axis, moved to the observed point: centre target p + (c − contact)
        own_axis = torch.as_tensor(points[nearest[visible]] + np.repeat(centres, 2, axis=0)[visible]
                                   - contacts.reshape(-1, 3)[visible])
        annotated = passes(cloud, index, own_axis, np.asarray(camera.position))
        grasp_of = np.repeat(np.arange(len(centres)), 2)[visible]
        per_grasp = [np.bincount(grasp_of, weights=ok.numpy().astype(float), minlength=len(centres)) > 0
                     for ok in (with_camera, without)]
        category = object_id.split("-")[0]
        totals[category] += [int(visible.sum()), int(with_camera.sum()), int(without.sum()),
                             len(np.unique(grasp_of)), int(per_grasp[0].sum()), int(per_grasp[1].sum()),
                             int(annotated.sum())]
    print(f"{'':12s}{'contacts':>10s}{'camera':>9s}{'centroid':>10s}   {'grasps':>8s}{'camera':>9s}{'centroid':>10s}"
          f"   {'annotated axis':>15s}")
    for category in sorted(totals) + ["all"]:
        row = sum(totals.values()) if category == "all" else totals[category]
        n, nc = max(row[0], 1), max(row[3], 1)
        print(f"{category:12s}{row[0]:10d}{100 * row[1] / n:8.1f}%{100 * row[2] / n:9.1f}%   "
              f"{row[3]:8d}{100 * row[4] / nc:8.1f}%{100 * row[5] / nc:9.1f}%   {100 * row[6] / n:14.1f}%")


if __name__ == "__main__":
    main()
