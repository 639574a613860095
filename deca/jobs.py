"""Command-line side of compiler/engine.py: --cluster, --fresh, the journal and its messages.

An interrupted run (engine.Interrupted) is reported by deca/cli.py, exit status 130; an
unreachable scheduler is an engine.ClusterError, a DecaError (one line, exit status 2).

`deca compile` keeps finished table blocks in OUTPUT.partial/, `deca compare` finished
trials in .deca/compare-KEY/ (KEY: a hash of the table file's content and every option
that changes a trial). Run the same command again after Ctrl-C, a killed worker or a lost
machine and only the missing work runs; the journal is removed once the output is written.
"""
from __future__ import annotations

import os
import shutil
import sys

from compiler.engine import Journal
from compiler.errors import DecaError

try:
    import fcntl
except ImportError:                  # pragma: no cover - not POSIX: runs are not locked
    fcntl = None


def add_arguments(p, what: str):
    p.add_argument("--cluster", metavar="ADDRESS",
                   help=f"run the {what} on a Dask cluster: the scheduler's address, e.g. "
                   "tcp://10.0.0.5:8786 (needs pip install 'deca[cluster]'); --workers is "
                   "then ignored")
    p.add_argument("--fresh", action="store_true",
                   help="discard the results kept from an interrupted run and start over")


class _LockedJournal(Journal):
    """A Journal holding PATH.lock while its job runs. Two runs of one job in one directory
    (two `deca compare` of the same table, two compiles to the same output) would share
    the kept results, and the --fresh of one deleted the other's files as it wrote them
    (a traceback, found running two comparisons side by side). remove() releases it."""

    def __init__(self, path, lock):
        super().__init__(path)
        self._lock = lock                # (fd, lock file path)

    def remove(self) -> None:
        super().remove()
        fd, lock_path = self._lock
        try:
            os.unlink(lock_path)
        except OSError:
            pass
        os.close(fd)


def _acquire(path, lock_path):
    """An open descriptor of lock_path, locked for the job at `path` (DecaError if taken)."""
    lock_path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
    if fcntl is not None:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise DecaError(f"another deca run is using {path} (the same job, started in "
                            "this directory): let it finish, or run this one from another "
                            "directory") from None
    return fd


def journal(path, fresh: bool) -> Journal:
    """The job's journal at `path`, locked for this process (--fresh: emptied first)."""
    lock_path = path.with_name(path.name + ".lock")
    try:
        fd = _acquire(path, lock_path)
    except OSError as exc:
        raise DecaError(f"cannot keep partial results in {path}: {exc.strerror}") from None
    if fresh and path.exists():
        shutil.rmtree(path)
    try:
        return _LockedJournal(path, (fd, lock_path))
    except OSError as exc:
        os.close(fd)
        raise DecaError(f"cannot keep partial results in {path}: {exc.strerror}") from None


def resumed_note(resumed: int, total: int, path, what: str) -> None:
    """One line on stderr (also under --json: stdout stays the report)."""
    if resumed:
        print(f"resuming: {resumed} of {total} {what} already done (kept in {path})",
              file=sys.stderr)
