"""The table file: one HDF5 file per task, written atomically, verified on load.

Layout (format version 5):
  bytes 0-511      HDF5 user block: the seal, "deca-table-seal <sha256 of bytes 512..end>\n";
                   checked BEFORE the HDF5 library parses anything, because libhdf5 can
                   crash the process (a segfault, not an exception) on some corrupt
                   attribute messages -- seen with flipped bytes in tests/test_fuzz_table.py
  /                attrs: format="deca-table", format_version, deca_version, task_name,
                   task_sha256, created, lever_mm, units, solver, stats, content_sha256,
                   attrs_sha256
  /task/yaml       the task file's full text (the runtime needs only the table file)
  /net/json        places, transitions, reachable markings
  /plan/json       optimal event trajectory, contingency policy, edge costs, dead ends
  /tables/NNN      attrs: marking, transition, rows, lo, hi, shape
                   datasets u, t, feasible, dropped, smooth, vmax (chunked, lzf, Fletcher-32);
                   since format 5 also regain_feasible, regain_vmax, regain_smooth: the
                   state's regain cap at the nodes (compiler/tables/regain.py)

Fletcher-32 checksums catch corrupted chunks when read; content_sha256, a SHA-256 over
every dataset's bytes and every table's attributes, catches any other change (tampering,
truncation that still opens); attrs_sha256 (format 3), a SHA-256 over the other root
attributes, catches a changed, renamed or added one (the runtime uses lever_mm and
task_name). Writes go to a temporary file in the same directory, then os.replace: an
interrupted compile leaves no half-written table. h5py and numpy only.
"""
from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from compiler import __version__
from compiler.errors import TableError
from compiler.model.petri import NULL_PLACE, PetriNet, Transition

FORMAT = "deca-table"
FORMAT_VERSION = 5
SEAL_SIZE = 512                      # bytes of HDF5 user block holding the seal
SEAL_MAGIC = b"deca-table-seal "
ARRAYS = ("u", "t", "feasible", "dropped", "smooth", "vmax",
          "regain_feasible", "regain_vmax", "regain_smooth")


@dataclass(frozen=True)
class TableRecord:
    marking: frozenset
    transition: str
    rows: list             # [{transition, pair, delta, kind, target}]
    lo: tuple
    hi: tuple
    arrays: dict           # name -> numpy array


@dataclass(frozen=True)
class CompiledNet:
    """/net/json as a record: the Petri net the tables were compiled for (the compiled
    net keeps only the transitions a decision controls), read once with the file."""

    places: tuple          # place labels as stored: "null" (p0, no contact) first, then the
                           #   contact pairs ("b-5", ...)
    transitions: tuple     # (compiler.model.petri.Transition, ...): name, source and target
                           #   markings (frozensets of pair labels), pair, delta +1 gain/-1 loss,
                           #   pairs (all of a multi-pair event's pairs)
    reachable: tuple       # markings (frozensets) reachable from `initial`
    initial: frozenset     # the marking at the task's initial pose
    goal: frozenset        # the task's goal marking

    @property
    def pairs(self) -> list:
        """The contact-pair places, without the null place (the order markings are
        printed in)."""
        return [p for p in self.places if p != NULL_PLACE]

    def petri(self) -> PetriNet:
        """The compiler.model.petri.PetriNet of these places and transitions (what both
        controllers and the wrench monitor act on)."""
        return PetriNet(self.pairs, self.transitions)

    @classmethod
    def from_json(cls, doc: dict) -> "CompiledNet":
        return cls(tuple(doc["places"]),
                   tuple(Transition(t["name"], frozenset(t["from"]), frozenset(t["to"]),
                                    t["pair"], int(t["delta"]),
                                    frozenset(t.get("pairs") or (t["pair"],)))
                         for t in doc["transitions"]),
                   tuple(frozenset(m) for m in doc["reachable"]),
                   frozenset(doc["initial"]), frozenset(doc["goal"]))


