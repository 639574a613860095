"""deca velocity TASK.yaml --from MARKING --to MARKING --q X,Y,ALPHA: one max-min command.

The discrete control for firing the transition from --from to --to (B, the enabling row
(17) and a disabling row (18, 19) for every other place-enabled transition), the rows
a_k(q) and their unit forms g_k in u = (x', y', l alpha'), and the optimal command of
(20)-(21) with its margin t, feasibility and any relaxed (dropped) transitions.

JSON shape (--json):
  task, file, units {length, angle}, lever (length unit),
  from, to (pair lists, [] = null), transition, q (task units), holds_at_q (bool: the
  contact model finds --from at q), orientation, solver,
  rows: [{transition, pair, kind: enabling|disabling, delta: +1 gain | -1 loss, target,
          a: a_k(q) = dh/dq in (1, 1, length unit per rad), g: unit row in u-space,
          g_dot_u}],
  u (unit vector in u-space), qdot (length unit/s, length unit/s, angle unit/s at unit
  speed: ||(x', y', l alpha')|| = 1 length unit/s), t, feasible, dropped (transition
  names no longer guaranteed), seconds (solve wall time).
Re-solving independently: maximize t s.t. g_k . u >= t, ||u|| <= 1.
"""
from __future__ import annotations

import math

import numpy as np

from compiler.model.analysis import analyse
from compiler.synthesis.controls import discrete_control
from compiler.errors import DecaError
from compiler.task.records import marking_label, marking_list
from compiler.synthesis.solve import synthesize
from compiler.task.load import load_task

from compiler.synthesis.solve import PRESS, kept_pairs

from .cli import emit_json

HELP = "solve the max-min velocity command for one transition at one configuration"


def add_arguments(p):
    p.add_argument("task", help="task file (YAML)")
    p.add_argument("--from", dest="source", required=True, metavar="MARKING",
                   help="current contact state: comma-separated pairs (b-5,1-e) or null")
    p.add_argument("--to", dest="target", required=True, metavar="MARKING",
                   help="next contact state, one transition away")
    p.add_argument("--q", required=True, metavar="X,Y,ALPHA",
                   help="configuration in the task file's units, e.g. 2.0,2.0,10")
    p.add_argument("--solver", choices=("exact", "clarabel"), default="exact")
    p.add_argument("--contacts", choices=("keep", "rows"), default="keep",
                   help="keep: impose eq. (12) on the contacts the transition keeps (max-min "
                        "in their tangent space, plus a small preload); rows: (17)-(20) as "
                        "written, loss rows included")
    p.add_argument("--orientation", choices=("segment", "paper", "approach"), default="segment",
                   help="rows as in (17)-(19) (paper), or with rows of pairs not in "
                        "contact oriented by sign(h) (approach); see compiler/synthesis/controls.py")
    p.add_argument("--json", action="store_true", help="print the result as JSON")


def parse_marking(text: str, labels) -> frozenset:
    text = text.strip()
    if text.lower() in ("null", "none", "{}", ""):
        return frozenset()
    pairs = [p.strip() for p in text.strip("{}").split(",")]
    for p in pairs:
        if p not in labels:
            raise DecaError(f"unknown contact pair '{p}' (this task's pairs: "
                            f"{', '.join(sorted(labels))})")
    return frozenset(pairs)


def parse_q(text: str):
    parts = [p.strip() for p in text.split(",")]
    try:
        q = [float(p) for p in parts]
    except ValueError:
        q = None
    if q is None or len(q) != 3 or not all(math.isfinite(v) for v in q):
        raise DecaError(f"--q '{text}' must be three numbers X,Y,ALPHA in the task "
                        f"file's units, e.g. 2.0,2.0,10")
    return q


