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
        # one line whatever the input held: a key or cell with a line break is shown
        # escaped (the message quotes what the user wrote)
        text = where + message
        for raw, shown in (("\r", "\\r"), ("\n", "\\n"), ("\x0b", "\\v"), ("\x0c", "\\f"),
                           ("\x1c", "\\x1c"), ("\x1d", "\\x1d"), ("\x1e", "\\x1e"),
                           ("\x85", "\\x85"), ("\u2028", "\\u2028"), ("\u2029", "\\u2029")):
            text = text.replace(raw, shown)
        super().__init__(text)
        self.path = path
        self.line = line
        self.field = field
