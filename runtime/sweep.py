"""Many insertions: trials as pure work units (local pool or Dask cluster), and their summary.

A trial is plain data in (the table path, a RunConfig as a dict) and plain data out (a small
dict of the result: no per-tick samples), so it pickles cheaply and runs anywhere. Each
worker process loads a table file once (`_tables`, an lru_cache keyed by path).

Seeds are paired: trial k of every (controller, speed, angle) cell uses seed + k, so every
controller and every speed sees the same initial errors (the same drawn offsets, and the
same drawn angles when no angle is given), and a comparison between controllers is paired.

summarise(trials) -> {"results": [one entry per (controller, speed)], "speed_at_90": {...}}
  success_rate     successes / trials
  median_time_s    median insertion time of the successful trials (None if none)
  median_peak_force_n  median peak contact force over all trials
  latency_us       {median, p99, max} of the applied per-decision compute time (us),
                   pooled over all decisions of the cell's trials; compute_us the same
                   for the wall time measured in the trial itself
  wilson95         [lo, hi]: Wilson score 95 % interval of the success rate
  unwanted, recoveries  means per trial
  causes           {cause: count}
  max_speed_90     per controller: the highest tested speed (mm/s) up to which every
                   tested speed succeeds in >= 90 % of trials (None: not even the lowest)
  speed_at_90      per controller: the lowest tested speed (mm/s) whose success rate is
                   below 0.9, None if it never falls below

A trial's record (run_trial) also carries `decisions` (how many decisions the loop made:
one per entry of latency_s) and `tick_s` (the shortest control period, RunConfig.tick): the
next decision comes max(tick_s, this one's latency_s) later (runtime/run.py), so the time a
mode was in command follows from its count in `events` (benchmarks/bench_gallery.py).
"""
from __future__ import annotations

import dataclasses
import functools
import os
import numpy as np

from compiler.engine import run_units

from .calibration import draw_errors
from .run import RunConfig, latency_summary, run_insertion

THRESHOLD = 0.9


@functools.lru_cache(maxsize=4)
def _tables(path: str):
    from .tableset import TableSet
    return TableSet.load(path)


@dataclasses.dataclass(frozen=True)
class SweepGrid:
    """The cells of a sweep: every controller at every speed and angle, `trials` seeds each."""

    controllers: tuple                # controller names (runtime.run.CONTROLLERS)
    speeds: tuple                     # mm/s
    angles: tuple = (None,)           # rad; None: drawn from the task's uncertainty by seed
    trials: int = 1                   # seeds per (controller, speed, angle)
    seed: int = 0                     # trial k uses seed + k in every cell (paired)
    calibration: tuple | None = None  # half-widths (mm, mm, rad): trial k's calibration
    #                                   error drawn uniformly within them (the same draw in
    #                                   every cell: runtime/calibration.draw_errors); None: none


def work_units(table, grid: SweepGrid, base=None, profiles=None) -> list:
    """Plain-data work units: one per (controller, speed, angle, k); seed + k in every cell.

    base: a RunConfig whose other fields every trial shares; profiles: {controller:
    LatencyProfile} replayed in that controller's trials (unless base fixes the latency)."""
    base = dataclasses.replace(base or RunConfig(), record=False)
    profiles = profiles or {}
    controllers, speeds, angles = grid.controllers, grid.speeds, grid.angles
    trials, seed = grid.trials, grid.seed
    errors = (draw_errors(grid.calibration, trials, seed) if grid.calibration is not None
              else None)
    units = []
    for ctl in controllers:
        cfg_c = base
        if base.latency.fixed is None and ctl in profiles:
            prof = profiles[ctl]
            cfg_c = dataclasses.replace(base, latency=dataclasses.replace(
                base.latency, profile=tuple(prof.samples_us),
                profile_states=tuple(prof.states) or None))
        for v in speeds:
            for a in (angles or (None,)):
                for k in range(trials):
                    cfg = dataclasses.replace(cfg_c, controller=ctl, speed=float(v),
                                              angle=None if a is None else float(a),
                                              seed=int(seed) + k)
                    if errors is not None:
                        cfg = dataclasses.replace(cfg, calibration_error=tuple(
                            float(e) for e in errors[k]))
                    units.append({"table": str(table), "config": cfg.to_dict(), "trial": k})
    return units


