"""deca export TABLE.h5 -o DIR: the tables and the decision rule as C99 for a real-time loop.

Writes DIR/deca_tables.h (the interface: deca_init, deca_decide, the state struct, the
statuses), DIR/deca_tables.c (the tables as static const arrays and the rule, no
allocation, no I/O), DIR/example.c (a minimal control loop) and DIR/Makefile
(docs/export.md). The table file is verified first; a file that does not verify is refused
with one line and nothing is written.

JSON: {"table_file", "table_sha256", "task", "task_sha256", "precision", "storage",
       "band_mm", "tables", "pairs", "policy_states", "nodes_dense", "nodes_stored",
       "cells_stored_share", "table_bytes", "table_bytes_by_precision": {precision: bytes},
       "source_bytes": {file: bytes}, "object_bytes": {"text", "rodata", "data"} | null,
       "out": DIR}
"""
from __future__ import annotations

from compiler.errors import DecaError

from .cli import emit_json
from .progress import bar

HELP = "write the tables and the decision rule as C99 (deca_tables.h/.c, example, Makefile)"
EPILOG = """\
precision: float64 and float32 hold the tables exactly (the compiler stores float32); int16
  stores a command component to 1.5e-5 and a cap 0.1 mm/s below its value (docs/export.md).
storage: sparse keeps, per state, the nodes within --band of its contact manifold (an
  interval per column of nodes; a query beyond it is moved onto it, status DECA_CLAMPED);
  dense keeps every node.
The exported rule is the Python executor's, decision for decision: tests/test_export_replay.py
replays recorded insertions of every task through both and compares the bit patterns."""


def add_arguments(p):
    p.add_argument("table", help="table file written by deca compile")
    p.add_argument("-o", "--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--precision", choices=("float64", "float32", "int16"), default="float32",
                   help="how the tables are stored (default float32, exact)")
    p.add_argument("--storage", choices=("sparse", "dense"), default="sparse",
                   help="keep only the nodes near each state's manifold (default) or all")
    p.add_argument("--band", default="2mm", metavar="LENGTH",
                   help="sparse storage's reach off the manifold, with a unit (default 2mm)")
    p.add_argument("--task", dest="against", metavar="TASK.yaml",
                   help="refuse the table file unless it was compiled from this task file")
    p.add_argument("--json", action="store_true", help="print the report as JSON")


def run(args) -> int:
    from compiler.task.units import parse_length
    try:
        band = parse_length(args.band)
    except ValueError as exc:
        raise DecaError(f"--band {args.band}: {exc}") from None
    if not band > 0.0:
        raise DecaError(f"--band {args.band}: must be positive")
    from runtime.run import setup_of
    from runtime.tableset import TableSet
    from export.write import build_export, write_export, object_sizes, table_bytes_by_precision
    tables = TableSet.load(args.table, task_file=args.against)     # TableError: one line
    with bar(1, "contact model", enabled=not args.json) as pbar:
        setup = setup_of(tables)
        pbar.update(1)
    with bar(len(tables.entries), "tables", enabled=not args.json) as pbar:
        def progress(items):
            for item in items:
                yield item
                pbar.update(1)
        export = build_export(tables, setup, args.precision, args.storage, band,
                              progress=progress)
    out = write_export(export, args.out)
    report = dict(export.report, out=str(out),
                  table_bytes_by_precision=table_bytes_by_precision(export),
                  object_bytes=object_sizes(out))
    if args.json:
        emit_json(report)
    else:
        kb = report["table_bytes"] / 1024
        obj = report["object_bytes"]
        print(f"wrote {out}/deca_tables.h, deca_tables.c, example.c, Makefile: "
              f"{report['tables']} tables, {report['precision']} {report['storage']}, "
              f"{kb:.0f} KiB of tables"
              + (f", object {(obj['text'] + obj['rodata']) / 1024:.0f} KiB" if obj else "")
              + f"; build with make -C {out}")
    return 0
