"""deca compare TABLE --speeds ... : table-driven against online control, success vs speed.

Trials run in parallel (runtime/sweep.py) on local processes or a Dask cluster
(--cluster); trial k of every (controller, speed, angle) cell uses seed + k, so all
controllers see the same initial errors. Finished trials are kept in .deca/compare-KEY/
until the report is written: an interrupted comparison continues when run again.

Decision times: each controller's `decide` is timed on the observations of one reference
insertion (the table controller at the middle speed and angle), and every trial replays
that profile by seed (runtime/latency.py): the same command line, seed and profile give
the same trials on an idle or a loaded machine. --latency-profile REPORT replays the
profiles of an earlier report; --latency S fixes the compute time instead.

JSON shape:
  {"task": str, "table": str, "seed": int, "trials": int (per controller, speed and angle),
   "workers": int, "cluster": str | null, "controllers": [str], "speeds": [str],
   "speeds_mm_s": [float],
   "angles": [str] | null (null: drawn from the task's uncertainty), "monitor": str,
   "noise_n": N, "robot": {"servo_rate_hz", "latency_s", "accel_m_s2"},
   "cpu_scale": float, "latency_s": float | null (null: the profiles), "t_max_s": s | null,
   "latency_profile": {controller: {"n", "median", "p99", "max", "samples_us": [...], "states": [...]}},
   "results": [{"controller", "speed": "150cm/s", "speed_mm_s", "trials", "successes",
                "success_rate", "wilson95": [lo, hi], "median_time_s" (successful
                trials; null if none), "median_peak_force_n",
                "latency_us": {"median", "p99", "max"} (compute time as applied),
                "compute_us": {"median", "p99", "max"} (wall time in the trials),
                "unwanted" (mean), "recoveries" (mean), "causes": {cause: count}}, ...],
   "max_speed_90": {controller: {"speed", "speed_mm_s"} | null},  highest tested speed up
                  to which every tested speed succeeds in >= 90 % of trials
   "speed_at_90": {controller: {"speed", "speed_mm_s"} | null},  first tested speed with
                  success below 90 %; null: never below within the tested speeds
   "calibration": "box" | "DX,DY,DA" | "none" (as given),
   "calibration_draw": [dx, dy, dalpha] | null (half-widths drawn within, task units),
   "calibration_box": [dx, dy, dalpha] (half-widths the localiser assumed, task units),
   "start_lift_mm": mm the start was moved back along the approach axis,
   "trials_detail": [{"controller", "speed", "seed", "trial", "calibration_error": [dx, dy,
                      dalpha] (task units), "calibration_estimate": [...] | null,
                      "success", "cause", "time_s", "peak_force_n"}, ...]  every trial,
   "seconds": float, "plot": str | null}
"""
from __future__ import annotations

import dataclasses
import os
import sys
import time
from pathlib import Path

from compiler.errors import DecaError

from . import jobs
from .cli import emit_json
from .outputs import FIGURE, check_output
from .cmd_run import (CONTROLLERS, MONITORS, add_loop_arguments, add_start_lift, angle_arg,
                      check_positive, latency_args, length_arg, load, pose_arg, profiles_for,
                      robot_args, speed_arg)
from .progress import bar

HELP = "compare the table-driven and online controllers: success rate against speed"


