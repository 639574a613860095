"""deca compile TASK.yaml: plan, policy and velocity tables, written to one table file."""
from __future__ import annotations

import math
import time
from pathlib import Path

from compiler.compile import compile_task, write_result
from compiler.guarantee import landing_speeds
from compiler.errors import DecaError
from compiler.model.analysis import GoalUnreachable
from compiler.task.records import marking_label, marking_list

from . import jobs
from .cli import TABLE_TERMS, TERMS, emit_json, load_task_file
from .outputs import check_output
from .progress import bar

HELP = "compile a task file into its event plan, contingency policy and velocity tables"
EPILOG = (TABLE_TERMS + "\n" + TERMS + "\npartial results: finished table blocks are kept "
          "in OUTPUT.partial/ beside the output until it is written; run the same command "
          "again after an interruption and only the missing blocks are computed.")


def add_arguments(p):
    p.add_argument("task", help="task file (YAML)")
    p.add_argument("-o", "--output", metavar="FILE",
                   help="table file to write, .h5 (default tables/NAME.h5); its partial "
                   "results are kept in FILE.partial/ until it is written")
    p.add_argument("--grid", metavar="N", help="grid nodes per axis, N or NX,NY,NA (default: the task file's compile.grid)")
    p.add_argument("--workers", type=int, default=1, metavar="N", help="processes for the tables (default 1)")
    jobs.add_arguments(p, "table blocks")
    p.add_argument("--json", action="store_true", help="print the compile report as JSON")


def _grid(text):
    if text is None:
        return None
    try:
        parts = [int(v) for v in text.split(",")]
    except ValueError:
        raise DecaError(f"--grid {text}: give N or NX,NY,NA as whole numbers") from None
    if len(parts) == 1:
        parts = parts * 3
    if len(parts) != 3 or min(parts) < 2 or max(parts) > 512:
        raise DecaError(f"--grid {text}: need 1 or 3 values between 2 and 512")
    return tuple(parts)


def run(args) -> int:
    grid = _grid(args.grid)
    if args.workers < 1:
        raise DecaError("--workers must be at least 1")
    task = load_task_file(args.task)                 # validate before any work
    out = Path(args.output) if args.output else Path("tables") / f"{task.name}.h5"
    check_output(out, (".h5", ".hdf5"), "-o", make_parents=True)   # and the output
    partial = out.with_name(out.name + ".partial")  # beside the output, nowhere else
    if partial.exists() and not partial.is_dir():
        raise DecaError(f"-o {out}: {partial} (kept partial results) is a file, not a "
                        f"folder; remove it")
    t0 = time.perf_counter()
    bars = {}

    def progress(stage, done, total):
        if stage not in bars:
            for b in bars.values():
                b.close()
            bars[stage] = bar(total, stage, enabled=not args.json)
        b = bars[stage]
        b.total = total
        b.n = done
        b.refresh()

    kept_before = partial.exists()
    journal = jobs.journal(partial, args.fresh)
    noted = []

    def progress_and_note(stage, done, total):
        if stage == "tables" and not noted:
            noted.append(True)
            jobs.resumed_note(done, total, partial, "table blocks")
        progress(stage, done, total)

    try:
        result = compile_task(task, grid=grid, workers=args.workers, progress=progress_and_note,
                              cluster=args.cluster, journal=journal)
    except GoalUnreachable:            # refused before any table work: leave nothing behind
        if not kept_before:
            journal.remove()
        raise
    finally:
        for b in bars.values():
            b.close()
    size = write_result(out, result)
    journal.remove()
    report = compile_report(result, out, size, time.perf_counter() - t0)
    if args.json:
        emit_json(report)
    else:
        _print_text(report)
    return 0


