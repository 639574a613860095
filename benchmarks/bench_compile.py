"""Benchmark: deca compile on the dual peg at the default grid, and the executor's lookup.

Reports, measured in one run (medians of repeats; the machines are shared and noisy):
  - compile wall time (workers 1 and 2) and its stages (search, net, plan, tables,
    accuracy, write), table file size, interpolation accuracy;
  - the table blocks on one process solving each distinct projected configuration once
    (compiler/tables/grid.py) against solving every grid node (the same arrays);
  - the same table nodes through cvxpy + Clarabel (DPP re-solve), timed on a random sample
    of nodes and scaled to the node count: the speed-up of compiling with the exact solver;
  - one table lookup (numpy, Table.lookup) and one executor query (Table.command_at, in
    Python floats) against one online decision with the exact solver and with cvxpy +
    Clarabel at the same configurations.

    python benchmarks/bench_compile.py [--json] [--repeats N]     (from the repository root,
                                                                  deca installed)

--json prints one JSON object on stdout; its "ratios" are measured against a baseline of
the same run: 2 workers against 1, distinct configurations against every node, the exact
tables stage against cvxpy + Clarabel on the same nodes, a lookup against either online
decision, command_at against lookup, the exact online decision against Clarabel's.
"""
from __future__ import annotations

import argparse
import functools
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

import compiler.compile as compile_module
from compiler.compile import compile_task, control_for, table_of, write_result
from compiler.tables.grid import compute_block
from compiler.synthesis.controls import row_vectors
from compiler.synthesis.pipeline import synthesize
from compiler.synthesis.reference import ClarabelMaxMin
from compiler.task.load import load_task

