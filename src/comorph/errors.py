"""Errors that reach a user as one line naming the field and the fix."""

import reprlib
from contextlib import contextmanager

ECHO_LIMIT = 80  # characters of a user's value echoed in a message
FIELD_LIMIT = 200  # characters of a field path (it holds the user's own keys)
PART_LIMIT = 600  # characters of a problem or a fix (lists of valid names are longer than one value)
_echo = reprlib.Repr()  # a repr that stops after a few items and levels
_echo.maxlevel, _echo.maxdict, _echo.maxlist, _echo.maxtuple, _echo.maxset = 3, 4, 4, 4, 4
_echo.maxstring = _echo.maxother = ECHO_LIMIT


def printable(text: str, limit: int = ECHO_LIMIT) -> str:
    """Text safe for a one-line message: line breaks, other control characters and lone
    surrogates escaped as Python writes them (\\n, \\ud800), cut short after `limit` characters."""
    safe = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text[: limit + 1])
    return safe if len(safe) <= limit and len(text) <= limit else safe[:limit] + "..."


def shown(value) -> str:
    """A user's value as echoed in an error message: a string as itself, anything else as its
    repr without building the whole of it (an alias bomb expands to millions of items), and
    either cut short and printable on one line."""
    return printable(value if isinstance(value, str) else _echo.repr(value))


class ComorphError(Exception):
    """Base class: the message is complete and shown as is, without a traceback."""


class SpecError(ComorphError):
    """A spec is malformed or inconsistent: names the field and how to fix it."""

    def __init__(self, field: str, problem: str, fix: str = ""):
        # The field and the problem echo what the user wrote: one line, cut short, whatever it was.
        self.field = field = printable(str(field), FIELD_LIMIT)
        message = f"{field}: {printable(str(problem), PART_LIMIT)}"
        if fix:
            message += f"; {printable(str(fix), PART_LIMIT)}"
        super().__init__(message)


class TaskError(ComorphError):
    """The task cannot be performed by the robot as specified (for example an unreachable target)."""


class SpecWarning(UserWarning):
    """A value is legal but implausible, for example a length that looks like centimetres."""


@contextmanager
def fields_of_task(name: str):
    """Errors raised while one task of a multi-task spec is planned or solved name that task's
    fields: `tasks.<name>.targets`, not `task.targets` (a field such a spec does not have)."""
    try:
        yield
    except ComorphError as error:
        message = str(error)
        if message.startswith("task."):
            error.args = (f"tasks.{name}." + message[len("task."):],)
            if isinstance(error, SpecError):
                error.field = f"tasks.{name}." + error.field[len("task."):]
        raise
