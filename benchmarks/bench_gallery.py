"""The gallery: every task in tasks/, the table controller against its compliance peer.

Each task compiled, then inserted by the table controller and by its compliance peer, on
the same seeded trials, with both monitors: `python benchmarks/bench_gallery.py` (--help).
For each tasks/NAME.yaml: `deca compile` at the task file's own grid in a fresh process
(its --json report gives the compile seconds and the accuracy p95: the 95th percentile of
the angle, in degrees, between the interpolated command and the exact one), or the table
DIR/NAME.h5 when --tables is given (then no compile seconds and no accuracy, unless
--compile-report names a --compile-only report measured apart). Then, for
every monitor, one sweep (runtime/sweep.py) of the table controller and of the `compliance`
peer (runtime/compliance.py: accommodation control on the wrist wrench along a
retreat/align/insert guarded-move sequence, the same goal rule) at every speed with
--trials seeded trials: trial k uses seed k for both controllers, every speed and every
monitor, so its initial pose (drawn from the task's initial uncertainty) and its sensor
noise draw are the same -- the comparison is paired. A fixed decision time of 20 us
(reproducible on a loaded machine) and the default robot (1 kHz servo, 2 ms interface).
Monitors: contact (the true contact state) and wrench (300 Hz, 0.5 N of wrist sensor noise
per axis, as benchmarks/uncertainty.py; the compliance peer reads the same noisy wrench).
Success is the Judge's (runtime/outcome.py): goal contacts inside the goal tolerance, no
contact force above the task's damage limit before that.

Per (task, speed, monitor) and controller:
  successes/trials and the Wilson score 95 % interval (runtime.sweep.wilson);
  median insertion time (s) of the successful trials (the Judge's time of success);
  seat share: the share of the insertion time spent in the seat move at the bottom
    (runtime/stopping.py; every seat decision counts one "seat" in the trial's `events`,
    for both controllers): seat decisions x mean decision period (max(tick, decision
    time), runtime/run.py) / insertion time, from the trial record of runtime/sweep.py
    (`events`, `latency_s`, `tick_s`); with the fixed 20 us decision time every period is
    exactly the 1 ms tick, so the derived time is exact. Median over the successful trials
    (None without one);
  median peak contact force (N) over all trials (World.peak_force, the 1 ms mean);
  causes of the failures.
And `never_below`: True when the table controller's Wilson interval overlaps the compliance
peer's or lies above it (table hi >= compliance lo), i.e. the table is not significantly
below the peer at that point; False when table hi < compliance lo.

Outputs: a markdown table (one row per task x speed: compile seconds and accuracy p95 in a
task's first row, then per monitor the successes "table vs compliance" with a mark for
never-below, and "table / compliance" cells of median time, seat share and peak force),
written to docs/results/gallery.md, the JSON report to docs/results/gallery.json, and the
table between the markers <!-- gallery:begin/end --> of README.md (atomically: a temporary
file, then os.replace). --quick: a smoke run (8^3, 2 trials, /tmp, README.md untouched).

With the pose known (the default) the peer's peak force reads about 0 N: its insert ends
at the goal pose it knows exactly (docs/results.md#gallery). The default run (11 tasks,
3,960 trials) takes 22-40 min on 2 cores; --quick on two tasks 2 min.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from runtime.run import LatencyConfig, MonitorConfig, RunConfig
from runtime.sweep import SweepGrid, summarise, sweep

ROOT = Path(__file__).resolve().parents[1]

OUT = ROOT / "docs" / "results"
README = ROOT / "README.md"
QUICK_OUT = Path("/tmp/deca-gallery-quick")
SPEEDS = "10cm/s,37cm/s,150cm/s"
MONITORS = "contact,wrench"
CONTROLLERS = ("table", "compliance")
TRIALS = 30                       # seeded trials per (controller, speed, monitor)
DECISION_S = 2e-5                 # fixed decision time of every trial (s)
NOISE_N = {"contact": 0.0, "wrench": 0.5}   # wrist wrench sensor noise (N std) per monitor
BEGIN, END = "<!-- gallery:begin -->", "<!-- gallery:end -->"


# ---- pure parts (tests/test_bench_gallery.py) -------------------------------------------

def cm_s(text: str) -> float:
    """'37cm/s' -> 370.0 mm/s."""
    t = text.strip()
    if not t.endswith("cm/s"):
        raise SystemExit(f"speeds are written like 37cm/s; got '{t}'")
    return float(t[:-4]) * 10.0


def never_below(table_ci, peer_ci) -> bool:
    """The issue's "never below" at one point: the table's Wilson interval overlaps the
    peer's or lies above it (only table hi < peer lo is below)."""
    return float(table_ci[1]) >= float(peer_ci[0])


