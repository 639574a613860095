"""Simulated seconds per wall-clock second of runtime.world.World at its default settings.

    python benchmarks/bench_world.py [--repeats 5] [--seconds 0.2] [--json]

Cases (1 kHz control ticks: step(1e-3) then sense(), as an executor would run it):
  free     dual peg in free space, robot at 100 mm/s
  sliding  single peg flat on surface 5 ({b-5, c-5}), 2 N wrist preload, sliding at 50 mm/s
Each case also reports the cost with World.truth() every tick (what `deca monitor` adds).
Medians over repeats. Run from the repository root with deca installed; --json prints one
JSON object on stdout, with "ratios": each case's rate with truth() against the same case
without it (the baseline measured in the same run), and sliding against free.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

from compiler.task.load import load_task
from runtime.world import World

ROOT = Path(__file__).resolve().parents[1]


def _case(name):
    if name == "free":
        task = load_task(str(ROOT / "tasks/dual_peg.yaml"))
        return task, task.initial_pose, (0.0, 0.0, 0.0), (0.0, 100.0, 0.0)
    task = load_task(str(ROOT / "tasks/single_peg.yaml"))
    return task, (35.0, 21.2807144, 0.0), (0.0, 0.4, 0.0), (50.0, 0.0, 0.0)


def bench(name, seconds, with_truth):
    task, q0, offset, qdot = _case(name)
    w = World(task, seed=0)
    w.reset(q0)
    w.place_robot((q0[0] + offset[0], q0[1] + offset[1], q0[2]))
    w.step(0.02)                           # settle the preload
    w.command(qdot)
    n = int(round(seconds / 1e-3))
    t0 = time.perf_counter()
    for _ in range(n):
        w.step(1e-3)
        s = w.sense()
        if with_truth:
            w.truth()
    wall = time.perf_counter() - t0
    if name == "sliding":
        assert s.contacts == {"b-5", "c-5"}, s.contacts     # still sliding in contact
    return n * 1e-3 / wall


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=0.2, help="simulated seconds per repeat")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    w = World(load_task(str(ROOT / "tasks/single_peg.yaml")))
    out = {"dt_s": w.dt, "iterations": w.settings.iterations, "control_dt_s": 1e-3,
           "repeats": args.repeats, "seconds": args.seconds, "cases": {}}
    for name in ("free", "sliding"):
        for truth in (False, True):
            rates = [bench(name, args.seconds, truth) for _ in range(args.repeats)]
            key = name + ("+truth" if truth else "")
            out["cases"][key] = {"sim_s_per_wall_s": round(statistics.median(rates), 3),
                                 "min": round(min(rates), 3), "max": round(max(rates), 3)}
    rate = {k: v["sim_s_per_wall_s"] for k, v in out["cases"].items()}
    out["ratios"] = {"free+truth_vs_free": round(rate["free+truth"] / rate["free"], 3),
                     "sliding+truth_vs_sliding": round(rate["sliding+truth"] / rate["sliding"], 3),
                     "sliding_vs_free": round(rate["sliding"] / rate["free"], 3)}
    if args.json:
        json.dump(out, sys.stdout, indent=2)
        print()
    else:
        print(f"World at dt = {out['dt_s']:g} s, {out['iterations']} iterations, 1 kHz ticks; "
              f"median of {args.repeats} x {args.seconds:g} s")
        for key, r in out["cases"].items():
            print(f"  {key:14s} {r['sim_s_per_wall_s']:7.3f} simulated s / wall s "
                  f"(min {r['min']:.3f}, max {r['max']:.3f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