ROOT = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--task", default=str(ROOT / "tasks" / "dual_peg.yaml"))
    args = ap.parse_args()
    task = load_task(args.task)

    times = {1: [], 2: []}
    result = None
    for workers in (2, 1):
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            result = compile_task(task, workers=workers)
            times[workers].append(time.perf_counter() - t0)
    with tempfile.TemporaryDirectory() as d:
        size = write_result(Path(d) / "t.h5", result)
    an, plan = result.analysis, result.plan
    blocks_s = _blocks_distinct_vs_every_node(an, plan, result.grid)
    nodes = sum(int(np.prod(r.arrays["u"].shape[:3])) for r in result.tables)

    # cvxpy + Clarabel on a sample of the same nodes (the unrelaxed solve only: a lower
    # bound on what it would need, since relaxation multiplies the solves)
    rng = np.random.default_rng(0)
    clarabel_s, exact_lookup, online_exact, online_clarabel, command_at = [], [], [], [], []
    for rec in result.tables:
        control = control_for(an, plan, rec.marking, rec.transition)
        axes = [np.linspace(lo, hi, n) for lo, hi, n in zip(rec.lo, rec.hi, rec.arrays["u"].shape[:3])]
        idx = rng.integers(0, rec.arrays["u"].shape[:3], size=(8, 3))
        Q = np.array([[axes[k][i[k]] for k in range(3)] for i in idx])
        _, G = row_vectors(an.model, control, Q, task.lever)
        solver = ClarabelMaxMin(G.shape[1])
        solver.solve(G[0])                                  # canonicalise once
        for g in G:
            clarabel_s.append(solver.solve(g)[2])
        table = table_of(rec)
        for q in Q:
            t0 = time.perf_counter()
            table.lookup(q)
            exact_lookup.append(time.perf_counter() - t0)
            x, y, a = (float(v) for v in q)
            t0 = time.perf_counter()
            table.command_at(x, y, a)
            command_at.append(time.perf_counter() - t0)
        for q in Q[:3]:
            t0 = time.perf_counter()
            synthesize(an.model, control, q, task.lever, solver="exact")
            online_exact.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            synthesize(an.model, control, q, task.lever, solver="clarabel")
            online_clarabel.append(time.perf_counter() - t0)
    per_node = statistics.median(clarabel_s)
    med = {w: statistics.median(v) for w, v in times.items()}
    report = {
        "task": task.name, "grid": list(result.grid), "tables": len(result.tables),
        "nodes": nodes, "compile_s": {"workers_1": med[1], "workers_2": med[2],
                                      "runs": {str(k): v for k, v in times.items()}},
        "stage_s": result.seconds, "bytes": size,
        "blocks_1_worker_s": blocks_s,
        "accuracy_deg": result.accuracy["overall"],
        "clarabel_per_node_s": per_node,
        "clarabel_estimate_s": per_node * nodes,
        "speedup_vs_clarabel": per_node * nodes / result.seconds["tables"],
        "lookup_us": 1e6 * statistics.median(exact_lookup),
        "command_at_us": 1e6 * statistics.median(command_at),
        "online_exact_us": 1e6 * statistics.median(online_exact),
        "online_clarabel_us": 1e6 * statistics.median(online_clarabel),
        "lookup_vs_online_clarabel": statistics.median(online_clarabel) / statistics.median(exact_lookup),
        "ratios": {
            "compile_workers_2_vs_1": med[2] / med[1],
            "blocks_distinct_vs_every_node": blocks_s["distinct"] / blocks_s["every_node"],
            "command_at_vs_lookup": statistics.median(command_at) / statistics.median(exact_lookup),
            "tables_exact_vs_clarabel_estimate": result.seconds["tables"] / (per_node * nodes),
            "lookup_vs_online_exact": statistics.median(exact_lookup) / statistics.median(online_exact),
            "lookup_vs_online_clarabel": statistics.median(exact_lookup) / statistics.median(online_clarabel),
            "online_exact_vs_clarabel": statistics.median(online_exact) / statistics.median(online_clarabel),
        },
        "targets": {"compile_s<=30": med[2] <= 30, "stretch<=10": med[2] <= 10,
                    "median_deg<=1": result.accuracy["overall"]["median"] <= 1,
                    "p95_deg<=5": result.accuracy["overall"]["p95"] <= 5},
    }
    if args.json:
        print(json.dumps(report, indent=2))
        return
    a = report["accuracy_deg"]
    print(f"{task.name}: {report['tables']} tables, {nodes} nodes at grid {result.grid}")
    print(f"compile: {med[2]:.2f} s with 2 workers, {med[1]:.2f} s with 1 (median of {args.repeats}); "
          f"file {size / 1e6:.2f} MB")
    print("stages (s): " + ", ".join(f"{k} {v:.2f}" for k, v in result.seconds.items()))
    print(f"table blocks on 1 process: {blocks_s['distinct']:.2f} s solving each distinct "
          f"configuration once, {blocks_s['every_node']:.2f} s solving every node "
          f"({blocks_s['every_node'] / blocks_s['distinct']:.1f}x)")
    print(f"accuracy (interpolated vs exact, off-grid realizable samples): median {a['median']:.3f} deg, "
          f"p95 {a['p95']:.3f} deg, max {a['max']:.1f} deg (n = {a['n']})")
    print(f"cvxpy + Clarabel: {per_node * 1e3:.2f} ms per node -> {per_node * nodes:.0f} s for the same "
          f"nodes; exact tables stage {result.seconds['tables']:.2f} s: {report['speedup_vs_clarabel']:.0f}x")
    print(f"one lookup {report['lookup_us']:.1f} us, command_at {report['command_at_us']:.1f} us; "
          f"one online decision: exact "
          f"{report['online_exact_us']:.0f} us, Clarabel {report['online_clarabel_us']:.0f} us "
          f"({report['lookup_vs_online_clarabel']:.0f}x the lookup)")
    print("targets: " + ", ".join(f"{k} {'met' if v else 'MISSED'}" for k, v in report["targets"].items()))


def _blocks_distinct_vs_every_node(an, plan, grid) -> dict:
    """s for every table block on this process: as compiled, and solving every grid node
    (compute_block(distinct=False); the same arrays)."""
    units = compile_module._table_units(an, plan, grid)
    compile_module.table_unit(units[0])                    # caches: the task's model
    out = {}
    for name, fn in (("distinct", compute_block),
                     ("every_node", functools.partial(compute_block, distinct=False))):
        compile_module.compute_block = fn
        try:
            t0 = time.perf_counter()
            for u in units:
                compile_module.table_unit(u)
            out[name] = time.perf_counter() - t0
        finally:
            compile_module.compute_block = compute_block
    return out


if __name__ == "__main__":
    main()