def decision_period(trial: dict) -> float | None:
    """Mean s between the trial's decisions: max(tick, decision time) each (runtime/run.py)."""
    lat = trial.get("latency_s") or []
    tick = trial.get("tick_s")
    if tick is None or not lat:
        return None
    return sum(max(float(tick), float(d)) for d in lat) / len(lat)


def seat_seconds(trial: dict) -> float | None:
    """s of the trial in the seat move: its seat decisions x the mean decision period."""
    period = decision_period(trial)
    if period is None:
        return None
    return (trial.get("events") or {}).get("seat", 0) * period


def seat_share(trial: dict) -> float | None:
    """Share of the insertion time (time_s) spent in the seat move (None: no time)."""
    sec, total = seat_seconds(trial), trial.get("time_s")
    if sec is None or not total:
        return None
    return sec / float(total)


def _median(values):
    v = sorted(x for x in values if x is not None)
    if not v:
        return None
    m = len(v) // 2
    return float(v[m]) if len(v) % 2 else 0.5 * (v[m - 1] + v[m])


def point_stats(summary_row: dict, trials: list) -> dict:
    """One controller at one (speed, monitor): summarise()'s row plus the seat share."""
    ok = [t for t in trials if t["success"]]
    return {"trials": summary_row["trials"], "successes": summary_row["successes"],
            "success_rate": summary_row["success_rate"],
            "wilson95": list(summary_row["wilson95"]),
            "median_time_s": summary_row["median_time_s"],
            "median_seat_share": _median(seat_share(t) for t in ok),
            "median_seat_s": _median(seat_seconds(t) for t in ok),
            "median_peak_force_n": summary_row["median_peak_force_n"],
            "causes": summary_row["causes"]}


def points_of(trials: list, monitor: str, speed_text: dict) -> list:
    """The (speed, monitor) entries of one sweep's trials (both controllers)."""
    rows = {(r["controller"], r["speed_mm_s"]): r for r in summarise(trials)["results"]}
    cells: dict = {}
    for t in trials:
        cells.setdefault((t["controller"], float(t["speed_mm_s"])), []).append(t)
    out = []
    for v in sorted({float(t["speed_mm_s"]) for t in trials}):
        entry = {"speed": speed_text.get(v, f"{v / 10:g}cm/s"), "speed_mm_s": v,
                 "monitor": monitor, "noise_n": NOISE_N.get(monitor, 0.0)}
        for ctl in CONTROLLERS:
            if (ctl, v) in rows:
                entry[ctl] = point_stats(rows[ctl, v], cells[ctl, v])
        if all(c in entry for c in CONTROLLERS):
            entry["never_below"] = never_below(entry["table"]["wilson95"],
                                               entry["compliance"]["wilson95"])
        out.append(entry)
    return out


def replace_block(text: str, block: str, begin: str = BEGIN, end: str = END) -> str:
    """text with what lies between the markers replaced by block (markers kept)."""
    i = text.find(begin)
    j = text.find(end, i + len(begin)) if i >= 0 else -1
    if i < 0 or j < 0:
        raise ValueError(f"markers {begin} ... {end} not found (in this order)")
    if text.find(begin, i + len(begin)) >= 0 or text.find(end, j + len(end)) >= 0:
        raise ValueError(f"markers {begin} ... {end} appear more than once")
    return text[:i + len(begin)] + "\n" + block.strip("\n") + "\n" + text[j:]


def write_between_markers(path, block: str) -> None:
    """Replace the block between the markers of the file at path, atomically."""
    path = Path(path)
    new = replace_block(path.read_text(), block)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(new)
        os.chmod(tmp, os.stat(path).st_mode & 0o777)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


# ---- markdown ----------------------------------------------------------------------------

def _f(x, fmt, scale=1.0):
    return "-" if x is None else format(x * scale, fmt)


def _pair(entry, key, fmt, scale=1.0):
    return " / ".join(_f((entry.get(c) or {}).get(key), fmt, scale) for c in CONTROLLERS)


def _succ(entry):
    t, c = entry.get("table"), entry.get("compliance")
    if t is None or c is None:
        return "-"
    mark = "" if entry.get("never_below", True) else " ✗"
    return f"{t['successes']} vs {c['successes']}{mark}"


