"""Where an insertion's time goes: per recognised contact state, the time the run took and
the time the same path would take at the approach-speed cap itself.

    python tools/cap_time.py TABLE --speed 150cm/s [--seed K] [--seeds N] [--monitor wrench]
                             [--controller online-exact] [--latency S] [--json]

With --seeds N, seeds K .. K + N - 1: the median of every total and each state's mean ms.

The run is `deca run`'s (the table controller unless --controller; the default robot). At
every tick the cap is evaluated exactly (compiler/synthesis/approach.py speed_cap, the
task's force bound as compiled) at the sampled configuration, along the direction the robot
was moving, for the recognised state; the path's length over that cap, summed, is the time
a controller that always ran at the cap (no table cells, no pose-estimate margin, no regain
delays) would need on this path. The gap between the two columns is what the executor
loses; the second column is what the safety model itself costs. Each state's at-cap time is
split by the pair that sets the cap there, and the third column is the part of it where
that pair is within touch_speed x brake_time of contact: there the cap's touch term (the
impact limit) is at least its distance term (the braking), so a shorter brake time could
not double the speed (the dual peg: most of it). The path is the run's: a faster controller
would take another.

Then the executor's own caps, over the ticks its table path commanded (NetController's
speed_log): the same path's ms at the table cell's cap (the smallest of the cell's
corners), then also at the delay's (the cap where the command in force leaves the part),
then also at the estimate's spread (runtime/loading.py spread_cap): each stage's ms minus
the one before is what that margin costs, and the last against the ms taken is what the
wrist and the servo add.
"""
from __future__ import annotations

import argparse
import json
from bisect import bisect_right
from collections import Counter

import numpy as np

from compiler.synthesis.approach import speed_cap
from compiler.task.units import parse_speed, parse_time
from runtime.latency import DecisionClock
from runtime.loading import spread_cap
from runtime.run import (LatencyConfig, MonitorConfig, RunConfig, build_controller, loop_delay,
                         run_insertion, setup_of)
from runtime.tableset import TableSet


STAGES = ("cell_ms", "delay_ms", "spread_ms")   # the executor's caps, in the order applied


def cap_time(table_path: str, speed: float, seed: int = 0, monitor: str = "contact",
             controller: str = "table", decision: float | None = None) -> dict:
    """speed in mm/s. Returns the run's outcome and, per recognised state in order of first
    appearance: ms taken, ms at the cap, ms near contact, the at-cap ms per limiting pair,
    and the ms at the executor's own caps (STAGES: the table cell's, then with the delay's,
    then with the estimate's spread) over the ticks its table path commanded (table_ms
    taken there). controller: a net controller of `deca run` (table, online-exact, ...):
    for an online one the stages are its own cap at q, the delay's and the spread's.
    decision: a fixed decision time (s) instead of the measured one (deterministic runs)."""
    tables = TableSet.load(table_path)
    cfg = RunConfig(speed=speed, seed=seed, monitor=MonitorConfig(kind=monitor),
                    controller=controller, latency=LatencyConfig(fixed=decision))
    setup = setup_of(tables)
    lat = cfg.latency
    clock = DecisionClock(lat.fixed, None, lat.cpu_scale, cfg.seed, cfg.controller)
    ctl = build_controller(cfg.controller, setup, cfg, loop_delay(cfg, clock))
    if not hasattr(ctl, "speed_log"):
        raise ValueError(f"--controller {controller}: its caps are not recorded (give a net "
                         f"controller run in Python: table, online-exact, online-daqp, online)")
    ctl.speed_log = log = []
    ctl.decide = _observed(ctl, seen := [])
    res = run_insertion(tables, cfg, controller=ctl)
    at = [e[0] for e in seen]
    logged = [e[0] for e in log]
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
                                    "table_ms": 0.0, **{st: 0.0 for st in STAGES},
                                    "floor_ms": 0.0, "by_pair": Counter()})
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
        i = bisect_right(at, t[k] + 1e-12) - 1
        spread, to_goal = seen[i][1:] if i >= 0 else (0.0, False)
        ahead = q[k] + qd[k] * ctl.lead
        floor = spread_cap(min(cap, speed_cap(model, m, ahead[None], u, task.touch_speed,
                                              task.brake_time, pairs=pairs)[0]), spread, task)
        if to_goal:
            floor = ctl._goal_turned(floor, float(u[0, 2]) * lever, float(q[k, 2]))
        rec["floor_ms"] += ds / max(floor, 1e-9) * 1e3
        # the decision in force at this tick: the last one sampled at or before it
        d = bisect_right(logged, t[k] + 1e-12) - 1
        if d >= 0 and log[d][1] is not None:
            rec["table_ms"] += (t[k + 1] - t[k]) * 1e3
            for st, c in zip(STAGES, log[d][1:]):
                rec[st] += ds / min(speed, max(c, 1e-9)) * 1e3
    rows = [{"marking": sorted(m), **{k: v for k, v in r.items() if k != "by_pair"},
             "limiting_pairs_ms": dict(r["by_pair"].most_common(4))}
            for m, r in states.items()]
    total = lambda key: sum(r[key] for r in rows) / 1e3
    return {"table": table_path, "speed_mm_s": speed, "seed": seed, "monitor": monitor,
            "controller": controller, "success": res.success, "cause": res.cause,
            "time_s": res.time_s,
            "at_cap_s": total("at_cap_ms"), "near_s": total("near_ms"),
            "table_s": total("table_ms"), **{st[:-3] + "_s": total(st) for st in STAGES},
            "floor_s": total("floor_ms"), "states": rows}


