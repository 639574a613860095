"""The table-vs-online comparison behind the README's figure and table, in one command.

    python benchmarks/comparison.py [--table tables/dual_peg.h5] [--trials 10] [--quick] [--json]

Every controller (table, online-exact, online-daqp, online = cvxpy + Clarabel, compliance)
inserts the dual peg at 10-1000 cm/s from 20, 30 and 45 deg with seeded position errors,
`--trials` seeds per angle (30 trials per point by default), through `deca compare`:
  1. at cpu-scale 1 (this machine), each controller's decision-time profile measured once
     and replayed by seed in its trials;
  2. the paper's hardware: the cvxpy controller alone at 37-150 cm/s for a ladder of
     cpu-scales, to find the largest scale (slowest hardware) at which its highest speed of
     >= 90 % success is still the paper's 75 cm/s (the paper's controller was capped there)
     -- reported with the decision time it implies;
  3. every controller again on slow hardware (cpu-scale SLOW_SCALE = 8), replaying the
     profiles of step 1 (so the only change is the scale), and the tables alone at the
     scale found in step 2 (their highest >= 90 % speed there, against the paper's 75);
  4. the tables' delay tolerance: the table controller with the 300 Hz wrench monitor and
     0.5 N of sensor noise at 37 and 150 cm/s, for a ladder of robot interface delays --
     the largest total delay (interface + the table's own compute) at which it keeps
     >= 95 % success.
Results: docs/results/compare_cpu1.json, scale_search.json, compare_slow.json,
compare_paper_scale.json, delay_tolerance.json,
docs/img/success_vs_speed.png (both scales) and docs/results/comparison.md (the tables
pasted into the README and docs/experiments.md). About 2,400 trials: 29 minutes measured
on 2 cores of a shared machine, 10 minutes on a quiet one (December 2026).
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from deca_cli import compare, compile_for_reaction

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results"
IMG = ROOT / "docs" / "img"
SPEEDS = "10cm/s,37cm/s,75cm/s,150cm/s,300cm/s,1000cm/s"
ANGLES = "20deg,30deg,45deg"
CONTROLLERS = "table,online-exact,online-daqp,online,compliance"
SEARCH_SPEEDS = "37cm/s,75cm/s,150cm/s"
SEARCH_SCALES = (0.5, 1.0, 2.0, 4.0)
DELAYS_MS = (4, 8, 12, 20)        # robot interface delays for the tolerance ladder
TOLERANCE_SPEEDS = "37cm/s,150cm/s"
PAPER_MAX_CM_S = 75.0
SLOW_SCALE = 8.0


def max90_cm_s(report, controller):
    v = report["max_speed_90"].get(controller)
    return None if v is None else v["speed_mm_s"] / 10.0


def scale_search(table, profile_file, trials) -> dict:
    """cpu-scale ladder for the cvxpy controller: its highest >= 90 % speed at each."""
    rows = []
    for scale in SEARCH_SCALES:
        r = compare(table, "--controllers", "online", "--speeds", SEARCH_SPEEDS,
                    "--angles", ANGLES, "--trials", str(trials), "--cpu-scale", str(scale),
                    "--latency-profile", str(profile_file))
        rows.append({"cpu_scale": scale, "max_speed_90_cm_s": max90_cm_s(r, "online"),
                     "results": r["results"]})
        print(f"  cpu-scale {scale:g}: online >= 90 % up to {rows[-1]['max_speed_90_cm_s']} "
              f"cm/s", file=sys.stderr, flush=True)
    # the slowest hardware (largest scale) at which it still reaches the paper's 75 cm/s;
    # if it never does, the fastest tried (and the report says so)
    reach = [r for r in rows if (r["max_speed_90_cm_s"] or 0.0) >= PAPER_MAX_CM_S]
    chosen = reach[-1]["cpu_scale"] if reach else SEARCH_SCALES[0]
    return {"rows": rows, "chosen_scale": chosen, "reaches_75": bool(reach)}


def tolerance(table, trials, out_dir) -> dict:
    """The delay ladder twice: the given table (compiled for the task's reaction_time, a
    robot slower than that is off its design) and, at each delay, the task compiled for
    that robot (contact.reaction_time = interface + one servo cycle, so its default brake
    time follows the delay: compiler/synthesis/approach.py default_brake_time)."""
    rows = []
    for ms in DELAYS_MS:
        own = compile_for_reaction(table, (ms + 1.0) * 1e-3, out_dir)
        for compiled_for, path in (("task", table), ("delay", own)):
            r = compare(path, "--controllers", "table", "--speeds", TOLERANCE_SPEEDS,
                        "--angles", ANGLES, "--trials", str(trials), "--monitor", "wrench",
                        "--noise", "0.5", "--robot-latency", f"{ms}ms")
            med = r["latency_profile"]["table"]["median"] * 1e-3
            for e in r["results"]:
                rows.append({"robot_latency_ms": ms, "total_delay_ms": ms + med,
                             "compiled_for": compiled_for, "speed": e["speed"],
                             "successes": e["successes"], "trials": e["trials"],
                             "wilson95": e["wilson95"],
                             "median_time_s": e["median_time_s"],
                             "median_peak_force_n": e["median_peak_force_n"],
                             "causes": e["causes"]})
            print(f"  interface {ms} ms, compiled for the {compiled_for}: " + ", ".join(
                f"{e['speed']} {e['successes']}/{e['trials']}" for e in r["results"]),
                file=sys.stderr, flush=True)
    best = {}
    for compiled_for in ("task", "delay"):
        for sp in TOLERANCE_SPEEDS.split(","):
            keep = None
            for r in rows:                            # in order of delay
                if r["speed"] != sp or r["compiled_for"] != compiled_for:
                    continue
                if r["successes"] >= 0.95 * r["trials"]:
                    keep = r["total_delay_ms"]
                else:
                    break
            best.setdefault(compiled_for, {})[sp] = keep
    return {"rows": rows, "largest_total_delay_ms_at_95": best}


def markdown(cpu1, slow, search, tol=None, paper=None) -> str:
    def table_of(r):
        lines = ["| controller | " + " | ".join(r["speeds"]) + " | >= 90 % up to |",
                 "|---|" + "---|" * (len(r["speeds"]) + 1)]
        by = {}
        for e in r["results"]:
            by.setdefault(e["controller"], []).append(e)
        for c in r["controllers"]:
            cells = []
            for e in by.get(c, []):
                lo, hi = e["wilson95"]
                t = "-" if e["median_time_s"] is None else f"{e['median_time_s'] * 1e3:.0f} ms"
                cells.append(f"{e['successes']}/{e['trials']} [{lo:.2f}, {hi:.2f}]; {t}; "
                             f"{e['median_peak_force_n']:.0f} N")
            up = r["max_speed_90"].get(c)
            lines.append(f"| {c} | " + " | ".join(cells) + f" | {up['speed'] if up else '-'} |")
        return "\n".join(lines)

    def lat(r):
        return "\n".join(f"| {c} | {p['median']:.1f} | {p['p99']:.1f} | {p['max']:.1f} |"
                         for c, p in r["latency_profile"].items())

    s = search["chosen_scale"]
    med = cpu1["latency_profile"]["online"]["median"]
    t90 = max90_cm_s(paper, "table") if paper else None
    return "\n".join([
        "<!-- generated by benchmarks/comparison.py; do not edit by hand -->",
        "Each cell: successes/trials [Wilson 95 % interval]; median insertion time of the "
        "successful trials; median peak contact force.",
        "", f"**cpu-scale 1** (this machine; robot {cpu1['robot']['latency_s'] * 1e3:g} ms "
        f"interface, {cpu1['robot']['servo_rate_hz']:g} Hz servo, monitor {cpu1['monitor']})",
        "", table_of(cpu1), "",
        "Decision time per controller (us, measured on the same replayed observations):", "",
        "| controller | median | p99 | max |", "|---|---|---|---|", lat(cpu1), "",
        f"**cpu-scale {SLOW_SCALE:g}** (controller hardware {SLOW_SCALE:g}x slower than "
        f"this machine, every profile of step 1 multiplied)", "", table_of(slow), "",
        "Scale search (cvxpy controller alone):", "",
        "| cpu-scale | >= 90 % up to (cm/s) |", "|---|---|",
        "\n".join(f"| {r['cpu_scale']:g} | {r['max_speed_90_cm_s'] or '-'} |"
                  for r in search["rows"]), "",
        (f"The paper's hardware: the largest tried scale at which the cvxpy controller "
         f"still reaches >= 90 % at 75 cm/s is {s:g} (a median decision of "
         f"{med * s / 1e3:.2f} ms)." if search["reaches_75"] else
         f"The cvxpy controller reaches >= 90 % at 75 cm/s at no tried scale; the "
         f"fastest tried is {s:g}."),
        f"At that scale the tables reach >= 90 % up to {t90 if t90 is not None else '-'} "
        f"cm/s, the highest speed tested: at least "
        f"{(t90 / PAPER_MAX_CM_S) if t90 else 0:.1f}x the paper's 75 cm/s.", "",
        *([] if tol is None else [
            "Delay tolerance of the tables (wrench monitor at 300 Hz, 0.5 N noise; total "
            "delay = robot interface + the table's median decision time). `task`: the "
            "table compiled for the task file's reaction_time; `delay`: compiled for the "
            "robot's (interface + 1 ms servo cycle), as a user of that robot would:", "",
            "| interface delay | compiled for | speed | success [Wilson 95 %] | median time "
            "| median peak force | causes |",
            "|---|---|---|---|---|---|---|",
            "\n".join(f"| {r['robot_latency_ms']} ms | {r['compiled_for']} | {r['speed']} | "
                      f"{r['successes']}/{r['trials']} [{r['wilson95'][0]:.2f}, "
                      f"{r['wilson95'][1]:.2f}] | "
                      + ("-" if r["median_time_s"] is None else f"{r['median_time_s']:.2f} s")
                      + f" | {r['median_peak_force_n']:.0f} N | "
                      + ", ".join(f"{k} {v}" for k, v in r["causes"].items()) + " |"
                      for r in tol["rows"]), "",
            "Largest total delay with >= 95 % success: " + "; ".join(
                f"compiled for the {cf}: " + ", ".join(
                    f"{sp} {'-' if v is None else f'{v:.1f} ms'}" for sp, v in by.items())
                for cf, by in tol["largest_total_delay_ms_at_95"].items()) + "."])])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--table", default=str(ROOT / "tables" / "dual_peg.h5"))
    ap.add_argument("--trials", type=int, default=10, help="seeds per angle (x3 angles)")
    ap.add_argument("--search-trials", type=int, default=4, help="seeds per angle, step 2")
    ap.add_argument("--resume", action="store_true",
                    help="keep the steps whose JSON an earlier run wrote")
    ap.add_argument("--quick", action="store_true",
                    help="a smoke run: two speeds, one seed, two scales, into /tmp")
    ap.add_argument("--json", action="store_true",
                    help="print every step's report as one JSON object instead of the markdown")
    args = ap.parse_args(argv)
    global SPEEDS, SEARCH_SPEEDS, SEARCH_SCALES, OUT, IMG
    if args.quick:
        SPEEDS, SEARCH_SPEEDS, SEARCH_SCALES = "37cm/s,150cm/s", "37cm/s,150cm/s", (1.0, 8.0)
        global DELAYS_MS
        DELAYS_MS = (4, 20)
        args.trials = args.search_trials = 1
        OUT = IMG = Path("/tmp/deca-comparison-quick")
    OUT.mkdir(parents=True, exist_ok=True)
    common = ("--speeds", SPEEDS, "--angles", ANGLES, "--controllers", CONTROLLERS,
              "--trials", str(args.trials))
    def step(name, run):
        """Run a step, or with --resume take its JSON from an earlier run of this script."""
        path = OUT / f"{name}.json"
        if args.resume and path.exists():
            return json.loads(path.read_text())
        out = run()
        path.write_text(json.dumps(out, indent=1))
        return out

    profile = str(OUT / "compare_cpu1.json")
    cpu1 = step("compare_cpu1", lambda: compare(
        args.table, *common, "--plot", str(IMG / "success_vs_speed_cpu1.png")))
    search = step("scale_search", lambda: scale_search(args.table, profile,
                                                       args.search_trials))
    slow = step("compare_slow", lambda: compare(
        args.table, *common, "--cpu-scale", str(SLOW_SCALE), "--latency-profile", profile,
        "--plot", str(IMG / "success_vs_speed_slow.png")))
    paper = step("compare_paper_scale", lambda: compare(
        args.table, "--speeds", SPEEDS, "--angles", ANGLES, "--controllers", "table",
        "--trials", str(args.trials), "--cpu-scale", str(search["chosen_scale"]),
        "--latency-profile", profile))
    tol = step("delay_tolerance", lambda: tolerance(args.table, args.trials,
                                                   Path(tempfile.gettempdir()) / "deca-delay-tables"))
    md = markdown(cpu1, slow, search, tol, paper)
    (OUT / "comparison.md").write_text(md)
    if args.json:
        print(json.dumps({"compare_cpu1": cpu1, "scale_search": search, "compare_slow": slow,
                          "compare_paper_scale": paper, "delay_tolerance": tol}, indent=1))
    else:
        print(md)


if __name__ == "__main__":
    main()
