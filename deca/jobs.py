"""Command-line side of compiler/engine.py: --cluster, --fresh, the journal and its messages.

An interrupted run (engine.Interrupted) is reported by deca/cli.py, exit status 130; an
unreachable scheduler is an engine.ClusterError, a DecaError (one line, exit status 2).

`deca compile` keeps finished table blocks in OUTPUT.partial/, `deca compare` finished
trials in .deca/compare-KEY/ (KEY: a hash of the table file's content and every option
that changes a trial). Run the same command again after Ctrl-C, a killed worker or a lost
machine and only the missing work runs; the journal is removed once the output is written.
"""
from __future__ import annotations

import shutil
import sys

from compiler.engine import Journal
from compiler.errors import DecaError


def add_arguments(p, what: str):
    p.add_argument("--cluster", metavar="ADDRESS",
                   help=f"run the {what} on a Dask cluster: the scheduler's address, e.g. "
                   "tcp://10.0.0.5:8786 (needs pip install 'deca[cluster]'); --workers is "
                   "then ignored")
    p.add_argument("--fresh", action="store_true",
                   help="discard the results kept from an interrupted run and start over")


def journal(path, fresh: bool) -> Journal:
    if fresh and path.exists():
        shutil.rmtree(path)
    try:
        return Journal(path)
    except OSError as exc:
        raise DecaError(f"cannot keep partial results in {path}: {exc.strerror}") from None


def resumed_note(resumed: int, total: int, path, what: str) -> None:
    """One line on stderr (also under --json: stdout stays the report)."""
    if resumed:
        print(f"resuming: {resumed} of {total} {what} already done (kept in {path})",
              file=sys.stderr)
