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
