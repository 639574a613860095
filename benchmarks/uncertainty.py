"""The comparison under calibration error: success against how far the fixture is from
where the robot believes it is, in one command.

    python benchmarks/uncertainty.py [--tasks dual_peg,single_peg] [--trials 60]
        [--magnitudes 0,0.5,1,2,5,10] [--controllers table,online-exact,compliance,spiral]
        [--monitors contact,wrench] [--speeds 37cm/s,150cm/s] [--quick] [--json]

For every task, speed, monitor and error magnitude m (mm), `deca compare --calibration
m mm,m mm,1deg --calibration-box (the same)` draws one error per trial uniformly within
±m mm in x and y and ±1° (the same draw for every controller: paired trials), and tells
the net controllers' localiser that box -- as the engineer who wrote the task file would
state it. m = 0 with ±1° is the rotation alone; the point `known` is the pose known exactly
(no error, no localiser: the comparison before calibration error existed). The wrench
monitor runs at 300 Hz with 0.5 N of sensor noise. Decision times: each controller's
profile measured once per task and replayed by seed (as `deca compare` does).

Results: docs/results/uncertainty.json (every report, with each trial's error and
outcome), docs/results/uncertainty.md (the tables) and docs/img/success_vs_calibration.png.
The default grid is 2 x 2 x 2 x 7 x 4 x 60 = 13,440 trials: about two hours on 2 cores;
--quick (8 trials, 3 magnitudes, the contact monitor) takes a few minutes.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from deca_cli import compare

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results"
IMG = ROOT / "docs" / "img"
NOISE_N = 0.5                 # wrench sensor noise (N std) with the wrench monitor
ANGLE_DEG = 1.0               # the rotation error's half-width beside every magnitude


def ensure_table(task: str) -> Path:
    """tables/TASK.h5, compiled when missing or compiled from another version of the file."""
    table = ROOT / "tables" / f"{task}.h5"
    check = subprocess.run([sys.executable, "-m", "deca", "inspect", str(table), "--task",
                            str(ROOT / "tasks" / f"{task}.yaml"), "--json"],
                           capture_output=True, text=True, cwd=ROOT)
    if not table.exists() or check.returncode != 0:
        subprocess.run([sys.executable, "-m", "deca", "compile", f"tasks/{task}.yaml",
                        "--workers", "2", "--json"], check=True, cwd=ROOT,
                       stdout=subprocess.DEVNULL)
    return table


def box_arg(m: float, angle: float) -> str:
    return f"{m:g}mm,{m:g}mm,{angle:g}deg"


def run_grid(args) -> dict:
    points = []
    for task in args.tasks:
        table = ensure_table(task)
        profile = None
        for monitor in args.monitors:
            loop = ["--controllers", ",".join(args.controllers), "--speeds",
                    ",".join(args.speeds), "--trials", str(args.trials), "--monitor", monitor,
                    "--seed", str(args.seed)]
            if monitor == "wrench":
                loop += ["--noise", str(NOISE_N)]
            for m in ([] if args.skip_known else ["known"]) + list(args.magnitudes):
                if m == "known":
                    cal = ["--calibration", "none", "--calibration-box", "0,0,0"]
                else:
                    box = box_arg(m, ANGLE_DEG)
                    # the start lifted by the error's half-width: an engineer stating a box
                    # starts the approach clear of it (the dual peg starts 5.2 mm above)
                    cal = ["--calibration", box, "--calibration-box", box,
                           "--start-lift", f"{m:g}mm"]
                timing = (["--latency-profile", str(profile)] if profile is not None else [])
                report = compare(table, *loop, *cal, *timing)
                if profile is None:            # measured once per task, replayed after
                    profile = OUT / f".uncertainty_profile_{task}.json"
                    profile.write_text(json.dumps(report))
                points.append({"task": task, "monitor": monitor, "magnitude_mm": m,
                               "angle_deg": 0.0 if m == "known" else ANGLE_DEG,
                               "report": report})
        if profile is not None:
            profile.unlink(missing_ok=True)
    return {"trials": args.trials, "noise_n": NOISE_N, "points": points}


def rows(result) -> list:
    """One row per (task, monitor, magnitude, controller, speed)."""
    out = []
    for p in result["points"]:
        for r in p["report"]["results"]:
            out.append({"task": p["task"], "monitor": p["monitor"],
                        "magnitude_mm": p["magnitude_mm"], "angle_deg": p["angle_deg"],
                        "controller": r["controller"], "speed": r["speed"],
                        "successes": r["successes"], "trials": r["trials"],
                        "wilson95": r["wilson95"], "median_time_s": r["median_time_s"],
                        "median_peak_force_n": r["median_peak_force_n"],
                        "causes": r["causes"]})
    return out


def markdown(table_rows) -> str:
    lines = ["| task | monitor | error (x, y; angle) | controller | speed | success (Wilson 95 %)"
             " | median time | median peak force | failures |", "|---|---|---|---|---|---|---|---|---|"]
    for r in table_rows:
        err = ("pose known" if r["magnitude_mm"] == "known"
               else f"±{r['magnitude_mm']:g} mm; ±{r['angle_deg']:g}°")
        lo, hi = r["wilson95"]
        t = "-" if r["median_time_s"] is None else f"{r['median_time_s'] * 1e3:.0f} ms"
        fails = ", ".join(f"{k} {v}" for k, v in sorted(r["causes"].items()) if k != "success")
        lines.append(f"| {r['task']} | {r['monitor']} | {err} | {r['controller']} | {r['speed']} "
                     f"| {r['successes']}/{r['trials']} ({lo:.2f}–{hi:.2f}) | {t} | "
                     f"{r['median_peak_force_n']:.0f} N | {fails or '-'} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tasks", default="dual_peg,single_peg")
    ap.add_argument("--speeds", default="37cm/s,150cm/s")
    ap.add_argument("--magnitudes", default="0,0.5,1,2,5,10", help="mm, half-widths in x, y")
    ap.add_argument("--controllers", default="table,online-exact,compliance,spiral")
    ap.add_argument("--monitors", default="contact,wrench")
    ap.add_argument("--trials", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true",
                    help="8 trials, magnitudes 0, 2, 5 mm, the contact monitor")
    ap.add_argument("--skip-known", action="store_true",
                    help="leave out the point with the pose known exactly")
    ap.add_argument("--out", default="uncertainty",
                    help="results' name in docs/results/ (default: %(default)s)")
    ap.add_argument("--figure-from", metavar="A.json,B.json",
                    help="no runs: the figure and tables of earlier results together (e.g. "
                    "the table controller at 60 trials and the peers at 20)")
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    args = ap.parse_args(argv)
    if args.figure_from:
        parts = [json.loads(Path(f).read_text()) for f in args.figure_from.split(",")]
        table_rows = [r for part in parts for r in rows(part)]
        (OUT / f"{args.out}.md").write_text(markdown(table_rows))
        from runtime.figures import success_vs_calibration
        success_vs_calibration(table_rows, IMG / "success_vs_calibration.png")
        print(markdown(table_rows))
        return 0
    split = lambda s: [v.strip() for v in s.split(",") if v.strip()]
    args.tasks, args.speeds = split(args.tasks), split(args.speeds)
    args.controllers, args.monitors = split(args.controllers), split(args.monitors)
    args.magnitudes = [float(v) for v in split(args.magnitudes)]
    if args.quick:
        args.trials, args.magnitudes, args.monitors = 8, [0.0, 2.0, 5.0], ["contact"]
    result = run_grid(args)
    table_rows = rows(result)
    OUT.mkdir(parents=True, exist_ok=True)
    name = args.out + ("_quick" if args.quick else "")
    (OUT / f"{name}.json").write_text(json.dumps(result, indent=1))
    (OUT / f"{name}.md").write_text(markdown(table_rows))
    from runtime.figures import success_vs_calibration
    success_vs_calibration(table_rows, IMG / f"success_vs_{name}.png")
    if args.json:
        print(json.dumps({"trials": result["trials"], "rows": table_rows}))
    else:
        print(markdown(table_rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
