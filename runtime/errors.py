"""Errors that the CLI turns into one line and exit status 2, and the run-stopping failure."""

from __future__ import annotations


class InputError(Exception):
    """Bad input from the user: a scenario, a model file, a flag, an experiment spec.

    The message is one line saying what is wrong, where, and what was expected.  The CLI
    prints ``schemabot: error: <message>`` and exits with status 2, with no traceback, and
    nothing has been written.  Subclass it for a kind of input (``ScenarioError``,
    ``ModelFileError``) so callers can tell them apart; never put a newline in the message.
    """

    def __init__(self, message: str) -> None:
        if "\n" in message:
            raise ValueError("an InputError message must be one line")
        super().__init__(message)


class ScenarioError(InputError):
    """A scenario file or bundled name is missing, malformed or out of range."""


class RunFailed(Exception):
    """A run stopped because an actor failed past its supervisor's restart intensity.

    ``str()`` is the one line shown to the user: the actor, the message it was handling and
    the exception.  The full traceback went to the log when the failure happened.
    """
