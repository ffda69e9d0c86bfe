"""runtime.files: a result file is the old one or the whole new one, never half, never a leftover."""

from __future__ import annotations

import os

import pytest

from runtime.files import FILE_MODE, PartialFile, atomic_write, replacing


def test_atomic_write_replaces_the_file_with_the_mode_and_leaves_nothing_beside_it(tmp_path):
    path = tmp_path / "out.md"
    path.write_text("old")
    atomic_write(path, "new é")
    assert path.read_bytes() == "new é".encode()
    assert oct(path.stat().st_mode & 0o777) == oct(FILE_MODE)
    atomic_write(path, b"\x00bytes", mode=0o600)
    assert path.read_bytes() == b"\x00bytes" and oct(path.stat().st_mode & 0o777) == oct(0o600)
    assert os.listdir(tmp_path) == ["out.md"]


def test_a_failed_rename_keeps_the_old_file_and_removes_the_temporary(tmp_path, monkeypatch):
    path = tmp_path / "out.md"
    path.write_text("old")

    def failing_replace(_src, _dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(OSError, match="disk full"):
        atomic_write(path, "new")
    assert path.read_text() == "old" and os.listdir(tmp_path) == ["out.md"]


def test_an_exception_while_writing_leaves_the_destination_untouched(tmp_path):
    path = tmp_path / "clip.gif"
    with pytest.raises(RuntimeError), replacing(path, suffix=".partial.gif") as partial:
        assert partial.temporary.endswith(".partial.gif") and os.path.dirname(partial.temporary) == str(tmp_path)
        partial.stream.write(b"half")
        raise RuntimeError("the encoder crashed")
    assert os.listdir(tmp_path) == []


def test_a_file_written_through_its_temporary_name_is_committed(tmp_path):
    path = tmp_path / "clip.gif"
    with replacing(path) as partial:
        partial.stream.close()  # an encoder opens the file by its name
        with open(partial.temporary, "wb") as stream:
            stream.write(b"GIF89a")
    assert path.read_bytes() == b"GIF89a" and os.listdir(tmp_path) == ["clip.gif"]


def test_a_partial_file_is_invisible_until_committed_and_gone_when_discarded(tmp_path):
    path = tmp_path / "trace.jsonl"
    partial = PartialFile(path)
    partial.stream.write(b"{}\n")
    assert not path.exists() and os.path.basename(partial.temporary).startswith(f".trace.jsonl-{os.getpid()}-")
    partial.discard()
    assert os.listdir(tmp_path) == []
    partial = PartialFile(path)
    partial.stream.write(b"{}\n")
    partial.commit()
    assert path.read_bytes() == b"{}\n" and os.listdir(tmp_path) == ["trace.jsonl"]
