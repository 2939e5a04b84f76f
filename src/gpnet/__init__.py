"""gpnet: a grasp-dataset factory and the Grasp Proposal Network (GPNet, NeurIPS 2020).

The package reads like the pipeline::

    objects -> sampling -> quality -> sim -> render -> data -> model -> evaluate -> viz

Every stage is a module (or small subpackage) of pure array functions with a thin façade,
one validated config dataclass, and I/O only in :mod:`gpnet.io` and the file readers and
writers of each stage.  The grasp frame convention is written once, in :mod:`gpnet.grasp`.
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__", "predict"]


def predict(*args, **kwargs):
    """Predict ranked grasps from one view; see :func:`gpnet.model.inference.predict`."""
    from gpnet.model.inference import predict as _predict

    return _predict(*args, **kwargs)
