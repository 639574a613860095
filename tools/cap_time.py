"""Where an insertion's time goes: per recognised contact state, the time the run took and
the time the same path would take at the approach-speed cap itself.

    python tools/cap_time.py TABLE --speed 150cm/s [--seed K] [--seeds N] [--monitor wrench]
                             [--json]

With --seeds N, seeds K .. K + N - 1: the median of both totals and each state's mean ms.

The run is `deca run`'s (the table controller, the default robot). At every tick the cap is
evaluated exactly (compiler/synthesis/approach.py speed_cap, the task's force bound as
compiled) at the sampled configuration, along the direction the robot was moving, for the
recognised state; the path's length over that cap, summed, is the time a controller that
always ran at the cap (no table cells, no pose-estimate margin, no regain delays) would need
on this path. The gap between the two columns is what the executor loses; the second column
is what the safety model itself costs. Each state's at-cap time is split by the pair that
sets the cap there, and the third column is the part of it where that pair is within
touch_speed x brake_time of contact: there the cap's touch term (the impact limit) is at
least its distance term (the braking), so a shorter brake time could not double the speed
(the dual peg: most of it). The path is the run's: a faster controller would take another.
"""
from __future__ import annotations

import argparse
import json
from collections import Counter

import numpy as np

from compiler.synthesis.approach import speed_cap
from compiler.task.units import parse_speed
from runtime.run import MonitorConfig, RunConfig, run_insertion, setup_of
from runtime.tableset import TableSet


def cap_time(table_path: str, speed: float, seed: int = 0, monitor: str = "contact") -> dict:
    """speed in mm/s. Returns the run's outcome and, per recognised state in order of first
    appearance: ms taken, ms at the cap, and the at-cap ms per limiting pair."""
    tables = TableSet.load(table_path)
    res = run_insertion(tables, RunConfig(speed=speed, seed=seed,
                                          monitor=MonitorConfig(kind=monitor)))
    setup = setup_of(tables)
    model, task = setup.analysis.model, setup.task
    pairs = sorted(set().union(*setup.analysis.space.markings))
    lever = task.lever
    s = res.samples
    t = np.asarray(s["t"])
    q = np.asarray(s["q"], float)
    qd = np.asarray(s["robot_qdot"], float)
    states: dict = {}
    for k in range(len(t) - 1):
        m = frozenset(s["marking"][k])
        rec = states.setdefault(m, {"taken_ms": 0.0, "at_cap_ms": 0.0, "near_ms": 0.0,
                                    "by_pair": Counter()})
        rec["taken_ms"] += (t[k + 1] - t[k]) * 1e3
        dq = q[k + 1] - q[k]
        ds = float(np.sqrt(dq[0] ** 2 + dq[1] ** 2 + (dq[2] * lever) ** 2))
        v = float(np.sqrt(qd[k, 0] ** 2 + qd[k, 1] ** 2 + (qd[k, 2] * lever) ** 2))
        if ds == 0.0 or v == 0.0:
            continue
        u = (qd[k] / v)[None]
        caps = [speed_cap(model, m, q[k][None], u, task.touch_speed, task.brake_time,
                          pairs=[p])[0] for p in pairs]
        j = int(np.argmin(caps))
        cap = min(speed, caps[j])
        rec["at_cap_ms"] += ds / cap * 1e3
        rec["by_pair"][pairs[j] if caps[j] < speed else "speed"] += ds / cap * 1e3
        if caps[j] < speed and _near(model, m, q[k], pairs[j], task):
            rec["near_ms"] += ds / cap * 1e3
    rows = [{"marking": sorted(m), "taken_ms": r["taken_ms"], "at_cap_ms": r["at_cap_ms"],
             "near_ms": r["near_ms"], "limiting_pairs_ms": dict(r["by_pair"].most_common(4))}
            for m, r in states.items()]
    return {"table": table_path, "speed_mm_s": speed, "seed": seed, "monitor": monitor,
            "success": res.success, "cause": res.cause, "time_s": res.time_s,
            "at_cap_s": sum(r["at_cap_ms"] for r in rows) / 1e3,
            "near_s": sum(r["near_ms"] for r in rows) / 1e3, "states": rows}