@dataclass(frozen=True)
class TableFile:
    path: str
    meta: dict             # root attributes (decoded)
    task_text: str         # the task file's full text, as compiled
    net: CompiledNet       # /net/json
    plan: dict             # /plan/json: trajectory, transitions, policy, dead_ends, edges
    tables: list           # [TableRecord]
    _parsed: dict = field(default_factory=dict, repr=False, compare=False)

    def task(self):
        """The embedded task (compiler.task.records.Task), parsed once per TableFile."""
        if "task" not in self._parsed:
            from compiler.task.load import parse_task     # yaml, pydantic: only when asked
            self._parsed["task"] = parse_task(self.task_text, self.meta["task_name"] + ".yaml")
        return self._parsed["task"]


def _digest(h, name, arr):
    arr = np.ascontiguousarray(arr)
    if arr.dtype == bool:  # stored as uint8
        arr = arr.astype(np.uint8)
    h.update(name.encode())
    h.update(str(arr.dtype).encode())
    h.update(str(arr.shape).encode())
    h.update(arr.tobytes())


def content_hash(task_text, net_json, plan_json, tables) -> str:
    h = hashlib.sha256()
    for part in (task_text, net_json, plan_json):
        h.update(part.encode())
    for k, rec in enumerate(tables):
        h.update(json.dumps(_table_attrs(rec), sort_keys=True).encode())
        for name in ARRAYS:
            _digest(h, f"{k}/{name}", rec.arrays[name])
    return h.hexdigest()


def attrs_hash(attrs: dict) -> str:
    """SHA-256 over the root attributes but attrs_sha256 (values as read back: numpy
    scalars as Python numbers, bytes as text)."""
    plain = {}
    for k, v in attrs.items():
        if k != "attrs_sha256":
            v = v.item() if isinstance(v, np.generic) else v
            plain[k] = v.decode() if isinstance(v, bytes) else v
    return hashlib.sha256(json.dumps(plain, sort_keys=True).encode()).hexdigest()


def _table_attrs(rec: TableRecord) -> dict:
    return {"marking": sorted(rec.marking), "transition": rec.transition, "rows": rec.rows,
            "lo": list(map(float, rec.lo)), "hi": list(map(float, rec.hi))}


