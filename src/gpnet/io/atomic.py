"""Atomic writes: a temporary sibling is written, flushed, then renamed into place.

A reader never sees a half-written file or folder: either the old content (or nothing)
or the complete new one.  Interrupted writes leave only ``*.tmp*`` siblings, which are
ignored by every reader and removed by the next write to the same path.

Rules every write here keeps (the command-level rule is :mod:`gpnet.io.outputs`):

* the finished file or folder gets the permissions of a plain ``open``/``mkdir``: 0666 /
  0777 less the process umask (``mkstemp``/``mkdtemp`` alone would give 0600 / 0700);
* an existing path of another kind is never replaced: a file never replaces a folder, a
  device or other special file, and a folder never replaces a file (:class:`OutputError`);
* parent folders created for the write are removed again when the write fails.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Iterator

from gpnet.errors import OutputError


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def current_umask() -> int:
    """The process umask (read from /proc where possible: ``os.umask`` must set it to read it)."""
    with contextlib.suppress(OSError, ValueError):
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _honour_umask(path: str | os.PathLike, folder: bool = False) -> None:
    os.chmod(path, (0o777 if folder else 0o666) & ~current_umask())


def _kind(path: Path) -> str:
    """``missing``, ``file``, ``folder`` or ``special`` (device, FIFO, socket, broken link)."""
    import stat

    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return "special" if os.path.islink(path) else "missing"
    except NotADirectoryError:
        return "missing"  # a parent is a file: reported by _make_parents
    if stat.S_ISREG(mode):
        return "file"
    if stat.S_ISDIR(mode):
        return "folder"
    return "special"


def _refuse_other_kind(path: Path, wanted: str) -> None:
    """Raise :class:`OutputError` when ``path`` exists and is not a ``wanted`` (file or folder)."""
    kind = _kind(path)
    if kind in ("missing", wanted):
        return
    if kind == "special":
        raise OutputError(f"{path}: is a device, pipe or other special file (or a broken link), not a "
                          f"{'regular file' if wanted == 'file' else 'folder'}; refusing to write there")
    raise OutputError(f"{path}: is a {kind}, not a {wanted}; refusing to replace it")


def _make_parents(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; return the ones created (deepest last)."""
    missing = []
    probe = folder
    while not probe.exists():
        if os.path.islink(probe):
            raise OutputError(f"{probe}: is a broken link, not a folder")
        missing.append(probe)
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise OutputError(f"{probe}: is not a folder, so nothing can be written under it")
    created = []
    try:
        for item in reversed(missing):
            item.mkdir()
            created.append(item)
    except FileExistsError:  # made meanwhile by someone else: fine if it is a folder
        if not created and missing and missing[-1].is_dir():
            return _make_parents(folder)
        _remove_created(created)
        raise OutputError(f"{folder}: cannot create the folder (a file is in the way)") from None
    except BaseException:
        _remove_created(created)
        raise
    return created


def _remove_created(created: list[Path]) -> None:
    """Remove the folders :func:`_make_parents` made, when they are (still) empty."""
    for item in reversed(created):
        with contextlib.suppress(OSError):
            item.rmdir()


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "wb") -> Iterator[Any]:
    """Open a temporary file next to ``path``; rename it onto ``path`` on success.

    On an exception the temporary file is removed and ``path`` is untouched.
    """
    with atomic_path(path) as tmp:
        with open(tmp, mode) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary file path next to ``path`` (for libraries that open files
    themselves, e.g. h5py or trimesh); it is renamed onto ``path`` on success."""
    path = Path(path)
    _refuse_other_kind(path, "file")
    created = _make_parents(path.parent)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=path.parent)
    except BaseException:
        _remove_created(created)
        raise
    os.close(fd)
    try:
        yield Path(tmp)
        _honour_umask(tmp)
        _refuse_other_kind(path, "file")  # it may have appeared meanwhile
        os.replace(tmp, path)
        _fsync_dir(path.parent)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        _remove_created(created)
        raise


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    with atomic_write(path, "wb") as handle:
        handle.write(data)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def write_json(path: str | os.PathLike, data: Any) -> None:
    """Write ``data`` as indented, key-sorted JSON, atomically."""
    atomic_write_text(path, json.dumps(data, indent=2, sort_keys=True) + "\n")


@contextlib.contextmanager
def atomic_directory(path: str | os.PathLike, overwrite: bool = True) -> Iterator[Path]:
    """Build a folder under a temporary name and rename it onto ``path`` on success.

    If ``path`` exists and ``overwrite`` is true it is replaced (the old folder is moved
    aside first, then deleted), so an interrupted run leaves either the old or the new
    complete folder, never a mixture.  A file, device or other special file at ``path`` is
    never replaced (:class:`OutputError`).
    """
    path = Path(path)
    _refuse_other_kind(path, "folder")
    created = _make_parents(path.parent)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
        _honour_umask(tmp, folder=True)
    except BaseException:
        _remove_created(created)
        raise
    try:
        yield tmp
        _refuse_other_kind(path, "folder")
        if path.exists():
            if not overwrite:
                raise OutputError(f"{path}: already exists; refusing to replace it")
            old = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".old.tmp", dir=path.parent))
            os.replace(path, old / "content")
            try:
                os.replace(tmp, path)
            except BaseException:
                os.replace(old / "content", path)  # put the old folder back
                shutil.rmtree(old, ignore_errors=True)
                raise
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, path)
        _fsync_dir(path.parent)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        _remove_created(created)
        raise


def remove_stale_temporaries(folder: str | os.PathLike) -> int:
    """Delete ``.*.tmp*`` leftovers of interrupted writes in ``folder``; return the count."""
    folder = Path(folder)
    count = 0
    if not folder.is_dir():
        return 0
    for entry in folder.iterdir():
        if entry.name.startswith(".") and ".tmp" in entry.name:
            if entry.is_dir():
                shutil.rmtree(entry, ignore_errors=True)
            else:
                with contextlib.suppress(FileNotFoundError):
                    entry.unlink()
            count += 1
    return count
