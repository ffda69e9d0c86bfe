"""Input files read safely, output destinations checked before a run, and stale partial files.

Every file a user names is checked before it is read: it must be a regular file (a FIFO
would block the read forever, ``/dev/zero`` would fill the memory) no larger than the limit
for its kind.  Every destination is checked before the run starts, so a run of minutes never
fails at its end because its folder is missing or read-only.  A file being written goes to a
``.NAME-PID-XXXX.partial`` file beside its destination; a process killed outright (SIGKILL)
leaves it behind, and the next writer into that folder removes those of dead processes.
"""

from __future__ import annotations

import contextlib
import glob
import os
import stat
import tempfile

from runtime.errors import InputError

SCENARIO_LIMIT = 1 << 20  # [bytes] ours: the bundled scenarios are ~2 KB; 1 MiB is any real one
MODEL_LIMIT = 64 << 20  # [bytes] ours: a model file is ~60 KB; 64 MiB leaves room for comments


def shown(path: str | os.PathLike[str]) -> str:
    """A path as an error line may show it (control characters escaped)."""
    text = os.fspath(path)
    return text if text.isprintable() else repr(text)


def read_input(path: str | os.PathLike[str], what: str, limit: int, error: type[InputError] = InputError) -> bytes:
    """The bytes of the user's file ``path`` (``what`` names it in messages: "scenario file").

    Refused with one line (``error``): missing, not a regular file (a folder, a FIFO, a device
    such as /dev/zero), larger than ``limit`` bytes, or unreadable.  The type and the size are
    checked on the opened file (``fstat``), opened without blocking, so a FIFO never hangs.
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
        if info.st_size > limit:
            raise error(f"{what} {name} is {info.st_size} bytes, larger than the {limit} bytes a {what} may have")
        with os.fdopen(fd, "rb") as stream:
            fd = -1  # the stream closes it
            try:
                data = stream.read(limit + 1)
            except OSError as exc:
                raise error(f"{what} {name} cannot be read: {exc.strerror or exc}") from None
    finally:
        if fd >= 0:
            os.close(fd)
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
    # access() says yes on a read-only mount for root: try creating a file for real.
    try:
        fd, probe = tempfile.mkstemp(prefix=".schemabot-probe-", dir=directory)
    except OSError as exc:
        raise InputError(f"{flag} {name}: cannot write in {shown(directory)} ({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(probe)


def partial_file(destination: str, kind: str) -> tuple[int, str]:
    """A new ``.KIND-PID-XXXX.partial`` file beside ``destination``: (open descriptor, path).

    Stale partial files of the same kind left there by killed processes are removed first.
    """
    directory = os.path.dirname(os.path.abspath(destination))
    remove_stale_partials(directory, kind)
    return tempfile.mkstemp(prefix=f".{kind}-{os.getpid()}-", suffix=".partial", dir=directory)


def remove_stale_partials(directory: str, kind: str) -> list[str]:
    """Remove the ``.KIND-PID-*.partial`` files in ``directory`` whose process is gone; return them."""
    removed = []
    for path in glob.glob(os.path.join(glob.escape(directory), f".{kind}-*-*.partial")):
        pid_text = os.path.basename(path)[len(kind) + 2:].split("-", 1)[0]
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
