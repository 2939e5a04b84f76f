"""Atomic writes and hashing (gpnet.io)."""

from __future__ import annotations

import pytest

from gpnet.io import atomic_directory, atomic_write, atomic_write_text, file_sha256, write_json
from gpnet.io.atomic import remove_stale_temporaries


def test_atomic_write_replaces_only_on_success(tmp_path):
    target = tmp_path / "a.txt"
    atomic_write_text(target, "old")
    with pytest.raises(RuntimeError):
        with atomic_write(target, "w") as handle:
            handle.write("half")
            raise RuntimeError("interrupted")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]


def test_atomic_directory_is_all_or_nothing(tmp_path):
    target = tmp_path / "obj"
    with atomic_directory(target) as tmp:
        (tmp / "x").write_text("1")
    with pytest.raises(RuntimeError):
        with atomic_directory(target) as tmp:
            (tmp / "x").write_text("2")
            raise RuntimeError("boom")
    assert (target / "x").read_text() == "1"
    with atomic_directory(target) as tmp:
        (tmp / "y").write_text("3")
    assert sorted(p.name for p in target.iterdir()) == ["y"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["obj"]


def test_stale_temporaries_are_removed(tmp_path):
    (tmp_path / ".a.txt.123.tmp").write_text("x")
    (tmp_path / ".d.tmp").mkdir()
    (tmp_path / "keep.txt").write_text("x")
    assert remove_stale_temporaries(tmp_path) == 2
    assert [p.name for p in tmp_path.iterdir()] == ["keep.txt"]


def test_json_and_hash(tmp_path):
    write_json(tmp_path / "c.json", {"b": 1, "a": [1, 2]})
    assert (tmp_path / "c.json").read_text().startswith('{\n  "a"')
    assert len(file_sha256(tmp_path / "c.json")) == 64


# ------------------------------------------------------------------ permissions, kinds, parents (issue #17)
@pytest.fixture
def umask():
    """Set the umask for one test (restored after)."""
    import os

    saved = os.umask(0o022)
    os.umask(saved)
    yield lambda mask: os.umask(mask)
    os.umask(saved)


@pytest.mark.parametrize("mask", [0o022, 0o027, 0o002, 0o077])
def test_atomic_writes_honour_the_umask(tmp_path, umask, mask):
    import os
    import stat

    from gpnet.io.atomic import atomic_path, current_umask

    umask(mask)
    assert current_umask() == mask
    atomic_write_text(tmp_path / "a.txt", "x")
    with atomic_path(tmp_path / "b.h5") as tmp:
        tmp.write_bytes(b"y")
    with atomic_directory(tmp_path / "d") as tmp:
        (tmp / "inside.txt").write_text("z")
    modes = {p.name: stat.S_IMODE(os.stat(p).st_mode) for p in tmp_path.iterdir()}
    assert modes == {"a.txt": 0o666 & ~mask, "b.h5": 0o666 & ~mask, "d": 0o777 & ~mask}


def test_atomic_writes_never_replace_another_kind(tmp_path):
    import os

    from gpnet.errors import OutputError
    from gpnet.io.atomic import atomic_path

    (tmp_path / "folder").mkdir()
    (tmp_path / "file").write_text("keep")
    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "null").symlink_to("/dev/null")
    for name in ("folder", "fifo", "null"):
        with pytest.raises(OutputError, match="refusing"):
            atomic_write_text(tmp_path / name, "x")
        with pytest.raises(OutputError, match="refusing"):
            with atomic_path(tmp_path / name) as tmp:
                tmp.write_text("x")
    for name in ("file", "fifo", "null"):
        with pytest.raises(OutputError, match="refusing"):
            with atomic_directory(tmp_path / name):
                pass
    with pytest.raises(OutputError, match="is not a folder, so nothing can be written under it"):
        atomic_write_text(tmp_path / "file" / "x.txt", "x")
    assert (tmp_path / "file").read_text() == "keep" and os.path.islink(tmp_path / "null")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fifo", "file", "folder", "null"]


def test_a_failed_write_removes_the_parents_it_made(tmp_path):
    with pytest.raises(RuntimeError):
        with atomic_write(tmp_path / "a" / "b" / "c.txt", "w") as handle:
            handle.write("x")
            raise RuntimeError
    with pytest.raises(RuntimeError):
        with atomic_directory(tmp_path / "d" / "e"):
            raise RuntimeError
    (tmp_path / "kept").mkdir()
    with pytest.raises(RuntimeError):
        with atomic_write(tmp_path / "kept" / "new" / "c.txt", "w"):
            raise RuntimeError
    assert sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*")) == ["kept"]


# ------------------------------------------------------------------ gpnet.io.outputs: the rule for outputs
def test_check_output_folder_states_and_messages(tmp_path):
    from gpnet.errors import OutputError
    from gpnet.io.outputs import check_output_file, check_output_folder, holds, made_of

    assert check_output_folder(tmp_path / "new") == "missing"
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / ".x.1234.tmp").write_text("")  # a leftover of an interrupted write
    assert check_output_folder(tmp_path / "empty") == "empty"
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "render.json").write_text("{}")
    assert check_output_folder(tmp_path / "mine", own=holds("render.json")) == "own"
    assert made_of("*.json")(tmp_path / "mine") and not made_of("*.h5")(tmp_path / "mine")
    with pytest.raises(OutputError) as error:
        check_output_folder(tmp_path / "mine", what="a dataset", hint="pass --overwrite to replace it")
    assert str(error.value) == (f"{tmp_path / 'mine'}: is a non-empty folder that is not a dataset; refusing to write "
                                "into it (choose a new or empty folder, or pass --overwrite to replace it)")
    assert check_output_folder(tmp_path / "mine", overwrite=True) == "foreign"
    assert check_output_file(tmp_path / "mine" / "x.h5") == tmp_path / "mine" / "x.h5"
    with pytest.raises(OutputError, match="is a folder, not a file"):
        check_output_file(tmp_path / "mine")


def test_output_folder_cleans_up_exactly_what_a_failed_run_made(tmp_path):
    import typer

    from gpnet.io.outputs import holds, output_folder

    def fail(path, **kwargs):
        with pytest.raises(RuntimeError):
            with output_folder(path, **kwargs) as folder:
                (folder / "half.txt").write_text("half")
                raise RuntimeError

    fail(tmp_path / "a" / "new")  # created (with its parent): removed
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "empty").mkdir()
    fail(tmp_path / "empty")  # given empty: emptied again
    assert list((tmp_path / "empty").iterdir()) == []
    old = tmp_path / "old"
    old.mkdir()
    (old / "notes.txt").write_text("mine")
    fail(old, overwrite=True)  # moved aside to be replaced: put back
    assert [p.name for p in old.iterdir()] == ["notes.txt"]
    fail(old, own=holds("notes.txt"))  # its own output, resumed: what the run wrote stays
    assert sorted(p.name for p in old.iterdir()) == ["half.txt", "notes.txt"]
    fail(tmp_path / "keep", keep=holds("half.txt"))  # resumable work stays
    assert (tmp_path / "keep" / "half.txt").is_file()
    with pytest.raises(typer.Exit):
        with output_folder(tmp_path / "exit1") as folder:
            (folder / "x").write_text("x")
            raise typer.Exit(1)
    assert not (tmp_path / "exit1").exists()
    with pytest.raises(typer.Exit):
        with output_folder(old, overwrite=True, replace=True) as folder:
            (folder / "new.txt").write_text("new")
            raise typer.Exit(0)  # a clean exit: the replacement stands
    assert [p.name for p in old.iterdir()] == ["new.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty", "keep", "old"]  # nothing moved aside is left
