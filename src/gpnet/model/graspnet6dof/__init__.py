"""A 6-DOF-GraspNet-style planner (Mousavian et al., ICCV 2019), the baseline of the seed's
table 1, built from gpnet's pure-PyTorch PointNet++ ops.

* :mod:`~gpnet.model.graspnet6dof.network`: the conditional VAE (cloud + grasp → latent,
  cloud + latent → grasp) and the evaluator (cloud + grasp → success logit),
  :class:`GraspNet6DofConfig`, the gripper's control points, rotation helpers.
* :mod:`~gpnet.model.graspnet6dof.losses`: control-point L1 + KL, BCE with hard negatives.
* :mod:`~gpnet.model.graspnet6dof.train`: ``gpnet train --model graspnet6dof``.
* :mod:`~gpnet.model.graspnet6dof.planner`: sample → evaluate → gradient refinement, behind
  the planner interface of :mod:`gpnet.evaluate.planners` (``--planner graspnet6dof``).

Checkpoints use :mod:`gpnet.model.checkpoint`'s format with ``model_kind`` ``"graspnet6dof"``.
Importing this package imports torch.
"""

from gpnet.model.graspnet6dof.network import MODEL_KIND, GraspNet6Dof, GraspNet6DofConfig, prepare_cloud

__all__ = ["MODEL_KIND", "GraspNet6Dof", "GraspNet6DofConfig", "prepare_cloud"]