def compile_report(result, out, size, seconds) -> dict:
    an, plan = result.analysis, result.plan
    order = an.order()
    by_name = an.net.by_name
    tables = []
    for rec, acc in zip(result.tables, result.accuracy["tables"]):
        a = rec.arrays
        dropped_rows = [r["transition"] for k, r in enumerate(rec.rows)
                        if ((a["dropped"] >> k) & 1).any()]
        tables.append({"from": marking_list(rec.marking, order), "transition": rec.transition,
                       "to": marking_list(by_name[rec.transition].target, order),
                       "grid": list(a["u"].shape[:3]),
                       "lo": result.task.q_out(rec.lo), "hi": result.task.q_out(rec.hi),
                       "feasible_fraction": float(a["feasible"].mean()),
                       "relaxed_fraction": float((a["dropped"] != 0).mean()),
                       "smooth_fraction": float(a["smooth"].mean()),
                       "dropped": dropped_rows,
                       "accuracy_deg": {k: acc[k] for k in ("median", "p95", "max", "n",
                                                            "ill_conditioned", "outside_grid")}})
    acc = result.accuracy["overall"]
    speeds = landing_speeds(result)
    for e in speeds["landings"]:
        e["from"] = marking_list(frozenset(e["from"]), order)
    return {
        "task": result.task.name, "file": str(out), "task_sha256": result.task.sha256,
        "markings": len(an.space.markings), "reachable": an.graph.number_of_nodes(),
        "transitions": len(an.net.transitions),
        "trajectory": [marking_list(m, order) for m in plan.trajectory],
        "trajectory_transitions": list(plan.transitions),
        "policy": {_label(m, order): _label(plan.target(an.net, t), order)
                   for m, t in sorted(plan.policy.items(), key=lambda kv: (len(kv[0]), sorted(kv[0])))},
        "dead_ends": [marking_list(m, order) for m in plan.dead_ends],
        "tables": tables,
        "accuracy_deg": {k: acc[k] for k in ("median", "p95", "max", "n", "ill_conditioned",
                                             "outside_grid")},
        "accuracy_all_samples_deg": result.accuracy["all_samples"],
        "well_conditioned_margin": result.accuracy["well_conditioned_t"],
        "seconds": round(seconds, 3),
        "stages": {k: round(result.seconds.get(k, 0.0), 3)
                   for k in ("search", "net", "plan", "tables", "accuracy", "write")},
        "stage_seconds": {k: round(v, 3) for k, v in result.seconds.items()},
        "bytes": int(size),
        "entry": None if plan.entry is None else {
            **plan.entry.to_json(), "to": marking_list(plan.entry_target, order)},
        "landing_speeds": speeds,
        "warnings": table_warnings(tables) + landing_warnings(speeds, result.task),
    }


def table_warnings(tables) -> list:
    """One line for each table with no feasible node (compile_report's "warnings")."""
    return [f"table {_state(t['from'])} -> {_state(t['to'])} ({t['transition']}): no grid "
            f"node is feasible, every command there is relaxed" for t in tables
            if t["feasible_fraction"] == 0.0]


def landing_warnings(speeds, task) -> list:
    """A line for each landing that wedges somewhere, and one if the touch speed is above
    the speed the plan guarantees at contact while the force bound is off."""
    out = []
    for e in speeds["landings"]:
        if e["wedged"]:
            out.append(f"landing {_state(e['from'])} + {e['pair']} ({e['transition']}): "
                       f"{e['wedged']} of {e['configurations']} configurations wedge (two-point "
                       f"wedging with friction {task.friction:g}): no speed keeps the force "
                       f"there below the damage force")
    g, touch = speeds["guaranteed_mm_s"], speeds["touch_speed_mm_s"]
    if not speeds["force_bound"] and g is not None and touch > g:
        worst = min((e for e in speeds["landings"] if e["trajectory"]),
                    key=lambda e: e["speed_p05_mm_s"])
        out.append(f"the touch speed, {touch:.0f} mm/s, is above the {g:.0f} mm/s the plan "
                   f"guarantees at contact (landing {_state(worst['from'])} + {worst['pair']}: "
                   f"about {worst['force_at_touch_p95_n']:.0f} N at the touch speed, where a "
                   f"landing may reach {speeds['limit_n']:.3g} N, half the "
                   f"{speeds['damage_force_n']:.3g} N damage force): contact.force_bound: true caps "
                   f"the tables by it, or lower contact.touch_speed")
    return out


