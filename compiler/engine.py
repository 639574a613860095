"""Where work units run, and how nothing is lost: executors, a journal, retries.

A work unit is plain data (a dict, or a frozen record with a canonical form such as
compiler/compile.py's TableUnit) and a module-level function that maps it to plain data
(compile one block of one table, simulate one trial). `run_units` runs them on

  * this process (workers = 1),
  * a local process pool (`--workers N`, concurrent.futures.ProcessPoolExecutor), or
  * a Dask distributed cluster (`--cluster ADDRESS`, the scheduler's address such as
    tcp://10.0.0.5:8786, or a `distributed.Client` / `LocalCluster` object): the client's
    concurrent.futures executor, so the same code path serves both.

Only plain data crosses to a worker; each worker builds its own solver, contact model and
pymunk space from it (the unit functions cache per process).

Nothing is lost:
  * a Journal (a directory, one file per finished unit, written atomically) keeps every
    result as it arrives; run again with the same journal and only the missing units run.
    Ctrl-C stops the run with the finished units kept (`Interrupted`).
  * a unit whose worker dies (a killed process breaks a local pool; Dask reschedules on
    its own) is retried, up to `retries` times, on a fresh pool.
Results come back in unit order whatever ran where.
"""
from __future__ import annotations

import hashlib
import json
import os
import pickle
import signal
import tempfile
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from compiler.errors import DecaError

RETRIES = 2


class Interrupted(Exception):
    """The run was stopped (Ctrl-C); `done` of `total` units are in the journal."""

    def __init__(self, done: int, total: int, journal, what: str = "work units"):
        kept = f" and kept in {journal.path}" if journal is not None else ""
        super().__init__(f"{done} of {total} {what} done{kept}; run the same command "
                         f"again to continue")
        self.done, self.total, self.journal, self.what = done, total, journal, what


class UnitFailed(Exception):
    """A unit's worker died more than `retries` times."""


class ClusterError(DecaError):
    """The Dask scheduler could not be reached (one line, exit status 2)."""


def unit_key(unit) -> str:
    """A stable name for a unit: SHA-256 of its canonical JSON, the same in every process.

    A unit is plain data (a dict), or a record with a `canonical()` method giving plain
    data (compiler/compile.py's TableUnit). Sets are written sorted by their elements'
    canonical JSON (a set of sets too: Python's iteration order of a set of strings changes
    with PYTHONHASHSEED, and a key that did would make every rerun miss the journal)."""
    plain = unit.canonical() if hasattr(unit, "canonical") else unit
    text = _canonical_json(plain)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:32]


def _canonical_json(value) -> str:
    return json.dumps(_canonical(value), sort_keys=True, separators=(",", ":"))


def _canonical(value):
    """Plain data with every set sorted, every tuple a list, numpy values as Python ones."""
    if isinstance(value, dict):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if isinstance(value, (set, frozenset)):
        return sorted((_canonical(v) for v in value), key=_canonical_json)
    if value is None or isinstance(value, (str, bool, int, float)):
        return value
    if hasattr(value, "tolist"):
        return _canonical(value.tolist())
    raise TypeError(f"work units must be plain data, got {type(value).__name__}")


class Journal:
    """Finished units of one job, one pickle file per unit key, written atomically."""

    def __init__(self, path):
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=True)

    def _file(self, key: str) -> Path:
        return self.path / f"{key}.pkl"

    def get(self, key: str):
        """The stored result, or None (a file that does not unpickle counts as missing)."""
        f = self._file(key)
        if not f.exists():
            return None
        try:
            with open(f, "rb") as fh:
                return pickle.load(fh)
        except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ValueError):
            return None

    def put(self, key: str, result) -> None:
        # not *.pkl: a write cut short by a kill must not count as a kept result
        fd, tmp = tempfile.mkstemp(dir=self.path, prefix=".tmp-", suffix=".part")
        try:
            with os.fdopen(fd, "wb") as fh:
                pickle.dump(result, fh, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, self._file(key))
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise

    def __len__(self) -> int:
        return sum(1 for f in self.path.glob("*.pkl") if not f.name.startswith("."))

    def remove(self) -> None:
        for f in self.path.glob("*"):
            f.unlink()
        self.path.rmdir()


