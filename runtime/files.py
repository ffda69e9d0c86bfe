"""Result files written atomically: a reader sees the old file or the whole new one, never half.

Everything schemabot writes for a person to keep — recordings, episodes-file headers, reports,
figures, model files, clips, benchmark tables — goes through here: the bytes go to a temporary
file beside the destination (same directory, so the rename cannot cross file systems), which is
flushed, fsynced and renamed over it; the directory is then fsynced so the rename survives a
crash.  On any failure the temporary file is removed and the destination is left as it was.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from typing import BinaryIO

FILE_MODE = 0o644  # ours: result files are readable by others, as files written with the usual umask are
TEMPORARY_SUFFIX = ".partial"  # what an unfinished file is called (".<name>.<random>.partial")


def fsync_directory(directory: str | os.PathLike[str]) -> None:
    """Make a rename in ``directory`` durable (best effort: not every system can open a directory)."""
    with contextlib.suppress(OSError):
        descriptor = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(descriptor)
        finally:
            os.close(descriptor)


class PartialFile:
    """A file being written to a temporary path beside ``path``, until :meth:`commit` or :meth:`discard`.

    ``stream`` is the temporary file, open for binary writing (buffered); ``temporary`` its path,
    for writers that need a name (an encoder that opens the file itself: close ``stream`` first).
    ``suffix`` ends the temporary name (e.g. ``.partial.mp4`` for an encoder that goes by the
    extension).  ``mode`` is the committed file's permission bits.
    """

    def __init__(self, path: str | os.PathLike[str], *, mode: int = FILE_MODE, suffix: str = TEMPORARY_SUFFIX,
                 buffering: int = -1) -> None:
        self.path = os.fspath(path)
        self.mode = mode
        directory = os.path.dirname(os.path.abspath(self.path))
        descriptor, self.temporary = tempfile.mkstemp(prefix=f".{os.path.basename(self.path)}.", suffix=suffix,
                                                      dir=directory)
        self.stream: BinaryIO = os.fdopen(descriptor, "wb", buffering=buffering)

    def commit(self) -> None:
        """Flush and fsync the temporary file and rename it over ``path``; on failure, discard it."""
        try:
            if not self.stream.closed:
                self.stream.flush()
                os.fsync(self.stream.fileno())
                self.stream.close()
            else:  # written through its name: make it durable all the same
                with open(self.temporary, "rb+") as stream:
                    os.fsync(stream.fileno())
            os.chmod(self.temporary, self.mode)
            os.replace(self.temporary, self.path)
        except BaseException:
            self.discard()
            raise
        fsync_directory(os.path.dirname(os.path.abspath(self.path)))

    def discard(self) -> None:
        """Remove the temporary file; ``path`` is left as it was."""
        if not self.stream.closed:
            self.stream.close()
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.temporary)


@contextlib.contextmanager
def replacing(path: str | os.PathLike[str], *, mode: int = FILE_MODE,
              suffix: str = TEMPORARY_SUFFIX) -> Iterator[PartialFile]:
    """``with replacing(path) as partial:`` write ``partial.stream`` (or ``partial.temporary``);
    ``path`` is replaced when the block ends normally, untouched if it raises."""
    partial = PartialFile(path, mode=mode, suffix=suffix)
    try:
        yield partial
    except BaseException:
        partial.discard()
        raise
    partial.commit()


def atomic_write(path: str | os.PathLike[str], data: bytes | str, *, mode: int = FILE_MODE) -> None:
    """Replace ``path`` with ``data`` (a str is written as UTF-8) in one rename."""
    payload = data.encode("utf-8") if isinstance(data, str) else data
    with replacing(path, mode=mode) as partial:
        partial.stream.write(payload)
