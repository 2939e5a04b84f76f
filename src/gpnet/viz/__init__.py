"""Pictures of grasps: gripper markers, offscreen PNGs and an interactive web viewer.

* :mod:`gpnet.viz.markers`: marker geometry from the gripper description, score/outcome colours.
* :mod:`gpnet.viz.render_png`: matplotlib (Agg) PNGs of grasps on a mesh and a point cloud.
* :mod:`gpnet.viz.web`: a viser viewer on localhost (optional extra ``viewer``).

Compute code never imports this package.
"""