def caption(report) -> str:
    mons = ", ".join(f"{m} ({NOISE_N.get(m, 0.0):g} N noise)" if NOISE_N.get(m) else m
                     for m in report["monitors"])
    grid = ("tables compiled at each task file's grid" if report["grid"] == "task" else
            f"tables loaded from {report.get('tables_dir')}" if report["grid"] == "tables"
            else f"tables compiled at {report['grid']}^3")
    cr = report.get("compile_report")
    if cr is not None:
        grid += (f" (compile seconds and accuracy from {cr['file']}, `--compile-only` at "
                 f"{cr['commit']}{' with uncommitted changes' if cr['dirty'] else ''}, "
                 f"measured apart)")
    return (f"Table controller against the compliance peer (runtime/compliance.py), "
            f"{report['trials']} seeded trials per task, speed and monitor (trial k: seed k "
            f"for both controllers, every speed and monitor), monitors {mons}, fixed "
            f"decision time {report['decision_s'] * 1e6:g} µs, {grid}; commit "
            f"{report['commit']}" + (" (with uncommitted changes in compiler/, runtime/ or "
                                     "deca/)" if report.get("dirty") else "") + ".")


def table_md(report) -> str:
    mons = report["monitors"]
    n = report["trials"]
    head = ["task", "speed (cm/s)", "compile (s)", "accuracy p95 (°)",
            "guaranteed at contact (cm/s)"]
    for m in mons:
        tag = m if not NOISE_N.get(m) else f"{m} {NOISE_N[m]:g} N"
        head += [f"{tag}: successes of {n}, table vs compl.", "median time (s)",
                 "seat share (%)", "median peak force (N)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for t in report["tasks"]:
        c = t.get("compile") or {}
        if "error" in c:
            lines.append(f"| {t['task']} | compile failed: {c['error'][0]} |"
                         + " |" * (len(head) - 2))
            continue
        acc = (c.get("accuracy_deg") or {}).get("p95")
        sec = c.get("seconds")
        by = {(p["speed_mm_s"], p["monitor"]): p for p in t.get("points", [])}
        for i, v in enumerate(report["speeds_mm_s"]):
            first = [_f(sec, ".1f"), _f(acc, ".2f"), _f(c.get("guaranteed_mm_s"), ".0f", 0.1)]
            cells = [t["task"] if i == 0 else "", f"{v / 10:g}"] + (first if i == 0 else [""] * 3)
            for m in mons:
                p = by.get((v, m), {})
                cells += [_succ(p), _pair(p, "median_time_s", ".2f"),
                          _pair(p, "median_seat_share", ".0f", 100.0),
                          _pair(p, "median_peak_force_n", ".0f")]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def legend(report) -> str:
    below = [f"{t['task']} {p['speed']} {p['monitor']} (table {p['table']['successes']}/"
             f"{p['table']['trials']} [{p['table']['wilson95'][0]:.2f}, "
             f"{p['table']['wilson95'][1]:.2f}] vs {p['compliance']['successes']}/"
             f"{p['compliance']['trials']} [{p['compliance']['wilson95'][0]:.2f}, "
             f"{p['compliance']['wilson95'][1]:.2f}])"
             for t in report["tasks"] for p in t.get("points", [])
             if p.get("never_below") is False]
    return ("Cells \"a / b\": table / compliance; time and seat share (the share of the "
            "insertion time in the seat move at the bottom) are medians over successful "
            "trials, peak force over all trials. Guaranteed at contact: the speed `deca "
            "compile` says every landing of the event trajectory may be made at within half "
            "the damage force (compiler/guarantee.py). ✗: the table's Wilson 95 % interval lies "
            "below the compliance one's; without a mark they overlap or the table's lies "
            "above (never below). "
            + ("Below: " + "; ".join(below) + "." if below else
               "The table is never below the compliance peer."))


def markdown(report) -> str:
    fails = "; ".join(
        f"{t['task']} " + ", ".join(f"{ctl} {k} {v}" for ctl, causes in t["causes"].items()
                                    for k, v in causes.items())
        for t in report["tasks"] if any(t.get("causes", {}).values()))
    return "\n".join([
        "<!-- generated by benchmarks/bench_gallery.py; do not edit by hand -->",
        caption(report), "", table_md(report), "", legend(report), "",
        "Failures by cause (all speeds and monitors): " + (fails or "none") + ".", ""])


def readme_block(report) -> str:
    return "\n".join([caption(report), "", table_md(report), "", legend(report)])


# ---- running -----------------------------------------------------------------------------

def git_commit() -> str:
    done = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                          text=True, cwd=ROOT)
    return done.stdout.strip() or "unknown"


