"""How compile cost grows with the task: grid resolution and number of contact states.

    python benchmarks/bench_scaling.py [--grids 16,24,32,48,64] [--workers 1] [--json]
                                       [--plot docs/img/scaling.png]
                                       [--markdown docs/results/scaling.md]

Each point is one `deca compile TASK --grid N --json` in a fresh process (so its peak
resident memory is its own: os.wait4's ru_maxrss, the largest of the process and the
workers it waited for), on the dual peg at every grid of --grids and on the single and
dual peg at --states-grid (the number of contact states). Reported per point: the wall
time and its stages (search, net, plan, tables, accuracy, write), the grid nodes (per
table and in all tables; compiler/tables/grid.py solves each distinct projected
configuration once, so fewer are solved), the table file's size and the peak memory. The
fitted slopes are least-squares lines in log-log: seconds, file bytes and peak memory
against the grid nodes of all tables (1 = linear), over all grids and over the three
largest. The machines are shared and noisy: each point is one compile, so read the
slopes, not the third digit.

--json prints {"points", "states", "slopes", "slopes_vs_states", "limits"} on stdout; the
plot and the markdown table are written unless --no-write. The default run (dual peg
16^3 .. 64^3 and the single peg at 32^3, one worker) takes about 3 minutes on 2 cores.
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

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
STAGES = ("search", "net", "plan", "tables", "accuracy", "write")
MEMORY_LIMIT_MB = 1024.0          # the 64^3 dual peg must compile within 1 GB


def compile_point(task: str, grid: int, workers: int) -> dict:
    """One compile in a fresh process: its --json report, wall seconds and peak RSS."""
    with tempfile.TemporaryDirectory() as d:
        out, log = Path(d) / "t.h5", Path(d) / "report.json"
        cmd = [sys.executable, "-m", "deca", "compile", str(ROOT / "tasks" / f"{task}.yaml"),
               "--grid", str(grid), "--workers", str(workers), "--fresh", "-o", str(out),
               "--json"]
        t0 = time.perf_counter()
        with open(log, "w") as fh:
            proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.DEVNULL, cwd=ROOT)
            _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        if proc.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} exited with {proc.returncode}")
        rep = json.loads(log.read_text())
    tables = rep["tables"]
    per_table = int(np.prod(tables[0]["grid"]))
    return {"task": task, "grid": grid, "workers": workers,
            "markings": rep["markings"], "reachable": rep["reachable"],
            "tables": len(tables), "nodes_per_table": per_table,
            "nodes": per_table * len(tables),
            "seconds": rep["seconds"], "wall_s": wall,
            "stages": {k: rep["stages"][k] for k in STAGES},
            "bytes": rep["bytes"], "peak_rss_mb": usage.ru_maxrss / 1024.0}


def slope(x, y) -> float:
    """The least-squares slope of log y against log x."""
    return float(np.polyfit(np.log(np.asarray(x, float)), np.log(np.asarray(y, float)), 1)[0])


def slopes_of(points) -> dict:
    """Log-log slopes over all points, and over the three largest ("*_top3": the fixed
    costs -- the state search, the planner, the ~100 MB of imported modules -- matter
    less there)."""
    if len(points) < 2:
        return {}
    out = {}
    for suffix, pts in (("", points), ("_top3", sorted(points, key=lambda p: p["nodes"])[-3:])):
        if len(pts) < 2 or (suffix and len(points) <= 3):
            continue
        n = [p["nodes"] for p in pts]
        out.update({f"tables_s_vs_nodes{suffix}": slope(n, [p["stages"]["tables"] for p in pts]),
                    f"compile_s_vs_nodes{suffix}": slope(n, [p["seconds"] for p in pts]),
                    f"bytes_vs_nodes{suffix}": slope(n, [p["bytes"] for p in pts]),
                    f"peak_rss_vs_nodes{suffix}": slope(n, [p["peak_rss_mb"] for p in pts])})
    return out


def plot(points, states, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    n = np.array([p["nodes"] for p in points], float)
    for key, label in (("seconds", "compile (s)"), ("tables", "tables stage (s)")):
        y = [p["seconds"] if key == "seconds" else p["stages"]["tables"] for p in points]
        a.loglog(n, y, "o-", label=label)
    for p in states:
        a.loglog([p["nodes"]], [p["seconds"]], "s", label=f"{p['task']} ({p['markings']} states)")
    a.set_xlabel("grid nodes, all tables")
    a.set_ylabel("s")
    a.legend(fontsize=8)
    a.grid(True, which="both", alpha=0.3)
    b.loglog(n, [p["bytes"] / 1e6 for p in points], "o-", label="table file (MB)")
    b.loglog(n, [p["peak_rss_mb"] for p in points], "o-", label="peak memory (MB)")
    b.axhline(MEMORY_LIMIT_MB, color="grey", ls="--", lw=1, label="1 GB")
    b.set_xlabel("grid nodes, all tables")
    b.set_ylabel("MB")
    b.legend(fontsize=8)
    b.grid(True, which="both", alpha=0.3)
    task = points[0]["task"] if points else ""
    fig.suptitle(f"deca compile cost against grid resolution ({task}, "
                 f"{points[0]['workers'] if points else 1} worker)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def markdown(points, states, slopes, path: Path) -> None:
    head = ("| task | grid | states | tables | nodes (all tables) | compile s | search | plan "
            "| tables | tables us/node | accuracy | write | file MB | peak MB |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n")

    def row(p):
        s = p["stages"]
        return (f"| {p['task']} | {p['grid']}³ | {p['markings']} | {p['tables']} | "
                f"{p['nodes']:,} | {p['seconds']:.1f} | {s['search']:.1f} | {s['plan']:.1f} | "
                f"{s['tables']:.1f} | {1e6 * s['tables'] / p['nodes']:.1f} | "
                f"{s['accuracy']:.2f} | {s['write']:.2f} | "
                f"{p['bytes'] / 1e6:.1f} | {p['peak_rss_mb']:.0f} |\n")

    text = ["# Compile cost against the size of the task\n\n",
            "Measured by `python benchmarks/bench_scaling.py` (one compile per row, in a fresh "
            "process, one worker; 2 shared, noisy cores). Peak MB: the compile process's peak "
            "resident memory (os.wait4 ru_maxrss). Stages in seconds.\n\n",
            "## Grid resolution (dual peg)\n\n", head, *map(row, points), "\n"]
    if slopes:
        text.append("Fitted log-log slopes against the grid nodes of all tables (1 = linear), "
                    "over all rows: " + ", ".join(
                        f"{k.replace('_vs_nodes', '')} {v:.2f}" for k, v in slopes.items()
                        if not k.endswith("_top3")))
        top = {k: v for k, v in slopes.items() if k.endswith("_top3")}
        if top:
            text.append("; over the three largest grids (where the state search, the planner "
                        "and the ~100 MB of imported modules weigh less): " + ", ".join(
                            f"{k.replace('_vs_nodes_top3', '')} {v:.2f}" for k, v in top.items()))
        text.append(".\n\n")
    if states:
        text += ["## Number of contact states (same grid)\n\n", head, *map(row, states), "\n",
                 "The tables stage is one table per policy state, so it grows with the number "
                 "of states times the grid nodes per table; the cost per node (tables us/node) "
                 "depends on the contact pairs and rows of each state, and the state search on "
                 "the task's geometry, not on the number of states found.\n\n"]
    text.append("![scaling](../img/scaling.png)\n")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(text))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="dual_peg")
    ap.add_argument("--grids", default="16,24,32,48,64")
    ap.add_argument("--states", default="single_peg,dual_peg",
                    help="tasks compared at --states-grid (empty: none)")
    ap.add_argument("--states-grid", type=int, default=32)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--plot", default=str(ROOT / "docs" / "img" / "scaling.png"))
    ap.add_argument("--markdown", default=str(ROOT / "docs" / "results" / "scaling.md"))
    ap.add_argument("--no-write", action="store_true", help="write neither plot nor markdown")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    grids = [int(g) for g in args.grids.split(",") if g.strip()]
    points = []
    for g in grids:
        points.append(compile_point(args.task, g, args.workers))
        if not args.json:
            p = points[-1]
            print(f"{p['task']} {g}^3: {p['seconds']:.1f} s (tables {p['stages']['tables']:.1f} s), "
                  f"{p['bytes'] / 1e6:.1f} MB file, peak {p['peak_rss_mb']:.0f} MB", flush=True)
    states = []
    for task in [t.strip() for t in args.states.split(",") if t.strip()]:
        same = next((p for p in points if p["task"] == task and p["grid"] == args.states_grid), None)
        states.append(same or compile_point(task, args.states_grid, args.workers))
    slopes = slopes_of(points)
    by_states = {}
    if len(states) >= 2:
        m = [p["markings"] for p in states]
        by_states = {"compile_s_vs_markings": slope(m, [p["seconds"] for p in states]),
                     "tables_s_vs_markings": slope(m, [p["stages"]["tables"] for p in states]),
                     "points": len(states)}
    biggest = max(points, key=lambda p: p["nodes"]) if points else None
    limits = ({"largest_grid": biggest["grid"], "peak_rss_mb": biggest["peak_rss_mb"],
               "within_1_GB": biggest["peak_rss_mb"] <= MEMORY_LIMIT_MB} if biggest else {})
    out = {"task": args.task, "workers": args.workers, "points": points, "states": states,
           "slopes": slopes, "slopes_vs_states": by_states, "limits": limits}
    if not args.no_write:
        plot(points, states, Path(args.plot))
        markdown(points, states, slopes, Path(args.markdown))
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print("slopes (log-log, against grid nodes): "
          + ", ".join(f"{k} {v:.2f}" for k, v in slopes.items()))
    if by_states:
        print(f"against the number of states ({by_states['points']} tasks): compile "
              f"{by_states['compile_s_vs_markings']:.2f}, tables {by_states['tables_s_vs_markings']:.2f}")
    if limits:
        print(f"{limits['largest_grid']}^3: peak {limits['peak_rss_mb']:.0f} MB "
              f"({'within' if limits['within_1_GB'] else 'OVER'} 1 GB)")


if __name__ == "__main__":
    main()