def _near(model, marking, q, pair, task) -> bool:
    """Whether `pair`, the one that sets the cap at q, is within touch_speed x brake_time
    of contact: there the cap's touch term is at least its distance term, so no shorter
    brake time could even double the speed."""
    dist = model.closing_geometry(np.asarray(q, float)[None], which=[model.index[pair]]).dist
    return float(dist[0, 0]) <= task.touch_speed * task.brake_time


def over_seeds(table_path: str, speed: float, seed: int, n: int,
               monitor: str = "contact") -> dict:
    """cap_time for seeds seed .. seed + n - 1: the medians of the run's time and of its
    time at the cap, and per recognised state the mean ms taken and at the cap (a state a
    run never enters counts 0 in it)."""
    runs = [cap_time(table_path, speed, k, monitor) for k in range(seed, seed + n)]
    states: dict = {}
    for run in runs:
        for r in run["states"]:
            rec = states.setdefault(tuple(r["marking"]), [0.0, 0.0, 0.0])
            rec[0] += r["taken_ms"] / n
            rec[1] += r["at_cap_ms"] / n
            rec[2] += r["near_ms"] / n
    rows = [{"marking": list(m), "taken_ms": v[0], "at_cap_ms": v[1], "near_ms": v[2]}
            for m, v in sorted(states.items(), key=lambda kv: -kv[1][0])]
    return {"table": table_path, "speed_mm_s": speed, "seeds": [seed, seed + n - 1],
            "monitor": monitor, "successes": sum(r["success"] for r in runs),
            "median_time_s": float(np.median([r["time_s"] for r in runs])),
            "median_at_cap_s": float(np.median([r["at_cap_s"] for r in runs])),
            "median_near_s": float(np.median([r["near_s"] for r in runs])),
            "states": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("table")
    ap.add_argument("--speed", required=True, help="with a unit, e.g. 150cm/s")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seeds", type=int, default=None, help="runs from --seed on: medians")
    ap.add_argument("--monitor", choices=("contact", "wrench"), default="contact")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    speed = parse_speed(a.speed)
    many = a.seeds is not None
    out = (over_seeds(a.table, speed, a.seed, a.seeds, a.monitor) if many
           else cap_time(a.table, speed, a.seed, a.monitor))
    if a.json:
        print(json.dumps(out, indent=2))
        return 0
    if many:
        print(f"seeds {out['seeds'][0]}-{out['seeds'][1]}: {out['successes']} inserted, "
              f"median {out['median_time_s'] * 1e3:.0f} ms; at the cap "
              f"{out['median_at_cap_s'] * 1e3:.0f} ms, {out['median_near_s'] * 1e3:.0f} of them "
              f"near contact (states: mean ms over the seeds)")
    else:
        print(f"{out['cause']} in {out['time_s'] * 1e3:.0f} ms; at the cap along the same "
              f"path {out['at_cap_s'] * 1e3:.0f} ms, {out['near_s'] * 1e3:.0f} of them near "
              f"contact")
    print(f"  {'recognised state':34s} {'taken ms':>9s} {'at cap ms':>9s} {'near ms':>8s}"
          f"  limiting pairs (ms)")
    for r in out["states"]:
        lim = ", ".join(f"{p} {v:.0f}" for p, v in r.get("limiting_pairs_ms", {}).items())
        print(f"  {'{' + ', '.join(r['marking']) + '}':34s} {r['taken_ms']:9.1f} "
              f"{r['at_cap_ms']:9.1f} {r['near_ms']:8.1f}  {lim}")
    return 0

if __name__ == "__main__":
    raise SystemExit(main())
