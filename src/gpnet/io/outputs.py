"""The rule for outputs, written once and used by every command that writes.

A command

1. never replaces an existing path of another kind: a file output never replaces a
   folder, a folder output never replaces a file;
2. never writes into a device, pipe, socket or other special file (nor through a broken
   link);
3. refuses a non-empty folder that is not its own output unless the user asked to replace
   it (``overwrite``).  What counts as its own output is the command's business (``own``:
   e.g. "holds ``render.json``", or "is made only of a dataset's entries"); a folder holding
   only leftovers of interrupted writes (``.*.tmp*``) counts as empty;
4. leaves nothing behind when it fails: a folder it created (or emptied, or moved aside to
   replace) is removed (restored) again, unless the failed run already wrote something the
   command documents as resumable (``keep``);
5. creates files and folders with the umask's permissions (:mod:`gpnet.io.atomic`).

Check up front (:func:`check_output_file`, :func:`check_output_folder`), before any heavy
work, so a bad ``--out`` fails in milliseconds; :func:`output_folder` wraps a command that
writes many files into a folder; the atomic writers re-check rules 1-2 when they rename.
"""

from __future__ import annotations

import contextlib
import fnmatch
import os
import shutil
import tempfile
from pathlib import Path
from typing import Callable, Iterator, Optional

from gpnet.errors import OutputError
from gpnet.io.atomic import _kind, _make_parents, _refuse_other_kind, _remove_created

Predicate = Callable[[Path], bool]

#: How a library call asks for a replacement (the CLI says ``--overwrite``).
OVERWRITE_HINT = "pass overwrite=True to replace it"


def _is_leftover(name: str) -> bool:
    return name.startswith(".") and ".tmp" in name


def visible_entries(folder: Path) -> list[Path]:
    """The entries of ``folder`` other than leftovers of interrupted writes."""
    return [e for e in Path(folder).iterdir() if not _is_leftover(e.name)]


def made_of(*patterns: str) -> Predicate:
    """A predicate: every entry of the folder matches one of the glob ``patterns``."""

    def own(folder: Path) -> bool:
        return all(any(fnmatch.fnmatch(e.name, p) for p in patterns) for e in visible_entries(folder))

    return own


def holds(*names: str) -> Predicate:
    """A predicate: the folder holds every one of ``names``."""
    return lambda folder: all((Path(folder) / n).exists() for n in names)


def _check_ancestors(path: Path) -> None:
    probe = path.parent
    while not os.path.lexists(probe) and probe.parent != probe:
        probe = probe.parent
    if os.path.lexists(probe) and not probe.is_dir():
        raise OutputError(f"{path}: {probe} is not a folder, so nothing can be written under it")


def check_output_file(path: str | os.PathLike) -> Path:
    """Rules 1-2 for a file output: ``path`` is missing or a regular file (replaced
    atomically), and its parent is (or can be made) a folder."""
    path = Path(path)
    _refuse_other_kind(path, "file")
    _check_ancestors(path)
    return path


def check_output_folder(path: str | os.PathLike, *, overwrite: bool = False, own: Optional[Predicate] = None,
                        what: str = "this command's output", hint: str = "") -> str:
    """Rules 1-3 for a folder output; returns its state: ``missing``, ``empty``, ``own``
    (a non-empty folder ``own`` accepts) or ``foreign`` (any other non-empty folder, only
    with ``overwrite``).

    ``what`` names the command's own output in the message ("a gpnet dataset"); ``hint``
    says how to ask for a replacement (e.g. "pass --overwrite to replace it").
    """
    path = Path(path)
    _refuse_other_kind(path, "folder")
    _check_ancestors(path)
    if _kind(path) == "missing":
        return "missing"
    try:
        entries = visible_entries(path)
    except OSError as exc:
        raise OutputError(f"{path}: cannot list the folder ({exc.strerror or exc})") from None
    if not entries:
        return "empty"
    if own is not None and own(path):
        return "own"
    if overwrite:
        return "foreign"
    more = f", or {hint}" if hint else ""
    raise OutputError(f"{path}: is a non-empty folder that is not {what}; refusing to write into it "
                      f"(choose a new or empty folder{more})")


def _succeeded(exc: BaseException) -> bool:
    """A clean exit raised as an exception (``typer.Exit(0)``, ``SystemExit(0)``)."""
    if isinstance(exc, SystemExit):
        return exc.code in (None, 0)
    code = getattr(exc, "exit_code", None)
    return code == 0 and type(exc).__name__ == "Exit"


def _clear(folder: Path) -> None:
    for entry in folder.iterdir():
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                entry.unlink()


@contextlib.contextmanager
def output_folder(path: str | os.PathLike, *, overwrite: bool = False, own: Optional[Predicate] = None,
                  what: str = "this command's output", hint: str = "", replace: bool = False,
                  keep: Optional[Predicate] = None) -> Iterator[Path]:
    """Write a command's output folder in place, under rules 1-4.

    * a missing folder is created (with its parents);
    * an ``own`` folder is written into (resumed), unless ``replace`` (the command always
      replaces its output) or ``overwrite`` (the user asked for a fresh one): then it is
      moved aside, like a ``foreign`` folder with ``overwrite``, and deleted on success;
    * on failure (an exception, or a non-zero ``typer.Exit``/``SystemExit``) a folder this
      run created is removed and what was moved aside is put back, an emptied one emptied
      again, unless ``keep(path)`` says the failed run left resumable work (then that stays,
      and what was moved aside is deleted: the user asked to replace it).
    """
    path = Path(path)
    state = check_output_folder(path, overwrite=overwrite, own=own, what=what, hint=hint)
    aside: Optional[Path] = None
    if state == "foreign" or (state == "own" and (replace or overwrite)):
        created = _make_parents(path.parent)
        aside = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".old.tmp", dir=path.parent))
        os.replace(path, aside / "content")
        state = "missing"
    else:
        created = []
    if state == "missing":
        try:
            created += _make_parents(path)
        except BaseException:
            if aside is not None:
                os.replace(aside / "content", path)
                shutil.rmtree(aside, ignore_errors=True)
            raise
    try:
        yield path
    except BaseException as exc:
        if not _succeeded(exc):
            _undo(path, state, aside, created, keep)
            raise
        _drop(aside)
        raise
    _drop(aside)


def _drop(aside: Optional[Path]) -> None:
    if aside is not None:
        shutil.rmtree(aside, ignore_errors=True)


def _undo(path: Path, state: str, aside: Optional[Path], created: list[Path], keep: Optional[Predicate]) -> None:
    kept = keep is not None and path.is_dir() and keep(path)
    if state == "missing" and not kept:
        shutil.rmtree(path, ignore_errors=True)
        if aside is not None:
            os.replace(aside / "content", path)
            aside.rmdir()
            aside = None
        _remove_created([c for c in created if c != path])
    elif state == "empty" and not kept and path.is_dir():
        _clear(path)
    _drop(aside)