def run(args) -> int:
    task = load_task(args.task)
    q_task = parse_q(args.q)
    an = analyse(task)
    labels = set(an.model.labels)
    src = parse_marking(args.source, labels)
    dst = parse_marking(args.target, labels)
    order = an.order()
    if src not in an.net.markings:
        raise DecaError(f"--from {marking_label(src, None)} is not a contact state of "
                        f"{task.name}'s net (see deca inspect)")
    tr = an.net.between(src, dst)
    if tr is None:
        options = "; ".join(f"{t.name} -> {marking_label(t.target, None)}"
                            for t in an.net.place_enabled(src)) or "none"
        raise DecaError(f"--to {marking_label(dst, None)} is not one transition away from "
                        f"{marking_label(src, None)}; place-enabled: {options}")
    q = np.array(task.units.q_to_internal(q_task), float)
    control = discrete_control(an.net, src, tr)
    res = synthesize(an.model, control, q, task.lever, solver=args.solver,
                     orientation=args.orientation, contacts=args.contacts)
    report = _report(task, an, src, dst, q_task, q, res, args, order)
    if args.json:
        emit_json(report)
    else:
        _print_text(report)
    return 0


def _report(task, an, src, dst, q_task, q, res, args, order):
    mm, rad = task.units.mm, task.units.rad
    a_out = res.A * np.array([1.0, 1.0, 1.0 / mm])          # (1, 1, length unit per rad)
    qdot = res.qdot * mm                                     # internal, at 1 length unit/s
    qdot_out = [qdot[0] / mm, qdot[1] / mm, qdot[2] / rad]
    gu = res.G @ res.u
    rows = [{"transition": r.transition, "pair": r.pair, "kind": r.kind, "delta": r.delta,
             "target": marking_list(r.target, order),
             "a": [float(v) for v in a_out[k]], "g": [float(v) for v in res.G[k]],
             "g_dot_u": float(gu[k])} for k, r in enumerate(res.control.rows)]
    return {
        "task": task.name, "file": task.path,
        "units": {"length": task.units.length, "angle": task.units.angle},
        "lever": task.lever / mm,
        "from": marking_list(src, order), "to": marking_list(dst, order),
        "transition": res.control.chosen.name,
        "q": [float(v) for v in q_task],
        "holds_at_q": an.model.marking_at(q) == src,
        "orientation": args.orientation, "solver": res.solver,
        "contacts": args.contacts,
        # pairs held by eq. (12) (keep mode): their loss rows are replaced by the equality,
        # the other rows' g are projected onto the tangent space, u adds the preload `press`
        "kept": list(kept_pairs(res.control)) if args.contacts == "keep" else [],
        "press": PRESS if args.contacts == "keep" else 0.0,
        "rows": rows,
        "u": [float(v) for v in res.u],
        "qdot": [float(v) for v in qdot_out],
        "t": res.t, "feasible": res.feasible, "dropped": list(res.dropped),
        "seconds": res.seconds,
    }


def _print_text(r) -> None:
    L, A = r["units"]["length"], r["units"]["angle"]
    fmt = lambda m: "(" + ") (".join(m) + ")" if m else "no contact"  # noqa: E731
    print(f"task {r['task']}: {r['transition']} {fmt(r['from'])} -> {fmt(r['to'])} at "
          f"q = ({', '.join(f'{v:g}' for v in r['q'])}) {L}, {L}, {A}"
          + ("" if r["holds_at_q"] else f"  [note: {fmt(r['from'])} does not hold at this q]"))
    print(f"l = {r['lever']:.4g} {L}; rows ({r['orientation']} orientation), "
          f"requirement g.u >= t:")
    print(f"  {'transition':<11}{'pair':<7}{'kind':<11}{'a = dh/dq':<30}{'g':<30}g.u")
    for row in r["rows"]:
        a = ", ".join(f"{v:+.4f}" for v in row["a"])
        g = ", ".join(f"{v:+.4f}" for v in row["g"])
        print(f"  {row['transition']:<11}{row['pair']:<7}{row['kind']:<11}{a:<30}{g:<30}"
              f"{row['g_dot_u']:+.4f}")
    print(f"u     = [{', '.join(f'{v:+.5f}' for v in r['u'])}]  (x', y', l alpha')")
    print(f"q-dot = [{', '.join(f'{v:+.5f}' for v in r['qdot'])}]  ({L}/s, {L}/s, {A}/s at "
          f"1 {L}/s)")
    state = "feasible" if r["feasible"] else "INFEASIBLE: no direction enables it"
    print(f"t = {r['t']:.6f}  {state}  ({r['solver']}, {r['seconds'] * 1e3:.2f} ms)")
    if r["dropped"]:
        print(f"dropped (not guaranteed): {', '.join(r['dropped'])}")
