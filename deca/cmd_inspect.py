"""deca inspect TASK.yaml: places, transitions (as the paper's Table 3), reachable markings."""
from __future__ import annotations

from compiler.analysis import analyse, inspect_report
from compiler.task import load_task

from .cli import emit_json
from .progress import bar, callback

HELP = "show a task's contact pairs, transitions and reachable contact states"


def add_arguments(p):
    p.add_argument("task", help="task file (YAML)")
    p.add_argument("--graph", metavar="FILE", help="draw the reachability graph (.png, .svg, .pdf or .dot)")
    p.add_argument("--json", action="store_true", help="print the full report as JSON")


def run(args) -> int:
    task = load_task(args.task)
    with bar(1, "contact states", enabled=not args.json) as pbar:
        an = analyse(task, progress=callback(pbar))
    report = inspect_report(an)
    if args.graph:
        from compiler.draw import write_graph
        write_graph(an, args.graph)
    if args.json:
        emit_json(report)
        return 0
    _print_text(report, args.graph)
    return 0


def _fmt(pairs):
    return "(" + ") (".join(pairs) + ")" if pairs else "no contact"


def _print_text(r, graph_file) -> None:
    print(f"task {r['task']}  ({r['file']}, units {r['units']['length']}, {r['units']['angle']})")
    print(f"places ({len(r['places']) + 1}): p0 null, " + ", ".join(r["places"]))
    print(f"\ntransitions ({len(r['transitions'])}):")
    print(f"  {'transition':<11} {'from contact state':<34} to contact state")
    for t in r["transitions"]:
        print(f"  {t['name']:<11} {_fmt(t['from']):<34} {_fmt(t['to'])}")
    reach = [m for m in r["markings"] if m["reachable"]]
    print(f"\nreachable markings from {_fmt(r['initial'])}: {len(reach)} of {len(r['markings'])}")
    for m in reach:
        q = ", ".join(f"{v:.4g}" for v in m["q"]) if m["q"] else "-"
        print(f"  {_fmt(m['pairs']):<40} e.g. q = ({q})")
    print(f"\ngoal {_fmt(r['goal'])}: " + ("reachable" if r["goal_reachable"] else "NOT reachable"))
    listed = r["listed"]
    if listed["places"]:
        bad = [p["label"] for p in listed["places"] if not p["realizable"]]
        print(f"listed places: {len(listed['places'])}, not realizable in this geometry: "
              + (", ".join(bad) if bad else "none"))
    if listed["transitions"]:
        bad = [t["name"] for t in listed["transitions"] if not t["realizable"]]
        print(f"listed transitions: {len(listed['transitions'])}, not realizable in this "
              f"geometry: " + (", ".join(bad) if bad else "none"))
    s = r["search"]
    print(f"state search: {s['alphas']} angles, {s['candidates']} candidates, "
          f"{s['seconds']:.2f} s")
    if graph_file:
        print(f"reachability graph written to {graph_file}")
