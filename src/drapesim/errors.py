"""Errors that carry a message meant for the user, not a traceback."""

from __future__ import annotations

from pathlib import Path


class InputError(Exception):
    """A mistake in something the user gave us (a file, a field, an option).

    The message is one line naming the file (and line or field) and what was expected.
    The command-line interface prints it and exits with code 2.
    """

    def __init__(self, message: str, *, path: str | Path | None = None,
                 line: int | None = None, field: str | None = None):
        where = ""
        if path is not None:
            where = str(path)
            if line is not None:
                where += f", line {line}"
            if field is not None:
                where += f", field '{field}'"
            where += ": "
        elif field is not None:
            where = f"field '{field}': "
        super().__init__(where + message)
        self.path = path
        self.line = line
        self.field = field
