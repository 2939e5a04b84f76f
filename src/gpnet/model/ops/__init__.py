"""PointNet++ operations in pure PyTorch (no compiled extension; the same code on CPU and CUDA).

Each op lives in its own file together with a slow, obviously-correct ``*_naive`` twin that
the tests compare it against.  Layout is channel-last throughout: points ``(B, N, 3)``,
features ``(B, N, C)``.
"""

from gpnet.model.ops.ball_query import ball_query, ball_query_naive
from gpnet.model.ops.farthest_point_sample import farthest_point_sample, farthest_point_sample_naive
from gpnet.model.ops.group_points import group_points, group_points_naive
from gpnet.model.ops.normals import estimate_normals, estimate_normals_naive, nearest_indices
from gpnet.model.ops.three_nn_interpolate import three_nn_interpolate, three_nn_interpolate_naive, three_nn_weights

__all__ = [
    "ball_query",
    "ball_query_naive",
    "farthest_point_sample",
    "farthest_point_sample_naive",
    "estimate_normals",
    "estimate_normals_naive",
    "group_points",
    "group_points_naive",
    "nearest_indices",
    "three_nn_interpolate",
    "three_nn_interpolate_naive",
    "three_nn_weights",
]