def write_table_file(path, *, task, net: dict, plan: dict, tables: list, solver: dict,
                     stats: dict) -> int:
    """Write atomically; returns the file size in bytes."""
    import h5py

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    net_json, plan_json = json.dumps(net, sort_keys=True), json.dumps(plan, sort_keys=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        with h5py.File(tmp, "w", userblock_size=SEAL_SIZE) as f:
            f.attrs.update({
                "format": FORMAT, "format_version": FORMAT_VERSION, "deca_version": __version__,
                "task_name": task.name, "task_sha256": task.sha256,
                "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
                "lever_mm": task.lever,
                "units": json.dumps({"length": task.units.length, "angle": task.units.angle}),
                "solver": json.dumps(solver, sort_keys=True),
                "stats": json.dumps(stats, sort_keys=True),
                "content_sha256": content_hash(task.text, net_json, plan_json, tables)})
            f.attrs["attrs_sha256"] = attrs_hash(dict(f.attrs))
            f.create_dataset("task/yaml", data=task.text)
            f.create_dataset("net/json", data=net_json)
            f.create_dataset("plan/json", data=plan_json)
            for k, rec in enumerate(tables):
                g = f.create_group(f"tables/{k:03d}")
                for key, value in _table_attrs(rec).items():
                    g.attrs[key] = json.dumps(value)
                for name in ARRAYS:
                    arr = np.ascontiguousarray(rec.arrays[name])
                    if arr.dtype == bool:
                        arr = arr.astype(np.uint8)
                    g.create_dataset(name, data=arr, chunks=True, compression="lzf",
                                     shuffle=True, fletcher32=True)
            f.flush()
        with open(tmp, "rb+") as fh:
            fh.seek(SEAL_SIZE)
            digest = hashlib.sha256(fh.read()).hexdigest().encode()
            fh.seek(0)
            fh.write((SEAL_MAGIC + digest + b"\n").ljust(SEAL_SIZE, b"\0"))
            fh.flush()
            os.fsync(fh.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)       # mkstemp makes 0600; a table is a normal file
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path.stat().st_size


def _check_seal(path: Path) -> None:
    """Refuse a file whose bytes changed since it was written, before libhdf5 sees it."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise TableError(f"{path}: cannot read ({exc.strerror})") from None
    head = data[:SEAL_SIZE]
    if not head.startswith(SEAL_MAGIC):
        if data[:8] == b"\x89HDF\r\n\x1a\n":
            raise TableError(f"{path}: an HDF5 file without a deca seal (not a deca table "
                             f"file, or one of an older format): recompile")
        raise TableError(f"{path}: not a deca table file")
    stored = head[len(SEAL_MAGIC):len(SEAL_MAGIC) + 64]
    if hashlib.sha256(data[SEAL_SIZE:]).hexdigest().encode() != stored:
        raise TableError(f"{path}: damaged or changed since it was written (SHA-256 of the "
                         f"file does not match its seal): recompile")


def read_table_file(path, task_file=None) -> TableFile:
    """Load and verify a table file; with task_file, refuse one compiled from another task."""
    import h5py

    path = Path(path)
    if not path.exists():
        raise TableError(f"{path}: no such file")
    _check_seal(path)
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise TableError(f"{path}: not a deca table file (cannot open as HDF5: "
                         f"{str(exc).splitlines()[0]})") from None
    try:
        with f:
            if f.attrs.get("format") != FORMAT:
                raise TableError(f"{path}: not a deca table file (no '{FORMAT}' format mark)")
            version = int(f.attrs.get("format_version", -1))
            if version != FORMAT_VERSION:
                raise TableError(f"{path}: table format version {version}; this deca "
                                 f"({__version__}) reads version {FORMAT_VERSION}: recompile")
            meta = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
            task_text = f["task/yaml"][()].decode()
            net_json, plan_json = f["net/json"][()].decode(), f["plan/json"][()].decode()
            tables = []
            for key in sorted(f["tables"]) if "tables" in f else []:
                g = f["tables"][key]
                attrs = {k: json.loads(g.attrs[k]) for k in ("marking", "transition", "rows", "lo", "hi")}
                arrays = {}
                for name in ARRAYS:
                    try:
                        arrays[name] = g[name][()]
                    except OSError as exc:
                        raise TableError(f"{path}: corrupt data in /tables/{key}/{name} "
                                         f"({str(exc).splitlines()[0]}): recompile") from None
                for name in ("feasible", "smooth", "regain_feasible", "regain_smooth"):
                    arrays[name] = arrays[name].astype(bool)
                tables.append(TableRecord(frozenset(attrs["marking"]), attrs["transition"],
                                          attrs["rows"], tuple(attrs["lo"]), tuple(attrs["hi"]),
                                          arrays))
            digest = content_hash(task_text, net_json, plan_json, tables)
            attrs_digest = attrs_hash(meta)
    except TableError:
        raise
    # h5py raises RuntimeError for corrupt metadata (attribute or link messages); a part
    # of the wrong kind or type (dataset for group, number for text) gives Type/AttributeError
    except (OSError, KeyError, ValueError, TypeError, AttributeError, RuntimeError,
            UnicodeDecodeError) as exc:
        raise TableError(f"{path}: damaged or incomplete table file "
                         f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})") from None
    for what, name, value in (("contents", "content_sha256", digest),
                              ("root attributes", "attrs_sha256", attrs_digest)):
        stored = meta.get(name)
        if not isinstance(stored, str) or stored != value:
            raise TableError(f"{path}: {what} changed since the table was written "
                             f"(SHA-256 mismatch): recompile it")
    if task_file is not None:
        text = Path(task_file).read_text(encoding="utf-8")
        sha = hashlib.sha256(text.encode("utf-8")).hexdigest()
        if sha != meta["task_sha256"]:
            raise TableError(f"{path} was compiled from a different task file than "
                             f"{task_file} (task SHA-256 {meta['task_sha256'][:12]}... in the "
                             f"table, {sha[:12]}... on disk): recompile with deca compile "
                             f"{task_file}")
    try:
        net = CompiledNet.from_json(json.loads(net_json))
        plan = json.loads(plan_json)
    except (ValueError, KeyError, TypeError) as exc:   # sealed and hashed: a writer's bug
        raise TableError(f"{path}: the compiled net or plan does not read "
                         f"({type(exc).__name__}: {exc}): recompile") from None
    return TableFile(str(path), meta, task_text, net, plan, tables)
