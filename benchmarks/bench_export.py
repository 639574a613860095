"""The exported C rule per precision and storage: size, accuracy, closed-loop success and
decision time, against the Python table controller on the same trials.

    python benchmarks/bench_export.py TABLE.h5 [--trials 10] [--speed 150cm/s] [--json]

For each export (float32 dense -- the tables exactly --, float32 and int16 sparse at
several bands, int16 dense): the tables' bytes as the C stores them; `trials` insertions
recorded with the Python table controller (calibration errors drawn in the task's box,
the contact and the wrench monitor alternating, seeded) replayed through the C rule --
the share of decisions identical to the bit, the decisions that met a cell the export did
not store, the largest command difference (u-space, mm/s); the same trials run in closed
loop by the C rule (successes against Python's); and its median decision time on the
replay of bench_decision.py (dual peg at 30 deg, 64 cm/s). One machine, one run: read the
ratios, not the absolute times.

JSON: {"table_file", "trials", "speed_mm_s", "python": {"successes"},
       "exports": [{"precision", "storage", "band_mm", "table_bytes", "cells_stored_share",
                    "identical_share", "not_stored", "outside_band", "decisions",
                    "max_diff_mm_s", "successes",
                    "decision_ns": {"median", "p99", "max"}}]}
"""
from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np

from compiler.task.units import parse_speed
from export.ffi import CController, load_rule
from export.write import build_export
from runtime.calibration import draw_errors
from runtime.executor import Plan
from runtime.latency import DecisionClock
from runtime.run import (LatencyConfig, MonitorConfig, RunConfig, build_controller,
                         localiser_box, loop_delay, reference_observations, run_insertion,
                         setup_of)
from runtime.tableset import TableSet

EXPORTS = (("float32", "dense", None), ("float32", "sparse", 2.0), ("int16", "dense", None),
           ("int16", "sparse", 2.0), ("int16", "sparse", 1.0), ("int16", "sparse", 0.5),
           ("int16", "sparse", 0.25))


def trials(setup, n: int, speed: float) -> list:
    box = localiser_box(setup, RunConfig())
    errors = draw_errors(box, n, seed=11)
    return [RunConfig(speed=speed, seed=k, calibration_error=tuple(float(v) for v in errors[k]),
                      start_lift=3.0, latency=LatencyConfig(fixed=3e-6),
                      monitor=MonitorConfig(kind="contact" if k % 2 == 0 else "wrench",
                                            noise=0.0 if k % 2 == 0 else 0.5))
            for k in range(n)]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("table")
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--speed", default="150cm/s")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    tables = TableSet.load(args.table)
    setup = setup_of(tables)
    speed = parse_speed(args.speed)
    cases = trials(setup, args.trials, speed)
    lead = loop_delay(cases[0], DecisionClock(fixed=3e-6))
    recorded = [run_insertion(tables, cfg) for cfg in cases]
    python_ok = sum(r.success for r in recorded)
    ref = reference_observations(tables, RunConfig(speed=640.0, angle=np.radians(30), seed=0))
    rows = []
    for precision, storage, band in EXPORTS:
        export = build_export(tables, setup, precision, storage, band or 6.0)
        rule = load_rule(export.files)
        same = total = not_stored = outside = ok = 0
        worst = 0.0
        for cfg, rec in zip(cases, recorded):
            py = build_controller("table", setup, cfg, lead)
            c = CController(rule, Plan.of(tables), cfg.speed, lead=lead,
                            box=localiser_box(setup, cfg))
            expect = [py.decide(o) for o in rec.observations]
            got, _ = c.replay(rec.observations)
            not_stored += c.all_events().get("not_stored", 0)
            outside += c.all_events().get("outside_band", 0)
            for a, b in zip(expect, got):
                total += 1
                same += a.qdot == b.qdot and a.mode == b.mode and a.transition == b.transition
                d = np.subtract(a.qdot, b.qdot) * (1.0, 1.0, float(tables.lever))
                worst = max(worst, float(np.sqrt(d @ d)))
            loop = CController(rule, Plan.of(tables), cfg.speed, lead=lead,
                               box=localiser_box(setup, cfg))
            ok += run_insertion(tables, dataclasses.replace(cfg, controller="table-c"),
                                controller=loop).success
        timer = CController(rule, Plan.of(tables), 640.0, lead=lead,
                            box=localiser_box(setup, RunConfig()))
        timer.reset()
        timer.time_decisions(ref, 1)
        timer.reset()
        ns = timer.time_decisions(ref, 5)
        rows.append({"precision": precision, "storage": storage, "band_mm": band,
                     "table_bytes": export.report["table_bytes"],
                     "cells_stored_share": export.report["cells_stored_share"],
                     "identical_share": same / max(total, 1), "not_stored": not_stored,
                     "outside_band": outside, "decisions": total,
                     "max_diff_mm_s": worst, "successes": ok,
                     "decision_ns": {"median": float(np.median(ns)),
                                     "p99": float(np.percentile(ns, 99)),
                                     "max": float(ns.max())}})
        if not args.json:
            r = rows[-1]
            print(f"{precision:7s} {storage:6s} {band or '':>4} mm  {r['table_bytes'] / 1024:8.0f} KiB"
                  f"  identical {r['identical_share']:.3f}  not stored {not_stored:5d}"
                  f"  off band {outside:5d}/{total}"
                  f"  max diff {worst:8.3f} mm/s  success {ok}/{len(cases)} (python "
                  f"{python_ok})  median {r['decision_ns']['median']:.0f} ns", flush=True)
    report = {"table_file": args.table, "trials": len(cases), "speed_mm_s": speed,
              "python": {"successes": python_ok}, "exports": rows}
    if args.json:
        print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
