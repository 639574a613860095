"""`deca export`: a verified table file -> a directory of C99 (export/emit.py's text),
written atomically, with a report of its sizes and of the sparse storage's reach."""
from __future__ import annotations

import hashlib
import os
import shutil
import struct
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import emit
from .data import gather
from .storage import PRECISIONS, STORAGES, occurs, store

DEFAULT_BAND = 2.0       # mm: the sparse storage's reach off a state's contact manifold
#                          (the dual peg at +-2 mm calibration error: no decision beyond it
#                          in 20 trials, benchmarks/bench_export.py)
FILES = ("deca_tables.h", "deca_tables.c", "example.c", "Makefile")


@dataclass(frozen=True)
class Export:
    """An export in memory: its files' text and what the report says of it."""

    files: dict                      # name -> text
    report: dict
    grids: tuple = ()                # export/data.py Grid per table
    keeps: tuple = ()                # their stored-node masks (None: dense)


def file_sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def build_export(tables, setup, precision: str = "float32", storage: str = "sparse",
                 band: float = DEFAULT_BAND, progress=None) -> Export:
    """The export of a loaded TableSet (runtime/tableset.py) and its Setup."""
    if precision not in PRECISIONS:
        raise ValueError(f"unknown precision '{precision}' ({', '.join(PRECISIONS)})")
    if storage not in STORAGES:
        raise ValueError(f"unknown storage '{storage}' ({', '.join(STORAGES)})")
    if not band > 0.0:
        raise ValueError(f"the sparse band must be positive (got {band} mm)")
    m = gather(tables, setup)
    model = setup.analysis.model
    table_of = {e.grid: e for e in m.entries if e.grid >= 0}
    stored, kept, keeps = [], [], []
    grids = range(len(m.grids))
    for k in (progress(grids) if progress else grids):
        g = m.grids[k]
        keep = (None if storage == "dense"
                else occurs(model, table_of[k].pairs, m.labels, g, band))
        s = store(g, precision, keep)
        keeps.append(keep)
        stored.append(s)
        kept.append(s.kept_cells)
    path = tables.file.path
    sha = file_sha256(path)
    name = Path(path).name
    files = {"deca_tables.h": emit.header(m, precision, storage, name, sha),
             "deca_tables.c": emit.source(m, stored, precision, storage, name, sha),
             "example.c": emit.example(), "Makefile": emit.makefile()}
    dense = sum(int(np.prod(g.shape)) for g in m.grids)
    report = {
        "table_file": str(path), "table_sha256": sha, "task": m.task_name,
        "task_sha256": m.task_sha256, "precision": precision, "storage": storage,
        "band_mm": band if storage == "sparse" else None,
        "tables": len(m.grids), "pairs": len(m.labels), "policy_states": len(m.entries),
        "nodes_dense": dense, "nodes_stored": int(sum(len(s.flags) for s in stored)),
        "cells_stored_share": float(np.mean(kept)) if kept else 1.0,
        "table_bytes": emit.table_bytes(stored),
        "source_bytes": {n: len(t.encode()) for n, t in files.items()},
    }
    return Export(files, report, m.grids, tuple(keeps))


def table_bytes_by_precision(export: Export) -> dict:
    """{precision: bytes of the tables} for the export's grids and storage."""
    return {p: emit.table_bytes([store(g, p, k) for g, k in zip(export.grids, export.keeps)])
            for p in PRECISIONS}


def object_sizes(out_dir) -> dict | None:
    """Bytes of the compiled deca_tables.o's sections ({text, rodata, data}), None without
    a C compiler or an ELF object."""
    from .ffi import CFLAGS, compiler
    cc = compiler()
    if cc is None:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        obj = Path(tmp) / "deca_tables.o"
        run = subprocess.run([cc, *CFLAGS, "-c", str(Path(out_dir) / "deca_tables.c"),
                              "-o", str(obj)], capture_output=True, text=True)
        if run.returncode != 0:
            raise RuntimeError(f"the export does not compile:\n{run.stderr[-2000:]}")
        return elf_sections(obj.read_bytes())


def elf_sections(data: bytes) -> dict | None:
    """{text, rodata, data} bytes of a 64-bit little-endian ELF object (sections summed by
    prefix; data: the writable .data and .bss, none in an export), None for another
    format."""
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        return None
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", data, 0x3A)
    def header(k):
        return struct.unpack_from("<IIQQQQIIQQ", data, shoff + k * shentsize)
    names_off = header(shstrndx)[4]
    sizes = {"text": 0, "rodata": 0, "data": 0}
    for k in range(shnum):
        h = header(k)
        end = data.index(b"\0", names_off + h[0])
        name = data[names_off + h[0]:end].decode()
        # read-only data with relocations (pointer tables) is read-only too
        key = ("rodata" if name.startswith((".rodata", ".data.rel.ro")) else
               "text" if name.startswith(".text") else
               "data" if name.startswith((".data", ".bss")) else None)
        if key is not None:
            sizes[key] += h[5]
    return sizes


def write_export(export: Export, out_dir) -> Path:
    """The files into out_dir, replacing an earlier export's: written to a temporary
    directory beside it first, so an interrupted export leaves the old one whole."""
    out = Path(out_dir)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(tmp, 0o777 & ~mask)          # mkdtemp's 0700 would become the export's mode
    try:
        for name, text in export.files.items():
            (tmp / name).write_text(text, encoding="utf-8")
        if out.exists():
            old = out.with_name(f".{out.name}.old")
            shutil.rmtree(old, ignore_errors=True)
            for name in FILES:          # keep whatever else the user put there
                if (out / name).exists():
                    old.mkdir(exist_ok=True)
                    os.replace(out / name, old / name)
            for name in FILES:
                os.replace(tmp / name, out / name)
            shutil.rmtree(old, ignore_errors=True)
            tmp.rmdir()
        else:
            os.replace(tmp, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out
