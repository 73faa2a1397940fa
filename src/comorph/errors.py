"""Errors that reach a user as one line naming the field and the fix."""

from contextlib import contextmanager


class ComorphError(Exception):
    """Base class: the message is complete and shown as is, without a traceback."""


class SpecError(ComorphError):
    """A spec is malformed or inconsistent: names the field and how to fix it."""

    def __init__(self, field: str, problem: str, fix: str = ""):
        self.field = field
        message = f"{field}: {problem}"
        if fix:
            message += f"; {fix}"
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
