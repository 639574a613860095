"""One control decision: table-driven executor vs online cvxpy + Clarabel vs online exact.

    python benchmarks/bench_decision.py [TABLE.h5] [--speed 64cm/s] [--repeats 5] [--json]

A table-driven insertion of the dual peg (30 deg, seed 0) is simulated once and every
decision's input (recognised marking, sensed q, time) recorded. The same inputs are then
replayed through each controller's `decide` (monitor and policy included, as in the run
loop), each decision timed on the wall clock; repeated `--repeats` times, medians reported.
Identical inputs make the ratio the cost of the decision alone, not of a different
trajectory. The claim to check (issue 6): the table decision takes at most 1/100 of the
online cvxpy + Clarabel one. The machine is shared: read the medians, not the tails.
Without TABLE the task file's tables are compiled first (~20 s).
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from compiler.task.units import parse_speed  # noqa: E402
from runtime.executor import OnlineController, TableController  # noqa: E402
from runtime.run import RunConfig, _analysis, compiled_net, run_insertion  # noqa: E402
from runtime.tableset import TableSet  # noqa: E402


def record_inputs(tables, speed):
    """(marking, q, t) of every decision of one table-driven insertion."""
    inputs = []
    original = TableController.decide

    def spy(self, marking, q, t=0.0):
        inputs.append((marking, tuple(q), t))
        return original(self, marking, q, t)

    TableController.decide = spy
    try:
        result = run_insertion(tables, RunConfig(speed=speed, angle=np.radians(30.0), seed=0,
                                                 latency=2e-5, record=False))
    finally:
        TableController.decide = original
    return inputs, result


def controllers(tables, speed):
    from compiler.task.load import parse_task
    tf = tables.file
    task = parse_task(tf.task_text, tf.meta["task_name"] + ".yaml")
    an = _analysis(tf.task_text, task.path)
    net = compiled_net(tf)
    policy = {frozenset(p["from"]): p["transition"] for p in tf.plan["policy"]}
    null = tables.entries[frozenset()].table
    kw = dict(recoverable=frozenset(an.graph.nodes), null_box=(null.lo, null.hi),
              pairs=sorted(set().union(*an.space.markings)), costs=tables.cost_to_go)
    return {
        "table": lambda: TableController(tables, speed),
        "online": lambda: OnlineController(task, an.model, net, policy, speed, "clarabel", **kw),
        "online-exact": lambda: OnlineController(task, an.model, net, policy, speed, "exact", **kw),
    }


def replay(make, inputs):
    ctl = make()
    times = np.empty(len(inputs))
    for k, (marking, q, t) in enumerate(inputs):
        t0 = time.perf_counter()
        ctl.decide(marking, q, t)
        times[k] = time.perf_counter() - t0
    return times


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("table", nargs="?", help="table file (default: compile tasks/dual_peg.yaml)")
    ap.add_argument("--speed", default="64cm/s")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    speed = parse_speed(args.speed)
    path = args.table
    if path is None:
        from compiler.compile import compile_task, write_result
        from compiler.task.load import load_task
        path = str(Path(tempfile.mkdtemp()) / "dual_peg.h5")
        write_result(path, compile_task(load_task(ROOT / "tasks" / "dual_peg.yaml"), workers=2))
    tables = TableSet.load(path)
    inputs, result = record_inputs(tables, speed)
    makers = controllers(tables, speed)
    med = {name: [] for name in makers}
    for _ in range(args.repeats):
        for name, make in makers.items():
            med[name].append(float(np.median(replay(make, inputs))))
    out = {"table_file": path, "speed": args.speed, "decisions": len(inputs),
           "run_success": bool(result.success), "repeats": args.repeats,
           "median_decision_us": {k: float(np.median(v)) * 1e6 for k, v in med.items()}}
    m = out["median_decision_us"]
    out["ratio_table_to_online"] = m["table"] / m["online"]
    out["ratio_table_to_online_exact"] = m["table"] / m["online-exact"]
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"{len(inputs)} decisions of one table-driven insertion at {args.speed} "
          f"(success: {result.success}), replayed {args.repeats}x through each controller")
    for k, v in m.items():
        print(f"  {k:13s} median {v:9.1f} us")
    print(f"  table / online (cvxpy + Clarabel) = 1/{1 / out['ratio_table_to_online']:.0f}"
          f"   table / online-exact = 1/{1 / out['ratio_table_to_online_exact']:.0f}")


if __name__ == "__main__":
    main()
