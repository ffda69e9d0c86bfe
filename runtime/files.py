"""Files: user input read safely, destinations checked before a run, results written atomically.

Every file a user names is checked before it is read (:func:`read_input`): it must be a regular
file (a FIFO would block the read forever, ``/dev/zero`` would fill the memory) no larger than
the limit for its kind.  Every destination is checked before the run starts
(:func:`check_destination`), so a run of minutes never fails at its end because its folder is
missing or read-only.

Everything schemabot writes for a person to keep — recordings, episodes-file headers, reports,
figures, model files, clips, benchmark tables — goes through :class:`PartialFile`: the bytes go
to a ``.KIND-PID-XXXX.partial`` file beside the destination (same directory, so the rename
cannot cross file systems), which is flushed, fsynced and renamed over it; the directory is then
fsynced so the rename survives a crash.  On any failure the temporary file is removed and the
destination is left as it was.  A process killed outright (SIGKILL) leaves its partial file
behind; the next writer of the same kind into that folder removes those of dead processes.
"""

from __future__ import annotations

import contextlib
import glob
import os
import stat
import tempfile
from collections.abc import Iterator
from typing import BinaryIO

from runtime.errors import InputError

FILE_MODE = 0o644  # ours: result files are readable by others, as files written with the usual umask are
TEMPORARY_SUFFIX = ".partial"  # what an unfinished file is called (".<kind>-<pid>-<random>.partial")
SCENARIO_LIMIT = 1 << 20  # [bytes] ours: the bundled scenarios are ~2 KB; 1 MiB is any real one
MODEL_LIMIT = 64 << 20  # [bytes] ours: a model file is ~60 KB; 64 MiB leaves room for comments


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
    extension).  ``mode`` is the committed file's permission bits.  ``kind`` names the temporary
    file (``.KIND-PID-XXXX.partial``; default: the destination's name); the partial files of the
    same kind that dead processes left in the folder are removed first.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        mode: int = FILE_MODE,
        suffix: str = TEMPORARY_SUFFIX,
        buffering: int = -1,
        kind: str | None = None,
    ) -> None:
        self.path = os.fspath(path)
        self.mode = mode
        directory = os.path.dirname(os.path.abspath(self.path))
        kind = kind or os.path.basename(self.path)
        remove_stale_partials(directory, kind)
        descriptor, self.temporary = tempfile.mkstemp(prefix=f".{kind}-{os.getpid()}-", suffix=suffix, dir=directory)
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
def replacing(
    path: str | os.PathLike[str], *, mode: int = FILE_MODE, suffix: str = TEMPORARY_SUFFIX
) -> Iterator[PartialFile]:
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


# -- input files and destinations ------------------------------------------------------------


def shown(path: str | os.PathLike[str]) -> str:
    """A path as an error line may show it (control characters escaped)."""
    text = os.fspath(path)
    return text if text.isprintable() else repr(text)


def open_regular(path: str | os.PathLike[str], what: str, error: type[InputError] = InputError) -> BinaryIO:
    """The user's file ``path`` opened for reading in binary (``what`` names it in messages).

    Refused with one line (``error``): missing, not a regular file (a folder, a FIFO, a device
    such as /dev/zero or a socket), or unreadable.  The type is checked on the opened file
    (``fstat``), opened without blocking, so a FIFO never hangs and nothing is read first.
    """
    name = shown(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise error(f"{what} {name} does not exist") from None
    except IsADirectoryError:
        raise error(f"{what} {name} is a directory, expected a file") from None
    except OSError as exc:
        raise error(f"{what} {name} cannot be read: {exc.strerror or exc}") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise error(f"{what} {name} is a directory, expected a file")
        if not stat.S_ISREG(info.st_mode):
            raise error(f"{what} {name} is not a regular file (a device, a FIFO or a socket), expected a file")
        stream = os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise
    return stream


def read_input(path: str | os.PathLike[str], what: str, limit: int, error: type[InputError] = InputError) -> bytes:
    """The bytes of the user's file ``path`` (``what`` names it in messages: "scenario file").

    Refused with one line (``error``): what :func:`open_regular` refuses, or larger than
    ``limit`` bytes (checked on the opened file before reading, and while reading).
    """
    name = shown(path)
    with open_regular(path, what, error) as stream:
        size = os.fstat(stream.fileno()).st_size
        if size > limit:
            raise error(f"{what} {name} is {size} bytes, larger than the {limit} bytes a {what} may have")
        try:
            data = stream.read(limit + 1)
        except OSError as exc:
            raise error(f"{what} {name} cannot be read: {exc.strerror or exc}") from None
    if len(data) > limit:  # grew while we read it
        raise error(f"{what} {name} is larger than the {limit} bytes a {what} may have")
    return data


def check_destination(flag: str, path: str | os.PathLike[str]) -> None:
    """Refuse, before the run, a ``flag`` destination that cannot be written (one line)."""
    text = os.fspath(path)
    name = shown(text)
    directory = os.path.dirname(os.path.abspath(text))
    if os.path.isdir(text):
        raise InputError(f"{flag} {name}: is a directory, expected a file path")
    if not os.path.isdir(directory):
        raise InputError(f"{flag} {name}: directory {shown(directory)} does not exist")
    if os.path.exists(text) and not os.access(text, os.W_OK):
        raise InputError(f"{flag} {name}: the file exists and is not writable")
    if not os.access(directory, os.W_OK | os.X_OK):
        raise InputError(f"{flag} {name}: directory {shown(directory)} is not writable")
    _probe(flag, name, directory)


def check_folder(flag: str, path: str | os.PathLike[str]) -> None:
    """Refuse, before the run, a ``flag`` output folder that cannot be written or created (one
    line): a file in its place or in the way of its parents, a read-only folder or mount.
    Nothing is created: a missing folder is judged by its nearest existing parent, which must
    be a writable folder (the run creates the rest)."""
    text = os.fspath(path)
    name = shown(text)
    if os.path.lexists(text) and not os.path.isdir(text):  # a file, or a dangling symbolic link
        raise InputError(f"{flag} {name}: exists and is not a folder (expected a folder, or a path to create one)")
    existing = os.path.abspath(text)
    while not os.path.lexists(existing):
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing):
        raise InputError(f"{flag} {name}: {shown(existing)} is not a folder, so the folder cannot be created")
    what = "folder" if existing == os.path.abspath(text) else "parent folder"
    if not os.access(existing, os.W_OK | os.X_OK):
        raise InputError(f"{flag} {name}: {what} {shown(existing)} is not writable")
    _probe(flag, name, existing)


def _probe(flag: str, name: str, directory: str) -> None:
    """Create and remove a file in ``directory``: access() says yes on a read-only mount for
    root, only trying tells."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".schemabot-probe-", dir=directory)
    except OSError as exc:
        raise InputError(f"{flag} {name}: cannot write in {shown(directory)} ({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(probe)


def remove_stale_partials(directory: str, kind: str) -> list[str]:
    """Remove the ``.KIND-PID-*.partial`` files in ``directory`` whose process is gone; return them."""
    removed = []
    for path in glob.glob(os.path.join(glob.escape(directory), f".{glob.escape(kind)}-*-*.partial*")):
        pid_text = os.path.basename(path)[len(kind) + 2 :].split("-", 1)[0]
        if not pid_text.isdigit() or _alive(int(pid_text)):
            continue
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)
            removed.append(path)
    return removed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: alive, and not ours to clean up
        return True
    except OverflowError:
        return False
    return True