def _observed(ctl, seen: list):
    """ctl.decide, also appending (t, the estimate's spread along the command in mm --
    runtime/loading.py spread_cap's margin, 0 without a localiser --, whether the decision
    is bound for the goal) to `seen` at every decision. The decision is unchanged."""
    decide = ctl.decide

    def observed(obs):
        d = decide(obs)
        loc = ctl.localiser
        moving = any(v != 0.0 for v in d.qdot)
        seen.append((obs.t, loc.margin(obs.q, d.qdot) if loc is not None and moving else 0.0,
                     d.transition is not None and bool(ctl._to_goal.get(d.transition))))
        return d
    return observed


def _near(model, marking, q, pair, task) -> bool:
    """Whether `pair`, the one that sets the cap at q, is within touch_speed x brake_time
    of contact: there the cap's touch term is at least its distance term, so no shorter
    brake time could even double the speed."""
    dist = model.closing_geometry(np.asarray(q, float)[None], which=[model.index[pair]]).dist
    return float(dist[0, 0]) <= task.touch_speed * task.brake_time


COLUMNS = ("taken_ms", "at_cap_ms", "near_ms", "table_ms") + STAGES + ("floor_ms",)
TOTALS = ("time_s",) + tuple(c[:-3] + "_s" for c in COLUMNS[1:])   # cap_time's totals


def over_seeds(table_path: str, speed: float, seed: int, n: int, monitor: str = "contact",
               controller: str = "table", decision: float | None = None) -> dict:
    """cap_time for seeds seed .. seed + n - 1: the median of each total, and per
    recognised state each column's mean ms (a state a run never enters counts 0 in it)."""
    runs = [cap_time(table_path, speed, k, monitor, controller, decision)
            for k in range(seed, seed + n)]
    states: dict = {}
    for run in runs:
        for r in run["states"]:
            rec = states.setdefault(tuple(r["marking"]), dict.fromkeys(COLUMNS, 0.0))
            for col in COLUMNS:
                rec[col] += r[col] / n
    rows = [{"marking": list(m), **v}
            for m, v in sorted(states.items(), key=lambda kv: -kv[1]["taken_ms"])]
    return {"table": table_path, "speed_mm_s": speed, "seeds": [seed, seed + n - 1],
            "monitor": monitor, "controller": controller,
            "successes": sum(r["success"] for r in runs),
            **{"median_" + k: float(np.median([r[k] for r in runs])) for k in TOTALS},
            "states": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("table")
    ap.add_argument("--speed", required=True, help="with a unit, e.g. 150cm/s")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seeds", type=int, default=None, help="runs from --seed on: medians")
    ap.add_argument("--monitor", choices=("contact", "wrench"), default="contact")
    ap.add_argument("--controller", default="table",
                    help="a net controller of deca run: table (default), online-exact, ...")
    ap.add_argument("--latency", type=parse_time, default=None,
                    help="a fixed decision time, in s or with a unit (20us; default: "
                    "measured, as deca run)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    speed = parse_speed(a.speed)
    many = a.seeds is not None
    try:
        out = (over_seeds(a.table, speed, a.seed, a.seeds, a.monitor, a.controller, a.latency)
               if many else cap_time(a.table, speed, a.seed, a.monitor, a.controller, a.latency))
    except ValueError as exc:
        ap.error(str(exc))
    if a.json:
        print(json.dumps(out, indent=2))
        return 0
    tot = {k: out[("median_" if many else "") + k] * 1e3 for k in TOTALS}
    head = (f"seeds {out['seeds'][0]}-{out['seeds'][1]}: {out['successes']} inserted, median"
            if many else f"{out['cause']} in")
    print(f"{head} {tot['time_s']:.0f} ms; at the cap along the same path "
          f"{tot['at_cap_s']:.0f} ms, {tot['near_s']:.0f} of them near contact. On the table "
          f"path {tot['table_s']:.0f} ms taken: at its cells' caps {tot['cell_s']:.0f}, with "
          f"the delay's {tot['delay_s']:.0f}, with the estimate's spread {tot['spread_s']:.0f}. "
          f"The model's floor (the exact cap with the delay's, the spread's and the goal "
          f"turn) {tot['floor_s']:.0f} ms"
          + (" (medians; states: mean ms over the seeds)" if many else ""))
    print(f"  {'recognised state':30s} {'taken':>6s} {'at cap':>6s} {'near':>6s} "
          f"{'table':>6s} {'cell':>6s} {'+delay':>6s} {'+spread':>7s} {'floor':>6s}  "
          f"limiting pairs (ms)")
    for r in out["states"]:
        lim = ", ".join(f"{p} {v:.0f}" for p, v in r.get("limiting_pairs_ms", {}).items())
        cols = " ".join(f"{r[c]:6.1f}" for c in COLUMNS[:-2])
        print(f"  {'{' + ', '.join(r['marking']) + '}':30s} {cols} {r['spread_ms']:7.1f} "
              f"{r['floor_ms']:6.1f}  {lim}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