def dask_client(cluster):
    """A distributed.Client for an address string, or the given Client / cluster object."""
    try:
        from distributed import Client
    except ImportError:              # pragma: no cover - depends on the install
        raise RuntimeError("--cluster needs Dask: pip install 'deca[cluster]'") from None
    if isinstance(cluster, Client):
        return cluster, False
    if isinstance(cluster, str):
        try:
            return Client(cluster, timeout="20s"), True
        except (OSError, TimeoutError) as exc:
            raise ClusterError(f"--cluster {cluster}: {type(exc).__name__}: {exc}") from None
    return Client(cluster), True     # a LocalCluster or any cluster object


def run_units(fn, units, workers: int = 1, cluster=None, journal: Journal | None = None,
              progress=None, retries: int = RETRIES, what: str = "work units") -> list:
    """fn(unit) for every unit, results in unit order; see the module docstring.

    progress(done, total, resumed) is called once at the start (done = units found in the
    journal) and after every finished unit.
    """
    keys = [unit_key(u) for u in units]
    out = [None] * len(units)
    todo = []
    for i, k in enumerate(keys):
        got = journal.get(k) if journal is not None else None
        if got is not None:
            out[i] = got
        else:
            todo.append(i)
    total, resumed = len(units), len(units) - len(todo)
    done = resumed
    if progress:
        progress(done, total, resumed)

    def finish(i, result):
        nonlocal done
        out[i] = result
        if journal is not None:
            journal.put(keys[i], result)
        done += 1
        if progress:
            progress(done, total, resumed)

    try:
        if cluster is not None:
            _on_dask(fn, units, todo, cluster, retries, finish)
        elif workers <= 1:
            for i in todo:
                finish(i, fn(units[i]))
        else:
            _on_pool(fn, units, todo, workers, retries, finish)
    except KeyboardInterrupt:
        raise Interrupted(done, total, journal, what) from None
    return out


def _ignore_sigint():
    # Ctrl-C reaches the whole process group: only the parent should act on it (it
    # cancels the queued units and reports what was kept), not every worker with a traceback
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _on_pool(fn, units, todo, workers, retries, finish):
    attempts = {i: 0 for i in todo}
    pending = list(todo)
    while pending:
        broken = False
        with ProcessPoolExecutor(max_workers=workers, initializer=_ignore_sigint) as pool:
            futures = {pool.submit(fn, units[i]): i for i in pending}
            waiting = set(futures)
            try:
                broken = _collect(futures, waiting, pending, finish)
            except KeyboardInterrupt:
                pool.shutdown(wait=True, cancel_futures=True)   # running units finish...
                for fut, i in futures.items():                   # ...and are kept
                    if i in pending and fut.done() and not fut.cancelled() \
                            and fut.exception() is None:
                        finish(i, fut.result())
                raise
        if broken:                   # a worker died: every unit still pending is retried
            for i in pending:
                attempts[i] += 1
            dead = [i for i in pending if attempts[i] > retries]
            if dead:
                raise UnitFailed(f"work unit {dead[0]} lost its worker {retries + 1} times")


def _collect(futures, waiting, pending, finish) -> bool:
    """Finish units as their futures complete; True when the pool broke (a worker died)."""
    while waiting:
        finished, waiting = wait(waiting, return_when=FIRST_COMPLETED)
        broken = False
        for fut in finished:
            i = futures[fut]
            try:
                result = fut.result()
            except BrokenProcessPool:
                broken = True
                continue
            finish(i, result)
            pending.remove(i)
        if broken:
            return True
    return False


def _on_dask(fn, units, todo, cluster, retries, finish):
    from distributed import as_completed

    client, owned = dask_client(cluster)
    try:
        futures = client.map(fn, [units[i] for i in todo], pure=False, retries=retries)
        index = {f.key: i for f, i in zip(futures, todo)}
        for fut in as_completed(futures):
            finish(index[fut.key], fut.result())
    finally:
        if owned:
            client.close()
