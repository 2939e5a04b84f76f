"""The dataset factory and its data: schema, writer, reader, clean-up, interop.

* :mod:`~gpnet.data.schema` — the documented, versioned on-disk format.
* :mod:`~gpnet.data.records` — :class:`ObjectRecord` and its HDF5 reader/writer.
* :mod:`~gpnet.data.pipeline` — one object through every stage.
* :mod:`~gpnet.data.factory` — ``gpnet generate``: resume, workers (local pool or Ray), manifest.
* :mod:`~gpnet.data.cleanup` — near-duplicate removal.
* :mod:`~gpnet.data.reader` — :class:`GraspViewDataset` (PyTorch) over views.
* :mod:`~gpnet.data.labels` — per-view training targets (method §3).
* :mod:`~gpnet.data.info`, :mod:`~gpnet.data.interop` — statistics, ACRONYM / GPNet layouts.

Heavy modules (the factory pulls in every stage; the reader pulls in torch) are imported
on use, so ``import gpnet.data`` stays light.
"""

from gpnet.data.records import DatasetError, ObjectRecord, read_record, write_record
from gpnet.data.schema import SCHEMA_VERSION

__all__ = ["DatasetError", "ObjectRecord", "SCHEMA_VERSION", "read_record", "write_record", "GraspViewDataset"]


def __getattr__(name: str):
    if name == "GraspViewDataset":
        from gpnet.data.reader import GraspViewDataset

        return GraspViewDataset
    raise AttributeError(name)
