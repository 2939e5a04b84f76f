"""Exceptions that carry a one-line, user-facing message.

The CLI prints ``str(error)`` of any :class:`GpnetError` on one line and exits non-zero;
library code raises these (never a bare traceback from deep inside a dependency) for bad
input: missing files, corrupt meshes, NaN points, wrong shapes, bad configs.
"""

from __future__ import annotations

from pathlib import Path


class GpnetError(Exception):
    """Base class: a problem the user can fix, described in one line."""


class ConfigError(GpnetError, ValueError):
    """A config value is out of range or of the wrong type."""


class InputError(GpnetError, ValueError):
    """Array input of the wrong shape, dtype or with non-finite values."""


class MeshError(GpnetError):
    """A mesh file is missing, unreadable, or cannot be repaired."""


class FileFormatError(GpnetError):
    """A file does not follow its documented format (message names file and line)."""


class OutputError(GpnetError):
    """An output path cannot be written: it is of another kind (a file where a folder is
    wanted, or the reverse), a device or other special file, or a non-empty folder that is
    not this command's own output (see :mod:`gpnet.io.outputs`)."""


class BatchError(GpnetError):
    """Some items of a batch (objects of a dataset, meshes to prepare) failed; the others were
    done and kept.  ``result`` is what the call would have returned, ``failures`` the
    ``{item: reason}`` of the failed ones; the message names the first few."""

    def __init__(self, what: str, failures: dict, total: int, result=None):
        self.failures = dict(failures)
        self.result = result
        shown = "; ".join(f"{k}: {v}" for k, v in list(self.failures.items())[:3])
        more = f" (and {len(self.failures) - 3} more)" if len(self.failures) > 3 else ""
        super().__init__(f"{len(self.failures)} of {total} {what} failed: {shown}{more}")


class SetupError(GpnetError):
    """An optional component that was asked for is not installed or set up (e.g. the
    Blender renderer's Python); the message says how to set it up."""


class NoCheckpointError(GpnetError):
    """No checkpoint was named and the default one, ``path``, is not there.  ``argument`` is
    the library argument that names one and ``hint`` how to make one; a front end that spells
    the argument otherwise (the CLI's ``--checkpoint FILE``) words it with :meth:`worded`."""

    def __init__(self, path, argument: str = "checkpoint", hint: str = "train one with `gpnet train`"):
        self.path, self.argument, self.hint = Path(path), argument, hint
        super().__init__(self.worded(f"{argument}=FILE"))

    def worded(self, how: str) -> str:
        """The message with ``how`` (e.g. ``"--checkpoint FILE"``) as the way to name a file."""
        return f"no shipped checkpoint at {self.path}; pass {how} ({self.hint})"


class RunExistsError(GpnetError):
    """The run folder ``out`` already holds a run and ``resume`` was not asked for; a front
    end that spells its arguments otherwise (the CLI's ``--resume``) words it with :meth:`worded`."""

    def __init__(self, out):
        self.out = Path(out)
        super().__init__(self.worded("resume=True", "out"))

    def worded(self, resume: str, out: str) -> str:
        """The message with ``resume`` and ``out`` as the names of those two arguments."""
        return f"{self.out} already holds a run; pass {resume} to continue it or choose a new {out}"