def add_arguments(p):
    p.add_argument("table", help="table file from `deca compile` (.h5)")
    p.add_argument("--speeds", default="37cm/s,64cm/s,150cm/s",
                   help="comma-separated speeds with units (default: %(default)s)")
    p.add_argument("--angles", help="comma-separated initial relative angles with units, e.g. "
                   "20deg,30deg,45deg (default: drawn from the task's initial uncertainty)")
    p.add_argument("--controllers", default=",".join(c for c in CONTROLLERS if c != "table-c"),
                   help=f"comma-separated, from {', '.join(CONTROLLERS)} "
                   "(default: %(default)s)")
    p.add_argument("--calibration", default="none", metavar="box|DX,DY,DA|none",
                   help="a calibration error per trial (where the fixture is against the "
                   "robot's belief), drawn uniformly and seeded within the task's "
                   "`calibration` box (box) or the half-widths given (task units, or each "
                   "with a unit: 2mm,2mm,1deg); the same draw for every controller "
                   "(default: none)")
    p.add_argument("--calibration-box", metavar="DX,DY,DA",
                   help="the half-widths the net controllers' localiser assumes (default: "
                   "the task's `calibration`)")
    add_start_lift(p)
    p.add_argument("--trials", type=int, default=10, metavar="N",
                   help="trials per controller, speed and angle (default: %(default)s)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help=f"processes (default: the cpu count, {os.cpu_count()})")
    p.add_argument("--seed", type=int, default=0,
                   help="trial k uses seed + k for every controller and speed (default: 0)")
    p.add_argument("--monitor", choices=MONITORS, default="contact",
                   help="contact-state monitor for every controller (default: %(default)s)")
    p.add_argument("--noise", type=float, default=0.0, metavar="N",
                   help="wrench sensor noise, N std (wrench monitor and compliance; default 0)")
    add_loop_arguments(p)
    p.add_argument("--t-max", type=float, metavar="S",
                   help="simulated time budget per trial in s (default: 1 s + 600 mm / speed)")
    jobs.add_arguments(p, "trials")
    p.add_argument("--plot", metavar="FILE", help="write success rate against speed (.png, .svg)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")


def calibration_draw(text, task):
    """--calibration: 'none' -> None, 'box' -> the task's box, 'DX,DY,DA' -> those."""
    word = text.strip().lower()
    if word == "none":
        return None
    if word == "box":
        if not any(task.calibration):
            raise DecaError(f"--calibration box: the task {task.name} states no calibration "
                            f"box (calibration: [dx, dy, dalpha] in its file); give one, "
                            f"e.g. --calibration 2mm,2mm,1deg")
        return tuple(task.calibration)
    return pose_arg(text, task, "--calibration", non_negative=True)


def _trial_row(t, task, speed_text) -> dict:
    """One trial of the report: what it met (its error, in task units) and how it ended."""
    est = t.get("estimate")
    return {"controller": t["controller"],
            "speed": speed_text.get(t["speed_mm_s"], f"{t['speed_mm_s']:g}mm/s"),
            "seed": t["seed"], "trial": t["trial"],
            "calibration_error": task.q_out(t["calibration_error"]),
            "calibration_estimate": None if est is None else task.q_out(est),
            "success": t["success"], "cause": t["cause"], "time_s": t["time_s"],
            "peak_force_n": t["peak_force_n"]}


def _split(text):
    return [s.strip() for s in text.split(",") if s.strip()]


def run(args) -> int:
    speeds = [(s, speed_arg(s, "--speeds")) for s in _split(args.speeds)]
    if not speeds:
        raise DecaError("--speeds: give at least one speed, e.g. 37cm/s,150cm/s")
    angles = ([(a, angle_arg(a, "--angles")) for a in _split(args.angles)]
              if args.angles is not None else None)
    if angles is not None and not angles:
        raise DecaError("--angles: give at least one angle, e.g. 30deg")
    controllers = _split(args.controllers)
    bad = [c for c in controllers if c not in CONTROLLERS]
    if bad or not controllers:
        raise DecaError(f"--controllers: unknown '{','.join(bad)}' "
                        f"(choose from {', '.join(CONTROLLERS)})")
    if args.trials < 1:
        raise DecaError("--trials must be at least 1")
    if args.workers is not None and args.workers < 1:
        raise DecaError("--workers must be at least 1")
    check_positive(args.cpu_scale, "--cpu-scale")
    check_positive(args.t_max, "--t-max")
    check_positive(args.noise, "--noise", allow_zero=True)
    robot = robot_args(args)
    fixed, given = latency_args(args)
    if args.plot:
        check_output(args.plot, FIGURE, "--plot", make_parents=True)       # before any work (deca/outputs.py)
    tables, task = load(args.table)                # refuse a bad table before any work
    from runtime.robot import slower_than_compiled
    reaction_warning = slower_than_compiled(robot, task)
    if reaction_warning:
        print(f"warning: {reaction_warning}", file=sys.stderr)
    workers = args.workers or os.cpu_count() or 1

    from runtime.run import LatencyConfig, MonitorConfig, RunConfig
    from runtime.sweep import SweepGrid, summarise, sweep
    draw = calibration_draw(args.calibration, task)
    assumed = (pose_arg(args.calibration_box, task, "--calibration-box", non_negative=True)
               if args.calibration_box is not None else None)
    base = RunConfig(monitor=MonitorConfig(kind=args.monitor, noise=args.noise), robot=robot,
                     latency=LatencyConfig(fixed=fixed, cpu_scale=args.cpu_scale),
                     t_max=args.t_max, seed=args.seed, calibration_box=assumed,
                     start_lift=length_arg(args.start_lift, task, "--start-lift"))
    # every controller's decision time measured once, on the observations of one reference
    # insertion at the middle speed and angle, then replayed by seed in its trials
    mid = dataclasses.replace(base, speed=sorted(v for _, v in speeds)[len(speeds) // 2],
                              angle=None if not angles else
                              sorted(a for _, a in angles)[len(angles) // 2])
    profiles = {} if fixed is not None else profiles_for(tables, controllers, mid, given,
                                                         args.json)
    speed_text = {v: s for s, v in speeds}
    total = len(controllers) * len(speeds) * len(angles or [None]) * args.trials
    t0 = time.perf_counter()
    pbar = bar(total, "trials", enabled=not args.json)
    pbar.unit = "trial"

    def progress(done, n):
        pbar.n = done
        pbar.refresh()

    sha = tables.file.meta["content_sha256"]
    partial = Path(".deca") / f"compare-{sha[:16]}"
    journal = jobs.journal(partial, args.fresh)
    noted = []

    def progress_and_note(done, n):
        if not noted:
            noted.append(True)
            jobs.resumed_note(done, n, partial, "trials")
        progress(done, n)

    try:
        grid = SweepGrid(tuple(controllers), tuple(v for _, v in speeds),
                         tuple(a for _, a in angles) if angles else (None,), args.trials,
                         args.seed, draw)
        trials = sweep(args.table, grid, base, profiles, workers=workers,
                       progress=progress_and_note, cluster=args.cluster, journal=journal,
                       table_sha=sha)
    finally:
        pbar.close()
    summary = summarise(trials)
    for r in summary["results"]:
        r["speed"] = speed_text.get(r["speed_mm_s"], f"{r['speed_mm_s']:g}mm/s")
    results = [{"controller": r["controller"], "speed": r["speed"],
                **{k: v for k, v in r.items() if k not in ("controller", "speed")}}
               for r in summary["results"]]
    def named(v):
        return None if v is None else {"speed": speed_text.get(v, f"{v:g}mm/s"),
                                       "speed_mm_s": v}
    at90 = {c: named(v) for c, v in summary["speed_at_90"].items()}
    reach90 = {c: named(v) for c, v in summary["max_speed_90"].items()}
    report = {
        "task": task.name, "table": str(args.table), "seed": args.seed, "trials": args.trials,
        "workers": workers, "cluster": args.cluster, "controllers": controllers, "speeds": [s for s, _ in speeds],
        "speeds_mm_s": [v for _, v in speeds],
        "angles": [a for a, _ in angles] if angles else None, "monitor": args.monitor,
        "noise_n": args.noise,
        "robot": {"servo_rate_hz": robot.servo_rate, "latency_s": robot.latency,
                  "accel_m_s2": robot.accel * 1e-3},
        "reaction_warning": reaction_warning,
        "cpu_scale": args.cpu_scale, "latency_s": fixed, "t_max_s": args.t_max,
        "latency_profile": {k: p.to_json() for k, p in profiles.items()},
        "calibration": args.calibration,
        "calibration_draw": None if draw is None else task.q_out(draw),
        "calibration_box": task.q_out(assumed if assumed is not None else task.calibration),
        "start_lift_mm": base.start_lift,
        "results": results, "max_speed_90": reach90, "speed_at_90": at90,
        "trials_detail": [_trial_row(t, task, speed_text) for t in trials],
        "seconds": round(time.perf_counter() - t0, 3), "plot": args.plot,
    }
    if args.plot:
        from runtime.figures import success_vs_speed
        success_vs_speed(report, args.plot)
    journal.remove()                 # every trial is in the report now
    try:
        partial.parent.rmdir()       # .deca/, when nothing else is kept there
    except OSError:
        pass
    if args.json:
        emit_json(report)
    else:
        _print_text(report)
    return 0


def _f(x, fmt):
    return "-" if x is None else format(x, fmt)


def _print_text(r) -> None:
    angles = ", ".join(r["angles"]) if r["angles"] else "drawn from the task's uncertainty"
    lat = ("replayed from each controller's profile" if r["latency_s"] is None
           else f"fixed {r['latency_s']:g} s")
    print(f"{r['task']}: {r['trials']} trials per controller, speed and angle (angles: {angles}); "
          f"seed {r['seed']}, monitor {r['monitor']}, cpu-scale {r['cpu_scale']:g}, latency "
          f"{lat}; robot {r['robot']['latency_s'] * 1e3:g} ms interface, "
          f"{r['robot']['servo_rate_hz']:g} Hz servo; {r['workers']} workers, "
          f"{r['seconds']:.1f} s")
    for c, p in r["latency_profile"].items():
        print(f"  decision time of {c}: median {p['median']:.1f} us, p99 {p['p99']:.1f} us, "
              f"max {p['max']:.1f} us ({p['n']} decisions timed)")
    print(f"\n  {'controller':<13} {'speed':>9} {'success':>8} {'n':>4} {'time ms':>8} "
          f"{'peak N':>7} {'lat med us':>10} {'p99 us':>8} {'unwanted':>8} {'recov':>6}  causes")
    for e in r["results"]:
        causes = ", ".join(f"{k} {v}" for k, v in e["causes"].items())
        t = None if e["median_time_s"] is None else e["median_time_s"] * 1e3
        print(f"  {e['controller']:<13} {e['speed']:>9} {e['success_rate']:>8.0%} "
              f"{e['trials']:>4} {_f(t, '.0f'):>8} {_f(e['median_peak_force_n'], '.1f'):>7} "
              f"{_f(e['latency_us']['median'], '.1f'):>10} {_f(e['latency_us']['p99'], '.1f'):>8} "
              f"{e['unwanted']:>8.2f} {e['recoveries']:>6.2f}  {causes}")
    print()
    for c, v in r["speed_at_90"].items():
        up = r["max_speed_90"].get(c)
        print(f"  {c}: >= 90 % success up to {up['speed'] if up else '- (not at the lowest)'}; "
              f"below 90 % from {v['speed'] if v else '- (never, at the tested speeds)'}")
    if r["plot"]:
        print(f"wrote {r['plot']}")
