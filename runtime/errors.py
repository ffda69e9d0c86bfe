"""Errors that the CLI turns into one line and exit status 2, and the run-stopping failure.

:func:`one_line` is the one place that makes text safe for an error line: whatever a user's
file, flag or a shared model file holds (a newline in a file name, ANSI escape sequences, a
megabyte-long value), the line printed is one line of printable characters of bounded length.
"""

from __future__ import annotations

LINE_LIMIT = 400  # [characters] ours: an error line fits a few terminal rows; the rest is cut


def escape_controls(text: str) -> str:
    """``text`` with every non-printable character (newline, ESC, NUL...) written as an escape
    (``\\n``, ``\\x1b``), so it can be shown on a terminal without acting on it."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def one_line(text: str, limit: int = LINE_LIMIT) -> str:
    """``text`` as one printable line of at most ``limit`` characters (cut with ``...``)."""
    text = escape_controls(str(text))
    if len(text) > limit:
        text = text[: limit - 3] + "..."
    return text


class InputError(Exception):
    """Bad input from the user: a scenario, a model file, a flag, an experiment spec.

    The message is one line saying what is wrong, where, and what was expected.  The CLI
    prints ``schemabot: error: <message>`` and exits with status 2, with no traceback, and
    nothing has been written.  Subclass it for a kind of input (``ScenarioError``,
    ``ModelFileError``) so callers can tell them apart.  The message is made safe by
    :func:`one_line`: control characters (a newline in a file name) are escaped and an
    overlong message (a 1 MB value echoed) is cut.
    """

    def __init__(self, message: str) -> None:
        super().__init__(one_line(message))


class ScenarioError(InputError):
    """A scenario file or bundled name is missing, malformed or out of range."""


class RunFailed(Exception):
    """A run stopped because an actor failed past its supervisor's restart intensity, or
    because it could no longer act and ``[supervision] control_lost`` says to stop.

    ``str()`` is the one line shown to the user: the actor, the message it was handling and
    the exception.  The full traceback went to the log when the failure happened
    (``traceback``; False for a stop that no exception caused).
    """

    def __init__(self, message: str, *, traceback: bool = True) -> None:
        super().__init__(one_line(message, 2 * LINE_LIMIT))
        self.traceback = traceback
