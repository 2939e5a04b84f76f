"""Object ingestion: any mesh -> a simulation-ready object folder.

Pipeline (one module each): :mod:`~gpnet.objects.loading` (read, strict clean-up, reject),
:mod:`~gpnet.objects.repair` (repair what the clean-up refuses, with measured fidelity),
:mod:`~gpnet.objects.normalise` (the seed's size rule, the object frame),
:mod:`~gpnet.objects.physics` (mass, COM, inertia), :mod:`~gpnet.objects.decompose`
(convex collision parts, cached), :mod:`~gpnet.objects.urdf` (file writers) and the façade
:mod:`~gpnet.objects.prepare`.  :mod:`~gpnet.objects.synth` generates the embedded default
objects and :mod:`~gpnet.objects.bundled` writes them as the default set;
:mod:`~gpnet.objects.pybullet_data` lists pybullet's own.

Object frame: the normalised mesh with its axis-aligned bounding-box centre at the
origin, axes of the source (see :mod:`gpnet.objects.prepare`).

``gpnet.objects.prepare(inputs, out, ...)`` is the library call of ``gpnet objects prepare``
(:func:`gpnet.objects.run.prepare_objects`: meshes and folders in, a folder of prepared
objects out); the module :mod:`gpnet.objects.prepare` is itself that callable, and still the
module (``prepare.prepare`` prepares one mesh, ``prepare.prepare_batch`` yields per source).
"""

from gpnet.objects.loading import load_mesh
from gpnet.objects.repair import RepairResult, repair_solid
from gpnet.objects.prepare import (
    ObjectConfig,
    PreparedObject,
    PrepareResult,
    load_prepared,
    prepare_batch,
    prepare_object,
)
from gpnet.objects.synth import CATEGORIES, SynthObject, synthesize, synthesize_objects

__all__ = [
    "CATEGORIES",
    "ObjectConfig",
    "PrepareResult",
    "PreparedObject",
    "RepairResult",
    "load_mesh",
    "load_prepared",
    "prepare_batch",
    "prepare_object",
    "repair_solid",
    "SynthObject",
    "synthesize",
    "synthesize_objects",
]

from gpnet._callable import make_callable  # noqa: E402

make_callable("gpnet.objects.prepare", "gpnet.objects.run:prepare_objects")
