"""One control decision: every controller on the same replayed decisions.

    python benchmarks/bench_decision.py [TABLE.h5] [--speed 64cm/s] [--angle 30deg|drawn]
                                        [--repeats 5] [--json]

A table-driven insertion (default: the dual peg at 30 deg; `--angle drawn` takes the
task's initial angle as seed 0 draws it; seed 0, zero compute time) is simulated
once and every decision's observation (recognised marking, sensed q and velocity, wrench,
time) recorded (runtime/run.py reference_observations). The same observations are then
replayed through each controller's `decide` -- one untimed warm-up pass, then --repeats
timed passes, each decision's sample its fastest pass (runtime/latency.py
time_decisions: the machine's own stalls removed, the decision's cost kept) -- so the
distribution is the cost of the decision alone, not of a different trajectory. The
machine is shared and noisy: read the medians; p99 and max are the decision's own tails.

JSON: {"table_file", "speed", "decisions", "repeats",
       "decision_us": {controller: {"n", "median", "p99", "max"}},
       "ratio_to_table": {controller: its median / the table's median},
       "pose_known": bool,
       "fastest_online": controller, "table_speedup_vs_fastest_online": float}
Without TABLE the task file's tables are compiled first (~20 s). `table-c` is the exported
C rule (export/, float32 dense: the tables exactly), timed in C per decision the same way
(fastest of the repeats, the clock's own ~20 ns removed); a call through ctypes would cost
more than the decision. --pose-known: without the calibration estimate.
"""
from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from compiler.task.units import parse_angle, parse_speed
from runtime.run import CONTROLLERS, RunConfig, measure_profiles, reference_observations
from runtime.tableset import TableSet

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("table", nargs="?", help="table file (default: compile tasks/dual_peg.yaml)")
    ap.add_argument("--speed", default="64cm/s")
    ap.add_argument("--angle", default="30deg",
                    help="initial angle, or 'drawn' for the task's seeded initial draw")
    ap.add_argument("--repeats", type=int, default=5, help="timed passes per controller")
    ap.add_argument("--controllers", default=",".join(CONTROLLERS))
    ap.add_argument("--pose-known", action="store_true",
                    help="no calibration estimate (the net controllers trust the robot's "
                    "frame): the rule alone, without the localiser's update")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    path = args.table
    if path is None:
        from compiler.compile import compile_task, write_result
        from compiler.task.load import load_task
        path = str(Path(tempfile.mkdtemp()) / "dual_peg.h5")
        write_result(path, compile_task(load_task(ROOT / "tasks" / "dual_peg.yaml"), workers=2))
    tables = TableSet.load(path)
    angle = None if args.angle == "drawn" else parse_angle(args.angle)
    cfg = RunConfig(speed=parse_speed(args.speed), angle=angle, seed=0,
                    calibration_box=(0.0, 0.0, 0.0) if args.pose_known else None)
    obs = reference_observations(tables, cfg)
    names = [c.strip() for c in args.controllers.split(",") if c.strip()]
    profiles = measure_profiles(tables, names, cfg, repeats=args.repeats, observations=obs)
    stats = {name: p.stats() for name, p in profiles.items()}
    online = [n for n in stats if n.startswith("online")]
    fastest = min(online, key=lambda n: stats[n]["median"]) if online else None
    table = stats.get("table", {}).get("median")
    out = {"table_file": path, "speed": args.speed, "angle": args.angle,
           "pose_known": args.pose_known, "decisions": len(obs),
           "repeats": args.repeats, "decision_us": stats,
           "ratio_to_table": ({n: s["median"] / table for n, s in stats.items()}
                              if table else {}),
           "fastest_online": fastest,
           "table_speedup_vs_fastest_online": (stats[fastest]["median"] / table
                                               if fastest and table else None)}
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"{len(obs)} decisions of one table-driven insertion at {args.speed}, replayed "
          f"{args.repeats}x through each controller (after one warm-up pass)")
    for k, s in stats.items():
        ratio = f"  {s['median'] / table:7.1f}x the table" if table else ""
        print(f"  {k:13s} median {s['median']:9.1f} us  p99 {s['p99']:9.1f} us  "
              f"max {s['max']:9.1f} us{ratio}")
    if out["table_speedup_vs_fastest_online"]:
        print(f"  the table decision is {out['table_speedup_vs_fastest_online']:.1f}x faster "
              f"than the fastest online one ({fastest}), medians")


if __name__ == "__main__":
    main()
