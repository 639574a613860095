"""deca inspect TASK.yaml: places, transitions (as the paper's Table 3), reachable markings."""
from __future__ import annotations

from compiler.errors import DecaError
from compiler.model.analysis import analyse, inspect_report, require_goal
from compiler.task.records import marking_label

from .cli import TABLE_TERMS, TERMS, emit_json, load_task_file
from .outputs import FIGURE, check_output
from .progress import bar, callback

HELP = ("show a task's contact pairs, transitions and reachable contact states, or verify "
        "and summarise a table file")
EPILOG = (TERMS + "\ntransitions: tN gains or loses one contact pair (the paper's Table 3).\n"
          "reachable: contact states the net can reach from the initial state; a goal that is "
          "not reachable is an error (exit status 2) naming the reachable states nearest "
          "the goal pose.\n"
          "--graph: the reachability graph, one box per reachable state (columns: number of "
          "contacts), arrows labelled with transitions, the planned trajectory in bold "
          "(planning takes a few seconds more).\n"
          "--draw: the task itself: fixture and workpiece at the initial pose with every "
          "vertex and surface label, the initial uncertainty box's corners dashed, the goal "
          "pose in green, and one configuration per state of the planned trajectory, "
          "numbered.\n" + TABLE_TERMS)
GRAPH = (*FIGURE, ".dot")
DRAW = (".png", ".svg")


def add_arguments(p):
    p.add_argument("task", help="task file (YAML) or table file (.h5)")
    p.add_argument("--task", dest="against", metavar="TASK.yaml",
                   help="with a table file: refuse it unless it was compiled from this task file")
    p.add_argument("--graph", metavar="FILE", help="draw the reachability graph (.png, .svg, "
                   ".pdf or .dot); from a table file, with its planned trajectory")
    p.add_argument("--draw", metavar="FILE", help="draw the task (.png or .svg): both bodies "
                   "with their labels, initial pose and uncertainty, goal, and the planned "
                   "trajectory's configurations; from a table file, its embedded task")
    p.add_argument("--json", action="store_true", help="print the full report as JSON")


def run(args) -> int:
    if args.graph:
        check_output(args.graph, GRAPH, "--graph", make_parents=True)      # before any work (deca/outputs.py)
    if args.draw:
        check_output(args.draw, DRAW, "--draw", make_parents=True)
    if args.task.endswith((".h5", ".hdf5")):
        return _inspect_table(args)
    if args.against:
        raise DecaError(f"--task {args.against}: only with a table file (.h5), to check it "
                        f"was compiled from that task")
    task = load_task_file(args.task)
    with bar(1, "contact states", enabled=not args.json) as pbar:
        an = analyse(task, progress=callback(pbar))
    require_goal(an)              # an unreachable goal: one line, exit 2, nothing written
    report = inspect_report(an)
    if args.graph or args.draw:
        from compiler.plan.planner import plan
        p = plan(an)
        _figures(an, args, p.trajectory, report, p.transitions)
    if args.json:
        emit_json(report)
        return 0
    _print_text(report, args.graph, args.draw)
    return 0


def _draw_task(an, path, trajectory) -> None:
    """The task at its initial pose, the goal and one configuration per planned state."""
    from compiler.draw import write_task
    from compiler.sketch import sketch
    sk = sketch(an.task, trajectory, an.space.samples, an.order())
    write_task(sk, path, title=f"{an.task.name}: initial pose (labelled), its uncertainty, "
               f"the goal and the planned trajectory ({len(sk.trajectory)} states)")


def _fmt(pairs):
    """A JSON marking (pairs in place order) in the one spelling of the text output."""
    return marking_label(pairs, list(pairs))


def _figures(an, args, trajectory, report: dict, transitions=()) -> None:
    """--graph (the net, its plan drawn bold) and --draw (the task with the plan's
    configurations); the files written are named in the report."""
    if args.graph:
        from compiler.draw import write_graph
        write_graph(an, args.graph, trajectory=trajectory, transitions=transitions)
        report["graph"] = args.graph
    if args.draw:
        _draw_task(an, args.draw, trajectory)
        report["draw"] = args.draw


def _print_text(r, graph_file, draw_file=None) -> None:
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
    dead = r.get("unreachable_goal_from") or []
    if dead:
        print("dead ends (reachable states from which the goal cannot be reached): "
              + ", ".join(_fmt(m) for m in dead))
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
    if draw_file:
        print(f"task drawn to {draw_file}")


def table_report(tf) -> dict:
    """The `deca inspect TABLE --json` document."""
    import hashlib
    meta = tf.meta
    embedded = hashlib.sha256(tf.task_text.encode("utf-8")).hexdigest()
    return {
        "file": tf.path, "format_version": int(meta["format_version"]),
        "deca_version": meta["deca_version"], "created": meta["created"],
        "task": meta["task_name"], "task_sha256": meta["task_sha256"],
        "task_text_matches_hash": embedded == meta["task_sha256"],
        "content_sha256": meta["content_sha256"], "verified": True,
        "trajectory": tf.plan["trajectory"], "transitions": tf.plan["transitions"],
        "policy": tf.plan["policy"], "dead_ends": tf.plan["dead_ends"],
        "tables": [{"from": sorted(t.marking), "transition": t.transition,
                    "grid": list(t.arrays["u"].shape[:3]),
                    "feasible_fraction": float(t.arrays["feasible"].mean())} for t in tf.tables],
        "entry": tf.plan.get("entry"),
        "stats": __import__("json").loads(meta["stats"]),
    }


def _inspect_table(args) -> int:
    from compiler.tables.tablefile import read_table_file
    tf = read_table_file(args.task, task_file=args.against)
    r = table_report(tf)
    if args.graph or args.draw:
        an = _table_analysis(tf, quiet=args.json)
        _figures(an, args, [frozenset(m) for m in tf.plan["trajectory"]], r,
                 tf.plan["transitions"])
    if args.json:
        emit_json(r)
        return 0
    print(f"table file {r['file']}: format {r['format_version']}, deca {r['deca_version']}, "
          f"created {r['created']}")
    print(f"task {r['task']}  sha256 {r['task_sha256'][:16]}...  (embedded task text "
          f"{'matches' if r['task_text_matches_hash'] else 'DOES NOT match'})")
    print("checksums verified: chunk Fletcher-32 and content SHA-256 " + r["content_sha256"][:16] + "...")
    if args.against:
        print(f"compiled from {args.against}: yes")
    traj = " -> ".join(_fmt(m) for m in r["trajectory"])
    print(f"trajectory ({', '.join(r['transitions'])}): {traj}")
    print(f"policy: a next transition for {len(r['policy'])} contact states; "
          f"{len(r['dead_ends'])} dead ends; tables: {len(r['tables'])}")
    order = tf.net.pairs
    for t in r["tables"]:
        print(f"  {marking_label(t['from'], order):<28} {t['transition']:<6} "
              f"{'x'.join(map(str, t['grid']))}  feasible {t['feasible_fraction']:.3f}")
    if r["entry"] is not None:
        from deca.cmd_compile import _entry_line
        to = next(p["to"] for p in r["policy"] if not p["from"])
        print(_entry_line({**r["entry"], "to": to}))
    if args.graph:
        print(f"reachability graph written to {args.graph}")
    if args.draw:
        print(f"task drawn to {args.draw}")
    return 0


def _table_analysis(tf, quiet=False):
    """The analysis of the task embedded in a table file (for --graph and --draw)."""
    with bar(1, "contact states", enabled=not quiet) as pbar:
        return analyse(tf.task(), progress=callback(pbar))
