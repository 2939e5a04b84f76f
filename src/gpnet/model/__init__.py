"""The Grasp Proposal Network (method §3) in pure PyTorch.

* :mod:`~gpnet.model.ops` — FPS, ball query, grouping, 3-NN interpolation (with naive twins).
* :mod:`~gpnet.model.backbone` — PointNet++ MSG segmentation backbone.
* :mod:`~gpnet.model.anchors`, :mod:`~gpnet.model.proposals` — grid anchors, (point, anchor)
  proposals, disc neighbourhoods, sparse pooling.
* :mod:`~gpnet.model.heads`, :mod:`~gpnet.model.network` — the heads, :class:`GPNetConfig`, :class:`GPNet`.
* :mod:`~gpnet.model.batch` — the training-data interface; :mod:`~gpnet.model.synthetic` smoke data.
* :mod:`~gpnet.model.losses`, :mod:`~gpnet.model.train` — sampling, loss, training loop (DDP).
* :mod:`~gpnet.model.inference`, :mod:`~gpnet.model.checkpoint` — ``predict`` and checkpoints.
* :mod:`~gpnet.model.graspnet6dof` — a 6-DOF-GraspNet-style baseline (conditional VAE, evaluator,
  gradient refinement) trained by ``gpnet train --model graspnet6dof``.

Importing this package imports torch; :mod:`gpnet` itself does not.
"""

from gpnet.model.network import GPNet, GPNetConfig, prepare_cloud

__all__ = ["GPNet", "GPNetConfig", "prepare_cloud", "predict"]


def predict(*args, **kwargs):
    """See :func:`gpnet.model.inference.predict`."""
    from gpnet.model.inference import predict as _predict

    return _predict(*args, **kwargs)