def _speed_lines(sp) -> list:
    """The guaranteed landing speed and the slowest landings, for the text output."""
    g, p = sp["guaranteed_mm_s"], sp["policy_guaranteed_mm_s"]
    if p is None:
        return []
    traj = "no landing on the trajectory" if g is None else f"{g:.0f} mm/s along the trajectory"
    capped = ("the tables cap every landing to its own" if sp["force_bound"] else
              f"the tables land at up to the touch speed, {sp['touch_speed_mm_s']:.0f} mm/s "
              f"(force bound off)")
    lines = [f"\nguaranteed speed at contact (each landing's force within {sp['limit_n']:.3g} N, "
             f"95 % of its configurations): {traj}, {p:.0f} mm/s over the policy; {capped}"]
    slow = sorted(sp["landings"], key=lambda e: e["speed_p05_mm_s"])[:3]
    for e in slow:
        lines.append(f"  {_state(e['from']) + ' + ' + e['pair']:<28} {e['transition']:<6} "
                     f"{e['speed_p05_mm_s']:>8.0f} mm/s  ({e['configurations']} configurations"
                     + (f", {e['wedged']} wedged" if e["wedged"] else "")
                     + (f", {e['stuck']} stuck" if e["stuck"] else "") + ")")
    return lines


def _entry_line(e) -> str:
    """The aligned entry (compiler/plan/entry.py) in one line, mm and degrees."""
    across = "x" if e["axis"] == 1 else "y"
    return (f"  {'null':<28} {'entry':<6} aligned entry: along {'xy'[e['axis']]}, centred at "
            f"{across} = {e['cross_mm']:.4g} mm, {math.degrees(e['angle_rad']):.4g} deg, within "
            f"{e['tol_mm']:.3g} mm (clearance {e['clearance_mm']:.3g} mm per side), "
            f"first contact {_state(e['to'])}")


def _label(m, order):
    return ",".join(marking_list(m, order)) or "null"       # JSON keys (docs/json.md)


def _state(pairs) -> str:
    """A JSON marking (pair list, place order) as the one spelling of the text output."""
    return marking_label(pairs, list(pairs))


def _print_text(r) -> None:
    print(f"compiled {r['task']} -> {r['file']}  ({r['bytes'] / 1e6:.2f} MB, {r['seconds']:.1f} s: "
          + ", ".join(f"{k} {v:.1f}" for k, v in r["stages"].items()) + ")")
    print(f"contact states: {r['markings']} realizable, {r['reachable']} reachable; "
          f"{r['transitions']} transitions")
    traj = " -> ".join(_state(m) for m in r["trajectory"])
    print(f"optimal event trajectory ({', '.join(r['trajectory_transitions'])}):\n  {traj}")
    dead = len(r["dead_ends"])
    print(f"contingency policy: a next transition for {len(r['policy'])} contact states; "
          + (f"{dead} dead end{'s' if dead != 1 else ''} (reachable states from which the "
             f"goal cannot be reached)" if dead else "no dead ends"))
    print("\nvelocity tables (feasible: share of grid nodes with a command that enables the "
          "transition and disables every other; relaxed: share where some were given up, "
          "listed under dropped; see deca compile --help):")
    print(f"  {'from':<28} {'next':<6} {'grid':<10} {'feasible':>8} {'relaxed':>8}  dropped")
    for t in r["tables"]:
        print(f"  {_state(t['from']):<28} {t['transition']:<6} {'x'.join(map(str, t['grid'])):<10} "
              f"{t['feasible_fraction']:>8.3f} {t['relaxed_fraction']:>8.3f}  "
              f"{', '.join(t['dropped']) or '-'}")
    if r["entry"] is not None:
        print(_entry_line(r["entry"]))
    for line in _speed_lines(r["landing_speeds"]):
        print(line)
    for w in r["warnings"]:
        print(f"warning: {w}")
    a = r["accuracy_deg"]
    if a["n"]:
        print(f"\ninterpolation vs exact at {a['n']} realizable configurations off the grid "
              f"(margin >= {r['well_conditioned_margin']}): median {a['median']:.3f} deg, "
              f"p95 {a['p95']:.3f} deg, max {a['max']:.2f} deg; {a['ill_conditioned']} "
              f"ill-conditioned and {a['outside_grid']} outside the grid not counted")