def run_trial(unit: dict) -> dict:
    """One insertion from plain data; a small plain dict back (an exception is a failure
    with cause 'error', so one bad trial does not end a sweep)."""
    cfg = RunConfig.from_dict(unit["config"])
    out = {"controller": cfg.controller, "speed_mm_s": cfg.speed, "angle": cfg.angle,
           "trial": unit["trial"], "seed": cfg.seed,
           "calibration_error": [float(e) for e in (cfg.calibration_error or (0.0,) * 3)]}
    try:
        r = run_insertion(_tables(unit["table"]), cfg)
    except Exception as exc:          # noqa: BLE001 - reported as the trial's cause
        return {**out, "success": False, "cause": "error", "detail": f"{type(exc).__name__}: {exc}",
                "time_s": None, "peak_force_n": None, "q0": None, "trace": [],
                "latency_s": [], "compute_s": [], "events": {}, "unwanted": 0, "recoveries": 0,
                "decisions": 0, "tick_s": float(cfg.tick)}
    return {**out, "success": bool(r.success), "cause": r.cause, "detail": r.detail,
            "time_s": float(r.time_s), "peak_force_n": float(r.peak_force_n),
            "q0": [float(v) for v in r.q0],
            "trace": [(float(t), sorted(m)) for t, m in r.trace],
            "latency_s": [float(v) for v in r.latency_s],
            "compute_s": [float(v) for v in r.compute_s],
            "events": {k: int(v) for k, v in r.events.items()},
            "unwanted": int(r.unwanted), "recoveries": int(r.recoveries),
            "decisions": len(r.latency_s), "tick_s": float(cfg.tick),
            "estimate": None if r.estimate is None else [float(e) for e in r.estimate]}


def sweep(table, grid: SweepGrid, base=None, profiles=None, *, workers=None, progress=None,
          cluster=None, journal=None, table_sha=None) -> list:
    """Run every trial; results in work-unit order whatever ran where.

    base, profiles: see work_units. progress: called as progress(done, total) after each
    trial, and once at the start with the trials found in the journal. cluster: a Dask
    scheduler address or Client (the table file must be readable at the same path on every
    worker: a shared filesystem). journal: a compiler.engine.Journal; finished trials are
    kept there, and a run with the same journal only runs the missing ones. table_sha: the
    table file's content hash, part of every trial's journal key, so a recompiled table
    never reuses old trials.
    """
    units = work_units(table, grid, base, profiles)
    if table_sha is not None:
        for u in units:
            u["table_sha256"] = table_sha
    workers = workers or os.cpu_count() or 1
    report = (lambda done, total, resumed: progress(done, total)) if progress else None
    return run_units(run_trial, units, workers=workers, cluster=cluster, journal=journal,
                     progress=report, what="trials")


def wilson(k: int, n: int, z: float = 1.959964) -> tuple:
    """Wilson score interval for k successes in n trials (95 % by default)."""
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    # the interval holds p itself (at k = n, c + h is 1 only to rounding)
    return (float(min(p, max(0.0, c - h))), float(max(p, min(1.0, c + h))))


def _median(values):
    v = [x for x in values if x is not None]
    return float(np.median(v)) if v else None


def summarise(trials, threshold=THRESHOLD) -> dict:
    cells = {}
    for t in trials:
        cells.setdefault((t["controller"], float(t["speed_mm_s"])), []).append(t)
    results = []
    for (ctl, v), ts in sorted(cells.items(), key=lambda kv: (_order(kv[0][0]), kv[0][1])):
        n = len(ts)
        ok = [t for t in ts if t["success"]]
        causes = {}
        for t in ts:
            causes[t["cause"]] = causes.get(t["cause"], 0) + 1
        results.append({
            "controller": ctl, "speed_mm_s": v, "trials": n, "successes": len(ok),
            "success_rate": len(ok) / n, "wilson95": list(wilson(len(ok), n)),
            "median_time_s": _median(t["time_s"] for t in ok),
            "median_peak_force_n": _median(t["peak_force_n"] for t in ts),
            "latency_us": latency_summary([x for t in ts for x in t.get("latency_s", ())]),
            "compute_us": latency_summary([x for t in ts for x in t.get("compute_s", ())]),
            "unwanted": float(np.mean([t["unwanted"] for t in ts])),
            "recoveries": float(np.mean([t["recoveries"] for t in ts])),
            "causes": dict(sorted(causes.items())),
        })
    speed_at, reach = {}, {}
    for r in results:               # in order of speed within each controller
        c = r["controller"]
        speed_at.setdefault(c, None)
        reach.setdefault(c, None)
        if speed_at[c] is None:
            if r["success_rate"] < threshold:
                speed_at[c] = r["speed_mm_s"]
            else:
                reach[c] = r["speed_mm_s"]
    return {"results": results, "speed_at_90": speed_at, "max_speed_90": reach}


def _order(controller):
    known = ("table", "online-exact", "online-daqp", "online", "compliance")
    return (known.index(controller) if controller in known else len(known), controller)
