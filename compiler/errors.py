"""The one error type a user should ever see from a bad task file or table.

Every message names the file, the line and the key path, so that the command line can
print it on one line and exit with status 2 instead of showing a traceback.
"""
from __future__ import annotations

# what str.splitlines() breaks at; a message echoes keys and labels from the file, which may
# hold any of these ("a\nb" is a valid quoted YAML key)
_LINE_BREAKS = str.maketrans({c: repr(c)[1:-1] for c in
                              "\n\r\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029"})


def one_line(text: str) -> str:
    """`text` with every line break written as its escape (\\n, \\u2028, ...)."""
    return text.translate(_LINE_BREAKS)


class DecaError(Exception):
    """A user-facing error: bad input, refused table, impossible request (exit status 2)."""

    exit_code = 2

    def __str__(self) -> str:
        return one_line(super().__str__())


class TaskError(DecaError):
    """A task file is malformed or describes an impossible task."""

    def __init__(self, message: str, *, file: str = "<task>", line: int | None = None,
                 key: str | None = None):
        self.message = message
        self.file = file
        self.line = line
        self.key = key
        super().__init__(str(self))

    def __str__(self) -> str:
        where = self.file if self.line is None else f"{self.file}:{self.line}"
        key = f" {self.key}:" if self.key else ""
        return one_line(f"{where}:{key} {self.message}")


class TableError(DecaError):
    """A table file is missing, corrupt, foreign, or does not match its task file."""