def dirty() -> bool:
    """Uncommitted changes to the code the numbers depend on."""
    done = subprocess.run(["git", "status", "--porcelain", "--", "compiler", "runtime", "deca"],
                          capture_output=True, text=True, cwd=ROOT)
    return bool(done.stdout.strip())


def compile_task(task: Path, out: Path, workers: int, grid=None) -> dict:
    cmd = [sys.executable, "-m", "deca", "compile", str(task), "-o", str(out), "--workers",
           str(workers), "--fresh", "--json", *(["--grid", str(grid)] if grid else [])]
    print("$", " ".join(cmd[2:]), file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        return {"error": done.stderr.strip().splitlines()[-1:] or [f"exit {done.returncode}"],
                "wall_s": wall}
    rep = json.loads(done.stdout)
    return {"seconds": rep["seconds"], "wall_s": wall, "stages": rep["stages"],
            "markings": rep["markings"], "reachable": rep["reachable"],
            "grid": rep["tables"][0]["grid"] if rep["tables"] else None,
            "tables": len(rep["tables"]), "trajectory": rep["trajectory"],
            "accuracy_deg": rep["accuracy_deg"], "warnings": rep["warnings"],
            "bytes": rep["bytes"], "guaranteed_mm_s": rep["landing_speeds"]["guaranteed_mm_s"]}


def run_task(name, table, speeds_mm, speed_text, trials, workers, monitors) -> dict:
    """Both controllers at every speed, one sweep per monitor (paired seeds 0..trials-1)."""
    points, sweep_s, simulated_s = [], {}, {}
    for mon in monitors:
        grid = SweepGrid(controllers=CONTROLLERS, speeds=tuple(speeds_mm), trials=trials,
                         seed=0)
        base = RunConfig(latency=LatencyConfig(fixed=DECISION_S), record=False,
                         monitor=MonitorConfig(kind=mon, noise=NOISE_N.get(mon, 0.0)))
        total = len(CONTROLLERS) * len(speeds_mm) * trials
        from deca.progress import bar, callback
        pbar = bar(total, f"{name} {mon}")
        pbar.unit = "trial"
        t0 = time.perf_counter()
        try:
            out = sweep(str(table), grid, base, workers=workers, progress=callback(pbar))
        finally:
            pbar.close()
        sweep_s[mon] = round(time.perf_counter() - t0, 2)
        simulated_s[mon] = round(sum(t["time_s"] or 0.0 for t in out), 3)
        pts = points_of(out, mon, speed_text)
        points += pts
        print(f"{name} {mon} ({sweep_s[mon]:.0f} s): " + ", ".join(
            f"{p['speed']} table {p['table']['successes']}/{p['table']['trials']} "
            f"compliance {p['compliance']['successes']}/{p['compliance']['trials']}"
            + ("" if p["never_below"] else " (table below)") for p in pts),
            file=sys.stderr, flush=True)
    causes = {c: {} for c in CONTROLLERS}
    for p in points:
        for c in CONTROLLERS:
            for k, v in p[c]["causes"].items():
                if k != "success":
                    causes[c][k] = causes[c].get(k, 0) + v
    return {"points": points, "causes": causes, "sweep_s": sweep_s,
            "simulated_s": simulated_s}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=TRIALS, help="per controller, speed, monitor")
    ap.add_argument("--speeds", default=SPEEDS, help="default %(default)s")
    ap.add_argument("--monitors", default=MONITORS, help="contact, wrench (0.5 N of noise)")
    ap.add_argument("--tables", help="a folder of NAME.h5 tables to load instead of compiling")
    ap.add_argument("--compile-only", action="store_true", help="compile into --tables "
                    "DIR (or /tmp), no trials: docs/results/gallery_compile.json")
    ap.add_argument("--compile-report", metavar="FILE", help="with --tables or --render: the "
                    "compile seconds and accuracy of a --compile-only report (measured unloaded)")
    ap.add_argument("--render", metavar="REPORT", help="no trials: write the outputs of REPORT "
                    "(a gallery.json) again, with --compile-report's entries")
    ap.add_argument("--tasks", help="comma-separated task names (default: every tasks/*.yaml)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", action="store_true", help="print the JSON report on stdout")
    ap.add_argument("--no-readme", action="store_true", help="leave README.md alone")
    ap.add_argument("--quick", action="store_true", help="smoke run: 8^3, 2 trials, /tmp")
    args = ap.parse_args(argv)
    out_dir, grid = OUT, None
    if args.quick:
        args.trials, grid, out_dir = 2, 8, QUICK_OUT
    if args.trials < 1:
        raise SystemExit("--trials must be at least 1")
    monitors = [m.strip() for m in args.monitors.split(",") if m.strip()]
    bad = [m for m in monitors if m not in NOISE_N]
    if bad or not monitors:
        raise SystemExit(f"--monitors: unknown '{','.join(bad)}' (contact, wrench)")
    names = ([n.strip() for n in args.tasks.split(",") if n.strip()] if args.tasks else
             sorted(p.stem for p in (ROOT / "tasks").glob("*.yaml")))
    missing = [n for n in names if not (ROOT / "tasks" / f"{n}.yaml").is_file()]
    if missing:
        raise SystemExit(f"--tasks: no tasks/{missing[0]}.yaml")
    speeds = [s.strip() for s in args.speeds.split(",") if s.strip()]
    speeds_mm = [cm_s(s) for s in speeds]
    speed_text = dict(zip(speeds_mm, speeds))
    out_dir.mkdir(parents=True, exist_ok=True)
    table_dir = Path(args.tables) if args.tables else Path("/tmp/deca-gallery-tables")
    table_dir.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    report = {"commit": git_commit(), "dirty": dirty(), "trials": args.trials, "speeds": speeds,
              "speeds_mm_s": speeds_mm, "monitors": monitors,
              "noise_n": {m: NOISE_N[m] for m in monitors}, "controllers": list(CONTROLLERS),
              "decision_s": DECISION_S, "tick_s": RunConfig().tick,
              "grid": "tables" if args.tables else (grid or "task"),
              "tables_dir": str(table_dir), "tasks": []}
    if args.compile_report and not (args.tables or args.render):
        raise SystemExit("--compile-report needs --tables or --render (the tables it measured)")
    given = json.loads(Path(args.compile_report).read_text()) if args.compile_report else None
    apart = {t["task"]: t["compile"] for t in given["tasks"]} if given else {}
    if args.render:
        report = json.loads(Path(args.render).read_text())
        for t in report["tasks"]:
            t["compile"] = apart.get(t["task"], t["compile"])
        names = []
    if given:
        report["compile_report"] = {"file": args.compile_report, "commit": given["commit"],
                                    "dirty": given["dirty"]}
    for name in names:
        table = table_dir / f"{name}.h5"
        comp = (apart.get(name) if args.tables and not args.compile_only else
                compile_task(ROOT / "tasks" / f"{name}.yaml", table, args.workers, grid))
        entry = {"task": name, "table": str(table), "compile": comp}
        if comp is not None and "error" in comp:
            print(f"{name}: compile failed: {comp['error'][0]}", file=sys.stderr, flush=True)
        elif not args.compile_only:
            entry.update(run_task(name, table, speeds_mm, speed_text, args.trials,
                                  args.workers, monitors))
        report["tasks"].append(entry)
    if args.compile_only:
        (out_dir / "gallery_compile.json").write_text(json.dumps(report, indent=1))
        print(f"wrote {out_dir / 'gallery_compile.json'}", file=sys.stderr, flush=True)
        return
    report["never_below_all"] = all(p.get("never_below", True) for t in report["tasks"]
                                    for p in t.get("points", []))
    if not args.render:
        report["seconds"] = round(time.perf_counter() - t_start, 1)
    md = markdown(report)
    (out_dir / "gallery.json").write_text(json.dumps(report, indent=1))
    (out_dir / "gallery.md").write_text(md)
    if not args.quick and not args.no_readme:
        write_between_markers(README, readme_block(report))
        print(f"README.md: gallery table replaced ({report['seconds']:.0f} s in all)",
              file=sys.stderr, flush=True)
    print(f"wrote {out_dir / 'gallery.json'} and {out_dir / 'gallery.md'} "
          f"({report['seconds']:.0f} s)", file=sys.stderr, flush=True)
    if args.json:
        print(json.dumps(report, indent=1))
    else:
        print(md)


if __name__ == "__main__":
    main()
