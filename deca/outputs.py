"""Output paths (--plot, --gif, --graph, -o) checked before any work is done.

Every command that writes a file calls check_output on it first, so that a path that cannot
be written (a directory, a missing or read-only folder, /proc/...) is one line and exit
status 2 within a second, instead of a traceback after the simulation, sweep or compile.
The check writes nothing that stays: for a new file it creates and removes a temporary file
in the target folder (the only reliable test, also as root and on read-only mounts).
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

from compiler.errors import DecaError

FIGURE = (".png", ".svg", ".pdf")


def _choices(suffixes) -> str:
    s = list(suffixes)
    return s[0] if len(s) == 1 else ", ".join(s[:-1]) + " or " + s[-1]


def check_output(path, suffixes=None, flag="-o", *, make_parents: bool = False) -> Path:
    """`path` as a Path, or DecaError (one line, exit 2) if it cannot be written.

    suffixes: the allowed file name endings (e.g. FIGURE), None for any.
    make_parents: the command creates missing folders (deca compile -o); then the nearest
    existing folder above must be writable instead of the file's own folder.
    """
    text = str(path)
    p = Path(text)
    if p.is_dir():
        example = p / ("NAME" + (tuple(suffixes)[0] if suffixes else ""))
        raise DecaError(f"{flag} {text}: is a directory; give a file name, e.g. {example}")
    if suffixes and not text.lower().endswith(tuple(suffixes)):
        raise DecaError(f"{flag} {text}: use a {_choices(suffixes)} file name")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.exists():
        if not make_parents:
            raise DecaError(f"{flag} {text}: folder {parent} does not exist")
        while not parent.exists() and parent != parent.parent:
            parent = parent.parent
    if not parent.is_dir():
        raise DecaError(f"{flag} {text}: {parent} is not a folder")
    if p.exists():
        try:
            open(p, "ab").close()          # opens for writing without changing the file
        except OSError as exc:
            raise DecaError(f"{flag} {text}: cannot write: {exc.strerror}") from None
        return p
    try:
        fd, tmp = tempfile.mkstemp(dir=parent, prefix=".deca-check-")
    except OSError as exc:
        raise DecaError(f"{flag} {text}: cannot write in {parent}: {exc.strerror}") from None
    os.close(fd)
    os.unlink(tmp)
    return p
