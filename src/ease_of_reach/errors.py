"""Errors a user can fix (bad input files, bad options); anything else is a bug and keeps its traceback."""

from __future__ import annotations


class ErsError(Exception):
    """Base class of the errors a user can fix; the CLI prints str(e) on one line and exits 2."""


class SceneError(ErsError):
    """A scene file or scene dict is unreadable or invalid; str(e) is '{source}: {field}: {message}'."""

    def __init__(self, message: str, *, source: str | None = None, field: str | None = None) -> None:
        # Keep the message on one line whatever the parser handed us.
        message = " ".join(str(message).split())
        super().__init__(message)
        self.source = source
        self.field = field
