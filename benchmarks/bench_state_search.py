"""How the state search's time grows with the number of candidate contact pairs.

    python benchmarks/bench_state_search.py [--repeat 3] [--sizes 1,2,3] [--json]

For each bundled task and for synthetic peg-in-hole tasks with more candidate pairs (a
peg whose bottom corners are cut into more facets, in a hole whose walls have more
counterbore steps: more convex vertices and more surfaces on both bodies), the wall time
of compiler/model/states.py's enumerate_states (median of --repeat runs, in this
process, after one untimed warm-up import), the number of candidate pairs and the
markings found. The fitted slope is the least-squares line of log(seconds) against
log(candidate pairs) over the synthetic tasks (1 = linear). The machines are shared and
noisy: read the slope and the ratios, not the third digit.

--json prints {"tasks": [...], "slope_vs_pairs": s} on stdout.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

from compiler.model.contact import ContactModel
from compiler.model.states import enumerate_states
from compiler.task.load import load_task, parse_task

ROOT = Path(__file__).resolve().parents[1]

BUNDLED = ("single_peg", "dual_peg", "tight_peg", "corner_block")


def _labels(prefix_digits: bool):
    n = 0
    while True:
        n += 1
        if prefix_digits:
            yield str(n)
        else:
            s, k = "", n - 1
            while True:
                s = chr(97 + k % 26) + s
                k = k // 26 - 1
                if k < 0:
                    break
            if s not in ("n", "y", "no", "on", "off", "yes"):
                yield s


def synthetic_task(size: int) -> str:
    """A 10 mm peg into a 10.2 mm, 12 mm deep hole: `size` facets on each bottom corner
    of the peg and `size` counterbore steps on each wall of the hole (y up, mm, deg)."""
    w, H, clr, depth = 10.0, 20.0, 0.1, 12.0
    c = 1.0                                   # the corner cut's size
    # the bottom corners cut into `size` facets on a quarter circle of radius c
    ang = np.linspace(0.0, np.pi / 2, size + 1)
    right = [(w / 2 - c + c * np.sin(a), c - c * np.cos(a)) for a in ang]
    left = [(-x, y) for x, y in right[::-1]]
    peg = left + right + [(w / 2, H), (-w / 2, H)]
    # each wall: `size` steps of 0.5 mm outward, spread over the top half of the hole
    R = w / 2 + clr
    wall = [(R, -depth)]
    for k in range(size):
        y = -depth / 2 + k * (depth / 2) / size
        x = R + 0.5 * k
        wall += [(x, y), (x + 0.5, y)]
    wall += [(R + 0.5 * size, 0.0)]
    hole_r = wall                                      # from the floor up to the mouth
    hole_l = [(-x, y) for x, y in hole_r]
    big = 40.0
    fix = ([(-big, -depth - 10.0), (big, -depth - 10.0), (big, 0.0)] + hole_r[::-1]
           + hole_l + [(-big, 0.0)])
    wl, fl = _labels(False), _labels(True)

    def outline(pts, lab):
        rows = []
        for x, y in pts:
            v, s = next(lab), next(lab)
            rows.append(f"        - {{vertex: {v!r}, at: [{float(x)!r}, {float(y)!r}], surface: {s!r}}}")
        return "\n".join(rows)

    wtext, ftext = outline(peg, wl), outline(fix, fl)
    # the goal: seated on the floor; the peg's bottom edge runs between vertices
    # left[-1] and right[0], so its two ends are on the floor (surface of fixture edge
    # hole_r[0] -> hole_l[0])
    wv = [line.split("vertex: ")[1].split(",")[0].strip("'") for line in wtext.splitlines()]
    fs = [line.split("surface: ")[1].rstrip("}").strip("'") for line in ftext.splitlines()]
    floor = fs[3 + len(hole_r) - 1]
    goal = [f"{wv[len(left) - 1]}-{floor}", f"{wv[len(left)]}-{floor}"]
    return f"""deca_task: 1
name: synthetic_{size}
units: {{length: mm, angle: deg}}
workpiece:
  mass: 0.1
  polygons:
    - outline:
{wtext}
fixture:
  polygons:
    - outline:
{ftext}
contact: {{friction: 0.2, damage_force: 50}}
initial: {{pose: [1.0, 3.0, 5.0], uncertainty: [0.1, 0.1, 1.0]}}
goal: {{marking: [{', '.join(goal)}], pose: [0.0, {-depth!r}, 0.0], tolerance: [0.05, 0.05, 0.5]}}
compile:
  region: {{x: [-3.0, 3.0], y: [-13.0, 6.0], alpha: [-15.0, 15.0]}}
  grid: [8, 8, 8]
"""


def measure(task, repeat: int) -> dict:
    times, space = [], None
    for _ in range(repeat):
        model = ContactModel(task)
        t0 = time.perf_counter()
        space = enumerate_states(model)
        times.append(time.perf_counter() - t0)
    return {"task": task.name, "pairs": len(model.labels), "markings": len(space.markings),
            "seconds": statistics.median(times), "runs": [round(t, 3) for t in times]}


def slope(x, y) -> float:
    return float(np.polyfit(np.log(np.asarray(x, float)), np.log(np.asarray(y, float)), 1)[0])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per task (median)")
    ap.add_argument("--sizes", default="1,2,3", help="synthetic sizes (facets = steps)")
    ap.add_argument("--tasks", default=",".join(BUNDLED), help="bundled tasks ('' for none)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    rows = []
    for name in [t for t in args.tasks.split(",") if t]:
        rows.append({**measure(load_task(ROOT / "tasks" / f"{name}.yaml"), args.repeat),
                     "kind": "bundled"})
    synth = []
    for size in [int(s) for s in args.sizes.split(",") if s]:
        task = parse_task(synthetic_task(size), f"synthetic_{size}.yaml")
        synth.append({**measure(task, args.repeat), "kind": "synthetic", "size": size})
    rows += synth
    s = slope([r["pairs"] for r in synth], [r["seconds"] for r in synth]) if len(synth) > 1 else None
    if args.json:
        print(json.dumps({"tasks": rows, "slope_vs_pairs": s}, indent=2))
    else:
        print(f"{'task':<16} {'pairs':>6} {'markings':>9} {'search s':>9}")
        for r in rows:
            print(f"{r['task']:<16} {r['pairs']:>6} {r['markings']:>9} {r['seconds']:>9.2f}")
        if s is not None:
            print(f"log-log slope of search time against candidate pairs (synthetic): {s:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
